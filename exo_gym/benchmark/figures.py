"""Leaderboard figures, drawn only from stored data (records and compact traces).

Per scenario (from the traced seed of each policy): joint tracking against the reference
with the fault onset marked, the ZMP inside the support band, the true fault torque
against the observer's estimate, and torque commands (chattering). Once: the waist
reference and metric bars with 95 % bootstrap intervals. matplotlib, Agg backend.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from exo_gym.benchmark.leaderboard import DAGGER, HEADLINE, OVERALL
from exo_gym.benchmark.store import load_trace
from exo_gym.joints import JOINT_INDEX

DEFAULT_JOINT = "knee_r"


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _onsets(row: Any) -> list[tuple[str, float]]:
    return [(str(o[0]), float(o[1])) for o in (row.get("fault_onsets") or [])]


def _mark_onsets(ax: Any, onsets: list[tuple[str, float]]) -> None:
    for i, (joint, t) in enumerate(onsets):
        label = f"fault onset ({joint})" if i == 0 else None
        ax.axvline(t, color="red", ls=":", lw=1.0, label=label)


def _traces(out_dir: Path, results: Any) -> dict[str, list[tuple[str, bool, Any, dict]]]:
    """scenario -> [(label, oracle, row, trace)] for the lowest traced seed of each policy."""
    by_scenario: dict[str, list[tuple[str, bool, Any, dict]]] = {}
    traced = results[results["trace"].astype(str) != ""].sort_values(["scenario", "label", "seed"])
    for (scenario, label), g in traced.groupby(["scenario", "label"], sort=True):
        row = g.iloc[0]
        trace = load_trace(out_dir, row)
        if trace is not None:
            by_scenario.setdefault(str(scenario), []).append(
                (str(label), bool(row["oracle"]), row, trace)
            )
    return by_scenario


def _name(label: str, oracle: bool) -> str:
    return f"{label}{DAGGER}" if oracle else label


def _styles(n: int) -> list[dict[str, Any]]:
    """Line colours for ``n`` overlaid policies: tab10, then tab20 beyond ten."""
    plt = _plt()
    cmap = plt.get_cmap("tab10" if n <= 10 else "tab20")
    return [{"color": cmap(i % cmap.N)} for i in range(n)]


def _overlay(ax: Any, runs: list, series: Any, prefix: str = "") -> None:
    """One line per run (``series(trace)`` against time): oracles dashed, each policy its
    own colour, the legend beside the axes when there are many."""
    for (label, oracle, _, tr), style in zip(runs, _styles(len(runs)), strict=True):
        ax.plot(tr["time"], series(tr), lw=0.9, ls="--" if oracle else "-",
                label=prefix + _name(label, oracle), **style)


def _legend(ax: Any, n: int) -> None:
    if n > 6:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    else:
        ax.legend(fontsize=7)


def _scenario_figures(plt: Any, fig_dir: Path, scenario: str, runs: list) -> list[Path]:
    paths = []
    onsets = _onsets(runs[0][2])
    joint = onsets[0][0] if onsets else DEFAULT_JOINT
    j = JOINT_INDEX[joint]

    fig, ax = plt.subplots(figsize=(8 + 2.5 * (len(runs) > 6), 3.5))
    t0 = runs[0][3]["time"]
    ax.plot(t0, np.rad2deg(runs[0][3]["q_ref"][:, j]), "k:", lw=2.0, label="reference")
    _overlay(ax, runs, lambda tr: np.rad2deg(tr["q_true"][:, j]))
    _mark_onsets(ax, onsets)
    ax.set(xlabel="time (s)", ylabel=f"{joint} angle (deg)", title=f"Tracking, {scenario}")
    _legend(ax, len(runs) + 2)
    paths.append(_save(plt, fig, fig_dir / f"tracking_{scenario}.png"))

    fig, axes = plt.subplots(len(runs), 1, figsize=(8, 1.6 * len(runs) + 0.6), sharex=True,
                             squeeze=False)
    for ax, (label, oracle, _, tr) in zip(axes[:, 0], runs, strict=True):
        sup = tr["support"]
        ax.fill_between(tr["time"], 1000 * sup[:, 0], 1000 * sup[:, 1], color="0.85",
                        label="support polygon")
        ax.plot(tr["time"], 1000 * tr["zmp"], lw=0.8, label="ZMP")
        _mark_onsets(ax, onsets)
        ax.set_ylabel(f"{_name(label, oracle)}\nx (mm)", fontsize=8)
    axes[0, 0].legend(fontsize=7, loc="upper right")
    axes[0, 0].set_title(f"ZMP and support polygon, {scenario}")
    axes[-1, 0].set_xlabel("time (s)")
    paths.append(_save(plt, fig, fig_dir / f"zmp_{scenario}.png"))

    estimators = [r for r in runs if "diag.fault_torque_hat" in r[3]]
    if onsets and estimators:
        fig, ax = plt.subplots(figsize=(8 + 2.5 * (len(estimators) > 4), 3.5))
        tr = estimators[0][3]
        ax.plot(tr["time"], tr["fault.torque_added"][:, j], "k", lw=1.5,
                label=f"true fault torque, {_name(estimators[0][0], estimators[0][1])}")
        _overlay(ax, estimators, lambda tr: tr["diag.fault_torque_hat"][:, j], "estimate, ")
        _mark_onsets(ax, onsets)
        ax.set(xlabel="time (s)", ylabel=f"{joint} fault torque (N m)",
               title=f"Fault torque and observer estimate, {scenario}")
        _legend(ax, len(estimators) + 2)
        paths.append(_save(plt, fig, fig_dir / f"fault_estimate_{scenario}.png"))

    fig, axes = plt.subplots(len(runs), 1, figsize=(8, 1.5 * len(runs) + 0.6), sharex=True,
                             squeeze=False)
    for ax, (label, oracle, _, tr) in zip(axes[:, 0], runs, strict=True):
        ax.plot(tr["time"], tr["torque_command"][:, j], lw=0.6)
        _mark_onsets(ax, onsets)
        ax.set_ylabel(f"{_name(label, oracle)}\n(N m)", fontsize=8)
    axes[0, 0].set_title(f"{joint} torque command, {scenario}")
    axes[-1, 0].set_xlabel("time (s)")
    paths.append(_save(plt, fig, fig_dir / f"torque_{scenario}.png"))
    return paths


def _save(plt: Any, fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _waist_figure(plt: Any, fig_dir: Path, runs: list) -> Path:
    j = JOINT_INDEX["waist"]
    fig, ax = plt.subplots(figsize=(8 + 2.5 * (len(runs) > 6), 3))
    tr = runs[0][3]
    ax.plot(tr["time"], np.rad2deg(tr["q_ref"][:, j]), "k:", lw=2.0, label="waist reference")
    _overlay(ax, runs, lambda tr: np.rad2deg(tr["q_true"][:, j]))
    ax.set(xlabel="time (s)", ylabel="waist angle (deg)", title="Waist reference and tracking")
    _legend(ax, len(runs) + 1)
    return _save(plt, fig, fig_dir / "waist_reference.png")


def _bars(plt: Any, fig_dir: Path, summary: Any) -> Path:
    sel = summary[(summary["scenario"] == OVERALL) & summary["metric"].isin(HEADLINE)]
    policies = sorted(sel["policy"].unique())
    fig, axes = plt.subplots(2, (len(HEADLINE) + 1) // 2, figsize=(12, 6.5), squeeze=False)
    for ax, metric in zip(axes.ravel(), HEADLINE, strict=False):
        m = sel[sel["metric"] == metric].set_index("policy").reindex(policies)
        mean = m["mean"].to_numpy(float)
        err = np.vstack([mean - m["ci_low"].to_numpy(float), m["ci_high"].to_numpy(float) - mean])
        # A percentile interval need not contain the mean (skewed, few seeds), and rounding
        # can put a constant's mean a hair outside its interval: draw no negative bar.
        err = np.clip(np.nan_to_num(err), 0.0, None)
        x = np.arange(len(policies))
        bars = ax.bar(x, np.nan_to_num(mean), yerr=err, capsize=3, color="C0")
        for bar, oracle in zip(bars, m["oracle"].fillna(False), strict=True):
            if oracle:
                bar.set_hatch("//")
                bar.set_color("0.6")
        flags = m["oracle"].fillna(False)
        names = [_name(p, bool(o)) for p, o in zip(policies, flags, strict=True)]
        ax.set_xticks(x, names, rotation=45, fontsize=7)
        ax.set_title(f"{metric} ({m['direction'].dropna().iloc[0] if len(m) else ''} better)",
                     fontsize=8)
    for ax in axes.ravel()[len(HEADLINE):]:
        ax.axis("off")
    fig.suptitle("All scenarios pooled: mean and 95 % bootstrap interval")
    return _save(plt, fig, fig_dir / "metric_bars.png")


def make_figures(out_dir: str | Path, results: Any, summary: Any) -> list[Path]:
    """Draw every figure into ``out_dir/figures`` from the store in ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Store directory (traces are read from it).
    results : pandas.DataFrame
        Its records (:func:`~exo_gym.benchmark.store.load_results`).
    summary : pandas.DataFrame
        :func:`~exo_gym.benchmark.leaderboard.summarize` of ``results``.

    Returns
    -------
    list of Path
        The files written.
    """
    plt = _plt()
    out = Path(out_dir)
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    traces = _traces(out, results) if len(results) else {}
    for scenario, runs in traces.items():
        paths += _scenario_figures(plt, fig_dir, scenario, runs)
    if traces:
        first = min(traces, key=lambda s: (len(_onsets(traces[s][0][2])), s))
        paths.append(_waist_figure(plt, fig_dir, traces[first]))
    if len(summary):
        paths.append(_bars(plt, fig_dir, summary))
    return paths
