"""A custom object's description checked against its compiled model (``custom.py``): the
errors for a description that can never succeed or that the oracle cannot plan for, each
naming the field and the fix, and the grasp site's closing-axis sign normalised."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from .base import ArticulatedObject

SELF_OVERLAP = 2e-3  # m: parts of an object penetrating deeper than this at the initial position are an error


def check_against_model(obj: ArticulatedObject, mjcf: Path) -> tuple[list[float], list[float]]:
    """Errors for a description that can never succeed or that the oracle cannot plan for;
    returns the root body's own pose (pos, quat) in the file."""
    try:
        model = obj.spec.copy().compile()
    except Exception as err:
        raise ValueError(f"custom object: {mjcf} does not compile: {err}") from err
    data = mujoco.MjData(model)
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, obj.joint)
    lo, hi = (float(x) for x in model.jnt_range[j])
    limited = bool(model.jnt_limited[j])
    where = f"custom object {mjcf.name}, joint {obj.joint!r}"
    if obj.target == 0:
        raise ValueError(f"{where}: target must be non-zero (progress is measured as a fraction of it)")
    if limited:
        if not (lo <= obj.init_range[0] and obj.init_range[1] <= hi):
            raise ValueError(f"{where}: init_range {list(obj.init_range)} lies outside the joint's range [{lo}, {hi}]")
        reach = [obj.init_range[0] + obj.target, obj.init_range[1] + obj.target] if obj.relative_target \
            else [obj.target]
        if not all(lo <= r <= hi for r in reach):
            hint = " (the joint opens towards negative q: use a negative target)" if lo < 0 <= hi and obj.target > 0 \
                and -obj.target >= lo else ""
            raise ValueError(f"{where}: target {obj.target} cannot be reached inside the joint's range "
                             f"[{lo}, {hi}]{hint}")
    data.qpos[model.jnt_qposadr[j]] = obj.init_range[0]
    mujoco.mj_forward(model, data)
    name = lambda g: mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)  # noqa: E731
    overlaps = sorted({(name(c.geom[0]), name(c.geom[1])) for c in data.contact[: data.ncon] if c.dist < -SELF_OVERLAP})
    if overlaps:
        listed = ", ".join(f"{a} / {b}" for a, b in overlaps[:6]) + (f" and {len(overlaps) - 6} more" if len(overlaps) > 6
                                                                      else "")
        raise ValueError(f"custom object {mjcf.name}: parts overlap at the initial joint position ({listed}); "
                         f"make those geoms visual-only (contype = conaffinity = 0), or set \"self_collision\": false")
    if obj.grasp_site:
        s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, obj.grasp_site)
        body = int(model.jnt_bodyid[j])
        subtree = {b for b in range(model.nbody) if _descends(model, b, body)}
        target_names = {g for g, c in obj.parts.items() if c == obj.target_part}
        others = [g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in subtree
                  and mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) not in target_names]
        if others:
            into = data.geom_xpos[others].mean(axis=0) - data.site_xpos[s]
            z = data.site_xmat[s].reshape(3, 3)[:, 2]
            if float(np.dot(z, into)) <= 0:
                raise ValueError(f"custom object {mjcf.name}: grasp_site {obj.grasp_site!r} has its z axis pointing "
                                 f"out of the part (z = {np.round(z, 3).tolist()}); its z axis is the approach "
                                 f"direction into the part: rotate the site by 180 degrees about x")
        # The fingers' closing axis (x) has two equivalent signs for the symmetric gripper;
        # the procedural objects' is +y or +z of the object frame. Take that one, so that
        # the part's orientation in the observation follows one convention.
        x = data.site_xmat[s].reshape(3, 3)[:, 0]
        if x[1] + x[2] < 0:
            flipped = np.empty(4)
            mujoco.mju_mulQuat(flipped, model.site_quat[s], np.array([0.0, 0.0, 0.0, 1.0]))  # 180 deg about z
            site = obj.spec.site(obj.grasp_site)
            site.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
            site.quat = flipped.tolist()
            obj.params["site_flipped"] = True
    return model.body_pos[1].tolist(), model.body_quat[1].tolist()


def _descends(model, b: int, ancestor: int) -> bool:
    while b > 0:
        if b == ancestor:
            return True
        b = int(model.body_parentid[b])
    return b == ancestor
