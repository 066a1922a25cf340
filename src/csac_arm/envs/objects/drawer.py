"""Cabinet of 1 to 3 stacked drawers; one of them is the target."""

from __future__ import annotations

from .base import LIMITED, SLIDE, ArticulatedObject, PartBuilder, instance_rng, random_color
from .handles import HANDLE_TYPES, add_handle

WALL = 0.015  # carcass wall thickness (m)
GAP = 0.004  # clearance between a drawer and its opening (m)


def make_drawer(instance_id: int) -> ArticulatedObject:
    rng = instance_rng("drawer", instance_id)
    n = int(rng.integers(1, 4))
    width, depth = rng.uniform(0.36, 0.52), rng.uniform(0.32, 0.42)
    slot = rng.uniform(0.14, 0.20)  # height of one drawer opening
    plinth = rng.uniform(0.03, 0.12 if n < 3 else 0.06)
    target_index = int(rng.integers(0, n))
    kind = str(rng.choice(HANDLE_TYPES))
    damping, friction = rng.uniform(1.0, 8.0), rng.uniform(0.0, 2.0)
    target = rng.uniform(0.16, 0.22)  # m
    body_rgba, front_rgba, handle_rgba = random_color(rng), random_color(rng), random_color(rng, 0.05, 0.5)

    b = PartBuilder(f"drawer-{instance_id}")
    root = b.spec.worldbody.add_body(name="root")
    height = n * slot + (n + 1) * WALL
    hw = width / 2
    b.geom(root, "cabinet", "box", [depth / 2, hw, plinth / 2], [depth / 2, 0, plinth / 2], body_rgba)
    z0 = plinth
    b.geom(root, "cabinet", "box", [WALL / 2, hw, height / 2], [depth - WALL / 2, 0, z0 + height / 2], body_rgba)
    for sy in (-1, 1):
        b.geom(root, "cabinet", "box", [depth / 2, WALL / 2, height / 2],
               [depth / 2, sy * (hw - WALL / 2), z0 + height / 2], body_rgba)
    for k in range(n + 1):  # shelves between the openings
        b.geom(root, "cabinet", "box", [depth / 2, hw, WALL / 2], [depth / 2, 0, z0 + k * (slot + WALL) + WALL / 2],
               body_rgba)

    inner_w = width - 2 * WALL - 2 * GAP
    box_h = slot - 2 * GAP
    box_d = depth - WALL - 0.02
    handle = {}
    for k in range(n):
        zc = z0 + WALL + k * (slot + WALL) + slot / 2
        name = "drawer" if k == target_index else f"drawer_{k}"
        body = root.add_body(name=name, pos=[0, 0, zc])
        body.add_joint(name="slide" if k == target_index else f"slide_{k}", type=SLIDE, axis=[-1, 0, 0],
                       range=[0, box_d * 0.9], limited=LIMITED, damping=damping, frictionloss=friction,
                       armature=0.05)
        # front panel (flush with the carcass front), bottom, sides, back: all the moving 'door'
        b.geom(body, "door", "box", [0.01, hw - WALL / 2, slot / 2 + WALL / 4], [-0.01, 0, 0], front_rgba, mass=1.0)
        b.geom(body, "door", "box", [box_d / 2, inner_w / 2, 0.005], [box_d / 2, 0, -box_h / 2 + 0.005], front_rgba,
               mass=0.5)
        for sy in (-1, 1):
            b.geom(body, "door", "box", [box_d / 2, 0.005, box_h / 2 * 0.8], [box_d / 2, sy * (inner_w / 2 - 0.005),
                   -box_h * 0.1], front_rgba, mass=0.3)
        b.geom(body, "door", "box", [0.005, inner_w / 2, box_h / 2 * 0.8], [box_d - 0.005, 0, -box_h * 0.1],
               front_rgba, mass=0.3)
        # every drawer gets a handle of the same style; only the target's has the grasp site
        h = add_handle(b, body, kind, face_x=-0.02, y=0.0, z=0.0, vertical=False, rng=rng,
                       rgba=handle_rgba, site=k == target_index)
        handle = h if k == target_index else handle
    params = dict(n_drawers=n, target_index=target_index, width=width, depth=depth, slot=slot,
                  plinth=plinth, damping=damping, friction=friction, **handle)
    return ArticulatedObject(name=f"drawer-{instance_id}", category="drawer", spec=b.spec, joint="slide",
                             target=float(target), relative_target=False, init_range=(0.0, 0.02),
                             parts=b.parts, grasp_site="grasp", params=params)
