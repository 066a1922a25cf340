"""Experiments: config files, reproduce (local and Ray), evaluate, report, export, shipped policies."""

import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from csac_arm.cli import main
from csac_arm.experiments.grid import ExperimentConfig, load_experiment, run_grid, trial_dir

ROOT = Path(__file__).resolve().parents[1]


def tiny_experiment(path: Path, **kw) -> Path:
    raw = dict(name="tiny", tasks=["open-drawer"], methods=["csac"], inits=["demo"], seeds=[0], eval_episodes=2,
               demo_episodes=2,
               train=dict(steps=150, start_steps=0, update_after=0, batch_size=32, eval_every=100, eval_episodes=1,
                          checkpoint_every=100, bc_steps=10, critic_warmup=5, train_split="sample"),
               agent=dict(hidden=[32, 32], bc_weight=1.0, lambda_lr=0.1, cost_estimate="episodes",
                          budget=[[0, 0.06], [0.5, 0.045]], budget_in_fractions=True))
    raw.update(kw)
    path.write_text(json.dumps(raw))
    return path


def test_shipped_configs_load_and_bad_configs_fail_clearly(tmp_path):
    for path in sorted((ROOT / "configs").glob("*.json")):  # every shipped experiment, new ones included
        exp = load_experiment(path)
        assert exp.trials() and all(exp.train_config(*t, demos="d").steps > 0 for t in exp.trials())
    paper = load_experiment(ROOT / "configs" / "paper.json")
    assert len(paper.seeds) == 5 and paper.eval_episodes == 50 and len(paper.trials()) == 45
    with pytest.raises(ValueError, match="unknown field"):
        load_experiment(tiny_experiment(tmp_path / "a.json", learning_rate=3))
    with pytest.raises(ValueError, match="unknown task/method"):
        load_experiment(tiny_experiment(tmp_path / "b.json", methods=["ppo"]))
    with pytest.raises(ValueError, match=r"unknown train field\(s\) \['stepz'\]"):
        load_experiment(tiny_experiment(tmp_path / "c.json", train=dict(stepz=3)))
    with pytest.raises(ValueError, match="need steps > 0"):
        load_experiment(tiny_experiment(tmp_path / "d.json", train=dict(steps=0)))
    (tmp_path / "e.json").write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_experiment(tmp_path / "e.json")


@pytest.mark.slow
@pytest.mark.parametrize("task", ["open-door", "open-drawer", "turn-valve"])
def test_train_evaluate_report_end_to_end(tmp_path, task, capsys):
    cfg = tiny_experiment(tmp_path / "x.json", tasks=[task])
    runs = tmp_path / "runs"
    assert main(["reproduce", "--config", str(cfg), "--runs", str(runs), "--backend", "local"]) == 0
    trial = trial_dir(runs, task, "csac", "demo", 0)
    ev = json.loads((trial / "eval.json").read_text())
    assert ev["eval_episodes"] == 2 and len(ev["episodes"]) == 2 and 0 <= ev["success_rate"] <= 1
    assert ev["energy"] == pytest.approx(np.mean([e["energy"] for e in ev["episodes"]]))
    saved = json.loads((trial / "config.json").read_text())
    assert saved["config"]["train_split"] == "sample" and saved["git_commit"]
    evals = [r for r in csv.DictReader((trial / "progress.csv").open()) if r["kind"] == "eval"]
    assert [int(r["step"]) for r in evals][0] == 0 and len(evals) >= 2  # the curve starts at the warm start
    assert main(["evaluate", str(trial), "--episodes", "1", "--json", str(tmp_path / "e.json")]) == 0
    assert json.loads((tmp_path / "e.json").read_text())["eval_episodes"] == 1
    assert main(["evaluate", str(trial), "--episodes", "1", "--stochastic", "--json", str(tmp_path / "s.json")]) == 0
    assert json.loads((tmp_path / "s.json").read_text())["deterministic"] is False
    assert main(["report", str(runs), "--out", str(tmp_path / "rep")]) == 0
    assert "csac" in (tmp_path / "rep" / "summary.csv").read_text()


def _fake_trial(runs: Path, task, method, init, seed, energy, success, steps=(0, 500, 1000)):
    out = trial_dir(runs, task, method, init, seed)
    out.mkdir(parents=True)
    rows = []
    for s in steps:
        rows.append(dict(kind="train", step=s, episode=s // 100, wall_s=s / 50, ep_cost_per_step=0.05 + 0.01 * seed,
                         theta=0.06 if s < 600 else 0.045, eval_success_rate="", eval_ret="", eval_energy=""))
        rows.append(dict(kind="eval", step=s, episode=s // 100, wall_s=s / 50, ep_cost_per_step="", theta="",
                         eval_success_rate=success, eval_ret=10.0 * s, eval_energy=energy + s / 1000))
    with (out / "progress.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (out / "eval.json").write_text(json.dumps(dict(energy=energy, steps_to_success=50.0 + seed, success_rate=success,
                                                   work=2 * energy, cost_per_step=0.04, eval_episodes=50)))


def test_report_writes_every_table_and_figure(tmp_path):
    runs = tmp_path / "runs"
    for task in ("open-door", "open-drawer", "turn-valve"):
        for seed in (0, 1):
            _fake_trial(runs, task, "sac", "demo", seed, energy=100.0 + seed, success=0.8)
            _fake_trial(runs, task, "sac-penalty", "demo", seed, energy=90.0, success=0.8)
            _fake_trial(runs, task, "csac", "demo", seed, energy=60.0 + 2 * seed, success=0.9)
        _fake_trial(runs, task, "csac", "scratch", 0, energy=70.0, success=0.1)
    perception = tmp_path / "seg.json"
    perception.write_text(json.dumps(dict(per_class={"handle": dict(iou=0.5, f1=0.6)}, micro_iou=0.9, micro_f1=0.95,
                                          mean_iou=0.6, mean_f1=0.7)))
    assert main(["report", str(runs), "--out", str(tmp_path / "rep"), "--perception", str(perception)]) == 0
    rep = tmp_path / "rep"
    for name in ("tables.md", "tables.tex", "summary.csv", "curves.csv", "fig4_energy_box_demo.png",
                 "fig4_energy_box_scratch.png", "fig5_cost_demo.png", "fig5_cost_scratch.png",
                 "curve_success_steps.png", "curve_success_wall.png", "curve_return_steps.png"):
        assert (rep / name).stat().st_size > 0, name
    md = (rep / "tables.md").read_text()
    # CSAC energy 61.0 +- 1.0 against SAC's 100.5: a 39.3 % reduction
    assert "61.0 ± 1.0" in md and "100.5 ± 0.5" in md and "+39.3 %" in md
    assert "improvement vs SAC + r_energy" in md and "+10.0 pp" in md  # success 90 % vs 80 %
    assert "Perception (Table 7)" in md and "0.900" in md
    assert "\\pm" in (rep / "tables.tex").read_text()
    curves = list(csv.DictReader((rep / "curves.csv").open()))
    assert len(curves) == 3 * (3 * 2 + 1) * 3


@pytest.mark.parametrize("obs_version", [2, 3])
def test_export_onnx_matches_pytorch_and_ship_policy(tmp_path, obs_version):
    """At version 3 the graph reads the grasp depths from 'task' and its spec says so: a
    deployment must cast the rays (or measure the depths) itself."""
    import onnxruntime as ort

    from csac_arm.rl.agent import AgentConfig
    from csac_arm.rl.buffer import ObsAdapter
    from csac_arm.rl.checkpoint import load_agent
    from csac_arm.rl.config import TrainConfig
    from csac_arm.rl.env_factory import make_env_for
    from csac_arm.rl.export import flat_obs, load_spec
    from csac_arm.rl.rollout import to_env_action
    from csac_arm.rl.trainer import Trainer

    cfg = TrainConfig(task="open-door", steps=120, start_steps=50, update_after=50, batch_size=32, eval_every=0,
                      checkpoint_every=100, agent=AgentConfig(hidden=(32, 32)), obs_version=obs_version)
    Trainer(cfg, tmp_path / "run", progress=False).train()
    assert main(["export", str(tmp_path / "run"), "--onnx", str(tmp_path / "p.onnx"),
                 "--policy", str(tmp_path / "p.pt")]) == 0
    spec = load_spec(tmp_path / "p.onnx")
    assert spec["inputs"] == {"obs": [{2: 48, 3: 50}[obs_version]]} and len(spec["action"]["low"]) == 8  # task 19 or 21
    assert spec["obs_version"] == obs_version and ("grasp depths" in spec["note"]) == (obs_version == 3)
    sess = ort.InferenceSession(str(tmp_path / "p.onnx"))
    for source in (tmp_path / "run", tmp_path / "p.pt"):  # the checkpoint and the shipped file act alike
        _, agent = load_agent(source)
        env = make_env_for(cfg, "test")
        adapt = ObsAdapter(env.observation_space)
        obs, _ = env.reset(seed=1)
        for _ in range(15):
            a_ref = to_env_action(agent.act(adapt(obs)[0], deterministic=True), env.action_space.low,
                                  env.action_space.high)
            a_onnx = sess.run(None, {"obs": flat_obs(obs, spec)})[0][0]
            np.testing.assert_allclose(a_onnx, a_ref, atol=1e-5)
            obs, *_ = env.step(a_ref)
    assert (tmp_path / "p.pt").stat().st_size < 2_000_000
    (tmp_path / "bad.pt").write_bytes(b"junk")
    assert main(["evaluate", str(tmp_path / "bad.pt"), "--episodes", "1"]) == 2


@pytest.mark.slow
@pytest.mark.parametrize("centroids", [False, True])
def test_export_with_point_cloud_encoder(tmp_path, centroids):
    import onnxruntime as ort
    import torch

    from csac_arm.rl.agent import AgentConfig
    from csac_arm.rl.checkpoint import load_agent
    from csac_arm.rl.config import TrainConfig
    from csac_arm.rl.export import export_onnx, flat_obs
    from csac_arm.rl.trainer import Trainer

    cfg = TrainConfig(task="open-drawer", obs="points-gt", steps=60, start_steps=30, update_after=30, batch_size=16,
                      eval_every=0, checkpoint_every=100,
                      agent=AgentConfig(hidden=(32, 32), encoder="shared", point_centroids=centroids))
    trainer = Trainer(cfg, tmp_path / "run", progress=False)
    trainer.train()
    spec = export_onnx(tmp_path / "run", tmp_path / "p.onnx")
    assert set(spec["inputs"]) == {"obs", "points", "mask"}
    _, agent = load_agent(tmp_path / "run")
    assert agent.encoder.centroids == centroids
    obs, _ = trainer.env.reset(seed=0)
    vec, pts, mask = trainer.adapt(obs)
    ref = agent.act(vec, pts, mask, deterministic=True)
    out = ort.InferenceSession(str(tmp_path / "p.onnx")).run(
        None, {"obs": flat_obs(obs, spec), "points": pts[None], "mask": mask[None]})[0][0]
    np.testing.assert_allclose(out, ref, atol=1e-4)  # the action box of the task envs is [-1, 1]
    assert torch.is_tensor(torch.as_tensor(out))


def _reproduce_cmd(cfg: Path, runs: Path, backend: str) -> list[str]:
    return [sys.executable, "-m", "csac_arm.cli", "reproduce", "--config", str(cfg), "--runs", str(runs),
            "--backend", backend]


@pytest.mark.slow
def test_reproduce_local_survives_a_kill_and_skips_finished_trials(tmp_path):
    cfg = tiny_experiment(tmp_path / "g.json", methods=["sac", "csac"], train=dict(
        steps=400, start_steps=0, update_after=0, batch_size=32, eval_every=0, checkpoint_every=100, bc_steps=10,
        critic_warmup=5, train_split="sample"))
    runs = tmp_path / "runs"
    first = trial_dir(runs, "open-drawer", "sac", "demo", 0) / "eval.json"
    second = trial_dir(runs, "open-drawer", "csac", "demo", 0)
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    proc = subprocess.Popen(_reproduce_cmd(cfg, runs, "local"), env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 300
        while not (second / "checkpoint.pt").exists() and time.time() < deadline and proc.poll() is None:
            time.sleep(0.2)
        assert first.exists(), "the first trial should have finished before the second checkpointed"
    finally:
        proc.kill()
        proc.wait()
    assert not (second / "eval.json").exists()  # killed mid-way through the second trial
    stamp = first.stat().st_mtime_ns
    exp = load_experiment(cfg)
    res = run_grid(exp, runs, backend="local", progress=False)
    assert len(res) == 2 and (second / "eval.json").exists()
    assert first.stat().st_mtime_ns == stamp  # the finished trial was not redone


@pytest.mark.slow
def test_reproduce_through_local_ray(tmp_path):
    pytest.importorskip("ray")
    cfg = tiny_experiment(tmp_path / "r.json", methods=["sac", "csac"])
    runs = tmp_path / "runs"
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), RAY_USAGE_STATS_ENABLED="0")
    out = subprocess.run(_reproduce_cmd(cfg, runs, "ray"), env=env, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    for method in ("sac", "csac"):
        assert (trial_dir(runs, "open-drawer", method, "demo", 0) / "eval.json").exists()
    assert (runs / "_ray").is_dir()
    # a second call finds both trials finished and submits nothing
    stamp = (trial_dir(runs, "open-drawer", "csac", "demo", 0) / "eval.json").stat().st_mtime_ns
    exp: ExperimentConfig = load_experiment(cfg)
    assert len(run_grid(exp, runs, backend="ray")) == 2
    assert (trial_dir(runs, "open-drawer", "csac", "demo", 0) / "eval.json").stat().st_mtime_ns == stamp


def test_grid_trial_with_keep_best_measures_and_ships_its_best_policy(tmp_path):
    from csac_arm.rl.export import ship_policy

    raw = json.loads(tiny_experiment(tmp_path / "k.json").read_text())
    raw["train"].update(keep_best=True, eval_split="sample")
    (tmp_path / "k.json").write_text(json.dumps(raw))
    runs = tmp_path / "runs"
    assert main(["reproduce", "--config", str(tmp_path / "k.json"), "--runs", str(runs), "--backend", "local"]) == 0
    trial = trial_dir(runs, "open-drawer", "csac", "demo", 0)
    best_val, best_eval = (json.loads((trial / f).read_text()) for f in ("best_val.json", "best_eval.json"))
    assert best_val["split"] == "sample" and best_eval["split"] == "test" and best_eval["eval_episodes"] == 2
    prov = ship_policy(trial / "best.pt", tmp_path / "p.pt")
    assert prov["final_eval"]["checkpoint"].endswith("best.pt")


def test_shipped_camera_policy_exports_with_its_pointnet(tmp_path):
    import onnxruntime as ort

    from csac_arm.rl.buffer import ObsAdapter
    from csac_arm.rl.checkpoint import load_agent
    from csac_arm.rl.env_factory import make_env_for
    from csac_arm.rl.export import POLICIES_DIR, export_onnx, flat_obs

    policy = POLICIES_DIR / "open-door-points.pt"
    cfg, agent = load_agent(policy)
    assert cfg.obs == "points" and agent.encoder is not None  # the learned segmenter's masks, PointNet inside
    spec = export_onnx(policy, tmp_path / "door.onnx")
    assert set(spec["inputs"]) == {"obs", "points", "mask"}
    env = make_env_for(cfg, "test")
    obs, _ = env.reset(seed=3)
    vec, pts, mask = ObsAdapter(env.observation_space)(obs)
    ref = agent.act(vec, pts, mask, deterministic=True)
    out = ort.InferenceSession(str(tmp_path / "door.onnx")).run(
        None, {"obs": flat_obs(obs, spec), "points": pts[None], "mask": mask[None]})[0][0]
    np.testing.assert_allclose(out, ref, atol=1e-4)


def test_shipped_camera_drawer_is_its_teacher_on_an_rgbd_camera_estimate(tmp_path):
    import onnxruntime as ort

    from csac_arm.rl.buffer import ObsAdapter
    from csac_arm.rl.env_factory import make_env_for
    from csac_arm.rl.export import POLICIES_DIR, export_onnx, flat_obs
    from csac_arm.rl.policy_file import load_policy, policy_kind

    policy_file = POLICIES_DIR / "open-drawer-points.pt"
    assert policy_kind(policy_file) == "estimated-state"
    cfg, policy = load_policy(policy_file)
    assert cfg.obs == "points" and cfg.command and cfg.segmenter == "segmenter-rgbd.pt"  # learned RGB-D masks
    env = make_env_for(cfg, "test")
    obs, _ = env.reset(seed=4)  # an episode whose estimate comes within near_clip of the tool
    assert "task" not in obs and set(obs) >= {"points", "command", "tcp_pose"}
    spec = export_onnx(policy_file, tmp_path / "drawer.onnx")
    sess, adapt = ort.InferenceSession(str(tmp_path / "drawer.onnx")), ObsAdapter(env.observation_space)
    policy.reset(env)
    _, pts, mask = adapt(obs)
    out = sess.run(None, {"obs": flat_obs(obs, spec), "points": pts[None], "mask": mask[None]})[0][0]
    np.testing.assert_allclose(out, policy.act(obs), atol=1e-4)
    # near the handle, where the shipped file's near_clip shortens the estimate's offset
    from csac_arm.envs.oracle import ScriptedOracle

    assert policy.estimator.near_clip is not None
    near = policy.estimator.near_clip[0]
    oracle, base = ScriptedOracle(), env.unwrapped
    oracle.reset(env)
    for _ in range(80):
        obs, _, term, trunc, _ = env.step(oracle.act(obs))
        assert not (term or trunc), "the oracle's approach never brought the estimate within near_clip's distance"
        if np.linalg.norm(policy.estimate(obs)[:3] - base.data.site_xpos[base.scene.tcp_site]) < 0.8 * near:
            break
    _, pts, mask = adapt(obs)
    out = sess.run(None, {"obs": flat_obs(obs, spec), "points": pts[None], "mask": mask[None]})[0][0]
    np.testing.assert_allclose(out, policy.act(obs), atol=1e-4)
    assert np.linalg.norm(policy.last_estimate[:3] - base.data.site_xpos[base.scene.tcp_site]) < near


def test_task_agent_overrides_the_shared_agent_fields_for_its_task_only():
    exp = ExperimentConfig(name="t", tasks=("open-door", "turn-valve"), methods=("csac",), seeds=(0,),
                           agent={"budget": [[0, 0.05]], "lambda_max": 20.0},
                           task_agent={"turn-valve": {"budget": [[0, 0.01]]}})
    door = exp.train_config("open-door", "csac", "demo", 0, demos="x").agent
    valve = exp.train_config("turn-valve", "csac", "demo", 0, demos="x").agent
    assert door.budget == ((0, 0.05),) and valve.budget == ((0, 0.01),)
    assert valve.lambda_max == 20.0 and valve.method == "csac"
    with pytest.raises(ValueError, match=r"task_agent names task\(s\) \['open-drawer'\]"):
        ExperimentConfig(name="t", tasks=("open-door",), task_agent={"open-drawer": {}})
    with pytest.raises(ValueError, match=r"unknown task_agent\[open-door\] field\(s\) \['budgte'\]"):
        ExperimentConfig(name="t", tasks=("open-door",), task_agent={"open-door": {"budgte": []}})


def test_report_reads_the_budget_unit_of_each_run(tmp_path):
    """fig5 plots the cost in theta's units: load_runs takes budget_unit from the config.json
    that the trainer writes (the resolved config under 'config'), 'step' for older runs."""
    from csac_arm.experiments.report import load_runs
    from csac_arm.rl.checkpoint import write_run_config
    from csac_arm.rl.config import AgentConfig, TrainConfig

    for seed, unit in ((0, "horizon"), (1, "step")):
        trial = tmp_path / "turn-valve" / "csac-scratch" / f"seed{seed}"
        trial.mkdir(parents=True)
        (trial / "progress.csv").write_text("episode,kind,step\n1,train,10\n")
        write_run_config(trial, TrainConfig(task="turn-valve", agent=AgentConfig(
            method="csac", budget_unit=unit, cost_estimate="deterministic")))
    assert [r["budget_unit"] for r in load_runs(tmp_path)] == ["horizon", "step"]
