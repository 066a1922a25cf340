"""Hand-camera rendering: RGB, metric depth and part labels in two GL passes.

``mujoco.Renderer`` renders once per output (RGB, depth, segmentation: three passes and
three reads). Depth is read from the flat-shaded segmentation pass anyway, so we read
the segment ids and the depth of that one pass together: two passes, two reads.
The GL context and scene still come from ``mujoco.Renderer`` (it manages their
lifetime); its private fields are checked once, with the public three-pass path as a
fallback if a MuJoCo release renames them.
"""

from __future__ import annotations

import mujoco
import numpy as np

_FAST_FIELDS = ("_rect", "_scene", "_mjr_context", "_gl_context")


def cheap_gl(renderer: mujoco.Renderer) -> mujoco.Renderer:
    """No shadows, reflections or skybox (multisampling is off in the model: offsamples=0)."""
    flags = renderer.scene.flags
    flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
    flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
    flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
    return renderer


class PartCamera:
    """Renders one camera of a model; ``geom_part`` maps geom id -> part class id."""

    def __init__(self, model: mujoco.MjModel, height: int, width: int, geom_part: np.ndarray, other: int):
        self.renderer = cheap_gl(mujoco.Renderer(model, height, width))
        self.geom_part, self.other = geom_part, other
        self.fast = all(hasattr(self.renderer, f) for f in _FAST_FIELDS)
        extent = model.stat.extent
        near, far = np.float32(model.vis.map.znear * extent), np.float32(model.vis.map.zfar * extent)
        # Reverse-Z perspective coefficients, as mujoco.Renderer computes them.
        c = -(far + near) / (far - near)
        d = -(np.float32(2) * far * near) / (far - near)
        self._c, self._d = np.float32(-0.5) * c - np.float32(0.5), np.float32(-0.5) * d
        self._rgb = np.empty((height, width, 3), np.uint8)
        self._ids = np.empty((height, width, 3), np.uint8)
        self._depth = np.empty((height, width), np.float32)

    def render(self, data: mujoco.MjData, camera: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """rgb (H, W, 3) uint8, depth (H, W) float32 in metres, part labels (H, W) int16."""
        r = self.renderer
        r.update_scene(data, camera=camera)
        if not self.fast:
            return self._render_public()
        if r._gl_context:
            r._gl_context.make_current()
        scene, rect, con = r._scene, r._rect, r._mjr_context
        mujoco.mjr_render(rect, scene, con)
        mujoco.mjr_readPixels(self._rgb, None, rect, con)
        saved = scene.flags.copy()
        scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        try:
            mujoco.mjr_render(rect, scene, con)
            mujoco.mjr_readPixels(self._ids, self._depth, rect, con)
        finally:
            scene.flags[:] = saved
        depth = (self._d / (self._depth.astype(np.float64) + self._c)).astype(np.float32)
        ids = self._ids.astype(np.int32)
        segid = ids[..., 0] + (ids[..., 1] << 8) + (ids[..., 2] << 16)  # 0 is background
        labels = self._segid_to_part(scene)[segid]
        flip = r._gl_context is not None  # EGL/OSMesa images come bottom-up
        if flip:
            return np.flipud(self._rgb).copy(), np.flipud(depth).copy(), np.flipud(labels).copy()
        return self._rgb.copy(), depth, labels

    def _segid_to_part(self, scene: mujoco.MjvScene) -> np.ndarray:
        lut = np.full(scene.ngeom + 2, self.other, dtype=np.int16)
        for g in scene.geoms[: scene.ngeom]:
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM and g.objid >= 0:
                lut[g.segid + 1] = self.geom_part[g.objid]
        return lut

    def _render_public(self):
        r = self.renderer
        rgb = r.render().copy()
        r.enable_depth_rendering()
        depth = r.render().astype(np.float32)
        r.disable_depth_rendering()
        r.enable_segmentation_rendering()
        ids = r.render()
        r.disable_segmentation_rendering()
        geom = (ids[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids[..., 0] >= 0)
        labels = np.full(ids.shape[:2], self.other, dtype=np.int16)
        labels[geom] = self.geom_part[ids[..., 0][geom]]
        return rgb, depth, labels

    def close(self) -> None:
        self.renderer.close()
