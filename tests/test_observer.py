"""Tests of the third-order super-twisting observer, the friction fit and the fault detector.

The observer runs on a one-joint plant x'' = f(x, x', u) + d(t) with a known
disturbance d of bounded derivative, integrated finely between observer samples.
"""

from __future__ import annotations

import numpy as np
import pytest

from exo_gym.controllers.fdi import FaultDetector
from exo_gym.controllers.friction import FrictionIdentifier
from exo_gym.controllers.observer import (
    DISCRETISATIONS,
    SuperTwistingObserver,
    levant_gains,
)
from exo_gym.joints import JOINT_INDEX, N_JOINTS

DT = 1e-3


def disturbance(t: float) -> float:
    """d(t) = 3 + 4 sin(2t) (rad/s^2): |d'| <= 8 rad/s^3."""
    return 3.0 + 4.0 * np.sin(2.0 * t)


def known(x: float, v: float, t: float) -> float:
    """Model acceleration of a damped pendulum driven by a known input (rad/s^2)."""
    return -10.0 * np.sin(x) - 0.5 * v + 2.0 * np.sin(5.0 * t)


def run_observer(lipschitz: float, discretisation: str = "taylor", duration: float = 2.0,
                 noise_std: float = 0.0, seed: int = 0) -> dict[str, np.ndarray]:
    """Observe the one-joint plant; errors of z^ (vs d) and x2^ (vs x') over time."""
    rng = np.random.default_rng(seed)
    x, v = 0.3, 0.0
    obs = SuperTwistingObserver(np.array([lipschitz]), DT, discretisation)
    obs.reset(np.array([x + 0.01]), np.array([v + 0.5]))   # deliberately wrong start
    n_sub = 20
    h = DT / n_sub
    t_out, ez, ev = [], [], []
    for k in range(round(duration / DT)):
        t = k * DT
        y = x + noise_std * rng.standard_normal()
        obs.update(np.array([y]), np.array([known(x, obs.x2[0], t)]))
        for j in range(n_sub):
            tt = t + j * h
            a = known(x, v, t) + disturbance(tt)
            v += h * a
            x += h * v
        t_out.append(t + DT)
        ez.append(obs.z[0] - disturbance(t + DT))
        ev.append(obs.x2[0] - v)
    return {"t": np.array(t_out), "ez": np.array(ez), "ev": np.array(ev)}


def settling_time(t: np.ndarray, err: np.ndarray, tol: float) -> float:
    """Last time the error is outside the tolerance band (s)."""
    out = np.flatnonzero(np.abs(err) > tol)
    return 0.0 if out.size == 0 else float(t[out[-1]])


@pytest.mark.parametrize("discretisation", DISCRETISATIONS)
def test_disturbance_and_velocity_converge_in_finite_time(discretisation: str) -> None:
    # L = 20 >= |d'| = 8. Continuous-time theory: exact after a finite time; the sampled
    # observer reaches a band of width O(L dt) for z^ and O(L dt^2) for x2^.
    lip = 20.0
    r = run_observer(lip, discretisation, duration=3.0)
    tol_z = 10.0 * lip * DT     # 0.2 rad/s^2, 5 % of the disturbance amplitude
    tol_v = 0.01                # rad/s, from an initial velocity error of 0.5 rad/s
    tz = settling_time(r["t"], r["ez"], tol_z)
    tv = settling_time(r["t"], r["ev"], tol_v)
    assert tz < 1.0 and tv < 1.0, (tz, tv)
    # Once inside, the estimates stay inside for the rest of the run (no drift).
    late = r["t"] > 1.5
    assert np.all(np.abs(r["ez"][late]) <= tol_z)
    assert np.all(np.abs(r["ev"][late]) <= tol_v)


def test_larger_bound_converges_faster() -> None:
    # Homogeneity: the convergence time of Levant's differentiator shrinks as L grows.
    slow = run_observer(20.0, duration=2.0)
    fast = run_observer(200.0, duration=2.0)
    tol = 0.5
    assert settling_time(fast["t"], fast["ez"], tol) < settling_time(slow["t"], slow["ez"], tol)


def test_accuracy_band_scales_with_bound() -> None:
    # The steady-state band of z^ - d is proportional to L dt (discrete-time accuracy).
    bands = []
    for lip in (50.0, 500.0):
        r = run_observer(lip, duration=2.0)
        bands.append(np.abs(r["ez"][r["t"] > 1.0]).max() / (lip * DT))
    assert 0.2 < bands[1] / bands[0] < 5.0
    assert max(bands) < 10.0


def test_taylor_term_improves_velocity_accuracy() -> None:
    taylor = run_observer(100.0, "taylor")
    euler = run_observer(100.0, "euler")
    late = taylor["t"] > 1.0
    assert np.abs(taylor["ev"][late]).max() < np.abs(euler["ev"][late]).max()


def test_measurement_noise_keeps_estimates_bounded_and_finite() -> None:
    r = run_observer(100.0, noise_std=1e-5, duration=2.0)
    assert np.isfinite(r["ez"]).all() and np.isfinite(r["ev"]).all()
    late = r["t"] > 1.0
    assert np.abs(r["ez"][late]).max() < 2.0   # half the disturbance amplitude


def test_exact_start_without_disturbance_stays_exact() -> None:
    # e_o = 0 gives zero injection (sign(0) = 0): started on a plant at rest in
    # equilibrium, the observer does not move.
    obs = SuperTwistingObserver(np.full(3, 100.0), DT)
    obs.reset(np.zeros(3), np.zeros(3))
    for _ in range(100):
        obs.update(np.zeros(3), np.zeros(3))
    assert np.all(obs.x1 == 0.0) and np.all(obs.x2 == 0.0) and np.all(obs.z == 0.0)


def test_levant_gains_formula_and_validation() -> None:
    a1, a2, a3 = levant_gains(np.array([8.0, 64.0]))
    np.testing.assert_allclose(a1, 2.0 * np.array([2.0, 4.0]))
    np.testing.assert_allclose(a2, 1.5 * np.sqrt([8.0, 64.0]))
    np.testing.assert_allclose(a3, 1.1 * np.array([8.0, 64.0]))
    with pytest.raises(ValueError, match="L"):
        levant_gains(np.array([1.0, 0.0]))
    with pytest.raises(ValueError, match="discretisation"):
        SuperTwistingObserver(np.ones(2), DT, "rk4")


# --------------------------------------------------------------------------- FDI
def make_detector(**kw: float) -> FaultDetector:
    args = {"thresholds": np.full(N_JOINTS, 10.0), "dwell_s": 0.02, "warmup_s": 0.1,
            "dt": DT, "filter_hz": 1e4}
    args.update(kw)
    return FaultDetector(**args)  # type: ignore[arg-type]


def test_detector_flags_after_dwell_and_isolates_first_crossing() -> None:
    det = make_detector()
    knee, hip = JOINT_INDEX["knee_r"], JOINT_INDEX["hip_l"]
    for k in range(400):
        t = k * DT
        r = np.zeros(N_JOINTS)
        if t >= 0.2:
            r[knee] = 15.0
        if t >= 0.21:
            r[hip] = 40.0          # crosses later, larger: isolation still picks the knee
        det.update(r, t)
        if t < 0.2 + 0.02 - DT / 2:
            assert not det.flags.any() and det.detection_time is None
    assert det.isolated_joint == "knee_r"
    assert det.detection_time == pytest.approx(0.22, abs=1.5 * DT)
    assert det.flags[knee] and det.flags[hip] and det.flags.sum() == 2


def test_detector_ignores_short_spikes_and_warmup() -> None:
    det = make_detector()
    for k in range(500):
        t = k * DT
        r = np.zeros(N_JOINTS)
        if t < 0.1:
            r[:] = 100.0                       # during warm-up
        if 0.3 <= t < 0.31:
            r[0] = 100.0                       # shorter than the dwell time
        det.update(r, t)
    assert not det.flags.any() and det.isolated_joint is None


def test_detector_flags_latch_and_reset_clears() -> None:
    det = make_detector()
    for k in range(300):
        r = np.zeros(N_JOINTS)
        r[3] = 20.0 if 150 <= k < 200 else 0.0
        det.update(r, k * DT)
    assert det.flags[3] and det.isolated_joint == "ankle_r"
    det.reset()
    assert not det.flags.any() and det.detection_time is None


def test_detector_rejects_nonpositive_thresholds() -> None:
    with pytest.raises(ValueError, match="thresholds"):
        make_detector(thresholds=np.zeros(N_JOINTS))


def test_torque_form_estimates_the_unknown_torque_of_a_coupled_plant() -> None:
    # Two joints, M strongly coupled and badly scaled (like stance vs swing leg), an
    # unknown torque step D on the light joint only. With z^ in torque units
    # (x2^' = f + M^-1 z^), z^ converges to D on both joints: no spill-over remains.
    m = np.array([[50.0, 4.0], [4.0, 0.5]])
    m_inv = np.linalg.inv(m)
    d_tau = np.array([0.0, 5.0])
    lip_tau = np.full(2, 200.0)
    obs = SuperTwistingObserver(lip_tau * np.diag(m_inv), DT)
    x, v = np.zeros(2), np.zeros(2)
    obs.reset(x.copy(), v.copy())
    n_sub = 10
    for _ in range(800):
        obs.update(x, np.zeros(2), lip_tau * np.diag(m_inv), input_map=m_inv,
                   input_rate=1.1 * lip_tau)
        for _ in range(n_sub):
            v = v + DT / n_sub * (m_inv @ d_tau)
            x = x + DT / n_sub * v
    # Slew 1.1 L_tau = 220 N m/s reaches 5 N m in ~25 ms; the band is O(L_tau dt).
    np.testing.assert_allclose(obs.z, d_tau, atol=10.0 * 200.0 * DT)
    # The acceleration estimate is the joint acceleration the unknown torque causes.
    true_acc = m_inv @ d_tau
    assert np.abs(obs.acceleration - true_acc).max() < 0.1 * np.abs(true_acc).max()


def test_restart_keeps_the_unknown_input_estimate() -> None:
    obs = SuperTwistingObserver(np.full(2, 50.0), DT)
    obs.reset(np.zeros(2), np.zeros(2))
    for k in range(200):
        obs.update(np.full(2, 0.5 * 2.0 * (k * DT) ** 2), np.zeros(2))   # d = 2 rad/s^2
    z = obs.z.copy()
    obs.restart(np.array([1.0, 2.0]), np.array([3.0, 4.0]))
    np.testing.assert_array_equal(obs.x1, [1.0, 2.0])
    np.testing.assert_array_equal(obs.x2, [3.0, 4.0])
    np.testing.assert_array_equal(obs.z, z)
    obs.restart(np.zeros(2), z=np.ones(2))
    np.testing.assert_array_equal(obs.x2, [3.0, 4.0])
    np.testing.assert_array_equal(obs.z, np.ones(2))


def test_hold_blanks_detection_and_freezes_the_residual() -> None:
    det = make_detector()
    r = np.zeros(N_JOINTS)
    r[1] = 3.0
    for k in range(200):
        det.update(r, k * DT)
    before = det.residual.copy()
    big = np.full(N_JOINTS, 100.0)
    for k in range(200, 300):                       # 100 ms blank, far above thresholds
        det.update(big, k * DT, hold=True)
    np.testing.assert_array_equal(det.residual, before)
    assert not det.flags.any()
    # After the blank the dwell count starts afresh.
    for k in range(300, 300 + 19):
        det.update(big, k * DT)
    assert not det.flags.any()
    det.update(big, 0.32)
    assert det.flags.all()


def test_delayed_isolation_picks_the_largest_normalised_residual() -> None:
    # A neighbour with a low threshold crosses first (spill-over); the faulty joint
    # settles higher relative to its threshold. isolation_s > 0 isolates the latter,
    # isolation_s = 0 the former (first crossing).
    thr = np.full(N_JOINTS, 10.0)
    thr[JOINT_INDEX["hip_r"]] = 2.0
    out = {}
    for iso in (0.0, 0.1):
        det = make_detector(thresholds=thr, isolation_s=iso)
        for k in range(600):
            t = k * DT
            r = np.zeros(N_JOINTS)
            if t >= 0.2:
                r[JOINT_INDEX["hip_r"]] = 4.0 if t < 0.25 else 1.0     # brief spill-over
            if t >= 0.22:
                r[JOINT_INDEX["knee_r"]] = 30.0
            det.update(r, t)
        out[iso] = det.isolated_joint
        assert det.detection_time == pytest.approx(0.22, abs=1.5 * DT)
    assert out == {0.0: "hip_r", 0.1: "knee_r"}
    with pytest.raises(ValueError, match="isolation_s"):
        make_detector(isolation_s=-1.0)


# ------------------------------------------------- momentum-coordinate injection
def run_coupled(m: np.ndarray, d_tau: object, momentum: bool, steps: int = 1500,
                lip: float = 200.0) -> np.ndarray:
    """Torque form on a constant-inertia plant x'' = M^-1 d(t); z^ - d over time (N m)."""
    m_inv = np.linalg.inv(m)
    n = m.shape[0]
    lip_tau = np.full(n, lip)
    obs = SuperTwistingObserver(lip_tau if momentum else lip_tau * np.diag(m_inv), DT)
    x, v = np.zeros(n), np.zeros(n)
    obs.reset(x.copy(), v.copy())
    n_sub = 10
    err = []
    for k in range(steps):
        if momentum:
            obs.update(x, np.zeros(n), input_map=m_inv, input_rate=1.1 * lip_tau, output_map=m)
        else:
            obs.update(x, np.zeros(n), lip_tau * np.diag(m_inv), input_map=m_inv,
                       input_rate=1.1 * lip_tau)
        for j in range(n_sub):
            v = v + DT / n_sub * (m_inv @ d_tau((k + j / n_sub) * DT))
            x = x + DT / n_sub * v
        err.append(obs.z - d_tau((k + 1) * DT))
    return np.array(err)


def test_momentum_injection_equals_per_joint_gains_for_a_diagonal_inertia() -> None:
    # With M diagonal, W = a1 sig^(2/3)(m e) mapped back by 1/m is a1 m^(-1/3) sig^(2/3)(e):
    # the per-joint gains of L / m. The two forms give the same estimates.
    m = np.diag([40.0, 0.3])

    def d(t: float) -> np.ndarray:
        return np.array([2.0 + np.sin(3.0 * t), -4.0 + 2.0 * np.cos(5.0 * t)])

    np.testing.assert_allclose(run_coupled(m, d, True, 600), run_coupled(m, d, False, 600),
                               rtol=1e-9, atol=1e-9)


def test_momentum_injection_tracks_each_joint_torque_of_a_coupled_plant() -> None:
    # Strongly coupled, badly scaled M (stance vs swing leg) and a smooth unknown torque
    # on every joint with |d'| below L_tau: in momentum coordinates each channel is
    # Levant's differentiator with unit input, so after convergence every joint's error
    # stays in the sampled band O(L_tau dt), whatever the coupling.
    m = np.array([[60.0, 8.0, 1.5], [8.0, 2.0, 0.4], [1.5, 0.4, 0.2]])
    lip = 200.0

    def d(t: float) -> np.ndarray:
        return np.array([10.0 * np.sin(2.0 * t), 3.0 + 5.0 * np.sin(7.0 * t),
                         -2.0 + 4.0 * np.cos(11.0 * t)])          # |d'| <= 44 N m/s

    err = run_coupled(m, d, True, 2000, lip)
    late = np.arange(len(err)) * DT > 0.5
    assert np.abs(err[late]).max() < 5.0 * lip * DT, np.abs(err[late]).max(axis=0)


# ------------------------------------------------------------- friction fit
def friction_data(c: np.ndarray, v: np.ndarray, n: int, rng: np.random.Generator,
                  noise: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Gait-like velocities (rad/s) and z = c sign(dq) + v dq + white noise (N m)."""
    t = np.arange(n)[:, None] * DT
    dq = 3.0 * np.sin(2.0 * np.pi * t / 1.1 + np.arange(c.size)) + 0.5 * np.sin(9.0 * t)
    z = c * np.sign(dq) + v * dq + noise * rng.standard_normal(dq.shape)
    return dq, z


def make_fit(**kw: float) -> FrictionIdentifier:
    args = {"n": 3, "dt": DT, "memory_s": 3.0, "delay_s": 0.2, "prior": 1.0, "noise_nm": 0.5}
    args.update(kw)
    return FrictionIdentifier(**args)  # type: ignore[arg-type]


def test_friction_fit_converges_to_the_coulomb_and_viscous_coefficients() -> None:
    c, v = np.array([-0.5, -0.3, -0.8]), np.array([-0.3, -0.6, -0.1])
    dq, z = friction_data(c, v, 4000, np.random.default_rng(0))
    fit = make_fit()
    for k in range(len(dq)):
        fit.update(dq[k], z[k])
    np.testing.assert_allclose(fit.theta[:, 0], c, atol=0.05)
    np.testing.assert_allclose(fit.theta[:, 1], v, atol=0.03)
    np.testing.assert_allclose(fit.torque(dq[-1]), c * np.sign(dq[-1]) + v * dq[-1], atol=0.2)


def test_friction_fit_frozen_before_the_delay_never_saw_a_later_step() -> None:
    # A 20 N m step in z at sample 2000, freeze 100 ms later (< delay 200 ms): the fit
    # equals the fit of the same data without the step, bit for bit; frozen, it stays.
    c, v = np.array([-0.5, -0.3, -0.8]), np.array([-0.3, -0.6, -0.1])
    dq, z = friction_data(c, v, 2100, np.random.default_rng(1))
    stepped = z.copy()
    stepped[2000:] += 20.0
    fits = []
    for data in (z, stepped):
        fit = make_fit()
        for k in range(len(dq)):
            fit.update(dq[k], data[k])
        fit.freeze()
        theta = fit.theta.copy()
        fit.update(dq[0], data[0] + 100.0)
        np.testing.assert_array_equal(fit.theta, theta)
        fits.append(theta)
    np.testing.assert_array_equal(fits[0], fits[1])


def test_friction_fit_skips_invalid_samples_and_reset_clears() -> None:
    c, v = np.array([-0.5, -0.3, -0.8]), np.array([-0.3, -0.6, -0.1])
    dq, z = friction_data(c, v, 1500, np.random.default_rng(2))
    plain, gated = make_fit(delay_s=0.0), make_fit(delay_s=0.0)
    for k in range(len(dq)):
        plain.update(dq[k], z[k])
        gated.update(dq[k], z[k])
        gated.update(dq[k], z[k] + 50.0, valid=False)    # garbage, marked invalid
    np.testing.assert_array_equal(plain.theta, gated.theta)
    gated.reset()
    assert np.all(gated.theta == 0.0) and not gated.frozen


def test_friction_fit_covariance_never_exceeds_the_prior_without_excitation() -> None:
    # At rest sign(dq) = 0 and dq = 0: forgetting alone would inflate P without bound.
    fit = make_fit(delay_s=0.0, memory_s=0.1)
    for _ in range(3000):
        fit.update(np.zeros(3), np.ones(3))
    p0 = (1.0 / 0.5) ** 2
    assert np.all(np.diagonal(fit.cov, axis1=1, axis2=2) <= p0 * (1.0 + 1e-12))
    assert np.all(fit.theta == 0.0) and np.isfinite(fit.cov).all()


@pytest.mark.parametrize("kw, match", [({"memory_s": 0.0}, "memory_s"),
                                       ({"delay_s": -0.1}, "delay_s"),
                                       ({"prior": -1.0}, "prior"),
                                       ({"noise_nm": 0.0}, "noise_nm")])
def test_friction_fit_rejects_bad_parameters(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make_fit(**kw)
