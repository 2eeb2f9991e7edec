"""A law over n copies (make_vector) gives, row by row, the bits of its one-copy case (make)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import exo_gym  # noqa: F401
from exo_gym import controllers
from exo_gym.controllers.vector import FaultDetectorVector
from exo_gym.faults import Scenario
from exo_gym.joints import N_JOINTS

ARRAY_KEYS = ("A_hat", "v1", "v2", "v3", "U_as", "S2", "dq_hat", "z_hat", "fault_torque_hat",
              "fault_torque_raw", "torque_cancelled", "friction_hat", "friction_coef",
              "fdi_residual", "fault_detected")


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """The same bits (sign of zero included; NaN equal to NaN), same shape."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype.kind != "f":
        return bool(np.array_equal(a, b))
    eq = ((a == b) & (np.signbit(a) == np.signbit(b))) | (np.isnan(a) & np.isnan(b))
    return bool(eq.all())


def _assert_diagnostics(vec: Any, singles: list[Any]) -> None:
    d = vec.diagnostics()
    rows = [p.diagnostics() for p in singles]
    assert set(d) == set(rows[0])
    for key in d:
        if key == "detection_time":
            want = np.array([np.nan if r[key] is None else r[key] for r in rows])
            assert _same(d[key], want), key
        elif key == "isolated_joint":
            assert list(d[key]) == [r[key] for r in rows], key
        else:
            assert _same(d[key], np.array([r[key] for r in rows])), key


def _early_bias() -> Scenario:
    """A 25 N m bias on the right hip from 0.6 s: detection, isolation and the friction
    fit's freeze within a short run."""
    return Scenario.from_dict({
        "name": "early_hip_bias", "duration": 10.0,
        "faults": [{"channel": "actuator", "type": "bias", "joint": "hip_r", "onset": 0.6,
                    "profile": "abrupt", "end": None, "params": {"bias": 25.0}}],
        "noise": {"torque": 0.0, "encoder_std": 0.0},
        "uncertainty": {"mass": 0.0, "inertia": 0.0, "com": 0.0, "friction": 0.0},
        "human": {"stride_time_cv": 0.0, "amplitude_cv": 0.0}})


def run_pair(name: str, scenario: str | Scenario | list, n: int, steps: int, seed: int = 3,
             duration: float | None = None, resets: dict[int, list[int]] | None = None,
             **opts: Any) -> tuple[Any, list[Any], dict[str, int]]:
    """Drive ``make_vector(name)`` on a vector env and ``make(name)`` on ``n`` single envs
    side by side, with next-step autoreset, and assert every action equal bit for bit.

    ``resets`` maps a step to copies reset (env and controller) before it.
    """
    per_copy = scenario if isinstance(scenario, list) else [scenario] * n
    per_copy = [_early_bias() if sc == "early_hip_bias" else sc for sc in per_copy]
    kw: dict[str, Any] = {"terminate_on_fall": False,
                          "duration": duration if duration is not None else steps / 1000 + 1}
    venv = gym.make_vec("ExoFault-v0", num_envs=n, scenario=per_copy, **kw)
    envs = [gym.make("ExoFault-v0", scenario=sc, **kw).unwrapped for sc in per_copy]
    vec = controllers.make_vector(name, venv, **opts)
    singles = [controllers.make(name, e, **opts) for e in envs]
    obs, _ = venv.reset(seed=seed)
    single_obs = [e.reset(seed=seed + i)[0] for i, e in enumerate(envs)]
    ended = np.zeros(n, dtype=bool)     # episode ended on the last step
    starts = np.zeros(n, dtype=bool)    # first observation of an episode
    counts = {"switches": 0, "episodes": 0}
    resets = resets or {}
    for k in range(steps):
        if k in resets:
            mask = np.zeros(n, dtype=bool)
            mask[resets[k]] = True
            obs, _ = venv.reset(options={"reset_mask": mask})
            for i in resets[k]:
                single_obs[i] = envs[i].reset()[0]
                singles[i].reset()
            starts = starts | mask
        action, _ = vec.predict(obs, episode_start=starts)
        live = ~ended
        for i in np.flatnonzero(live):
            a, _ = singles[i].predict(single_obs[i])
            assert _same(action[i], a), (k, i, action[i] - a)
        # after predict the switch step counts 1
        counts["switches"] += int(np.sum(vec.steps_since_switch == 1))
        starts = ended.copy()
        obs, _, term, trunc, _ = venv.step(action)
        for i in range(n):
            if ended[i]:
                single_obs[i] = envs[i].reset()[0]
                singles[i].reset()
                counts["episodes"] += 1
            else:
                single_obs[i] = envs[i].step(action[i])[0]
            assert _same(obs[i], single_obs[i]), (k, i)
        ended = term | trunc
    venv.close()
    return vec, [s for s, e in zip(singles, ended, strict=True) if not e], counts


# ---------------------------------------------------------------------- bit for bit
@pytest.mark.parametrize("scenario", ["nominal", "early_hip_bias", "paper"])
def test_aftc_rows_equal_single_controllers(scenario: str) -> None:
    vec, singles, counts = run_pair("aftc", scenario, 3, 1800)
    assert counts["switches"] >= 3          # the stance-switch logic ran on every copy
    _assert_diagnostics(vec, singles)
    if scenario == "early_hip_bias":
        # The fault was detected and isolated: the FDI's masks were exercised.
        assert np.all(np.isfinite(vec.diagnostics()["detection_time"]))
        assert all(j is not None for j in vec.diagnostics()["isolated_joint"])
        assert vec.friction.frozen.all()


def test_aftc_over_copies_of_different_scenarios_takes_each_copys_thresholds() -> None:
    """Copies of a clean and a noisy card: each copy detects with the threshold set of
    its own card's operating condition, as a single AFTC on that card does."""
    vec, singles, _ = run_pair("aftc", ["early_hip_bias", "paper", "nominal"], 3, 1200)
    assert list(vec.fdi_noisy) == [s.fdi_noisy for s in singles] == [False, True, False]
    assert _same(vec.fdi.thresholds, np.array([s.fdi.thresholds for s in singles]))
    _assert_diagnostics(vec, singles)
    assert np.isfinite(vec.diagnostics()["detection_time"][0])


def test_pftc_rows_equal_single_controllers() -> None:
    vec, singles, _ = run_pair("pftc", "paper", 3, 1500)
    _assert_diagnostics(vec, singles)
    assert _same(vec.lyapunov(), np.array([s.lyapunov() for s in singles]))


@pytest.mark.parametrize(("name", "opts"), [("ctc", {}), ("smc", {}), ("smc", {"phi": 0.2})])
def test_ctc_and_smc_rows_equal_single_controllers(name: str, opts: dict[str, Any]) -> None:
    vec, singles, counts = run_pair(name, "paper", 3, 1200, **opts)
    assert counts["switches"] >= 3
    _assert_diagnostics(vec, singles)


def test_copies_out_of_step_and_autoreset() -> None:
    """Copies reset at different times (a masked reset, then next-step autoreset when
    each episode is truncated) keep the single controllers' bits."""
    vec, singles, counts = run_pair("aftc", "early_hip_bias", 3, 1500, duration=0.9,
                                    resets={250: [1], 400: [0, 2]})
    assert counts["episodes"] >= 3
    _assert_diagnostics(vec, singles)


@pytest.mark.slow
@pytest.mark.parametrize("opts", [
    {"accel_source": "difference", "velocity_source": "observer"},
    {"accel_source": "model", "anti_windup": False},
    {"observer_input": "acceleration", "switch_z": "torque", "fdi_isolation_s": 0.0},
    {"observer_input": "acceleration", "switch_z": "keep"},
    {"observer_injection": "momentum", "observer_discretisation": "semi_implicit",
     "switch_z": "zero"},
    {"observer_discretisation": "euler", "fault_estimator": "observer"},
    {"friction_id_delay_s": 0.0, "compensate": False, "dead_zone": 0.01, "sigma": 0.5,
     "integral_leak": 1.0, "friction_id": False},
])
def test_aftc_options_equal_single_controllers(opts: dict[str, Any]) -> None:
    vec, singles, _ = run_pair("aftc", "early_hip_bias", 2, 1500, **opts)
    _assert_diagnostics(vec, singles)


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["multi_fault", "knee_loe50", "ankle_stuck",
                                      "encoder_dropout_hip"])
def test_aftc_more_scenarios_equal_single_controllers(scenario: str) -> None:
    vec, singles, _ = run_pair("aftc", scenario, 2, 2500, seed=11)
    _assert_diagnostics(vec, singles)


# ---------------------------------------------------------------------- API
def test_interface_shapes_and_reset_mask() -> None:
    venv = gym.make_vec("ExoFault-v0", num_envs=3, scenario="nominal")
    pol = controllers.make_vector("aftc", venv)
    obs, _ = venv.reset(seed=0)
    a, state = pol.predict(obs, state="s")
    assert a.shape == (3, N_JOINTS) and a.dtype == np.float64 and state == "s"
    assert np.all(np.abs(a) <= pol.torque_limits)
    assert pol.time_s.shape == (3,) and np.all(pol.time_s == pol.dt)
    assert np.all(pol.steps_since_switch == -1)
    d = pol.diagnostics()
    assert d["fault_torque_hat"].shape == (3, N_JOINTS)
    assert d["friction_coef"].shape == (3, N_JOINTS, 2)
    assert np.isnan(d["detection_time"]).all() and list(d["isolated_joint"]) == [None] * 3
    pol.predict(obs)
    pol.reset(mask=[False, True, False])
    assert list(pol.step_count) == [2, 0, 2]
    assert np.all(pol.last_action[1] == 0.0) and np.any(pol.last_action[0] != 0.0)
    pol.reset()
    assert np.all(pol.step_count == 0)
    assert controllers.available_vector() == ("ctc", "smc", "pftc", "aftc", "smc_oracle",
                                              "pftc_oracle", "aftc_oracle")
    venv.close()


def test_bad_input_names_the_parameter() -> None:
    venv = gym.make_vec("ExoFault-v0", num_envs=2)
    pol = controllers.make_vector("pftc", venv)
    obs, _ = venv.reset(seed=0)
    with pytest.raises(ValueError, match="obs must have shape"):
        pol.predict(obs[:1])
    with pytest.raises(ValueError, match="episode_start must hold 2"):
        pol.predict(obs, episode_start=[True])
    with pytest.raises(ValueError, match="mask must hold 2"):
        pol.reset(mask=[True, False, True])
    with pytest.raises(ValueError, match="unknown policy 'ctc_oracle'; did you mean"):
        controllers.make_vector("ctc_oracle", venv)
    with pytest.raises(ValueError, match="num_envs"):
        controllers.make_vector("aftc", gym.make("ExoFault-v0"))
    sync = gym.make_vec("ExoFault-v0", num_envs=2, vectorization_mode="sync")
    with pytest.raises(ValueError, match="ExoFaultVectorEnv"):
        controllers.make_vector("aftc", sync)
    sync.close()
    with pytest.raises(ValueError, match="unknown"):
        controllers.make_vector("aftc", venv, no_such_gain=1.0)
    with pytest.raises(ValueError, match=r"thresholds must have shape \(7,\) or \(3, 7\)"):
        FaultDetectorVector(3, np.ones((2, N_JOINTS)), 0.02, 0.1, 1e-3, 10.0)
    venv.close()


def test_a_diverged_copy_restarts_alone() -> None:
    """A copy whose plant diverges ends (the env's flag), restarts on the next step and
    is reset by ``episode_start``; the other copies keep the single controllers' bits."""
    kw = {"scenario": "nominal", "duration": 2.0}
    venv = gym.make_vec("ExoFault-v0", num_envs=3, **kw)
    envs = [gym.make("ExoFault-v0", **kw).unwrapped for _ in (0, 2)]
    vec = controllers.make_vector("aftc", venv)
    singles = [controllers.make("aftc", e) for e in envs]
    obs, _ = venv.reset(seed=5)
    single_obs = [e.reset(seed=5 + i)[0] for i, e in zip((0, 2), envs, strict=True)]
    starts = ended = np.zeros(3, dtype=bool)
    for k in range(80):
        if k == 20:
            side = venv.unwrapped.core.stance[1]
            venv.unwrapped.core.plants.views[side].qvel[1] = 1e6
        action, _ = vec.predict(obs, episode_start=starts)
        for j, i in enumerate((0, 2)):
            assert _same(action[i], singles[j].predict(single_obs[j])[0]), (k, i)
        starts = ended
        obs, _, term, trunc, info = venv.step(action)
        single_obs = [e.step(action[i])[0] for i, e in zip((0, 2), envs, strict=True)]
        if k == 20:
            assert info["diverged"].tolist() == [False, True, False]
        ended = term | trunc
        if k == 22:
            assert vec.step_count[1] == 1      # reset with the env's first observation
    assert np.isfinite(vec.last_action).all()
    venv.close()
