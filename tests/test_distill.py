"""Teacher-student distillation: the teacher sees the state of the camera env's own
simulation, and the student is a point-cloud policy file the rest of the product reads."""

import json
from dataclasses import replace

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


def test_distill_writes_a_point_cloud_policy_and_resumes_where_it_stopped(tmp_path, monkeypatch):
    import torch

    import csac_arm.rl.distill as distill

    cfg = DistillConfig(teacher=str(POLICIES_DIR / "open-door.pt"), obs="points-gt", iterations=2, episodes=2,
                        val_episodes=1, min_updates=30, epochs=1, noise=0.1, centroids=True)
    res = run_distill(cfg, tmp_path)
    rows = res["history"]
    # the same run stopped during iteration 1's fit, then the same call again
    fit, calls = distill.regress, []

    def stop_second(*a, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return fit(*a, **kw)

    monkeypatch.setattr(distill, "regress", stop_second)
    with pytest.raises(KeyboardInterrupt):
        run_distill(cfg, tmp_path / "cut")
    monkeypatch.setattr(distill, "regress", fit)
    # a checkpoint written before teacher_episodes and beta existed resumes at their defaults
    from csac_arm.rl.checkpoint import load_checkpoint, save_checkpoint
    state = load_checkpoint(tmp_path / "cut" / "checkpoint.pt")
    state["config"] = {k: v for k, v in state["config"].items() if k not in ("teacher_episodes", "beta")}
    save_checkpoint(tmp_path / "cut" / "checkpoint.pt", state)
    again = run_distill(cfg, tmp_path / "cut")["history"]
    strip = lambda hs: json.dumps([{k: v for k, v in h.items() if k != "wall_s"} for h in hs])  # noqa: E731 (NaN-safe)
    assert strip(again) == strip(rows)
    a, b = torch.load(tmp_path / "policy.pt", weights_only=False), torch.load(tmp_path / "cut" / "policy.pt",
                                                                           weights_only=False)
    for k, v in a["agent"]["actor"].items():
        torch.testing.assert_close(b["agent"]["actor"][k], v)
    with pytest.raises(ValueError, match="already holds a finished distillation run"):
        run_distill(cfg, tmp_path)
    with pytest.raises(ValueError, match="other settings.*'noise': \\(0.1, 0.0\\)"):
        run_distill(replace(cfg, noise=0.0), tmp_path)
    # a finished run asked for more iterations goes on from its last one
    longer = run_distill(replace(cfg, iterations=3), tmp_path)["history"]
    assert strip(longer[:2]) == strip(rows) and longer[2]["iteration"] == 2
    assert longer[2]["samples"] > rows[1]["samples"]
    assert [r["iteration"] for r in rows] == [0, 1] and rows[1]["samples"] > rows[0]["samples"] > 0
    assert all(np.isfinite(r["mse"]) for r in rows)
    student_cfg, student = load_agent(tmp_path / "policy.pt")
    assert student_cfg.obs == "points-gt" and student.encoder is not None and student.points_shape is not None
    assert student_cfg.agent.point_centroids and student.encoder.centroids
    with pytest.raises(ValueError, match="student.s obs"):
        DistillConfig(teacher="x.pt", obs="state")
    with pytest.raises(ValueError, match="beta is a share"):
        DistillConfig(teacher="x.pt", beta=1.5)
    with pytest.raises(ValueError, match="teacher_episodes >= 1"):
        DistillConfig(teacher="x.pt", teacher_episodes=0)


def test_distill_collects_teacher_episodes_in_iteration_zero(tmp_path, monkeypatch):
    import csac_arm.rl.distill as distill

    run, calls = distill.run_episode, []

    def counted(*a, **kw):
        calls.append(1)
        return run(*a, **kw)

    monkeypatch.setattr(distill, "run_episode", counted)
    cfg = DistillConfig(teacher=str(POLICIES_DIR / "open-door.pt"), obs="points-gt", iterations=2, episodes=1,
                        teacher_episodes=3, beta=0.0, val_episodes=1, min_updates=5, epochs=1)
    rows = run_distill(cfg, tmp_path, progress=False)["history"]
    assert len(calls) == 3 + 1 and len(rows) == 2


def test_distill_train_split_defaults_to_the_teachers_and_is_checked():
    teacher_cfg, _ = load_agent(str(POLICIES_DIR / "open-drawer.pt"))
    cfg = DistillConfig(teacher="x.pt", predict="state")
    assert cfg.student_config(teacher_cfg).train_split == teacher_cfg.train_split
    sc = replace(cfg, train_split="sample-wider").student_config(teacher_cfg)
    assert (sc.train_split, sc.val_split) == ("sample-wider", "sample-wider")
    with pytest.raises(ValueError, match="train_split must be one of"):
        DistillConfig(teacher="x.pt", train_split="test")
