"""`csac-arm report RUNS`: the paper's Section 5 tables and figures from a runs folder.

Tables 4-6 (total energy, steps to success, success rate of the final policies on held-out
objects; mean +- std over seeds; "improvement" rows of CSAC against each baseline) as
Markdown and LaTeX, one block per initialisation ('demo', 'scratch'); the perception table
(Table 7) when issue 3's segmentation metrics are present. Figures (PNG): total energy per
evaluation checkpoint as box plots per method (Fig. 4), the training constraint cost with
the theta schedule dashed (Fig. 5), held-out success and return against env steps and
against wall-clock (learning curves). CSV files hold every number the figures show.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from ..common.io import atomic_write_bytes, atomic_write_csv
from ..envs import TASK_NAMES
from ..rl.config import METHODS
from .grid import INITS, parse_trial_dir
from .tables import render

LABEL = {"sac": "SAC", "sac-penalty": "SAC + r_energy", "csac": "CSAC (ours)"}
COLOR = {"sac": "tab:blue", "sac-penalty": "tab:orange", "csac": "tab:green"}


def load_runs(runs: str | Path) -> list[dict]:
    """Every trial folder under ``runs`` (RUNS/<task>/<method>-<init>/seed<k>) with its rows."""
    out = []
    for prog in sorted(Path(runs).glob("*/*/seed*/progress.csv")):
        trial = prog.parent
        parsed = parse_trial_dir(trial)
        if parsed is None:
            continue
        task, method, init, seed = parsed
        rows = list(csv.DictReader(prog.open()))
        ev, conf = trial / "eval.json", trial / "config.json"
        saved = json.loads(conf.read_text())["config"] if conf.exists() else {}  # rl.checkpoint.write_run_config
        unit = saved.get("agent", {}).get("budget_unit", "step")
        out.append(dict(task=task, method=method, init=init, seed=seed, rows=rows, budget_unit=unit,
                        final=json.loads(ev.read_text()) if ev.exists() else None))
    if not out:
        raise ValueError(f"no trials under {runs} (expected RUNS/<task>/<method>-<init>/seed<k>/progress.csv)")
    return out


def _f(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def summary(trials: list[dict]) -> list[dict]:
    """Per (init, task, method): mean and std over seeds of the final evaluation's metrics."""
    groups: dict[tuple, list[dict]] = {}
    for t in trials:
        if t["final"] is not None:
            groups.setdefault((t["init"], t["task"], t["method"]), []).append(t["final"])
    rows = []
    for (init, task, method), finals in sorted(groups.items()):
        row = dict(init=init, task=task, method=method, seeds=len(finals),
                   episodes=int(sum(f.get("eval_episodes", 0) for f in finals)))
        for k in ("energy", "steps_to_success", "success_rate", "work", "cost_per_step"):
            vals = np.array([_f(f.get(k)) for f in finals], dtype=float)
            vals = vals[np.isfinite(vals)]
            row[k] = float(vals.mean()) if len(vals) else math.nan
            row[k + "_std"] = float(vals.std()) if len(vals) else math.nan
        rows.append(row)
    return rows


def _pm(m: float, s: float, pct: bool = False) -> str:
    if not np.isfinite(m):
        return "n/a"
    return f"{100 * m:.1f} ± {100 * s:.1f} %" if pct else f"{m:.1f} ± {s:.1f}"


def _improvement(ours: float, base: float, lower_better: bool) -> str:
    if not (np.isfinite(ours) and np.isfinite(base)) or base == 0:
        return "n/a"
    if lower_better:
        return f"{100 * (base - ours) / base:+.1f} %"
    return f"{100 * (ours - base):+.1f} pp"


METRICS = (("energy", "Total energy per episode (Table 4)", True, False),
           ("steps_to_success", "Steps to success (Table 5)", True, False),
           ("success_rate", "Success rate (Table 6)", False, True))


def tables(rows: list[dict], oracle: dict[str, dict] | None = None) -> tuple[str, str]:
    """(Markdown, LaTeX) of Tables 4-6 for every initialisation in ``rows``: the cells are
    made once and rendered both ways."""
    md, tex = [], []
    by = {(r["init"], r["task"], r["method"]): r for r in rows}
    for init in [i for i in INITS if any(r["init"] == i for r in rows)]:
        tasks = [t for t in TASK_NAMES if any(r["init"] == init and r["task"] == t for r in rows)]
        methods = [m for m in METHODS if any(r["init"] == init and r["method"] == m for r in rows)]
        for key, title, lower, pct in METRICS:
            body = []
            for m in methods:
                body.append([LABEL[m]] + [_pm(by[(init, t, m)][key], by[(init, t, m)][key + "_std"], pct)
                                          if (init, t, m) in by else "n/a" for t in tasks])
            if "csac" in methods:
                for base in [m for m in methods if m != "csac"]:
                    body.append([f"improvement vs {LABEL[base]}"]
                                + [_improvement(by[(init, t, "csac")][key], by[(init, t, base)][key], lower)
                                   if (init, t, "csac") in by and (init, t, base) in by else "n/a" for t in tasks])
            if oracle:
                body.append(["scripted oracle (reference)"]
                            + [(f"{100 * oracle[t][key]:.1f} %" if pct else f"{oracle[t][key]:.1f}") if t in oracle
                               else "n/a" for t in tasks])
            header = ["method"] + tasks
            md += [f"### {title}: {init}-initialised", ""] + render(header, body, "md") + [""]
            tex += [f"% {title}: {init}-initialised"] + render(header, body, "tex") + [""]
    return "\n".join(md), "\n".join(tex)


def perception_table(metrics: dict, latency: dict | None = None) -> tuple[str, str]:
    """Table 7: per-class IoU/F1 and the micro (paper's reduction) and macro means."""
    classes = list(metrics["per_class"])
    header = ["metric"] + classes + ["micro (all)", "macro mean"]
    iou = [metrics["per_class"][c]["iou"] for c in classes] + [metrics["micro_iou"], metrics["mean_iou"]]
    f1 = [metrics["per_class"][c]["f1"] for c in classes] + [metrics["micro_f1"], metrics["mean_f1"]]
    body = [["IoU"] + [f"{v:.3f}" for v in iou], ["F1"] + [f"{v:.3f}" for v in f1]]
    md = ["### Perception (Table 7): held-out segmentation", ""] + render(header, body, "md") + [""]
    if latency:
        md += [f"Perception latency per frame: {latency}", ""]
    return "\n".join(md), "\n".join(render(header, body, "tex") + [""])


def _curve_rows(trials: list[dict]) -> list[dict]:
    out = []
    for t in trials:
        for r in t["rows"]:
            if r["kind"] == "eval":
                out.append(dict(task=t["task"], method=t["method"], init=t["init"], seed=t["seed"], step=int(r["step"]),
                                wall_s=_f(r.get("wall_s")), success_rate=_f(r["eval_success_rate"]),
                                ret=_f(r["eval_ret"]), energy=_f(r["eval_energy"])))
    return out


def _save(fig, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    atomic_write_bytes(path, buf.getvalue())


def _kilo_steps(ax) -> None:
    """Env-step ticks as 50k, 100k: six-digit labels run into each other on a narrow panel."""
    from matplotlib.ticker import FuncFormatter

    ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1000:g}k" if x else "0"))


def _groups(trials, task, init):
    return [(m, [t for t in trials if t["task"] == task and t["init"] == init and t["method"] == m])
            for m in METHODS]


def figures(trials: list[dict], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    tasks = [t for t in TASK_NAMES if any(x["task"] == t for x in trials)]
    inits = [i for i in INITS if any(x["init"] == i for x in trials)]

    # Fig. 4: total energy per evaluation checkpoint (after the start), box per method
    for init in inits:
        fig, axes = plt.subplots(1, len(tasks), figsize=(4.2 * len(tasks), 3.6), squeeze=False)
        for ax, task in zip(axes[0], tasks):
            data, labels, colors = [], [], []
            for m, ts in _groups(trials, task, init):
                vals = [_f(r["eval_energy"]) for t in ts for r in t["rows"] if r["kind"] == "eval" and int(r["step"]) > 0]
                if vals:
                    data.append(vals)
                    labels.append(LABEL[m])
                    colors.append(COLOR[m])
            if data:
                bp = ax.boxplot(data, patch_artist=True)
                ax.set_xticks(range(1, len(labels) + 1), labels, rotation=15)
                for patch, c in zip(bp["boxes"], colors):
                    patch.set_facecolor(c)
                    patch.set_alpha(0.5)
            ax.set_title(task)
            ax.set_ylabel("total energy per episode")
        fig.suptitle(f"Total energy per evaluation checkpoint ({init}-initialised, held-out objects)", y=1.03)
        _save(fig, out / f"fig4_energy_box_{init}.png")
        plt.close(fig)
        written.append(out / f"fig4_energy_box_{init}.png")

    # Fig. 5: training constraint cost (of training episodes, in theta's units) with theta dashed
    for init in inits:
        fig, axes = plt.subplots(1, len(tasks), figsize=(5.2 * len(tasks), 3.4), squeeze=False)
        fig.subplots_adjust(wspace=0.6)  # room for each panel's lambda axis
        for ax, task in zip(axes[0], tasks):
            groups = dict(_groups(trials, task, init))
            # One unit per panel, theta's (the CSAC runs' budget_unit): every method's rows carry both
            budgeted = groups["csac"] or [t for ts in groups.values() for t in ts]
            horizon = bool(budgeted) and budgeted[0].get("budget_unit") == "horizon"
            for m, ts in groups.items():
                steps, mean = _binned(ts, "ep_cost_per_horizon_step" if horizon else "ep_cost_per_step")
                if len(steps):
                    ax.plot(steps, mean, color=COLOR[m], label=LABEL[m])
            if budgeted:  # theta of the constrained runs (the other methods' configs carry one that does not act)
                rows = [r for r in budgeted[0]["rows"] if r["kind"] == "train"]
                ax.step([int(r["step"]) for r in rows], [_f(r["theta"]) for r in rows], "r--", where="post",
                        label="theta")
            lam_steps, lam = _binned(groups["csac"], "lam")
            if len(lam_steps):  # the multiplier beside the cost it answers (issue 10: does it settle?)
                ax2 = ax.twinx()
                ax2.plot(lam_steps, lam, ":", color=COLOR["csac"], label="lambda (CSAC)")
                ax2.set_ylabel("lambda", color=COLOR["csac"])
                ax2.legend(fontsize=8, loc="center right")
            ax.set_title(task)
            ax.set_xlabel("env steps")
            _kilo_steps(ax)
            ax.set_ylabel("constraint cost per horizon step" if horizon else "constraint cost per step")
        axes[0][0].legend(fontsize=8)
        fig.suptitle(f"Training constraint cost and lambda, mean over seeds ({init}-initialised)", y=1.03)
        _save(fig, out / f"fig5_cost_{init}.png")
        plt.close(fig)
        written.append(out / f"fig5_cost_{init}.png")

    # learning curves: success and return against steps and wall-clock, all inits in one figure
    for key, ylabel in (("success_rate", "held-out success rate"), ("ret", "held-out return")):
        for xkey, xlabel in (("step", "env steps"), ("wall_s", "wall-clock (s)")):
            if key == "ret" and xkey == "wall_s":
                continue
            fig, axes = plt.subplots(1, len(tasks), figsize=(4.2 * len(tasks), 3.4), squeeze=False)
            for ax, task in zip(axes[0], tasks):
                for init in inits:
                    for m, ts in _groups(trials, task, init):
                        x, mu, sd = _eval_curve(ts, key, xkey)
                        if len(x):
                            ls = "-" if init == "demo" else ":"
                            ax.plot(x, mu, ls, color=COLOR[m], label=f"{LABEL[m]}, {init}")
                            ax.fill_between(x, mu - sd, mu + sd, color=COLOR[m], alpha=0.12)
                ax.set_title(task)
                ax.set_xlabel(xlabel)
                if xkey == "step":
                    _kilo_steps(ax)
                ax.set_ylabel(ylabel)
            axes[0][0].legend(fontsize=7)
            fig.suptitle(f"{ylabel} (mean ± std over seeds)", y=1.03)
            name = f"curve_{'success' if key == 'success_rate' else 'return'}_{'steps' if xkey == 'step' else 'wall'}.png"
            _save(fig, out / name)
            plt.close(fig)
            written.append(out / name)
    return written


def _binned(ts: list[dict], key: str, bins: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Mean over seeds of a training-row metric, averaged within step bins."""
    rows = [(int(r["step"]), _f(r.get(key))) for t in ts for r in t["rows"] if r["kind"] == "train"]
    rows = [r for r in rows if math.isfinite(r[1])]  # a column the run lacks, or rows without it
    if not rows:
        return np.array([]), np.array([])
    s = np.array([r[0] for r in rows])
    v = np.array([r[1] for r in rows])
    edges = np.linspace(0, s.max(), bins + 1)
    idx = np.clip(np.digitize(s, edges) - 1, 0, bins - 1)
    keep = [b for b in range(bins) if np.any(idx == b)]
    return (np.array([(edges[b] + edges[b + 1]) / 2 for b in keep]),
            np.array([np.nanmean(v[idx == b]) for b in keep]))


def _eval_curve(ts: list[dict], key: str, xkey: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Evaluation curve, mean and std over seeds, aligned by evaluation index."""
    per = [[r for r in t["rows"] if r["kind"] == "eval"] for t in ts]
    per = [p for p in per if p]
    if not per:
        return np.array([]), np.array([]), np.array([])
    n = min(len(p) for p in per)
    x = np.array([np.mean([_f(p[i].get(xkey)) for p in per]) for i in range(n)])
    vals = np.array([[_f(p[i][f"eval_{key}"]) for p in per] for i in range(n)])
    return x, vals.mean(axis=1), vals.std(axis=1)


def report(runs: str | Path, out: str | Path | None = None, perception: str | Path | None = None,
           oracle_dir: str | Path | None = None) -> dict:
    """Write every table and figure of ``runs`` into ``out`` (default RUNS/report)."""
    runs = Path(runs)
    out = Path(out) if out else runs / "report"
    out.mkdir(parents=True, exist_ok=True)
    trials = load_runs(runs)
    rows = summary(trials)
    oracle = None
    if oracle_dir and Path(oracle_dir).is_dir():
        oracle = {p.stem: json.loads(p.read_text()) for p in Path(oracle_dir).glob("*.json")}
    md, tex = tables(rows, oracle)
    if perception and Path(perception).is_file():
        pmd, ptex = perception_table(json.loads(Path(perception).read_text()))
        md, tex = md + "\n" + pmd, tex + "\n" + ptex
    unfinished = [f"{t['task']}/{t['method']}-{t['init']}/seed{t['seed']}" for t in trials if t["final"] is None]
    if unfinished:
        md += "\n\nUnfinished trials (not in the tables): " + ", ".join(unfinished) + "\n"
    atomic_write_bytes(out / "tables.md", md.encode())
    atomic_write_bytes(out / "tables.tex", tex.encode())
    atomic_write_csv(out / "summary.csv", rows)
    atomic_write_csv(out / "curves.csv", _curve_rows(trials))
    figs = figures(trials, out)
    return dict(out=str(out), trials=len(trials), finished=len(trials) - len(unfinished),
                files=[str(out / n) for n in ("tables.md", "tables.tex", "summary.csv", "curves.csv")]
                + [str(f) for f in figs])
