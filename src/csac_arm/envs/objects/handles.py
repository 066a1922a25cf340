"""Handles on a front face: bar, knob and U-shaped (doors and drawers), and a door's lever."""

from __future__ import annotations

from dataclasses import dataclass, replace

import mujoco
import numpy as np

from ..robot import PAD_HALF
from .base import PartBuilder, chance, draw

HANDLE_TYPES = ("bar", "knob", "u")
STANDOFF = 0.06  # distance (m) of the grasped section in front of the face: clears the pads
KNOB_MIN_STANDOFF = 0.035  # a knob's disc (half length 1.2 cm) must clear the face
PAD_CLEARANCE = PAD_HALF[2] + 0.01  # tool point to face (m): the 7 cm pads' tips stop 1 cm short of it


@dataclass(frozen=True)
class HandleRanges:
    """What a handle's shape is drawn from; a range (lo, hi) with lo == hi draws nothing."""

    standoff: tuple[float, float] = (STANDOFF, STANDOFF)
    """Distance (m) of the grasped section in front of the face (knobs: at least
    ``KNOB_MIN_STANDOFF``)."""
    half: tuple[float, float] = (0.06, 0.10)
    """Half length (m) of a bar or U handle."""
    bar_radius: tuple[float, float] = (0.009, 0.013)
    u_radius: tuple[float, float] = (0.011, 0.015)
    knob_radius: tuple[float, float] = (0.018, 0.026)
    square: float = 0.0
    """Probability that a bar's section is square (a box of side 2 x radius), as Playground's
    cabinet's; 0 draws nothing, so the base and wide handles are what they were."""
    floating: float = 0.0
    """Probability that a bar has no posts: it stands off its face on nothing (held by its
    body, not by geometry), as Playground's cabinet's; 0 draws nothing."""
    close: float = 0.0
    """Probability that a handle's standoff is drawn from ``close_standoff`` instead (the
    learned drawer opens half the bars that close, the oracle nine in ten); 0 draws nothing."""
    close_standoff: tuple[float, float] = (0.012, 0.025)
    """The close handles' standoff (m)."""


BASE_HANDLES = HandleRanges()
WIDE_HANDLES = HandleRanges(standoff=(0.012, 0.075), half=(0.04, 0.12), bar_radius=(0.006, 0.016),
                            u_radius=(0.008, 0.016), knob_radius=(0.015, 0.03))
"""The 'sample-wide' split's handles: a bar as close to its face as Playground's cabinet
(1 cm) or further than the base's 6 cm, shorter and longer, thinner and thicker."""
WIDER_HANDLES = replace(WIDE_HANDLES, square=0.5, floating=0.5)
"""The 'sample-wider' split's: the wide ones, half of the bars square, half without posts."""
CLOSE_HANDLES = replace(WIDE_HANDLES, close=0.5)
"""The 'sample-wide-close' split's: the wide ones, half of them drawn 1.2-2.5 cm off their face
(the wide draws put a fifth there; a knob still keeps ``KNOB_MIN_STANDOFF``)."""


def draw_bar_style(rng: np.random.Generator, kind: str, ranges: HandleRanges) -> dict | None:
    """The bar's section and posts of an object's handles (``add_handle``'s ``style``), drawn once
    per object so that all its handles look alike; None, drawing nothing, where the ranges hold
    neither (the base and wide families)."""
    if ranges.square == 0 and ranges.floating == 0:
        return None
    square = kind == "bar" and chance(rng, ranges.square)
    posts = not (kind == "bar" and chance(rng, ranges.floating))
    return dict(square=square, posts=posts)


def range_families(base, wide, low: dict | None = None, **wider) -> dict:
    """The ``FAMILIES`` of an object kind's ranges (doors, drawers) from its base and wide
    ones: 'wider' the wide ones with ``WIDER_HANDLES`` and the fields ``wider`` sets (a
    drawer's bare fronts), 'wide-close' the wide ones with ``CLOSE_HANDLES``, 'wider-low' the
    wider ones with the fields ``low`` sets (none: the wider ones)."""
    wider_ranges = replace(wide, handles=WIDER_HANDLES, **wider)
    return {"base": base, "wide": wide, "wider": wider_ranges, "wide-close": replace(wide, handles=CLOSE_HANDLES),
            "wider-low": replace(wider_ranges, **(low or {}))}


def frame_quat(x_axis: np.ndarray, z_axis: np.ndarray) -> list[float]:
    """Quaternion of the frame with the given x and z axes (orthonormal)."""
    mat = np.column_stack([x_axis, np.cross(z_axis, x_axis), z_axis])
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, mat.reshape(-1))
    return list(quat)


def add_grasp_site(body: mujoco.MjsBody, centre: np.ndarray, face_x: float, vertical: bool) -> None:
    """The ``grasp`` site at the grasped section's ``centre``, approach axis into the face,
    fingers closing across the bar. The tool point sits mid-pad, so a handle closer to its
    face than PAD_CLEARANCE (half the pads' 7 cm, plus 1 cm) is pinched near the pads' tips:
    the site (the tool's target) stands off the face by at least PAD_CLEARANCE."""
    finger = np.array([0.0, 1.0, 0.0]) if vertical else np.array([0.0, 0.0, 1.0])
    site_pos = centre.copy()
    site_pos[0] = min(centre[0], face_x - PAD_CLEARANCE)
    body.add_site(name="grasp", pos=list(site_pos), quat=frame_quat(finger, np.array([1.0, 0.0, 0.0])),
                  size=[0.01, 0, 0], rgba=[0, 1, 0, 0.5], group=4)


def add_handle(b: PartBuilder, body: mujoco.MjsBody, kind: str, face_x: float, y: float,
               z: float, vertical: bool, rng: np.random.Generator, rgba, site: bool = True,
               ranges: HandleRanges = BASE_HANDLES, z_bounds: tuple[float, float] | None = None,
               style: dict | None = None) -> dict:
    """Add a handle on the face x = ``face_x`` (front towards -x) centred at (y, z),
    and the ``grasp`` site on ``body``; ``z_bounds``: the face's bottom and top, which a
    vertical bar or U handle stays 1 cm inside; ``style``: ``draw_bar_style``'s (None: a
    round bar on posts). Returns the handle's parameters."""
    square, posts = (False, True) if style is None else (style["square"], style["posts"])
    axis = np.array([0.0, 0.0, 1.0]) if vertical else np.array([0.0, 1.0, 0.0])
    standoff = draw(rng, ranges.standoff)
    if chance(rng, ranges.close):
        standoff = draw(rng, ranges.close_standoff)
    if kind == "knob":
        standoff = max(standoff, KNOB_MIN_STANDOFF)
        radius = draw(rng, ranges.knob_radius)
    else:
        half = draw(rng, ranges.half)
        radius = draw(rng, ranges.bar_radius if kind == "bar" else ranges.u_radius)
        standoff = max(standoff, radius + 0.004)  # the grasped section clears its face
        if vertical and z_bounds is not None:  # neither bounds binds for the base ranges
            z = float(np.clip(z, z_bounds[0] + half + 0.01, z_bounds[1] - half - 0.01))
    x_grip = face_x - standoff
    centre = np.array([x_grip, y, z])
    if kind == "knob":
        b.geom(body, "handle", "cylinder", [0.008], rgba=rgba,
               fromto=[face_x, y, z, x_grip + 0.01, y, z])
        b.geom(body, "handle", "cylinder", [radius, 0.012], pos=centre, rgba=rgba,
               quat=frame_quat(np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])))
        params = dict(radius=radius, length=0.024)
    else:
        ends = [centre - 0.85 * half * axis, centre + 0.85 * half * axis]
        post_kind, post_r = ("cylinder", min(0.007, radius)) if kind == "bar" else ("capsule", radius)
        for end in ends if posts else ():
            b.geom(body, "handle", post_kind, [post_r], rgba=rgba,
                   fromto=[face_x, *end[1:], *end])
        if square:  # a box along the bar's axis, 2 x radius on each side of its section
            b.geom(body, "handle", "box", [radius, radius, radius] + half * axis - radius * axis, centre, rgba)
        else:
            shape = "cylinder" if kind == "bar" else "capsule"
            b.geom(body, "handle", shape, [radius], rgba=rgba,
                   fromto=[*(centre - half * axis), *(centre + half * axis)])
        params = dict(radius=radius, length=2 * half)
        if style is not None:  # recorded where drawn: the other families' params stay as they were
            params.update(square=square, posts=posts)
    if site:
        add_grasp_site(body, centre, face_x, vertical)
    return dict(handle_type=kind, handle_vertical=vertical, handle_pos=centre.tolist(), standoff=standoff, **params)


@dataclass(frozen=True)
class LeverRanges:
    """What a lever handle is drawn from (m): a hub post out of the face and a bar from its tip,
    as ADROIT's door (a 10 cm-thick hub, its bar 10 cm in front of the panel)."""

    standoff: tuple[float, float] = (0.05, 0.12)
    """Length of the hub from the face: the bar's axis stands this far in front of it."""
    hub_radius: tuple[float, float] = (0.02, 0.05)
    length: tuple[float, float] = (0.12, 0.22)
    """Length of the bar from the hub's axis to its free end."""
    radius: tuple[float, float] = (0.010, 0.020)
    """The bar's radius (a capsule)."""


LEVERS = LeverRanges()


def add_lever(b: PartBuilder, body: mujoco.MjsBody, face_x: float, y: float, z: float, vertical: bool,
              towards: float, rng: np.random.Generator, rgba, z_bounds: tuple[float, float],
              ranges: LeverRanges = LEVERS) -> dict:
    """Add a lever on the face x = ``face_x`` (front towards -x): a hub at (y, z) (a vertical
    lever's is raised so that the bar, hanging down from it, is centred at ``z``) and a bar from
    the hub's tip, down (``vertical``) or along ``towards`` * y (the hinge's side); the ``grasp``
    site on the bar far enough from the hub that the 3 cm-wide pads clear it. Returns the
    handle's parameters."""
    standoff, hub_r = draw(rng, ranges.standoff), draw(rng, ranges.hub_radius)
    length, radius = draw(rng, ranges.length), draw(rng, ranges.radius)
    x_bar = face_x - standoff
    if vertical:
        axis = np.array([0.0, 0.0, -1.0])
        z = float(np.clip(z + length / 2, z_bounds[0] + length + 0.01, z_bounds[1] - hub_r - 0.01))
    else:
        axis = np.array([0.0, towards, 0.0])
    hub = np.array([x_bar, y, z])
    b.geom(body, "handle", "cylinder", [hub_r], rgba=rgba, fromto=[face_x, y, z, *hub])
    b.geom(body, "handle", "capsule", [radius], rgba=rgba, fromto=[*hub, *(hub + length * axis)])
    grip = max(0.6 * length, hub_r + PAD_HALF[1] + 0.02)  # along the bar, from the hub's axis
    centre = hub + min(grip, length - PAD_HALF[1]) * axis
    add_grasp_site(body, centre, face_x, vertical)
    return dict(handle_type="lever", handle_vertical=vertical, handle_pos=centre.tolist(), standoff=standoff,
                radius=radius, length=length, hub_radius=hub_r)
