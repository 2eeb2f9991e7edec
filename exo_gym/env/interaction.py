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
        self._legs = [np.array(leg_indices("right")[:2]), np.array(leg_indices("left")[:2])]
        self.force_n = np.zeros(4)
        self.force_xz = np.zeros((4, 2))
        self.torque = np.zeros(7)

    def _points(self, hip: np.ndarray, knee: np.ndarray, dhip: np.ndarray,
                dknee: np.ndarray) -> tuple[np.ndarray, ...]:
        """Cuff points, velocities and Jacobians; inputs shape (2,) = (right, left)."""
        a, b = hip, hip - knee
        sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
        da, db = dhip, dhip - dknee
        # Thigh cuff r_t (sin a, -cos a); shank cuff L (sin a, -cos a) + r_s (sin b, -cos b).
        p_t = self.r_t * np.stack([sa, -ca], -1)
        v_t = self.r_t * np.stack([ca, sa], -1) * da[:, None]
        p_s = self.L * np.stack([sa, -ca], -1) + self.r_s * np.stack([sb, -cb], -1)
        v_s = (self.L * np.stack([ca, sa], -1) * da[:, None]
               + self.r_s * np.stack([cb, sb], -1) * db[:, None])
        # d p_s / d hip = L (ca, sa) + r_s (cb, sb);  d p_s / d knee = -r_s (cb, sb)
        j_t_hip = self.r_t * np.stack([ca, sa], -1)
        j_s_hip = self.L * np.stack([ca, sa], -1) + self.r_s * np.stack([cb, sb], -1)
        j_s_knee = -self.r_s * np.stack([cb, sb], -1)
        return p_t, v_t, p_s, v_s, j_t_hip, j_s_hip, j_s_knee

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
        ir, il = self._legs
        hip_i = np.array([ir[0], il[0]])
        knee_i = np.array([ir[1], il[1]])
        pe = self._points(q[hip_i], q[knee_i], dq[hip_i], dq[knee_i])
        ph = self._points(q_h[hip_i], q_h[knee_i], dq_h[hip_i], dq_h[knee_i])
        f_t = self.K * (ph[0] - pe[0]) + self.B * (ph[1] - pe[1])
        f_s = self.K * (ph[2] - pe[2]) + self.B * (ph[3] - pe[3])
        j_t_hip, j_s_hip, j_s_knee = pe[4], pe[5], pe[6]
        tau = self.torque
        tau[:] = 0.0
        tau[hip_i] = np.sum(j_t_hip * f_t, -1) + np.sum(j_s_hip * f_s, -1)
        tau[knee_i] = np.sum(j_s_knee * f_s, -1)
        self.force_xz[0], self.force_xz[1] = f_t[0], f_s[0]
        self.force_xz[2], self.force_xz[3] = f_t[1], f_s[1]
        self.force_n[:] = np.hypot(self.force_xz[:, 0], self.force_xz[:, 1])
        return tau

    def reset(self) -> None:
        """Zero the stored forces."""
        self.force_n[:] = 0.0
        self.force_xz[:] = 0.0
        self.torque[:] = 0.0
