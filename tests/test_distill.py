"""Teacher-student distillation: the teacher sees the state of the camera env's own
simulation, and the student is a point-cloud policy file the rest of the product reads."""

import numpy as np
import pytest

from csac_arm.envs import make_env
from csac_arm.rl.checkpoint import load_agent
from csac_arm.rl.distill import DistillConfig, run_distill
from csac_arm.rl.export import POLICIES_DIR


@pytest.mark.parametrize("version", [1, 2])
def test_state_observation_of_a_camera_env_is_the_state_envs(version):
    cam = make_env("open-drawer", obs_mode="rgbd", obs_version=version)
    state = make_env("open-drawer", obs_mode="state", obs_version=version)
    cam.reset(seed=5)
    o, _ = state.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(4):
        a = rng.uniform(-1, 1, 8)
        cam.step(a)
        o, *_ = state.step(a)
    got = cam.state_observation()
    assert sorted(got) == sorted(o)
    for k in o:
        np.testing.assert_allclose(got[k], o[k], atol=1e-6, err_msg=k)


def test_distill_writes_a_point_cloud_policy(tmp_path):
    cfg = DistillConfig(teacher=str(POLICIES_DIR / "open-door.pt"), obs="points-gt", iterations=2, episodes=2,
                        val_episodes=1, min_updates=30, epochs=1, noise=0.0, centroids=True)
    res = run_distill(cfg, tmp_path)
    rows = res["history"]
    assert [r["iteration"] for r in rows] == [0, 1] and rows[1]["samples"] > rows[0]["samples"] > 0
    assert all(np.isfinite(r["mse"]) for r in rows)
    student_cfg, student = load_agent(tmp_path / "policy.pt")
    assert student_cfg.obs == "points-gt" and student.encoder is not None and student.points_shape is not None
    assert student_cfg.agent.point_centroids and student.encoder.centroids
    with pytest.raises(ValueError, match="student.s obs"):
        DistillConfig(teacher="x.pt", obs="state")
