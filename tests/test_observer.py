"""Tests of the third-order super-twisting observer and of the fault detector.

The observer runs on a one-joint plant x'' = f(x, x', u) + d(t) with a known
disturbance d of bounded derivative, integrated finely between observer samples.
"""

from __future__ import annotations

import numpy as np
import pytest

from exo_gym.controllers.fdi import FaultDetector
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
