"""One body of a larger MJCF scene as an object file of its own (the ``body`` field).

Other suites ship their articulated objects inside a scene: the robot's ``<include>``,
a floor, cameras, mocap targets, sensors and keyframes around the one body a user wants.
``body_spec`` keeps that body's subtree with the file's own ``<compiler>``, ``<default>``
and ``<asset>`` sections, and leaves out everything else: the other worldbody elements,
and the sections that name them (actuator, sensor, keyframe, contact, equality, tendon...).
Includes are expanded first where their files are there (ROBEL's stations put a valve's
whole body, its meshes and its default classes in included files) and left out where
they are not (Playground's scenes include the Panda, which its wheel does not ship), as
MuJoCo resolves them: relative to the main file's folder. Asset paths still resolve
against the source file's folder, and assets the kept body and the default classes do
not use are left out (the meshes of a robot an included file declares need not be
there). Files that put a comment before their XML declaration
(ROBEL's licence headers), which MuJoCo reads and a strict XML parser refuses, are read.
"""

from __future__ import annotations

import copy
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco

KEPT_SECTIONS = ("compiler", "default", "asset")
_DECLARATION = re.compile(r"<\?xml[^>]*\?>")
MAX_INCLUDE_DEPTH = 16


def read_mjcf(path: Path) -> ET.Element:
    """The root element of the MJCF file ``path``, XML declarations anywhere ignored."""
    try:
        return ET.fromstring(_DECLARATION.sub("", Path(path).read_text()))
    except ET.ParseError as err:
        raise ValueError(f"custom object: cannot parse {path}: {err}") from err


def expand_includes(elem: ET.Element, folder: Path, depth: int = 0) -> None:
    """Replace each ``<include file=...>`` under ``elem`` by the included file's children
    (recursively; paths relative to ``folder``, the main file's, as MuJoCo resolves them).
    An include whose file is missing is left out."""
    if depth > MAX_INCLUDE_DEPTH:
        raise ValueError(f"custom object: includes nested deeper than {MAX_INCLUDE_DEPTH} under {folder} (a cycle?)")
    for child in list(elem):
        if child.tag != "include":
            expand_includes(child, folder, depth)
            continue
        index = list(elem).index(child)
        elem.remove(child)
        path = folder / child.get("file", "")
        if not path.is_file():
            continue
        included = read_mjcf(path)
        expand_includes(included, folder, depth + 1)
        for k, sub in enumerate(list(included)):
            elem.insert(index + k, sub)


_REFERENCES = ("mesh", "material", "hfield", "texture", "skin")


def _asset_name(elem: ET.Element) -> str | None:
    """An asset's name as MuJoCo gives it: its ``name``, else its file's stem (meshes,
    textures, height fields and skins)."""
    name = elem.get("name")
    if name is None and elem.get("file"):
        name = Path(elem.get("file")).stem
    return name


def prune_assets(model: ET.Element) -> None:
    """Leave out the assets of ``model`` that neither its worldbody nor its default classes
    reference, directly or through a kept material."""
    used = {e.get(k) for section in model if section.tag in ("worldbody", "default")
            for e in section.iter() for k in _REFERENCES if e.get(k)}
    assets = [(section, e) for section in model if section.tag == "asset" for e in list(section)]
    for _, e in assets:
        if e.tag == "material" and e.get("name") in used:
            used |= {x.get("texture") for x in e.iter() if x.get("texture")}
    for section, e in assets:
        if e.tag in _REFERENCES and _asset_name(e) not in used:
            section.remove(e)


def body_spec(mjcf: Path, body: str) -> mujoco.MjSpec:
    """The MjSpec of ``body``'s subtree in ``mjcf``, alone in its worldbody."""
    source = read_mjcf(mjcf)
    expand_includes(source, mjcf.resolve().parent)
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
    prune_assets(out)
    try:
        spec = mujoco.MjSpec.from_string(ET.tostring(out, encoding="unicode"))
    except Exception as err:  # MuJoCo raises ValueError with the parser's message
        raise ValueError(f"custom object: body {body!r} of {mjcf} does not parse alone: {err}") from err
    folder = mjcf.resolve().parent
    spec.meshdir = str(folder / spec.meshdir) if spec.meshdir else str(folder)
    spec.texturedir = str(folder / spec.texturedir) if spec.texturedir else str(folder)
    return spec
