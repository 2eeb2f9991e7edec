"""Learning curves over training seeds: mean and 95 % interval, env steps on the x axis.

Each run of a recipe (one per training seed) logs its deterministic evaluations
(``eval.csv``) and its training episodes (the Monitor CSV); :func:`exo_gym.rl.export.learning_curve`
puts both on the env-step axis (1 kHz steps). The seeds' evaluations fall at the same
agent steps but not exactly the same env steps (a hold is cut short where an episode
ends), so every seed's curve is interpolated linearly onto one grid of env steps, from the
latest first point to the earliest last point of the seeds (no extrapolation). Per grid
point the band is the mean over seeds with its 95 % Student t interval
(:func:`exo_gym.benchmark.recipes.t_interval`: a handful of seeds, see there why t).

The training-episode curve of a seed is the running mean of its last
:data:`TRAIN_WINDOW` episodes' values (episodes differ by scenario, so single
episodes scatter far more than the evaluation means).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from exo_gym.benchmark.recipes import t_interval

TRAIN_WINDOW = 50
"""Training episodes in the running mean of a seed's training curve."""
QUANTITIES: tuple[tuple[str, str], ...] = (("return", "episode return (reward sum)"),
                                           ("episode_time_s", "time walked (s)"))
"""Curve columns and their axis labels."""
CURVE_COLUMNS: tuple[str, ...] = ("source", "quantity", "env_steps", "mean", "ci_low",
                                  "ci_high", "n_seeds")


def seed_band(curves: Sequence[tuple[np.ndarray, np.ndarray]], n_points: int = 60
              ) -> pd.DataFrame:
    """Mean and 95 % t interval over seeds of curves interpolated onto a common grid.

    Parameters
    ----------
    curves : sequence of (x, y)
        One curve per seed: x env steps (increasing), y values; empty curves are skipped.
    n_points : int
        Grid points (>= 2) between the latest start and the earliest end of the curves.

    Returns
    -------
    DataFrame
        ``env_steps``, ``mean``, ``ci_low``, ``ci_high``, ``n_seeds`` (empty if no two
        points are shared by every curve).
    """
    if n_points < 2:
        raise ValueError(f"n_points must be >= 2, got {n_points}")
    kept = [(np.asarray(x, float), np.asarray(y, float)) for x, y in curves if len(x)]
    cols = ["env_steps", "mean", "ci_low", "ci_high", "n_seeds"]
    if not kept:
        return pd.DataFrame(columns=cols)
    lo = max(float(x[0]) for x, _ in kept)
    hi = min(float(x[-1]) for x, _ in kept)
    if not hi > lo:
        return pd.DataFrame(columns=cols)
    grid = np.linspace(lo, hi, n_points)
    values = np.array([np.interp(grid, x, y) for x, y in kept])  # (seeds, points)
    rows = [(*t_interval(values[:, j]), len(kept)) for j in range(grid.size)]
    out = pd.DataFrame(rows, columns=["mean", "ci_low", "ci_high", "n_seeds"])
    out.insert(0, "env_steps", grid)
    return out


def _seed_curves(curve: pd.DataFrame, source: str, column: str) -> tuple[np.ndarray, np.ndarray]:
    part = curve[curve["source"] == source].sort_values("env_steps", kind="stable")
    x = part["env_steps"].to_numpy(float)
    y = part[column].to_numpy(float)
    if source == "train" and len(y):
        y = pd.Series(y).rolling(TRAIN_WINDOW, min_periods=1).mean().to_numpy()
    return x, y


def recipe_curves(run_dirs: Sequence[str | Path], env_dt: float,
                  n_points: int = 60) -> pd.DataFrame:
    """The bands of a recipe's runs, for both sources and :data:`QUANTITIES`.

    Parameters
    ----------
    run_dirs : sequence of path
        One run directory per training seed.
    env_dt : float
        Env control period (s).
    n_points : int
        Grid points per band.

    Returns
    -------
    DataFrame
        Columns :data:`CURVE_COLUMNS`; ``source`` is ``"eval"`` (deterministic evaluation
        episodes) or ``"train"`` (running mean of training episodes).
    """
    from exo_gym.rl.export import learning_curve

    if not run_dirs:
        raise ValueError("run_dirs must name at least one run directory")
    logs = [learning_curve(d, env_dt) for d in run_dirs]
    frames = []
    for source in ("eval", "train"):
        for column, _ in QUANTITIES:
            band = seed_band([_seed_curves(c, source, column) for c in logs], n_points)
            if len(band):
                band.insert(0, "quantity", column)
                band.insert(0, "source", source)
                frames.append(band)
    if not frames:
        return pd.DataFrame(columns=list(CURVE_COLUMNS))
    return pd.concat(frames, ignore_index=True)[list(CURVE_COLUMNS)]


def plot_recipe_curves(bands: pd.DataFrame, path: str | Path, title: str) -> Any:
    """Draw :func:`recipe_curves`' bands (PNG at ``path``); returns the figure (closed).

    Two panels (return, time walked), env steps in millions on the shared x axis; each
    source is its mean line with its 95 % band over seeds.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True)
    styles = {"eval": ("C3", "evaluation (deterministic, fixed tune episodes)"),
              "train": ("C0", f"training episodes (running mean of {TRAIN_WINDOW})")}
    n = int(bands["n_seeds"].max()) if len(bands) else 0
    for ax, (column, label) in zip(axes, QUANTITIES, strict=True):
        for source, (color, name) in styles.items():
            b = bands[(bands["source"] == source) & (bands["quantity"] == column)]
            if b.empty:
                continue
            x = b["env_steps"].to_numpy(float) / 1e6
            ax.plot(x, b["mean"], color=color, lw=2, label=f"{name}: mean")
            ax.fill_between(x, b["ci_low"].to_numpy(float), b["ci_high"].to_numpy(float),
                            color=color, alpha=0.25, lw=0, label="95 % t interval over seeds")
        ax.set_ylabel(label, fontsize=11)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=10)
    axes[0].legend(fontsize=8, loc="lower right")
    axes[1].set_xlabel("env steps (millions, 1 kHz)", fontsize=11)
    fig.suptitle(f"{title} ({n} training seed{'s' if n != 1 else ''})", fontsize=12)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return fig


def write_recipe_curves(run_dirs: Sequence[str | Path], recipe_dir: str | Path, env_dt: float,
                        title: str) -> list[Path]:
    """``learning_curves.csv`` and ``learning_curves.png`` of a recipe's runs, written into
    ``recipe_dir``; returns the paths."""
    out = Path(recipe_dir)
    out.mkdir(parents=True, exist_ok=True)
    bands = recipe_curves(run_dirs, env_dt)
    csv, png = out / "learning_curves.csv", out / "learning_curves.png"
    bands.to_csv(csv, index=False, float_format="%.6g")
    plot_recipe_curves(bands, png, title)
    return [csv, png]
