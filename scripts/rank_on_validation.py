r"""Rank policies of one task on several validation sets, to choose what ships.

Used where candidates were validated on different object sets (a policy trained on the
generator's wide ranges validates on wide objects, the shipped one on base objects), so
their own val.json files do not rank them: every candidate is measured here on every set,
on the same episodes (seeds from ``VALIDATION_SEED``, never a test id). Rule (``--rule``):
'success', the highest mean success over the sets, then the lowest mean energy, as
`ship_policies.py` ranks on one set; 'within-se', the lowest mean energy among the policies
whose mean success is within one standard error of the best's (the binomial error of the
leader's mean over the sets: a leader at 100 % has none, and the rule is then 'success'), for
candidates that differ by an episode or two in 160 and by a fifth in energy
(results/cpu-scratch-wider-low-door/README.md). Declare the rule before reading the figures.
Results go to ``--json`` after each evaluation (atomic), so a rerun resumes; each entry
is keyed by the file's path, a hash of its bytes and a hash of what measured it (the package's
source, torch and MuJoCo versions, the CPU's model and flags), so a file that changed since (a reshipped
policy, a run's checkpoint.pt that has trained on), or one measured by other code or on another
machine, is measured again, never read back stale: the same policy file moved by an episode of
50 between two sessions (results/cpu-scratch-wide/door-s2/README.md), so a ranking compares
candidates measured in one setting.

    .venv/bin/python scripts/rank_on_validation.py src/csac_arm/rl/policies/open-drawer.pt \\
        runs/cpu-scratch-wide/open-drawer/csac-scratch/seed0/best.pt \\
        --set sample:20 --set sample-wide:40 --json results/cpu-scratch-wide/drawer-ranking.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

from csac_arm.common.io import atomic_write_json
from csac_arm.experiments.evaluate import evaluate_checkpoint
from csac_arm.rl.checkpoint import load_agent
from csac_arm.rl.config import VALIDATION_SEED

KEYS = ("success_rate", "energy", "steps_to_success", "cost_per_step")


def parse_set(text: str) -> tuple[str, int]:
    split, _, n = text.partition(":")
    if not split or not n.isdigit() or int(n) <= 0:
        raise argparse.ArgumentTypeError(f"--set wants SPLIT:EPISODES (e.g. sample-wide:40), got {text!r}")
    return split, int(n)


def file_id(path: str) -> str:
    """The first 12 hex digits of the file's SHA-256: what an entry was measured on."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:12]


def setting_id() -> str:
    """The first 12 hex digits of a hash of what evaluates: the package's Python source, the
    torch and MuJoCo versions and the CPU's model and flags (floating point differs between
    CPUs; two EPYCs of these sessions share the model name "AMD EPYC", not the flags)."""
    import platform

    import mujoco
    import torch

    import csac_arm

    h = hashlib.sha256()
    for f in sorted(Path(csac_arm.__file__).parent.rglob("*.py")):
        h.update(f.read_bytes())
    cpuinfo = Path("/proc/cpuinfo")
    lines = cpuinfo.read_text().splitlines() if cpuinfo.exists() else []
    cpu = [next((x for x in lines if x.startswith(k)), "") for k in ("model name", "flags")]
    h.update(f"{torch.__version__} {mujoco.__version__} {platform.processor()} {cpu}".encode())
    return h.hexdigest()[:12]


def rank(scores: dict[str, tuple[float, float]], se: dict[str, float], rule: str) -> list[str]:
    """Policies best first; scores: (mean success, mean energy), se: the standard error of each mean success."""
    by_success = sorted(scores, key=lambda p: (scores[p][0], -scores[p][1]), reverse=True)
    if rule == "success":
        return by_success
    leader = by_success[0]
    near = [p for p in by_success if scores[p][0] >= scores[leader][0] - se[leader] - 1e-12]
    near.sort(key=lambda p: scores[p][1])
    return near + [p for p in by_success if p not in near]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("policies", nargs="+", help="checkpoints or shipped policy files of one task")
    ap.add_argument("--set", dest="sets", type=parse_set, action="append", required=True,
                    help="a validation set, SPLIT:EPISODES (repeatable)")
    ap.add_argument("--json", required=True, help="where the table goes (read back to resume)")
    ap.add_argument("--rule", choices=("success", "within-se"), default="success",
                    help="success first, or the least energy within one standard error of the best success")
    args = ap.parse_args()
    for p in args.policies:
        if not Path(p).is_file():
            raise SystemExit(f"rank_on_validation: no policy file {p}")
    tasks = {p: load_agent(p)[0].task for p in args.policies}  # before any evaluation, not after all of them
    if len(set(tasks.values())) != 1:
        raise SystemExit(f"rank_on_validation: the policies are of several tasks: {tasks}")
    setting = setting_id()
    ids = {p: f"{file_id(p)}/{setting}" for p in args.policies}
    out = Path(args.json)
    table = json.loads(out.read_text()) if out.exists() else {}
    for p in args.policies:
        for split, n in args.sets:
            key = f"{p}@{ids[p]} | {split}:{n}"
            if key not in table:
                r = evaluate_checkpoint(p, episodes=n, split=split, seed=VALIDATION_SEED)
                table[key] = {k: r[k] for k in KEYS} | {"task": r["task"]}
                atomic_write_json(out, table)
            print(f"{key}: success {table[key]['success_rate']:.2f}, energy {table[key]['energy']:.1f}", flush=True)

    scores, se = {}, {}  # policy -> (mean success, mean energy) over the sets; the mean success's error
    for p in args.policies:
        rows = [table[f"{p}@{ids[p]} | {s}:{n}"] for s, n in args.sets]
        rates = [r["success_rate"] for r in rows]
        scores[p] = (sum(rates) / len(rows), sum(r["energy"] for r in rows) / len(rows))
        se[p] = sum(q * (1 - q) / n for q, (_, n) in zip(rates, args.sets)) ** 0.5 / len(rows)
    ranked = rank(scores, se, args.rule)
    for i, p in enumerate(ranked):
        print(f"{i + 1}. {p}: mean validation success {scores[p][0]:.3f} (SE {se[p]:.3f}), "
              f"mean energy {scores[p][1]:.1f}")
    table["ranking"] = [dict(policy=p, file_id=ids[p], mean_success=scores[p][0], success_se=se[p],
                             mean_energy=scores[p][1]) for p in ranked]
    table["rule"] = args.rule
    table["sets"] = [f"{s}:{n}" for s, n in args.sets]
    table["validation_seed"] = VALIDATION_SEED
    atomic_write_json(out, table)


if __name__ == "__main__":
    main()
