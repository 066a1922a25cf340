"""Ray Tune backend of `csac-arm reproduce`: one Tune trial per grid trial, with the
config's resources per trial, on a local Ray instance or the cluster at ``address``.

Tune schedules; the trials' own folders carry the state: a finished trial (eval.json) is
not submitted again and an unfinished one resumes from its checkpoint, so an interrupted
grid is finished by running the same command again, with either backend.
"""

from __future__ import annotations

import os
from dataclasses import asdict
from pathlib import Path

from .grid import ExperimentConfig, experiment_from_dict, run_trial, trial_dir


def _trainable(config: dict) -> None:
    from ray import tune

    exp = experiment_from_dict(config["exp"])
    res = run_trial(exp, config["runs"], *config["trial"])
    tune.report({k: v for k, v in res.items() if isinstance(v, (int, float))})


def run_grid_ray(exp: ExperimentConfig, runs: Path, address: str | None = None) -> list[dict]:
    import json

    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray
    from ray import tune

    runs = Path(runs).resolve()
    todo = [t for t in exp.trials() if not (trial_dir(runs, *t) / "eval.json").exists()]
    if todo:
        started = not ray.is_initialized()
        if started:
            ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False)
        try:
            resources = {"cpu": exp.cpus_per_trial, "gpu": exp.gpus_per_trial}
            tuner = tune.Tuner(
                tune.with_resources(_trainable, resources),
                param_space=dict(trial=tune.grid_search([list(t) for t in todo]), exp=asdict(exp), runs=str(runs)),
                run_config=tune.RunConfig(name=exp.name, storage_path=str(runs / "_ray"), verbose=1,
                                          failure_config=tune.FailureConfig(max_failures=1)))
            grid = tuner.fit()
            errors = [r.error for r in grid if r.error is not None]
            if errors:
                raise RuntimeError(f"{len(errors)} Ray Tune trial(s) failed; the first: {errors[0]}")
        finally:
            if started:
                ray.shutdown()
    return [json.loads((trial_dir(runs, *t) / "eval.json").read_text()) for t in exp.trials()]
