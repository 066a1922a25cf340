r"""What each point sampler keeps of a part's learned mask (issue 12's sampler table, read).

The door teacher drives on the true state (so every sampler sees the same frames); at each
frame within 0.4 m of the handle, the camera wrapper's own pass of the learned segmenter
(K-pass uncertainty) labels the hand camera's pixels, and each sampler of ``VARIANTS`` draws its N_s handle
points from those labels, each keeping its own frame-consistency queue. Per sampler:

- purity: the share of its handle points whose true label (the simulator's) is handle;
- cover: the mean distance from a pixel labelled handle to the nearest sampled point (m);
- spread: the norm of the sampled points' per-axis standard deviation (m);
- centroid error: the distance from the sampled points' mean to the grasp target (m, median).

    .venv/bin/python scripts/sampler_coverage.py --teacher runs/distill/teachers/open-door.pt --episodes 10 \
        --json results/distill/sampler-coverage/door-rgbd.json
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from csac_arm.common.io import atomic_write_json
from csac_arm.envs import state_observation_space
from csac_arm.envs.objects import PART_ID
from csac_arm.perception import wrapper as W
from csac_arm.perception.sampling import PartPointSampler, SamplerConfig
from csac_arm.rl.buffer import ObsAdapter
from csac_arm.rl.config import VALIDATION_SEED
from csac_arm.rl.distill import load_teacher
from csac_arm.rl.env_factory import make_env_for
from csac_arm.rl.policy_file import load_policy
from csac_arm.rl.rollout import run_episode, to_env_action

VARIANTS = {"fcua": SamplerConfig(method="fcua"),
            "fcua-no-uncertainty": SamplerConfig(method="fcua", uncertainty_weights=False),
            "fcua-no-consistency": SamplerConfig(method="fcua", frame_consistency=False),
            "random": SamplerConfig(method="random"), "fps": SamplerConfig(method="fps"),
            "uniform": SamplerConfig(method="uniform")}
NEAR = 0.4  # m from the tool to the target: the frames where the handle is in view


class StateTeacher:
    """The teacher acting on the simulator's state beside a camera env (it drives; the camera only watches)."""

    def __init__(self, agent, cfg):
        self.agent, self.version = agent, cfg.obs_version
        self.adapt = ObsAdapter(state_observation_space(cfg.task, cfg.obs_version))

    def reset(self, env) -> None:
        self.base, self.low, self.high = env.unwrapped, env.action_space.low, env.action_space.high

    def act(self, obs) -> np.ndarray:
        vec = self.adapt(self.base.state_observation(self.version))[0]
        return to_env_action(self.agent.act(vec, deterministic=True), self.low, self.high)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--teacher", required=True, help="a state policy file of the task")
    ap.add_argument("--camera", default="src/csac_arm/rl/policies/open-door-points.pt",
                    help="a camera policy file whose observation config (segmenter, task) is used")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg, _ = load_policy(args.camera)
    env = make_env_for(cfg, "sample")
    wrap = env
    while not isinstance(wrap, W.PartPointCloudWrapper):
        wrap = wrap.env
    base = env.unwrapped
    samplers = {k: PartPointSampler(v, seed=0) for k, v in VARIANTS.items()}
    rows = {k: dict(purity=[], cover=[], spread=[], centroid_error=[]) for k in VARIANTS}
    frame = wrap.part_frame

    def part_frame(obs):  # the wrapper's one segmenter pass per frame, read by every sampler too
        tool, world, labels, unc = frame(obs)
        d, sc = base.data, base.scene
        target_class = PART_ID[sc.obj.target_part]
        on = labels == target_class
        near = np.linalg.norm(base.target_point() - d.site_xpos[sc.tcp_site]) < NEAR
        true = np.where(obs["depth"] >= W.DEPTH_FAR, len(W.PART_CLASSES) - 1, obs["seg"])[on]
        tool_on, world_on = tool[on], world[on]
        for k, s in samplers.items():
            feats, present = s.sample(tool, labels, unc, consistency_points=world)  # every frame: the queues
            slot = list(s.cfg.parts).index(target_class)
            if not near or on.sum() < 5 or present[slot] < 0.5:
                continue
            picked = feats[slot * s.cfg.n_points:(slot + 1) * s.cfg.n_points, :3]
            idx = np.argmin(((tool_on[None] - picked[:, None]) ** 2).sum(-1), axis=1)  # the pixels drawn
            pts = world_on[idx]
            rows[k]["purity"].append(float(np.mean(true[idx] == target_class)))
            rows[k]["cover"].append(float(np.sqrt(((world_on[:, None] - pts[None]) ** 2).sum(-1)).min(1).mean()))
            rows[k]["spread"].append(float(np.linalg.norm(pts.std(0))))
            rows[k]["centroid_error"].append(float(np.linalg.norm(pts.mean(0) - base.target_point())))
        return tool, world, labels, unc

    wrap.part_frame = part_frame
    teacher_cfg, teacher, _ = load_teacher(args.teacher)
    policy = StateTeacher(teacher, teacher_cfg)
    for e in range(args.episodes):
        for s in samplers.values():
            s.reset(VALIDATION_SEED + e)
        run_episode(env, policy, seed=VALIDATION_SEED + e)
    out = dict(teacher=args.teacher, camera=args.camera, segmenter=cfg.segmenter, episodes=args.episodes,
               first_seed=VALIDATION_SEED, split="sample", samplers={
                   k: dict(frames=len(v["purity"]), purity=float(np.mean(v["purity"])), cover_m=float(np.mean(v["cover"])),
                           spread_m=float(np.mean(v["spread"])), centroid_error_m=float(np.median(v["centroid_error"])))
                   for k, v in rows.items()})
    for k, v in out["samplers"].items():
        print(f"{k:20s} frames {v['frames']:4d}  purity {v['purity']:.3f}  cover {1000 * v['cover_m']:.1f} mm  "
              f"spread {1000 * v['spread_m']:.1f} mm  centroid error {1000 * v['centroid_error_m']:.1f} mm")
    if args.json:
        atomic_write_json(args.json, out)


if __name__ == "__main__":
    main()
