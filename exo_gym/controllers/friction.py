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
        self.cov = np.tile(self._p0 * np.eye(k), (self.n, 1, 1))
        self.frozen = False
        size = self.delay + 1
        self._phi = np.zeros((size, self.n, N_REGRESSORS))
        self._y = np.zeros((size, self.n))
        self._valid = np.zeros(size, dtype=bool)
        self._k = 0

    @staticmethod
    def regressor(dq: np.ndarray) -> np.ndarray:
        """phi per joint, shape (n, N_REGRESSORS), for velocities dq (rad/s)."""
        dq = np.asarray(dq, dtype=float)
        return np.stack([np.sign(dq), dq], axis=-1)

    def torque(self, dq: np.ndarray) -> np.ndarray:
        """Fitted friction part of the unknown torque (N m) at velocities dq (rad/s)."""
        return np.einsum("ij,ij->i", self.regressor(dq), self.theta)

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
        old_phi, old_y, old_valid = (self._phi[slot].copy(), self._y[slot].copy(),
                                     bool(self._valid[slot]))
        self._phi[slot] = self.regressor(dq)
        self._y[slot] = z
        self._valid[slot] = valid
        if self.delay > 0:
            if self._k <= self.delay or not old_valid:
                return
            phi, y = old_phi, old_y
        else:
            if not valid:
                return
            phi, y = self._phi[slot], self._y[slot]
        # Per joint: K = P phi / (lam + phi' P phi); theta += K (y - phi' theta);
        # P = (P - K phi' P) / lam.
        p_phi = np.einsum("ijk,ik->ij", self.cov, phi)
        denom = self.lam + np.einsum("ij,ij->i", phi, p_phi)
        gain = p_phi / denom[:, None]
        err = y - np.einsum("ij,ij->i", phi, self.theta)
        self.theta = self.theta + gain * err[:, None]
        cov = (self.cov - np.einsum("ij,ik->ijk", gain, p_phi)) / self.lam
        # Forgetting inflates P along directions the motion does not excite; never let
        # the fit be less certain than the prior (P scaled back, staying positive).
        scale = np.maximum(1.0, np.max(np.diagonal(cov, axis1=1, axis2=2), axis=1) / self._p0)
        self.cov = cov / scale[:, None, None]
