"""Joint curves of the walking pattern from a hip path, with exact phase derivatives.

The pattern (see :mod:`exo_gym.gait.design` for how its parameters are chosen):

* Hip path relative to the stance ankle's ground projection, half-phase ``s = 2 phi mod 1``:
  ``X(s) = S s + x~(s)``, ``Z(s) = z~(s)`` with ``x~``, ``z~`` periodic Fourier series in
  ``s``. Re-expressed relative to the next stance ankle (``S`` ahead) the path continues
  with every derivative, so nothing jumps at a stance switch.
* Right leg, phase ``[0, 0.6]`` (stance, then trailing double support with the foot
  still flat where it was): exact two-link inverse kinematics of ``X(2 phi), Z(2 phi)``,
  knee bending forward; ankle = shank pitch (foot flat); hip = pelvis pitch - thigh pitch.
* Right leg, swing ``[0.6, 1]``: the ankle follows a planned path relative to the stance
  ankle, ``x_f = S (2 m(u) - 1)``, ``z_f = H b(u)`` (``u`` = swing fraction, ``m`` the
  smootherstep, ``b = 64 u^3 (1 - u)^3``): at rest on the ground at both ends to second
  order, so lift-off (where the trailing foot stood still) and landing (where the stance
  starts) join C2 and the landing speed is zero. Hip and knee from the same inverse
  kinematics; foot pitch ``-A b(u)`` (toes up), ankle = shank pitch - foot pitch.
* Left leg = right leg half a stride later; pelvis pitch = the half-stride-periodic part of
  the normative tilt (mean removed).

Angles in rad, lengths in m, derivatives per stride (``d/dphi``); divide by the stride
time (s) and its square for time derivatives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exo_gym.gait.normative import even_part, fourier_basis, normative_fit
from exo_gym.joints import JOINT_INDEX, N_JOINTS, leg_indices

TRAIL_END = 0.6
"""Phase at which the trailing foot lifts off (end of the contralateral double support)."""
SWING = 1.0 - TRAIL_END
"""Swing duration (fraction of a stride)."""

# Quintic Hermite on [0, 1]: rows = (p0, v0, a0, p1, v1, a1), columns = u^0..u^5.
_HERMITE = np.array([
    [1.0, 0.0, 0.0, -10.0, 15.0, -6.0],
    [0.0, 1.0, 0.0, -6.0, 8.0, -3.0],
    [0.0, 0.0, 0.5, -1.5, 1.5, -0.5],
    [0.0, 0.0, 0.0, 10.0, -15.0, 6.0],
    [0.0, 0.0, 0.0, -4.0, 7.0, -3.0],
    [0.0, 0.0, 0.0, 0.5, -1.0, 0.5],
])


def hermite_coefficients(ends: np.ndarray, width: float) -> np.ndarray:
    """Monomial coefficients in ``u`` of the quintic matching two end states.

    Parameters
    ----------
    ends : ndarray, shape (..., 6)
        ``(p0, v0, a0, p1, v1, a1)``: value, first and second derivative with respect to
        the outer variable at ``u = 0`` and ``u = 1``.
    width : float
        Interval length in the outer variable (``u = (x - x0) / width``).

    Returns
    -------
    ndarray, shape (..., 6)
        Coefficients of ``u^0 .. u^5``.
    """
    scale = np.array([1.0, width, width**2, 1.0, width, width**2])
    return (np.asarray(ends) * scale) @ _HERMITE


def bump(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``b(u) = 64 u^3 (1 - u)^3`` (peak 1 at u = 0.5) and its u-derivatives."""
    v = u * (1.0 - u)
    b = 64.0 * v**3
    db = 192.0 * v * v * (1.0 - 2.0 * u)
    ddb = 384.0 * v * (1.0 - 2.0 * u) ** 2 - 384.0 * v * v
    return b, db, ddb


@dataclass(frozen=True)
class Lengths:
    """Leg geometry (m): thigh, shank, ankle height, heel behind / toe ahead of the ankle."""

    thigh: float
    shank: float
    ankle_height: float
    heel: float
    toe: float


@dataclass(frozen=True)
class Pattern:
    """Parameters of one walking pattern.

    Attributes
    ----------
    lengths : Lengths
        Leg geometry.
    step : float
        Step length ``S`` (m).
    hip_x, hip_z : ndarray
        Fourier coefficients (in ``s``) of ``x~`` and ``z~`` (m).
    harmonics : int
        Harmonics of the normative fit (pelvis pitch).
    foot_lift : float
        Peak sole lift of the swing foot (m).
    toe_up : float
        Peak toe-up foot pitch in swing (rad).
    """

    lengths: Lengths
    step: float
    hip_x: np.ndarray
    hip_z: np.ndarray
    harmonics: int
    foot_lift: float
    toe_up: float


def normative_parts(harmonics: int) -> dict[str, np.ndarray]:
    """Pelvis pitch, normative hip (model zero) and knee coefficients (rad)."""
    c = normative_fit(harmonics).coefficients
    tilt = c["pelvis_anterior_tilt"]
    pel = even_part(tilt)
    pel[0] = 0.0
    hip = c["hip_flexion"].copy()
    hip[0] -= tilt[0]
    return {"pelvis": pel, "hip": hip, "knee": c["knee_flexion"].copy(),
            "ankle": c["ankle_dorsiflexion"].copy()}


def _series(coef: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    k = (coef.size - 1) // 2
    return tuple(fourier_basis(x, k, o) @ coef for o in range(3))  # type: ignore[return-value]


def hip_path(p: Pattern, s: np.ndarray) -> tuple[np.ndarray, ...]:
    """``X, X', X'', Z, Z', Z''`` (m, per half-stride ``s``) at half-phases ``s`` (any real)."""
    x, dx, ddx = _series(p.hip_x, s)
    z, dz, ddz = _series(p.hip_z, s)
    return x + p.step * s, dx + p.step, ddx, z, dz, ddz


def leg_ik(p: Pattern, s: np.ndarray) -> dict[str, np.ndarray]:
    """Flat-foot two-link inverse kinematics along the hip path.

    Parameters
    ----------
    p : Pattern
        The pattern.
    s : ndarray, shape (N,)
        Half-phases relative to this leg's stance start (0 to 1.2 in use).

    Returns
    -------
    dict
        See :func:`two_link`; derivatives per stride (``d/dphi = 2 d/ds``).
    """
    X, dX, ddX, Z, dZ, ddZ = hip_path(p, s)
    return two_link(p.lengths, X, 2.0 * dX, 4.0 * ddX, Z - p.lengths.ankle_height, 2.0 * dZ,
                    4.0 * ddZ)


def two_link(L: Lengths, x: np.ndarray, dx: np.ndarray, ddx: np.ndarray, z: np.ndarray,
             dz: np.ndarray, ddz: np.ndarray) -> dict[str, np.ndarray]:
    """Thigh and shank pitches placing the hip at ``(x, z)`` from the ankle joint, knee forward.

    Parameters
    ----------
    L : Lengths
        Leg geometry.
    x, dx, ddx, z, dz, ddz : ndarray, shape (N,)
        Hip minus ankle joint position (m) and its first two derivatives (any time unit).

    Returns
    -------
    dict
        ``shank``, ``thigh`` (pitches, rad) with ``d_`` and ``dd_`` derivatives in the
        same unit, ``cos_knee`` (> 1 means out of reach; the angles are then those of a
        straight leg).
    """
    d2 = x * x + z * z
    cos_k = (d2 - L.thigh**2 - L.shank**2) / (2.0 * L.thigh * L.shank)
    k = np.arccos(np.clip(cos_k, -1.0, 1.0))
    beta = np.arctan2(x, z)
    gamma = np.arctan2(L.thigh * np.sin(k), L.shank + L.thigh * np.cos(k))
    ts = beta + gamma
    tt = ts - k
    # Velocities: J (ts', tt') = (x', z'), J = [[Ls c_s, Lt c_t], [-Ls s_s, -Lt s_t]];
    # det J = Ls Lt sin(ts - tt).
    cs, ss, ct, st = np.cos(ts), np.sin(ts), np.cos(tt), np.sin(tt)
    det = L.shank * L.thigh * np.sin(k)

    def solve(bx: np.ndarray, bz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return ((-L.thigh * st * bx - L.thigh * ct * bz) / det,
                (L.shank * ss * bx + L.shank * cs * bz) / det)

    # A straight (or out-of-reach) leg has det = 0: its rates come back infinite, which the
    # design's reach penalty rejects.
    with np.errstate(divide="ignore", invalid="ignore"):
        dts, dtt = solve(dx, dz)
        # J (ts'', tt'') = a - J' (ts', tt'), with J'(ts', tt') = -(Ls s_s ts'^2 +
        # Lt s_t tt'^2, Ls c_s ts'^2 + Lt c_t tt'^2).
        qx = ddx + L.shank * ss * dts**2 + L.thigh * st * dtt**2
        qz = ddz + L.shank * cs * dts**2 + L.thigh * ct * dtt**2
        ddts, ddtt = solve(qx, qz)
    return {"shank": ts, "d_shank": dts, "dd_shank": ddts,
            "thigh": tt, "d_thigh": dtt, "dd_thigh": ddtt, "cos_knee": cos_k}


def smootherstep(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``10 x^3 - 15 x^4 + 6 x^5`` on [0, 1] (clipped outside) and its x-derivatives."""
    x = np.clip(x, 0.0, 1.0)
    return (x**3 * (10.0 - 15.0 * x + 6.0 * x * x), 30.0 * x * x * (1.0 - x) ** 2,
            60.0 * x * (1.0 - x) * (1.0 - 2.0 * x))


class RightLeg:
    """Right-leg joint curves of a pattern (hip, knee, ankle and phase derivatives).

    Parameters
    ----------
    p : Pattern
        The pattern.
    """

    def __init__(self, p: Pattern) -> None:
        self.p = p
        self.pelvis = normative_parts(p.harmonics)["pelvis"]

    def _stance(self, phi: np.ndarray) -> list[np.ndarray]:
        """(value, d, dd) each shaped (3, N) (hip, knee, ankle), stance and trailing branch."""
        ik = leg_ik(self.p, 2.0 * phi)
        P = _series(self.pelvis, phi)
        out = []
        for o, pre in enumerate(("", "d_", "dd_")):
            ts, tt = ik[f"{pre}shank"], ik[f"{pre}thigh"]
            out.append(np.stack([P[o] - tt, ts - tt, ts]))
        return out

    def _swing(self, phi: np.ndarray) -> list[np.ndarray]:
        """(value, d, dd) each (3, N) in swing: inverse kinematics to the planned foot."""
        p, L = self.p, self.p.lengths
        u = (phi - TRAIL_END) / SWING
        # Hip relative to the contralateral (stance) ankle, half-phase s = 2 (phi - 0.5).
        X, dX, ddX, Z, dZ, ddZ = hip_path(p, 2.0 * (phi - 0.5))
        m, dm, ddm = smootherstep(u)
        b, db, ddb = bump(u)
        fx = (-1.0 + 2.0 * m) * p.step, 2.0 * p.step * dm / SWING, 2.0 * p.step * ddm / SWING**2
        fz = p.foot_lift * b, p.foot_lift * db / SWING, p.foot_lift * ddb / SWING**2
        ik = two_link(L, X - fx[0], 2.0 * dX - fx[1], 4.0 * ddX - fx[2],
                      Z - L.ankle_height - fz[0], 2.0 * dZ - fz[1], 4.0 * ddZ - fz[2])
        P = _series(self.pelvis, phi)
        foot = (-p.toe_up * b, -p.toe_up * db / SWING, -p.toe_up * ddb / SWING**2)
        out = []
        for o, pre in enumerate(("", "d_", "dd_")):
            ts, tt = ik[f"{pre}shank"], ik[f"{pre}thigh"]
            out.append(np.stack([P[o] - tt, ts - tt, ts - foot[o]]))
        return out

    def evaluate(self, phase: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Hip, knee, ankle (rows) and phase derivatives at ``phase``; each (3, N)."""
        phi = np.mod(np.asarray(phase, dtype=float).ravel(), 1.0)
        out = [np.empty((3, phi.size)) for _ in range(3)]
        st = phi <= TRAIL_END
        for mask, fn in ((st, self._stance), (~st, self._swing)):
            if mask.any():
                for o, v in enumerate(fn(phi[mask])):
                    out[o][:, mask] = v
        return out[0], out[1], out[2]


def joint_curves(leg: RightLeg, waist: np.ndarray, phase: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All 7 joints (canonical order) and phase derivatives; each (N, 7).

    Parameters
    ----------
    leg : RightLeg
        Right-leg curves (the left leg is them half a stride later).
    waist : ndarray
        Waist Fourier coefficients (rad).
    phase : ndarray, shape (N,)
        Gait phases.
    """
    phi = np.asarray(phase, dtype=float).ravel()
    out = [np.zeros((phi.size, N_JOINTS)) for _ in range(3)]
    for side, shift in (("right", 0.0), ("left", 0.5)):
        vals = leg.evaluate(phi + shift)
        for o in range(3):
            out[o][:, list(leg_indices(side))] = vals[o].T  # type: ignore[arg-type]
    w = _series(np.asarray(waist, dtype=float), phi)
    for o in range(3):
        out[o][:, JOINT_INDEX["waist"]] = w[o]
    return out[0], out[1], out[2]


__all__ = ["SWING", "TRAIL_END", "Lengths", "Pattern", "RightLeg", "bump", "hermite_coefficients",
           "hip_path", "joint_curves", "leg_ik", "normative_parts", "smootherstep", "two_link"]
