"""Wearer-exoskeleton interaction through thigh and shank cuffs.

Each cuff is a translational spring-damper between the point of the wearer's limb
(where the intended joint angles put it) and the matching point of the exoskeleton
link (method notes section 5)::

    F = K (x_h - x_e) + B (x_h' - x_e')

Cuff points are expressed relative to the hip in the pelvis frame, so the force
depends on the leg's own joint angles only; it is the wearer's muscles that pull, so
the force acts between the pelvis and the cuffed link, as the joint torques
``tau = J(q)^T F`` on that leg's hip and knee. It is internal to the lumped
wearer-plus-exoskeleton body: it moves no ZMP by itself.

For a cuff at distance ``r`` from the hip this reduces, for small angles, to the
joint-space spring ``K r^2 (q_h - q)`` of the method notes.
"""

from __future__ import annotations

import math

import numpy as np

from exo_gym.joints import leg_indices
from exo_gym.model.builder import CUFF_FRACTION

CUFF_NAMES: tuple[str, ...] = ("thigh_r", "shank_r", "thigh_l", "shank_l")
"""Order of ``info["cuff_force_n"]``."""


class CuffModel:
    """Cuff forces and the joint torques they produce.

    Parameters
    ----------
    thigh_m, shank_m : float
        Segment lengths (m).
    stiffness_n_m : float
        Cuff stiffness K (N/m).
    damping_n_s_m : float
        Cuff damping B (N s/m).
    """

    def __init__(self, thigh_m: float, shank_m: float, stiffness_n_m: float,
                 damping_n_s_m: float) -> None:
        self.L = float(thigh_m)
        self.r_t = CUFF_FRACTION["thigh"] * thigh_m
        self.r_s = CUFF_FRACTION["shank"] * shank_m
        self.K = float(stiffness_n_m)
        self.B = float(damping_n_s_m)
        self._legs = [leg_indices("right")[:2], leg_indices("left")[:2]]
        self.force_n = np.zeros(4)
        self.force_xz = np.zeros((4, 2))
        self.torque = np.zeros(7)

    def _leg(self, hip: float, knee: float, dhip: float, dknee: float) -> tuple[float, ...]:
        """Cuff points, velocities and Jacobians of one leg (pelvis frame, x and z)."""
        sa, ca = math.sin(hip), math.cos(hip)
        sb, cb = math.sin(hip - knee), math.cos(hip - knee)
        db = dhip - dknee
        # Thigh cuff r_t (sin a, -cos a); shank cuff L (sin a, -cos a) + r_s (sin b, -cos b).
        rt, rs, L = self.r_t, self.r_s, self.L
        return (rt * sa, -rt * ca, rt * ca * dhip, rt * sa * dhip,
                L * sa + rs * sb, -L * ca - rs * cb,
                L * ca * dhip + rs * cb * db, L * sa * dhip + rs * sb * db,
                rt * ca, rt * sa,                      # d thigh cuff / d hip
                L * ca + rs * cb, L * sa + rs * sb,    # d shank cuff / d hip
                -rs * cb, -rs * sb)                    # d shank cuff / d knee

    def compute(self, q: np.ndarray, dq: np.ndarray, q_h: np.ndarray,
                dq_h: np.ndarray) -> np.ndarray:
        """Joint torques (N m), shape (7,), from the cuffs; updates :attr:`force_n`.

        Parameters
        ----------
        q, dq : ndarray, shape (7,)
            Exoskeleton joint positions (rad) and velocities (rad/s).
        q_h, dq_h : ndarray, shape (7,)
            Wearer's intended joint positions and velocities.
        """
        K, B = self.K, self.B
        tau = self.torque
        tau[:] = 0.0
        # Python floats: four legs' worth of scalar trigonometry is cheaper than numpy.
        qe, dqe, qh, dqh = q.tolist(), dq.tolist(), q_h.tolist(), dq_h.tolist()
        f = self.force_xz
        leg = self._leg
        for row, (ih, ik) in zip((0, 2), self._legs, strict=True):
            e = leg(qe[ih], qe[ik], dqe[ih], dqe[ik])
            h = leg(qh[ih], qh[ik], dqh[ih], dqh[ik])
            ftx = K * (h[0] - e[0]) + B * (h[2] - e[2])
            ftz = K * (h[1] - e[1]) + B * (h[3] - e[3])
            fsx = K * (h[4] - e[4]) + B * (h[6] - e[6])
            fsz = K * (h[5] - e[5]) + B * (h[7] - e[7])
            tau[ih] = e[8] * ftx + e[9] * ftz + e[10] * fsx + e[11] * fsz
            tau[ik] = e[12] * fsx + e[13] * fsz
            f[row, 0], f[row, 1], f[row + 1, 0], f[row + 1, 1] = ftx, ftz, fsx, fsz
        np.hypot(f[:, 0], f[:, 1], out=self.force_n)
        return tau

    def reset(self) -> None:
        """Zero the stored forces."""
        self.force_n[:] = 0.0
        self.force_xz[:] = 0.0
        self.torque[:] = 0.0
