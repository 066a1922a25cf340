"""Part-guided perception (paper Section 3.2)."""

from pathlib import Path

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
"""The shipped weights (see weights/README.md for how they were made)."""
