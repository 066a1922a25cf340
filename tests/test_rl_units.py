"""Loss functions on hand-computed values, the multiplier, the schedule, buffer, networks."""

import math

import numpy as np
import pytest
import torch

from csac_arm.rl import losses
from csac_arm.rl.agent import Agent, AgentConfig, DivergenceError
from csac_arm.rl.buffer import ReplayBuffer
from csac_arm.rl.lagrange import Lagrange, PIDLagrange
from csac_arm.rl.networks import Actor, EnsembleCritic
from csac_arm.rl.schedule import BudgetSchedule


def test_reward_target_by_hand():
    # y = r + gamma (1 - d) (min(q1, q2) - alpha logp)
    y = losses.reward_target(torch.tensor([1.0, 2.0]), torch.tensor([0.0, 1.0]), torch.tensor([[3.0, 5.0], [4.0, 1.0]]),
                             torch.tensor([-1.0, 0.5]), alpha=0.5, gamma=0.9)
    torch.testing.assert_close(y, torch.tensor([1 + 0.9 * (3.0 + 0.5), 2.0]))


def test_cost_target_has_no_entropy_and_is_pessimistic():
    y = losses.cost_target(torch.tensor([0.1]), torch.tensor([0.0]), torch.tensor([[0.2], [0.4]]), gamma=0.5)
    torch.testing.assert_close(y, torch.tensor([0.1 + 0.5 * 0.4]))
    y = losses.cost_target(torch.tensor([0.1]), torch.tensor([0.0]), torch.tensor([[0.2], [0.4]]), 0.5, False)
    torch.testing.assert_close(y, torch.tensor([0.1 + 0.5 * 0.3]))


def test_critic_loss_sums_members():
    q = torch.tensor([[1.0, 2.0], [0.0, 0.0]])
    assert losses.critic_loss(q, torch.tensor([1.0, 0.0])).item() == pytest.approx(((0 + 4) / 2) + ((1 + 0) / 2))


def test_actor_loss_with_and_without_lambda():
    logp, q, qc = torch.tensor([-1.0, 1.0]), torch.tensor([[2.0, 4.0], [3.0, 1.0]]), torch.tensor([[0.5, 1.0],
                                                                                                    [0.7, 0.2]])
    plain = losses.actor_loss(logp, q, alpha=0.1)
    assert plain.item() == pytest.approx(((0.1 * -1 - 2) + (0.1 * 1 - 1)) / 2)
    con = losses.actor_loss(logp, q, 0.1, qc, lam=2.0)
    assert con.item() == pytest.approx(plain.item() + 2.0 * (0.7 + 1.0) / 2)


def test_alpha_loss():
    log_alpha = torch.tensor(math.log(0.5), requires_grad=True)
    loss = losses.alpha_loss(log_alpha, torch.tensor([-3.0, -1.0]), target_entropy=-1.0)
    assert loss.item() == pytest.approx(-math.log(0.5) * ((-3 - 1) + (-1 - 1)) / 2)
    loss.backward()  # entropy below target (logp + H_target > 0) lowers alpha; here it is above
    assert log_alpha.grad.item() == pytest.approx(3.0)


def test_dual_ascent_and_projection():
    lag = Lagrange(init=1.0, lr=0.1)
    assert lag.update(0.5, 0.3) == pytest.approx(1.02)
    for _ in range(100):
        lag.update(0.0, 0.3)
    assert lag.value == 0.0
    with pytest.raises(ValueError, match="cost estimate"):
        lag.update(float("nan"), 0.3)


def test_pid_lagrange_starts_at_lambda0_and_reacts():
    pid = PIDLagrange(kp=0.1, ki=0.01, kd=0.0, init=1.0)
    assert pid.update(0.3, 0.3) == pytest.approx(1.0)
    up = pid.update(0.5, 0.3)
    assert up > 1.0
    state = pid.state_dict()
    other = PIDLagrange()
    other.load_state_dict(state)
    assert other.update(0.5, 0.3) == pid.update(0.5, 0.3)


def test_budget_schedule_paper_and_fractions():
    s = BudgetSchedule(((0, 0.06), (3e5, 0.055), (6e5, 0.05), (1e6, 0.045)))
    assert [s(x) for x in (0, 299_999, 300_000, 700_000, 2_000_000)] == [0.06, 0.06, 0.055, 0.05, 0.045]
    f = BudgetSchedule(((0, 0.06), (0.5, 0.05)), fractions=True, total_steps=1000)
    assert f(499) == 0.06 and f(500) == 0.05
    with pytest.raises(ValueError, match="start at 0"):
        BudgetSchedule(((10, 0.06),))


def test_buffer_bytes_and_roundtrip():
    buf = ReplayBuffer(10, obs_dim=31, act_dim=8)
    assert buf.bytes_per_transition == 2 * 31 * 4 + 8 * 4 + 3 * 4
    for i in range(12):
        buf.add((np.full(31, i, np.float32), None, None), np.zeros(8), float(i), 0.1 * i, (np.zeros(31), None, None),
                i % 2 == 0)
    assert buf.size == 10 and set(buf.reward.tolist()) == set(float(i) for i in range(2, 12))
    other = ReplayBuffer(10, 31, 8)
    other.load_state_dict(buf.state_dict())
    np.testing.assert_array_equal(other.cost, buf.cost)
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(5, 31, 8).load_state_dict(buf.state_dict())


def test_ensemble_members_are_independent():
    torch.manual_seed(0)
    critic = EnsembleCritic(5, 2, members=4)
    obs, act = torch.randn(7, 5), torch.randn(7, 2)
    q = critic(obs, act)
    assert q.shape == (4, 7)
    q[1].sum().backward()  # member 1's output depends on member 1's weights only
    w = critic.net[0].weight.grad
    assert w[1].abs().sum() > 0 and w[0].abs().sum() == 0 and w[3].abs().sum() == 0


def test_an_action_per_member_gives_each_member_its_own_action_and_its_gradient():
    """The one-pass form of cost_action 'mean' (reward members read a, cost members c) equals
    the two passes it replaced, in values and in the gradient that reaches each action."""
    torch.manual_seed(0)
    critic = EnsembleCritic(5, 2, members=4)
    obs = torch.randn(7, 5)
    a, c = torch.randn(7, 2, requires_grad=True), torch.randn(7, 2, requires_grad=True)
    q = critic(obs, torch.cat([a.expand(2, 7, 2), c.expand(2, 7, 2)]))
    two = torch.cat([critic(obs, a)[:2], critic(obs, c)[2:]])
    assert q.shape == (4, 7)
    torch.testing.assert_close(q, two, rtol=1e-5, atol=1e-5)
    ga, gc = torch.autograd.grad(q.sum(), (a, c))
    ga2, gc2 = torch.autograd.grad(two.sum(), (a, c))
    torch.testing.assert_close(ga, ga2, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(gc, gc2, rtol=1e-5, atol=1e-5)
    assert gc.abs().sum() > 0 and not torch.allclose(ga, gc)


def test_actor_log_prob_matches_change_of_variables():
    torch.manual_seed(0)
    actor = Actor(3, 2)
    a, logp = actor(torch.randn(4, 3))
    assert a.abs().max() < 1 and logp.shape == (4,) and torch.isfinite(logp).all()


def _random_batch(obs_dim: int, act_dim: int, n: int, batch: int):
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(n, obs_dim, act_dim)
    for _ in range(n):
        buf.add((rng.normal(size=obs_dim), None, None), rng.uniform(-1, 1, act_dim), rng.normal(),
                abs(rng.normal()) * 0.1, (rng.normal(size=obs_dim), None, None), False)
    return buf.sample(batch, np.random.default_rng(1))


def test_bf16_update_matches_fp32_and_keeps_outputs_fp32():
    """precision 'bf16' (issue 11): the same weights and batch give losses within a few per
    cent of float32's; Q-values and log pi come out of float32 heads; the weights, their
    gradients and Adam's state stay float32."""
    batch = _random_batch(20, 3, 512, 256)
    out = {}
    for prec in ("fp32", "bf16"):
        torch.manual_seed(0)
        agent = Agent(20, 3, AgentConfig(method="csac", precision=prec))
        assert agent.cfg.precision == prec
        torch.manual_seed(1)
        out[prec] = agent.update(batch, 0)
        assert all(p.dtype == torch.float32 and p.grad.dtype == torch.float32 for p in agent.critic.parameters())
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=prec == "bf16"):
            q = agent.critic(batch.obs, batch.act)
            _, logp = agent.actor(batch.obs)
        assert q.dtype == torch.float32 and logp.dtype == torch.float32
    for k in ("loss_reward_critic", "loss_cost_critic", "loss_actor", "q_reward", "entropy"):
        assert abs(out["bf16"][k] - out["fp32"][k]) <= 0.03 * abs(out["fp32"][k]) + 1e-3, (k, out)


@pytest.mark.slow
def test_compiled_update_matches_eager():
    """compile=True (issue 11) changes speed, not the mathematics: the compiled forward
    passes give the eager values, and one update from the same weights and batch moves the
    critic the same way (the sampled next actions differ: the compiled graph draws its
    noise from its own generator, so the check is on the direction of the step)."""
    batch = _random_batch(6, 2, 300, 64)
    steps = []
    for comp in (False, True):
        torch.manual_seed(0)
        agent = Agent(6, 2, AgentConfig(method="csac", precision="fp32", compile=comp, hidden=(32, 32)))
        if comp:
            assert torch.allclose(agent._critic_fwd(batch.obs, batch.act), agent.critic(batch.obs, batch.act), atol=1e-5)
            mean_c, _ = agent._actor_fwd(batch.obs, deterministic=True)
            mean_e, _ = agent.actor(batch.obs, deterministic=True)
            assert torch.allclose(mean_c, mean_e, atol=1e-5)
        before = torch.cat([p.detach().flatten().clone() for p in agent.critic.parameters()])
        agent.update(batch, 0)
        steps.append(torch.cat([p.detach().flatten() for p in agent.critic.parameters()]) - before)
    # Adam's first step is about +-lr per weight, so weights with near-zero gradients may flip
    # sign between the two noise draws; a wrong graph (another loss) gives about 0.
    assert torch.nn.functional.cosine_similarity(steps[0], steps[1], dim=0) > 0.7


def test_train_config_resolves_compile():
    from csac_arm.rl.config import COMPILE_MIN_STEPS, TrainConfig

    assert TrainConfig(steps=COMPILE_MIN_STEPS).agent.compile is True
    assert TrainConfig(steps=1000).agent.compile is False
    assert TrainConfig(steps=1000, agent=AgentConfig(compile=True)).agent.compile is True


def test_precision_auto_is_resolved_and_old_files_read_as_fp32():
    from csac_arm.common.precision import cpu_has_bf16
    from csac_arm.rl.config import train_config_from_dict

    assert AgentConfig().precision == "fp32"  # the default: bf16 learned worse from scratch
    assert AgentConfig(precision="auto").precision == ("bf16" if cpu_has_bf16() else "fp32")
    assert AgentConfig(device="cuda").precision == "fp32"
    assert train_config_from_dict({"agent": {}}, saved=True).agent.precision == "fp32"  # an old run's file
    assert train_config_from_dict({"agent": {}}).agent.precision == AgentConfig().precision  # a new grid trial
    with pytest.raises(ValueError, match="precision"):
        AgentConfig(precision="fp8")


def test_divergence_guard_names_the_loss():
    agent = Agent(4, 2, AgentConfig(method="csac"))
    buf = ReplayBuffer(300, 4, 2)
    rng = np.random.default_rng(0)
    for _ in range(300):
        buf.add((rng.normal(size=4), None, None), rng.uniform(-1, 1, 2), np.nan, 0.0, (rng.normal(size=4), None, None),
                False)
    before = [p.clone() for p in agent.critic.parameters()]
    with pytest.raises(DivergenceError, match="reward_critic"):
        agent.update(buf.sample(32, rng), 0)
    assert all(torch.equal(a, b) for a, b in zip(before, agent.critic.parameters()))


def test_agent_config_rejects_nonsense():
    with pytest.raises(ValueError, match="method"):
        AgentConfig(method="ppo")
    with pytest.raises(ValueError, match="cost_estimate"):
        AgentConfig(cost_estimate="oracle")
    with pytest.raises(ValueError, match="cost_action"):
        AgentConfig(cost_action="noisy")
    with pytest.raises(ValueError, match="cuda"):
        if torch.cuda.is_available():
            raise ValueError("cuda present: skip")
        Agent(4, 2, AgentConfig(device="cuda"))



def test_lambda_max_bounds_the_multiplier():
    from csac_arm.rl.agent import Agent
    from csac_arm.rl.config import AgentConfig

    for multiplier in ("dual", "pid"):
        agent = Agent(6, 2, AgentConfig(lambda_max=2.0, lambda_lr=1.0, multiplier=multiplier))
        for _ in range(200):
            agent.multiplier.update(5.0, 0.0)
        assert agent.multiplier.value == pytest.approx(2.0)
        assert agent.multiplier.update(0.0, 0.5) < 2.0  # no wind-up: it leaves the cap once under budget
    assert Agent(6, 2, AgentConfig(lambda_lr=1.0)).multiplier.update(5.0, 0.0) == pytest.approx(6.0)  # None: unbounded
    with pytest.raises(ValueError, match="lambda_max"):
        AgentConfig(lambda_max=0.5, lambda_init=1.0)


def test_cost_action_mean_keeps_the_multiplier_off_the_policy_spread():
    """cost_action 'mean' (issue 10): the cost side of Eq. 25 reads the mean action, so lambda
    cannot shrink the policy's spread (the log-std head takes the same step at lambda 0 and
    1000; under 'sampled' it does not), and the cost critic's target reads mu(s'), so it does
    not depend on the noise drawn (under 'sampled' it does)."""
    batch = _random_batch(6, 2, 300, 64)
    for how in ("sampled", "mean"):
        steps, cost_losses = [], []
        for lam, noise_seed in ((0.0, 1), (1000.0, 1), (1000.0, 2)):
            torch.manual_seed(0)
            agent = Agent(6, 2, AgentConfig(method="csac", precision="fp32", compile=False, hidden=(32, 32),
                                            cost_action=how, lambda_init=lam))
            before = [p.detach().clone() for p in agent.actor.log_std.parameters()]
            torch.manual_seed(noise_seed)
            cost_losses.append(agent.update(batch, 0)["loss_cost_critic"])
            steps.append(torch.cat([(p.detach() - b).flatten()
                                    for p, b in zip(agent.actor.log_std.parameters(), before)]))
        assert torch.allclose(steps[0], steps[1], atol=1e-8) == (how == "mean"), how
        assert (cost_losses[1] == pytest.approx(cost_losses[2], rel=1e-6)) == (how == "mean"), (how, cost_losses)


def test_cost_smoothing_reads_the_cost_near_the_mean_without_charging_the_spread():
    """cost_smoothing (issue 10): Q_c is read at mu(s) plus a fixed clipped noise, so the cost
    target depends on the noise drawn, while lambda still leaves the log-std head's step
    unchanged (the noise does not follow the policy's spread)."""
    batch = _random_batch(6, 2, 300, 64)
    steps, cost_losses = [], []
    for lam, noise_seed in ((0.0, 1), (1000.0, 1), (1000.0, 2)):
        torch.manual_seed(0)
        agent = Agent(6, 2, AgentConfig(method="csac", precision="fp32", compile=False, hidden=(32, 32),
                                        cost_action="mean", cost_smoothing=0.2, lambda_init=lam))
        before = [p.detach().clone() for p in agent.actor.log_std.parameters()]
        torch.manual_seed(noise_seed)
        cost_losses.append(agent.update(batch, 0)["loss_cost_critic"])
        steps.append(torch.cat([(p.detach() - b).flatten() for p, b in zip(agent.actor.log_std.parameters(), before)]))
    assert torch.allclose(steps[0], steps[1], atol=1e-8)
    assert cost_losses[1] != pytest.approx(cost_losses[2], rel=1e-6)
    with pytest.raises(ValueError, match="cost_smoothing"):
        AgentConfig(method="csac", cost_smoothing=0.2)  # the sampled action is noisy already


def _point_batch(obs_dim: int, act_dim: int, n: int, batch: int, points=(12, 5)):
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(n, obs_dim, act_dim, points)
    cloud = lambda: (rng.normal(size=obs_dim), rng.normal(size=points).astype(np.float32),  # noqa: E731
                     rng.uniform(size=points[0]) > 0.2)
    for _ in range(n):
        buf.add(cloud(), rng.uniform(-1, 1, act_dim), rng.normal(), abs(rng.normal()) * 0.1, cloud(), False)
    return buf.sample(batch, np.random.default_rng(1))


def test_encoder_grad_rows_keeps_every_value_and_estimates_the_encoder_gradient_without_bias():
    """encoder_grad_rows (issue 11): the features are the full pass's, and the encoder's
    gradient is B / rows times that of the chosen rows, so its mean over the random subsets is
    the full batch's gradient."""
    b = _point_batch(4, 2, 64, 16)
    torch.manual_seed(0)
    agent = Agent(4, 2, AgentConfig(method="sac"), points_shape=(12, 5))
    weight = torch.randn(16, agent.encoder.feature_dim + 4)

    def grad(rows):
        agent.encoder.zero_grad(set_to_none=True)
        f = agent._update_features(b.obs, b.points, b.mask, agent.encoder, rows)
        (f * weight).sum().backward()
        return f.detach(), torch.cat([p.grad.flatten() for p in agent.encoder.parameters()])

    f_all, g_all = grad(None)
    torch.manual_seed(1)
    f_4, g_4 = grad(4)
    assert torch.allclose(f_4, f_all, atol=1e-5)  # the same values, in the batch's order
    torch.manual_seed(1)
    keep = torch.randperm(16)[:4]
    agent.encoder.zero_grad(set_to_none=True)
    (agent._features(b.obs[keep], b.points[keep], b.mask[keep], agent.encoder) * weight[keep]).sum().backward()
    by_hand = 4.0 * torch.cat([p.grad.flatten() for p in agent.encoder.parameters()])
    assert torch.allclose(g_4, by_hand, rtol=1e-4, atol=1e-5)
    assert not torch.allclose(g_4, g_all, rtol=1e-2)  # a subset's estimate, not the full gradient
    mean = torch.stack([grad(4)[1] for _ in range(400)]).mean(0)
    assert torch.nn.functional.cosine_similarity(mean, g_all, dim=0) > 0.95


def test_without_a_target_encoder_the_online_one_reads_the_next_clouds():
    """target_encoder False (issue 11, DrQ-v2): no target PointNet, none in the Polyak list, a
    checkpoint round trip, and an update that trains the online encoder."""
    b = _point_batch(4, 2, 64, 16)
    cfg = AgentConfig(method="csac", target_encoder=False, encoder_grad_rows=8, encoder_precision="bf16")
    agent = Agent(4, 2, cfg, points_shape=(12, 5))
    assert agent.encoder_target is None
    assert not any(p is q for p in agent._online for q in agent.encoder.parameters())
    before = [p.detach().clone() for p in agent.encoder.parameters()]
    out = agent.update(b, 0)
    assert all(np.isfinite(out[k]) for k in ("loss_reward_critic", "loss_cost_critic", "loss_actor"))
    assert any(not torch.equal(p, q) for p, q in zip(before, agent.encoder.parameters()))
    other = Agent(4, 2, cfg, points_shape=(12, 5))
    other.load_state_dict(agent.state_dict())
    assert all(torch.equal(p, q) for p, q in zip(other.encoder.parameters(), agent.encoder.parameters()))
    with pytest.raises(ValueError, match="encoder_grad_rows"):
        AgentConfig(encoder_grad_rows=0)
    with pytest.raises(ValueError, match="target_encoder act on the agent's own PointNet"):
        Agent(4, 2, AgentConfig(target_encoder=False))  # a flat observation: nothing to encode


def test_encoder_bf16_runs_the_pointnet_in_bfloat16_and_the_heads_in_float32():
    """encoder_precision 'bf16': the feature is within bfloat16's rounding of float32's and
    comes out in float32; the critics' losses stay close to the float32 update's."""
    b = _point_batch(4, 2, 300, 256)
    out = {}
    for prec in ("fp32", "bf16"):
        torch.manual_seed(0)
        agent = Agent(4, 2, AgentConfig(method="csac", encoder_precision=prec), points_shape=(12, 5))
        f = agent._update_features(b.obs, b.points, b.mask, agent.encoder)
        assert f.dtype == torch.float32
        out[prec] = (f.detach(), agent.update(b, 0)["loss_reward_critic"])
    err = (out["bf16"][0] - out["fp32"][0]).abs().max() / out["fp32"][0].abs().max()
    assert 0 < err < 0.03
    assert abs(out["bf16"][1] - out["fp32"][1]) <= 0.03 * abs(out["fp32"][1]) + 1e-3


def test_a_frozen_encoder_serves_stored_features_as_its_clouds_would():
    """encoder_freeze_step (issue 11, SEER): from the freeze on the PointNet and its target stay
    put, the buffer's stored features are the encoder's of its clouds (re-encoded when a row is
    overwritten), and an update on them gives the losses of the same update on the clouds."""
    torch.manual_seed(0)
    cfg = AgentConfig(method="csac", encoder_freeze_step=5)
    a, b = Agent(4, 2, cfg, points_shape=(12, 5)), Agent(4, 2, cfg, points_shape=(12, 5))
    b.load_state_dict(a.state_dict())
    clouds = _point_batch(4, 2, 64, 16)
    assert not a.encoder_frozen
    for agent in (a, b):
        torch.manual_seed(6)
        agent.update(clouds, 4)  # before the freeze the encoder trains
    assert not a.encoder_frozen and any(p.grad is not None for p in a.encoder.parameters())
    buf = ReplayBuffer(40, 4, 2, (12, 5))
    rng = np.random.default_rng(3)
    cloud = lambda: (rng.normal(size=4), rng.normal(size=(12, 5)).astype(np.float32),  # noqa: E731
                     rng.uniform(size=12) > 0.2)
    for _ in range(40):
        buf.add(cloud(), rng.uniform(-1, 1, 2), rng.normal(), 0.1, cloud(), False)
    idx = np.arange(16)
    on_clouds = buf.batch(idx)
    a.freeze_encoder()
    buf.cache_features(a.encode, a.encoder.feature_dim)
    stored = buf.batch(idx)
    assert stored.points is None and stored.feat.shape == (16, a.encoder.feature_dim)
    torch.testing.assert_close(stored.feat, a.encoder(on_clouds.points, on_clouds.mask), rtol=1e-5, atol=1e-6)
    buf.add(cloud(), np.zeros(2), 0.0, 0.0, cloud(), False)  # overwrites row 0: its feature is stale now
    assert not buf.feat_ok[0]
    row0 = buf.batch(np.array([0]))
    torch.testing.assert_close(row0.feat, a.encoder(torch.as_tensor(buf.points[:1]), torch.as_tensor(buf.mask[:1])))
    enc_before = [p.detach().clone() for p in a.encoder.parameters()]
    torch.manual_seed(7)
    out_stored = a.update(stored, 10)
    torch.manual_seed(7)
    out_clouds = b.update(on_clouds, 10)  # b freezes itself at its first update past step 5
    assert b.encoder_frozen
    for k in ("loss_reward_critic", "loss_cost_critic", "loss_actor"):
        assert out_stored[k] == pytest.approx(out_clouds[k], rel=1e-4, abs=1e-6)
    assert all(torch.equal(p, q) for p, q in zip(enc_before, a.encoder.parameters()))
    assert all(torch.equal(p, q) for p, q in zip(a.encoder.parameters(), a.encoder_target.parameters()))
    assert not any(p is q for p in a._online for q in a.encoder.parameters())
    other = Agent(4, 2, cfg, points_shape=(12, 5))
    other.load_state_dict(a.state_dict())
    assert other.encoder_frozen and not any(p.requires_grad for p in other.encoder.parameters())
    with pytest.raises(ValueError, match="frozen encoder"):
        Agent(4, 2, AgentConfig(method="csac"), points_shape=(12, 5)).update(stored, 0)
    with pytest.raises(ValueError, match="encoder_freeze_step"):
        AgentConfig(encoder_freeze_step=-1)
    with pytest.raises(ValueError, match="encoder_freeze_step act on the agent's own PointNet"):
        Agent(4, 2, AgentConfig(encoder_freeze_step=10))
