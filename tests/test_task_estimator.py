"""The state route of issue 12: the camera estimates the teacher's task state, the teacher
acts on the estimate. The geometry must map back exactly, the estimator's offsets must be
the target part's centroid, and a run must write a policy file that acts on camera input
alone and resumes where it stopped."""

import numpy as np
import pytest
import torch

from csac_arm.envs import make_env
from csac_arm.envs.objects import PART_CLASSES, PART_ID
from csac_arm.perception.task_estimator import (
    ESTIMATE_DIM,
    TaskStateEstimator,
    estimate_dim,
    task_state_from_estimate,
    true_estimate_target,
)
from csac_arm.rl.distill import DistillConfig, run_distill
from csac_arm.rl.export import POLICIES_DIR


@pytest.mark.parametrize("task", ["open-door", "open-drawer", "turn-valve"])
@pytest.mark.parametrize("version", [1, 2, 3])
def test_true_estimate_maps_back_to_the_task_state(task, version):
    env = make_env(task, obs_mode="state", obs_version=version)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(1)
    for _ in range(6):
        obs, *_ = env.step(rng.uniform(-1, 1, 8))
    est = true_estimate_target(env.unwrapped, version)
    assert est.shape == (estimate_dim(version),)
    got = task_state_from_estimate(est, obs["tcp_pose"], version)
    np.testing.assert_allclose(got, obs["task"], atol=2e-5)


def test_torch_frame_change_matches_numpy_on_any_rotation():
    import torch

    from csac_arm.perception.task_estimator import task_state_from_estimate_t

    rng = np.random.default_rng(0)
    est = rng.normal(size=(64, 18)).astype(np.float32)
    pose = np.concatenate([rng.normal(size=(64, 3)), rng.normal(size=(64, 4))], 1).astype(np.float32)
    pose[:, 3:] /= np.linalg.norm(pose[:, 3:], axis=1, keepdims=True)
    est[0, 3:9] = [-1, 0, 0, 0, -1, 0]  # half turns about each axis: the pivots other than w
    est[1, 3:9] = [1, 0, 0, 0, -1, 0]
    est[2, 3:9] = [-1, 0, 0, 0, 1, 0]
    pose[:3, 3:] = [1, 0, 0, 0]
    got = task_state_from_estimate_t(torch.as_tensor(est), torch.as_tensor(pose)).numpy()
    for e, p, g in zip(est, pose, got):
        want = task_state_from_estimate(e, p)
        q, wq = g[3:7], want[3:7]
        assert min(np.abs(q - wq).max(), np.abs(q + wq).max()) < 1e-4  # w = 0 leaves the sign free
        np.testing.assert_allclose(np.delete(g, range(3, 7)), np.delete(want, range(3, 7)), atol=1e-4)


def test_estimator_offsets_its_positions_by_the_target_parts_centroid():
    c = len(PART_CLASSES)
    handle = PART_ID["handle"]
    est = TaskStateEstimator(flat_dim=4, point_dim=3 + c, target_class=handle)
    pts = torch.zeros(2, 6, 3 + c)
    pts[:, :3, :3] = torch.tensor([[0.1, 0.2, 0.3], [0.3, 0.2, 0.1], [0.2, 0.2, 0.2]])
    pts[:, :3, 3 + handle] = 1.0
    pts[:, 3:, :3] = 5.0  # another part's points, and masked ones, never count
    pts[:, 3:5, 3 + PART_ID["door"]] = 1.0
    mask = torch.ones(2, 6, dtype=torch.bool)
    mask[1, :3] = False  # no handle in view: zero offset
    off = est.offset(pts, mask)
    np.testing.assert_allclose(off[0, 0:3], [0.2, 0.2, 0.2], atol=1e-6)
    np.testing.assert_allclose(off[0, 12:15], [0.2, 0.2, 0.2], atol=1e-6)
    assert off[0, 3:12].abs().max() == 0 and off[1].abs().max() == 0
    with torch.no_grad():
        est.out.weight.zero_(), est.out.bias.zero_()
        est.y_mean.fill_(0.5)
    np.testing.assert_allclose(est.predict(torch.zeros(2, 4), pts, mask), 0.5 + off, atol=1e-6)
    with pytest.raises(ValueError, match="target_class"):
        TaskStateEstimator(4, 3 + c, target_class=c)


def test_near_clip_shortens_the_target_offset_only_near_and_in_view():
    """near_clip (d, r): the target's offset from the handle's centroid is cut to r where the
    estimated target is within d of the tool and a handle point is in view; elsewhere, and in
    every other output, the estimate is the unclipped one."""
    c, handle = len(PART_CLASSES), PART_ID["handle"]
    pts = torch.zeros(3, 4, 3 + c)
    pts[:, :2, 3 + handle] = 1.0
    pts[0, :2, :3] = torch.tensor([[0.05, 0.0, 0.0], [0.07, 0.0, 0.0]])  # centroid 6 cm ahead: near
    pts[1, :2, :3] = torch.tensor([[0.30, 0.0, 0.0], [0.32, 0.0, 0.0]])  # 31 cm: far
    mask = torch.ones(3, 4, dtype=torch.bool)
    mask[2, :2] = False  # no handle in view
    plain = TaskStateEstimator(flat_dim=4, point_dim=3 + c, target_class=handle)
    with torch.no_grad():
        plain.out.weight.zero_(), plain.out.bias.zero_()
        plain.y_mean.zero_(), plain.y_mean[0:3].copy_(torch.tensor([0.0, 0.03, 0.04]))  # a 5 cm learned offset
    clipped = TaskStateEstimator(flat_dim=4, point_dim=3 + c, target_class=handle, near_clip=(0.15, 0.02))
    clipped.load_state_dict(plain.state_dict())
    a, b = plain.predict(torch.zeros(3, 4), pts, mask), clipped.predict(torch.zeros(3, 4), pts, mask)
    np.testing.assert_allclose(b[0, 0:3], [0.06, 0.012, 0.016], atol=1e-6)  # 5 cm -> 2 cm, same direction
    np.testing.assert_allclose(b[1:], a[1:], atol=0)  # far, and unseen: unchanged
    np.testing.assert_allclose(b[0, 3:], a[0, 3:], atol=0)
    with pytest.raises(ValueError, match="near_clip"):
        TaskStateEstimator(4, 3 + c, target_class=handle, near_clip=(0.0, 0.02))


def test_voted_target_is_the_target_parts_points_plus_their_offsets():
    c = len(PART_CLASSES)
    handle = PART_ID["handle"]
    est = TaskStateEstimator(flat_dim=4, point_dim=3 + c, target_class=handle, votes=True)
    pts = torch.zeros(3, 6, 3 + c)
    pts[:, :3, :3] = torch.tensor([[0.1, 0.2, 0.3], [0.3, 0.2, 0.1], [0.2, 0.5, 0.2]])
    pts[:, :3, 3 + handle] = 1.0
    pts[:, 3:, :3] = 5.0  # another part's points and masked handle points cast no vote
    pts[:, 3:5, 3 + PART_ID["door"]] = 1.0
    pts[:, 5, 3 + handle] = 1.0
    mask = torch.ones(3, 6, dtype=torch.bool)
    mask[:, 5] = False
    mask[1, :3] = False  # no handle in view: the regression's target
    flat = torch.zeros(3, 4)
    with torch.no_grad():
        est.out.weight.zero_(), est.out.bias.zero_()
        est.y_mean.fill_(0.5)
        last = est.vote[-1]
        last.weight.zero_(), last.bias.zero_()
        last.bias[1] = 0.2  # every vote: its point + 0.2 VOTE_SCALE along y, equal weights
        got = est.predict(flat, pts, mask)
    from csac_arm.perception.task_estimator import VOTE_SCALE

    want = pts[0, :3, :3].mean(0) + torch.tensor([0.0, 0.2 * VOTE_SCALE, 0.0])
    np.testing.assert_allclose(got[0, 0:3], want, atol=1e-6)
    np.testing.assert_allclose(got[1, 0:3], [0.5, 0.5, 0.5], atol=1e-6)  # y_mean + zero centroid
    np.testing.assert_allclose(got[:, 3:12], 0.5, atol=1e-6)  # the other rows stay the regression's
    y = torch.zeros(3, ESTIMATE_DIM)
    loss = (est(flat, pts, mask) - est.normalised_target(y, pts, mask)).pow(2).mean()
    loss.backward()
    assert est.vote[-1].weight.grad.abs().sum() > 0  # the votes are trained by the estimate's loss


def test_near_floor_weighs_frames_by_closeness_to_the_target():
    from csac_arm.perception.task_estimator import estimate_loss

    c = len(PART_CLASSES)
    est = TaskStateEstimator(flat_dim=4, point_dim=3 + c, target_class=PART_ID["handle"])
    pts, mask = torch.zeros(2, 6, 3 + c), torch.ones(2, 6, dtype=torch.bool)
    y = torch.zeros(2, ESTIMATE_DIM)
    y[0, 0], y[1, 0] = 0.02, 0.40  # the target 2 cm (under the 5 cm floor) and 40 cm from the tool
    with torch.no_grad():
        est.out.weight.zero_(), est.out.bias.zero_()
        est.y_std.fill_(1.0)
        est.y_mean.fill_(0.0)
        est.y_mean[0] = 0.02  # the near frame has no error, the far one 0.38 m on one output
    far = (0.38**2) / ESTIMATE_DIM
    flat = torch.zeros(2, 4)
    with torch.no_grad():
        plain, near = estimate_loss(est, flat, pts, mask, y), estimate_loss(est, flat, pts, mask, y, near_floor=0.05)
    assert float(plain) == pytest.approx(far / 2, rel=1e-5)
    w_near, w_far = 1 / 0.05, 1 / 0.40  # the near frame at the floor
    weighted = far * w_far / ((w_near + w_far) / 2) / 2
    assert float(near) == pytest.approx(weighted, rel=1e-5)
    with pytest.raises(ValueError, match="near_floor.*predict 'state'"):
        DistillConfig(teacher="x.pt", near_floor=0.05)
    with pytest.raises(ValueError, match="near_floor"):
        DistillConfig(teacher="x.pt", predict="state", near_floor=0.0)


def test_predict_must_be_known():
    with pytest.raises(ValueError, match="predict"):
        DistillConfig(teacher="x.pt", predict="reward")
    with pytest.raises(ValueError, match="centroids"):
        DistillConfig(teacher="x.pt", predict="state", centroids=True)


def test_state_distill_drives_with_near_clip_and_saves_it(tmp_path, monkeypatch):
    import csac_arm.rl.estimate as estimate

    with pytest.raises(ValueError, match="near_clip.*predict 'state'"):
        DistillConfig(teacher="x.pt", near_clip=(0.15, 0.01))
    with pytest.raises(ValueError, match="near_clip must be"):
        DistillConfig(teacher="x.pt", predict="state", near_clip=(0.0, 0.01))
    assert DistillConfig(teacher="x.pt", predict="state", near_clip=[0.15, 0]).near_clip == (0.15, 0.0)
    seen = []
    evaluate = estimate.evaluate

    def spy(policy, *a, **kw):  # the composite validated is the clipped one
        seen.append(policy.estimator.near_clip)
        return evaluate(policy, *a, **kw)

    monkeypatch.setattr(estimate, "evaluate", spy)
    cfg = DistillConfig(teacher=str(POLICIES_DIR / "open-drawer.pt"), obs="points-gt", predict="state",
                        iterations=1, episodes=1, val_episodes=1, min_updates=5, epochs=1, near_clip=(0.15, 0.01))
    run_distill(cfg, tmp_path, progress=False)
    assert seen == [(0.15, 0.01)]
    assert estimate.read_estimated_policy_file(tmp_path / "policy.pt")["estimator"]["near_clip"] == (0.15, 0.01)
    with pytest.raises(ValueError, match="other settings.*near_clip"):
        run_distill(DistillConfig(**{**cfg.__dict__, "near_clip": (0.1, 0.01), "iterations": 2}), tmp_path)


def test_state_distill_writes_a_camera_policy_and_resumes(tmp_path, monkeypatch, camera_drawer_teacher):
    import csac_arm.rl.estimate as estimate

    cfg = DistillConfig(teacher=str(camera_drawer_teacher), obs="points-gt", predict="state",
                        iterations=2, episodes=1, val_episodes=1, min_updates=20, epochs=1)
    fit, calls = estimate.fit_estimator, []

    def stop_second(*a, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return fit(*a, **kw)

    monkeypatch.setattr(estimate, "fit_estimator", stop_second)
    with pytest.raises(KeyboardInterrupt):
        run_distill(cfg, tmp_path)
    monkeypatch.setattr(estimate, "fit_estimator", fit)
    res = run_distill(cfg, tmp_path)  # resumes at iteration 1
    assert [r["iteration"] for r in res["history"]] == [0, 1]
    assert np.isnan(res["history"][0]["new_target_err_m"]) and res["history"][1]["new_target_err_m"] > 0
    cam_cfg, policy = estimate.load_estimated_policy(tmp_path / "policy.pt")
    assert cam_cfg.obs == "points-gt"
    from csac_arm.rl.env_factory import make_env_for

    env = make_env_for(cam_cfg, "test")
    obs, _ = env.reset(seed=0)
    assert "task" not in obs  # the policy reads the camera and proprioception only
    policy.reset(env)
    a = policy.act(obs)
    assert a.shape == (8,) and np.all(np.abs(a) <= 1)
    assert policy.last_estimate.shape == (19,)
    with pytest.raises(ValueError, match="estimated-state"):
        estimate.load_estimated_policy(POLICIES_DIR / "open-drawer.pt")
    # the product's evaluation reads it like any policy file; ONNX export says it cannot yet
    from csac_arm.experiments.evaluate import evaluate_checkpoint
    from csac_arm.rl.export import export_onnx

    res = evaluate_checkpoint(tmp_path / "policy.pt", episodes=1, split="test")
    assert res["policy_kind"] == "estimated-state" and res["eval_episodes"] == 1 and 0 <= res["success_rate"] <= 1
    with pytest.raises(ValueError, match="no stochastic policy"):
        evaluate_checkpoint(tmp_path / "policy.pt", episodes=1, deterministic=False)
    # one ONNX graph (estimator, frame change, teacher's actor) acts as the PyTorch policy
    import onnxruntime as ort

    from csac_arm.rl.buffer import ObsAdapter
    from csac_arm.rl.export import flat_obs

    spec = export_onnx(tmp_path / "policy.pt", tmp_path / "p.onnx")
    assert set(spec["inputs"]) == {"obs", "points", "mask"} and spec["policy_kind"] == "estimated-state"
    sess, adapt = ort.InferenceSession(str(tmp_path / "p.onnx")), ObsAdapter(env.observation_space)
    for _ in range(3):
        _, pts, mask = adapt(obs)
        out = sess.run(None, {"obs": flat_obs(obs, spec), "points": pts[None], "mask": mask[None]})[0][0]
        ref = policy.act(obs)
        np.testing.assert_allclose(out, ref, atol=1e-4)
        obs = env.step(ref)[0]
    with pytest.raises(ValueError, match="camera estimate"):
        from csac_arm.rl.export import ship_policy
        ship_policy(tmp_path / "policy.pt", tmp_path / "shipped.pt")


def test_with_teacher_keeps_the_estimator_and_checks_the_teacher(tmp_path, camera_drawer_teacher):
    from csac_arm.rl.estimate import load_estimated_policy, with_teacher

    camera = POLICIES_DIR / "open-drawer-points.pt"
    teacher = torch.load(camera_drawer_teacher, map_location="cpu", weights_only=False)
    w = teacher["agent"]["actor"]
    name = "mean.bias"
    w[name] = w[name] + 0.5  # another drawer teacher
    torch.save(teacher, tmp_path / "t.pt")
    with_teacher(camera, tmp_path / "t.pt", tmp_path / "swapped.pt")
    _, old = load_estimated_policy(camera)
    _, new = load_estimated_policy(tmp_path / "swapped.pt")
    for a, b in zip(old.estimator.state_dict().values(), new.estimator.state_dict().values()):
        torch.testing.assert_close(a, b)
    torch.testing.assert_close(dict(new.teacher.actor.named_parameters())[name], w[name])
    x = torch.zeros(1, new.teacher_adapt.dim)
    assert not np.allclose(old.teacher.act(x.numpy()[0], deterministic=True), new.teacher.act(x.numpy()[0], deterministic=True))
    with pytest.raises(ValueError, match="reads 'open-door'"):
        with_teacher(camera, POLICIES_DIR / "open-door.pt", tmp_path / "bad.pt")
    with pytest.raises(ValueError, match="at obs version 3"):  # the shipped state drawer reads the grasp depths
        with_teacher(camera, POLICIES_DIR / "open-drawer.pt", tmp_path / "bad.pt")


def test_an_estimate_must_hold_what_its_teachers_version_reads():
    est = np.zeros(ESTIMATE_DIM, np.float32)
    est[3], est[7] = 1.0, 1.0
    with pytest.raises(ValueError, match="grasp depths"):
        task_state_from_estimate(est, np.array([0, 0, 0, 1, 0, 0, 0], np.float32), 3)
    c = len(PART_CLASSES)
    wide = TaskStateEstimator(flat_dim=4, point_dim=3 + c, target_class=PART_ID["handle"], out_dim=estimate_dim(3))
    out = wide.predict(torch.zeros(2, 4), torch.zeros(2, 5, 3 + c), torch.ones(2, 5, dtype=torch.bool))
    assert out.shape == (2, 20)
    with pytest.raises(ValueError, match="out_dim"):
        TaskStateEstimator(flat_dim=4, point_dim=3 + c, target_class=PART_ID["handle"], out_dim=19)


def test_a_version_3_teacher_distils_into_an_estimator_of_its_grasp_depths(tmp_path):
    """The camera route of a version-3 state policy: the estimator gives 20 numbers, the
    teacher reads 21, and the exported graph acts as the PyTorch composite."""
    from dataclasses import asdict, replace

    import onnxruntime as ort

    from csac_arm.envs import state_observation_space
    from csac_arm.rl.agent import Agent
    from csac_arm.rl.buffer import ObsAdapter
    from csac_arm.rl.checkpoint import load_agent, save_checkpoint
    from csac_arm.rl.env_factory import make_env_for
    from csac_arm.rl.estimate import load_estimated_policy, read_estimated_policy_file
    from csac_arm.rl.export import export_onnx, flat_obs

    cfg, shipped = load_agent(POLICIES_DIR / "open-drawer.pt")
    cfg = replace(cfg, obs_version=3)
    torch.manual_seed(0)
    agent = Agent(ObsAdapter(state_observation_space("open-drawer", 3)).dim, 8, cfg.agent, None, total_steps=cfg.steps)
    save_checkpoint(tmp_path / "teacher.pt", dict(config=asdict(cfg), agent=agent.state_dict()))
    run_distill(DistillConfig(teacher=str(tmp_path / "teacher.pt"), obs="points-gt", predict="state", iterations=1,
                              episodes=1, val_episodes=1, min_updates=5, epochs=1), tmp_path / "d", progress=False)
    assert read_estimated_policy_file(tmp_path / "d" / "policy.pt")["estimator"]["out_dim"] == 20
    cam_cfg, policy = load_estimated_policy(tmp_path / "d" / "policy.pt")
    env = make_env_for(cam_cfg, "test")
    obs, _ = env.reset(seed=0)
    policy.reset(env)
    spec = export_onnx(tmp_path / "d" / "policy.pt", tmp_path / "p.onnx")
    sess, adapt = ort.InferenceSession(str(tmp_path / "p.onnx")), ObsAdapter(env.observation_space)
    for _ in range(2):
        ref = policy.act(obs)
        assert policy.last_estimate.shape == (21,)
        _, pts, mask = adapt(obs)
        out = sess.run(None, {"obs": flat_obs(obs, spec), "points": pts[None], "mask": mask[None]})[0][0]
        np.testing.assert_allclose(out, ref, atol=1e-4)
        obs = env.step(ref)[0]
