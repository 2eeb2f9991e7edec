"""Every shipped scenario, and random valid ones, run through ExoFault-v0 without NaN."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_faults import fault_cards

import exo_gym  # noqa: F401
from exo_gym import controllers
from exo_gym.faults import Scenario, list_scenarios, load_scenario


def run(scenario: Any, duration: float | None, seed: int = 0,
        policy: str = "smc") -> tuple[int, dict]:
    env = gym.make("ExoFault-v0", scenario=scenario, duration=duration)
    pol = controllers.make(policy, env)
    obs, info = env.reset(seed=seed)
    pol.reset(seed=seed)
    n, done = 0, False
    while not done:
        action, _ = pol.predict(obs)
        assert np.isfinite(action).all()
        obs, r, term, trunc, info = env.step(action)
        pol.observe_info(info)
        assert np.isfinite(obs).all() and np.isfinite(r)
        assert np.isfinite(info["q_true"]).all() and np.isfinite(info["torque_delivered"]).all()
        assert not info["diverged"]
        n += 1
        done = term or trunc
    return n, info


@pytest.mark.parametrize("name", list_scenarios())
def test_shipped_scenario_runs_past_its_faults(name: str) -> None:
    """Up to 1 s after the last onset (at least 2 s): the faults act, nothing is NaN."""
    sc = load_scenario(name)
    onsets = [f.onset for f in sc.faults]
    duration = min(sc.duration, max(2.0, max(onsets, default=0.0) + 1.0))
    n, info = run(name, duration)
    assert n == round(duration * 1000) or info["fell"]


@pytest.mark.slow
@pytest.mark.parametrize("name", list_scenarios())
def test_shipped_scenario_runs_a_full_episode(name: str) -> None:
    n, info = run(name, None)
    assert n == round(load_scenario(name).duration * 1000) or info["fell"]


env_cards = st.fixed_dictionaries({
    "name": st.just("random"),
    "duration": st.just(0.6),
    "faults": st.lists(fault_cards(), max_size=3),
    "noise": st.fixed_dictionaries({"torque": st.floats(0.0, 0.5),
                                    "encoder_std": st.floats(0.0, 0.01)}),
    "uncertainty": st.fixed_dictionaries({k: st.floats(0.0, 0.3)
                                          for k in ("mass", "inertia", "com", "friction")}),
})


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(card=env_cards, seed=st.integers(0, 2**31 - 1))
def test_random_valid_scenarios_run_in_the_env(card: dict[str, Any], seed: int) -> None:
    for f in card["faults"]:
        f["onset"] = min(f["onset"], 0.3)  # act within the short episode
    run(Scenario.from_dict(card), None, seed=seed, policy="pftc")
