"""Cabinet of 1 to 3 stacked drawers; one of them is the target."""

from __future__ import annotations

from dataclasses import dataclass

from .base import LIMITED, SLIDE, ArticulatedObject, PartBuilder, chance, draw, object_stream, random_color
from .handles import BASE_HANDLES, HANDLE_TYPES, WIDE_HANDLES, HandleRanges, add_handle, draw_bar_style, range_families

WALL = 0.015  # carcass wall thickness (m)
GAP = 0.004  # clearance between a drawer and its opening (m)


@dataclass(frozen=True)
class DrawerRanges:
    """What a cabinet of drawers is drawn from (m, N s/m, N)."""

    width: tuple[float, float] = (0.36, 0.52)
    depth: tuple[float, float] = (0.32, 0.42)
    slot: tuple[float, float] = (0.14, 0.20)
    """Height of one drawer opening."""
    plinth: tuple[float, float] = (0.03, 0.12)
    plinth_three: tuple[float, float] = (0.03, 0.06)
    """The plinth of a cabinet of three drawers (lower, to keep the top one in reach)."""
    damping: tuple[float, float] = (1.0, 8.0)
    friction: tuple[float, float] = (0.0, 2.0)
    target: tuple[float, float] = (0.16, 0.22)
    handle_offset: tuple[float, float] = (0.0, 0.0)
    """Sideways offset of the handles, as a fraction of the room beside the handle."""
    handles: HandleRanges = BASE_HANDLES
    bare: float = 0.0
    """Probability of a bare front: the target drawer's front panel alone on its slide, with no
    carcass, no box behind it and no other drawers (MuJoCo Playground's cabinet); 0 draws nothing."""


BASE_DRAWERS = DrawerRanges()
WIDE_DRAWERS = DrawerRanges(width=(0.30, 0.70), depth=(0.28, 0.46), slot=(0.11, 0.26), plinth=(0.0, 0.16),
                            plinth_three=(0.0, 0.06), damping=(0.05, 10.0), friction=(0.0, 3.0),
                            target=(0.10, 0.22), handle_offset=(-0.8, 0.8), handles=WIDE_HANDLES)
RANGES = range_families(BASE_DRAWERS, WIDE_DRAWERS, bare=0.4)
"""The drawers of each family; the 'sample-wider' split's are 40 % bare fronts."""


def make_drawer(instance_id: int, family: str = "base") -> ArticulatedObject:
    """Cabinet ``instance_id`` drawn from ``RANGES[family]`` (each family its own stream and name)."""
    name, rng = object_stream("drawer", instance_id, family)
    ranges = RANGES[family]
    n = int(rng.integers(1, 4))
    width, depth = draw(rng, ranges.width), draw(rng, ranges.depth)
    slot = draw(rng, ranges.slot)  # height of one drawer opening
    plinth = draw(rng, ranges.plinth if n < 3 else ranges.plinth_three)
    target_index = int(rng.integers(0, n))
    kind = str(rng.choice(HANDLE_TYPES))
    damping, friction = draw(rng, ranges.damping), draw(rng, ranges.friction)
    target = draw(rng, ranges.target)  # m
    body_rgba, front_rgba, handle_rgba = random_color(rng), random_color(rng), random_color(rng, 0.05, 0.5)
    offset = draw(rng, ranges.handle_offset)
    bare = chance(rng, ranges.bare)
    style = draw_bar_style(rng, kind, ranges.handles)

    b = PartBuilder(name)
    root = b.spec.worldbody.add_body(name="root")
    hw = width / 2
    z0 = plinth
    if not bare:
        _add_carcass(b, root, n, width, depth, slot, plinth, body_rgba)

    inner_w = width - 2 * WALL - 2 * GAP
    box_h = slot - 2 * GAP
    box_d = depth - WALL - 0.02
    target = min(target, 0.85 * box_d)  # never binds for the base ranges
    handle = {}
    for k in range(n):
        if bare and k != target_index:
            continue
        zc = z0 + WALL + k * (slot + WALL) + slot / 2
        body = root.add_body(name="drawer" if k == target_index else f"drawer_{k}", pos=[0, 0, zc])
        body.add_joint(name="slide" if k == target_index else f"slide_{k}", type=SLIDE, axis=[-1, 0, 0],
                       range=[0, box_d * 0.9], limited=LIMITED, damping=damping, frictionloss=friction,
                       armature=0.05)
        # front panel (flush with the carcass front), bottom, sides, back: all the moving 'door'
        b.geom(body, "door", "box", [0.01, hw - WALL / 2, slot / 2 + WALL / 4], [-0.01, 0, 0], front_rgba, mass=1.0)
        if not bare:
            _add_box(b, body, inner_w, box_h, box_d, front_rgba)
        # every drawer gets a handle of the same style; only the target's has the grasp site
        room = max(hw - WALL - 0.13, 0.0)  # a bar of half length up to 12 cm (plus 1 cm) stays on the front
        h = add_handle(b, body, kind, face_x=-0.02, y=offset * room, z=0.0, vertical=False, rng=rng,
                       rgba=handle_rgba, site=k == target_index, ranges=ranges.handles, style=style)
        handle = h if k == target_index else handle
    # a bare front is one drawer: the operator's command (perception.wrapper.target_command)
    # says 1 of 1, as for Playground's cabinet; its panel keeps the drawn slot's height
    params = dict(n_drawers=1 if bare else n, target_index=0 if bare else target_index, width=width, depth=depth,
                  slot=slot, plinth=plinth, damping=damping, friction=friction, **handle)
    if ranges.bare > 0:  # recorded where drawn: the other families' params stay as they were
        params["bare"] = bare
    return ArticulatedObject(name=name, category="drawer", spec=b.spec, joint="slide",
                             target=float(target), relative_target=False, init_range=(0.0, 0.02),
                             parts=b.parts, grasp_site="grasp", params=params)


def _add_carcass(b: PartBuilder, root, n: int, width: float, depth: float, slot: float, plinth: float,
                 rgba) -> None:
    """The fixed cabinet: plinth, back, sides and the shelves between the ``n`` openings."""
    height = n * slot + (n + 1) * WALL
    hw, z0 = width / 2, plinth
    b.geom(root, "cabinet", "box", [depth / 2, hw, plinth / 2], [depth / 2, 0, plinth / 2], rgba)
    b.geom(root, "cabinet", "box", [WALL / 2, hw, height / 2], [depth - WALL / 2, 0, z0 + height / 2], rgba)
    for sy in (-1, 1):
        b.geom(root, "cabinet", "box", [depth / 2, WALL / 2, height / 2],
               [depth / 2, sy * (hw - WALL / 2), z0 + height / 2], rgba)
    for k in range(n + 1):  # shelves between the openings
        b.geom(root, "cabinet", "box", [depth / 2, hw, WALL / 2], [depth / 2, 0, z0 + k * (slot + WALL) + WALL / 2],
               rgba)


def _add_box(b: PartBuilder, body, inner_w: float, box_h: float, box_d: float, rgba) -> None:
    """A drawer's bottom, sides and back behind its front panel (part of the moving 'door')."""
    b.geom(body, "door", "box", [box_d / 2, inner_w / 2, 0.005], [box_d / 2, 0, -box_h / 2 + 0.005], rgba, mass=0.5)
    for sy in (-1, 1):
        b.geom(body, "door", "box", [box_d / 2, 0.005, box_h / 2 * 0.8], [box_d / 2, sy * (inner_w / 2 - 0.005),
               -box_h * 0.1], rgba, mass=0.3)
    b.geom(body, "door", "box", [0.005, inner_w / 2, box_h / 2 * 0.8], [box_d - 0.005, 0, -box_h * 0.1], rgba,
           mass=0.3)
