"""Fitting a camera policy's actor to its own estimate (``csac-arm adapt``): the composite
acts, the teacher labels at the true state, the result is an estimated-state file again."""

import numpy as np
import pytest
import torch

from csac_arm.rl.export import POLICIES_DIR

CAMERA = POLICIES_DIR / "open-drawer-points.pt"


def test_adapt_fits_the_actor_on_the_estimate_with_true_state_labels_and_resumes(tmp_path):
    from csac_arm.rl.adapt import AdaptConfig, run_adapt
    from csac_arm.rl.checkpoint import load_checkpoint
    from csac_arm.rl.estimate import load_estimated_policy

    cfg = AdaptConfig(policy=str(CAMERA), iterations=1, episodes=1, val_episodes=1, min_updates=20)
    res = run_adapt(cfg, tmp_path, progress=False)
    assert [h["iteration"] for h in res["history"]] == [-1, 0]
    ck = load_checkpoint(tmp_path / "checkpoint.pt")
    x, xt, y = ck["x"], ck["xt"], ck["y"]
    assert len(x) == len(xt) == len(y) > 10
    # the actor read the estimate where the teacher read the truth: they differ, and only in the task state
    differ = np.abs(x - xt).max(axis=0) > 1e-6
    assert differ.any() and not differ.all()
    _, base = load_estimated_policy(CAMERA)
    with torch.no_grad():
        label = base.teacher.actor(torch.as_tensor(xt[:5]), deterministic=True)[0].numpy()
    np.testing.assert_allclose(y[:5], label, atol=1e-5)  # the teacher's action at the true state
    moved = [not torch.equal(a, b) for a, b in zip(ck["agent"]["actor"].values(), base.teacher.actor.state_dict().values())]
    assert any(moved)
    cam_cfg, policy = load_estimated_policy(tmp_path / "policy.pt")
    assert cam_cfg.obs == "points" and cam_cfg.command and not cam_cfg.estimator
    # more iterations continue the same run
    res = run_adapt(AdaptConfig(policy=str(CAMERA), iterations=2, episodes=1, val_episodes=1, min_updates=20),
                    tmp_path, progress=False)
    assert [h["iteration"] for h in res["history"]] == [-1, 0, 1]
    assert len(load_checkpoint(tmp_path / "checkpoint.pt")["x"]) > len(x)
    with pytest.raises(ValueError, match="another config"):
        run_adapt(AdaptConfig(policy=str(CAMERA), iterations=2, episodes=2, val_episodes=1), tmp_path, progress=False)


def test_adapt_errors_name_the_problem(tmp_path):
    from csac_arm.rl.adapt import AdaptConfig, run_adapt

    with pytest.raises(ValueError, match="not an estimated-state policy"):
        run_adapt(AdaptConfig(policy=str(POLICIES_DIR / "open-drawer.pt")), tmp_path, progress=False)
    with pytest.raises(ValueError, match="need noise >= 0"):
        AdaptConfig(policy=str(CAMERA), noise=-1)
    with pytest.raises(ValueError, match="iterations"):
        AdaptConfig(policy=str(CAMERA), iterations=0)
