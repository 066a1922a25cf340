"""A valve on a fixed pipe: a hand-wheel (rim and spokes) or a lever, turning about a
horizontal axis that points away from the robot."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import FAMILIES, HINGE, LIMITED, ArticulatedObject, PartBuilder, draw, object_stream, random_color
from .handles import frame_quat

VALVE_TYPES = ("wheel", "lever")
RIM_SEGMENTS = 16


@dataclass(frozen=True)
class ValveRanges:
    """What a valve is drawn from (m, N m s/rad, N m, rad)."""

    hub_h: tuple[float, float] = (0.26, 0.40)
    wheel_radius: tuple[float, float] = (0.08, 0.13)
    lever_radius: tuple[float, float] = (0.10, 0.15)
    tube: tuple[float, float] = (0.008, 0.012)
    damping: tuple[float, float] = (0.05, 0.4)
    friction: tuple[float, float] = (0.1, 0.8)
    turn: tuple[float, float] = (np.pi / 2, 2 * np.pi / 3)


BASE_VALVES = ValveRanges()
WIDE_VALVES = ValveRanges(hub_h=(0.20, 0.46), wheel_radius=(0.06, 0.16), lever_radius=(0.08, 0.18),
                          tube=(0.006, 0.015), damping=(0.02, 0.8), friction=(0.05, 1.2),
                          turn=(np.pi / 3, 3 * np.pi / 4))
RANGES = {f: BASE_VALVES if f == "base" else WIDE_VALVES for f in FAMILIES}
"""Every family's valves but the base ones are the wide ones (a valve has no handle on a front),
each family in a stream of its own."""


def make_valve(instance_id: int, family: str = "base") -> ArticulatedObject:
    """Valve ``instance_id`` drawn from ``RANGES[family]`` (each family its own stream and name)."""
    name, rng = object_stream("valve", instance_id, family)
    ranges = RANGES[family]
    kind = str(rng.choice(VALVE_TYPES))
    hub_h = draw(rng, ranges.hub_h)
    radius = draw(rng, ranges.wheel_radius if kind == "wheel" else ranges.lever_radius)
    tube = draw(rng, ranges.tube)
    spokes = int(rng.integers(3, 6))
    damping, friction = draw(rng, ranges.damping), draw(rng, ranges.friction)
    turn = draw(rng, ranges.turn)  # rad; success past valve_success_fraction of it
    base_rgba, wheel_rgba = random_color(rng, 0.3, 0.7), random_color(rng)

    b = PartBuilder(name)
    root = b.spec.worldbody.add_body(name="root")
    pipe_x = 0.10
    b.geom(root, "fixlink", "box", [0.08, 0.08, 0.01], [pipe_x, 0, 0.01], base_rgba)
    b.geom(root, "fixlink", "cylinder", [0.035], rgba=base_rgba, fromto=[pipe_x, 0, 0.02, pipe_x, 0, hub_h + 0.05])
    b.geom(root, "fixlink", "cylinder", [0.028], rgba=base_rgba, fromto=[pipe_x, 0, hub_h, 0.014, 0, hub_h])
    b.geom(root, "fixlink", "cylinder", [0.045, 0.008], [0.06, 0, hub_h], base_rgba,
           quat=frame_quat(np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])))

    wheel = root.add_body(name="wheel", pos=[0, 0, hub_h])
    wheel.add_joint(name="stem", type=HINGE, axis=[1, 0, 0], range=[-10.0, 10.0], limited=LIMITED,
                    damping=damping, frictionloss=friction, armature=0.01)
    b.geom(wheel, "switchlink", "cylinder", [0.022], rgba=wheel_rgba, fromto=[-0.012, 0, 0, 0.012, 0, 0], mass=0.2)

    def on_circle(r, phi):
        return np.array([0.0, r * np.cos(phi), r * np.sin(phi)])

    offset = rng.uniform(0, 2 * np.pi / spokes)  # spoke phase
    if kind == "wheel":
        for k in range(RIM_SEGMENTS):
            p0 = on_circle(radius, 2 * np.pi * k / RIM_SEGMENTS)
            p1 = on_circle(radius, 2 * np.pi * (k + 1) / RIM_SEGMENTS)
            b.geom(wheel, "switchlink", "capsule", [tube], rgba=wheel_rgba, fromto=[*p0, *p1], mass=0.05)
        for k in range(spokes):
            phi = offset + 2 * np.pi * k / spokes
            b.geom(wheel, "switchlink", "capsule", [0.006], rgba=wheel_rgba,
                   fromto=[*on_circle(0.02, phi), *on_circle(radius, phi)], mass=0.03)
        grasp_phi = offset + np.pi / spokes  # midway between two spokes: the rim is free there
        grasp_pos = on_circle(radius, grasp_phi)
        finger = on_circle(1.0, grasp_phi)  # fingers close radially across the rim tube
    else:
        phi = offset
        b.geom(wheel, "switchlink", "capsule", [0.012], rgba=wheel_rgba,
               fromto=[*on_circle(0.02, phi), *on_circle(radius, phi)], mass=0.2)
        grasp_phi = phi
        grasp_pos = on_circle(0.8 * radius, phi)
        finger = on_circle(1.0, phi + np.pi / 2)  # fingers close across the lever
    wheel.add_site(name="grasp", pos=list(grasp_pos), quat=frame_quat(finger, np.array([1.0, 0.0, 0.0])),
                   size=[0.01, 0, 0], rgba=[0, 1, 0, 0.5], group=4)
    # Start with the grasp point in the upper half, ahead of the turn (q increases: the
    # point moves from +y over the top towards -y as seen from the robot).
    lo = np.radians(40) - grasp_phi
    params = dict(valve_type=kind, hub_height=hub_h, radius=radius, tube=tube, spokes=spokes,
                  damping=damping, friction=friction, turn=turn)
    return ArticulatedObject(name=name, category="valve", spec=b.spec, joint="stem",
                             target=float(turn), relative_target=True, init_range=(lo, lo + np.radians(50)),
                             parts=b.parts, grasp_site="grasp", params=params)
