"""The env a run trains (or evaluates) on, observation pipeline included."""

from __future__ import annotations

from .config import TrainConfig


def make_env_for(cfg: TrainConfig, split: str = "train", render_mode: str | None = None, objects=None,
                 perturb=None):
    """The task env of ``cfg`` on ``split`` ('train', 'sample' or 'test'), wrapped in the
    part point-cloud pipeline for point observations; a Gymnasium id other than the task
    envs' (e.g. 'Pendulum-v1', for tests) is made as it is. ``objects``: custom object files
    instead of the run's objects (e.g. a shipped policy on a user's objects); ``perturb``
    (``perception.perturb.CameraPerturbation``): what a real camera adds, for point
    observations."""
    import gymnasium as gym

    from ..envs import make_env

    frozen = cfg.obs.endswith("-frozen")
    kind = cfg.obs.removesuffix("-frozen")
    kw = dict(obs_mode="state" if kind == "state" else "rgbd", control_mode=cfg.control_mode, split=split,
              obs_version=cfg.obs_version, render_mode=render_mode)
    files = objects or cfg.objects  # given ones replace the run's own (evaluation on other objects)
    if files:
        from ..envs.objects import load_custom_object

        kw["objects"] = [load_custom_object(p) for p in files]
    if cfg.task.startswith("csac_arm/"):
        env = gym.make(cfg.task, **kw).unwrapped
    elif "/" in cfg.task or cfg.task.endswith("-v1"):
        return gym.make(cfg.task)
    else:
        env = make_env(cfg.task, **kw)
    if kind == "state":
        if perturb is not None and perturb.active:
            raise ValueError("camera perturbations act on point-cloud observations; this run observes the state")
        return env
    from ..perception.loading import load_encoder
    from ..perception.sampling import SAMPLER_VARIANTS
    from ..perception.wrapper import PartPointCloudWrapper

    env = PartPointCloudWrapper(env, seg_source="gt" if kind == "points-gt" else "learned",
                                sampler=SAMPLER_VARIANTS[cfg.sampler], encoder=load_encoder() if frozen else None,
                                seed=cfg.seed, command=cfg.command, segmenter_weights=cfg.segmenter,
                                **({"perturb": perturb} if perturb is not None else {}))
    if cfg.estimator:
        from .estimate import EstimatedTaskObservation, load_estimator

        env = EstimatedTaskObservation(env, load_estimator(cfg.estimator, cfg), cfg.task, cfg.obs_version)
    return env
