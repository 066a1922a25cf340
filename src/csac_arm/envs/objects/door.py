"""Cabinet with one hinged door (left or right hinge) and a bar, knob or U handle."""

from __future__ import annotations

from .base import HINGE, LIMITED, ArticulatedObject, PartBuilder, instance_rng, random_color
from .handles import HANDLE_TYPES, add_handle

WALL = 0.018  # carcass wall and door thickness (m)


def make_door(instance_id: int) -> ArticulatedObject:
    rng = instance_rng("door", instance_id)
    width, height, depth = rng.uniform(0.34, 0.48), rng.uniform(0.40, 0.60), rng.uniform(0.30, 0.40)
    plinth = rng.uniform(0.0, 0.10)
    hinge = str(rng.choice(["left", "right"]))  # as seen from the robot (left is +y)
    kind = str(rng.choice(HANDLE_TYPES))
    h_frac, edge = rng.uniform(0.35, 0.65), rng.uniform(0.045, 0.08)
    damping, friction = rng.uniform(0.05, 0.6), rng.uniform(0.0, 0.3)
    target = rng.uniform(0.75, 1.0)  # rad
    body_rgba, door_rgba, handle_rgba = random_color(rng), random_color(rng), random_color(rng, 0.05, 0.5)

    b = PartBuilder(f"door-{instance_id}")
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
    handle = add_handle(b, door, kind, face_x=-WALL / 2, y=-s * (width - edge),
                        z=z0 + h_frac * height, vertical=True, rng=rng, rgba=handle_rgba)
    params = dict(width=width, height=height, depth=depth, plinth=plinth, hinge=hinge,
                  damping=damping, friction=friction, **handle)
    return ArticulatedObject(name=f"door-{instance_id}", category="door", spec=b.spec, joint="hinge",
                             target=float(target), relative_target=False, init_range=(0.0, 0.05),
                             parts=b.parts, grasp_site="grasp", params=params)

