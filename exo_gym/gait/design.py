"""ZMP-consistent walking pattern on pinned flat feet (Kajita-style two-stage design), cached.

1. ZMP reference ``p(s)`` relative to the stance ankle (half-phase ``s``): in double support
   ``s in [0, 0.2)`` a cubic from ``p_end - S`` (the old foot) to ``p_start`` (near the new
   heel); in single support from ``p_start`` to ``p_end = S / 2`` along a cubic ramp that is
   slow at first. Equal ``p_end`` and ``S - p_end`` balance the two ankle torques at the
   stance switch (about ``m g p_end`` on the old ankle just before, ``m g (S - p_end)`` on
   the new one just after), which bounds the step length, see :data:`STEP_RATIO`.
2. CoM of the linear inverted pendulum: the periodic part of ``x`` is the Fourier low-pass
   ``x_k = omega^2 p_k / (omega^2 + (2 pi k / T_half)^2)``; the first hip path is it.
3. Hip height ``z(s)`` (three harmonics): least squares so that the stance knee follows the
   normative knee, stays >= :data:`KNEE_MIN_DEG` over stance and trailing double support,
   with a penalty on knee acceleration (near a straight knee inverse kinematics amplifies
   it).
4. Fixed-point iterations: the true multi-body ZMP of the full 7-joint reference on the
   nominal model (mean error of both stances), filtered by the same pendulum low-pass,
   corrects the hip path; the hip height is refitted each time. The residual (a few mm)
   is what a hip path shared by both stances cannot remove: the default waist profile
   has an odd harmonic, and the C2 (not C3) joins at lift-off and heel strike put kinks
   into the ZMP that the 30-harmonic hip path does not follow.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from exo_gym.gait.dynamics import GRAVITY, ReferenceDynamics, lipm_filter
from exo_gym.gait.normative import fourier_basis
from exo_gym.gait.pattern import Lengths, Pattern, RightLeg, joint_curves, leg_ik, normative_parts
from exo_gym.gait.waist import WaistProfile
from exo_gym.model.anthropometry import BodyModel, Segment

STEP_RATIO = 0.29
"""Step length over leg length (thigh + shank): 0.249 m for the default 1.75 m subject.
Longer steps raise the ankle torque at the stance switch, about ``m g S / 2``."""
P_START_RATIO = 0.012
"""ZMP at the start of single support, ahead of the ankle, over leg length (1 cm)."""
DOUBLE = 0.2
"""Double support in half-phase (0.1 of a stride)."""
KNEE_MIN_DEG = 6.0
W_KNEE_ACC = 0.3
KNEE_MIN_SWING_DEG = 10.0
"""Least swing knee flexion before landing (the swing foot comes to rest while the hip
is behind it, so the leg is longest just before heel strike)."""
KNEE_RATE_DEG = 50.0
"""Least knee flexion rate (deg per stride) at heel strike and at lift-off."""
FOOT_LIFT_RATIO = 0.055
"""Peak swing sole lift over leg length (4.7 cm for the default subject)."""
TOE_UP_RAD = 0.1
"""Peak toe-up foot pitch in swing (rad)."""
HIP_X_HARMONICS = 30
HIP_Z_HARMONICS = 3
N_DESIGN = 200
"""ZMP samples per half stride in the design iterations."""
MAX_ITER = 12
TOL_M = 1e-4
DAMPING = 0.7


def body_key(body: BodyModel) -> tuple:
    """Hashable key of every body parameter the design depends on."""
    segs = tuple(sorted((n, s.mass_kg, s.length_m, s.com_from_proximal_m, s.inertia_kgm2)
                        for n, s in body.segments.items()))
    return (segs, body.thigh_m, body.shank_m, body.ankle_height_m, body.heel_m, body.toe_m,
            body.waist_above_hip_m, body.foot_width_m)


def _body_from_key(key: tuple) -> BodyModel:
    segs, thigh, shank, ha, heel, toe, waist, width = key
    return BodyModel({n: Segment(n, m, L, c, i) for n, m, L, c, i in segs}, thigh, shank, ha,
                     heel, toe, waist, width)


def zmp_reference(s: np.ndarray, step: float, p_start: float) -> np.ndarray:
    """Designed ZMP x (m) relative to the stance ankle at half-phases ``s`` in [0, 1)."""
    p_end = 0.5 * step
    u = np.clip((s - DOUBLE) / (1.0 - DOUBLE), 0.0, 1.0)
    single = p_start + (p_end - p_start) * u**3
    v1 = 3.0 * (p_end - p_start) / (1.0 - DOUBLE)  # ramp slope at its end, per half-phase
    w = np.clip(s / DOUBLE, 0.0, 1.0)
    p0, p1 = p_end - step, p_start
    double = ((2 * w**3 - 3 * w**2 + 1) * p0 + (w**3 - 2 * w**2 + w) * DOUBLE * v1
              + (-2 * w**3 + 3 * w**2) * p1)
    return np.where(s < DOUBLE, double, single)


def fourier_coefficients(y: np.ndarray, harmonics: int) -> np.ndarray:
    """``(c0, a1, b1, ...)`` of uniform periodic samples ``y`` (FFT, truncated)."""
    f = np.fft.rfft(y) / y.size
    c = np.zeros(2 * harmonics + 1)
    c[0] = f[0].real
    c[1::2] = 2.0 * f[1:harmonics + 1].real
    c[2::2] = -2.0 * f[1:harmonics + 1].imag
    return c


@dataclass(frozen=True)
class Design:
    """Result of :func:`design_gait`.

    Attributes
    ----------
    pattern : Pattern
        The walking pattern (joint curves via :class:`exo_gym.gait.pattern.RightLeg`).
    omega : float
        Pendulum constant ``sqrt(g / z_c)`` (1/s).
    zmp_error_max_m : float
        Largest |true - designed| ZMP over the design grid, both stances, before the last
        correction (m).
    iterations : int
        Fixed-point iterations used.
    p_start : float
        ZMP at the start of single support (m ahead of the ankle).
    """

    pattern: Pattern
    omega: float
    zmp_error_max_m: float
    iterations: int
    p_start: float


class _Designer:
    def __init__(self, body: BodyModel, stride: float, harmonics: int) -> None:
        self.body, self.T, self.h = body, stride, harmonics
        self.L = Lengths(body.thigh_m, body.shank_m, body.ankle_height_m, body.heel_m,
                         body.toe_m)
        leg = body.thigh_m + body.shank_m
        self.step = STEP_RATIO * leg
        self.p_start = P_START_RATIO * leg
        self.dyn = ReferenceDynamics(body)
        self.waist = WaistProfile.default().as_array()
        self.s = np.arange(N_DESIGN) / N_DESIGN
        self.p_ref = zmp_reference(self.s, self.step, self.p_start)
        self.s_knee = np.linspace(0.0, 1.2, 121)
        self.knee_target = fourier_basis(self.s_knee / 2.0, harmonics) @ normative_parts(
            harmonics)["knee"]
        self.lift = FOOT_LIFT_RATIO * leg

    def pattern(self, cx: np.ndarray, cz: np.ndarray) -> Pattern:
        return Pattern(self.L, self.step, cx, cz, self.h, self.lift, TOE_UP_RAD)

    def states(self, p: Pattern, phase: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, dq, ddq = joint_curves(RightLeg(p), self.waist, phase)
        return q, dq / self.T, ddq / self.T**2

    def fit_z(self, cx: np.ndarray, cz: np.ndarray) -> np.ndarray:
        cos_min, cos_cap = np.cos(np.deg2rad(KNEE_MIN_DEG)), np.cos(np.deg2rad(1.0))
        w = np.full(self.s_knee.size, 1.0 / np.sqrt(self.s_knee.size))

        swing = np.linspace(0.8, 1.0, 21)
        k_swing = np.deg2rad(KNEE_MIN_SWING_DEG)

        def residuals(c: np.ndarray) -> np.ndarray:
            pat = self.pattern(cx, c)
            ik = leg_ik(pat, self.s_knee)
            with np.errstate(all="ignore"):
                k_sw = RightLeg(pat).evaluate(swing)[0][1]
            ck = ik["cos_knee"]
            k = np.arccos(np.minimum(ck, cos_cap))
            with np.errstate(all="ignore"):
                kdd = np.where(ck < cos_cap, ik["dd_shank"] - ik["dd_thigh"], 0.0)
            # Knee flexing at heel strike (loading) and at lift-off (pre-swing): the swing
            # foot starts and ends at rest, so the swing leg must be shortening there.
            with np.errstate(all="ignore"):
                rate = np.rad2deg(ik["d_shank"][[0, -1]] - ik["d_thigh"][[0, -1]])
            rate = np.nan_to_num(rate, nan=0.0)
            return np.concatenate([w * np.rad2deg(k - self.knee_target),
                                   3000.0 * np.maximum(0.0, ck - cos_min),
                                   W_KNEE_ACC * w * kdd,
                                   0.1 * np.maximum(0.0, KNEE_RATE_DEG - rate),
                                   300.0 * np.maximum(0.0, k_swing - k_sw)])

        return np.asarray(least_squares(residuals, cz, x_scale=0.01).x)

    def run(self) -> Design:
        L, T = self.L, self.T
        phase = self.s / 2.0
        cz = np.zeros(2 * HIP_Z_HARMONICS + 1)
        cz[0] = L.ankle_height + 0.95 * (L.thigh + L.shank)
        cx = np.zeros(2 * HIP_X_HARMONICS + 1)
        cx[0] = -0.5 * self.step
        r = self.dyn.evaluate(*self.states(self.pattern(cx, cz), phase), "right")
        omega = float(np.sqrt(GRAVITY / r["com"][:, 1].mean()))
        offset = float(np.mean(r["com"][:, 0] - (self.step * self.s + cx[0])))
        p_coef = fourier_coefficients(self.p_ref - self.step * self.s, HIP_X_HARMONICS)
        cx = lipm_filter(p_coef, omega, T / 2.0)
        cx[0] -= offset
        cz = self.fit_z(cx, cz)
        err = np.inf
        it = 0
        for it in range(1, MAX_ITER + 1):  # noqa: B007 - the count is reported
            p = self.pattern(cx, cz)
            # Both stances: the default waist has an odd harmonic, so they differ slightly
            # and the (shared) hip path corrects their mean error.
            e_r = self.dyn.evaluate(*self.states(p, phase), "right")["zmp"] - self.p_ref
            e_l = self.dyn.evaluate(*self.states(p, phase + 0.5), "left")["zmp"] - self.p_ref
            e = 0.5 * (e_r + e_l)
            err = float(max(np.abs(e_r).max(), np.abs(e_l).max()))
            if float(np.abs(e).max()) < TOL_M:
                break
            cx = cx - DAMPING * lipm_filter(fourier_coefficients(e, HIP_X_HARMONICS), omega,
                                            T / 2.0)
            cz = self.fit_z(cx, cz)
        return Design(self.pattern(cx, cz), omega, err, it, self.p_start)


_CACHE: OrderedDict[tuple, Design] = OrderedDict()
_CACHE_SIZE = 16


def _design_cached(key: tuple, stride: float, harmonics: int) -> Design:
    k = (key, stride, harmonics)
    design = _CACHE.get(k)
    if design is None:
        design = _Designer(_body_from_key(key), stride, harmonics).run()
        _CACHE[k] = design
        if len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(k)
    return design


def cached_designs() -> list[tuple[tuple, Design]]:
    """The designs this process has computed, as ``(key, design)`` pairs (picklable).

    With :func:`seed_designs` a parent hands them to worker processes, which then skip
    the ZMP iterations (about a second per body and stride time).
    """
    return list(_CACHE.items())


def seed_designs(entries: list[tuple[tuple, Design]]) -> None:
    """Add designs from :func:`cached_designs` of another process to this one's cache."""
    for k, design in entries:
        if not isinstance(design, Design):
            raise ValueError(f"entries must hold Design objects, got {type(design).__name__}")
        _CACHE[k] = design
        if len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)


def design_gait(body: BodyModel, stride_time_s: float, harmonics: int) -> Design:
    """The walking pattern for a body and stride time (cached on every body parameter).

    Parameters
    ----------
    body : BodyModel
        Nominal segment parameters (masses matter: the ZMP iteration uses them).
    stride_time_s : float
        Stride duration (s).
    harmonics : int
        Harmonics of the normative fit.

    Returns
    -------
    Design
    """
    return _design_cached(body_key(body), float(stride_time_s), int(harmonics))


__all__ = ["DOUBLE", "STEP_RATIO", "Design", "body_key", "cached_designs", "design_gait",
           "fourier_coefficients", "seed_designs", "zmp_reference"]
