"""The ``csac-arm`` command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .envs import CONTROL_MODES, TASK_NAMES
from .envs.objects import SPLITS
from .perception.sampling import SAMPLER_VARIANTS
from .rl.config import COST_ESTIMATES, METHODS, OBS_KINDS, POINT_OBS, TRAIN_SPLITS


def _add_object(p: argparse.ArgumentParser) -> None:
    p.add_argument("--object", action="append", default=None, metavar="FILE.json",
                   help="a custom object description (README: Bring your own object) to use instead of the "
                        "split's objects; repeat for several")


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--split", default="test", choices=list(SPLITS), help="object instances to use")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode (episode k uses seed + k)")
    p.add_argument("--control-mode", default="joint_delta", choices=CONTROL_MODES)


def cmd_oracle(args) -> int:
    from .common.io import atomic_write_json
    from .experiments.oracle_eval import COLUMNS, evaluate_oracle
    from .experiments.tables import format_table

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
    from .experiments.demo import run_demo

    tasks = (args.task,) if args.task else TASK_NAMES
    res = run_demo(args.out, episodes=args.episodes, seed=args.seed, tasks=tasks, objects=tuple(args.object or ()))
    print("\nHeld-out objects (energy: sum over steps of mean ||qdot||^2, Eq. 35 without beta; work in J)")
    print(res["table"])
    print(f"\nwrote {res['out']}/: a video per task (<task>.mp4), demo_metrics.json, demo_table.md, "
          f"demo_metrics.png  ({res['seconds']:.0f} s)")
    return 0


def cmd_make_data(args) -> int:
    from .perception.data import make_data

    if args.val < 0 or args.train < 0 or args.val + args.train == 0:
        raise SystemExit("csac-arm perception make-data: need --train and --val >= 0, not both 0")
    for split, n in (("val", args.val), ("train", args.train)):
        if n == 0:  # e.g. only held-out frames, to evaluate the shipped segmenter
            continue
        paths = make_data(args.out, split, n, shard_size=args.shard_size, seed=args.seed)
        print(f"{split}: {len(paths)} shards in {Path(args.out) / split}")
    return 0


def cmd_train_seg(args) -> int:
    from .perception.segmenter import SegmenterConfig
    from .perception.train_seg import SegTrainConfig, train_segmenter

    seg = SegmenterConfig(width=args.width, in_channels=4 if args.rgbd else 3, decoder_channels=args.decoder_channels,
                          input_scale=args.input_scale)
    res = train_segmenter(args.data, args.out, seg, SegTrainConfig(epochs=args.epochs, batch_size=args.batch_size,
                                                                   lr=args.lr, seed=args.seed))
    last = res["history"][-1] if res["history"] else {}
    print(f"checkpoint {res['checkpoint']}: {len(res['history'])} epochs, last loss {last.get('loss', float('nan')):.4f}")
    return 0


def cmd_ship_seg(args) -> int:
    from .perception.train_seg import ship_segmenter

    res = ship_segmenter(args.checkpoint, args.out)
    print(f"{args.out}: epoch {res['epoch']}, {res['bytes'] / 1e3:.0f} KB, {res['segmenter_config']}")
    return 0


def cmd_eval_seg(args) -> int:
    from .envs.objects import PART_CLASSES
    from .perception.loading import DEFAULT_WEIGHTS
    from .perception.train_seg import evaluate_segmenter

    res = evaluate_segmenter(args.weights or DEFAULT_WEIGHTS, args.data, args.out, precision=args.precision)
    print(f"held-out frames: {res['frames']}")
    print("| metric | overall (micro) | " + " | ".join(PART_CLASSES) + " |")
    print("|---|---|" + "---|" * len(PART_CLASSES))
    for key, overall in (("iou", res["micro_iou"]), ("f1", res["micro_f1"])):
        per = " | ".join(f"{res['per_class'][c][key]:.3f}" for c in PART_CLASSES)
        print(f"| {'mIoU' if key == 'iou' else 'mF1'} | {overall:.3f} | {per} |")
    print(f"wrote {args.out}/seg_metrics.json, seg_confusion.png, seg_predictions.png")
    return 0


def cmd_pretrain(args) -> int:
    from .perception.loading import DEFAULT_ENCODER
    from .perception.pretrain import PretrainConfig, pretrain_encoder

    args.out = args.out or str(DEFAULT_ENCODER)
    res = pretrain_encoder(args.out, PretrainConfig(episodes=args.episodes, epochs=args.epochs, seed=args.seed))
    print(f"encoder {args.out}: {res['train_frames']} training frames, {res['test_frames']} held-out frames")
    for split in ("train", "test"):
        e = res[f"{split}_error"]
        print(f"  {split:5s} median error: grasp point {100 * e['grasp_m']:.1f} cm, joint anchor "
              f"{100 * e['anchor_m']:.1f} cm, joint axis {e['axis_deg']:.1f} deg, progress {e['progress']:.3f}")
    return 0


def cmd_train(args) -> int:
    from .rl.config import AgentConfig, TrainConfig
    from .rl.trainer import Trainer

    # Derived fields (the encoder, start_steps/update_after with demos, the theta schedule)
    # are resolved by the configs themselves, the same way for the grid.
    agent = AgentConfig(method=args.method, device=args.device, multiplier=args.multiplier,
                        budget_in_fractions=args.budget_fractions, bc_weight=args.bc_weight,
                        lambda_lr=args.lambda_lr, cost_estimate=args.cost_estimate, precision=args.precision,
                        compile={"auto": None, "on": True, "off": False}[args.compile])
    cfg = TrainConfig(task=args.task, obs=args.obs, control_mode=args.control_mode, steps=args.steps, seed=args.seed,
                      eval_every=args.eval_every, eval_episodes=args.eval_episodes,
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
    from .rl.config import TrainConfig
    from .rl.demos import write_demos
    from .rl.env_factory import make_env_for

    cfg = TrainConfig(task=args.task, obs=args.obs, control_mode=args.control_mode, seed=args.seed)
    out = args.out or f"runs/demos/{args.task}-{args.obs}.npz"
    demos = write_demos(out, make_env_for(cfg, args.split), args.episodes, noise=args.noise, seed=args.seed,
                        meta=dict(task=args.task, obs=args.obs, control_mode=args.control_mode, split=args.split))
    print(f"{out}: {len(demos['reward'])} transitions from {args.episodes} episodes, "
          f"success {100 * demos['success'].mean():.0f} %, mean per-step cost {demos['cost'].mean():.4f}")
    return 0


def cmd_distill(args) -> int:
    from .rl.checkpoint import load_agent
    from .rl.distill import DistillConfig, run_distill

    cfg = DistillConfig(teacher=args.teacher, obs=args.obs, sampler=args.sampler, seed=args.seed, iterations=args.iterations,
                        episodes=args.episodes, teacher_episodes=args.teacher_episodes, beta=args.beta,
                        noise=args.noise, epochs=args.epochs, min_updates=args.min_updates,
                        val_episodes=args.val_episodes, centroids=args.centroids, predict=args.predict,
                        command=args.command, segmenter=args.segmenter, near_floor=args.near_floor)
    tag = (f"{args.obs}-{args.sampler}" + ("-c" if args.centroids else "") + ("-state" if args.predict == "state" else "")
           + ("-cmd" if args.command else "") + (f"-{Path(args.segmenter).stem}" if args.segmenter else "")
           + (f"-near{100 * args.near_floor:g}" if args.near_floor is not None else ""))
    out = args.out or f"runs/distill/{load_agent(args.teacher)[0].task}-{tag}-s{args.seed}"
    res = run_distill(cfg, out)
    best = res["history"][res["best_iteration"]]
    print(f"{out}/policy.pt: iteration {res['best_iteration']}, validation success {100 * best['val_success_rate']:.0f} % "
          f"({cfg.val_episodes} episodes on sampled objects), energy {best['val_energy']:.1f}")
    return 0


def cmd_finetune(args) -> int:
    from .rl.finetune import finetune_config, run_finetune

    cfg = finetune_config(args.policy, args.checkpoint, steps=args.steps, seed=args.seed, theta=args.theta,
                          eval_every=args.eval_every, eval_episodes=args.eval_episodes,
                          update_after=args.update_after, actor_update_after=args.actor_update_after)
    out = args.out or f"runs/finetune/{Path(args.policy).stem}-s{args.seed}"
    res = run_finetune(cfg, out)
    v = res["chosen"]["validation"] or {}
    print(f"{res['policy']}: the policy of step {res['chosen']['step']} (validation success "
          f"{100 * v.get('success_rate', float('nan')):.0f} %, energy {v.get('energy', float('nan')):.1f}, "
          f"{cfg.eval_episodes} episodes on sampled objects; step 0 is the policy as it came)")
    return 0


def cmd_adapt(args) -> int:
    from .rl.adapt import AdaptConfig, run_adapt

    cfg = AdaptConfig(policy=args.policy, seed=args.seed, iterations=args.iterations, episodes=args.episodes,
                      noise=args.noise, lr=args.lr, val_episodes=args.val_episodes)
    out = args.out or f"runs/adapt/{Path(args.policy).stem}-s{args.seed}"
    res = run_adapt(cfg, out)
    best = res["history"][res["best_iteration"] + 1]
    print(f"{out}/policy.pt: iteration {res['best_iteration']} (-1: as it came), validation success "
          f"{100 * best['val_success_rate']:.0f} % ({cfg.val_episodes} episodes on sampled objects), "
          f"energy {best['val_energy']:.1f}")
    return 0


def cmd_dagger(args) -> int:
    from .rl.config import AgentConfig, TrainConfig
    from .rl.dagger import DaggerConfig, run_dagger

    cfg = DaggerConfig(train=TrainConfig(task=args.task, obs=args.obs, control_mode=args.control_mode, seed=args.seed,
                                         train_split=args.train_split, agent=AgentConfig(method=args.method)),
                       iterations=args.iterations, episodes=args.episodes, noise=args.noise,
                       val_episodes=args.val_episodes)
    out = args.out or f"runs/dagger/{args.task}-{args.obs}-s{args.seed}"
    res = run_dagger(cfg, out)
    best = res["history"][res["best_iteration"]]
    print(f"{out}/policy.pt: iteration {res['best_iteration']}, validation success {100 * best['val_success_rate']:.0f} % "
          f"({cfg.val_episodes} episodes on sampled objects), energy {best['val_energy']:.1f}; transitions in "
          f"{out}/demos.npz (for `csac-arm train --demos ... --init-policy {out}/policy.pt`)")
    return 0


def default_eval_path(checkpoint: str, split: str, objects, perturb, stochastic: bool) -> str:
    """Where ``evaluate`` writes without ``--json``: beside the checkpoint, named by every
    condition (split, custom objects, camera faults, sampling), so that one condition's
    result never overwrites another's; a shipped policy's go to runs/eval/, not into the
    installed package."""
    from .rl.export import POLICIES_DIR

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
    from .common.io import atomic_write_json
    from .experiments.evaluate import COLUMNS, evaluate_checkpoint
    from .experiments.tables import format_table
    from .perception.perturb import CameraPerturbation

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
    from .experiments.grid import load_experiment, run_grid

    exp = load_experiment(args.config)
    runs = args.runs or f"runs/{exp.name}"
    i, n = (int(x) for x in args.shard.split("/"))
    res = run_grid(exp, runs, backend=args.backend, address=args.address, shard=(i, n))
    print(f"{len(res)} trials finished in {runs}; `csac-arm report {runs}` writes the tables and figures")
    return 0


def cmd_report(args) -> int:
    from .experiments.report import report

    res = report(args.runs, out=args.out, perception=args.perception, oracle_dir=args.oracle)
    print(f"report of {res['finished']}/{res['trials']} finished trials in {res['out']}:")
    for f in res["files"]:
        print(f"  {f}")
    return 0


def cmd_export(args) -> int:
    from .rl.export import export_onnx, ship_policy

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
    p.add_argument("--control-mode", default="joint_delta", choices=CONTROL_MODES)
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="run folder (default runs/TASK/METHOD-OBS-sSEED); re-run to resume")
    p.add_argument("--device", default="cpu", help="cpu or cuda")
    p.add_argument("--precision", choices=("auto", "bf16", "fp32"), default="auto",
                   help="the updates' hidden layers (auto: bf16 on CPUs with AMX/AVX-512 bf16, else fp32)")
    p.add_argument("--compile", choices=("auto", "on", "off"), default="auto",
                   help="torch.compile the update's forward passes (auto: on for runs of at least 20k steps)")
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

    p = sub.add_parser("dagger", help="a student policy by DAgger with the scripted oracle as teacher (its labels of "
                                      "the student's own states); the best iteration on validation objects")
    p.add_argument("--task", default="open-door", choices=TASK_NAMES)
    p.add_argument("--obs", default="state", choices=[k for k in OBS_KINDS if k == "state" or k.endswith("-frozen")])
    p.add_argument("--control-mode", default="joint_delta", choices=CONTROL_MODES)
    p.add_argument("--method", default="csac", choices=METHODS, help="the method whose actor config the student uses "
                                                                    "(for fine-tuning it with `train --init-policy`)")
    p.add_argument("--iterations", type=int, default=8)
    p.add_argument("--episodes", type=int, default=40, help="episodes collected per iteration")
    p.add_argument("--noise", type=float, default=0.1, help="std of the noise on executed actions")
    p.add_argument("--val-episodes", type=int, default=30, help="validation episodes per iteration (sampled objects)")
    p.add_argument("--train-split", default="sample", choices=list(TRAIN_SPLITS))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="output folder (default runs/dagger/TASK-OBS-sSEED)")
    p.set_defaults(func=cmd_dagger)

    p = sub.add_parser("distill", help="a camera (point-cloud) student of a trained state policy by DAgger: the "
                                       "teacher labels the student's own states; the best iteration on validation")
    p.add_argument("--teacher", required=True, help="the teacher's policy file (a state-observation policy, e.g. "
                                                    "src/csac_arm/rl/policies/open-door.pt or a run's best.pt)")
    p.add_argument("--obs", default="points", choices=list(POINT_OBS), help="points: learned segmenter; points-gt: "
                                                                            "ground-truth masks")
    p.add_argument("--sampler", default="fcua", choices=list(SAMPLER_VARIANTS),
                   help="the part point sampler (the paper's fcua, its ablations, the baselines)")
    p.add_argument("--iterations", type=int, default=6, help="DAgger iterations; more than a finished run in --out "
                                                               "had extends it from its last iteration")
    p.add_argument("--episodes", type=int, default=30, help="episodes collected per iteration")
    p.add_argument("--teacher-episodes", type=int, default=None,
                   help="episodes of iteration 0, which the teacher executes (default: --episodes)")
    p.add_argument("--beta", type=float, default=0.5, help="iteration i lets the teacher execute a share beta**i of "
                                                           "its episodes")
    p.add_argument("--noise", type=float, default=0.1, help="std of the noise on executed actions")
    p.add_argument("--epochs", type=int, default=8, help="passes over the aggregated data after each iteration")
    p.add_argument("--min-updates", type=int, default=400, help="fewest gradient steps after each iteration")
    p.add_argument("--val-episodes", type=int, default=20, help="validation episodes per iteration (sampled objects)")
    p.add_argument("--command", action="store_true", help="the student also reads which drawer the operator asks "
                   "for (its index from the bottom and the drawer count): the camera cannot tell alike handles apart")
    p.add_argument("--segmenter", default="", help="--obs points: the segmenter's weights (a file, or the name of "
                                                   "one in perception/weights/; default the shipped segmenter.pt)")
    p.add_argument("--predict", default="action", choices=["action", "state"],
                   help="action: the student imitates the teacher's actions; state: it estimates the teacher's task "
                        "state from the camera and the teacher acts on the estimate")
    p.add_argument("--near-floor", type=float, default=None,
                   help="--predict state: weigh each frame of the estimator's loss by 1 / max(tool-to-target distance, "
                        "this floor in metres), e.g. 0.05 (default: every frame alike)")
    p.add_argument("--centroids", action="store_true", help="the student's PointNet feature also carries the part "
                                                            "centroids (the handle's offset from the tool)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="output folder (default runs/distill/TASK-OBS-SAMPLER[-c]-sSEED)")
    p.set_defaults(func=cmd_distill)

    p = sub.add_parser("finetune", help="CSAC fine-tuning of a camera policy of the state route (distill --predict "
                                        "state) on its own camera estimate, from its teacher's run (resumable)")
    p.add_argument("policy", help="the estimated-state policy file (e.g. src/csac_arm/rl/policies/open-drawer-points.pt)")
    p.add_argument("--checkpoint", required=True, help="its teacher's run checkpoint (RUN/checkpoint.pt: the critics, "
                                                       "temperature and multiplier the policy file leaves out)")
    p.add_argument("--steps", type=int, default=20_000)
    p.add_argument("--theta", type=float, default=None, help="the constant budget (default: the teacher run's final "
                                                             "theta, in its budget unit)")
    p.add_argument("--eval-every", type=int, default=2_000, help="validation evaluations (sampled objects) that pick "
                                                                 "the policy written")
    p.add_argument("--eval-episodes", type=int, default=20)
    p.add_argument("--update-after", type=int, default=1_000, help="steps collected before the first update")
    p.add_argument("--actor-update-after", type=int, default=2_000,
                   help="steps of critic-only updates (on the camera's inputs) before the actor moves")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="run folder (default runs/finetune/POLICY-sSEED); re-run to resume")
    p.set_defaults(func=cmd_finetune)

    p = sub.add_parser("adapt", help="fit the actor of a camera policy of the state route (distill --predict state) "
                                     "to its own camera estimate: DAgger with its teacher's true-state actions as "
                                     "labels (resumable)")
    p.add_argument("policy", help="the estimated-state policy file (e.g. src/csac_arm/rl/policies/open-drawer-points.pt)")
    p.add_argument("--iterations", type=int, default=6)
    p.add_argument("--episodes", type=int, default=30, help="episodes collected per iteration")
    p.add_argument("--noise", type=float, default=0.1, help="std of the noise on executed actions")
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--val-episodes", type=int, default=30, help="validation episodes (sampled objects) that pick "
                                                               "the iteration written")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="run folder (default runs/adapt/POLICY-sSEED); re-run to resume")
    p.set_defaults(func=cmd_adapt)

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
    p.add_argument("--control-mode", default="joint_delta", choices=CONTROL_MODES)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None)
    p.set_defaults(func=cmd_demos)

    perception = sub.add_parser("perception", help="segmentation data, training and evaluation")
    psub = perception.add_subparsers(dest="perception_command", required=True)
    p = psub.add_parser("make-data", help="render synthetic RGB-D frames with part masks (resumable shards)")
    p.add_argument("--out", default="data/seg")
    p.add_argument("--train", type=int, default=6000, help="training frames")
    p.add_argument("--val", type=int, default=600, help="held-out validation frames")
    p.add_argument("--shard-size", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_make_data)
    p = psub.add_parser("train-seg", help="train the segmenter on CPU (resumes from --out)")
    p.add_argument("--data", default="data/seg")
    p.add_argument("--out", default="runs/seg/segmenter.pt")
    p.add_argument("--epochs", type=int, default=20)
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--lr", type=float, default=3e-3)
    p.add_argument("--width", type=float, default=0.5, help="MobileNetV2 width multiplier")
    p.add_argument("--decoder-channels", type=int, default=32)
    p.add_argument("--rgbd", action="store_true", help="RGB-D input instead of RGB")
    p.add_argument("--input-scale", type=float, default=0.5, help="frame resize before the network (1: full "
                                                                  "resolution, 4x the compute; thin handles)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_train_seg)
    p = psub.add_parser("ship-seg", help="a deployable segmenter file from a train-seg checkpoint (no optimiser); "
                                         "runs name it with TrainConfig.segmenter / distill --segmenter")
    p.add_argument("checkpoint")
    p.add_argument("--out", required=True, help="e.g. src/csac_arm/perception/weights/segmenter-rgbd.pt")
    p.set_defaults(func=cmd_ship_seg)
    p = psub.add_parser("eval-seg", help="per-class IoU/F1 (micro), confusion matrix and predictions on held-out frames")
    p.add_argument("--weights", default=None, help="checkpoint (default: the shipped weights)")
    p.add_argument("--data", default="data/seg")
    p.add_argument("--out", default="out/seg")
    p.add_argument("--precision", choices=("fp32", "bf16"), default="fp32", help="bf16: under bfloat16 autocast")
    p.set_defaults(func=cmd_eval_seg)
    p = psub.add_parser("pretrain", help="pretrain the frozen PointNet encoder on privileged-state regression")
    p.add_argument("--out", default=None, help="default: the shipped file in src/csac_arm/perception/weights/")
    p.add_argument("--episodes", type=int, default=40, help="noisy oracle episodes per task (training instances)")
    p.add_argument("--epochs", type=int, default=60)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_pretrain)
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


if __name__ == "__main__":
    sys.exit(main())
