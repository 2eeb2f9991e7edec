"""Reward terms of ``ExoFault-v0``; each is reported as ``info["reward_<term>"]``.

With e the true tracking error (rad), m the ZMP margin (m), u the commanded torque
(N m) with limits u_max, and F the cuff force magnitudes (N)::

    tracking    =  w_tracking    * exp(-mean(e^2) / (0.05 rad)^2)          in [0, w]
    zmp         =  w_zmp         * clip(m / 0.05 m, -1, 1)                 in [-w, w]
    effort      = -w_effort      * mean((u / u_max)^2)                     in [-w, 0]
    interaction = -w_interaction * min(mean(F) / 100 N, 1)                 in [-w, 0]

The reward is their sum; all terms are bounded so no one of them swamps the others.
"""

from __future__ import annotations

import math

import numpy as np

TRACKING_SCALE_RAD = 0.05
ZMP_SCALE_M = 0.05
FORCE_SCALE_N = 100.0


class RewardTerms:
    """Compute the weighted reward terms.

    Parameters
    ----------
    w_tracking, w_zmp, w_effort, w_interaction : float
        Weights (>= 0).
    torque_limits : ndarray, shape (7,)
        Torque limits (N m) normalising the effort term.
    """

    names = ("tracking", "zmp", "effort", "interaction")

    def __init__(self, w_tracking: float, w_zmp: float, w_effort: float, w_interaction: float,
                 torque_limits: np.ndarray) -> None:
        self.w = (float(w_tracking), float(w_zmp), float(w_effort), float(w_interaction))
        self.inv_lim = 1.0 / np.asarray(torque_limits, dtype=float)

    def compute(self, err_rad: np.ndarray, margin_m: float, torque_nm: np.ndarray,
                cuff_force_n: np.ndarray) -> dict[str, float]:
        """Reward terms for one step.

        Parameters
        ----------
        err_rad : ndarray, shape (7,)
            True joint position minus reference (rad).
        margin_m : float
            ZMP stability margin (m).
        torque_nm : ndarray, shape (7,)
            Commanded torque (N m).
        cuff_force_n : ndarray, shape (4,)
            Cuff force magnitudes (N).

        Returns
        -------
        dict
            ``{"tracking", "zmp", "effort", "interaction"}`` floats that sum to the reward.
        """
        wt, wz, we, wi = self.w
        # Sums of squares by numpy's reduction (in order, for seven terms), not by BLAS
        # (whose summation order is its own): :meth:`compute_many` gives the same bits.
        mse = float((err_rad * err_rad).sum()) / err_rad.size
        u = torque_nm * self.inv_lim
        f = cuff_force_n.tolist()
        return {
            "tracking": wt * math.exp(-mse / TRACKING_SCALE_RAD**2),
            "zmp": wz * min(1.0, max(-1.0, margin_m / ZMP_SCALE_M)),
            "effort": -we * float((u * u).sum()) / u.size,
            "interaction": -wi * min(sum(f) / (len(f) * FORCE_SCALE_N), 1.0),
        }

    def compute_many(self, err_rad: np.ndarray, margin_m: np.ndarray, torque_nm: np.ndarray,
                     cuff_force_n: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`compute` for ``n`` steps at once, row by row the same bits.

        Parameters
        ----------
        err_rad : ndarray, shape (n, 7)
            Tracking errors (rad).
        margin_m : ndarray, shape (n,)
            ZMP margins (m); finite or -inf.
        torque_nm : ndarray, shape (n, 7)
            Commanded torques (N m).
        cuff_force_n : ndarray, shape (n, 4)
            Cuff force magnitudes (N).

        Returns
        -------
        dict
            The four terms, each shape (n,).
        """
        wt, wz, we, wi = self.w
        n_j = err_rad.shape[1]
        mse = (err_rad * err_rad).sum(axis=1) / n_j
        scale = TRACKING_SCALE_RAD**2
        # math.exp, as compute uses (numpy's exp may differ from it in the last bit).
        tracking = wt * np.fromiter(map(math.exp, (-mse / scale).tolist()), float, mse.size)
        u = torque_nm * self.inv_lim
        # Python's sum in compute adds the forces one after the other.
        cols = cuff_force_n.T
        total = cols[0].copy()
        for c in cols[1:]:
            total += c
        f = total / (cuff_force_n.shape[1] * FORCE_SCALE_N)
        return {
            "tracking": tracking,
            "zmp": wz * np.minimum(1.0, np.maximum(-1.0, margin_m / ZMP_SCALE_M)),
            "effort": -we * (u * u).sum(axis=1) / n_j,
            "interaction": -wi * np.minimum(f, 1.0),
        }
