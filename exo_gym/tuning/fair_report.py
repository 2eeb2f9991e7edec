"""The report of the fair tuning plan: convergence over study seeds, sets, thresholds.

For every controller and sampler of a :class:`~exo_gym.tuning.plan.FairPlan` the
best-so-far objective after each trial (:func:`exo_gym.tuning.report.best_so_far`) of
each study seed, summarised by its median and its range over the seeds (with three
seeds a quantile band would be the range anyway; the range shows every seed). The
figure draws the median as a line and the range as a band, one panel per controller;
the table gives them at three points of the budget (after the start-up trials, a third
of the budget, the whole budget) and, for a constrained ``paper`` variant, the share of
its trials that met the floor constraint.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import optuna

from exo_gym.tuning.plan import (
    FairPlan,
    StudySpec,
    fair_sampler_kwargs,
    startup_trials,
    study_seconds,
)
from exo_gym.tuning.report import best_so_far, save_figure

__all__ = ["convergence_rows", "plot_fair_convergence", "seed_curves", "write_fair_report"]

SAMPLER_LABELS: dict[str, str] = {"harmony": "harmony search", "cmaes": "CMA-ES",
                                  "tpe": "TPE", "random": "random search"}


def _load(plan: FairPlan, spec: StudySpec) -> optuna.Study | None:
    try:
        return optuna.load_study(study_name=spec.name, storage=plan.storage)
    except KeyError:
        return None


def seed_curves(plan: FairPlan, label: str, sampler: str) -> np.ndarray:
    """Best-so-far objective per study seed and trial.

    Returns
    -------
    ndarray, shape (n_seeds, plan.trials)
        Row ``i``: seed ``plan.seeds[i]``'s running best after each trial; NaN after the
        trials the study has run (or everywhere if it does not exist).
    """
    out = np.full((len(plan.seeds), plan.trials), np.nan)
    for i, seed in enumerate(plan.seeds):
        study = _load(plan, StudySpec(*_split(label), sampler, seed))
        if study is None:
            continue
        curve = best_so_far(study)[: plan.trials]
        out[i, : curve.size] = curve
    return out


def _split(label: str) -> tuple[str, str | None]:
    from exo_gym.tuning.plan import parse_controller

    return parse_controller(label)


def _band(curves: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median, min and max over seeds (rows) of the finite values, per trial."""
    with np.errstate(all="ignore"):
        finite = np.where(np.isfinite(curves), curves, np.nan)
        if not np.isfinite(finite).any():
            nan = np.full(curves.shape[1], np.nan)
            return nan, nan, nan
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a trial no seed reached
            return (np.nanmedian(finite, axis=0), np.nanmin(finite, axis=0),
                    np.nanmax(finite, axis=0))


def plot_fair_convergence(plan: FairPlan, path: str | Path) -> Path:
    """Best-so-far objective against trial: median over seeds and its range, per sampler.

    One panel per controller (shared trial axis, log objective axis), one colour per
    sampler; a dotted line marks the failure value above which a ``paper`` candidate
    broke the floor constraint.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    from exo_gym.tuning.objective import ObjectiveWeights

    n = len(plan.controllers)
    cols = min(3, n)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.6 * rows), dpi=120,
                             squeeze=False, sharex=True)
    x = np.arange(1, plan.trials + 1)
    for ax, label in zip(axes.flat, plan.controllers, strict=False):
        for k, sampler in enumerate(plan.samplers):
            med, lo, hi = _band(seed_curves(plan, label, sampler))
            colour = f"C{k}"
            ax.fill_between(x, lo, hi, step="post", color=colour, alpha=0.2, linewidth=0)
            ax.step(x, med, where="post", color=colour,
                    label=SAMPLER_LABELS.get(sampler, sampler))
        if _split(label)[1] == "paper":
            ax.axhline(ObjectiveWeights().failure_value(), color="0.3", ls=":", lw=1,
                       label="above: Xi-floor constraint broken (paper)")
        ax.set_title(label, fontsize=11)
        low, high = ax.get_ylim()
        if low > 0 and high / low > 10:  # penalised and feasible values: decades apart
            ax.set_yscale("log")
            for axis in (ax.yaxis.set_major_formatter, ax.yaxis.set_minor_formatter):
                axis(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(alpha=0.3, which="both")
        ax.tick_params(labelsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("trial", fontsize=10)
    for ax in axes[:, 0]:
        ax.set_ylabel("best J so far (lower is better)", fontsize=10)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    handles: dict[str, Any] = {}
    for ax in axes.flat:
        for h, text in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(text, h)
    fig.suptitle(f"Convergence over {len(plan.seeds)} study seeds, {plan.trials} trials "
                 "per study: median (line) and range (band) of the best objective",
                 fontsize=12)
    fig.tight_layout(rect=(0.0, 0.08 if rows == 1 else 0.05, 1.0, 1.0))
    fig.legend(list(handles.values()), list(handles), loc="lower center",
               ncol=len(handles), fontsize=9, frameon=False)
    return save_figure(fig, path, layout=False)


def _at(curves: np.ndarray, trial: int) -> str:
    """``median [min, max]`` over seeds of the best J after ``trial`` trials."""
    col = curves[:, min(trial, curves.shape[1]) - 1]
    col = col[np.isfinite(col)]
    if not col.size:
        return "--"
    return f"{np.median(col):.3g} [{col.min():.3g}, {col.max():.3g}]"


def _feasible_share(plan: FairPlan, label: str, sampler: str) -> str:
    """Share of a constrained controller's trials that met the floor constraint."""
    from optuna.trial import TrialState

    flags = []
    for seed in plan.seeds:
        study = _load(plan, StudySpec(*_split(label), sampler, seed))
        if study is not None:
            flags += [bool(t.user_attrs.get("feasible")) for t in
                      study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))]
    return f"{100.0 * sum(flags) / len(flags):.0f} %" if flags else "--"


def convergence_rows(plan: FairPlan) -> list[dict[str, Any]]:
    """One row per controller and sampler: dimensions, start-up trials, mean trial time,
    best J over seeds after the start-up, a third of the budget and the whole budget,
    and the feasible share of a constrained variant's trials."""
    rows = []
    for label in plan.controllers:
        d = plan.dims(label)
        n0 = startup_trials(d, plan.trials)
        for sampler in plan.samplers:
            curves = seed_curves(plan, label, sampler)
            start = fair_sampler_kwargs(sampler, d, plan.trials)
            times = [t for seed in plan.seeds for t in study_seconds(
                plan.storage, StudySpec(*_split(label), sampler, seed).name)]
            rows.append({
                "controller": label, "sampler": SAMPLER_LABELS.get(sampler, sampler),
                "dims": d, "start-up": start.get("hms", start.get("n_startup_trials", 0)),
                "s/trial": f"{sum(times) / len(times):.1f}" if times else "--",
                # Start-up differs with the dimension: its column is named, not numbered.
                "best J after start-up": _at(curves, n0),
                **{f"best J after {k}": _at(curves, k)
                   for k in sorted({max(plan.trials // 3, 1), plan.trials})},
                "feasible trials": (_feasible_share(plan, label, sampler)
                                    if _split(label)[1] == "paper" else "n/a"),
            })
    return rows


def _table(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    if not rows:
        return []
    heads = list(rows[0])
    return (["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
            + ["| " + " | ".join(str(r[h]) for h in heads) + " |" for r in rows])


def _settings_lines(plan: FairPlan) -> list[str]:
    """Each sampler's constructor arguments for each controller's dimension."""
    rows = []
    for label in plan.controllers:
        d = plan.dims(label)
        for sampler in plan.samplers:
            kw = fair_sampler_kwargs(sampler, d, plan.trials)
            text = ", ".join(f"`{k}={v}`" for k, v in kw.items()) or "Optuna's defaults"
            if sampler == "cmaes":
                text += "; `x0` = the defaults"
            rows.append({"controller": label, "dims": d,
                         "sampler": SAMPLER_LABELS.get(sampler, sampler), "settings": text})
    return _table(rows)


def _sets_rows(plan: FairPlan, written: Mapping[str, Path],
               notes: Mapping[str, str]) -> list[dict[str, Any]]:
    from exo_gym.controllers.params import read_param_file
    from exo_gym.tuning.plan import best_study

    rows = []
    for label, path in written.items():
        study = best_study(plan, label)
        values, prov = read_param_file(path)
        thr = "n/a"
        if label in notes:
            thr = "not recalibrated: " + " ".join(notes[label].split())
        elif "fdi_threshold_provenance" in prov:
            thr = (f"clean {np.round(values['fdi_threshold'], 2).tolist()}, noisy "
                   f"{np.round(values['fdi_threshold_noisy'], 2).tolist()} N m")
        rows.append({"controller": label, "study": study.study_name,
                     "best J": f"{study.best_value:.4g}", "file": str(path),
                     "FDI thresholds (recalibrated)": thr})
    return rows


def write_fair_report(plan: FairPlan, path: str | Path, written: Mapping[str, Path],
                      command: str, notes: Mapping[str, str] | None = None) -> Path:
    """Write the plan's report (markdown) and its convergence figure beside it.

    Parameters
    ----------
    plan : FairPlan
        A plan whose studies have run.
    path : str or Path
        The markdown file (e.g. ``results/tuning.md``); the figure goes to
        ``figures/tuning_convergence.png`` beside it.
    written : mapping
        Controller label -> its best set's file (:func:`exo_gym.tuning.plan.finalize`).
    command : str
        The command that ran the plan.
    notes : mapping, optional
        Controller label -> why its thresholds were not recalibrated
        (:func:`~exo_gym.tuning.plan.finalize`).
    """
    path = Path(path)
    figure = plot_fair_convergence(plan, path.parent / "figures" / "tuning_convergence.png")
    episodes = ", ".join(f"{s}/{k}" for s, k in plan.episodes)
    lines = [
        "# Controller tuning: every controller at the same budget", "",
        f"Every controller ({', '.join(plan.controllers)}) is tuned by "
        f"{len(plan.samplers)} samplers "
        f"({', '.join(SAMPLER_LABELS.get(s, s) for s in plan.samplers)})"
        f" with {len(plan.seeds)} study seeds ({', '.join(map(str, plan.seeds))}) and "
        f"{plan.trials} trials per study: {len(plan.samplers) * len(plan.seeds) * plan.trials}"
        " trials per controller, on the same episodes with the same objective "
        "(`exo_gym/tuning/objective.py`). The sampler settings and the start-up trials "
        "are those of `exo_gym/tuning/plan.py` (module notes); a `paper` variant is tuned "
        f"under `xi_floor_active_frac <= {plan.floor_limit}` on a `nominal` episode, "
        "enforced by a penalty that ranks every infeasible candidate below every feasible "
        "one (`TuningProblem.penalised`). Each controller's set is its best trial over "
        "its samplers and seeds; a tuned AFTC set's FDI thresholds are recalibrated for "
        "its own gains.", "",
        f"Episodes of every trial ({plan.duration:g} s each, {plan.env_id}): {episodes}.",
        "", f"![convergence]({figure.relative_to(path.parent).as_posix()})", "",
        "Best J so far: median over the study seeds and, in brackets, its range "
        "(lowest and highest seed); start-up: uniform trials before the sampler's own "
        "rule (harmony memory, TPE start-up; CMA-ES has none); s/trial: mean wall time "
        "of a trial here.", "", *_table(convergence_rows(plan)), "",
        "## Sampler settings", "", *_settings_lines(plan), "",
        "## Parameter sets", "", *_table(_sets_rows(plan, written, notes or {})), "",
        "## Command", "", "Resumable: rerunning it continues every study to its budget.",
        "", "    " + command, "",
        f"Written {dt.datetime.now(dt.UTC).strftime('%Y-%m-%d %H:%M UTC')}.", ""]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
