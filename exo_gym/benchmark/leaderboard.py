"""Leaderboard: per-scenario and overall means with seeded bootstrap CIs, ranks, provenance.

Statistics, for each policy (label), scenario and metric: the mean over seeds of the
finite values, ``n`` their count, and a 95 % percentile bootstrap interval of the mean
(``n_resamples`` resamples with replacement; the generator is seeded from the bootstrap
seed and the (policy, scenario, metric) names, so numbers do not depend on row order).
"overall" pools every episode of a policy; its bootstrap resamples seeds within each
scenario (stratified), so every scenario keeps its weight.

Ranks: 1 = best, by mean, in the direction of :data:`~exo_gym.benchmark.metrics.DIRECTION`
(ties share the lower rank; a NaN mean gets no rank). Oracles -- policies that read
ground truth (``uses_ground_truth``) -- are marked with a dagger and excluded from the
ranking: they bound what perfect fault knowledge buys, they are not competitors.

Time walked: per episode the time of the fall, or the episode's length when it did not
fall; the table gives, per policy and scenario, its mean over seeds and how many seeds
fell. Sections (``sections=``): another result directory's overall table and time walked
(e.g. the contact ground's, ``results/contact``), read from its ``leaderboard.csv``,
``provenance.json`` and episode store.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from exo_gym.benchmark.metrics import DIRECTION, METRIC_NAMES

OVERALL = "overall"
DAGGER = "\u2020"
HEADLINE: tuple[str, ...] = (
    "rmse_deg", "rmse_post_fault_deg", "recovery_time_s", "chattering_tv_nm_s",
    "energy_j", "zmp_margin_min_mm", "fell", "fdi_delay_s",
)  # fmt: skip
"""Metrics of the overall table and of the mean rank."""


def _rng(seed: int, *names: str) -> np.random.Generator:
    words = [zlib.crc32(n.encode()) for n in names]
    return np.random.default_rng(np.random.SeedSequence([int(seed), *words]))


def bootstrap_mean_ci(
    groups: Sequence[np.ndarray], rng: np.random.Generator, n_resamples: int = 2000,
    level: float = 0.95,
) -> tuple[float, float, float, int]:
    """Mean of pooled values and a stratified percentile bootstrap interval.

    Parameters
    ----------
    groups : sequence of ndarray
        Finite values per stratum (one stratum: an unstratified bootstrap).
    rng : numpy.random.Generator
    n_resamples : int, default 2000
        >= 1.
    level : float, default 0.95
        In (0, 1).

    Returns
    -------
    mean, low, high : float
        NaN when no value is given.
    n : int
        Number of values.
    """
    if n_resamples < 1:
        raise ValueError(f"n_resamples must be >= 1, got {n_resamples}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    groups = [np.asarray(g, dtype=float) for g in groups if len(g)]
    n = sum(g.size for g in groups)
    if n == 0:
        return float("nan"), float("nan"), float("nan"), 0
    total = np.zeros(n_resamples)
    for g in groups:
        idx = rng.integers(0, g.size, size=(n_resamples, g.size))
        total += g[idx].sum(axis=1)
    means = total / n
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(means, [alpha, 1.0 - alpha])
    mean = float(np.concatenate(groups).mean())
    return mean, float(lo), float(hi), n


def summarize(results: Any, n_resamples: int = 2000, seed: int = 0) -> Any:
    """Leaderboard statistics of stored episodes.

    Parameters
    ----------
    results : pandas.DataFrame
        Rows of :func:`~exo_gym.benchmark.store.load_results` (columns ``label``,
        ``scenario``, ``seed``, ``oracle`` and the metrics).
    n_resamples : int, default 2000
        Bootstrap resamples.
    seed : int, default 0
        Bootstrap seed.

    Returns
    -------
    pandas.DataFrame
        Long format, one row per (scenario, policy, metric): ``scenario`` (or
        ``"overall"``), ``policy`` (label), ``oracle``, ``metric``, ``direction``, ``n``,
        ``mean``, ``ci_low``, ``ci_high``, ``rank`` (NaN for oracles).
    """
    import pandas as pd

    rows: list[dict[str, Any]] = []
    oracle = results.groupby("label")["oracle"].any().to_dict() if len(results) else {}
    scenarios = sorted(results["scenario"].unique()) if len(results) else []
    for label, by_policy in results.groupby("label", sort=True):
        per_scenario = {s: g for s, g in by_policy.groupby("scenario", sort=True)}
        for metric in METRIC_NAMES:
            strata = []
            for scenario in scenarios:
                if scenario not in per_scenario:
                    continue
                v = per_scenario[scenario][metric].to_numpy(dtype=float)
                v = np.sort(v[np.isfinite(v)])  # sorted: resamples independent of row order
                strata.append(v)
                mean, lo, hi, n = bootstrap_mean_ci(
                    [v], _rng(seed, str(label), scenario, metric), n_resamples
                )
                rows.append({"scenario": scenario, "policy": label, "metric": metric,
                             "n": n, "mean": mean, "ci_low": lo, "ci_high": hi})
            mean, lo, hi, n = bootstrap_mean_ci(
                strata, _rng(seed, str(label), OVERALL, metric), n_resamples
            )
            rows.append({"scenario": OVERALL, "policy": label, "metric": metric,
                         "n": n, "mean": mean, "ci_low": lo, "ci_high": hi})
    cols = ["scenario", "policy", "oracle", "metric", "direction", "n", "mean", "ci_low",
            "ci_high", "rank"]
    if not rows:
        return pd.DataFrame(columns=cols)
    df = pd.DataFrame(rows)
    df["oracle"] = df["policy"].map(oracle).astype(bool)
    df["direction"] = df["metric"].map(DIRECTION)
    df["rank"] = np.nan
    ranked = ~df["oracle"]
    for group, g in df[ranked].groupby(["scenario", "metric"]):
        ascending = DIRECTION[str(group[1])] == "lower"
        df.loc[g.index, "rank"] = g["mean"].rank(method="min", ascending=ascending)
    return df[cols]


def mean_rank(summary: Any, metrics: Sequence[str] = HEADLINE, scenario: str = OVERALL) -> Any:
    """Mean of a policy's ranks over ``metrics`` (ranked policies only), ascending."""
    sel = summary[(summary["scenario"] == scenario) & summary["metric"].isin(list(metrics))]
    return sel.dropna(subset=["rank"]).groupby("policy")["rank"].mean().sort_values()


def _fmt(x: float) -> str:
    if not np.isfinite(x):
        return "--"
    a = abs(x)
    if a < 1e-9:  # float round-off of an exact zero (e.g. a delay of one sum of dt)
        return "0"
    if 0.01 <= a < 1e4:
        return f"{x:.3g}" if a < 100 else f"{x:.0f}"
    return f"{x:.2e}"


def _cell(row: Mapping[str, Any]) -> str:
    if not np.isfinite(row["mean"]):
        return "--"
    rank = "" if not np.isfinite(row["rank"]) else f" ({int(row['rank'])})"
    return f"{_fmt(row['mean'])} [{_fmt(row['ci_low'])}, {_fmt(row['ci_high'])}]{rank}"


def _name(policy: str, oracle: bool) -> str:
    return f"{policy}{DAGGER}" if oracle else policy


def _table(summary: Any, scenario: str, metrics: Sequence[str], order: list[str]) -> list[str]:
    sel = summary[summary["scenario"] == scenario].set_index(["metric", "policy"])
    oracle = summary.groupby("policy")["oracle"].any()
    heads = [_name(p, bool(oracle[p])) for p in order]
    lines = ["| metric | best | " + " | ".join(heads) + " |",
             "|---|---|" + "---|" * len(order)]
    for m in metrics:
        cells = [_cell(sel.loc[(m, p)]) if (m, p) in sel.index else "--" for p in order]
        lines.append(f"| `{m}` | {DIRECTION[m]} | " + " | ".join(cells) + " |")
    return lines


def _order(summary: Any) -> tuple[list[str], Any, Any]:
    """Policies by mean rank (then name), the ranks and the oracle flags."""
    ranks = mean_rank(summary)
    policies = sorted(summary["policy"].unique(), key=lambda p: (ranks.get(p, np.inf), p))
    oracle = summary.groupby("policy")["oracle"].any() if len(summary) else {}
    return policies, ranks, oracle


def _overall(summary: Any, policies: list[str], ranks: Any, oracle: Any) -> list[str]:
    lines = ["| policy | mean rank | " + " | ".join(f"`{m}`" for m in HEADLINE) + " |",
             "|---|---|" + "---|" * len(HEADLINE)]
    sel = summary[summary["scenario"] == OVERALL].set_index(["metric", "policy"])
    for p in policies:
        r = ranks.get(p, np.nan)
        cells = [_cell(sel.loc[(m, p)]) if (m, p) in sel.index else "--" for m in HEADLINE]
        lines.append(f"| {_name(p, bool(oracle[p]))} | {_fmt(r)} | " + " | ".join(cells) + " |")
    return lines


def time_walked(results: Any) -> Any:
    """Time walked per episode: the time of the fall, else the episode's length.

    Parameters
    ----------
    results : pandas.DataFrame
        Stored episodes (``label``, ``scenario``, ``seed``, ``time_to_fall_s``,
        ``n_steps``, ``dt``).

    Returns
    -------
    pandas.DataFrame
        ``label``, ``scenario``, ``seed``, ``walked_s`` (s), ``fell`` (bool) and
        ``length_s`` (s, the longest episode of the scenario that did not fall: what
        walking through means; NaN if every episode fell).
    """
    df = results[["label", "scenario", "seed"]].copy()
    end = results["n_steps"].to_numpy(float) * results["dt"].to_numpy(float)
    fall = results["time_to_fall_s"].to_numpy(float)
    df["fell"] = np.isfinite(fall)
    df["walked_s"] = np.where(df["fell"], fall, end)
    through = df.assign(end=np.where(df["fell"], np.nan, end))
    df["length_s"] = through.groupby("scenario")["end"].transform("max")
    return df


def _walked(results: Any, policies: list[str], oracle: Any) -> list[str]:
    w = time_walked(results)
    scenarios = sorted(w["scenario"].unique())
    lines = ["| policy | " + " | ".join(f"`{s}`" for s in scenarios) + " |",
             "|---|" + "---|" * len(scenarios)]
    cell: dict[tuple[str, str], str] = {}
    for (label, scenario), g in w.groupby(["label", "scenario"]):
        fell, n = int(g["fell"].sum()), len(g)
        mean = float(g["walked_s"].mean())
        lo, hi = float(g["walked_s"].min()), float(g["walked_s"].max())
        spread = "" if hi - lo < 0.05 else f", {lo:.3g}-{hi:.3g}"
        cell[(label, scenario)] = (f"{mean:.3g}" if fell == 0
                                   else f"{mean:.3g} ({fell}/{n} fell{spread})")
    for p in policies:
        cells = [cell.get((p, s), "--") for s in scenarios]
        lines.append(f"| {_name(p, bool(oracle[p]))} | " + " | ".join(cells) + " |")
    lengths = w.groupby("scenario")["length_s"].max().dropna()
    length = f" ({', '.join(f'`{s}` {v:g} s' for s, v in lengths.items())})" if len(
        lengths) else ""
    return [*lines, "", f"Time walked (s): mean over seeds of the time of the fall, or the "
            f"episode's length{length} without one; `k/n fell`: seeds that fell, with the "
            f"range when they differ.", ""]


def section(directory: str | Path) -> list[str]:
    """Markdown section summarising another leaderboard directory.

    Parameters
    ----------
    directory : str or Path
        Output directory of ``exo-gym leaderboard`` (``leaderboard.csv``,
        ``provenance.json`` and the episode store), e.g. ``results/contact``.

    Returns
    -------
    list of str
        Lines: a heading with the env id, where the full tables are, the command, the
        overall table and the time walked.

    Raises
    ------
    ValueError
        If the directory holds no leaderboard.
    """
    import json

    import pandas as pd

    from exo_gym.benchmark.store import load_results

    d = Path(directory)
    if not (d / "leaderboard.csv").is_file() or not (d / "provenance.json").is_file():
        raise ValueError(f"section {str(d)!r}: no leaderboard.csv and provenance.json there "
                         f"(run its exo-gym leaderboard first)")
    prov = json.loads((d / "provenance.json").read_text(encoding="utf-8"))
    summary = pd.read_csv(d / "leaderboard.csv")
    results = load_results(d)
    labels = [p.strip() for p in str(prov.get("policies", "")).split(",") if p.strip()]
    keep = results["code_version"] == prov.get("code_version")
    if labels:
        keep &= results["label"].isin(labels)
    policies, ranks, oracle = _order(summary)
    env_id = prov.get("env_id", "ExoFault-v0")
    return [f"## `{env_id}`: suite `{prov.get('suite', '?')}` (`{d.as_posix()}/`)", "",
            f"The overall table and the time walked of `{d.as_posix()}/leaderboard.md`, which "
            f"has every scenario's table and the provenance (code version "
            f"`{prov.get('code_version', '?')}`, {prov.get('date', '')}). Command: "
            f"`{prov.get('command', '?')}`.", "",
            "### Overall", "", *_overall(summary, policies, ranks, oracle), "",
            "### Time walked", "", *_walked(results[keep], policies, oracle)]


def write_leaderboard(
    results: Any, out_dir: str | Path, provenance: Mapping[str, Any],
    n_resamples: int = 2000, seed: int = 0, sections: Sequence[str | Path] = (),
) -> Any:
    """Write ``leaderboard.md`` and ``leaderboard.csv`` into ``out_dir``.

    Parameters
    ----------
    results : pandas.DataFrame
        Stored episodes (:func:`~exo_gym.benchmark.store.load_results`).
    out_dir : str or Path
    provenance : mapping
        Shown verbatim (versions, suite, seeds, date, command...).
    n_resamples, seed : int
        Bootstrap settings (see :func:`summarize`).
    sections : sequence of str or Path
        Other leaderboard directories summarised at the end (:func:`section`).

    Returns
    -------
    pandas.DataFrame
        The summary written to the CSV.
    """
    extra = [line for d in sections for line in section(d)]  # fail before writing
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(results, n_resamples=n_resamples, seed=seed)
    summary.to_csv(out / "leaderboard.csv", index=False, float_format="%.6g")
    policies, ranks, oracle = _order(summary)
    lines = ["# exo_gym leaderboard", ""]
    lines += ["Mean over seeds with a 95 % bootstrap interval `mean [low, high]` and the rank"
              " among non-oracle policies in brackets (1 = best; the `best` column says"
              " whether lower or higher is better). `--`: undefined (e.g. no fault, no"
              " estimator).", ""]
    if any(bool(oracle[p]) for p in policies):
        lines += [f"{DAGGER} Oracle: reads the true fault from the simulator (ground truth)."
                  " Shown as a bound on what perfect fault knowledge buys; not ranked.", ""]
    lines += ["## Overall", "", *_overall(summary, policies, ranks, oracle)]
    lines += ["", f"Mean rank: average rank over {', '.join(HEADLINE)}.", ""]
    if len(results) and {"n_steps", "dt", "time_to_fall_s"} <= set(results.columns):
        lines += ["### Time walked", "", *_walked(results, policies, oracle)]
    lines += ["### All metrics, all scenarios pooled", ""]
    lines += [*_table(summary, OVERALL, METRIC_NAMES, policies), ""]
    for scenario in sorted(s for s in summary["scenario"].unique() if s != OVERALL):
        lines += [f"## Scenario `{scenario}`", ""]
        lines += [*_table(summary, scenario, METRIC_NAMES, policies), ""]
    lines += ["## Provenance", ""]
    lines += [f"* {k}: `{v}`" for k, v in provenance.items()] + [""]
    lines += ["Metric definitions and units: `exo_gym/benchmark/metrics.py` (module docstring).",
              ""]
    lines += extra
    (out / "leaderboard.md").write_text("\n".join(lines), encoding="utf-8")
    return summary
