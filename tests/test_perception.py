"""Perception pieces: lifting, uncertainty, sampling, PointNet, the observation wrapper."""

import mujoco
import numpy as np
import pytest
import torch

from csac_arm import make_env
from csac_arm.envs.objects import PART_ID
from csac_arm.perception.lifting import FrameLifter, from_world, lift, pixel_rays, to_world
from csac_arm.perception.pointnet import PointNet
from csac_arm.perception.sampling import PartPointSampler, SamplerConfig, frame_consistency_weights
from csac_arm.perception.segmenter import PartSegmenter, SegmenterConfig
from csac_arm.perception.uncertainty import UncertainSegmenter, normalised_entropy
from csac_arm.perception.wrapper import PartPointCloudWrapper


def test_lifting_matches_hand_computed_pinhole():
    k = np.array([[100.0, 0, 4.0], [0, 100.0, 3.0], [0, 0, 1.0]])
    depth = np.full((6, 8), 2.0)
    pts = lift(depth, k)
    # pixel (u=7, v=0): centre (7.5, 0.5) -> optical x = 2 * 3.5 / 100, y = 2 * -2.5 / 100, z = 2
    np.testing.assert_allclose(pts[0, 7], [0.07, 0.05, -2.0])  # MuJoCo camera frame: y up, looking along -z
    np.testing.assert_allclose(pts[3, 4], [0.01, -0.01, -2.0])
    with pytest.raises(ValueError, match="depth"):
        lift(np.zeros((6, 8, 1)), k)
    with pytest.raises(ValueError, match="does not match"):
        lift(np.zeros((5, 8)), k, pixel_rays(k, 6, 8))


def test_the_fused_lifter_gives_the_world_and_tool_points_of_lift_and_the_frame_changes():
    rng = np.random.default_rng(0)
    k = np.array([[100.0, 0, 4.0], [0, 90.0, 3.0], [0, 0, 1.0]])
    depth = rng.uniform(0.1, 3.0, (6, 8)).astype(np.float32)
    cam_rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    tcp_rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    cam_pos, tcp_pos = rng.normal(size=3), rng.normal(size=3)
    world, tool = FrameLifter(k, 6, 8)(depth, cam_pos, cam_rot, tcp_pos, tcp_rot)
    expect_world = to_world(lift(depth, k), cam_pos, cam_rot)
    np.testing.assert_allclose(world, expect_world, atol=1e-12)
    np.testing.assert_allclose(tool, from_world(expect_world, tcp_pos, tcp_rot), atol=1e-12)
    assert world.shape == tool.shape == (6, 8, 3)
    with pytest.raises(ValueError, match="camera gives"):
        FrameLifter(k, 6, 8)(depth[:5], cam_pos, cam_rot, tcp_pos, tcp_rot)


def test_lifted_points_land_on_the_object():
    env = make_env("open-drawer", obs_mode="rgbd")
    obs, _ = env.reset(seed=0)
    d, sc = env.data, env.scene
    pts = lift(obs["depth"], env.camera_intrinsics())
    world = pts @ d.cam_xmat[sc.hand_camera].reshape(3, 3).T + d.cam_xpos[sc.hand_camera]
    handle = obs["seg"] == PART_ID["handle"]
    assert handle.sum() > 20
    # the target bar's visible surface passes within a bar radius of its grasp point
    assert np.linalg.norm(world[handle] - env.target_point(), axis=1).min() < 0.025
    # each lifted handle point is where a ray from the camera through its pixel hits the scene
    cam = d.cam_xpos[sc.hand_camera]
    geom = np.zeros(1, dtype=np.int32)
    for v, u in np.argwhere(handle)[::50]:
        direction = (world[v, u] - cam) / np.linalg.norm(world[v, u] - cam)
        hit = mujoco.mj_ray(sc.model, d, cam, direction, np.array([1, 0, 0, 0, 0, 0], np.uint8), 1, -1, geom)
        assert abs(hit - np.linalg.norm(world[v, u] - cam)) < 0.01
        assert sc.geom_part[geom[0]] == PART_ID["handle"]


def test_entropy_normalisation():
    uniform = torch.full((6, 4, 4), 1 / 6)
    onehot = torch.zeros(6, 4, 4)
    onehot[2] = 1.0
    assert torch.allclose(normalised_entropy(uniform), torch.ones(4, 4))
    assert torch.allclose(normalised_entropy(onehot), torch.zeros(4, 4))


def test_uncertain_segmenter_outputs():
    torch.manual_seed(0)
    seg = UncertainSegmenter(PartSegmenter(SegmenterConfig(width=0.35, decoder_channels=16)), k=10, n_aug=2)
    rgb = np.random.default_rng(0).integers(0, 255, (144, 256, 3), dtype=np.uint8)
    labels, unc, probs = seg(rgb)
    assert labels.shape == (144, 256) and unc.shape == (144, 256) and probs.shape == (6, 144, 256)
    assert 0 <= unc.min() and unc.max() <= 1 and np.allclose(probs.sum(0), 1, atol=1e-4)
    with pytest.raises(ValueError, match="rgb"):
        seg(rgb[..., :2])


def test_onnx_backend_gives_the_eager_segmenters_output():
    # The default backend runs the encoder and decoder in ONNX Runtime (issue 11's latency);
    # the K passes' augmentations and dropout masks are the same draws, so both backends
    # give the same labels and uncertainty up to float rounding.
    torch.manual_seed(0)
    model = PartSegmenter(SegmenterConfig(width=0.35, decoder_channels=16))
    fast, eager = (UncertainSegmenter(model, k=10, n_aug=2, seed=3, backend=b) for b in ("onnx", "torch"))
    assert (fast.backend, eager.backend) == ("onnx", "torch")
    rng = np.random.default_rng(1)
    for _ in range(2):
        rgb = rng.integers(0, 255, (144, 256, 3), dtype=np.uint8)
        (la, ua, pa), (lb, ub, pb) = fast(rgb), eager(rgb)
        assert np.abs(pa - pb).max() < 1e-4 and np.abs(ua - ub).max() < 1e-4
        assert (la == lb).mean() > 0.999
    assert not model.training  # the export leaves the batch norms in eval mode
    with pytest.raises(ValueError, match="backend"):
        UncertainSegmenter(model, backend="tensorrt")


def test_frame_consistency_favours_points_near_queue():
    queue = np.zeros((4, 3))
    pts = np.array([[0.0, 0, 0.01], [0.0, 0, 0.1], [0.5, 0, 0]])
    w = frame_consistency_weights(pts, queue, k_fc=40.0)
    assert w[0] > w[1] > w[2]
    assert w[1] == pytest.approx(2 ** (-4.0))


@pytest.mark.parametrize("method", ["fcua", "random", "fps", "uniform"])
def test_samplers_return_n_points_per_part(method):
    rng = np.random.default_rng(0)
    labels = np.full((20, 30), PART_ID["other"])
    labels[2:6, 2:6] = PART_ID["handle"]  # 16 pixels < N_s: drawn with repetition
    labels[8:18, 5:25] = PART_ID["door"]
    points = rng.normal(size=(20, 30, 3))
    sampler = PartPointSampler(SamplerConfig(method=method), seed=1)
    feats, present = sampler.sample(points, labels, rng.uniform(size=(20, 30)))
    assert feats.shape == (5 * 32, 9) and np.all(np.isfinite(feats))
    parts = sampler.cfg.parts
    assert present.tolist() == [1.0 if p in (PART_ID["handle"], PART_ID["door"]) else 0.0 for p in parts]
    per = feats.reshape(5, 32, 9)
    for i, p in enumerate(parts):
        assert np.all(per[i, :, 3 + p] == 1.0) and per[i, :, 3:].sum() == 32  # one-hot label right
        src = points[labels == p]
        for xyz in per[i, :, :3]:
            assert (present[i] == 0 and np.all(xyz == 0)) or np.any(np.all(np.isclose(src, xyz), axis=1))


def test_sampler_is_deterministic_and_queue_resets():
    rng = np.random.default_rng(3)
    labels = rng.integers(0, 6, size=(30, 40))
    pts, unc = rng.normal(size=(30, 40, 3)), rng.uniform(size=(30, 40))
    a, b = PartPointSampler(seed=5), PartPointSampler(seed=5)
    for _ in range(3):
        np.testing.assert_array_equal(a.sample(pts, labels, unc)[0], b.sample(pts, labels, unc)[0])
    assert a.queue
    a.reset(seed=5)
    assert not a.queue


def test_sampler_rejects_unknown_labels():
    with pytest.raises(ValueError, match="unknown part classes"):
        PartPointSampler().sample(np.zeros((4, 3)), np.array([0, 1, 7, 2]), np.zeros(4))
    with pytest.raises(ValueError, match="sampler"):
        SamplerConfig(method="poisson")


def test_pointnet_is_permutation_invariant_and_respects_mask():
    torch.manual_seed(0)
    net = PointNet(in_dim=9)
    x = torch.randn(2, 160, 9)
    perm = torch.randperm(160)
    torch.testing.assert_close(net(x), net(x[:, perm]))
    mask = torch.ones(2, 160, dtype=torch.bool)
    mask[:, 100:] = False
    y = x.clone()
    y[:, 100:] = 1e3  # masked points do not matter
    torch.testing.assert_close(net(x, mask), net(y, mask))
    assert net(x).shape == (2, 128)
    with pytest.raises(ValueError, match="points must be"):
        net(torch.randn(2, 160, 4))


def test_pointnet_max_pool_gives_amax_pools_values_and_weight_gradients():
    """The pool's max-with-indices, and the last ReLU after it, give amax's values and train as
    it would, ties included: duplicated points (a sampler draws with replacement from a small
    part), masked points, an empty cloud."""
    import copy

    torch.manual_seed(0)
    net = PointNet(in_dim=9)
    ref = copy.deepcopy(net)
    x = torch.randn(3, 40, 9)
    x[:, 20:30] = x[:, 10:20]  # exact ties
    mask = torch.rand(3, 40) > 0.2
    mask[2] = False  # a cloud with no real point

    def amax_pool(h, points, mask):
        h = h.masked_fill(~mask.bool().unsqueeze(-1), float("-inf"))
        return ref.head(torch.nan_to_num(h.amax(dim=1), neginf=0.0))

    out, before = net(x, mask), amax_pool(ref.point_features(x), x, mask)  # forward: the ReLU after the pool
    torch.testing.assert_close(out, before, rtol=0, atol=0)
    torch.testing.assert_close(net.pool(net.point_features(x), x, mask), before, rtol=0, atol=0)  # a head's path
    out.pow(2).sum().backward()
    before.pow(2).sum().backward()
    for (name, p), q in zip(net.named_parameters(), ref.parameters()):
        torch.testing.assert_close(p.grad, q.grad, rtol=1e-4, atol=1e-5 * float(q.grad.abs().max()), msg=name)


def test_pointnet_centroids_are_the_masked_class_means():
    torch.manual_seed(0)
    net = PointNet(in_dim=9, centroids=True)
    x = torch.zeros(2, 12, 9)
    x[..., :3] = torch.randn(2, 12, 3)
    x[:, :6, 3] = 1  # class 0 (handle): points 0-5; class 2: points 6-11; the rest have none
    x[:, 6:, 5] = 1
    mask = torch.ones(2, 12, dtype=torch.bool)
    mask[:, 4:6] = False  # masked points leave the mean
    f = net(x, mask)
    assert f.shape == (2, 128 + 3 * 6) and net.feature_dim == 146
    c = f[:, 128:].reshape(2, 6, 3)
    torch.testing.assert_close(c[:, 0], x[:, :4, :3].mean(1))
    torch.testing.assert_close(c[:, 2], x[:, 6:, :3].mean(1))
    assert torch.all(c[:, [1, 3, 4, 5]] == 0)
    perm = torch.randperm(12)
    torch.testing.assert_close(net(x[:, perm], mask[:, perm]), f)
    with torch.autocast("cpu", dtype=torch.bfloat16):  # the centroids stay float32 under autocast
        torch.testing.assert_close(net(x, mask)[:, 128:], f[:, 128:])


@pytest.mark.parametrize("task", ["open-door", "turn-valve"])
def test_wrapper_observation_in_space(task):
    env = PartPointCloudWrapper(make_env(task, obs_mode="rgbd"), seg_source="gt")
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    for _ in range(3):
        obs, *_ = env.step(np.zeros(8))
        assert env.observation_space.contains(obs)
    assert obs["part_present"].sum() >= 1
    with pytest.raises(ValueError, match="rgbd"):
        PartPointCloudWrapper(make_env(task, obs_mode="state"))


def test_wrapper_with_frozen_encoder_gives_feature():
    env = PartPointCloudWrapper(make_env("open-drawer", obs_mode="rgbd"), encoder=PointNet(in_dim=9))
    obs, _ = env.reset(seed=0)
    assert obs["feature"].shape == (128,) and "points" not in obs and env.observation_space.contains(obs)


def test_weights_errors_name_the_file_and_the_fix(tmp_path):
    from csac_arm.perception.loading import load_encoder, load_segmenter

    with pytest.raises(FileNotFoundError, match="train-seg"):
        load_segmenter(tmp_path / "none.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"\x00garbage")
    with pytest.raises(ValueError, match="bad.pt.*corrupt"):
        load_segmenter(bad)
    with pytest.raises(ValueError, match="bad.pt.*corrupt"):
        load_encoder(bad)
    with pytest.raises(FileNotFoundError, match="perception pretrain"):
        load_encoder(tmp_path / "none.pt")


def test_wrapper_rejects_wrong_depth_shape():
    env = PartPointCloudWrapper(make_env("open-door", obs_mode="rgbd"))
    obs = env.env.reset(seed=0)[0]
    obs["depth"] = obs["depth"][:100]
    with pytest.raises(ValueError, match="depth frame"):
        env.observation(obs)


def test_shipped_weights_load():
    from csac_arm.perception.loading import load_encoder, load_segmenter

    seg = load_segmenter()
    assert seg.cfg.in_channels == 3 and not seg.training
    enc = load_encoder()
    assert enc.feature_dim == 128 and not any(p.requires_grad for p in enc.parameters())


def test_sampled_points_are_drawn_where_the_camera_sees_them():
    from csac_arm.experiments.video import PART_COLOURS, video_frame

    env = PartPointCloudWrapper(make_env("open-drawer", obs_mode="rgbd"), seg_source="gt", seed=0)
    obs, _ = env.reset(seed=2)
    world, parts = env.last_sample
    assert len(world) == len(parts) > 0 and PART_ID["handle"] in parts
    base = env.unwrapped
    plain = base.render_hand_camera()
    frame = video_frame(env, obs)
    assert frame.shape == plain["rgb"].shape  # no render_mode: the hand camera alone
    # every drawn handle point lies on a pixel the true mask calls handle (or its 3x3 square's neighbour)
    handle = np.all(frame == PART_COLOURS[PART_ID["handle"]], axis=-1) & ~np.all(plain["rgb"] == frame, axis=-1)
    assert handle.sum() > 0
    near = np.zeros_like(handle)
    ys, xs = np.nonzero(plain["seg"] == PART_ID["handle"])
    for dy in (-2, -1, 0, 1, 2):
        for dx in (-2, -1, 0, 1, 2):
            near[np.clip(ys + dy, 0, near.shape[0] - 1), np.clip(xs + dx, 0, near.shape[1] - 1)] = True
    assert (handle & near).sum() / handle.sum() > 0.9


def test_sampler_ablations_drop_their_weight():
    from csac_arm.perception.sampling import SAMPLER_VARIANTS

    rng = np.random.default_rng(0)
    pts, lab = rng.normal(size=(500, 3)), np.full(500, PART_ID["handle"])
    unc_a, unc_b = rng.uniform(size=500), rng.uniform(size=500)
    other = rng.normal(size=(500, 3)) + 0.5

    def second_frame(variant, first, unc):
        s = PartPointSampler(SAMPLER_VARIANTS[variant], seed=1)
        s.sample(first, lab, unc_a)
        return s.sample(pts, lab, unc)[0]

    # without frame consistency the previous frame does not matter; with it, it does
    same = second_frame("fcua-no-consistency", pts, unc_a)
    np.testing.assert_array_equal(same, second_frame("fcua-no-consistency", other, unc_a))
    assert not np.array_equal(second_frame("fcua", pts, unc_a), second_frame("fcua", other, unc_a))
    # without uncertainty weights the uncertainty map does not matter; with them, it does
    np.testing.assert_array_equal(second_frame("fcua-no-uncertainty", pts, unc_a),
                                  second_frame("fcua-no-uncertainty", pts, unc_b))
    assert not np.array_equal(second_frame("fcua", pts, unc_a * 20), second_frame("fcua", pts, unc_b * 20))
    with pytest.raises(ValueError, match="unknown sampler"):
        from csac_arm.rl.config import TrainConfig

        TrainConfig(sampler="fcuw")


def test_camera_perturbations():
    from csac_arm.perception.perturb import CameraPerturbation

    rng = np.random.default_rng(0)
    labels = np.full((20, 30), 5)
    labels[5:15, 10:20] = PART_ID["handle"]
    eroded = CameraPerturbation(mask_erosion=2).labels(labels, 5)
    assert (eroded == PART_ID["handle"]).sum() == 6 * 6 and eroded[7:13, 12:18].tolist() == [[0] * 6] * 6
    depth = np.full((4, 4), 0.5)
    depth[0, 0] = 10.0
    noisy = CameraPerturbation(depth_noise=0.01).depth(depth, 10.0, rng)
    assert noisy[0, 0] == 10.0 and 0 < np.abs(noisy - depth).max() < 0.01
    p = CameraPerturbation(colour_shift=0.3)
    rgb = np.full((2, 2, 3), 100, np.uint8)
    assert not np.array_equal(p.rgb(rgb, *p.episode(rng)), rgb)
    assert not CameraPerturbation().active and np.array_equal(CameraPerturbation().labels(labels, 5), labels)
    with pytest.raises(ValueError, match="mask_erosion"):
        CameraPerturbation(mask_erosion=-1)
    # in the wrapper, with true masks: fewer handle pixels, the same observation space
    plain = PartPointCloudWrapper(make_env("open-drawer", obs_mode="rgbd"), seg_source="gt")
    eroded_env = PartPointCloudWrapper(make_env("open-drawer", obs_mode="rgbd"), seg_source="gt",
                                       perturb=CameraPerturbation(mask_erosion=3))
    a, _ = plain.reset(seed=2)
    b, _ = eroded_env.reset(seed=2)
    assert eroded_env.observation_space.contains(b) and not np.array_equal(a["points"], b["points"])


def test_learned_masks_follow_the_episode_seed_not_the_process_history():
    """The segmenter's K passes (augmentations and MC-dropout masks) restart from the episode
    seed: the same episode gives the same cloud whatever drew random numbers before."""
    env = PartPointCloudWrapper(make_env("open-door", obs_mode="rgbd"), seg_source="learned")
    first, _ = env.reset(seed=3)
    step1, *_ = env.step(np.zeros(8, np.float32))
    torch.rand(1000)  # the global stream moves (another policy sampling, a network initialised)
    env.reset(seed=11)
    again, _ = env.reset(seed=3)
    step2, *_ = env.step(np.zeros(8, np.float32))
    np.testing.assert_array_equal(first["points"], again["points"])
    np.testing.assert_array_equal(step1["points"], step2["points"])


def test_k_passes_in_one_product_equal_the_classifier_per_pass():
    # mean_probs folds each pass's dropout mask into the 1x1 classifier's weight (issue 11's
    # latency); it must give what model.classify gives pass by pass on gathered features.
    import torch.nn.functional as F

    from csac_arm.perception.uncertainty import mean_probs

    torch.manual_seed(0)
    model = PartSegmenter(SegmenterConfig(width=0.35, decoder_channels=16)).eval()
    trunk = torch.randn(2, 16, 9, 16)
    reps, flips = [3, 2], torch.tensor([False, True])
    keep = (torch.rand(5, 16, 1, 1) >= 0.2).float() / 0.8
    index = torch.tensor([0, 0, 0, 1, 1])
    with torch.inference_mode():
        ref = F.softmax(model.classify(trunk[index], keep, flips[index]), dim=1).mean(0, keepdim=True)
        ref = F.interpolate(ref, size=(36, 64), mode="bilinear", align_corners=False)
        fast = mean_probs(model, trunk, reps, keep, flips, (36, 64))
    assert fast.shape == (1, 6, 36, 64)
    assert (fast - ref).abs().max() < 1e-6


def test_command_names_the_target_drawer_among_alike_ones():
    from dataclasses import replace

    from csac_arm.perception.wrapper import MAX_ALIKE, target_command
    from csac_arm.rl.config import TrainConfig
    from csac_arm.rl.env_factory import make_env_for

    cfg = TrainConfig(task="open-drawer", obs="points-gt", command=True)
    env = make_env_for(cfg, "sample-wide")
    seen = set()
    for seed in range(12):
        obs, _ = env.reset(seed=seed)
        p = env.unwrapped.scene.obj.params
        cmd = obs["command"]
        assert env.observation_space["command"].contains(cmd)
        assert cmd[:MAX_ALIKE].argmax() == p["target_index"] and cmd[MAX_ALIKE:].argmax() == p["n_drawers"] - 1
        assert cmd.sum() == 2
        seen.add(p["n_drawers"])
    assert len(seen) > 1  # the split has cabinets of several drawer counts
    assert "command" not in make_env_for(replace(cfg, command=False), "sample-wide").reset(seed=0)[0]
    door = make_env_for(replace(cfg, task="open-door"), "test")
    np.testing.assert_array_equal(door.reset(seed=0)[0]["command"], [1, 0, 0, 1, 0, 0])  # 1 of 1
    with pytest.raises(ValueError, match="state policy"):
        TrainConfig(task="open-drawer", obs="state", command=True)

    class Obj:
        name, params = "odd", {"target_index": 3, "n_drawers": 4}

    with pytest.raises(ValueError, match="at most 3"):
        target_command(Obj())


def test_a_run_names_its_segmenter_and_a_missing_one_is_a_clear_error(tmp_path):
    import shutil

    from csac_arm.perception import WEIGHTS_DIR
    from csac_arm.perception.loading import DEFAULT_WEIGHTS, segmenter_path
    from csac_arm.rl.config import TrainConfig
    from csac_arm.rl.distill import DistillConfig
    from csac_arm.rl.env_factory import make_env_for

    assert segmenter_path("") == DEFAULT_WEIGHTS
    assert segmenter_path("segmenter.pt") == WEIGHTS_DIR / "segmenter.pt"  # a shipped file by its name
    mine = tmp_path / "mine.pt"
    shutil.copy(DEFAULT_WEIGHTS, mine)
    env = make_env_for(TrainConfig(task="turn-valve", obs="points", segmenter=str(mine)), "test")
    assert env.reset(seed=0)[0]["part_present"].sum() > 0  # the given weights segment the valve
    with pytest.raises(FileNotFoundError, match="nowhere.pt"):
        make_env_for(TrainConfig(task="turn-valve", obs="points", segmenter="nowhere.pt"), "test")
    with pytest.raises(ValueError, match="learned-mask"):
        TrainConfig(obs="points-gt", segmenter="x.pt")
    with pytest.raises(ValueError, match="learned masks"):
        DistillConfig(teacher="t.pt", obs="points-gt", segmenter="x.pt")


def test_ship_seg_drops_the_optimiser_and_loads_as_a_segmenter(tmp_path):
    import torch

    from csac_arm.perception.loading import load_segmenter
    from csac_arm.perception.segmenter import PartSegmenter, SegmenterConfig
    from csac_arm.perception.train_seg import SegTrainConfig, save_checkpoint, ship_segmenter

    seg_cfg = SegmenterConfig(width=0.35, in_channels=4, decoder_channels=16)
    model = PartSegmenter(seg_cfg)
    opt = torch.optim.Adam(model.parameters())
    model(torch.zeros(1, 4, 144, 256)).sum().backward()
    opt.step()  # an optimiser with state, as train-seg leaves it
    save_checkpoint(tmp_path / "ck.pt", model, opt, 3, seg_cfg, SegTrainConfig(), [dict(epoch=3, loss=1.0)])
    res = ship_segmenter(tmp_path / "ck.pt", tmp_path / "ship.pt")
    assert res["epoch"] == 3 and (tmp_path / "ship.pt").stat().st_size < 0.6 * (tmp_path / "ck.pt").stat().st_size
    shipped = load_segmenter(tmp_path / "ship.pt")
    assert shipped.cfg.in_channels == 4
    for k, v in model.state_dict().items():
        torch.testing.assert_close(shipped.state_dict()[k], v)
    torch.save({"weights": 1}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not a train-seg checkpoint"):
        ship_segmenter(tmp_path / "other.pt", tmp_path / "x.pt")


def test_first_argmax_is_numpys_argmax_over_classes_ties_included():
    from csac_arm.perception.uncertainty import first_argmax

    gen = torch.Generator().manual_seed(0)
    probs = torch.softmax(torch.randn(6, 9, 11, generator=gen), 0)
    probs[:, 0, :3] = 1 / 6  # all tied: class 0
    probs[2:4, 1, 1], probs[[0, 1, 4, 5], 1, 1] = 0.3, 0.1  # tied 2 and 3: class 2
    np.testing.assert_array_equal(first_argmax(probs).numpy(), probs.numpy().argmax(axis=0))
    assert first_argmax(probs)[1, 1] == 2 and (first_argmax(probs)[0, :3] == 0).all()


def test_augment_keeps_input_zero_flips_odd_inputs_and_jitters_rgb_only():
    seg = UncertainSegmenter(PartSegmenter(SegmenterConfig(in_channels=4)), k=6, n_aug=3, jitter=0.1, seed=5)
    x = torch.rand(1, 4, 6, 8, generator=torch.Generator().manual_seed(1))
    xs, flips = seg.augment(x)
    assert flips.tolist() == [False, True, False]
    torch.testing.assert_close(xs[0], x[0], rtol=0, atol=0)
    gen = torch.Generator().manual_seed(5)  # the draws the segmenter makes: b then c, one per input
    b = 1 + 0.1 * (2 * torch.rand(3, generator=gen) - 1)
    c = 1 + 0.1 * (2 * torch.rand(3, generator=gen) - 1)
    mean = x[0, :3].mean()
    for a, src in ((1, x[0].flip(-1)), (2, x[0])):
        torch.testing.assert_close(xs[a, :3], (((src[:3] - mean) * c[a] + mean) * b[a]).clamp(0, 1))
        torch.testing.assert_close(xs[a, 3], src[3], rtol=0, atol=0)  # depth: flipped, never jittered
    assert not torch.equal(xs[2, :3], x[0, :3])
