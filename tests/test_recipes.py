"""Recipes over training seeds (exo_gym.benchmark.recipes): expansion, identities, intervals.

Known answers: a recipe's mean is the mean of its seeds' means; its interval over training
seeds is mean +- t_{0.975, m-1} s / sqrt(m) (2 degrees of freedom, 3 seeds: the closed form
t_p = (2p - 1) sqrt(2 / (4 p (1 - p)))); a seed
that is the same every time gives a zero-width interval; a seed's episodes stay its own.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from exo_gym.benchmark.leaderboard import HEADLINE, OVERALL, write_leaderboard
from exo_gym.benchmark.metrics import DIRECTION, METRIC_NAMES
from exo_gym.benchmark.recipes import (
    expand_recipes,
    recipe_of,
    recipe_seeds,
    recipe_summary,
    t_interval,
    write_recipes,
)
from exo_gym.benchmark.spec import PolicySpec

T_975_2 = 0.95 * np.sqrt(2.0 / (4.0 * 0.975 * 0.025))  # Student t quantile, 2 dof


def _recipe_dir(root: Path, seeds: tuple[int, ...] = (0, 1, 2)) -> Path:
    d = root / "agents" / "ppo_pure"
    for k in seeds:
        (d / f"seed{k}").mkdir(parents=True)
        (d / f"seed{k}" / "agent.json").write_text(json.dumps({"seed": k}))
    (d / "learning_curves.png").write_bytes(b"")  # other files of a recipe are ignored
    (d / "seedling").mkdir()
    return d


def test_expansion_and_names(tmp_path: Path) -> None:
    d = _recipe_dir(tmp_path, (0, 2, 10))
    assert [k for k, _ in recipe_seeds(d)] == [0, 2, 10]
    assert recipe_seeds(d / "seed0") == []  # an agent is not a recipe
    specs = expand_recipes([PolicySpec.parse("ctc"), PolicySpec.parse(f"sb3:{d}"),
                            PolicySpec.parse(f"sb3:{d / 'seed2'}")])
    names = [s.name for s in specs]
    assert names == ["ctc", f"sb3:{d}/seed0", f"sb3:{d}/seed2", f"sb3:{d}/seed10",
                     f"sb3:{d}/seed2"]
    # Each seed is its own policy: another agent directory, another identity.
    assert len({s.param_hash for s in specs[1:4]}) == 3
    assert recipe_of(f"sb3:{d}/seed10") == (f"sb3:{d}", 10)
    assert recipe_of("sb3:x/agent") is None and recipe_of("ctc") is None


def test_t_interval_known_answers() -> None:
    mean, lo, hi = t_interval(np.array([1.0, 2.0, 3.0]))
    assert mean == 2.0
    assert hi - mean == pytest.approx(T_975_2 * 1.0 / np.sqrt(3.0), rel=1e-12)
    assert mean - lo == pytest.approx(hi - mean, rel=1e-12)
    assert t_interval(np.array([5.0, 5.0])) == (5.0, 5.0, 5.0)
    m1, l1, h1 = t_interval(np.array([4.0]))
    assert m1 == 4.0 and np.isnan(l1) and np.isnan(h1)
    with pytest.raises(ValueError, match="level"):
        t_interval(np.array([1.0, 2.0]), level=1.5)


def _store(recipe: str, seed_levels: dict[int, float], n_eval: int = 5) -> pd.DataFrame:
    """Episodes of a recipe's seeds and of a controller: every metric of seed k is its
    level plus a zero-mean evaluation pattern, so seed k's mean is its level exactly."""
    pattern = np.linspace(-0.1, 0.1, n_eval)
    rows = []
    agents = {f"sb3:{recipe}/seed{k}": lvl for k, lvl in seed_levels.items()}
    for policy, lvl in {**agents, "ctc": 9.0}.items():
        for scenario, shift in (("a", 0.0), ("b", 1.0)):
            for s in range(n_eval):
                row = {m: lvl + shift + pattern[s] for m in METRIC_NAMES}
                row.update(diverged=0.0, policy_error=0.0, fell=0.0, fdi_missed=np.nan,
                           fdi_delay_s=np.nan, time_to_fall_s=np.nan)
                row.update(label=policy, policy=policy, scenario=scenario, seed=s,
                           oracle=False, n_steps=100, dt=0.001)
                rows.append(row)
    return pd.DataFrame(rows)


def test_recipe_rows_over_training_seeds() -> None:
    levels = {0: 1.0, 1: 2.0, 2: 4.0}
    table = recipe_summary(_store("agents/r", levels), n_resamples=200)
    assert set(table["recipe"]) == {"sb3:agents/r"}  # the controller is no recipe
    row = table[(table["scenario"] == OVERALL) & (table["metric"] == "rmse_deg")].iloc[0]
    x = np.array([1.5, 2.5, 4.5])  # each seed's mean over both scenarios
    assert row["n_seeds"] == 3 and row["n"] == 30
    assert row["mean"] == pytest.approx(x.mean(), rel=1e-12)
    half = T_975_2 * x.std(ddof=1) / np.sqrt(3)
    assert row["seed_ci_high"] - row["mean"] == pytest.approx(half, rel=1e-9)
    assert row["mean"] - row["seed_ci_low"] == pytest.approx(half, rel=1e-9)
    # The evaluation interval (seeds fixed) is far narrower than the one over seeds.
    assert row["seed_ci_low"] < row["ci_low"] <= row["mean"] <= row["ci_high"] < row[
        "seed_ci_high"]
    a = table[(table["scenario"] == "a") & (table["metric"] == "rmse_deg")].iloc[0]
    assert a["mean"] == pytest.approx(np.mean([1.0, 2.0, 4.0]), rel=1e-12)
    # NaN metrics (no estimator) give NaN rows, not errors.
    d = table[(table["scenario"] == OVERALL) & (table["metric"] == "fdi_delay_s")].iloc[0]
    assert d["n_seeds"] == 0 and np.isnan(d["mean"])
    assert DIRECTION["rmse_deg"] == row["direction"]


def test_leaderboard_keeps_seed_rows_and_adds_the_recipe(tmp_path: Path) -> None:
    results = _store("agents/r", {0: 1.0, 1: 1.0, 3: 1.0})
    lines = write_recipes(results, tmp_path, HEADLINE, n_resamples=100)
    summary = write_leaderboard(results, tmp_path, {"command": "test"}, n_resamples=100,
                                recipes=lines)
    assert {f"sb3:agents/r/seed{k}" for k in (0, 1, 3)} <= set(summary["policy"])
    text = (tmp_path / "leaderboard.md").read_text(encoding="utf-8")
    assert "## Recipes over training seeds" in text and "`sb3:agents/r`" in text
    table = pd.read_csv(tmp_path / "recipes.csv")
    row = table[(table["scenario"] == OVERALL) & (table["metric"] == "rmse_deg")].iloc[0]
    # Three identical seeds: the interval over seeds has zero width.
    assert row["seed_ci_low"] == row["mean"] == row["seed_ci_high"] == pytest.approx(1.5)
    assert write_recipes(results[results["policy"] == "ctc"], tmp_path / "plain",
                         HEADLINE) == []
    assert not (tmp_path / "plain" / "recipes.csv").exists()


def test_the_leaderboard_command_expands_a_recipe(tmp_path: Path) -> None:
    import argparse

    from exo_gym.benchmark.commands_leaderboard import selection

    d = _recipe_dir(tmp_path, (0, 1))
    args = argparse.Namespace(scenario=["nominal"], seeds="2", suite="paper",
                              policy=[f"ctc,sb3:{d}"], trust_pickle=True)
    _, seeds, specs = selection(args)
    assert seeds == [0, 1]
    assert [s.name for s in specs] == ["ctc", f"sb3:{d}/seed0", f"sb3:{d}/seed1"]
    assert all(s.params == {"trust_pickle": True} for s in specs[1:])
