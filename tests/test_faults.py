"""Fault engine: every fault's stated effect, schedules, noise, disturbance, uncertainty.

Each test states the equation of docs/faults.md and checks it on random signals; a
property-based test runs random valid scenarios through the engine.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exo_gym.faults import (
    PARAMS,
    FaultEngine,
    PlantPerturbation,
    Scenario,
    ScenarioError,
    Schedule,
    UncertaintySpec,
    sample_uncertainty,
)
from exo_gym.faults.uncertainty import N_VARIATES
from exo_gym.joints import JOINT_INDEX, JOINT_NAMES, N_JOINTS
from exo_gym.model.anthropometry import SEGMENTS, body_model

DT = 0.01
LIM = np.array([50.0, 150.0, 150.0, 120.0, 150.0, 150.0, 120.0])
KNEE = JOINT_INDEX["knee_r"]
OTHERS = np.array([i for i in range(N_JOINTS) if i != KNEE])


def fault(channel: str, ftype: str, params: dict[str, Any] | None = None, joint: str = "knee_r",
          onset: float = 1.0, **kw: Any) -> dict[str, Any]:
    """A fault card entry."""
    return {"channel": channel, "type": ftype, "joint": joint, "onset": onset,
            "params": params or {}, **kw}


def make_engine(*faults: dict[str, Any], seed: int = 0, **card: Any) -> FaultEngine:
    sc = Scenario.from_dict({"name": "t", "duration": 10.0, "faults": list(faults), **card})
    eng = FaultEngine(sc, DT, LIM)
    eng.reset(np.random.default_rng(seed))
    return eng


def run_actuator(eng: FaultEngine, n: int = 400, seed: int = 1
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Random commands and states; returns times, commands, q, dq, delivered (n, 7)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    cmd = rng.uniform(-100.0, 100.0, (n, N_JOINTS))
    q = rng.uniform(-0.5, 1.5, (n, N_JOINTS))
    dq = rng.uniform(-5.0, 5.0, (n, N_JOINTS))
    out = np.array([eng.actuator(t[k], cmd[k], q[k], dq[k]) for k in range(n)])
    return t, cmd, q, dq, out


def run_sensor(eng: FaultEngine, n: int = 400, seed: int = 2
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A smooth random joint trajectory; returns times, true q, measured q (n, 7)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    w = rng.uniform(1.0, 6.0, N_JOINTS)
    q = 0.5 * np.sin(np.outer(t, w) + rng.uniform(0, 6, N_JOINTS))
    y = np.array([eng.sensor(t[k], q[k]) for k in range(n)])
    return t, q, y


def clip(x: np.ndarray, joints: np.ndarray | slice = slice(None)) -> np.ndarray:
    """Saturation at the nominal limits (of the given joint columns)."""
    return np.clip(x, -LIM[joints], LIM[joints])


# ---------------------------------------------------------------- schedules
def test_schedule_profiles_and_end() -> None:
    t = np.linspace(0.0, 10.0, 1001)
    ab = Schedule(2.0, "abrupt", None, 6.0)
    inc = Schedule(2.0, "incipient", 0.5, None)
    b_ab = np.array([ab.beta(x) for x in t])
    b_in = np.array([inc.beta(x) for x in t])
    np.testing.assert_array_equal(b_ab, ((t >= 2.0) & (t < 6.0)).astype(float))
    expect = np.where(t >= 2.0, 1.0 - np.exp(-0.5 * (t - 2.0)), 0.0)
    np.testing.assert_allclose(b_in, expect, atol=1e-12)
    assert np.all(np.diff(b_in) >= 0.0) and b_in[-1] < 1.0
    # A clock built by accumulation starts the fault at the intended step.
    assert ab.active(sum([0.1] * 20)) and not ab.active(1.9999)


@pytest.mark.parametrize("kw", [dict(onset=-1.0), dict(profile="ramp"),
                                dict(profile="incipient"), dict(kappa=1.0),
                                dict(onset=3.0, end=2.0)])
def test_schedule_rejects_bad_values(kw: dict[str, Any]) -> None:
    with pytest.raises(ValueError):
        Schedule(**kw)


# ---------------------------------------------------------------- actuator faults
ACTUATOR_CASES: dict[str, tuple[dict[str, Any], Any]] = {
    "loss_of_effectiveness": ({"rho": 0.5}, lambda t, c, q, dq, c0: 0.5 * c),
    "bias": ({"bias": 20.0}, lambda t, c, q, dq, c0: c + 20.0),
    "bias_sine": ({"bias": 5.0, "amplitude": 10.0, "frequency_hz": 1.5, "phase": 0.3},
                  lambda t, c, q, dq, c0: c + 5.0 + 10.0 * np.sin(2 * np.pi * 1.5 * (t - 1.0)
                                                                  + 0.3)),
    "state_dependent": ({"coefficients": {"sin_q": 15.0, "q": 3.0, "dq": 2.0, "tau": 0.1}},
                        lambda t, c, q, dq, c0: c + 15 * np.sin(q) + 3 * q + 2 * dq + 0.1 * c),
    "stuck": ({}, lambda t, c, q, dq, c0: np.full_like(c, c0)),
    "outage": ({}, lambda t, c, q, dq, c0: 0.0 * c),
    "torque_limit": ({"fraction": 0.3}, lambda t, c, q, dq, c0: np.clip(c, -45.0, 45.0)),
}


@pytest.mark.parametrize("case", sorted(ACTUATOR_CASES))
@pytest.mark.parametrize("end", [None, 2.5])
def test_actuator_fault_exact_effect(case: str, end: float | None) -> None:
    params, effect = ACTUATOR_CASES[case]
    ftype = "bias" if case == "bias_sine" else case
    eng = make_engine(fault("actuator", ftype, params, end=end))
    t, cmd, q, dq, out = run_actuator(eng)
    before = t < 1.0 - 1e-9
    during = (t >= 1.0 - 1e-9) & (t < (end or 1e9) - 1e-9)
    after = ~before & ~during
    np.testing.assert_array_equal(out[before], clip(cmd[before]))  # identity before onset
    np.testing.assert_array_equal(out[:, OTHERS], clip(cmd[:, OTHERS], OTHERS))
    c0 = cmd[np.argmax(during), KNEE]  # command at the first faulty step
    k = KNEE
    expect = np.clip(effect(t[during], cmd[during, k], q[during, k], dq[during, k], c0),
                     -LIM[k], LIM[k])
    np.testing.assert_allclose(out[during, k], expect, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(out[after], clip(cmd[after]))  # end time honoured


def test_incipient_profile_shape_on_delivered_torque() -> None:
    eng = make_engine(fault("actuator", "loss_of_effectiveness", {"rho": 0.6},
                            profile="incipient", kappa=0.5))
    t, cmd, _, _, out = run_actuator(eng, n=900)
    on = t >= 1.0 - 1e-9
    beta = (1.0 - out[on, KNEE] / cmd[on, KNEE]) / 0.6
    np.testing.assert_allclose(beta, 1.0 - np.exp(-0.5 * (t[on] - 1.0)), atol=1e-12)


@pytest.mark.parametrize("ftype", ["stuck", "torque_limit"])
def test_incipient_blend_of_stuck_and_torque_limit(ftype: str) -> None:
    params = {"fraction": 0.2} if ftype == "torque_limit" else {}
    eng = make_engine(fault("actuator", ftype, params, profile="incipient", kappa=2.0))
    rng = np.random.default_rng(0)
    held = None
    for k in range(100, 400):
        t = k * DT
        cmd = rng.uniform(-140.0, 140.0, N_JOINTS)
        out = eng.actuator(t, cmd, np.zeros(7), np.zeros(7))
        beta = 1.0 - math.exp(-2.0 * (t - 1.0))
        if ftype == "stuck":
            held = cmd[KNEE] if held is None else held  # the command at the onset step
            expect = cmd[KNEE] + beta * (held - cmd[KNEE])
        else:
            lim = LIM[KNEE] * (1.0 - beta * 0.8)
            expect = float(np.clip(cmd[KNEE], -lim, lim))
            assert math.isclose(eng.info()["torque_limit"][KNEE], lim, rel_tol=1e-12)
        assert math.isclose(out[KNEE], expect, rel_tol=1e-12, abs_tol=1e-12)
        assert eng.info()["active"][KNEE]


def test_intermittent_duty_cycle() -> None:
    eng = make_engine(fault("actuator", "intermittent", {"period_s": 0.5, "duty": 0.3}))
    t, cmd, _, _, out = run_actuator(eng, n=600)
    lossy = out[:, KNEE] == 0.0
    eng.reset(np.random.default_rng(0))
    flags = []
    for x in t:
        eng.actuator(x, cmd[0], np.zeros(7), np.zeros(7))
        flags.append(eng.info()["active"][KNEE])
    np.testing.assert_array_equal(flags, lossy)  # present only in its lossy windows
    phase = np.round((t - 1.0) / DT).astype(int) % 50
    expect = (t >= 1.0 - 1e-9) & (phase < 15)  # 30 % of each 50-step period, from its start
    np.testing.assert_array_equal(lossy, expect)
    np.testing.assert_array_equal(out[~lossy], clip(cmd[~lossy]))


def test_faults_compose_in_card_order() -> None:
    eng = make_engine(fault("actuator", "loss_of_effectiveness", {"rho": 0.5}),
                      fault("actuator", "bias", {"bias": 10.0}))
    t, cmd, _, _, out = run_actuator(eng)
    on = t >= 1.0
    np.testing.assert_allclose(out[on, KNEE], clip(0.5 * cmd[on] + 10.0)[:, KNEE])


def test_saturation_and_torque_added() -> None:
    eng = make_engine(fault("actuator", "bias", {"bias": 100.0}))
    tau = np.full(N_JOINTS, 100.0)
    out = eng.actuator(2.0, tau, np.zeros(7), np.zeros(7))
    np.testing.assert_array_equal(out, np.minimum(tau + 100.0 * (np.arange(7) == KNEE), LIM))
    info = eng.info()
    np.testing.assert_array_equal(info["torque_added"], out - tau)
    assert info["active"][KNEE] and info["active"].sum() == 1
    assert info["type"][KNEE] == "bias" and info["type"][0] == ""


# ---------------------------------------------------------------- sensor faults
def _sensor_expect(case: str, t: np.ndarray, q: np.ndarray, q0: float) -> np.ndarray:
    r = 2 * np.pi / 64
    return {"bias": q + 0.05, "drift": q + 0.02 * (t - 1.0), "freeze": np.full_like(q, q0),
            "quantization": np.rint(q / r) * r}[case]


SENSOR_PARAMS: dict[str, dict[str, Any]] = {
    "bias": {"bias": 0.05}, "drift": {"rate": 0.02}, "freeze": {},
    "quantization": {"counts_per_rev": 64}}


@pytest.mark.parametrize("case", sorted(SENSOR_PARAMS))
@pytest.mark.parametrize("end", [None, 2.5])
def test_sensor_fault_exact_effect(case: str, end: float | None) -> None:
    eng = make_engine(fault("sensor", case, SENSOR_PARAMS[case], end=end))
    t, q, y = run_sensor(eng)
    before = t < 1.0 - 1e-9
    during = (t >= 1.0 - 1e-9) & (t < (end or 1e9) - 1e-9)
    after = ~before & ~during
    np.testing.assert_array_equal(y[before], q[before])
    np.testing.assert_array_equal(y[after], q[after])
    np.testing.assert_array_equal(y[:, OTHERS], q[:, OTHERS])  # other joints untouched
    q0 = q[np.argmax(during), KNEE]
    np.testing.assert_allclose(y[during, KNEE], _sensor_expect(case, t[during], q[during, KNEE],
                                                               q0), atol=1e-12)


def test_sensor_delay_returns_old_samples() -> None:
    eng = make_engine(fault("sensor", "delay", {"samples": 4}))
    t, q, y = run_sensor(eng)
    on = np.flatnonzero(t >= 1.0 - 1e-9)
    np.testing.assert_array_equal(y[on, KNEE], q[on - 4, KNEE])
    np.testing.assert_array_equal(y[t < 1.0 - 1e-9], q[t < 1.0 - 1e-9])


def test_sensor_dropout_repeats_previous_with_probability() -> None:
    eng = make_engine(fault("sensor", "dropout", {"probability": 0.3}, onset=0.0))
    _, q, y = run_sensor(eng, n=4000)
    held = y[1:, KNEE] == y[:-1, KNEE]
    fresh = y[1:, KNEE] == q[1:, KNEE]
    assert np.all(held | fresh)  # each sample is either new or the previous one
    assert abs(held.mean() - 0.3) < 4 * math.sqrt(0.3 * 0.7 / len(held))


def test_sensor_noise_statistics() -> None:
    eng = make_engine(fault("sensor", "noise", {"std": 0.01}, onset=0.0))
    _, q, y = run_sensor(eng, n=5000)
    e = y[:, KNEE] - q[:, KNEE]
    assert abs(e.mean()) < 4 * 0.01 / math.sqrt(len(e))
    assert abs(e.std() / 0.01 - 1.0) < 0.05


def test_sensor_faults_do_not_touch_physics_and_info_reports_error() -> None:
    eng = make_engine(fault("sensor", "bias", {"bias": 0.1}, onset=0.0))
    _, cmd, _, _, out = run_actuator(eng, n=50)
    np.testing.assert_array_equal(out, clip(cmd))
    qt = np.linspace(-0.3, 0.3, 7)
    y = eng.sensor(1.0, qt)
    info = eng.info()
    np.testing.assert_allclose(info["sensor_error"], y - qt)
    np.testing.assert_array_equal(info["torque_added"], out[-1] - cmd[-1])
    assert info["type"][KNEE] == "sensor_bias" and info["active_sensor"][KNEE]
    assert not info["active_actuator"].any() and y.shape == (N_JOINTS,)


# ---------------------------------------------------------------- process channel
def test_torque_noise_bounded_uniform_and_proportional() -> None:
    eng = make_engine(noise={"torque": 0.2})
    cmd = np.array([0.0, 10.0, -20.0, 40.0, 80.0, -100.0, 50.0])
    n = np.array([eng.actuator(k * DT, cmd, np.zeros(7), np.zeros(7)) for k in range(6000)]) - cmd
    assert np.all(np.abs(n) <= 0.2 * np.abs(cmd) + 1e-12)
    np.testing.assert_array_equal(n[:, 0], 0.0)
    u = n[:, 1:] / (0.2 * np.abs(cmd[1:]))  # should be U(-1, 1)
    np.testing.assert_allclose(u.std(axis=0), 1 / math.sqrt(3), rtol=0.05)
    assert np.all(np.abs(u.mean(axis=0)) < 0.05)


def test_streams_reproducible_and_independent_of_other_faults() -> None:
    cmd = np.full(7, 50.0)

    def noise_seq(*faults: dict[str, Any], seed: int = 3) -> np.ndarray:
        eng = make_engine(*faults, seed=seed, noise={"torque": 0.2, "encoder_std": 0.01})
        return np.array([eng.actuator(k * DT, cmd, np.zeros(7), np.zeros(7))
                         for k in range(300)])

    base = noise_seq()
    np.testing.assert_array_equal(base, noise_seq())
    np.testing.assert_array_equal(base, noise_seq(fault("sensor", "dropout",
                                                        {"probability": 0.5}, onset=0.0),
                                                  fault("sensor", "noise", {"std": 0.1},
                                                        joint="hip_l", onset=0.0)))
    assert not np.array_equal(base, noise_seq(seed=4))


def test_sinusoidal_disturbance_and_window() -> None:
    eng = make_engine(disturbance={"type": "sinusoidal", "joints": ["hip_r", "hip_l"],
                                   "amplitude": 10.0, "frequency_hz": 2.0, "onset": 1.0,
                                   "end": 3.0})
    for t in (0.5, 1.25, 2.9, 3.0, 5.0):
        d = eng.disturbance(t)
        val = 10.0 * math.sin(2 * math.pi * 2.0 * (t - 1.0)) if 1.0 <= t < 3.0 else 0.0
        expect = np.zeros(7)
        expect[[JOINT_INDEX["hip_r"], JOINT_INDEX["hip_l"]]] = val
        np.testing.assert_allclose(d, expect, atol=1e-12)


def test_band_limited_disturbance_rms_and_seed() -> None:
    card = {"disturbance": {"type": "band_limited", "joint": "waist", "amplitude": 8.0,
                            "band_hz": [0.5, 4.0], "components": 64}}
    t = np.arange(0.0, 200.0, 0.01)
    rms = []
    for seed in range(4):
        eng = make_engine(seed=seed, **card)
        d = np.array([eng.disturbance(x) for x in t])
        assert np.all(d[:, 1:] == 0.0)
        rms.append(np.sqrt(np.mean(d[:, 0] ** 2)))
    assert abs(np.mean(rms) / 8.0 - 1.0) < 0.1


def test_nominal_fast_path_is_identity_clip() -> None:
    eng = make_engine()
    _, cmd, _, _, out = run_actuator(eng, n=50)
    np.testing.assert_array_equal(out, clip(cmd))
    _, q, y = run_sensor(eng, n=20)
    np.testing.assert_array_equal(y, q)
    assert eng.fault_onsets == [] and not eng.info()["active"].any()


def test_fault_onsets_sorted() -> None:
    eng = make_engine(fault("actuator", "bias", {"bias": 5.0}, joint="hip_l", onset=5.0),
                      fault("sensor", "bias", {"bias": 0.1}, onset=3.0))
    assert eng.fault_onsets == [("knee_r", 3.0, "sensor", "bias"),
                                ("hip_l", 5.0, "actuator", "bias")]


def test_engine_rejects_bad_arguments() -> None:
    sc = Scenario.from_dict({"name": "t"})
    with pytest.raises(ValueError, match="dt"):
        FaultEngine(sc, 0.0, LIM)
    with pytest.raises(ValueError, match="torque_limits"):
        FaultEngine(sc, DT, LIM[:3])


# ---------------------------------------------------------------- uncertainty
def test_uncertainty_ranges_identity_and_reproducibility() -> None:
    spec = UncertaintySpec(0.2, 0.1, 0.05, 0.2)
    p = sample_uncertainty(spec, np.random.default_rng(5))
    assert p == sample_uncertainty(spec, np.random.default_rng(5))
    for name, f in (("mass", 0.2), ("inertia", 0.1), ("com", 0.05)):
        vals = np.array(list(getattr(p, name).values()))
        assert set(getattr(p, name)) == set(SEGMENTS) and np.all(np.abs(vals - 1) <= f)
    assert len(p.friction) == N_JOINTS and np.all(np.abs(p.friction_array - 1) <= 0.2)
    r0, r1 = np.random.default_rng(5), np.random.default_rng(5)
    ident = sample_uncertainty(UncertaintySpec(), r0)
    sample_uncertainty(spec, r1)
    assert ident == PlantPerturbation.identity() and ident.is_identity
    assert r0.random() == r1.random()  # same number of variates drawn either way
    assert N_VARIATES == 3 * len(SEGMENTS) + N_JOINTS


def test_uncertainty_changes_plant_not_nominal() -> None:
    nominal = body_model()
    p = sample_uncertainty(UncertaintySpec(0.2, 0.2, 0.2, 0.2), np.random.default_rng(1))
    plant = p.apply(nominal)
    assert nominal == body_model()  # the nominal model is untouched
    for s in SEGMENTS:
        a, b = nominal.segments[s], plant.segments[s]
        assert math.isclose(b.mass_kg, a.mass_kg * p.mass[s])
        assert math.isclose(b.inertia_kgm2, a.inertia_kgm2 * p.inertia[s])
        assert math.isclose(b.com_from_proximal_m, a.com_from_proximal_m * p.com[s])
    assert PlantPerturbation.identity().apply(nominal) == nominal
    with pytest.raises(ValueError, match=r"uncertainty\.mass"):
        sample_uncertainty(UncertaintySpec(mass=0.8), np.random.default_rng(0))


# ---------------------------------------------------------------- property-based
def _param_strategy(cls: type) -> st.SearchStrategy[dict[str, Any]]:
    """Random valid parameter dicts for a parameter dataclass, from its schemas."""
    parts: dict[str, st.SearchStrategy[Any]] = {}
    for f in dataclasses.fields(cls):
        if "nested" in f.metadata:
            parts[f.name] = _param_strategy(f.metadata["nested"])
            continue
        s = f.metadata["schema"]
        lo, hi = s.lo, min(s.hi, 1e6)
        if s.integer:
            parts[f.name] = st.integers(int(lo), int(min(hi, 10_000)))
        else:
            parts[f.name] = st.floats(lo, hi, exclude_min=s.lo_open, allow_nan=False)
    return st.fixed_dictionaries(parts)


@st.composite
def fault_cards(draw: st.DrawFn) -> dict[str, Any]:
    channel, ftype = draw(st.sampled_from(sorted(PARAMS)))
    params = draw(_param_strategy(PARAMS[(channel, ftype)]))
    joints = draw(st.lists(st.sampled_from(JOINT_NAMES), min_size=1, max_size=3, unique=True))
    onset = draw(st.floats(0.0, 2.0))
    card: dict[str, Any] = {"channel": channel, "type": ftype, "joints": joints, "onset": onset,
                            "params": params}
    try:  # the few cross-field rules (e.g. a bias needs bias or amplitude) may reject a draw
        Scenario.from_dict({"name": "probe", "faults": [card]})
    except ScenarioError:
        card["params"] = ({"coefficients": {"dq": 1.0}} if ftype == "state_dependent"
                          else {"bias": 1.0})
    if draw(st.booleans()):
        card.update(profile="incipient", kappa=draw(st.floats(0.01, 100.0)))
    if draw(st.booleans()):
        card["end"] = onset + draw(st.floats(0.05, 2.0))
    return card


scenario_cards = st.fixed_dictionaries({
    "name": st.just("random"),
    "duration": st.just(3.0),
    "faults": st.lists(fault_cards(), max_size=5),
    "noise": st.fixed_dictionaries({"torque": st.floats(0.0, 1.0),
                                    "encoder_std": st.floats(0.0, 0.1)}),
})


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(card=scenario_cards, seed=st.integers(0, 2**32 - 1))
def test_random_scenarios_run_without_nan(card: dict[str, Any], seed: int) -> None:
    sc = Scenario.from_dict(card)
    assert Scenario.from_dict(sc.to_dict()) == sc
    eng = FaultEngine(sc, DT, LIM)
    eng.reset(np.random.default_rng(seed))
    rng = np.random.default_rng(seed)
    for k in range(int(3.0 / DT)):
        tau = rng.uniform(-200.0, 200.0, 7)
        out = eng.actuator(k * DT, tau, rng.uniform(-1, 2, 7), rng.uniform(-10, 10, 7))
        y = eng.sensor(k * DT, rng.uniform(-1, 2, 7))
        eng.disturbance(k * DT)
        assert np.all(np.isfinite(out)) and np.all(np.abs(out) <= LIM)
        assert np.all(np.isfinite(y))
    info = eng.info()
    assert len(info["type"]) == N_JOINTS and np.all(np.isfinite(info["torque_added"]))
