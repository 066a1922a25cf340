"""Cabinet with one hinged door (left or right hinge) and a bar, knob, U or lever handle."""

from __future__ import annotations

from dataclasses import dataclass

from .base import HINGE, LIMITED, ArticulatedObject, PartBuilder, chance, draw, object_stream, random_color
from .handles import BASE_HANDLES, HANDLE_TYPES, WIDE_HANDLES, HandleRanges, add_handle, add_lever, draw_bar_style, range_families

WALL = 0.018  # carcass wall and door thickness (m)


@dataclass(frozen=True)
class DoorRanges:
    """What a cabinet with a hinged door is drawn from (m, rad, N m s/rad, N m)."""

    width: tuple[float, float] = (0.34, 0.48)
    height: tuple[float, float] = (0.40, 0.60)
    depth: tuple[float, float] = (0.30, 0.40)
    plinth: tuple[float, float] = (0.0, 0.10)
    h_frac: tuple[float, float] = (0.35, 0.65)
    """Height of the handle, as a fraction of the door's."""
    edge: tuple[float, float] = (0.045, 0.08)
    """Distance of the handle from the door's free edge."""
    damping: tuple[float, float] = (0.05, 0.6)
    friction: tuple[float, float] = (0.0, 0.3)
    target: tuple[float, float] = (0.75, 1.0)
    min_handle_z: float = 0.0
    """Lowest handle height above the table (m): lower ones are raised to it."""
    horizontal: float = 0.0
    """Probability of a horizontal handle (0, the base doors: all vertical, nothing drawn)."""
    handles: HandleRanges = BASE_HANDLES
    lever: float = 0.0
    """Probability that the handle is a lever (``handles.add_lever``, ADROIT's door) instead;
    0 draws nothing, so the base and wide doors are what they were."""
    heavy: float = 0.0
    """Probability that the hinge's friction is drawn from ``heavy_friction`` instead (ADROIT's
    door: 2 N m); 0 draws nothing."""
    heavy_friction: tuple[float, float] = (0.6, 2.5)


BASE_DOORS = DoorRanges()
WIDE_DOORS = DoorRanges(width=(0.28, 0.60), height=(0.32, 0.72), depth=(0.26, 0.44), plinth=(0.0, 0.14),
                        h_frac=(0.25, 0.75), edge=(0.035, 0.12), damping=(0.02, 1.5), friction=(0.0, 0.6),
                        target=(0.35, 1.05), min_handle_z=0.15, horizontal=0.25, handles=WIDE_HANDLES)
RANGES = range_families(BASE_DOORS, WIDE_DOORS, lever=0.3, heavy=0.3, low=dict(h_frac=(0.05, 0.75), min_handle_z=0.12))
"""The doors of each family; the 'sample-wider' split's are 30 % levers, 30 % stiff hinges, the
'sample-wider-low' split's the same with handles down to 12 cm above the table."""


def make_door(instance_id: int, family: str = "base") -> ArticulatedObject:
    """Cabinet ``instance_id`` drawn from ``RANGES[family]`` (each family its own stream and name)."""
    name, rng = object_stream("door", instance_id, family)
    ranges = RANGES[family]
    width, height, depth = draw(rng, ranges.width), draw(rng, ranges.height), draw(rng, ranges.depth)
    plinth = draw(rng, ranges.plinth)
    hinge = str(rng.choice(["left", "right"]))  # as seen from the robot (left is +y)
    kind = str(rng.choice(HANDLE_TYPES))
    h_frac, edge = draw(rng, ranges.h_frac), draw(rng, ranges.edge)
    damping, friction = draw(rng, ranges.damping), draw(rng, ranges.friction)
    target = draw(rng, ranges.target)  # rad
    body_rgba, door_rgba, handle_rgba = random_color(rng), random_color(rng), random_color(rng, 0.05, 0.5)
    vertical = not chance(rng, ranges.horizontal)
    style = draw_bar_style(rng, kind, ranges.handles)
    lever = chance(rng, ranges.lever)
    if chance(rng, ranges.heavy):
        friction = draw(rng, ranges.heavy_friction)
    if not vertical and not lever:
        edge = max(edge, 0.15)  # a horizontal bar (half length <= 12 cm) stays on the door

    b = PartBuilder(name)
    root = b.spec.worldbody.add_body(name="root")
    z0, z1 = plinth, plinth + height
    hw = width / 2
    if plinth > 0.005:
        b.geom(root, "cabinet", "box", [depth / 2, hw, plinth / 2], [depth / 2, 0, plinth / 2], body_rgba)
    b.geom(root, "cabinet", "box", [WALL / 2, hw, height / 2], [depth - WALL / 2, 0, z0 + height / 2], body_rgba)
    for sy in (-1, 1):
        b.geom(root, "cabinet", "box", [depth / 2, WALL / 2, height / 2],
               [depth / 2, sy * (hw - WALL / 2), z0 + height / 2], body_rgba)
    for z in (z0 + WALL / 2, z1 - WALL / 2):
        b.geom(root, "cabinet", "box", [depth / 2, hw, WALL / 2], [depth / 2, 0, z], body_rgba)

    s = 1.0 if hinge == "left" else -1.0
    door = root.add_body(name="door", pos=[-WALL / 2, s * hw, 0])
    door.add_joint(name="hinge", type=HINGE, axis=[0, 0, -s], range=[0, 1.9],
                   limited=LIMITED, damping=damping, frictionloss=friction, armature=0.02)
    b.geom(door, "door", "box", [WALL / 2, hw, height / 2], [0, -s * hw, z0 + height / 2], door_rgba,
           mass=2.0)
    y, z = -s * (width - edge), max(z0 + h_frac * height, ranges.min_handle_z)
    if lever:  # its bar points towards the hinge (+s y), as a door lever's does
        handle = add_lever(b, door, face_x=-WALL / 2, y=y, z=z, vertical=vertical, towards=s, rng=rng,
                           rgba=handle_rgba, z_bounds=(z0, z1))
    else:
        handle = add_handle(b, door, kind, face_x=-WALL / 2, y=y, z=z, vertical=vertical, rng=rng, rgba=handle_rgba,
                            ranges=ranges.handles, z_bounds=(z0, z1), style=style)
    params = dict(width=width, height=height, depth=depth, plinth=plinth, hinge=hinge,
                  damping=damping, friction=friction, **handle)
    return ArticulatedObject(name=name, category="door", spec=b.spec, joint="hinge",
                             target=float(target), relative_target=False, init_range=(0.0, 0.05),
                             parts=b.parts, grasp_site="grasp", params=params)

