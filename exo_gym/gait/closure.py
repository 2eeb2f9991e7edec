"""Kinematic closure of the gait reference: small hip and knee corrections (cached).

Replaying normative hips and knees on a flat, pinned stance foot does not close: with
the foot flat, the trailing leg at contralateral heel strike (phase 0.5) holds the hip
about 15 % of leg length lower than the leading leg does, so the landing foot would end
up under the ground. This module finds smooth periodic corrections ``dh(phi)``,
``dk(phi)`` (low-order Fourier, the same for both legs) that depart as little as possible
from the normative curves subject to:

* the swing foot lands flat with its sole on the ground at phase 0.5 (equality);
* swing sole (heel and toe) never below the ground, and at least
  :data:`CLEARANCE_MIN_LEG` leg lengths above it through mid-swing;
* knee never hyperextended (>= 0), ankle inside ``RANGE_DEG`` with a margin;
* small landing velocity (a penalty).

Model angles (rad): pelvis pitch ``P`` = the half-stride-periodic (even-harmonic) part of
the normative tilt minus its mean; hip = normative hip - mean tilt + dh; knee = normative
knee + dk; the stance ankle follows from the flat foot, ``ankle = P - hip + knee`` (the
shank pitch); in swing the foot pitch is blended by a smootherstep window :func:`window`
from flat (at lift-off) to the normative foot pitch and back to flat before landing.

Every length scales with body height, so the solution depends on length ratios only and
is cached on them. Lengths below are in leg lengths (thigh + shank = 1).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize

from exo_gym.gait.normative import even_part, fourier_basis, normative_fit, pad
from exo_gym.joints import RANGE_DEG

CORRECTION_HARMONICS = 6
"""Harmonics of the hip and knee corrections (capped at the normative fit's)."""
RISE = 0.10
"""Swing foot-pitch window: rise after lift-off (fraction of a stride)."""
FALL = 0.15
"""Swing foot-pitch window: return to flat before landing (fraction of a stride)."""
CLEARANCE_MIN_LEG = 0.025
"""Least sole height in mid-swing (leg lengths; 2.1 cm for a 1.75 m subject)."""
MID_SWING = (0.1, 0.3)
"""Phases after the swing foot's lift-off where the clearance bound holds (stride)."""
SOLE_MARGIN_LEG = 0.002
"""Sole height bound in swing (leg lengths), ramped in over :data:`SOLE_RAMP` after lift-off
and out before landing; it keeps the sole above ground between the constraint samples."""
SOLE_RAMP = 0.05
ANKLE_MARGIN_DEG = 5.0
KNEE_MIN_DEG = 0.5  # a margin: between samples the knee stays >= 0 (no hyperextension)
W_ANKLE = 0.1   # weight of the ankle's departure relative to hip and knee (both rad^2)
W_SPEED = 0.1   # weight of the landing speed^2, (leg lengths per stride)^2
W_SMOOTH = 1e-5  # k^4-weighted coefficient penalty: discourages wiggles in q''
N_GRID = 100
N_HALF = 201  # swing samples: dense, so the sole cannot dip between them


def smootherstep(x: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``S(x) = 10 x^3 - 15 x^4 + 6 x^5`` clipped to [0, 1], with S' and S''.

    Value, slope and curvature are 0 at x = 0 and (1, 0, 0) at x = 1, so a blend with it
    keeps a trajectory C2.
    """
    x = np.asarray(np.clip(np.asarray(x, dtype=float), 0.0, 1.0))
    s = x**3 * (10.0 - 15.0 * x + 6.0 * x * x)
    ds = 30.0 * x * x * (1.0 - x) ** 2
    dds = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)
    return np.asarray(s), np.asarray(ds), np.asarray(dds)


def window(phase: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Swing foot-pitch blend of the right leg and its phase derivatives.

    Zero through the right stance ``[0, 0.5]``, rises to 1 over :data:`RISE`, returns to
    0 over the last :data:`FALL` of the stride. C2 everywhere. The left leg uses
    ``window(phase + 0.5)``.

    Parameters
    ----------
    phase : float or ndarray
        Gait phase (any real; period 1).

    Returns
    -------
    w, dw, ddw : ndarray
        Window and its first and second derivatives per stride.
    """
    phi = np.mod(np.asarray(phase, dtype=float), 1.0)
    s = phi - 0.5
    up, dup, ddup = smootherstep(s / RISE)
    dn, ddn, dddn = smootherstep((0.5 - s) / FALL)
    rising = s < RISE  # RISE + FALL < 0.5, so the two ramps never overlap
    swing = s > 0.0
    w = np.where(swing, np.where(rising, up, dn), 0.0)
    dw = np.where(swing, np.where(rising, dup / RISE, -ddn / FALL), 0.0)
    ddw = np.where(swing, np.where(rising, ddup / RISE**2, dddn / FALL**2), 0.0)
    return w, dw, ddw


@dataclass(frozen=True)
class Closure:
    """Fourier coefficients (rad, ``harmonics`` harmonics) of the closed reference.

    Attributes
    ----------
    harmonics : int
        ``K``.
    hip, knee : ndarray, shape (2 K + 1,)
        Right-leg hip and knee (model zero), corrections included.
    pelvis : ndarray
        Pelvis pitch (even harmonics only).
    ankle_normative : ndarray
        Normative ankle dorsiflexion (the swing profile).
    hip_normative, knee_normative : ndarray
        The same curves before correction (model zero).
    success : bool
        Whether the optimiser converged with every constraint met.
    """

    harmonics: int
    hip: np.ndarray
    knee: np.ndarray
    pelvis: np.ndarray
    ankle_normative: np.ndarray
    hip_normative: np.ndarray
    knee_normative: np.ndarray
    success: bool

    @property
    def shank(self) -> np.ndarray:
        """Right shank pitch ``P - hip + knee`` (= the stance ankle), rad."""
        return self.pelvis - self.hip + self.knee


class _Linear:
    """A vector of angle samples that is affine in the decision vector: ``v0 + M x``."""

    def __init__(self, v0: np.ndarray, m: np.ndarray) -> None:
        self.v0, self.m = v0, m

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.v0 + self.m @ x


def _problem(ratios: tuple[float, float, float, float], harmonics: int,
             ) -> tuple[Callable[[np.ndarray], tuple[float, np.ndarray]], list[dict[str, Any]],
                        int, dict[str, Any]]:
    """Objective (value, gradient), SLSQP constraints, problem size and curve parts."""
    lt, ha, he, to = ratios
    ls = 1.0 - lt
    nf = normative_fit(harmonics)
    c = nf.coefficients
    tilt = c["pelvis_anterior_tilt"]
    pel = even_part(tilt)
    pel[0] = 0.0
    hip0 = c["hip_flexion"].copy()
    hip0[0] -= tilt[0]
    knee0, ank0 = c["knee_flexion"], c["ankle_dorsiflexion"]
    kc = min(CORRECTION_HARMONICS, harmonics)
    nc = 2 * kc + 1

    full = np.arange(N_GRID) / N_GRID
    half = np.linspace(0.0, 0.5, N_HALF)

    def lin(curve: np.ndarray, phi: np.ndarray, which: str, order: int = 0) -> _Linear:
        b = fourier_basis(phi, harmonics, order)
        bc = fourier_basis(phi, kc, order)
        m = np.zeros((phi.size, 2 * nc))
        if which == "hip":
            m[:, :nc] = bc
        elif which == "knee":
            m[:, nc:] = bc
        return _Linear(b @ curve, m)

    def combo(*terms: tuple[float, _Linear]) -> _Linear:
        v0 = np.sum([a * t.v0 for a, t in terms], axis=0)
        return _Linear(v0, np.sum([a * t.m for a, t in terms], axis=0))

    def leg(phi: np.ndarray, order: int = 0) -> tuple[_Linear, _Linear]:
        p = lin(pel, phi, "", order)
        thigh = combo((1.0, p), (-1.0, lin(hip0, phi, "hip", order)))
        shank = combo((1.0, thigh), (1.0, lin(knee0, phi, "knee", order)))
        return thigh, shank

    # Right stance frame, phase in [0, 0.5]: right leg at phi, left leg at phi + 0.5.
    th_r, sh_r = leg(half)
    th_l, sh_l = leg(half + 0.5)
    w_l = window(half + 0.5)[0]
    foot_l = _Linear(w_l * (sh_l.v0 - fourier_basis(half + 0.5, harmonics) @ ank0),
                     w_l[:, None] * sh_l.m)
    land = np.array([0.5])
    lth_r, lsh_r = leg(land)
    lth_l, lsh_l = leg(land + 0.5)
    dth_r, dsh_r = leg(land, 1)
    dth_l, dsh_l = leg(land + 0.5, 1)
    # Whole-stride samples of the right leg for the departures and the ranges.
    hip_f = lin(hip0, full, "hip")
    knee_f = lin(knee0, full, "knee")
    _, sh_f = leg(full)
    w_f = window(full)[0]
    ank0_f = fourier_basis(full, harmonics) @ ank0
    ankle_f = _Linear(sh_f.v0 - w_f * (sh_f.v0 - ank0_f), (1.0 - w_f)[:, None] * sh_f.m)

    interior = (half > 0.0) & (half < 0.5)
    sole_min = SOLE_MARGIN_LEG * np.minimum(1.0, np.minimum(half, 0.5 - half) / SOLE_RAMP)
    mid = (half >= MID_SWING[0]) & (half <= MID_SWING[1])
    kw = np.concatenate([[0.0], np.repeat(np.arange(1, kc + 1), 2)]) ** 4
    lo_a = np.deg2rad(RANGE_DEG["ankle"][0] + ANKLE_MARGIN_DEG)
    hi_a = np.deg2rad(RANGE_DEG["ankle"][1] - ANKLE_MARGIN_DEG)

    # Stance ankle to swing ankle: +shank_r, +thigh_r up, then -thigh_l, -shank_l down.
    chain = ((1.0, ls, sh_r), (1.0, lt, th_r), (-1.0, lt, th_l), (-1.0, ls, sh_l))
    lchain = ((1.0, ls, lsh_r, dsh_r), (1.0, lt, lth_r, dth_r),
              (-1.0, lt, lth_l, dth_l), (-1.0, ls, lsh_l, dsh_l))

    def sole(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lowest swing sole point (leg lengths) and its Jacobian."""
        z, dz = np.full(half.size, ha), np.zeros((half.size, x.size))
        for sign, length, ang in chain:
            a = ang(x)
            z += sign * length * np.cos(a)
            dz -= (sign * length * np.sin(a))[:, None] * ang.m
        f = foot_l(x)
        heel = z + he * np.sin(f) - ha * np.cos(f)
        toe = z - to * np.sin(f) - ha * np.cos(f)
        d_heel = dz + ((he * np.cos(f) + ha * np.sin(f))[:, None] * foot_l.m)
        d_toe = dz + ((-to * np.cos(f) + ha * np.sin(f))[:, None] * foot_l.m)
        low = heel < toe
        return np.where(low, heel, toe), np.where(low[:, None], d_heel, d_toe)

    def landing(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(height, vx, vz) of the swing ankle at phase 0.5 (leg lengths, per stride), Jac."""
        val, jac = np.zeros(3), np.zeros((3, x.size))
        for sign, length, ang, rate in lchain:
            a, r = ang(x)[0], rate(x)[0]
            c, sn = np.cos(a), np.sin(a)
            val += sign * length * np.array([c, c * r, -sn * r])
            jac[0] -= sign * length * sn * ang.m[0]
            jac[1] += sign * length * (-sn * r * ang.m[0] + c * rate.m[0])
            jac[2] -= sign * length * (c * r * ang.m[0] + sn * rate.m[0])
        return val, jac

    n_full = float(full.size)

    def objective(x: np.ndarray) -> tuple[float, np.ndarray]:
        eh, ek = hip_f.m @ x, knee_f.m @ x
        ea = ankle_f(x) - ank0_f
        (_, vx, vz), jl = landing(x)
        value = (eh @ eh + ek @ ek + W_ANKLE * (ea @ ea)) / n_full
        value += W_SPEED * (vx * vx + vz * vz) + W_SMOOTH * float(kw2 @ (x * x))
        grad = 2.0 * (hip_f.m.T @ eh + knee_f.m.T @ ek + W_ANKLE * ankle_f.m.T @ ea) / n_full
        grad += 2.0 * W_SPEED * (vx * jl[1] + vz * jl[2]) + 2.0 * W_SMOOTH * kw2 * x
        return float(value), grad

    lin_jac = np.vstack([np.rad2deg(knee_f.m), np.rad2deg(ankle_f.m), -np.rad2deg(ankle_f.m)])

    def inequalities(x: np.ndarray) -> np.ndarray:
        sz, _ = sole(x)
        a = ankle_f(x)
        # Scaled to O(1) so SLSQP weighs them alike: centi-leg-lengths and degrees.
        return np.concatenate([
            100.0 * (sz - sole_min)[interior], 100.0 * (sz[mid] - CLEARANCE_MIN_LEG),
            np.rad2deg(knee_f(x)) - KNEE_MIN_DEG,
            np.rad2deg(a - lo_a), np.rad2deg(hi_a - a),
        ])

    def inequalities_jac(x: np.ndarray) -> np.ndarray:
        _, dz = sole(x)
        return np.vstack([100.0 * dz[interior], 100.0 * dz[mid], lin_jac])

    def equality(x: np.ndarray) -> np.ndarray:
        return np.array([100.0 * landing(x)[0][0]])

    def equality_jac(x: np.ndarray) -> np.ndarray:
        return 100.0 * landing(x)[1][:1]

    kw2 = np.concatenate([kw, kw])
    cons = [{"type": "eq", "fun": equality, "jac": equality_jac},
            {"type": "ineq", "fun": inequalities, "jac": inequalities_jac}]
    parts = {"pelvis": pel, "hip0": hip0, "knee0": knee0, "ankle0": ank0, "kc": kc}
    return objective, cons, 2 * nc, parts


@functools.lru_cache(maxsize=32)
def solve_closure(ratios: tuple[float, float, float, float], harmonics: int = 6) -> Closure:
    """Closed reference for a geometry (cached on the ratios).

    Parameters
    ----------
    ratios : tuple of float
        ``(thigh, ankle_height, heel, toe)`` divided by the leg length (thigh + shank).
    harmonics : int
        Harmonics of the normative fit.

    Returns
    -------
    Closure
    """
    objective, cons, n, parts = _problem(ratios, harmonics)
    res = minimize(objective, np.zeros(n), jac=True, method="SLSQP", constraints=cons,
                   options={"maxiter": 300, "ftol": 1e-12})
    ok = (bool(res.success) and float(np.min(cons[1]["fun"](res.x))) > -1e-6
          and abs(cons[0]["fun"](res.x)[0]) < 1e-6)
    nc = 2 * parts["kc"] + 1
    dh, dk = pad(res.x[:nc], harmonics), pad(res.x[nc:], harmonics)
    return Closure(
        harmonics=harmonics,
        hip=parts["hip0"] + dh,
        knee=parts["knee0"] + dk,
        pelvis=parts["pelvis"],
        ankle_normative=parts["ankle0"],
        hip_normative=parts["hip0"],
        knee_normative=parts["knee0"],
        success=ok,
    )
