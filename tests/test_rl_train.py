"""Training runs end to end, checkpoints resume exactly, bad checkpoints fail clearly."""

import numpy as np
import pytest
import torch

from csac_arm.rl.agent import AgentConfig
from csac_arm.rl.config import TrainConfig
from csac_arm.rl.trainer import Trainer


def tiny(task="open-drawer", obs="state", method="csac", steps=300, **kw):
    kw.setdefault("eval_every", 0)
    return TrainConfig(task=task, obs=obs, steps=steps, start_steps=100, update_after=100, batch_size=64,
                       checkpoint_every=100, **kw, agent=AgentConfig(method=method, hidden=(64, 64)))


def test_resume_gives_the_same_numbers(tmp_path):
    full = Trainer(tiny(steps=300), tmp_path / "full", progress=False)
    full.train()
    part = Trainer(tiny(steps=300), tmp_path / "part", progress=False)
    assert part.train(stop_after=250)["interrupted"]  # last checkpoint: the episode end at step 200
    resumed = Trainer(tiny(steps=300), tmp_path / "part", progress=False)
    assert resumed.step == 200
    saved = torch.load(tmp_path / "part" / "checkpoint.pt", map_location="cpu", weights_only=False)
    assert saved["next_ckpt"] == 300  # the threshold after the saved one, so the resumed run does not save at once
    resumed.train()
    for a, b in zip(full.agent.actor.parameters(), resumed.agent.actor.parameters()):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert full.agent.lam == resumed.agent.lam
    assert [r["ret"] for r in full.rows] == [r["ret"] for r in resumed.rows]
    drop = lambda rows: [{k: v for k, v in r.items() if k not in ("updates_per_s", "wall_s")} for r in rows]  # noqa: E731  (timing)
    assert drop(full.rows) == drop(resumed.rows)


def test_corrupt_or_mismatched_checkpoint(tmp_path):
    Trainer(tiny(steps=200), tmp_path / "run", progress=False).train()
    with pytest.raises(ValueError, match="another config"):
        Trainer(tiny(steps=200, seed=1), tmp_path / "run", progress=False)
    (tmp_path / "run" / "checkpoint.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="corrupt"):
        Trainer(tiny(steps=200), tmp_path / "run", progress=False)


def test_keep_best_keeps_the_best_validation_policy(tmp_path):
    from csac_arm.rl.checkpoint import load_agent, load_checkpoint

    with pytest.raises(ValueError, match="keep_best"):
        tiny(keep_best=True, eval_every=100, eval_split="test")  # selecting on the test ids: refused
    t = Trainer(tiny(steps=300, keep_best=True, eval_every=100, eval_episodes=2, eval_split="sample"), tmp_path / "r",
                progress=False)
    t.train()
    evals = [r for r in t.rows if r["kind"] == "eval"]
    best = max(evals, key=lambda r: (r["eval_success_rate"], -r["eval_energy"]))  # first of equals wins
    saved = load_checkpoint(tmp_path / "r" / "best.pt")
    assert saved["provenance"]["step"] == best["step"] == t.best[2]
    assert saved["provenance"]["validation"]["energy"] == best["eval_energy"]
    _, agent = load_agent(tmp_path / "r" / "best.pt")
    assert agent.act(np.zeros(agent.obs_dim, np.float32), deterministic=True).shape == (8,)


def test_keep_best_confirms_candidates_on_further_episodes(tmp_path):
    """confirm_episodes: a policy that passes the periodic screen is scored on both sets
    together, and best.pt is the best pooled score, not the luckiest periodic one."""
    from csac_arm.rl.checkpoint import load_checkpoint

    with pytest.raises(ValueError, match="confirm_episodes"):
        tiny(eval_every=100, eval_split="sample", confirm_episodes=2)  # without keep_best
    t = Trainer(tiny(steps=400, keep_best=True, eval_every=100, eval_episodes=2, eval_split="sample",
                     confirm_episodes=3), tmp_path / "r", progress=False)
    t.train()
    evals = [r for r in t.rows if r["kind"] == "eval"]
    confirmed = [r for r in evals if "confirm_success_rate" in r]
    assert confirmed and confirmed[0] is evals[0]  # the first evaluation has nothing to beat
    best = None
    for r in evals:  # replay the rule on the logged figures
        periodic = (r["eval_success_rate"], -r["eval_energy"])
        if best is not None and periodic <= best[:2]:
            assert "confirm_success_rate" not in r  # failed the screen: not re-measured
            continue
        assert r["pooled_energy"] == pytest.approx((2 * r["eval_energy"] + 3 * r["confirm_energy"]) / 5)
        pooled = (r["pooled_success_rate"], -r["pooled_energy"])
        if best is None or pooled > best[:2]:
            best = (*pooled, r["step"])
            assert r["best_step"] == r["step"]
    saved = load_checkpoint(tmp_path / "r" / "best.pt")["provenance"]
    assert saved["step"] == best[2] == t.best[2]
    assert saved["validation"]["pooled"]["energy"] == pytest.approx(-best[1])
    assert saved["validation"]["confirmation"]["success_rate"] in (0.0, 1 / 3, 2 / 3, 1.0)


def test_a_run_from_before_newer_fields_resumes(tmp_path):
    """A run folder whose config.json and checkpoint predate fields added since (here
    keep_best, precision, compile) resumes; a changed value of an old field is refused."""
    import json

    cfg = tiny(steps=300)
    part = Trainer(cfg, tmp_path / "r", progress=False)
    part.train(stop_after=150)
    saved = json.loads((tmp_path / "r" / "config.json").read_text())
    del saved["config"]["keep_best"], saved["config"]["agent"]["compile"], saved["config"]["agent"]["lambda_max"]
    (tmp_path / "r" / "config.json").write_text(json.dumps(saved))
    state = torch.load(tmp_path / "r" / "checkpoint.pt", weights_only=False)
    del state["agent"]["config"]["compile"], state["agent"]["config"]["lambda_max"]
    torch.save(state, tmp_path / "r" / "checkpoint.pt")
    resumed = Trainer(tiny(steps=300), tmp_path / "r", progress=False)
    assert resumed.step == 100  # the last checkpoint: the episode end at step 100
    assert json.loads((tmp_path / "r" / "config.json").read_text())["git_commit"] == saved["git_commit"]
    with pytest.raises(ValueError, match="another config.*buffer_size"):
        Trainer(tiny(steps=300, buffer_size=5000), tmp_path / "r", progress=False)
    # a field the saved run predates reads as that run had it: version 1's observation
    del saved["config"]["obs_version"]
    (tmp_path / "r" / "config.json").write_text(json.dumps(saved))
    with pytest.raises(ValueError, match="another config.*obs_version"):
        Trainer(tiny(steps=300), tmp_path / "r", progress=False)


def test_run_folder_has_config_commit_and_logs(tmp_path):
    import json

    Trainer(tiny(method="sac-penalty", steps=200), tmp_path / "r", progress=False).train()
    saved = json.loads((tmp_path / "r" / "config.json").read_text())
    assert saved["config"]["agent"]["method"] == "sac-penalty" and len(saved["git_commit"]) >= 7
    header = (tmp_path / "r" / "progress.csv").read_text().splitlines()[0].split(",")
    for col in ("ret", "ep_cost", "ep_energy", "success", "lam", "theta", "alpha", "loss_actor",
                "loss_reward_critic", "loss_cost_critic", "updates_per_s"):
        assert col in header
    assert any((tmp_path / "r" / "tb").iterdir())


@pytest.mark.slow
@pytest.mark.parametrize("task", ["open-door", "open-drawer", "turn-valve"])
@pytest.mark.parametrize("obs", ["state", "points-gt", "points"])
def test_csac_smoke(tmp_path, task, obs):
    trainer = Trainer(tiny(task=task, obs=obs, steps=250), tmp_path / "run", progress=False)
    res = trainer.train()
    assert res["step"] == 250 and (tmp_path / "run" / "checkpoint.pt").exists()
    train_rows = [r for r in res["rows"] if r["kind"] == "train"]
    assert train_rows and all(np.isfinite(r["ret"]) and r["ep_cost"] >= 0 for r in train_rows)
    assert np.isfinite(trainer.agent.lam)


def test_deterministic_episodes_feed_the_multiplier(tmp_path):
    """cost_estimate 'deterministic': every 4th training episode acts with the mean action
    and its per-step cost (not the exploring episodes') is the multiplier's J_c."""
    cfg = TrainConfig(
        task="open-drawer", steps=400, start_steps=100, update_after=100, batch_size=64, eval_every=0,
        checkpoint_every=100, agent=AgentConfig(hidden=(64, 64), cost_estimate="deterministic"))
    assert cfg.deterministic_every == 4  # derived from the cost estimate
    trainer = Trainer(cfg, tmp_path / "run", progress=False)
    trainer.train()
    flags = [r["deterministic"] for r in trainer.rows if r["kind"] == "train"]
    assert flags == [0.0, 0.0, 0.0, 1.0]
    det_row = [r for r in trainer.rows if r["kind"] == "train"][3]
    assert trainer.agent.deterministic_cost == pytest.approx(det_row["ep_cost_per_step"])
    with pytest.raises(ValueError, match="deterministic episodes"):
        TrainConfig(deterministic_every=0, agent=AgentConfig(cost_estimate="deterministic"))


@pytest.mark.parametrize("unit", ["step", "horizon"])
def test_budget_unit_sets_what_the_multiplier_reads(tmp_path, unit):
    """A 25-step successful episode of cost 5 in a 100-step horizon: J_c is 0.2 per executed
    step, 0.05 per horizon step (the 75 steps after success count at zero cost)."""
    from csac_arm.common.episodes import EpisodeStats

    cfg = TrainConfig(task="open-drawer", steps=10, eval_every=0, checkpoint_every=100,
                      agent=AgentConfig(hidden=(16, 16), cost_estimate="deterministic", budget_unit=unit))
    trainer = Trainer(cfg, tmp_path / "run", progress=False)
    assert trainer.horizon == 100

    class Bar:
        def set_postfix(self, **kw):
            pass

    ep = EpisodeStats(cost=5.0, steps=25, success=True, steps_to_success=25)
    trainer._end_episode(ep, {}, 0.0, Bar(), deterministic=True)
    assert trainer.agent.deterministic_cost == pytest.approx(0.2 if unit == "step" else 0.05)
    row = trainer.rows[-1]
    assert row["ep_cost_per_step"] == pytest.approx(0.2) and row["ep_cost_per_horizon_step"] == pytest.approx(0.05)
    with pytest.raises(ValueError, match="budget_unit 'horizon' counts whole episodes"):
        AgentConfig(budget_unit="horizon", cost_estimate="batch")
    with pytest.raises(ValueError, match="unknown budget_unit"):
        AgentConfig(budget_unit="episode")


def test_an_extended_run_resumes_with_its_schedule_in_the_same_env_steps(tmp_path):
    """rl.extend: a finished run continued to more steps in a new folder; the fractional
    budget schedule changes theta at the same env steps as the original run's."""
    import json
    from dataclasses import replace

    from csac_arm.rl.extend import extend_run
    from csac_arm.rl.schedule import BudgetSchedule

    budget = ((0.0, 0.2), (0.5, 0.1))
    cfg = tiny(steps=100)
    cfg = replace(cfg, agent=replace(cfg.agent, budget=budget, budget_in_fractions=True))
    Trainer(cfg, tmp_path / "a", progress=False).train()
    with pytest.raises(ValueError, match="another config"):
        Trainer(replace(cfg, steps=200), tmp_path / "a", progress=False)  # the guard extend_run goes through
    new = extend_run(tmp_path / "a", tmp_path / "b", 200)
    assert new["steps"] == 200 and new["agent"]["budget"] == [[0.0, 0.2], [0.25, 0.1]]
    longer = replace(cfg, steps=200, agent=replace(cfg.agent, budget=((0.0, 0.2), (0.25, 0.1))))
    resumed = Trainer(longer, tmp_path / "b", progress=False)
    assert resumed.step == 100
    old = BudgetSchedule(budget, fractions=True, total_steps=100)
    assert [resumed.agent.budget(s) for s in (0, 49, 50, 199)] == [old(0), old(49), old(50), 0.1] == [0.2, 0.2, 0.1, 0.1]
    resumed.train()
    assert resumed.step == 200
    assert json.loads((tmp_path / "b" / "config.json").read_text())["extended_from"]["at_step"] == 100
    with pytest.raises(FileExistsError):
        extend_run(tmp_path / "a", tmp_path / "b", 200)
    with pytest.raises(ValueError, match="must exceed"):
        extend_run(tmp_path / "a", tmp_path / "c", 100)


def test_an_extended_run_does_not_evaluate_or_save_again_at_its_first_episode_end(tmp_path):
    """The final evaluation and save move both schedules past the last step: the extension's
    next evaluation and checkpoint fall at the following multiples."""
    from dataclasses import replace

    from csac_arm.rl.extend import extend_run

    cfg = tiny(steps=100, eval_every=50, eval_episodes=1, eval_split="sample")
    Trainer(cfg, tmp_path / "a", progress=False).train()
    saved = torch.load(tmp_path / "a" / "checkpoint.pt", map_location="cpu", weights_only=False)
    assert (saved["next_eval"], saved["next_ckpt"]) == (150, 200)
    extend_run(tmp_path / "a", tmp_path / "b", 200)
    longer = Trainer(replace(cfg, steps=200), tmp_path / "b", progress=False)
    longer.train()
    evals = [r["step"] for r in longer.rows if r["kind"] == "eval"]  # the first run's rows included
    assert evals[:2] == [0, 100] and min(evals[2:]) >= 150 and evals[-1] == 200, evals


def test_a_fork_from_a_snapshot_equals_the_variant_trained_from_the_start(tmp_path):
    """snapshot_every keeps checkpoint-<step>.pt; rl.extend.fork_run resumes one under a budget
    that changes only after it, and gives the numbers of that budget's run from step 0."""
    import json
    from dataclasses import replace

    from csac_arm.rl.extend import fork_run

    with pytest.raises(ValueError, match="multiple of checkpoint_every"):
        tiny(snapshot_every=150)
    base = tiny(steps=400, snapshot_every=200)
    run = replace(base, agent=replace(base.agent, budget=((0.0, 0.2), (300.0, 0.1))))
    Trainer(run, tmp_path / "a", progress=False).train()
    assert sorted(p.name for p in (tmp_path / "a").glob("checkpoint-*.pt")) == ["checkpoint-200.pt", "checkpoint-400.pt"]
    Trainer(replace(run, snapshot_every=0), tmp_path / "a", progress=False)  # not binding: resumes
    variant = replace(base, snapshot_every=0, agent=replace(base.agent, budget=((0.0, 0.2), (300.0, 0.05))))
    ref = Trainer(variant, tmp_path / "ref", progress=False)
    ref.train()
    with pytest.raises(ValueError, match="only after it"):
        fork_run(tmp_path / "a" / "checkpoint-200.pt", tmp_path / "bad", budget=[[0, 0.2], [150, 0.05]])
    with pytest.raises(ValueError, match="fork_run: --steps 300 must exceed the run's 400"):
        fork_run(tmp_path / "a" / "checkpoint-200.pt", tmp_path / "bad", steps=300)
    cfg = fork_run(tmp_path / "a" / "checkpoint-200.pt", tmp_path / "b", budget=[[0, 0.2], [300, 0.05]])
    assert cfg["agent"]["budget"] == [[0.0, 0.2], [300.0, 0.05]]
    forked = Trainer(variant, tmp_path / "b", progress=False)
    assert forked.step == 200
    forked.train()
    for a, b in zip(ref.agent.actor.parameters(), forked.agent.actor.parameters()):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert ref.agent.lam == forked.agent.lam
    assert [r["ret"] for r in ref.rows] == [r["ret"] for r in forked.rows]
    meta = json.loads((tmp_path / "b" / "config.json").read_text())["forked_from"]
    assert meta["at_step"] == 200 and meta["budget"] == [[0.0, 0.2], [300.0, 0.1]]


def test_a_point_run_resumes_exactly_after_its_encoder_froze(tmp_path):
    """encoder_freeze_step (SEER): the run freezes its PointNet at the step, its buffer serves
    stored features from then on, and a run interrupted after the freeze resumes to the same
    numbers (the stored features travel in the checkpoint)."""
    cfg = lambda: TrainConfig(task="open-drawer", obs="points-gt", steps=300, start_steps=100, update_after=100,  # noqa: E731
                              batch_size=32, checkpoint_every=100, eval_every=0,
                              agent=AgentConfig(method="csac", hidden=(32, 32), encoder_freeze_step=150))
    full = Trainer(cfg(), tmp_path / "full", progress=False)
    full.train()
    assert full.agent.encoder_frozen and full.buffer.encode is not None and full.buffer.feat_ok[:300].any()
    part = Trainer(cfg(), tmp_path / "part", progress=False)
    assert part.train(stop_after=250)["interrupted"]  # last checkpoint: the episode end at step 200
    resumed = Trainer(cfg(), tmp_path / "part", progress=False)
    assert resumed.step == 200 and resumed.agent.encoder_frozen and resumed.buffer.feat_ok.any()
    resumed.train()
    for a, b in zip([*full.agent.actor.parameters(), *full.agent.encoder.parameters()],
                    [*resumed.agent.actor.parameters(), *resumed.agent.encoder.parameters()]):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert [r["ret"] for r in full.rows] == [r["ret"] for r in resumed.rows]
