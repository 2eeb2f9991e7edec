"""Tests of exo_gym.controllers: interface, parameters, and the properties the theory predicts.

Most tests run on a small fake env defined here: 7 joints, a configuration-dependent
SPD inertia M(q) with coupling, h = G(q), integrated with sub-steps; optional model
mismatch, additive fault and torque noise. Tests on the full ``ExoFault-v0`` env are
at the end (marked slow where they take long).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml

import exo_gym.controllers as C
from exo_gym.controllers.fdi import calibrate_thresholds, store_thresholds
from exo_gym.controllers.params import SearchDim
from exo_gym.joints import JOINT_INDEX, JOINT_NAMES, N_JOINTS

STRUCT = {"q": slice(0, 7), "dq": slice(7, 14), "q_ref": slice(14, 21),
          "dq_ref": slice(21, 28), "ddq_ref": slice(28, 35), "phase": slice(35, 37),
          "stance": slice(37, 38)}
NAMES = ("ctc", "smc", "smc_oracle", "pftc", "pftc_oracle", "aftc", "aftc_oracle")
Fault = Callable[[float, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


class FakeNominal:
    """M(q) = B + diag(c cos^2 q) (SPD, coupled), h = G(q) = g sin q; counts calls."""

    joint_names = JOINT_NAMES

    def __init__(self, scale: float = 1.0, limits: float = 150.0) -> None:
        a = np.random.default_rng(7).normal(0.0, 0.15, (N_JOINTS, N_JOINTS))
        self.b = (np.diag([3.0, 1.5, 0.6, 0.3, 1.5, 0.6, 0.3]) + 0.2 * a @ a.T) * scale
        self.g = np.array([40.0, 30.0, 15.0, 5.0, 30.0, 15.0, 5.0]) * scale
        self.c = np.array([0.5, 0.4, 0.2, 0.05, 0.4, 0.2, 0.05]) * scale
        self.torque_limits = np.full(N_JOINTS, float(limits))
        self.calls = 0

    def dynamics(self, q: np.ndarray, dq: np.ndarray, stance: str) -> tuple[np.ndarray, np.ndarray]:
        self.calls += 1
        return self.b + np.diag(self.c * np.cos(q) ** 2), self.g * np.sin(q)


class FakeEnv:
    """Sinusoidal references; the plant may differ from the nominal model by ``plant_scale``."""

    def __init__(self, duration: float = 2.0, plant_scale: float = 1.0, fault: Fault | None = None,
                 q0_offset: float = 0.05, torque_noise: float = 0.0, limits: float = 150.0,
                 dt: float = 1e-3, fault_type: str = "", hide_fault: bool = False,
                 saturate: bool = False) -> None:
        self.dt, self.duration = dt, duration
        self.nominal = FakeNominal(limits=limits)
        self.plant = FakeNominal(scale=plant_scale, limits=limits)
        self.observation_structure = STRUCT
        self.fault, self.q0_offset, self.torque_noise = fault, q0_offset, torque_noise
        self.fault_type = fault_type  # info["fault"]["type"] of a joint the fault acts on
        self.hide_fault = hide_fault  # info reports no fault (a disturbance no oracle sees)
        self.saturate = saturate  # clip the delivered torque (faults, noise) to the limits
        self.unwrapped = self

    def ref(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = 2 * np.pi * np.array([1.0, 0.8, 1.2, 1.5, 0.8, 1.2, 1.5])
        ph = np.arange(N_JOINTS) * 0.7
        arg = w * t + ph
        return 0.3 * np.sin(arg), 0.3 * w * np.cos(arg), -0.3 * w * w * np.sin(arg)

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, dict]:
        self.rng = np.random.default_rng(seed)
        self.k = 0
        self.n_clipped = 0  # steps on which the delivered torque saturated
        q, dq, _ = self.ref(0.0)
        self.q, self.dq = q + self.q0_offset, dq.copy()
        self.q_prev = self.q - self.dq * self.dt
        return self._obs(), {}

    def _obs(self) -> np.ndarray:
        o = np.zeros(38)
        q_ref, dq_ref, ddq_ref = self.ref(self.k * self.dt)
        o[STRUCT["q"]], o[STRUCT["dq"]] = self.q, (self.q - self.q_prev) / self.dt
        o[STRUCT["q_ref"]], o[STRUCT["dq_ref"]], o[STRUCT["ddq_ref"]] = q_ref, dq_ref, ddq_ref
        o[37] = 1.0
        return o

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        t = self.k * self.dt
        tau = np.clip(action, -self.nominal.torque_limits, self.nominal.torque_limits)
        added = np.zeros(N_JOINTS) if self.fault is None else self.fault(t, self.q, self.dq, tau)
        # Present: the fault acts on a unit torque (a loss of effectiveness on a zero command
        # adds nothing but is there).
        active = (np.zeros(N_JOINTS, dtype=bool) if self.fault is None
                  else np.abs(self.fault(t, self.q, self.dq, np.ones(N_JOINTS))) > 0.0)
        noise = self.torque_noise * np.abs(tau) * self.rng.standard_normal(N_JOINTS)
        delivered = tau + added + noise
        if self.saturate:
            lim = self.nominal.torque_limits
            self.n_clipped += int(np.any(np.abs(delivered) > lim))
            delivered = np.clip(delivered, -lim, lim)
            added = delivered - tau - noise  # the fault's part now includes the saturation
        self.q_prev = self.q.copy()
        h = self.dt / 4
        for _ in range(4):
            m, g = self.plant.dynamics(self.q, self.dq, "right")
            self.dq = self.dq + h * np.linalg.solve(m, delivered - g)
            self.q = self.q + h * self.dq
        self.k += 1
        if self.hide_fault:
            active, added = np.zeros(N_JOINTS, dtype=bool), np.zeros(N_JOINTS)
        info = {"fault": {"torque_added": added + noise, "torque_noise": noise, "active": active,
                          "active_actuator": active,
                          "type": [self.fault_type if a else "" for a in active]},
                "torque_delivered": delivered}
        return self._obs(), 0.0, False, self.k * self.dt >= self.duration - 1e-12, info

    def close(self) -> None:
        pass


def rollout(env: FakeEnv, pol: C.Controller, seed: int = 0) -> dict[str, np.ndarray | list]:
    """Run one episode: true errors (rad), actions (N m), diagnostics per step."""
    obs, _ = env.reset(seed)
    pol.reset(seed)
    errs, taus, diags = [], [], []
    done = False
    while not done:
        action, _ = pol.predict(obs)
        errs.append(env.q - obs[STRUCT["q_ref"]])
        obs, _, term, trunc, info = env.step(action)
        pol.observe_info(info)
        taus.append(action)
        diags.append(pol.diagnostics())
        done = term or trunc
    t = np.arange(len(errs)) * env.dt
    return {"t": t, "e": np.array(errs), "tau": np.array(taus), "diag": diags}


def bias_fault(joint: str, bias: float, onset: float) -> Fault:
    i = JOINT_INDEX[joint]

    def fault(t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        out = np.zeros(N_JOINTS)
        out[i] = bias if t >= onset else 0.0
        return out
    return fault


def total_variation(tau: np.ndarray, dt: float) -> float:
    """Chattering measure: sum |u_(k+1) - u_k| per second, summed over joints (N m/s)."""
    return float(np.abs(np.diff(tau, axis=0)).sum() / (len(tau) * dt))


# ============================================================== interface and parameters
@pytest.mark.parametrize("name", NAMES)
def test_make_predict_shape_and_sb3_signature(name: str) -> None:
    env = FakeEnv()
    pol = C.make(name, env)
    obs, _ = env.reset(0)
    action, state = pol.predict(obs, state="keep", episode_start=np.array([True]))
    assert action.dtype == np.float64 and action.shape == (N_JOINTS,)
    assert state == "keep"
    assert np.all(np.abs(action) <= env.nominal.torque_limits)
    batched, _ = pol.predict(obs[None, :])
    assert batched.shape == (1, N_JOINTS)
    assert pol.uses_ground_truth == name.endswith("_oracle")


def test_unknown_names_and_parameters_are_rejected() -> None:
    env = FakeEnv()
    with pytest.raises(ValueError, match="unknown policy 'lqr'"):
        C.make("lqr", env)
    with pytest.raises(ValueError, match=r"unknown .*parameter"):
        C.make("pftc", env, xi4=1.0)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"p": 4, "q": 3}, "odd"),
    ({"p": 7, "q": 3}, r"1 < p/q < 2"),
    ({"p": 3, "q": 3}, r"1 < p/q < 2"),
    ({"lam": 1.5}, "lam must exceed p/q"),
    ({"k1": -1.0}, "k1 must be > 0"),
    ({"xi3": [1.0] * 6}, "7 values"),
    ({"eps": 0.0}, "eps must be > 0"),
    ({"accel_source": "sensor"}, "accel_source"),
])
def test_structural_constraints_name_the_parameter(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):  # code defaults: independent of tuned files
        C.make("pftc", FakeEnv(), params_path=False, **kwargs)


def test_per_joint_values_and_scalars_broadcast() -> None:
    gains = [10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 16.0]
    pol = C.make("smc", FakeEnv(), k=gains, lam=7.0)
    np.testing.assert_array_equal(pol.k, gains)
    np.testing.assert_array_equal(pol.lam, np.full(N_JOINTS, 7.0))


def test_parameter_file_is_loaded_and_kwargs_override(tmp_path: Path) -> None:
    path = tmp_path / "pftc.yaml"
    path.write_text(yaml.safe_dump({"params": {"xi1": 7.0, "xi2": 9.0},
                                    "source": "test provenance"}))
    pol = C.make("pftc", FakeEnv(), params_path=path, xi2=3.0)
    assert pol.params.xi1 == (7.0,) * N_JOINTS      # from the file
    assert pol.params.xi2 == (3.0,) * N_JOINTS      # kwarg wins
    path.write_text(yaml.safe_dump({"params": {"xi9": 1.0}}))
    with pytest.raises(ValueError, match="xi9"):
        C.make("pftc", FakeEnv(), params_path=path)


@pytest.mark.parametrize("name", NAMES)
def test_every_parameter_is_documented_with_a_unit(name: str) -> None:
    from dataclasses import fields
    cls = C.controller_class(name).Params
    for f in fields(cls):
        assert f.metadata["unit"] and f.metadata["doc"], f.name
        assert f.name in (cls.__doc__ or "")


@pytest.mark.parametrize("name", NAMES)
def test_any_point_of_the_search_space_is_a_valid_parameter_set(name: str) -> None:
    rng = np.random.default_rng(0)
    space = C.controller_class(name).search_space()
    assert space
    for _ in range(30):
        point: dict = {}
        for key, dim in space.items():
            assert isinstance(dim, SearchDim)
            if dim.choices is not None:
                value = dim.choices[rng.integers(len(dim.choices))]
            else:
                assert dim.low < dim.high
                lo, hi = (np.log(dim.low), np.log(dim.high)) if dim.log else (dim.low, dim.high)
                value = rng.uniform(lo, hi, N_JOINTS if dim.per_joint else None)
                value = np.exp(value) if dim.log else value
            if isinstance(key, tuple):
                point.update(dict(zip(key, value, strict=True)))
            else:
                point[key] = value
        C.make(name, FakeEnv(), params_path=False, **point)


@pytest.mark.parametrize("name", NAMES)
def test_reset_clears_state_and_runs_repeat_bit_for_bit(name: str) -> None:
    env = FakeEnv(duration=0.3, plant_scale=1.2, torque_noise=0.05)
    pol = C.make(name, env)
    a = rollout(env, pol, seed=3)["tau"]
    b = rollout(env, pol, seed=3)["tau"]
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("name", NAMES)
def test_one_model_evaluation_per_step(name: str) -> None:
    env = FakeEnv(duration=0.05)
    pol = C.make(name, env)
    env.nominal.calls = 0
    r = rollout(env, pol)
    assert env.nominal.calls == len(r["tau"])


def test_observe_info_is_ignored_by_non_oracles() -> None:
    env = FakeEnv()
    obs, _ = env.reset(0)
    info = {"fault": {"torque_added": np.full(N_JOINTS, 50.0)}}
    for name in ("ctc", "smc", "pftc", "aftc"):
        p1, p2 = C.make(name, env), C.make(name, env)
        p2.observe_info(info)
        np.testing.assert_array_equal(p1.predict(obs)[0], p2.predict(obs)[0])


# ============================================================== numerical safety
@pytest.mark.parametrize("name", NAMES)
def test_finite_at_rest_and_at_zero_error(name: str) -> None:
    env = FakeEnv()
    pol = C.make(name, env)
    obs = np.zeros(38)
    obs[37] = 1.0                       # at rest, on the reference, e = e' = 0
    for _ in range(50):
        action, _ = pol.predict(obs)
        assert np.isfinite(action).all()
        for v in pol.diagnostics().values():
            if isinstance(v, np.ndarray):
                assert np.isfinite(v).all()


def test_pftc_torque_continuous_through_zero_velocity_error() -> None:
    # The floor on |e'| in Xi makes the law finite and continuous at e' = 0.
    env = FakeEnv()
    obs, _ = env.reset(0)
    torques = []
    for de in (0.0, 1e-12, -1e-12):
        pol = C.make("pftc", env)
        o = obs.copy()
        o[STRUCT["q"]] = o[STRUCT["q_ref"]] + 0.01
        o[STRUCT["dq"]] = o[STRUCT["dq_ref"]] + de
        torques.append(pol.predict(o)[0])
    np.testing.assert_allclose(torques[1], torques[0], atol=1e-6)
    np.testing.assert_allclose(torques[2], torques[0], atol=1e-6)


@pytest.mark.parametrize("name", ["pftc", "aftc"])
def test_adaptive_gain_never_decreases_under_the_paper_law(name: str) -> None:
    env = FakeEnv(duration=1.0, plant_scale=1.2, torque_noise=0.1)
    r = rollout(env, C.make(name, env, params_path=False))
    a_hat = np.array([d["A_hat"] for d in r["diag"]])
    assert np.all(np.diff(a_hat, axis=0) >= 0.0)
    assert a_hat[-1].sum() > 0.0


def test_sigma_modification_and_dead_zone_bound_the_adaptive_gain() -> None:
    env = FakeEnv(duration=1.0, plant_scale=1.2, torque_noise=0.1)
    paper = rollout(env, C.make("pftc", env, params_path=False))["diag"][-1]["A_hat"]
    leaky = rollout(env, C.make("pftc", env, sigma=5.0, params_path=False)
                    )["diag"][-1]["A_hat"]
    dead = rollout(env, C.make("pftc", env, dead_zone=1e3, params_path=False)
                   )["diag"][-1]["A_hat"]
    assert np.all(leaky < paper)
    np.testing.assert_array_equal(dead, np.zeros(N_JOINTS))   # |v3| never reaches 1e3


def test_anti_windup_freezes_integrators_when_saturated() -> None:
    env = FakeEnv(duration=0.5, limits=5.0)      # far too weak to hold the gravity torque
    free = C.make("pftc", env, anti_windup=False, params_path=False)
    held = C.make("pftc", env, params_path=False)
    rollout(env, free)
    rollout(env, held)
    assert np.abs(held.s1).max() < np.abs(free.s1).max()
    assert np.abs(held.u_as).max() <= np.abs(free.u_as).max()


# ============================================================== closed-loop properties
def test_ctc_error_follows_the_designed_linear_dynamics() -> None:
    # Exact model: e'' + 2 zeta wn e' + wn^2 e = 0; from e(0) = e0, e'(0) = 0 and zeta = 1,
    # e(t) = e0 (1 + wn t) exp(-wn t).
    wn, e0 = 20.0, 0.05
    env = FakeEnv(duration=0.3, q0_offset=e0)
    r = rollout(env, C.make("ctc", env, omega_n=wn, zeta=1.0))
    theory = e0 * (1 + wn * r["t"]) * np.exp(-wn * r["t"])
    assert np.abs(r["e"] - theory[:, None]).max() < 0.05 * e0


@pytest.mark.parametrize("name", ["ctc", "smc", "pftc", "aftc"])
def test_tracking_error_converges_from_an_initial_offset(name: str) -> None:
    env = FakeEnv(duration=1.5, plant_scale=1.1)
    r = rollout(env, C.make(name, env, params_path=False))
    late = r["t"] > 1.0
    assert np.abs(r["e"][late]).max() < 0.05 * 0.05 * 2   # within 10 % of the 50 mrad offset


def test_pftc_lyapunov_function_decreases() -> None:
    # V = (v1^2 + v2^2 + v3^2)/2 on the exact-model fake plant. Continuous time:
    # V' <= -sum xi_i v_i^2. Sampled, V decreases to an ultimate bound set by the
    # discretisation (mostly the half-sample lag of the finite-difference velocity in
    # psi): sampled every 10 ms it never increases while above 10x that bound, and it
    # falls by more than three decades.
    env = FakeEnv(duration=1.0, q0_offset=0.05)
    # The plant is the nominal model; code defaults, independent of the tuned files.
    pol = C.make("pftc", env, params_path=False, accel_source="model")
    obs, _ = env.reset(0)
    pol.reset()
    values = []
    for k in range(1000):
        action, _ = pol.predict(obs)
        obs, *_ = env.step(action)
        if k % 10 == 9:
            values.append(pol.lyapunov())
    values = np.array(values)
    floor = values[len(values) // 2:].max()
    above = values[:-1] > 10.0 * floor
    assert above.sum() >= 3
    assert np.all(np.diff(values)[above] < 0.0)
    assert floor < 1e-3 * values[0]


def test_smc_chatters_more_than_the_terminal_sliding_controllers() -> None:
    env = FakeEnv(duration=1.0, plant_scale=1.2)
    tv = {n: total_variation(rollout(env, C.make(n, env))["tau"], env.dt)
          for n in ("smc", "pftc", "aftc")}
    assert tv["smc"] > 3.0 * tv["pftc"] and tv["smc"] > 3.0 * tv["aftc"], tv


@pytest.mark.parametrize(("oracle_name", "law"), [("smc_oracle", "smc"), ("pftc_oracle", "pftc")])
def test_oracle_cancels_a_constant_bias_exactly_after_one_step(oracle_name: str, law: str) -> None:
    # tau_oracle = tau_law - bias (one step late): the plant sees the bias unopposed for
    # the first period after onset, then exactly the law's torque. So the oracle under a
    # constant bias follows the law hit by a one-period pulse of that bias, to round-off.
    bias, onset, dt = 30.0, 0.1, 1e-3
    knee = JOINT_INDEX["knee_r"]

    def pulse(t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        out = np.zeros(N_JOINTS)
        out[knee] = bias if onset - dt / 2 <= t < onset + dt / 2 else 0.0
        return out

    faulty = FakeEnv(duration=0.5, fault=bias_fault("knee_r", bias, onset - dt / 2))
    oracle = rollout(faulty, C.make(oracle_name, faulty, params_path=False))
    pulsed = rollout(FakeEnv(duration=0.5, fault=pulse), C.make(law, faulty, params_path=False))
    law_faulty = rollout(faulty, C.make(law, faulty, params_path=False))
    np.testing.assert_allclose(oracle["e"], pulsed["e"], rtol=0.0, atol=1e-10)
    assert np.abs(law_faulty["e"] - pulsed["e"]).max() > 1e-4  # the bias does act on the law
    np.testing.assert_allclose(oracle["diag"][-1]["fault_cancelled"][knee], bias)
    # The oracle is its law plus the cancellation: the law's parameters, from its file.
    assert C.param_file_name(oracle_name) == law
    law_params = C.make(law, faulty, params_path=False).params
    oracle_params = C.make(oracle_name, faulty, params_path=False).params
    for f in dataclasses.fields(law_params):
        assert getattr(oracle_params, f.name) == getattr(law_params, f.name), f.name


def loe_fault(joint: str, gain: float, onset: float, end: float = np.inf) -> Fault:
    """Loss of effectiveness: the joint delivers ``gain`` times the applied torque."""
    i = JOINT_INDEX[joint]

    def fault(t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        out = np.zeros(N_JOINTS)
        out[i] = (gain - 1.0) * tau[i] if onset <= t < end else 0.0
        return out
    return fault


@pytest.mark.parametrize("oracle_name", ["smc_oracle", "pftc_oracle", "aftc_oracle"])
def test_effectiveness_oracle_inverts_a_loss_of_effectiveness_exactly(oracle_name: str) -> None:
    # The gain of period k is known from period k's info, so from the next period on the
    # joint delivers exactly the law's torque (and the AFTC oracle's observer sees exactly
    # that torque): the oracle under a lasting loss follows, to round-off, the same oracle
    # hit by a loss of one period that it is not told about. The torque form does not.
    gain, onset, dt = 0.6, 0.1, 1e-3
    lasting = FakeEnv(duration=0.5, q0_offset=0.0, fault=loe_fault("knee_r", gain, onset - dt / 2),
                      fault_type="loss_of_effectiveness")
    one_period = FakeEnv(duration=0.5, q0_offset=0.0, hide_fault=True,
                         fault=loe_fault("knee_r", gain, onset - dt / 2, onset + dt / 2))
    model = rollout(lasting, C.make(oracle_name, lasting, oracle_model="effectiveness",
                                    params_path=False))
    assert np.abs(model["tau"]).max() < 149.0  # no saturation: the inversion is exact
    reference = rollout(one_period, C.make(oracle_name, one_period,
                                           oracle_model="effectiveness", params_path=False))
    np.testing.assert_allclose(model["e"], reference["e"], rtol=0.0, atol=1e-9)
    torque_form = rollout(lasting, C.make(oracle_name, lasting, params_path=False))
    assert np.abs(torque_form["e"] - reference["e"]).max() > 1e3 * np.abs(
        model["e"] - reference["e"]).max()
    # Other fault types are cancelled as torques: with a bias both forms are the same.
    biased = FakeEnv(duration=0.3, fault=bias_fault("knee_r", 20.0, 0.1), fault_type="bias")
    np.testing.assert_array_equal(
        rollout(biased, C.make(oracle_name, biased, oracle_model="effectiveness",
                               params_path=False))["tau"],
        rollout(biased, C.make(oracle_name, biased, params_path=False))["tau"])


@pytest.mark.parametrize(("oracle_name", "params"), [
    ("smc_oracle", {}), ("pftc_oracle", {}), ("pftc_oracle", {"accel_source": "model"}),
    ("aftc_oracle", {}), ("aftc_oracle", {"oracle_model": "effectiveness"})])
def test_before_any_fault_an_oracle_is_its_law_under_torque_noise(oracle_name: str,
                                                                  params: dict) -> None:
    # The noise part of torque_added is neither cancelled nor given to the law's model
    # (cancel_noise off), so until the onset the oracle's torques are the law's, bit for bit.
    # The AFTC's law is the one without its cancellation (the oracle's replaces it).
    onset = 0.3
    env = FakeEnv(duration=onset, torque_noise=0.2, limits=25.0, saturate=True)
    oracle = rollout(env, C.make(oracle_name, env, **params, params_path=False))
    assert env.n_clipped > 0  # the noisy torque did saturate
    env.duration = 0.5
    env.fault = bias_fault("knee_r", 20.0, onset)
    oracle = rollout(env, C.make(oracle_name, env, **params, params_path=False))
    law_params = {k: v for k, v in params.items() if k != "oracle_model"}
    if oracle_name == "aftc_oracle":
        law_params["compensate"] = False
    law = rollout(env, C.make(C.param_file_name(oracle_name), env, **law_params,
                              params_path=False))
    before = oracle["t"] < onset
    np.testing.assert_array_equal(oracle["tau"][before], law["tau"][before])
    assert not np.array_equal(oracle["tau"], law["tau"])  # and after it they differ


def test_oracles_reject_an_info_without_the_fault_ground_truth() -> None:
    env = FakeEnv()
    oracle = C.make("pftc_oracle", env, params_path=False)
    good = {"torque_added": np.zeros(N_JOINTS), "torque_noise": np.zeros(N_JOINTS),
            "active_actuator": np.zeros(N_JOINTS, dtype=bool)}
    oracle.observe_info({"fault": good})
    with pytest.raises(ValueError, match="torque_added"):
        oracle.observe_info({"fault": {}})
    with pytest.raises(ValueError, match="active_actuator"):
        oracle.observe_info({"fault": {"torque_added": np.zeros(N_JOINTS)}})
    with pytest.raises(ValueError, match="must have 7 values"):
        oracle.observe_info({"fault": {**good, "active_actuator": [True, False]}})


def test_pftc_oracle_is_the_pftc_law_minus_the_previous_fault_torque() -> None:
    """Fed the same measurements, the oracle commands the PFTC's torque minus the fault
    torque of the previous step's ``info`` (away from the torque limits, where the
    anti-windup of the two would differ)."""
    env = FakeEnv(duration=0.05, q0_offset=0.0)
    oracle = C.make("pftc_oracle", env, params_path=False)
    law = C.make("pftc", env, params_path=False)
    rng = np.random.default_rng(3)
    obs, _ = env.reset(0)
    previous = np.zeros(N_JOINTS)
    for _ in range(30):
        a_oracle, _ = oracle.predict(obs)
        a_law, _ = law.predict(obs)
        assert np.all(np.abs(a_law) + 20.0 < law.torque_limits)
        np.testing.assert_allclose(a_oracle, a_law - previous, rtol=0.0, atol=1e-9)
        previous = rng.normal(0.0, 5.0, N_JOINTS)
        noise = rng.normal(0.0, 1.0, N_JOINTS)
        oracle.observe_info({"fault": {"torque_added": previous + noise, "torque_noise": noise,
                                       "active_actuator": np.ones(N_JOINTS, dtype=bool)}})
        obs, *_ = env.step(a_law)


def test_aftc_oracle_cancels_the_true_fault_torque_instead_of_its_estimate() -> None:
    """Every step the AFTC oracle subtracts the previous step's true fault torque (its
    noise part left out) where the AFTC subtracts its estimate; its observer and FDI still
    run and detect the fault, and with the exact cancellation it tracks better than the
    AFTC while the AFTC's estimate converges."""
    onset, bias = 0.3, 25.0
    env = FakeEnv(duration=0.8, fault=bias_fault("knee_r", bias, onset), q0_offset=0.0,
                  torque_noise=0.05)
    knee = JOINT_INDEX["knee_r"]
    oracle = C.make("aftc_oracle", env, params_path=False, fdi_threshold=8.0)
    obs, _ = env.reset(0)
    oracle.reset(0)
    fault_prev = np.zeros(N_JOINTS)
    done = False
    while not done:
        oracle.predict(obs)
        np.testing.assert_array_equal(oracle.diagnostics()["torque_cancelled"], fault_prev)
        obs, _, _, done, info = env.step(oracle.last_action)
        oracle.observe_info(info)
        fault_prev = info["fault"]["torque_added"] - info["fault"]["torque_noise"]
    last = oracle.diagnostics()
    assert last["isolated_joint"] == "knee_r" and last["detection_time"] > onset
    assert abs(last["fault_torque_hat"][knee] - bias) < 0.2 * bias
    plain = rollout(env, C.make("aftc", env, params_path=False, fdi_threshold=8.0))
    exact = rollout(env, C.make("aftc_oracle", env, params_path=False, fdi_threshold=8.0))
    window = (plain["t"] >= onset) & (plain["t"] < onset + 0.2)
    rmse = {n: float(np.sqrt((x["e"][window] ** 2).mean())) for n, x in (("aftc", plain),
                                                                           ("oracle", exact))}
    assert rmse["oracle"] < rmse["aftc"], rmse


def test_aftc_estimates_isolates_and_compensates_a_bias_fault() -> None:
    onset, bias = 0.5, 25.0
    env = FakeEnv(duration=1.2, fault=bias_fault("knee_r", bias, onset), q0_offset=0.0)
    # The fake plant has no friction or cuff torque: a fast observer (L_tau = 2000 N m/s,
    # a 25 N m step tracked in about 11 ms) is affordable and makes the compensation show
    # against the PFTC's integral action.
    # Code defaults (params_path=False): a test of the law, not of the tuned files.
    aftc = C.make("aftc", env, params_path=False, fdi_threshold=8.0, observer_lipschitz=2000.0)
    r = rollout(env, aftc)
    est = np.array([d["fault_torque_hat"] for d in r["diag"]])
    knee = JOINT_INDEX["knee_r"]
    after = r["t"] >= onset + 0.3
    assert np.all(np.abs(est[after, knee] - bias) <= 0.1 * bias)
    flags = np.array([d["fault_detected"] for d in r["diag"]])
    assert not flags[r["t"] < onset].any()
    last = r["diag"][-1]
    assert last["isolated_joint"] == "knee_r"
    assert onset < last["detection_time"] < onset + 0.3
    pftc = rollout(env, C.make("pftc", env, params_path=False))
    post = r["t"] >= onset
    rmse = {n: float(np.sqrt((x["e"][post] ** 2).mean())) for n, x in (("aftc", r), ("pftc", pftc))}
    assert rmse["aftc"] < rmse["pftc"], rmse


@pytest.mark.parametrize("injection", ["diagonal", "momentum"])
def test_estimation_channel_leaves_the_control_unchanged(injection: str) -> None:
    # fault_estimator='momentum' runs a second observer for the fault-torque estimate
    # and the FDI only: the law cancels the control observer's z^ either way, so the
    # torques are the same bits; only the estimate (and what the FDI sees) differs.
    env = SwitchingFakeEnv(duration=0.6, plant_scale=1.2, torque_noise=0.05,
                           fault=bias_fault("waist", 15.0, 0.3))
    runs = {est: rollout(env, C.make("aftc", env, params_path=False, fault_estimator=est,
                                     observer_injection=injection, fdi_threshold=5.0))
            for est in ("momentum", "observer")}
    np.testing.assert_array_equal(runs["momentum"]["tau"], runs["observer"]["tau"])
    for r in runs.values():
        cancelled = np.array([d["torque_cancelled"] for d in r["diag"]])
        np.testing.assert_array_equal(cancelled[0], np.zeros(N_JOINTS))
    raw = {k: np.array([d["fault_torque_raw"] for d in r["diag"]]) for k, r in runs.items()}
    z_hat = np.array([d["z_hat"] for d in runs["observer"]["diag"]])
    np.testing.assert_array_equal(raw["observer"], z_hat)
    if injection == "diagonal":
        assert np.abs(raw["momentum"] - raw["observer"]).max() > 0.1


def test_momentum_estimator_tracks_a_heavy_coupled_joint_at_its_slew_rate() -> None:
    # Waist made the heaviest joint and coupled to every other (M + k k^T, as a stance
    # leg carries the body). Per-joint gains L_tau (M^-1)_ii cross-talk through the
    # coupled M^-1 and slow the heavy joint's estimate; in momentum coordinates each
    # joint's torque estimate is Levant's unit-input channel, so a step is tracked at
    # the slew rate 1.1 L_tau whatever the inertia.
    onset, bias, lip = 0.3, 20.0, 200.0
    env = FakeEnv(duration=0.7, fault=bias_fault("waist", bias, onset), q0_offset=0.0)
    k = np.array([6.0, 2.0, 1.0, 0.5, 2.0, 1.0, 0.5])
    for model in (env.nominal, env.plant):
        model.b = model.b + np.outer(k, k)
    t90 = {}
    for est in ("momentum", "observer"):
        r = rollout(env, C.make("aftc", env, params_path=False, fault_estimator=est,
                                friction_id=False, observer_lipschitz=lip))
        raw = np.array([d["fault_torque_raw"] for d in r["diag"]])[:, JOINT_INDEX["waist"]]
        reached = (r["t"] >= onset) & (raw >= 0.9 * bias)
        t90[est] = float(r["t"][np.flatnonzero(reached)[0]] - onset)
    slew = 0.9 * bias / (1.1 * lip)                  # 82 ms
    assert t90["momentum"] <= slew + 0.01, t90
    assert t90["observer"] > 1.5 * t90["momentum"], t90


class SwitchingFakeEnv(FakeEnv):
    """FakeEnv whose stance flag alternates every ``period`` s (the model is unchanged)."""

    period = 0.25

    def _obs(self) -> np.ndarray:
        o = super()._obs()
        o[37] = float(int(self.k * self.dt / self.period + 1e-9) % 2 == 0)
        return o


def test_stance_switch_freezes_adaptation_and_blanks_detection() -> None:
    env = SwitchingFakeEnv(duration=0.6, plant_scale=1.2, torque_noise=0.1)
    k_switch = round(env.period / env.dt)
    pftc = rollout(env, C.make("pftc", env, switch_freeze_s=0.05, params_path=False))
    a_hat = np.array([d["A_hat"] for d in pftc["diag"]])
    frozen = slice(k_switch, k_switch + 50)
    assert np.all(a_hat[frozen] == a_hat[k_switch - 1])
    assert np.any(a_hat[k_switch + 51] > a_hat[k_switch - 1])
    # Thresholds far below the residual, warm-up 0.2 s, dwell 0.1 s: without blanking the
    # first flag comes at 0.3 s; the blank at 0.25-0.3 s restarts the dwell (0.4 s).
    first = {}
    for blank in (0.0, 0.05):
        aftc = rollout(env, C.make("aftc", env, switch_blank_s=blank, fdi_threshold=1e-3,
                                   fdi_warmup_s=0.2, fdi_dwell_s=0.1, params_path=False))
        res = np.array([d["fdi_residual"] for d in aftc["diag"]])
        if blank:
            np.testing.assert_array_equal(res[frozen],
                                          np.broadcast_to(res[k_switch - 1], (50, 7)))
        flags = np.array([d["fault_detected"] for d in aftc["diag"]])
        first[blank] = aftc["t"][int(np.flatnonzero(flags.any(axis=1))[0])]
    assert first[0.0] == pytest.approx(0.3, abs=2.5 * env.dt)
    assert first[0.05] == pytest.approx(0.4, abs=2.5 * env.dt)


# ============================================================== threshold calibration
def test_calibrate_and_store_thresholds(tmp_path: Path) -> None:
    def env_factory() -> FakeEnv:
        return FakeEnv(duration=0.6, plant_scale=1.1)

    def policy_factory(env: FakeEnv) -> C.Controller:
        return C.make("aftc", env, params_path=False)

    thr = calibrate_thresholds(env_factory, policy_factory, seeds=[0, 1], margin=1.5,
                               warmup_s=0.3)
    assert thr.shape == (N_JOINTS,) and np.all(thr > 0.0)
    # By construction no fault-free residual after the warm-up exceeds T / margin.
    env = env_factory()
    r = rollout(env, policy_factory(env), seed=1)
    res = np.array([d["fdi_residual"] for d in r["diag"]])[r["t"] >= 0.3]
    assert np.all(np.abs(res) <= thr / 1.5 + 1e-12)
    path = store_thresholds(thr, tmp_path / "aftc.yaml", seeds=[0, 1], margin=1.5)
    pol = C.make("aftc", env, params_path=path)
    np.testing.assert_allclose(pol.params.vec("fdi_threshold"), thr, rtol=1e-3, atol=1e-4)
    with pytest.raises(ValueError, match="fault-free"):
        calibrate_thresholds(lambda: FakeEnv(duration=0.1, fault=bias_fault("hip_r", 5.0, 0.0)),
                             policy_factory, seeds=[0])


def test_calibrate_command_writes_the_thresholds_it_prints(tmp_path: Path, capsys) -> None:
    import shutil

    from exo_gym.cli import main
    from exo_gym.controllers import shipped_param_path
    from exo_gym.controllers.params import read_param_file

    target = tmp_path / "aftc.yaml"
    shutil.copy(shipped_param_path("aftc"), target)
    assert main(["calibrate", "--seeds", "0", "--duration", "1.0", "--margin", "2.0",
                 "--params", str(target), "--no-progress", "--store"]) == 0
    import ast

    printed = ast.literal_eval(capsys.readouterr().out.strip().splitlines()[-1])
    values, prov = read_param_file(target)
    assert list(printed) == list(JOINT_NAMES)
    np.testing.assert_allclose(list(printed.values()), values["fdi_threshold"], atol=1e-3)
    assert prov["fdi_threshold_provenance"]["margin"] == 2.0
    assert prov["fdi_threshold_provenance"]["seeds"] == [0]


def test_calibration_refuses_an_episode_that_ends_in_a_fall() -> None:
    class Falls(FakeEnv):
        def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
            obs, r, _, trunc, info = super().step(action)
            fell = self.k == 100
            return obs, r, fell, trunc, {**info, "fell": fell}

    with pytest.raises(ValueError, match=r"run to their end: seed 3 terminated at step 100 "
                                         r"\(fell=True"):
        calibrate_thresholds(lambda: Falls(duration=0.6), lambda env: C.make(
            "aftc", env, params_path=False), seeds=[3])


# ============================================================== full environment
def run_env(name: str, scenario: object, seed: int = 0, duration: float | None = None,
            **params: object) -> dict:
    """One ExoFault-v0 episode under a controller (true errors, torques, diagnostics)."""
    import gymnasium as gym

    import exo_gym  # noqa: F401  (registers the env)

    kwargs: dict = {"scenario": scenario}
    if duration is not None:
        kwargs["duration"] = duration
    env = gym.make("ExoFault-v0", **kwargs)
    obs, info = env.reset(seed=seed)
    pol = C.make(name, env, **params)
    pol.reset(seed=seed)
    t, err, tau, fault, diags, fell = [], [], [], [], [], False
    done = False
    while not done:
        action, _ = pol.predict(obs)
        obs, _, term, trunc, info = env.step(action)
        pol.observe_info(info)
        t.append(info["time"])
        err.append(info["q_true"] - info["q_ref"])
        tau.append(info["torque_command"])
        fault.append(info["fault"]["torque_added"] - info["fault"]["torque_noise"])
        diags.append(pol.diagnostics())
        fell = fell or bool(info["fell"])
        done = term or trunc
    env.close()
    return {"t": np.array(t), "e": np.array(err), "tau": np.array(tau),
            "fault": np.array(fault), "diag": diags, "fell": fell, "truncated": bool(trunc)}


@pytest.mark.parametrize("name", NAMES)
def test_full_env_short_run_is_finite_with_one_model_call_per_step(name: str) -> None:
    import gymnasium as gym

    import exo_gym  # noqa: F401

    env = gym.make("ExoFault-v0", scenario="nominal", duration=0.2)
    nominal = env.unwrapped.nominal
    calls = {"n": 0}
    inner = nominal.dynamics

    def counted(q: np.ndarray, dq: np.ndarray, stance: str) -> tuple[np.ndarray, np.ndarray]:
        calls["n"] += 1
        return inner(q, dq, stance)

    pol = C.make(name, env)
    nominal.dynamics = counted
    try:
        obs, _ = env.reset(seed=0)
        pol.reset(seed=0)
        for step in range(1, 101):
            action, _ = pol.predict(obs)
            assert np.isfinite(action).all()
            obs, _, term, _, info = env.step(action)
            pol.observe_info(info)
            assert calls["n"] == step
            if term:
                break
    finally:
        nominal.dynamics = inner
        env.close()


def bias_card(joint: str, bias: float, onset: float, duration: float) -> object:
    """A scenario card: constant actuator bias on one joint, no noise, exact model."""
    from exo_gym.faults import Scenario

    return Scenario.from_dict({
        "name": "test_bias", "duration": duration,
        "faults": [{"channel": "actuator", "type": "bias", "joint": joint, "onset": onset,
                    "profile": "abrupt", "params": {"bias": bias}}]})


def check_bias_estimate(r: dict, joint: str, bias: float, onset: float) -> None:
    """Estimate within 10 % of the true fault torque from 0.3 s after onset on."""
    i = JOINT_INDEX[joint]
    assert np.abs(r["fault"][r["t"] > onset + 0.01, i] - bias).max() < 1e-6
    est = np.array([d["fault_torque_hat"] for d in r["diag"]])[:, i]
    late = r["t"] >= onset + 0.3
    assert late.any()
    err = np.abs(est[late] - r["fault"][late, i])
    assert np.all(err <= 0.1 * abs(bias)), err.max()


def check_bias_isolation(r: dict, joint: str, onset: float) -> None:
    """Completed; the faulty joint isolated within 0.3 s; no flag before onset."""
    assert not r["fell"] and r["truncated"]
    flags = np.array([d["fault_detected"] for d in r["diag"]])
    assert not flags[r["t"] < onset].any()
    last = r["diag"][-1]
    assert last["isolated_joint"] == joint
    assert onset < last["detection_time"] < onset + 0.3


@pytest.mark.xfail(strict=True, reason=(
    "the shipped AFTC set, tuned on the event-driven stance, isolates the 20 N m knee bias "
    "in time but then drives the knee between its limits at the second landing after the "
    "onset (t = 1.23 s), where the estimate no longer follows the true added torque"))
def test_full_env_smoke_bias_across_stance_switches() -> None:
    # Fast version of the acceptance test: stance switches at 0.55 s and 1.1 s, one
    # before onset (no flag from the impact) and one during the fault (estimate held).
    onset, joint, bias = 0.7, "knee_r", 20.0
    r = run_env("aftc", bias_card(joint, bias, onset, 1.3))
    check_bias_isolation(r, joint, onset)
    check_bias_estimate(r, joint, bias, onset)


@pytest.mark.slow
@pytest.mark.parametrize("joint, bias, onset", [
    ("knee_r", 15.0, 0.4),          # within the first stride: a short friction fit
    ("hip_r", -25.0, 0.3),          # at the end of the detector's warm-up
    ("waist", -25.0, 0.45),
    ("ankle_r", 30.0, 1.5),
    ("knee_l", -20.0, 2.3),
    ("ankle_l", 25.0, 0.7),         # stance-side ankle: the largest inertia
    ("ankle_l", -15.0, 1.2),
    ("hip_l", 20.0, 0.7),
    ("waist", 20.0, 1.3),
])
def test_full_env_bias_on_other_joints_is_estimated_and_isolated(joint: str, bias: float,
                                                                 onset: float) -> None:
    # The acceptance holds for a constant bias on any single joint, any sign and onset:
    # the estimation channel's momentum-coordinate injections give every joint the same
    # bandwidth whatever its inertia, and the friction fit frozen at detection leaves
    # the fault torque in the residual.
    r = run_env("aftc", bias_card(joint, bias, onset, onset + 0.9))
    check_bias_isolation(r, joint, onset)
    check_bias_estimate(r, joint, bias, onset)


HIP_BIAS = (3.0, "hip_r", 20.0)                       # envs/scenarios/hip_bias.yaml


@functools.cache
def hip_bias_run() -> dict:
    return run_env("aftc", "hip_bias", duration=4.5)


@pytest.mark.slow
def test_full_env_bias_fault_is_isolated() -> None:
    onset, joint, _ = HIP_BIAS
    check_bias_isolation(hip_bias_run(), joint, onset)


@pytest.mark.slow
def test_full_env_bias_fault_is_estimated_within_0p3_s() -> None:
    onset, joint, bias = HIP_BIAS
    check_bias_estimate(hip_bias_run(), joint, bias, onset)


@pytest.mark.slow
def test_full_env_nominal_scenario_raises_no_flag() -> None:
    r = run_env("aftc", "nominal", duration=5.0)
    assert r["truncated"] and not r["fell"]
    assert not r["diag"][-1]["fault_detected"].any()
    assert r["diag"][-1]["detection_time"] is None


@pytest.mark.slow
def test_full_env_paper_scenario_over_five_seeds() -> None:
    # Every controller completes; the observer's compensation shows (AFTC post-fault
    # RMSE below the PFTC's); SMC chatters more than both terminal sliding controllers;
    # the calibrated thresholds raise no flag before onset.
    onset = 3.0
    rmse: dict[str, list[float]] = {n: [] for n in NAMES}
    tv: dict[str, list[float]] = {n: [] for n in NAMES}
    for seed in range(5):
        for name in NAMES:
            r = run_env(name, "paper", seed=seed)
            assert r["truncated"] and not r["fell"], (name, seed)
            post = r["t"] >= onset
            rmse[name].append(float(np.sqrt(np.mean(r["e"][post] ** 2))))
            tv[name].append(total_variation(r["tau"], 1e-3))
            if name == "aftc":
                flags = np.array([d["fault_detected"] for d in r["diag"]])
                assert not flags[r["t"] < onset].any(), seed
    assert np.mean(rmse["aftc"]) < np.mean(rmse["pftc"]), rmse
    assert np.mean(tv["smc"]) > np.mean(tv["pftc"]) and np.mean(tv["smc"]) > np.mean(tv["aftc"])


@pytest.mark.parametrize("name", ["pftc", "aftc"])
def test_xi_floor_fraction_is_the_running_share_of_floored_joint_steps(name: str) -> None:
    import gymnasium as gym

    import exo_gym  # noqa: F401  (registers the env)

    env = gym.make("ExoFault-v0", scenario="nominal", duration=0.2)
    pol = C.make(name, env)
    obs, _ = env.reset(seed=0)
    pol.reset()
    flags = []
    for _ in range(120):
        a, _ = pol.predict(obs)
        obs, *_ = env.step(a)
        d = pol.diagnostics()
        flags.append(np.asarray(d["xi_floor_active"], dtype=bool))
        assert d["xi_floor_active_frac"] == pytest.approx(np.mean(flags), abs=1e-12)
    pol.reset()
    assert pol.diagnostics()["xi_floor_active_frac"] == 0.0
    env.close()


def test_a_landing_and_a_toe_off_both_count_as_switches() -> None:
    """The stance flag changing and the double-support flag rising each restart the count
    of steps since a switch; the flag falling (toe-off with the stance unchanged in the
    observation) or staying up does not."""
    from exo_gym.controllers import kernels

    n_obs, stance_i, double_i = 39, 37, 38
    starts = np.array([0, 7, 14, 21, 28], dtype=np.int64)
    parts = np.zeros((5, 1, 7))
    right = np.zeros(1, dtype=bool)
    prev, prev_double = np.full(1, -1, np.int8), np.full(1, -1, np.int8)
    switch_step, steps, since = np.full(1, -1, np.int64), np.zeros(1, np.int64), np.zeros(
        1, np.int64)
    # (stance flag, double-support flag) per step, and the steps since a switch expected.
    flags = [(0, 1), (0, 1), (1, 0), (1, 0), (1, 1), (1, 1), (1, 0), (0, 0), (0, 0)]
    want = [kernels.NEVER, kernels.NEVER, 0, 1, 0, 1, 2, 0, 1]
    got = []
    for st, ds in flags:
        obs = np.zeros((1, n_obs))
        obs[0, stance_i], obs[0, double_i] = st, ds
        kernels.observe(obs, starts, stance_i, double_i, parts, right, prev, prev_double,
                        switch_step, steps, since)
        got.append(int(since[0]))
        steps += 1
    assert got == want
