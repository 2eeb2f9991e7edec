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
        q, dq, q_h, dq_h : ndarray, shape (n, 7)
            As for :meth:`compute`, one row per state.

        Returns
        -------
        torque : ndarray, shape (n, 7)
            Joint torques (N m).
        force_n : ndarray, shape (n, 4)
            Cuff force magnitudes (N), :data:`CUFF_NAMES` order.
        """
        n = q.shape[0]
        tau = np.zeros((n, 7))
        fxz = np.empty((n, 4, 2))

        # The angles in compute's order, (n, 8): numpy's sin and cos of the same values.
        ang = np.empty((n, 8))
        for leg, (ih, ik) in enumerate(self._legs):
            j = 4 * leg
            ang[:, j] = q_h[:, ih]
            ang[:, j + 1] = q_h[:, ih] - q_h[:, ik]
            ang[:, j + 2] = q[:, ih]
            ang[:, j + 3] = q[:, ih] - q[:, ik]
        sins, coss = np.sin(ang), np.cos(ang)
        for leg, (ih, ik) in enumerate(self._legs):
            j = 4 * leg
            da_h = dq_h[:, ih]
            db_h = da_h - dq_h[:, ik]
            sah, sbh, sa, sb = (sins[:, j + c] for c in range(4))
            cah, cbh, ca, cb = (coss[:, j + c] for c in range(4))
            da_e = dq[:, ih]
            db_e = da_e - dq[:, ik]
            ftx, ftz, fsx, fsz, tau[:, ih], tau[:, ik] = self._leg(
                sah, cah, sbh, cbh, sa, ca, sb, cb, da_h, db_h, da_e, db_e)
            fxz[:, 2 * leg, 0], fxz[:, 2 * leg, 1] = ftx, ftz
            fxz[:, 2 * leg + 1, 0], fxz[:, 2 * leg + 1, 1] = fsx, fsz
        return tau, np.hypot(fxz[:, :, 0], fxz[:, :, 1])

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
        ftx = K * (rt * sah - rt * sa) + B * (rt * cah * da_h - rt * ca * da_e)
        ftz = K * (-rt * cah - -rt * ca) + B * (rt * sah * da_h - rt * sa * da_e)
        fsx = (K * ((L * sah + rs * sbh) - (L * sa + rs * sb))
               + B * ((L * cah * da_h + rs * cbh * db_h) - (L * ca * da_e + rs * cb * db_e)))
        fsz = (K * ((-L * cah - rs * cbh) - (-L * ca - rs * cb))
               + B * ((L * sah * da_h + rs * sbh * db_h) - (L * sa * da_e + rs * sb * db_e)))
        t_hip = ((rt * ca) * ftx + (rt * sa) * ftz + (L * ca + rs * cb) * fsx
                 + (L * sa + rs * sb) * fsz)
        t_knee = (-rs * cb) * fsx + (-rs * sb) * fsz
        return ftx, ftz, fsx, fsz, t_hip, t_knee

    def reset(self) -> None:
        """Zero the stored forces."""
        self.force_n[:] = 0.0
        self.force_xz[:] = 0.0
        self.torque[:] = 0.0
