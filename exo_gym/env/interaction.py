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

from typing import Any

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
        self._hips = np.array([self._legs[0][0], self._legs[1][0]])
        self._knees = np.array([self._legs[0][1], self._legs[1][1]])
        self.force_n = np.zeros(4)
        self.force_xz = np.zeros((4, 2))
        self.torque = np.zeros(7)

    def compute(self, q: np.ndarray, dq: np.ndarray, q_h: np.ndarray,
                dq_h: np.ndarray) -> np.ndarray:
        """Joint torques (N m), shape (7,), from the cuffs; updates :attr:`force_n`.

        Parameters
        ----------
        q, dq : ndarray, shape (7,)
            Exoskeleton joint positions (rad) and velocities (rad/s).
        q_h, dq_h : ndarray, shape (7,)
            Wearer's intended joint positions and velocities.

        Returns
        -------
        ndarray, shape (7,)
            The model's torque buffer (overwritten by the next call).
        """
        tau = self.torque
        # Python floats for the arithmetic (cheaper than numpy on a few values); the
        # sines and cosines of the eight angles by numpy, as compute_many takes them.
        qe, dqe, qh, dqh = q.tolist(), dq.tolist(), q_h.tolist(), dq_h.tolist()
        t = [0.0] * 7
        fs: list[float] = []
        ang: list[float] = []
        for ih, ik in self._legs:
            ang += (qh[ih], qh[ih] - qh[ik], qe[ih], qe[ih] - qe[ik])
        a = np.array(ang)
        sins, coss = np.sin(a).tolist(), np.cos(a).tolist()
        for leg, (ih, ik) in enumerate(self._legs):
            j = 4 * leg
            da_h = dqh[ih]
            db_h = da_h - dqh[ik]
            sah, sbh, sa, sb = sins[j:j + 4]
            cah, cbh, ca, cb = coss[j:j + 4]
            da_e = dqe[ih]
            db_e = da_e - dqe[ik]
            ftx, ftz, fsx, fsz, t[ih], t[ik] = self._leg(sah, cah, sbh, cbh, sa, ca, sb, cb,
                                                         da_h, db_h, da_e, db_e)
            fs += (ftx, ftz, fsx, fsz)
        tau[:] = t
        f = self.force_xz
        f.flat[:] = fs
        np.hypot(f[:, 0], f[:, 1], out=self.force_n)
        return tau

    def compute_many(self, q: np.ndarray, dq: np.ndarray, q_h: np.ndarray,
                     dq_h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`compute` for ``n`` states at once, row by row the same bits.

        Parameters
        ----------
        q, dq : ndarray, shape (n, 7)
            Exoskeleton joint positions (rad) and velocities (rad/s), one row per state.
        q_h, dq_h : ndarray, shape (n, 7) or (7,)
            Wearer's intended joint positions and velocities: one row per state, or one
            row shared by every state (its sines and cosines are then taken once).

        Returns
        -------
        torque : ndarray, shape (n, 7)
            Joint torques (N m).
        force_n : ndarray, shape (n, 4)
            Cuff force magnitudes (N), :data:`CUFF_NAMES` order.
        """
        ih, ik = self._hips, self._knees
        # Legs by copies, (2, n): the copies axis innermost, so that each operation is one
        # long numpy loop; a shared wearer row is (2, 1) and broadcasts. The angles are
        # those of compute, through numpy's sin and cos (elementwise the same values).
        qt, dqt = q.T, dq.T
        if np.ndim(q_h) == 1:
            qht, dqht = q_h[:, None], dq_h[:, None]
        else:
            qht, dqht = q_h.T, dq_h.T
        a_h, a_e = qht[ih], qt[ih]
        ang_h = np.stack((a_h, a_h - qht[ik]))
        ang_e = np.stack((a_e, a_e - qt[ik]))
        (sah, sbh), (cah, cbh) = np.sin(ang_h), np.cos(ang_h)
        (sa, sb), (ca, cb) = np.sin(ang_e), np.cos(ang_e)
        da_h, da_e = dqht[ih], dqt[ih]
        ftx, ftz, fsx, fsz, t_hip, t_knee = self._leg(
            sah, cah, sbh, cbh, sa, ca, sb, cb, da_h, da_h - dqht[ik], da_e,
            da_e - dqt[ik])
        tau = np.zeros((q.shape[1], q.shape[0]))
        tau[ih] = t_hip
        tau[ik] = t_knee
        force = np.empty((4, q.shape[0]))
        force[0::2] = np.hypot(ftx, ftz)   # thigh_r, thigh_l
        force[1::2] = np.hypot(fsx, fsz)   # shank_r, shank_l
        return tau.T, force.T

    def _leg(self, sah: Any, cah: Any, sbh: Any, cbh: Any, sa: Any, ca: Any, sb: Any,
             cb: Any, da_h: Any, db_h: Any, da_e: Any, db_e: Any) -> tuple[Any, ...]:
        """One leg's cuff forces and joint torques, on floats or on arrays alike.

        Thigh cuff r_t (sin a, -cos a), shank cuff L (sin a, -cos a) + r_s (sin b,
        -cos b), a the hip angle and b = hip - knee; ``s``/``c`` the sines and cosines
        of a and b, ``h`` the wearer's, unsuffixed the exoskeleton's, ``d`` their rates.

        Returns
        -------
        tuple
            Thigh force (x, z), shank force (x, z) in N; hip and knee torque in N m
            (tau = J^T F, the Jacobians of the thigh cuff and the shank cuff).
        """
        K, B = self.K, self.B
        rt, rs, L = self.r_t, self.r_s, self.L
        # The products that recur are formed once; each is the same operation on the same
        # operands wherever it recurs ((-x) * y is exactly -(x * y); (-a) - (-b) is
        # exactly b - a), so the values are those of the written-out formulas.
        rt_sah, rt_sa, rt_cah, rt_ca = rt * sah, rt * sa, rt * cah, rt * ca
        l_sah, rs_sbh, l_sa, rs_sb = L * sah, rs * sbh, L * sa, rs * sb
        l_cah, rs_cbh, l_ca, rs_cb = L * cah, rs * cbh, L * ca, rs * cb
        arm_x = l_sa + rs_sb          # shank cuff x (exoskeleton)
        arm_z = l_ca + rs_cb          # minus shank cuff z (exoskeleton)
        ftx = K * (rt_sah - rt_sa) + B * (rt_cah * da_h - rt_ca * da_e)
        ftz = K * (rt_ca - rt_cah) + B * (rt_sah * da_h - rt_sa * da_e)
        fsx = (K * ((l_sah + rs_sbh) - arm_x)
               + B * ((l_cah * da_h + rs_cbh * db_h) - (l_ca * da_e + rs_cb * db_e)))
        fsz = (K * ((-L * cah - rs_cbh) - (-L * ca - rs_cb))
               + B * ((l_sah * da_h + rs_sbh * db_h) - (l_sa * da_e + rs_sb * db_e)))
        t_hip = rt_ca * ftx + rt_sa * ftz + arm_z * fsx + arm_x * fsz
        t_knee = (-rs * cb) * fsx + (-rs * sb) * fsz
        return ftx, ftz, fsx, fsz, t_hip, t_knee

    def reset(self) -> None:
        """Zero the stored forces."""
        self.force_n[:] = 0.0
        self.force_xz[:] = 0.0
        self.torque[:] = 0.0
