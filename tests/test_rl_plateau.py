"""The plateau stop rule (exo_gym.rl.plateau) on curves with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from exo_gym.rl.plateau import PlateauRule

STEP = 100_000  # env steps between evaluations


def _steps(n: int) -> list[int]:
    return [STEP * i for i in range(n)]


def test_a_jump_stops_window_evaluations_after_it() -> None:
    # Not before evaluation 11 (1e6 env steps): the flat start would stop at evaluation 6.
    rule = PlateauRule(window=5, tolerance=0.05, min_env_steps=1_000_000)
    e = [0.0] * 10 + [1.0] * 20  # learned at evaluation 11 (index 10)
    # Evaluations 11..15 hold the jump in their window; at 16 the window (evaluations
    # 12..16) adds nothing to the best of 1..11.
    assert rule.first_stop(e, _steps(len(e))) == 16


def test_a_flat_curve_stops_at_the_minimum_budget() -> None:
    rule = PlateauRule(window=3, tolerance=0.02, min_env_steps=1_000_000)
    e = [-5.0] * 30
    assert rule.first_stop(e, _steps(30)) == 11  # first evaluation at 1e6 env steps
    assert PlateauRule(3, 0.02, 0).first_stop(e, _steps(30)) == 4  # n > window


def test_a_steadily_rising_curve_never_stops_within_the_budget() -> None:
    rule = PlateauRule(window=8, tolerance=0.02, min_env_steps=0)
    e = list(np.arange(50.0))  # 50 evaluations: 5 M env steps
    # The window gains w against a range of n - 1: a stop needs n - 1 >= w / tol = 400.
    assert rule.first_stop(e, _steps(50)) is None
    assert rule.first_stop(list(np.arange(420.0)), _steps(420)) == 401


def test_a_saturating_curve_stops_where_its_gain_falls_under_the_tolerance() -> None:
    rule = PlateauRule(window=4, tolerance=0.01, min_env_steps=0)
    tau = 5.0
    n = np.arange(80)
    e = 100.0 * (1.0 - np.exp(-n / tau)) - 50.0  # scale and sign do not matter
    stop = rule.first_stop(list(e), _steps(80))
    # Closed form: gain of the window ending at evaluation m (index m-1) is
    # 100 (exp(-(m-5)/tau) - exp(-(m-1)/tau)), range 100 (1 - exp(-(m-1)/tau)).
    m = np.arange(5, 80)
    gain = np.exp(-(m - 5) / tau) - np.exp(-(m - 1) / tau)
    rng = 1.0 - np.exp(-(m - 1) / tau)
    assert stop == int(m[np.argmax(gain <= 0.01 * rng)])
    assert rule.first_stop(list(-e), _steps(80)) == 5  # falling curve: no new best at all


def test_bad_rules_and_round_trip() -> None:
    for kw, what in (({"window": 0}, "window"), ({"tolerance": 1.0}, "tolerance"),
                     ({"min_env_steps": -1}, "min_env_steps")):
        with pytest.raises(ValueError, match=what):
            PlateauRule(**kw)
    r = PlateauRule(6, 0.03, 10)
    assert PlateauRule.from_dict(r.to_dict()) == r
    with pytest.raises(ValueError, match="unknown plateau"):
        PlateauRule.from_dict({"patience": 3})
    with pytest.raises(ValueError, match="one value per evaluation"):
        r.plateaued([1.0, 2.0], [0])
