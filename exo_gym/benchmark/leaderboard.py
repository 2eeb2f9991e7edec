"""Leaderboard: per-scenario and overall means with seeded bootstrap CIs, ranks, provenance.

Statistics, for each policy (label), scenario and metric: the mean over seeds of the
finite values, ``n`` their count, and a 95 % percentile bootstrap interval of the mean
(``n_resamples`` resamples with replacement; the generator is seeded from the bootstrap
seed and the (policy, scenario, metric) names, so numbers do not depend on row order).
"overall" pools every episode of a policy; its bootstrap resamples seeds within each
scenario (stratified), so every scenario keeps its weight.

Ranks: 1 = best, by mean, in the direction of :data:`~exo_gym.benchmark.metrics.DIRECTION`
(ties share the lower rank; a NaN mean gets no rank), with three rules first:

* Failure is failure: a policy's share of failed episodes (``diverged`` or
  ``policy_error``) decides first, in every metric; a policy with fewer failures ranks
  above one with more whatever its numbers (a diverged episode's few steps have a small
  error).
* ``time_to_fall_s``: the share of episodes that fell decides next (never falling ranks
  best, and is shown as ``never fell``), then the mean time of the falls (later is better).
* ``fdi_delay_s``: the share of missed detections decides next (a policy that never
  detects ranks after every one that does), then the mean delay; in ``fdi_missed`` and
  ``fdi_delay_s`` a policy that missed a detection never ranks first.

Mean rank: over the :data:`HEADLINE` metrics that every ranked policy has a rank in
(:func:`rank_metrics`; e.g. ``fdi_delay_s`` is left out when one policy has no estimator:
it is shown, not averaged), so every policy's mean covers the same metrics.
Oracles -- policies that read ground truth (``uses_ground_truth``) -- are marked with a
dagger and excluded from the ranking: they bound what perfect fault knowledge buys, they
are not competitors.

Time walked: per episode the time of the fall, or the episode's length when it did not
fall; the table gives, per policy and scenario, its mean over seeds and how many seeds
fell. Sections (``sections=``): another result directory's overall table and time walked
(e.g. the contact ground's, ``results/contact``), read from its ``leaderboard.csv``,
``provenance.json`` and episode store.

Recipes: trained agents given as one agent per training seed (``sb3:<recipe dir>``,
:mod:`exo_gym.benchmark.recipes`) keep a row per seed, and a section and ``recipes.csv``
add each recipe's mean with its 95 % Student t interval over the training seeds
(``write_leaderboard(..., recipes=...)``).
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from exo_gym.benchmark.metrics import DIAGNOSTIC_NAMES, DIRECTION, METRIC_NAMES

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
    shares = _shares(results)
    ranked = ~df["oracle"]
    for group, g in df[ranked].groupby(["scenario", "metric"]):
        scenario, metric = str(group[0]), str(group[1])  # type: ignore[index]
        own = [shares.get((scenario, str(p)), _NO_SHARES) for p in g["policy"]]
        df.loc[g.index, "rank"] = _ranks(g, metric, own)
    return df[cols]


FAILURE_FLAGS: tuple[str, ...] = ("diverged", "policy_error")
"""Metrics whose value 1 marks an episode that failed (did not run to its end)."""
_NO_SHARES = (0.0, float("nan"), float("nan"))


def _shares(results: Any) -> dict[tuple[str, str], tuple[float, float, float]]:
    """(scenario or overall, label) -> shares of failed, fallen and missed-detection
    episodes (NaN where no episode has the value)."""
    if not len(results):
        return {}
    df = results[["label", "scenario"]].copy()
    failed = np.zeros(len(results), dtype=bool)
    for flag in FAILURE_FLAGS:
        if flag in results.columns:
            failed |= results[flag].to_numpy(dtype=float) > 0.5
    df["failed"] = failed.astype(float)
    for m in ("fell", "fdi_missed"):
        df[m] = results[m].to_numpy(dtype=float) if m in results.columns else np.nan
    def share(g: Any) -> tuple[float, float, float]:
        return float(g["failed"].mean()), float(g["fell"].mean()), float(g["fdi_missed"].mean())

    out = {(str(sc), str(label)): share(g) for (sc, label), g in df.groupby(["scenario", "label"])}
    out.update({(OVERALL, str(label)): share(g) for label, g in df.groupby("label")})
    return out


def _ranks(g: Any, metric: str, shares: list[tuple[float, float, float]]) -> np.ndarray:
    """Ranks of one (scenario, metric) group of ranked policies (see the module notes)."""
    sign = 1.0 if DIRECTION[metric] == "lower" else -1.0
    keys: list[tuple[float, float, float] | None] = []
    for mean, (failed, fell, missed) in zip(g["mean"].to_numpy(float), shares, strict=True):
        value = sign * mean
        second = 0.0
        if metric == "time_to_fall_s":
            second, value = fell, (0.0 if np.isnan(mean) else value)
            if np.isnan(fell):
                keys.append(None)
                continue
        elif metric == "fdi_delay_s" and np.isfinite(missed):
            second, value = missed, (np.inf if np.isnan(mean) else value)
        keys.append(None if np.isnan(value) else (failed, second, value))
    ranks = np.full(len(keys), np.nan)
    valid = [k for k in keys if k is not None]
    for i, k in enumerate(keys):
        if k is None:
            continue
        ranks[i] = 1 + sum(other < k for other in valid)
        missed = shares[i][2]
        if metric in ("fdi_missed", "fdi_delay_s") and missed > 0 and ranks[i] == 1:
            ranks[i] = 2  # a missed detection never ranks first
    return ranks


def rank_metrics(summary: Any, metrics: Sequence[str] = HEADLINE,
                 scenario: str = OVERALL) -> list[str]:
    """The metrics of ``metrics`` in which every ranked policy has a rank (in ``scenario``):
    the one set the mean rank averages for every policy."""
    sel = summary[(summary["scenario"] == scenario) & ~summary["oracle"].astype(bool)]
    policies = set(sel["policy"])
    if not policies:
        return []
    has = sel.dropna(subset=["rank"]).groupby("metric")["policy"].agg(set).to_dict()
    return [m for m in metrics if has.get(m, set()) >= policies]


def mean_rank(summary: Any, metrics: Sequence[str] = HEADLINE, scenario: str = OVERALL) -> Any:
    """Mean of each ranked policy's ranks over :func:`rank_metrics`, ascending."""
    common = rank_metrics(summary, metrics, scenario)
    sel = summary[(summary["scenario"] == scenario) & summary["metric"].isin(common)]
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


def _cell(row: Mapping[str, Any], never_fell: bool = False) -> str:
    rank = "" if not np.isfinite(row["rank"]) else f" ({int(row['rank'])})"
    if not np.isfinite(row["mean"]):
        return f"never fell{rank}" if never_fell else "--"
    return f"{_fmt(row['mean'])} [{_fmt(row['ci_low'])}, {_fmt(row['ci_high'])}]{rank}"


def _cell_of(sel: Any, metric: str, policy: str) -> str:
    """The cell of ``metric`` and ``policy`` in a summary indexed by (metric, policy)."""
    if (metric, policy) not in sel.index:
        return "--"
    never = False
    if metric == "time_to_fall_s" and ("fell", policy) in sel.index:
        fell = sel.loc[("fell", policy)]
        never = bool(fell["n"] > 0 and fell["mean"] == 0.0)
    return _cell(sel.loc[(metric, policy)], never)


def _failed(sel: Any, policy: str) -> str:
    """``k/n`` failed episodes of a policy (diverged or policy error), ``--`` if unknown."""
    counts = []
    for flag in FAILURE_FLAGS:
        if (flag, policy) not in sel.index or not sel.loc[(flag, policy)]["n"]:
            return "--"
        row = sel.loc[(flag, policy)]
        counts.append((round(float(row["mean"]) * int(row["n"])), int(row["n"])))
    (div, n), (err, _) = counts
    if div + err == 0:
        return f"0/{n}"
    return f"{div + err}/{n} ({div} diverged, {err} policy errors)"


def _name(policy: str, oracle: bool) -> str:
    return f"{policy}{DAGGER}" if oracle else policy


def _table(summary: Any, scenario: str, metrics: Sequence[str], order: list[str]) -> list[str]:
    sel = summary[summary["scenario"] == scenario].set_index(["metric", "policy"])
    oracle = summary.groupby("policy")["oracle"].any()
    heads = [_name(p, bool(oracle[p])) for p in order]
    lines = ["| metric | best | " + " | ".join(heads) + " |",
             "|---|---|" + "---|" * len(order)]
    for m in metrics:
        cells = [_cell_of(sel, m, p) for p in order]
        lines.append(f"| `{m}` | {DIRECTION[m]} | " + " | ".join(cells) + " |")
    return lines


def _order(summary: Any) -> tuple[list[str], Any, Any]:
    """Policies by mean rank (then name), the ranks and the oracle flags."""
    ranks = mean_rank(summary)
    policies = sorted(summary["policy"].unique(), key=lambda p: (ranks.get(p, np.inf), p))
    oracle = summary.groupby("policy")["oracle"].any() if len(summary) else {}
    return policies, ranks, oracle


def _overall(summary: Any, policies: list[str], ranks: Any, oracle: Any) -> list[str]:
    lines = ["| policy | mean rank | failed | " + " | ".join(f"`{m}`" for m in HEADLINE)
             + " |", "|---|---|---|" + "---|" * len(HEADLINE)]
    sel = summary[summary["scenario"] == OVERALL].set_index(["metric", "policy"])
    for p in policies:
        r = ranks.get(p, np.nan)
        cells = [_cell_of(sel, m, p) for m in HEADLINE]
        lines.append(f"| {_name(p, bool(oracle[p]))} | {_fmt(r)} | {_failed(sel, p)} | "
                     + " | ".join(cells) + " |")
    return lines


def diagnostics_summary(results: Any, n_resamples: int = 2000, seed: int = 0) -> Any:
    """Controller diagnostics per policy, all scenarios pooled (not ranked).

    Parameters
    ----------
    results : pandas.DataFrame
        Stored episodes; the columns of
        :data:`~exo_gym.benchmark.metrics.DIAGNOSTIC_NAMES` that a PFTC's or AFTC's
        episodes carry (other policies' rows have none, or NaN).
    n_resamples, seed : int
        Bootstrap settings, as :func:`summarize` (stratified by scenario).

    Returns
    -------
    pandas.DataFrame
        ``policy``, ``metric`` (a diagnostic), ``n``, ``mean``, ``ci_low``, ``ci_high``;
        only policies with at least one finite value.
    """
    import pandas as pd

    names = [m for m in DIAGNOSTIC_NAMES if m in results.columns]
    rows: list[dict[str, Any]] = []
    for label, by_policy in results.groupby("label", sort=True):
        for metric in names:
            strata = []
            for _, g in by_policy.groupby("scenario", sort=True):
                v = pd.to_numeric(g[metric], errors="coerce").to_numpy(dtype=float)
                strata.append(np.sort(v[np.isfinite(v)]))
            mean, lo, hi, n = bootstrap_mean_ci(
                strata, _rng(seed, str(label), OVERALL, metric), n_resamples)
            if n:
                rows.append({"policy": label, "metric": metric, "n": n, "mean": mean,
                             "ci_low": lo, "ci_high": hi})
    return pd.DataFrame(rows, columns=["policy", "metric", "n", "mean", "ci_low", "ci_high"])


NOMINAL = "nominal"
"""The fault-free scenario whose Xi-floor share the diagnostics table also shows alone."""


def _diagnostics_lines(results: Any, policies: list[str], n_resamples: int,
                       seed: int) -> list[str]:
    """The controller-diagnostics table (empty when no episode has them)."""
    diag = diagnostics_summary(results, n_resamples, seed)
    if not len(diag):
        return []
    sel = diag.set_index(["metric", "policy"])
    shown = [p for p in policies if p in set(diag["policy"])]
    names = [m for m in DIAGNOSTIC_NAMES if m in set(diag["metric"])]
    nominal = diagnostics_summary(results[results["scenario"] == NOMINAL], n_resamples,
                                  seed)
    nominal = nominal[nominal["metric"] == "xi_floor_active_frac"].set_index("policy")
    heads = [f"`{m}`" for m in names] + ([f"`xi_floor_active_frac` ({NOMINAL})"]
                                         if len(nominal) else [])
    lines = ["### Controller diagnostics", "", "| policy | " + " | ".join(heads) + " |",
             "|---|" + "---|" * len(heads)]
    for p in shown:
        cells = [_cell({**sel.loc[(m, p)], "rank": np.nan}) if (m, p) in sel.index else "--"
                 for m in names]
        if len(nominal):
            cells.append(_cell({**nominal.loc[p], "rank": np.nan}) if p in nominal.index
                         else "--")
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    return [*lines, "", "How the PFTC and AFTC made their torque, all scenarios pooled (mean "
            "over episodes with a 95 % bootstrap interval; not ranked; the last column on "
            f"`{NOMINAL}` alone, where a `paper` set is held to at most 0.05): the share of "
            "joint-steps whose Xi the floor eps set, the adaptive gain A^ at the end "
            "(mean over joints) and its largest value (rad/s^2), and the L1 shares of the "
            "switching term U_as and of the observer's compensation in the law's torque "
            "(`exo_gym/benchmark/metrics.py`, module notes).", ""]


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
        ``label``, ``scenario``, ``seed``, ``walked_s`` (s), ``fell`` (bool; a failed
        episode fell at its failure), ``failed`` (bool: diverged or policy error) and
        ``length_s`` (s, the longest episode of the scenario that did not fall: what
        walking through means; NaN if every episode fell).
    """
    df = results[["label", "scenario", "seed"]].copy()
    end = results["n_steps"].to_numpy(float) * results["dt"].to_numpy(float)
    fall = results["time_to_fall_s"].to_numpy(float)
    df["fell"] = np.isfinite(fall)
    failed = np.zeros(len(results), dtype=bool)
    for flag in FAILURE_FLAGS:
        if flag in results.columns:
            failed |= results[flag].to_numpy(dtype=float) > 0.5
    df["failed"] = failed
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
        fell, n, failed = int(g["fell"].sum()), len(g), int(g["failed"].sum())
        mean = float(g["walked_s"].mean())
        lo, hi = float(g["walked_s"].min()), float(g["walked_s"].max())
        spread = "" if hi - lo < 0.05 else f", {lo:.3g}-{hi:.3g}"
        failures = f", {failed} failed" if failed else ""
        cell[(label, scenario)] = (f"{mean:.3g}" if fell == 0
                                   else f"{mean:.3g} ({fell}/{n} fell{failures}{spread})")
    for p in policies:
        cells = [cell.get((p, s), "--") for s in scenarios]
        lines.append(f"| {_name(p, bool(oracle[p]))} | " + " | ".join(cells) + " |")
    lengths = w.groupby("scenario")["length_s"].max().dropna()
    length = f" ({', '.join(f'`{s}` {v:g} s' for s, v in lengths.items())})" if len(
        lengths) else ""
    return [*lines, "", f"Time walked (s): mean over seeds of the time of the fall, or the "
            f"episode's length{length} without one; `k/n fell`: seeds that fell, with the "
            f"range when they differ; `f failed`: of those, episodes that diverged or whose "
            f"policy raised (a fall at that time).", ""]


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
    recipes: Sequence[str] = (),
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
    recipes : sequence of str
        Markdown lines of the recipes over training seeds
        (:func:`exo_gym.benchmark.recipes.write_recipes`), after the diagnostics.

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
    common = rank_metrics(summary)
    left = [m for m in HEADLINE if m not in common]
    lines += ["", f"Mean rank: average rank over {', '.join(common) or 'no metric'}, the "
              "headline metrics every ranked policy has"
              + (f" ({', '.join(left)}: shown, not averaged)" if left else "") + ". `failed`:"
              " episodes that diverged or whose policy raised; they rank below every"
              " episode that ran, in every metric.", ""]
    if len(results) and {"n_steps", "dt", "time_to_fall_s"} <= set(results.columns):
        lines += ["### Time walked", "", *_walked(results, policies, oracle)]
    if len(results):
        lines += _diagnostics_lines(results, policies, n_resamples, seed)
        lines += list(recipes)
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
