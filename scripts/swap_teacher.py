r"""An estimated-state camera policy with another state teacher (issue 12): the estimator of
a ``csac-arm distill --predict state`` file, a different teacher acting on its estimate
(``rl.estimate.with_teacher``), e.g. one trained with ``--target-noise``.

    .venv/bin/python scripts/swap_teacher.py src/csac_arm/rl/policies/open-drawer-points.pt \
        runs/cpu-scratch-wide-noisy/open-drawer/csac-scratch/seed0/best.pt runs/swap/open-drawer-points-noisy.pt
"""

from __future__ import annotations

import argparse

from csac_arm.rl.estimate import with_teacher


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("camera", help="an estimated-state policy file")
    ap.add_argument("teacher", help="a state policy file reading the same task state")
    ap.add_argument("out")
    args = ap.parse_args()
    with_teacher(args.camera, args.teacher, args.out)
    print(f"{args.out}: the estimator of {args.camera}, the teacher {args.teacher}")


if __name__ == "__main__":
    main()
