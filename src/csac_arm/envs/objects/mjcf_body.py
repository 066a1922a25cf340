"""One body of a larger MJCF scene as an object file of its own (the ``body`` field).

Other suites ship their articulated objects inside a scene: the robot's ``<include>``,
a floor, cameras, mocap targets, sensors and keyframes around the one body a user wants.
``body_spec`` keeps that body's subtree with the file's own ``<compiler>``, ``<default>``
and ``<asset>`` sections, and leaves out everything else: the includes (often files of
the other suite that are not there), the other worldbody elements, and the sections that
name them (actuator, sensor, keyframe, contact, equality, tendon...). Asset paths still
resolve against the source file's folder.
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco

KEPT_SECTIONS = ("compiler", "default", "asset")


def body_spec(mjcf: Path, body: str) -> mujoco.MjSpec:
    """The MjSpec of ``body``'s subtree in ``mjcf``, alone in its worldbody."""
    try:
        source = ET.parse(mjcf).getroot()
    except ET.ParseError as err:
        raise ValueError(f"custom object: cannot parse {mjcf}: {err}") from err
    bodies = [e for e in source.iter("body") if e.get("name") == body]
    if not bodies:
        named = sorted(e.get("name") for e in source.iter("body") if e.get("name"))
        raise ValueError(f"custom object: body {body!r} not found in {mjcf}; its named bodies: {named}")
    out = ET.Element("mujoco", {"model": source.get("model", mjcf.stem)})
    for section in source:
        if section.tag in KEPT_SECTIONS:
            out.append(copy.deepcopy(section))
    world = ET.SubElement(out, "worldbody")
    world.append(copy.deepcopy(bodies[0]))
    try:
        spec = mujoco.MjSpec.from_string(ET.tostring(out, encoding="unicode"))
    except Exception as err:  # MuJoCo raises ValueError with the parser's message
        raise ValueError(f"custom object: body {body!r} of {mjcf} does not parse alone: {err}") from err
    folder = mjcf.resolve().parent
    spec.meshdir = str(folder / spec.meshdir) if spec.meshdir else str(folder)
    spec.texturedir = str(folder / spec.texturedir) if spec.texturedir else str(folder)
    return spec
