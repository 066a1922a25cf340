"""The ``csac-arm`` command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..envs import CONTROL_MODES, OBS_VERSION, OBS_VERSIONS, TASK_NAMES
from ..envs.objects import SPLITS
from ..rl.config import COST_ESTIMATES, METHODS, OBS_KINDS, TRAIN_SPLITS
from .camera import add_camera_commands
from .perception import add_perception_commands


def _add_object(p: argparse.ArgumentParser) -> None:
    p.add_argument("--object", action="append", default=None, metavar="FILE.json",
                   help="a custom object description (README: Bring your own object) to use instead of the "
                        "split's objects; repeat for several")


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--split", default="test", choices=list(SPLITS), help="object instances to use")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode (episode k uses seed + k)")
    p.add_argument("--control-mode", default="joint_delta", choices=CONTROL_MODES)


def cmd_oracle(args) -> int:
    from ..common.io import atomic_write_json
    from ..experiments.oracle_eval import COLUMNS, evaluate_oracle
    from ..experiments.tables import format_table

    res = evaluate_oracle(args.task, episodes=args.episodes, split=args.split, seed=args.seed,
                          control_mode=args.control_mode, video=args.video, video_episodes=args.video_episodes,
                          objects=tuple(args.object or ()))
    print(format_table([res], COLUMNS))
    if args.video:
        print(f"video: {args.video}")
    if args.json:
        atomic_write_json(args.json, res)
        print(f"metrics: {args.json}")
    return 0


def cmd_demo(args) -> int:
    from ..experiments.demo import run_demo

    tasks = (args.task,) if args.task else TASK_NAMES
    res = run_demo(args.out, episodes=args.episodes, seed=args.seed, tasks=tasks, objects=tuple(args.object or ()))
    print("\nHeld-out objects (energy: sum over steps of mean ||qdot||^2, Eq. 35 without beta; work in J)")
    print(res["table"])
    print(f"\nwrote {res['out']}/: a video per task (<task>.mp4), demo_metrics.json, demo_table.md, "
          f"demo_metrics.png  ({res['seconds']:.0f} s)")
    return 0


def cmd_train(args) -> int:
    from ..rl.config import AgentConfig, TrainConfig
    from ..rl.trainer import Trainer

    # Derived fields (the encoder, start_steps/update_after with demos, the theta schedule)
    # are resolved by the configs themselves, the same way for the grid.
    agent = AgentConfig(method=args.method, device=args.device, multiplier=args.multiplier,
                        budget_in_fractions=args.budget_fractions, bc_weight=args.bc_weight,
                        lambda_lr=args.lambda_lr, cost_estimate=args.cost_estimate,
                        **({} if args.precision is None else {"precision": args.precision}),
                        encoder_precision=args.encoder_precision, encoder_grad_rows=args.encoder_grad_rows,
                        target_encoder=not args.no_target_encoder, encoder_freeze_step=args.encoder_freeze_step,
                        compile={"auto": None, "on": True, "off": False}[args.compile])
    cfg = TrainConfig(task=args.task, obs=args.obs, obs_version=args.obs_version, control_mode=args.control_mode,
                      steps=args.steps, seed=args.seed, eval_every=args.eval_every, eval_episodes=args.eval_episodes,
                      checkpoint_every=args.checkpoint_every, demos=args.demos, bc_steps=args.bc_steps,
                      critic_warmup=args.critic_warmup, init_policy=args.init_policy, train_split=args.train_split,
                      num_envs=args.num_envs, objects=tuple(args.object or ()),
                      actor_update_after=args.actor_update_after,
                      updates_per_step=args.updates_per_step, start_steps=args.start_steps,
                      update_after=args.update_after, target_noise=args.target_noise, agent=agent)
    out = args.out or f"runs/{args.task}/{args.method}-{args.obs}-s{args.seed}"
    res = Trainer(cfg, out).train()
    evals = [r for r in res["rows"] if r["kind"] == "eval"]
    print(f"run {out}: {res['step']} steps, {res['episodes']} episodes")
    if evals:
        e = evals[-1]
        print(f"last evaluation ({cfg.eval_episodes} held-out episodes): success {100 * e['eval_success_rate']:.0f} %, "
              f"return {e['eval_ret']:.1f}, energy {e['eval_energy']:.2f}")
    return 0


def cmd_demos(args) -> int:
    from ..rl.config import TrainConfig
    from ..rl.demos import write_demos
    from ..rl.env_factory import make_env_for

    cfg = TrainConfig(task=args.task, obs=args.obs, obs_version=args.obs_version, control_mode=args.control_mode,
                      seed=args.seed)
    version = "" if args.obs_version == 1 else f"-o{args.obs_version}"  # as grid.demo_file names them
    out = args.out or f"runs/demos/{args.task}-{args.obs}{version}.npz"
    demos = write_demos(out, make_env_for(cfg, args.split), args.episodes, noise=args.noise, seed=args.seed,
                        meta=dict(task=args.task, obs=args.obs, control_mode=args.control_mode, split=args.split))
    print(f"{out}: {len(demos['reward'])} transitions from {args.episodes} episodes, "
          f"success {100 * demos['success'].mean():.0f} %, mean per-step cost {demos['cost'].mean():.4f}")
    return 0


def default_eval_path(checkpoint: str, split: str, objects, perturb, stochastic: bool) -> str:
    """Where ``evaluate`` writes without ``--json``: beside the checkpoint, named by every
    condition (split, custom objects, camera faults, sampling), so that one condition's
    result never overwrites another's; a shipped policy's go to runs/eval/, not into the
    installed package."""
    from ..rl.export import POLICIES_DIR

    path = Path(checkpoint)
    tag = f"-eval-{split}"
    if objects:
        tag += "-" + "+".join(Path(o).stem for o in objects)
    for name, value in (("depth", perturb.depth_noise), ("colour", perturb.colour_shift),
                        ("erosion", perturb.mask_erosion)):
        if value:
            tag += f"-{name}{value:g}"
    tag += "-stochastic" if stochastic else ""
    folder = Path("runs/eval") if path.resolve().parent == POLICIES_DIR else path.parent
    name = path.stem if path.suffix == ".pt" else path.name  # a run folder: RUN-eval-...json beside it
    return str(folder / f"{name}{tag}.json")


def cmd_evaluate(args) -> int:
    from ..common.io import atomic_write_json
    from ..experiments.evaluate import COLUMNS, evaluate_checkpoint
    from ..experiments.tables import format_table
    from ..perception.perturb import CameraPerturbation

    perturb = CameraPerturbation(args.depth_noise, args.colour_shift, args.mask_erosion)
    res = evaluate_checkpoint(args.checkpoint, episodes=args.episodes, split=args.split, seed=args.seed,
                              per_episode=True, deterministic=not args.stochastic, objects=tuple(args.object or ()),
                              perturb=perturb if perturb.active else None)
    res["name"] = f"{res['method']} ({res['task']})"
    print(format_table([res], COLUMNS))
    out = args.json or default_eval_path(args.checkpoint, args.split, args.object or (), perturb, args.stochastic)
    atomic_write_json(out, res)
    print(f"metrics: {out}")
    return 0


def cmd_reproduce(args) -> int:
    from ..experiments.grid import load_experiment, run_grid

    exp = load_experiment(args.config)
    runs = args.runs or f"runs/{exp.name}"
    i, n = (int(x) for x in args.shard.split("/"))
    res = run_grid(exp, runs, backend=args.backend, address=args.address, shard=(i, n))
    print(f"{len(res)} trials finished in {runs}; `csac-arm report {runs}` writes the tables and figures")
    return 0


def cmd_report(args) -> int:
    from ..experiments.report import report

    res = report(args.runs, out=args.out, perception=args.perception, oracle_dir=args.oracle)
    print(f"report of {res['finished']}/{res['trials']} finished trials in {res['out']}:")
    for f in res["files"]:
        print(f"  {f}")
    return 0


def cmd_export(args) -> int:
    from ..rl.export import export_onnx, ship_policy

    if not args.onnx and not args.policy:
        raise ValueError("give --onnx FILE and/or --policy FILE")
    if args.policy:
        prov = ship_policy(args.checkpoint, args.policy, note=args.note)
        print(f"{args.policy}: policy of {prov['run']} (commit {prov['git_commit'][:10]})")
    if not args.onnx:
        return 0
    spec = export_onnx(args.checkpoint, args.onnx)
    kind = " (its teacher on the camera's task-state estimate)" if spec.get("policy_kind") == "estimated-state" else ""
    print(f"{args.onnx}: deterministic {spec['method']} policy{kind} for {spec['task']} ({spec['obs']} obs, "
          f"{spec['control_mode']}); inputs {spec['inputs']}; spec {args.onnx}.json")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="csac-arm", description=__doc__)
    parser.add_argument("--threads", type=int, default=None,
                        help="torch threads of this process (default: one per core). Two jobs on shared cores "
                             "should take 1 each: threads that wait for a busy core stall every op")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("oracle", help="roll out the scripted oracle: success, steps, energy; optional video")
    p.add_argument("--task", required=True, choices=TASK_NAMES)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--video", default=None, help="write the first episodes as a video (hand camera beside a "
                                                 "third-person view), e.g. door.mp4")
    p.add_argument("--video-episodes", type=int, default=2, help="episodes to put in the video")
    p.add_argument("--json", default=None, help="write metrics and per-episode rows to this JSON file")
    _add_common(p)
    _add_object(p)
    p.set_defaults(func=cmd_oracle)

    p = sub.add_parser("demo", help="the main job: shipped CSAC policies beside the scripted oracle on held-out "
                                        "objects of all three tasks; videos, table, figure")
    p.add_argument("--out", default="out/demo", help="output folder")
    p.add_argument("--episodes", type=int, default=10, help="episodes per task")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--task", default=None, choices=TASK_NAMES, help="one task only (needed with --object)")
    _add_object(p)
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("train", help="train SAC, SAC with an energy penalty, or constrained SAC (resumable)")
    p.add_argument("--task", default="open-door", help="open-door, open-drawer, turn-valve (or a Gymnasium id)")
    p.add_argument("--method", default="csac", choices=METHODS)
    p.add_argument("--obs", default="state", choices=OBS_KINDS)
    p.add_argument("--obs-version", type=int, default=OBS_VERSION, choices=OBS_VERSIONS,
                   help="observation content (README 'The tasks'; 3 adds the grasp depths)")
    p.add_argument("--control-mode", default="joint_delta", choices=CONTROL_MODES)
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="run folder (default runs/TASK/METHOD-OBS-sSEED); re-run to resume")
    p.add_argument("--device", default="cpu", help="cpu or cuda")
    p.add_argument("--precision", choices=("auto", "bf16", "fp32"), default=None,
                   help="the updates' hidden layers (default AgentConfig's fp32; auto: bf16 on CPUs with "
                        "AMX/AVX-512 bf16, else fp32)")
    p.add_argument("--compile", choices=("auto", "on", "off"), default="auto",
                   help="torch.compile the update's forward passes (auto: on for runs of at least 20k steps)")
    p.add_argument("--encoder-precision", choices=("auto", "bf16", "fp32"), default="fp32",
                   help="point clouds: the PointNet's passes in the update (bf16: bfloat16 autocast of the encoder "
                        "alone)")
    p.add_argument("--encoder-grad-rows", type=int, default=None,
                   help="point clouds: the encoder's gradient from this many random rows of each batch (default: all)")
    p.add_argument("--no-target-encoder", action="store_true",
                   help="point clouds: no target PointNet; the online one reads s' (DrQ-v2)")
    p.add_argument("--encoder-freeze-step", type=int, default=None, metavar="STEP",
                   help="point clouds: freeze the PointNet at this env step and train the heads on stored "
                        "features from then on (SEER; default: end to end throughout)")
    p.add_argument("--multiplier", default="dual", choices=["dual", "pid"])
    p.add_argument("--budget-fractions", action="store_true",
                   help="place the paper's theta steps at the same fractions of this run's length")
    p.add_argument("--eval-every", type=int, default=10_000)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--checkpoint-every", type=int, default=5_000)
    p.add_argument("--demos", default=None, help="demonstration file from `csac-arm demos` (half of each batch)")
    p.add_argument("--bc-steps", type=int, default=0, help="behaviour-cloning warm start steps on the demos")
    p.add_argument("--critic-warmup", type=int, default=0, help="critic-only updates on the demos after BC")
    p.add_argument("--actor-update-after", type=int, default=0,
                   help="env steps of critic-only updates before the actor follows (hold a warm-started actor)")
    p.add_argument("--init-policy", default=None, help="a policy file (e.g. from `csac-arm dagger`) whose actor "
                                                       "starts the run")
    p.add_argument("--bc-weight", type=float, default=0.0, help="TD3+BC actor term on the demo rows (0: off)")
    p.add_argument("--train-split", default="train", choices=list(TRAIN_SPLITS),
                   help="training objects: the 4 fixed instances, or a fresh sampled instance per episode")
    p.add_argument("--num-envs", type=int, default=1, help="environments collected from at once")
    p.add_argument("--target-noise", type=float, default=0.0,
                   help="--obs state: per-episode bias (m, per coordinate, at the handle; doubled 30 cm away) on the "
                        "target point the agent reads, so that it tolerates a camera's estimate (default 0: none)")
    p.add_argument("--updates-per-step", type=int, default=1, help="gradient updates per env step (UTD)")
    p.add_argument("--start-steps", type=int, default=None, help="uniform random actions first (default 2000; "
                                                                 "0 with --demos)")
    p.add_argument("--update-after", type=int, default=None, help="steps before updates (default 1000; 0 with --demos)")
    p.add_argument("--lambda-lr", type=float, default=1e-3, help="dual ascent step of the multiplier (paper: 1e-3)")
    p.add_argument("--cost-estimate", default="batch", choices=COST_ESTIMATES,
                   help="J_c in the multiplier update: batch mean cost, recent episodes' per-step cost, the cost "
                        "critic, or recent training episodes that acted with the mean action (the deployed policy)")
    _add_object(p)
    p.set_defaults(func=cmd_train)

    add_camera_commands(sub)

    p = sub.add_parser("evaluate", help="the paper's metrics of a checkpoint on held-out objects (JSON + table)")
    p.add_argument("checkpoint", help="a run folder, its checkpoint.pt, or a shipped policy file")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--split", default="test", choices=list(SPLITS))
    p.add_argument("--seed", type=int, default=0, help="episode seeds seed, seed + 1, ...")
    p.add_argument("--json", default=None, help="output file (default: beside the checkpoint, named by split, "
                   "objects, camera faults and --stochastic; runs/eval/ for a shipped policy)")
    p.add_argument("--stochastic", action="store_true", help="sample the policy's actions (default: their mean)")
    p.add_argument("--depth-noise", type=float, default=0.0, help="camera policies: depth noise std (m) at 1 m, "
                                                                  "growing with depth^2")
    p.add_argument("--colour-shift", type=float, default=0.0, help="camera policies: illumination gain and "
                                                                   "white-balance shift s (gain in [1-s, 1+s])")
    p.add_argument("--mask-erosion", type=int, default=0, help="camera policies: pixels eroded from every part mask")
    _add_object(p)
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("reproduce", help="the grid tasks x methods x seeds of a config file (resumable)")
    p.add_argument("--config", required=True, help="experiment config, e.g. configs/cpu.json or configs/paper.json")
    p.add_argument("--runs", default=None, help="runs folder (default runs/NAME)")
    p.add_argument("--backend", default="ray", choices=["ray", "local"],
                   help="ray: Ray Tune trials (a local Ray instance, or --address); local: one after another")
    p.add_argument("--address", default=None, help="Ray cluster address (default: start a local instance)")
    p.add_argument("--shard", default="0/1", help="local backend: run trials i, i+n, ... of the grid (i/n)")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("report", help="the paper's Tables 4-7 (Markdown, LaTeX) and figures (PNG) of a runs folder")
    p.add_argument("runs", help="a runs folder (RUNS/<task>/<method>-<init>/seed<k>)")
    p.add_argument("--out", default=None, help="output folder (default RUNS/report)")
    p.add_argument("--perception", default="results/perception/seg_metrics.json",
                   help="segmentation metrics of `csac-arm perception eval-seg` for Table 7 (skipped if missing)")
    p.add_argument("--oracle", default="results/oracle", help="oracle metrics folder for reference rows")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("export", help="write the deterministic policy (and encoder) as ONNX, with its observation spec")
    p.add_argument("checkpoint", help="a run folder, its checkpoint.pt, or a shipped policy file")
    p.add_argument("--onnx", default=None, help="output model, e.g. policy.onnx (the spec goes to policy.onnx.json)")
    p.add_argument("--policy", default=None, help="also/instead write a small PyTorch policy file (actor, encoder, "
                                                   "provenance), as shipped for `demo`")
    p.add_argument("--note", default="", help="provenance note stored in the --policy file (e.g. the command)")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("demos", help="scripted-oracle demonstrations (with action noise) for demo-seeded training")
    p.add_argument("--task", default="open-door", choices=TASK_NAMES)
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--noise", type=float, default=0.1, help="std of Gaussian noise on the oracle's actions")
    p.add_argument("--split", default="train", choices=list(TRAIN_SPLITS),
                   help="objects: the 4 training instances, or a fresh sampled instance per episode")
    p.add_argument("--obs", default="state", choices=[k for k in OBS_KINDS if k == "state" or k.endswith("-frozen")])
    p.add_argument("--obs-version", type=int, default=OBS_VERSION, choices=OBS_VERSIONS,
                   help="observation content (README 'The tasks'; 3 adds the grasp depths)")
    p.add_argument("--control-mode", default="joint_delta", choices=CONTROL_MODES)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None)
    p.set_defaults(func=cmd_demos)

    add_perception_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.threads is not None:
        if args.threads < 1:
            print(f"csac-arm: error: --threads must be at least 1, got {args.threads}", file=sys.stderr)
            return 2
        import torch

        torch.set_num_threads(args.threads)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as err:
        print(f"csac-arm {args.command}: error: {err}", file=sys.stderr)
        return 2
