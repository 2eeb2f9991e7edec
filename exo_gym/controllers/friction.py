"""Online identification of joint friction from the fault-free unknown-torque estimate.

The observer's unknown torque z^ (N m, per joint) lumps everything the nominal model
does not know: a fault, and also what exists before any fault, chiefly the joints'
friction (the nominal model has none). Left in, friction makes the fault-torque
estimate wrong by the friction torque, up to c + v |dq| (about 2 N m on a swinging
knee at 0.5 N m Coulomb, 0.3 N m s/rad viscous, 5 rad/s). This module fits, per joint
i,

    z^_i ~ c_i sign(dq_i) + v_i dq_i        (regressor phi_i = [sign(dq_i), dq_i])

by recursive least squares with exponential forgetting while no fault is detected, and
freezes the fit at detection: the fault-torque estimate is then z^_i - phi_i theta_i.
(The fitted coefficients are those of the lumped torque, hence negative for a
dissipative friction: z^ = -c sign(dq) - v dq.)

Three safeguards keep fault torque out of the fit:

* the fit consumes the samples ``delay_s`` late, so at detection (a fault larger than
  the threshold is flagged within a few tens of ms) no sample after onset has entered;
* samples marked invalid (before the observer's start-up ``start_s``, while the
  observer reconverges after a stance switch) are skipped;
* :meth:`freeze` stops the fit for good (until :meth:`reset`).

Forgetting inflates the covariance along directions the motion does not excite; it is
capped at the prior's (scaled back, so it stays positive definite).

The prior theta = 0 with standard deviation ``prior`` acts as a ridge: a joint that
barely moves keeps a small friction estimate instead of an ill-conditioned one.
"""

from __future__ import annotations

import numpy as np

N_REGRESSORS = 2
"""Regressors per joint: sign(dq) (Coulomb) and dq (viscous)."""


class FrictionIdentifier:
    """Per-joint recursive least squares of Coulomb and viscous friction (vectorised).

    Parameters
    ----------
    n : int
        Number of joints.
    dt : float
        Sample period (s).
    memory_s : float
        Forgetting time constant (s): the forgetting factor is exp(-dt / memory_s).
    delay_s : float
        Lag (s) of the samples the fit consumes behind the newest one.
    prior : float
        Prior standard deviation of both coefficients (N m for c, N m s/rad for v).
    noise_nm : float
        Standard deviation (N m) of z^ about the friction model (observer chatter).
    """

    def __init__(self, n: int, dt: float, memory_s: float, delay_s: float,
                 prior: float, noise_nm: float) -> None:
        for name, value in (("dt", dt), ("memory_s", memory_s), ("prior", prior),
                            ("noise_nm", noise_nm)):
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"friction identifier {name} must be > 0, got {value}")
        if not (np.isfinite(delay_s) and delay_s >= 0.0):
            raise ValueError(f"friction identifier delay_s must be >= 0 s, got {delay_s}")
        self.n = int(n)
        self.lam = float(np.exp(-dt / memory_s))
        self.delay = round(delay_s / dt)
        self._p0 = (prior / noise_nm) ** 2
        self.reset()

    def reset(self) -> None:
        """Forget the fit (theta = 0, prior covariance) and the delayed samples."""
        k = N_REGRESSORS
        self.theta = np.zeros((self.n, k))
        # The symmetric 2 x 2 covariance per joint as three contiguous arrays (the hot
        # path works on them); ``cov`` assembles the (n, 2, 2) array.
        self._p00 = np.full(self.n, self._p0)
        self._p01 = np.zeros(self.n)
        self._p11 = np.full(self.n, self._p0)
        self.frozen = False
        size = self.delay + 1
        # Ring buffer of (dq, z) samples; the regressor is formed when a sample is fitted.
        self._dq = np.zeros((size, self.n))
        self._y = np.zeros((size, self.n))
        self._valid = np.zeros(size, dtype=bool)
        self._k = 0

    @property
    def cov(self) -> np.ndarray:
        """Covariance of theta per joint, shape (n, 2, 2), in units of ``noise_nm``^2."""
        return np.stack([np.stack([self._p00, self._p01], -1),
                         np.stack([self._p01, self._p11], -1)], -2)

    @staticmethod
    def regressor(dq: np.ndarray) -> np.ndarray:
        """phi per joint, shape (n, N_REGRESSORS), for velocities dq (rad/s)."""
        dq = np.asarray(dq, dtype=float)
        return np.stack([np.sign(dq), dq], axis=-1)

    def torque(self, dq: np.ndarray) -> np.ndarray:
        """Fitted friction part of the unknown torque (N m) at velocities dq (rad/s)."""
        th = self.theta
        return th[..., 0] * np.sign(dq) + th[..., 1] * dq

    def freeze(self) -> None:
        """Stop fitting (a fault is detected): theta stays as it is."""
        self.frozen = True

    def update(self, dq: np.ndarray, z: np.ndarray, valid: bool = True) -> None:
        """Store a sample and fit the one ``delay_s`` old.

        Parameters
        ----------
        dq : ndarray, shape (n,)
            Joint velocities (rad/s).
        z : ndarray, shape (n,)
            Unknown-torque estimate (N m) at the same instant.
        valid : bool
            False for a sample the fit must not use.
        """
        if self.frozen:
            return
        slot = self._k % (self.delay + 1)
        self._k += 1
        if self.delay > 0:
            # The slot holds the sample delay_s old: fit it, then overwrite it.
            fit = self._k > self.delay and bool(self._valid[slot])
            if fit:
                self._fit(self._dq[slot], self._y[slot])
            self._dq[slot] = dq
            self._y[slot] = z
            self._valid[slot] = valid
        elif valid:
            self._fit(np.asarray(dq, dtype=float), np.asarray(z, dtype=float))

    def _fit(self, dq: np.ndarray, y: np.ndarray) -> None:
        """One RLS step per joint (:func:`rls_step`)."""
        th = self.theta
        t0, t1, self._p00, self._p01, self._p11 = rls_step(
            th[:, 0], th[:, 1], self._p00, self._p01, self._p11, dq, y, self.lam, self._p0)
        th[:, 0] = t0
        th[:, 1] = t1


def rls_step(t0: np.ndarray, t1: np.ndarray, p00: np.ndarray, p01: np.ndarray,
             p11: np.ndarray, dq: np.ndarray, y: np.ndarray, lam: float,
             p0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One recursive-least-squares step per joint, written out for the symmetric 2 x 2
    covariance (element-wise: any shape, e.g. (7,) or (copies, 7)).

    Parameters
    ----------
    t0, t1 : ndarray
        Coulomb (N m) and viscous (N m s/rad) coefficients.
    p00, p01, p11 : ndarray
        The covariance's entries (units of the noise variance).
    dq, y : ndarray
        Velocity sample (rad/s) and unknown-torque sample (N m).
    lam : float
        Forgetting factor in (0, 1].
    p0 : float
        The prior's variance: the covariance is never let above it.

    Returns
    -------
    t0, t1, p00, p01, p11 : ndarray
        The updated coefficients and covariance entries.
    """
    # Per joint: K = P phi / (lam + phi' P phi); theta += K (y - phi' theta);
    # P = (P - K phi' P) / lam, with phi = [s, v] = [sign(dq), dq].
    s, v = np.sign(dq), dq
    q0 = p00 * s + p01 * v                       # P phi
    q1 = p01 * s + p11 * v
    denom = lam + (s * q0 + v * q1)
    g0, g1 = q0 / denom, q1 / denom
    err = y - (s * t0 + v * t1)
    t0 = t0 + g0 * err
    t1 = t1 + g1 * err
    n00 = (p00 - g0 * q0) / lam
    n01 = (p01 - g0 * q1) / lam
    n11 = (p11 - g1 * q1) / lam
    # Forgetting inflates P along directions the motion does not excite; never let the
    # fit be less certain than the prior (P scaled back, staying positive).
    scale = np.maximum(1.0, np.maximum(n00, n11) / p0)
    return t0, t1, n00 / scale, n01 / scale, n11 / scale
