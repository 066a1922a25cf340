"""Procedural articulated objects and the fixed train / test split.

An object is a pure function of (category, instance id). Splits:
  train:  ids 0..3 (4 per category, as in the paper)
  test:   ids 1000..1019 (20 held-out per category)
  sample: a fresh id >= 1_000_000 drawn from the episode's generator
  sample-wide: a fresh id, built from the wide ranges (``WIDE_DOORS``...: handle standoff,
      proportions, damping, targets beyond the base ones) in a stream of its own, so that
      the base instances, the test ids among them, are what they were
  sample-wider: a fresh id from the wide ranges plus fronts that the wide split lacks
      (``handles.range_families``: bars without posts, square bars, a drawer's bare front
      panel without carcass, as MuJoCo Playground's cabinet), again in a stream of its own
  sample-wide-close: a fresh id from the wide ranges with half the handles 1.2-2.5 cm off
      their face (``handles.CLOSE_HANDLES``), in a stream of its own
  sample-wider-low: the wider objects with a door's handle drawn lower (ADROIT's door's grasp
      point is 15 cm above the table; the wider doors put 8.5 % of theirs below 20 cm), in a
      stream of its own; its drawers and valves are the wider ones
"""

from __future__ import annotations

import numpy as np

from .base import CATEGORIES, FAMILIES, PART_CLASSES, PART_ID, ArticulatedObject, instance_rng
from .custom import load_custom_object
from .door import make_door
from .drawer import make_drawer
from .valve import make_valve

TRAIN_IDS = (0, 1, 2, 3)
TEST_IDS = tuple(range(1000, 1020))
SAMPLE_MIN_ID = 1_000_000
SPLIT_FAMILY = {"train": "base", "test": "base", "sample": "base", "sample-wide": "wide", "sample-wider": "wider",
                "sample-wide-close": "wide-close", "sample-wider-low": "wider-low"}
"""Each split's range family (``FAMILIES``)."""
SPLITS = tuple(SPLIT_FAMILY)

_MAKERS = {"door": make_door, "drawer": make_drawer, "valve": make_valve}


def make_object(category: str, instance_id: int, family: str = "base") -> ArticulatedObject:
    """Build object ``instance_id`` of ``category`` ('door', 'drawer' or 'valve') from the
    ranges of ``family`` (``FAMILIES``; a split's is ``SPLIT_FAMILY[split]``)."""
    if category not in _MAKERS:
        raise ValueError(f"unknown object category {category!r}; known: {sorted(_MAKERS)}")
    if family not in FAMILIES:
        raise ValueError(f"unknown object family {family!r}; known: {FAMILIES}")
    return _MAKERS[category](int(instance_id), family=family)


def split_ids(split: str) -> tuple[int, ...]:
    """Instance ids of a fixed split ('train' or 'test')."""
    if split == "train":
        return TRAIN_IDS
    if split == "test":
        return TEST_IDS
    raise ValueError(f"split {split!r} has no fixed ids; fixed splits: train, test (or a sampled one: "
                     f"{[s for s in SPLITS if s.startswith('sample')]})")


def draw_instance(split: str, rng: np.random.Generator) -> int:
    """An instance id of ``split`` drawn with ``rng``."""
    if split.startswith("sample") and split in SPLITS:
        return int(rng.integers(SAMPLE_MIN_ID, 2**31 - 1))
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; known: {SPLITS}")
    ids = split_ids(split)
    return int(ids[rng.integers(len(ids))])


__all__ = ["ArticulatedObject", "CATEGORIES", "FAMILIES", "PART_CLASSES", "PART_ID", "SPLITS", "SPLIT_FAMILY",
           "TEST_IDS", "TRAIN_IDS", "draw_instance", "instance_rng", "load_custom_object", "make_object", "split_ids"]
