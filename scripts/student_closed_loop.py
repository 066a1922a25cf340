"""Where a distilled camera student leaves its teacher, in closed loop (issue 12).

Runs a student (``csac-arm distill``'s policy.pt) on its validation objects with its
teacher labelling every step, and prints per episode how far the student's action is
from the teacher's label, by step and by phase (near the target: tool within 5 cm).

  trace STUDENT TEACHER [--episodes N] [--teacher-drives]
      per-episode error; with --teacher-drives the teacher executes and the student only
      predicts (its error on the teacher's own states, on objects it never saw)
  handover STUDENT TEACHER --k 0,1,10 [--episodes N]
      validation success when the teacher executes the first k actions and the student the
      rest: how much of the student's failure its first actions explain

A diagnostic: it reads the simulator's state for the teacher, so no result of it is a
camera policy's.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from csac_arm.rl.buffer import ObsAdapter
from csac_arm.rl.checkpoint import load_agent
from csac_arm.rl.config import VALIDATION_SEED
from csac_arm.rl.distill import TeacherLabelled
from csac_arm.rl.env_factory import make_env_for
from csac_arm.rl.rollout import AgentPolicy, run_episode

NEAR = 0.05  # m: the tool this close to the target point counts as "near"


def _setup(student_path: str, teacher_path: str):
    scfg, student = load_agent(student_path)
    tcfg, teacher = load_agent(teacher_path)
    env = make_env_for(scfg, scfg.val_split)
    student_policy = AgentPolicy(student, ObsAdapter(env.observation_space))
    return env, (lambda beta: TeacherLabelled(teacher, tcfg, student_policy, beta, 0.0, np.random.default_rng(0)))


def trace(args) -> None:
    env, labelled = _setup(args.student, args.teacher)
    for ep in range(args.episodes):
        pol, predicted, dist = labelled(1.0 if args.teacher_drives else 0.0), [], []
        act = pol.act

        def step(obs, pol=pol, act=act, predicted=predicted):
            a = act(obs)
            predicted.append(pol.student.act(obs) if pol.teacher_acts else a)
            return a

        def on_step(o, a, r, nxt, term, info, dist=dist):
            b = env.unwrapped
            dist.append(float(np.linalg.norm(b.data.site_xpos[b.scene.tcp_site] - b.target_point())))

        pol.act = step
        st = run_episode(env, pol, seed=VALIDATION_SEED + ep, on_step=on_step)
        err = ((np.stack(predicted) - np.stack(pol.labels)) ** 2).mean(1)
        near = np.array(dist) < NEAR
        phase = lambda m, err=err: f"{err[m].mean():.3f}" if m.any() else "-"  # noqa: E731
        print(f"episode {ep}: success {st.success}, {len(err)} steps, closest {min(dist):.3f} m | squared error "
              f"step 0 {err[0]:.3f}, steps 1-10 {err[1:11].mean():.3f}, far {phase(~near)}, near {phase(near)}")


def handover(args) -> None:
    env, labelled = _setup(args.student, args.teacher)
    for k in [int(x) for x in args.k.split(",")]:
        succ = []
        for ep in range(args.episodes):
            pol, t = labelled(0.0), [0]
            act = pol.act

            def step(obs, pol=pol, act=act, t=t, k=k):
                a = act(obs)
                t[0] += 1
                return pol.labels[-1] if t[0] <= k else a

            pol.act = step
            succ.append(run_episode(env, pol, seed=VALIDATION_SEED + ep).success)
        print(f"teacher's first {k} actions: validation success {np.mean(succ):.2f} ({args.episodes} episodes)",
              flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(required=True)
    for name, fn in (("trace", trace), ("handover", handover)):
        p = sub.add_parser(name)
        p.add_argument("student")
        p.add_argument("teacher")
        p.add_argument("--episodes", type=int, default=10 if name == "trace" else 20)
        if name == "trace":
            p.add_argument("--teacher-drives", action="store_true")
        else:
            p.add_argument("--k", default="0,1,10")
        p.set_defaults(func=fn)
    args = ap.parse_args()
    torch.set_num_threads(1)
    args.func(args)


if __name__ == "__main__":
    main()
