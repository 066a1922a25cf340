"""Environment-throughput benchmark: robosuite ``Door`` task with the ``Panda`` robot.

What it measures
    Wall-clock env steps per second of ``env.step(action)`` (physics substeps,
    controller, observation computation and, where enabled, offscreen rendering) at
    control_freq=20, in two configurations, built side by side in one process:

    a. ``no_camera``: use_camera_obs=False, has_offscreen_renderer=False,
       has_renderer=False (proprioception + object state only).
    b. ``camera``: eye-in-hand camera "robot0_eye_in_hand", 256x144 RGB + depth,
       offscreen EGL renderer with cheap GL settings (no shadows, no reflections,
       no multisampling; see ``apply_cheap_gl``).

    Actions are uniform random in the env's action space (seeded numpy rng, drawn
    before timing). Each env (hard_reset=False) is reset once, stepped ``--warmup`` steps (default 50;
    this also absorbs numba JIT compilation of the controller), then ``--steps`` steps
    (default 1000) are timed with time.perf_counter, ``--repeats`` times (default 3),
    alternating configurations between repeats. The horizon is set so no episode
    ends (and no reset happens) during timing. The median steps/s per configuration
    is reported as one JSON object on stdout; robosuite's log messages go to stderr.

How to run
    bash benchmarks/robosuite_venv.sh            # once: creates benchmarks/.robosuite-venv
    benchmarks/.robosuite-venv/bin/python benchmarks/robosuite_door.py [--steps N] [--repeats R]

This runs in its own venv (robosuite 1.5.2 + mujoco 3.9.0, numpy<2), not the
project's .venv. MUJOCO_GL and PYOPENGL_PLATFORM default to "egl" (headless).
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import os
import platform
import statistics
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"] if os.environ["MUJOCO_GL"] in ("egl", "osmesa") else "egl")

import numpy as np  # noqa: E402

with contextlib.redirect_stdout(sys.stderr):  # keep stdout for the JSON only
    import mujoco  # noqa: E402
    import robosuite as suite  # noqa: E402

CAMERA = "robot0_eye_in_hand"
CAM_H, CAM_W = 144, 256


def apply_cheap_gl(env) -> dict:
    """Make robosuite's offscreen rendering cheap; returns the settings in force.

    robosuite 1.5 has no constructor option for GL quality. Its base MJCF
    (robosuite/models/assets/base.xml) leaves <visual><quality> at MuJoCo's defaults
    (offsamples=4 -> 4x MSAA offscreen buffer, shadowsize=4096 -> shadow map), and
    its MjRenderContext (robosuite/utils/binding_utils.py) builds an MjrContext from
    the model plus an MjvScene with MuJoCo's default flags (shadows and reflections
    on). So, after env creation:
      1. set model.vis.quality.offsamples = 0 and shadowsize = 0 on the live model;
         both are read only when an MjrContext is created, so the render context's
         MjrContext is then rebuilt (free + _set_mujoco_context_and_buffers, exactly
         what robosuite's own MjRenderContext.update_offscreen_size does);
      2. clear mjRND_SHADOW and mjRND_REFLECTION in the render context's
         MjvScene.flags; robosuite's render() only toggles the segmentation flags and
         mjv_updateScene leaves the flags alone, so they stay off.
    Both live on the current MjSim / render context, which a *hard* reset throws
    away, hence the envs are made with hard_reset=False (reset() then only calls
    sim.reset(); the per-step cost is unchanged) and are never reset during timing.

    Why not an XML processor + hard reset: in robosuite 1.5.2 a hard reset creates a
    second EGL context, and when the garbage collector later frees the old render
    context, its __del__ frees the old MjrContext while the *new* GL context is
    current (deleting the new context's framebuffer objects, which have the same
    ids) and EGLGLContext.free() calls eglReleaseThread(). MuJoCo then silently draws
    nothing and read_pixels returns the uninitialised np.empty buffer: camera obs are
    garbage and "rendering" costs ~0.1 ms instead of ~14 ms (observed here).
    ``check_rendering`` guards against that.
    """
    ctx = env.sim._render_context_offscreen
    ctx.gl_ctx.make_current()
    env.sim.model.vis.quality.offsamples = 0
    env.sim.model.vis.quality.shadowsize = 0
    ctx.con.free()
    ctx._set_mujoco_context_and_buffers()
    ctx.scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
    ctx.scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
    settings = {
        "model_offsamples": int(env.sim.model.vis.quality.offsamples),
        "model_shadowsize": int(env.sim.model.vis.quality.shadowsize),
        "context_offSamples": int(ctx.con.offSamples),
        "context_shadowSize": int(ctx.con.shadowSize),
        "scene_shadow_flag": int(ctx.scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW]),
        "scene_reflection_flag": int(ctx.scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION]),
    }
    assert settings["context_offSamples"] == 0 and settings["context_shadowSize"] == 0, settings
    try:  # which GL implementation actually renders (llvmpipe = CPU software rendering)
        from OpenGL import GL

        settings["gl_renderer"] = GL.glGetString(GL.GL_RENDERER).decode()
        settings["gl_version"] = GL.glGetString(GL.GL_VERSION).decode()
    except Exception as exc:  # informational only
        settings["gl_renderer"] = f"unknown ({type(exc).__name__})"
    return settings


def check_rendering(env) -> dict:
    """Fail unless the eye-in-hand camera really renders (see apply_cheap_gl).

    Renders the current state twice: a real render is deterministic, has depth
    buffer values in [0, 1] that are not all equal, and a non-constant image;
    the uninitialised buffers returned when nothing is drawn fail this.
    """
    gc.collect()  # make any pending render-context finaliser run now, not mid-timing
    frames = [env.sim.render(camera_name=CAMERA, width=CAM_W, height=CAM_H, depth=True) for _ in range(2)]
    (rgb1, d1), (rgb2, d2) = frames
    ok = bool(
        np.array_equal(rgb1, rgb2)
        and np.array_equal(d1, d2)
        and np.all(np.isfinite(d1))
        and d1.min() >= 0.0
        and d1.max() <= 1.0
        and d1.std() > 0
        and rgb1.std() > 0
    )
    stats = {"ok": ok, "rgb_mean": float(rgb1.mean()), "depth_min": float(d1.min()), "depth_max": float(d1.max())}
    if not ok:
        raise RuntimeError(f"eye-in-hand camera is not rendering: {stats}")
    return stats


def make_env(camera: bool, horizon: int):
    common = dict(
        env_name="Door",
        robots="Panda",
        control_freq=20,
        horizon=horizon,
        hard_reset=False,  # keep one MjSim / render context (see apply_cheap_gl)
        has_renderer=False,
    )
    if camera:
        return suite.make(
            **common,
            has_offscreen_renderer=True,
            use_camera_obs=True,
            camera_names=CAMERA,
            camera_heights=CAM_H,
            camera_widths=CAM_W,
            camera_depths=True,
        )
    return suite.make(**common, has_offscreen_renderer=False, use_camera_obs=False)


def describe(env, obs) -> dict:
    ctrl = env.robots[0].composite_controller
    arm = ctrl.part_controllers.get("right")
    return {
        "composite_controller": type(ctrl).__name__,
        "arm_controller": type(arm).__name__ if arm is not None else None,
        "action_dim": int(env.action_dim),
        "model_timestep": float(env.model_timestep),
        "substeps_per_env_step": int(round(env.control_timestep / env.model_timestep)),
        "obs": {k: f"{tuple(np.shape(v))} {np.asarray(v).dtype}" for k, v in obs.items()},
    }


def time_steps(env, actions: np.ndarray) -> float:
    t0 = time.perf_counter()
    for a in actions:
        _, _, done, _ = env.step(a)
    dt = time.perf_counter() - t0
    assert not done, "episode ended during timing; horizon too short"
    return len(actions) / dt


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=1000, help="timed steps per repeat (default 1000)")
    p.add_argument("--repeats", type=int, default=3, help="timed repeats per configuration (default 3)")
    p.add_argument("--warmup", type=int, default=50, help="untimed steps before timing (default 50)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)

    horizon = args.warmup + args.steps * args.repeats + 10  # never reached during timing
    np.random.seed(args.seed)  # robosuite's own initialisation randomness uses the global rng
    rng = np.random.default_rng(args.seed)

    envs, info, actions = {}, {}, {}
    with contextlib.redirect_stdout(sys.stderr):
        for name, camera in (("no_camera", False), ("camera", True)):
            env = make_env(camera, horizon)
            gl = apply_cheap_gl(env) if camera else None
            obs = env.reset()  # soft reset (hard_reset=False): keeps the settings above
            info[name] = describe(env, obs)
            if gl is not None:
                info[name]["gl"] = gl
                info[name]["render_check_before"] = check_rendering(env)
            low, high = env.action_spec
            actions[name] = rng.uniform(low, high, size=(args.warmup + args.steps * args.repeats, low.shape[0]))
            for a in actions[name][: args.warmup]:
                env.step(a)
            envs[name] = env

        rates = {name: [] for name in envs}
        for r in range(args.repeats):
            for name, env in envs.items():  # alternate configs so drift hits both alike
                lo = args.warmup + r * args.steps
                rates[name].append(time_steps(env, actions[name][lo : lo + args.steps]))
                print(f"[robosuite_door] repeat {r}: {name} {rates[name][-1]:.1f} steps/s", file=sys.stderr)
        # the camera numbers are only meaningful if MuJoCo really rendered throughout
        info["camera"]["render_check_after"] = check_rendering(envs["camera"])
        for env in envs.values():
            env.close()

    result = {
        "robosuite_version": suite.__version__,
        "mujoco_version": mujoco.__version__,
        "no_camera_steps_per_s": statistics.median(rates["no_camera"]),
        "camera_steps_per_s": statistics.median(rates["camera"]),
        "all": {
            "no_camera_steps_per_s": rates["no_camera"],
            "camera_steps_per_s": rates["camera"],
            "steps": args.steps,
            "repeats": args.repeats,
            "warmup": args.warmup,
            "seed": args.seed,
            "control_freq": 20,
            "horizon": horizon,
            "camera": {"name": CAMERA, "height": CAM_H, "width": CAM_W, "depth": True},
            "MUJOCO_GL": os.environ["MUJOCO_GL"],
            "numpy_version": np.__version__,
            "python": platform.python_version(),
            "cpu_count": os.cpu_count(),
            "configs": info,
        },
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
