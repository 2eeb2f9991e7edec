"""Learning curves over training seeds (exo_gym.rl.curves) on synthetic run logs.

Known answers: seeds whose evaluation curves are straight lines y = a x + c_k, logged at
different env steps, interpolate exactly, so the band's mean is a x + mean(c) and its
half-width t_{0.975, 2} sd(c) / sqrt(3) everywhere; the grid spans only the steps every
seed reached; a training curve of constant episodes is that constant.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from exo_gym.rl.callbacks import EVAL_COLUMNS
from exo_gym.rl.curves import recipe_curves, seed_band, write_recipe_curves

T_975_2 = 0.95 * np.sqrt(2.0 / (4.0 * 0.975 * 0.025))  # closed form for 2 dof
SLOPE, OFFSETS, DT = 2e-5, (1.0, 2.0, 6.0), 0.001


def _run(root: Path, k: int, c: float, last: int) -> Path:
    d = root / f"seed{k}"
    (d / "monitor").mkdir(parents=True)
    steps = np.linspace(0, last, 11).astype(int) + 3 * k  # other env steps per seed
    with (d / "eval.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=EVAL_COLUMNS)
        w.writeheader()
        for i, s in enumerate(steps):
            w.writerow({"agent_steps": 1000 * i, "env_steps": int(s), "wall_time_s": i,
                        "mean_return": SLOPE * s + c, "std_return": 0.0,
                        "mean_episode_time_s": 1.0 + c, "fell_fraction": 1.0,
                        "n_episodes": 2})
    lines = ["#" + json.dumps({"t_start": 0.0, "env_id": "ExoFault-v0"}),
             "r,l,t,time,fell,scenario"]
    lines += [f"{5.0 + k},50,{i}.0,0.5,True,tune_paper" for i in range(200)]
    (d / "monitor" / "0.monitor.csv").write_text("\n".join(lines) + "\n")
    return d


def test_band_of_straight_lines_is_known(tmp_path: Path) -> None:
    runs = [_run(tmp_path, k, c, 100_000 + 5_000 * k) for k, c in enumerate(OFFSETS)]
    bands = recipe_curves(runs, DT, n_points=25)
    ev = bands[(bands["source"] == "eval") & (bands["quantity"] == "return")]
    x = ev["env_steps"].to_numpy()
    assert x[0] == 6 and x[-1] == 100_000  # latest start (seed 2), earliest end (seed 0)
    c = np.array(OFFSETS)
    assert np.allclose(ev["mean"], SLOPE * x + c.mean(), rtol=1e-12)
    half = T_975_2 * c.std(ddof=1) / np.sqrt(3)
    assert np.allclose(ev["ci_high"] - ev["mean"], half, rtol=1e-9)
    assert np.allclose(ev["mean"] - ev["ci_low"], half, rtol=1e-9)
    assert set(ev["n_seeds"]) == {3}
    tr = bands[(bands["source"] == "train") & (bands["quantity"] == "return")]
    assert len(tr) and np.allclose(tr["mean"], 6.0)  # constant episodes 5, 6, 7
    files = write_recipe_curves(runs, tmp_path / "recipe", DT, "synthetic recipe")
    assert [f.name for f in files] == ["learning_curves.csv", "learning_curves.png"]
    assert files[1].stat().st_size > 10_000


def test_band_edge_cases() -> None:
    one = seed_band([(np.array([0.0, 10.0]), np.array([1.0, 3.0]))], n_points=3)
    assert list(one["mean"]) == [1.0, 2.0, 3.0] and one["ci_low"].isna().all()
    apart = seed_band([(np.array([0.0, 1.0]), np.zeros(2)),
                       (np.array([2.0, 3.0]), np.zeros(2))])
    assert apart.empty  # no step that every seed reached
    with pytest.raises(ValueError, match="n_points"):
        seed_band([], n_points=1)
