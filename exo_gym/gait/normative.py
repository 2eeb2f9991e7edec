"""Normative adult gait data (shipped in ``exo_gym.data``) and periodic Fourier fits.

A Fourier series in the gait phase ``phi`` (0 to 1, 0 = heel strike of the reference leg)
is stored as a coefficient vector ``(c0, a1, b1, a2, b2, ...)``::

    f(phi) = c0 + sum_k a_k cos(2 pi k phi) + b_k sin(2 pi k phi)

so ``2 K + 1`` numbers for ``K`` harmonics. Derivatives are with respect to the phase
(per stride); divide by the stride time (s) for time derivatives.
"""

from __future__ import annotations

import functools
import io
from dataclasses import dataclass
from importlib import resources

import numpy as np
import pandas as pd
from scipy.interpolate import CubicSpline

GAIT_CSV = "normative_gait_adult.csv"
TRUNK_CSV = "normative_trunk_adult.csv"

CURVES: tuple[str, ...] = (
    "hip_flexion_deg",
    "knee_flexion_deg",
    "ankle_dorsiflexion_deg",
    "pelvis_anterior_tilt_deg",
)
"""Mean curves of the gait table that the reference is built from (deg)."""

MAX_HARMONICS = 12
"""25 distinct samples per cycle allow at most 12 harmonics (25 coefficients)."""


def _read_csv(name: str) -> pd.DataFrame:
    # Through importlib.resources so the data is found in an installed wheel too.
    text = resources.files("exo_gym.data").joinpath(name).read_text(encoding="utf-8")
    return pd.read_csv(io.StringIO(text))


@functools.cache
def _load_cached() -> tuple[pd.DataFrame, pd.DataFrame]:
    return _read_csv(GAIT_CSV), _read_csv(TRUNK_CSV)


def load_normative() -> pd.DataFrame:
    """Normative adult sagittal gait curves.

    Returns
    -------
    pandas.DataFrame
        One row per 4 % of the gait cycle (26 rows, 0-100 %): ``gait_cycle_pct``, the
        mean and SD (deg) of hip flexion, knee flexion, ankle dorsiflexion and pelvis
        anterior tilt, plus ``phase`` (= pct / 100). A fresh copy on every call.
    """
    df = _load_cached()[0].copy()
    df["phase"] = df["gait_cycle_pct"] / 100.0
    return df


def load_trunk() -> pd.DataFrame:
    """Normative trunk flexion keypoints (deg) with ``phase`` (0-1)."""
    df = _load_cached()[1].copy()
    df["phase"] = df["gait_cycle_pct"] / 100.0
    return df


def _check_harmonics(harmonics: int, n_samples: int | None = None) -> int:
    if isinstance(harmonics, bool) or int(harmonics) != harmonics or harmonics < 0:
        raise ValueError(f"harmonics must be a non-negative integer, got {harmonics!r}")
    h = int(harmonics)
    if n_samples is not None and 2 * h + 1 > n_samples:
        raise ValueError(
            f"harmonics={h} needs at least {2 * h + 1} distinct samples, got {n_samples}")
    return h


def fourier_basis(phase: np.ndarray | float, harmonics: int, order: int = 0) -> np.ndarray:
    """Fourier basis (or its ``order``-th phase derivative) at the given phases.

    Parameters
    ----------
    phase : float or ndarray, shape (N,)
        Gait phase (strides; any real, the basis has period 1).
    harmonics : int
        Number of harmonics ``K``.
    order : {0, 1, 2}
        Derivative order with respect to the phase.

    Returns
    -------
    ndarray, shape (N, 2 K + 1)
        Columns ``1, cos(2 pi k phi), sin(2 pi k phi)`` (k = 1..K), differentiated.
    """
    h = _check_harmonics(harmonics)
    if order not in (0, 1, 2):
        raise ValueError(f"order must be 0, 1 or 2, got {order!r}")
    phi = np.atleast_1d(np.asarray(phase, dtype=float))
    w = 2.0 * np.pi * np.arange(1, h + 1)
    arg = np.outer(phi, w)
    c, s = np.cos(arg), np.sin(arg)
    out = np.empty((phi.size, 2 * h + 1))
    if order == 0:
        out[:, 0] = 1.0
        out[:, 1::2], out[:, 2::2] = c, s
    elif order == 1:
        out[:, 0] = 0.0
        out[:, 1::2], out[:, 2::2] = -w * s, w * c
    else:
        out[:, 0] = 0.0
        out[:, 1::2], out[:, 2::2] = -(w**2) * c, -(w**2) * s
    return out


def harmonics_of(coefficients: np.ndarray) -> int:
    """Number of harmonics of a coefficient vector (its length must be odd)."""
    n = np.shape(coefficients)[-1]
    if n % 2 != 1:
        raise ValueError(f"coefficients must have odd length (mean, cos/sin pairs), got {n}")
    return (n - 1) // 2


def fourier_eval(coefficients: np.ndarray, phase: np.ndarray | float,
                 order: int = 0) -> np.ndarray:
    """Evaluate a Fourier series or its phase derivative.

    Parameters
    ----------
    coefficients : ndarray, shape (2 K + 1,) or (M, 2 K + 1)
        One series, or M series side by side.
    phase : float or ndarray, shape (N,)
        Gait phase.
    order : {0, 1, 2}
        Derivative order with respect to the phase (units of the values per stride^order).

    Returns
    -------
    ndarray, shape (N,) or (N, M)
    """
    coef = np.asarray(coefficients, dtype=float)
    basis = fourier_basis(phase, harmonics_of(coef), order)
    return basis @ coef.T


def fourier_fit(phase: np.ndarray, values: np.ndarray, harmonics: int) -> np.ndarray:
    """Least-squares periodic Fourier fit.

    Parameters
    ----------
    phase : ndarray, shape (N,)
        Sample phases (period 1; 0 and 1 are the same instant, both may be given).
    values : ndarray, shape (N,)
        Samples (any unit; the coefficients carry it).
    harmonics : int
        Number of harmonics ``K``; needs ``2 K + 1`` distinct phases.

    Returns
    -------
    ndarray, shape (2 K + 1,)
        ``(c0, a1, b1, ..., aK, bK)``.
    """
    phi = np.asarray(phase, dtype=float).ravel()
    y = np.asarray(values, dtype=float).ravel()
    if phi.shape != y.shape:
        raise ValueError(f"phase and values must have the same length, got {phi.size}, {y.size}")
    if not (np.all(np.isfinite(phi)) and np.all(np.isfinite(y))):
        raise ValueError("phase and values must be finite")
    n_distinct = np.unique(np.round(np.mod(phi, 1.0), 12)).size
    h = _check_harmonics(harmonics, n_distinct)
    coef, *_ = np.linalg.lstsq(fourier_basis(phi, h), y, rcond=None)
    return coef


def even_part(coefficients: np.ndarray) -> np.ndarray:
    """Keep the mean and even harmonics: the part of a curve with period half a stride."""
    coef = np.array(coefficients, dtype=float)
    for k in range(1, harmonics_of(coef) + 1, 2):
        coef[..., 2 * k - 1: 2 * k + 1] = 0.0
    return coef


def pad(coefficients: np.ndarray, harmonics: int) -> np.ndarray:
    """Zero-pad (or keep) a coefficient vector to ``harmonics`` harmonics."""
    coef = np.asarray(coefficients, dtype=float)
    h = harmonics_of(coef)
    if h > harmonics:
        raise ValueError(f"cannot pad {h} harmonics down to {harmonics}")
    out = np.zeros((*coef.shape[:-1], 2 * harmonics + 1))
    out[..., : coef.shape[-1]] = coef
    return out


@dataclass(frozen=True)
class NormativeFit:
    """Fourier fits of the normative mean curves, in radians.

    Attributes
    ----------
    harmonics : int
        Harmonics per curve.
    coefficients : dict of str to ndarray, shape (2 K + 1,)
        Per name in :data:`CURVES` (without the ``_deg`` suffix): rad.
    residual_rms_deg : dict of str to float
        RMS of (data - fit) over the table rows (deg).
    trunk : ndarray, shape (2 K + 1,)
        Trunk flexion from vertical (rad): a fit of a periodic cubic spline through the
        keypoints, sampled every 1 %.
    trunk_residual_rms_deg : float
        RMS of (keypoints - trunk fit) (deg).
    """

    harmonics: int
    coefficients: dict[str, np.ndarray]
    residual_rms_deg: dict[str, float]
    trunk: np.ndarray
    trunk_residual_rms_deg: float


@functools.lru_cache(maxsize=16)
def normative_fit(harmonics: int = 6) -> NormativeFit:
    """Fit every normative mean curve with ``harmonics`` harmonics (cached).

    Parameters
    ----------
    harmonics : int
        1 to :data:`MAX_HARMONICS`.

    Returns
    -------
    NormativeFit
    """
    h = _check_harmonics(harmonics)
    if not 1 <= h <= MAX_HARMONICS:
        raise ValueError(f"harmonics must be in [1, {MAX_HARMONICS}], got {harmonics}")
    df = load_normative()
    phi = df["phase"].to_numpy()
    coefs: dict[str, np.ndarray] = {}
    resid: dict[str, float] = {}
    for col in CURVES:
        y = df[col].to_numpy()
        c = fourier_fit(phi, y, h)
        name = col.removesuffix("_deg")
        coefs[name] = np.deg2rad(c)
        resid[name] = float(np.sqrt(np.mean((y - fourier_eval(c, phi)) ** 2)))
    tr = load_trunk()
    kp_phi, kp_y = tr["phase"].to_numpy(), tr["trunk_flexion_deg"].to_numpy()
    # Five keypoints are too few for a least-squares fit beyond one harmonic; a periodic
    # spline through them, then the fit, gives a smooth curve that honours every keypoint.
    spline = CubicSpline(kp_phi, kp_y, bc_type="periodic")
    grid = np.linspace(0.0, 1.0, 100, endpoint=False)
    tc = fourier_fit(grid, spline(grid), min(h, 4))
    t_res = float(np.sqrt(np.mean((kp_y - fourier_eval(tc, kp_phi)) ** 2)))
    return NormativeFit(h, coefs, resid, pad(np.deg2rad(tc), max(h, 4)), t_res)
