import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402
import torch  # noqa: E402

import csac_arm  # noqa: E402,F401  (registers the envs)


@pytest.fixture(scope="session")
def camera_drawer_teacher(tmp_path_factory):
    """The shipped camera drawer's own teacher as a policy file: the state drawer it was
    distilled from (observation version 2), which is no longer the shipped state drawer
    (version 3 since 2026-12-25). Tests of the camera route's teacher checks use it."""
    from csac_arm.rl.export import POLICIES_DIR

    path = tmp_path_factory.mktemp("camera-teacher") / "open-drawer-teacher.pt"
    camera = torch.load(POLICIES_DIR / "open-drawer-points.pt", map_location="cpu", weights_only=False)
    torch.save(camera["teacher"], path)
    return path
