"""Trained-agent recipes: one agent per training seed, summarised over the training seeds.

A *recipe* directory holds one agent directory per training seed::

    baselines/agents/<recipe>/seed0/   agent.json, policy.pt, config.yml, training.json ...
    baselines/agents/<recipe>/seed1/
    ...

The policy spec ``sb3:baselines/agents/<recipe>`` names the recipe; :func:`expand_recipes`
turns it into one spec per seed, ``sb3:baselines/agents/<recipe>/seed<k>``, so every seed
is its own policy for the sweep: its episodes are stored under its own identity (the
bytes of its own directory) and it has its own leaderboard rows, with the intervals over
evaluation seeds of every policy.

:func:`recipe_summary` adds what the seeds say together. For a recipe, a scenario (or
``overall``) and a metric, let ``x_k`` be training seed ``k``'s mean over its episodes
(the evaluation seeds; ``overall`` pools its episodes of every scenario). The recipe's
row gives

* ``mean``: the mean of the ``x_k`` (every training seed weighs the same);
* ``seed_ci_low``, ``seed_ci_high``: the 95 % Student t interval of that mean over the
  ``m`` training seeds, ``mean +- t_{0.975, m-1} s / sqrt(m)`` (``scipy.stats.t``), with
  ``s`` the sample standard deviation of the ``x_k``. Why t and not the bootstrap used for
  evaluation seeds: a recipe has few training seeds (3 here), and a percentile bootstrap
  of 3 values has 10 distinct resamples and an interval that never leaves their range
  (it covers far less than 95 %); the t interval is exact for normally distributed seed
  means and is the usual choice for a handful of seeds. NaN with fewer than 2 seeds;
* ``ci_low``, ``ci_high``: the percentile bootstrap interval over evaluation episodes of
  the leaderboard (:func:`~exo_gym.benchmark.leaderboard.bootstrap_mean_ci`), resampling
  each (training seed, scenario) stratum's episodes: the uncertainty of evaluation alone,
  with the training seeds fixed.

The seed interval is the one that says how well the *recipe* does; the other only how
precisely these particular agents were measured.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from exo_gym.benchmark.spec import SB3_PREFIX, PolicySpec

SEED_DIR = re.compile(r"^seed(\d+)$")
"""Name of a training seed's agent directory inside a recipe."""
AGENT_FILES: tuple[str, ...] = ("agent.json", "model.zip")
"""Files that make a directory an agent (pickle-free, or an SB3 zip)."""
LEVEL = 0.95
RECIPE_COLUMNS: tuple[str, ...] = ("scenario", "recipe", "metric", "direction", "n_seeds", "n",
                                   "mean", "seed_ci_low", "seed_ci_high", "ci_low", "ci_high")


def _is_agent(path: Path) -> bool:
    return any((path / f).is_file() for f in AGENT_FILES)


def recipe_seeds(path: str | Path) -> list[tuple[int, Path]]:
    """The training seeds of a recipe directory: ``(k, path/seed<k>)`` sorted by ``k``.

    Empty when ``path`` is an agent itself or holds no ``seed<k>`` agent directory.
    """
    p = Path(path)
    if not p.is_dir() or _is_agent(p):
        return []
    found = []
    for child in p.iterdir():
        m = SEED_DIR.match(child.name)
        if m and child.is_dir() and _is_agent(child):
            found.append((int(m.group(1)), child))
    return sorted(found)


def expand_recipes(specs: Sequence[PolicySpec]) -> list[PolicySpec]:
    """Specs with every ``sb3:<recipe dir>`` replaced by one spec per training seed.

    Parameters
    ----------
    specs : sequence of PolicySpec
        As given on the command line; others pass unchanged.

    Returns
    -------
    list of PolicySpec
        ``sb3:<recipe>/seed<k>`` for each seed (same parameters, default labels), in
        seed order, where the recipe was.
    """
    out: list[PolicySpec] = []
    for spec in specs:
        seeds = (recipe_seeds(spec.name[len(SB3_PREFIX):])
                 if spec.name.startswith(SB3_PREFIX) else [])
        if not seeds:
            out.append(spec)
            continue
        root = spec.name.rstrip("/")
        out += [PolicySpec(f"{root}/{path.name}", dict(spec.params)) for _, path in seeds]
    return out


def recipe_of(policy: str) -> tuple[str, int] | None:
    """``(recipe spec, training seed)`` of a policy name ``sb3:<recipe>/seed<k>``, else None."""
    if not policy.startswith(SB3_PREFIX):
        return None
    head, _, last = policy.rstrip("/").rpartition("/")
    m = SEED_DIR.match(last)
    if not head or m is None or head == SB3_PREFIX.rstrip(":"):
        return None
    return head, int(m.group(1))


def t_interval(values: np.ndarray, level: float = LEVEL) -> tuple[float, float, float]:
    """Mean and Student t interval of the mean of independent values.

    Parameters
    ----------
    values : ndarray
        Finite values (one per training seed).
    level : float
        Confidence level in (0, 1).

    Returns
    -------
    mean, low, high : float
        NaN interval with fewer than 2 values (mean NaN with none).
    """
    from scipy import stats

    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return float("nan"), float("nan"), float("nan")
    mean = float(x.mean())
    if x.size < 2:
        return mean, float("nan"), float("nan")
    sem = float(x.std(ddof=1) / np.sqrt(x.size))
    if sem == 0.0:
        return mean, mean, mean
    lo, hi = stats.t.interval(level, x.size - 1, loc=mean, scale=sem)
    return mean, float(lo), float(hi)


def recipe_summary(results: Any, metrics: Sequence[str] | None = None,
                   n_resamples: int = 2000, seed: int = 0) -> Any:
    """Rows of every recipe in stored episodes (module docstring).

    Parameters
    ----------
    results : pandas.DataFrame
        Stored episodes (``policy``, ``scenario``, ``seed`` and the metrics).
    metrics : sequence of str, optional
        Default every metric.
    n_resamples, seed : int
        Bootstrap of the evaluation interval (as the leaderboard's).

    Returns
    -------
    pandas.DataFrame
        Columns :data:`RECIPE_COLUMNS`, ``scenario`` a scenario or ``"overall"``;
        empty when no policy belongs to a recipe.
    """
    import pandas as pd

    from exo_gym.benchmark.leaderboard import OVERALL, _rng, bootstrap_mean_ci
    from exo_gym.benchmark.metrics import DIRECTION, METRIC_NAMES

    metrics = list(metrics or METRIC_NAMES)
    rows: list[dict[str, Any]] = []
    if not len(results):
        return pd.DataFrame(columns=list(RECIPE_COLUMNS))
    owner = {p: recipe_of(str(p)) for p in results["policy"].unique()}
    mine = results[results["policy"].map(lambda p: owner[p] is not None)]
    if not len(mine):
        return pd.DataFrame(columns=list(RECIPE_COLUMNS))
    known = {p: r for p, r in owner.items() if r is not None}
    mine = mine.assign(_recipe=mine["policy"].map(lambda p: known[p][0]),
                       _tseed=mine["policy"].map(lambda p: known[p][1]))
    for recipe, by_recipe in mine.groupby("_recipe", sort=True):
        scenarios = sorted(by_recipe["scenario"].unique())
        for scenario in [*scenarios, OVERALL]:
            part = by_recipe if scenario == OVERALL else by_recipe[
                by_recipe["scenario"] == scenario]
            for metric in metrics:
                seed_means, strata = [], []
                for _, g in part.groupby("_tseed", sort=True):
                    v = g[metric].to_numpy(dtype=float)
                    v = v[np.isfinite(v)]
                    if v.size:
                        seed_means.append(v.mean())
                    for _, gs in g.groupby("scenario", sort=True):
                        w = gs[metric].to_numpy(dtype=float)
                        strata.append(np.sort(w[np.isfinite(w)]))
                mean, s_lo, s_hi = t_interval(np.array(seed_means))
                _, lo, hi, n = bootstrap_mean_ci(
                    strata, _rng(seed, str(recipe), scenario, metric), n_resamples)
                rows.append({"scenario": scenario, "recipe": recipe, "metric": metric,
                             "direction": DIRECTION.get(metric, ""),
                             "n_seeds": len(seed_means), "n": n, "mean": mean,
                             "seed_ci_low": s_lo, "seed_ci_high": s_hi,
                             "ci_low": lo, "ci_high": hi})
    return pd.DataFrame(rows, columns=list(RECIPE_COLUMNS))


def recipe_lines(table: Any, metrics: Sequence[str]) -> list[str]:
    """Markdown section of :func:`recipe_summary`'s overall rows (empty without recipes)."""
    from exo_gym.benchmark.leaderboard import OVERALL, _fmt

    if table is None or not len(table):
        return []
    overall = table[table["scenario"] == OVERALL]
    head = ["recipe", "seeds", *metrics]
    lines = ["## Recipes over training seeds", "",
             "Each recipe's agents (one per training seed, each with its own rows above): "
             "mean over training seeds of each seed's mean, `[low, high]` its 95 % Student t "
             "interval over the training seeds, then `eval [low, high]` the 95 % bootstrap "
             "interval over evaluation episodes with the seeds fixed "
             "(`exo_gym/benchmark/recipes.py`). `recipes.csv` has every scenario.", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for recipe, g in overall.groupby("recipe", sort=True):
        by = {str(r["metric"]): r for _, r in g.iterrows()}
        cells = [f"`{recipe}`", str(int(g["n_seeds"].max()))]
        for m in metrics:
            r = by.get(m)
            cells.append("--" if r is None or not np.isfinite(r["mean"]) else
                         f"{_fmt(r['mean'])} [{_fmt(r['seed_ci_low'])}, "
                         f"{_fmt(r['seed_ci_high'])}] eval [{_fmt(r['ci_low'])}, "
                         f"{_fmt(r['ci_high'])}]")
        lines.append("| " + " | ".join(cells) + " |")
    return [*lines, ""]


def write_recipes(results: Any, out_dir: str | Path, metrics: Sequence[str],
                  n_resamples: int = 2000, seed: int = 0) -> list[str]:
    """Write ``out_dir/recipes.csv`` (:func:`recipe_summary`) and return its Markdown
    section for ``write_leaderboard(..., recipes=...)``; nothing without a recipe."""
    if not len(results) or "policy" not in results.columns:
        return []
    table = recipe_summary(results, n_resamples=n_resamples, seed=seed)
    if not len(table):
        return []
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table.to_csv(out / "recipes.csv", index=False, float_format="%.6g")
    return recipe_lines(table, metrics)
