"""`exo-gym perf`: the instrument runs every measurement and reports it."""

from __future__ import annotations

import numpy as np


def test_perf_measures_every_row_and_renders_them() -> None:
    """A tiny `exo-gym perf` run: every measurement is taken, every ratio is positive
    and finite, and the report names each row with its target."""
    from exo_gym.perf import TARGETS, measure, to_markdown

    res = measure(repeats=1, steps=10, episodes=2, episode_s=0.05, progress=False,
                  vec_envs=2)
    ratios = dict(res["ratio"])
    for key in ("env_nominal", "vec_nominal", "closed_aftc", "closed_vec_aftc",
                "closed_vec_pftc", "closed_vec_ctc", "closed_vec_smc", "vec_physics",
                "sweep_scaling"):
        assert np.isfinite(ratios[key]) and ratios[key] > 0.0, key
    text = to_markdown(res, "exo-gym perf (test)")
    assert "closed loop aftc over the vector env (2 copies, `make_vector`), per copy" in text
    assert f"| {TARGETS['closed_aftc']:.0%} |" in text
    assert text.count("| met |") + text.count("| missed |") == 4
    verdict = "met" if ratios["closed_vec_aftc"] >= TARGETS["closed_aftc"] else "missed"
    assert (f"AFTC closed-loop target (35%) is {verdict} per copy over 2 copies "
            f"({ratios['closed_vec_aftc']:.1%})") in text
