"""The ZMP is defined only under load: the vertical ground reaction gates the ZMP metrics
(10 % of body weight), rows below count in ``unloaded_frac``; the env reports both."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from test_metrics import N, make_record

import exo_gym  # noqa: F401
from exo_gym import controllers
from exo_gym.benchmark.metrics import LOAD_SHARE_MIN, compute_metrics
from exo_gym.benchmark.runner import rollout

W = 1000.0  # N


def _loaded_record(grf: np.ndarray, margin: np.ndarray) -> dict[str, float]:
    rec = make_record(grf_z_n=grf, zmp_margin=margin)
    rec.meta["body_weight_n"] = W
    return compute_metrics(rec)


def test_rows_below_the_load_share_count_as_unloaded_and_carry_no_zmp() -> None:
    assert LOAD_SHARE_MIN == 0.10
    grf = np.full(N, W)
    margin = np.full(N, 0.05)
    # 50 rows nearly unloaded: the ZMP there is num / F_z with F_z ~ 0, hundreds of metres.
    grf[200:250] = 0.31
    margin[200:250] = -700.0
    grf[600] = 0.1 * W  # exactly the share: loaded
    margin[600] = -0.3
    grf[700:710] = 0.099 * W  # just below
    margin[700:710] = -40.0
    m = _loaded_record(grf, margin)
    assert m["unloaded_frac"] == pytest.approx(60 / N)
    assert m["zmp_margin_min_inst_mm"] == pytest.approx(-300.0)  # the loaded row at 10 %
    assert m["zmp_outside_frac"] == pytest.approx(1 / (N - 60))
    assert m["zmp_margin_mean_mm"] == pytest.approx(1000 * (0.05 * (N - 61) - 0.3) / (N - 60))
    assert m["zmp_margin_min_mm"] == pytest.approx(50.0)  # the one-row dip is not held


def test_a_lift_off_is_unloaded_not_a_margin() -> None:
    grf = np.full(N, W)
    margin = np.full(N, 0.05)
    grf[300:400] = -5.0  # the ground would have to pull
    margin[300:400] = -np.inf
    m = _loaded_record(grf, margin)
    assert m["unloaded_frac"] == pytest.approx(0.1)
    assert m["zmp_margin_min_mm"] == pytest.approx(50.0)
    assert m["zmp_margin_min_inst_mm"] == pytest.approx(50.0)


def test_without_a_load_signal_every_finite_row_counts() -> None:
    margin = np.full(N, 0.05)
    margin[5] = -0.2
    m = compute_metrics(make_record(zmp_margin=margin))
    assert np.isnan(m["unloaded_frac"]) and m["zmp_margin_min_inst_mm"] == pytest.approx(-200)


def test_the_env_reports_the_vertical_reaction_that_carries_the_body_over_a_stride() -> None:
    """Over whole strides of a periodic gait the CoM's vertical velocity returns to its
    start, so the mean vertical ground reaction is the body weight."""
    env = gym.make("ExoFault-v0", scenario="nominal", duration=2.2)  # two 1.1 s strides
    rec = rollout(controllers.make("ctc", env), env, 0)
    w = rec.meta["body_weight_n"]
    assert w == pytest.approx(98.0 * 9.81, rel=0.02)
    assert rec["grf_z_n"].shape == (rec.n_steps,)
    assert float(np.mean(rec["grf_z_n"])) == pytest.approx(w, rel=0.03)
    # The reaction is the ZMP's denominator: where it is loaded, the two ZMP readers agree.
    loaded = rec["grf_z_n"] > LOAD_SHARE_MIN * w
    np.testing.assert_allclose(rec["zmp"][loaded], rec["zmp_cop"][loaded], atol=1e-6)
    env.close()


def test_the_instantaneous_margin_stays_in_the_metre_range_when_the_episode_walks() -> None:
    """PFTC on the paper scenario, seed 0: walks its 10 s, and its instantaneous margin
    stays in the metre range (ungated, one step of 0.08 % body weight once put the ZMP
    269 m outside the foot)."""
    from exo_gym.benchmark.episode import make_policy, policy_env_kwargs
    from exo_gym.benchmark.spec import PolicySpec

    spec = PolicySpec("pftc")
    env = gym.make("ExoFault-v0", scenario="paper", **policy_env_kwargs(spec))
    m = compute_metrics(rollout(make_policy(spec, env), env, 0))
    env.close()
    assert m["fell"] == 0.0
    assert -10_000.0 < m["zmp_margin_min_inst_mm"] <= m["zmp_margin_min_mm"]
    # The event-driven stance hands the load over in double support: at most a few steps
    # carry less than the gate (the clock switch's instant handover left one per switch).
    assert 0.0 <= m["unloaded_frac"] < 0.01
