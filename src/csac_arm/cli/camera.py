"""``csac-arm`` commands that make camera policies from state policies or the oracle:
``dagger``, ``distill``, ``finetune``, ``adapt``."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..envs import CONTROL_MODES, TASK_NAMES
from ..perception.sampling import SAMPLER_VARIANTS
from ..rl.config import METHODS, OBS_KINDS, POINT_OBS, TRAIN_SPLITS


def cmd_distill(args) -> int:
    from ..rl.checkpoint import load_agent
    from ..rl.distill import DistillConfig, run_distill

    cfg = DistillConfig(teacher=args.teacher, obs=args.obs, sampler=args.sampler, seed=args.seed, iterations=args.iterations,
                        episodes=args.episodes, teacher_episodes=args.teacher_episodes, beta=args.beta,
                        noise=args.noise, epochs=args.epochs, min_updates=args.min_updates,
                        val_episodes=args.val_episodes, centroids=args.centroids, predict=args.predict,
                        command=args.command, segmenter=args.segmenter, near_floor=args.near_floor,
                        train_split=args.train_split, votes=args.votes,
                        near_clip=args.near_clip)
    tag = (f"{args.obs}-{args.sampler}" + ("-c" if args.centroids else "") + ("-state" if args.predict == "state" else "")
           + ("-cmd" if args.command else "") + (f"-{Path(args.segmenter).stem}" if args.segmenter else "")
           + (f"-near{100 * args.near_floor:g}" if args.near_floor is not None else "")
           + (f"-{args.train_split}" if args.train_split else "") + ("-votes" if args.votes else "")
           + (f"-clip{100 * args.near_clip[0]:g}-{100 * args.near_clip[1]:g}" if args.near_clip else ""))
    out = args.out or f"runs/distill/{load_agent(args.teacher)[0].task}-{tag}-s{args.seed}"
    res = run_distill(cfg, out)
    best = res["history"][res["best_iteration"]]
    print(f"{out}/policy.pt: iteration {res['best_iteration']}, validation success {100 * best['val_success_rate']:.0f} % "
          f"({cfg.val_episodes} episodes on sampled objects), energy {best['val_energy']:.1f}")
    return 0


def cmd_finetune(args) -> int:
    from ..rl.finetune import finetune_config, run_finetune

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
    from ..rl.adapt import AdaptConfig, run_adapt

    cfg = AdaptConfig(policy=args.policy, seed=args.seed, iterations=args.iterations, episodes=args.episodes,
                      noise=args.noise, lr=args.lr, val_episodes=args.val_episodes, anchor=not args.no_anchor)
    out = args.out or f"runs/adapt/{Path(args.policy).stem}-s{args.seed}"
    res = run_adapt(cfg, out)
    best = res["history"][res["best_iteration"] + 1]
    print(f"{out}/policy.pt: iteration {res['best_iteration']} (-1: as it came), validation success "
          f"{100 * best['val_success_rate']:.0f} % ({cfg.val_episodes} episodes on sampled objects), "
          f"energy {best['val_energy']:.1f}")
    return 0


def cmd_dagger(args) -> int:
    from ..rl.config import AgentConfig, TrainConfig
    from ..rl.dagger import DaggerConfig, run_dagger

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



def add_camera_commands(sub: argparse._SubParsersAction) -> None:
    """Register the camera-policy commands on the top-level subparsers ``sub``."""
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
    p.add_argument("--train-split", default=None, choices=list(TRAIN_SPLITS),
                   help="objects of the student's episodes and validation (default: the teacher's training split)")
    p.add_argument("--votes", action="store_true", help="--predict state: the target part's points vote for the "
                   "target point (each its position plus a predicted offset) instead of a regression from the pooled "
                   "feature")
    p.add_argument("--near-clip", type=float, nargs=2, default=None, metavar=("DISTANCE", "RADIUS"),
                   help="--predict state: the estimator drives and is validated with its target offset cut to RADIUS "
                        "within DISTANCE of the tool (metres; TaskStateEstimator.near_clip), e.g. 0.15 0.01")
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
    p.add_argument("--no-anchor", action="store_true", help="fit the estimate's frames only, without the teacher's "
                                                            "true-state inputs beside them (AdaptConfig.anchor)")
    p.add_argument("--out", default=None, help="run folder (default runs/adapt/POLICY-sSEED); re-run to resume")
    p.set_defaults(func=cmd_adapt)
