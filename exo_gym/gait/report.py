"""Quality report of a gait reference: departures from the data, clearance, landing."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from exo_gym.gait import kinematics
from exo_gym.gait.closure import MID_SWING
from exo_gym.gait.normative import fourier_eval, normative_fit
from exo_gym.gait.waist import WaistProfile
from exo_gym.joints import JOINT_INDEX, JOINT_NAMES, KIND, SIDES, leg_indices

if TYPE_CHECKING:
    from exo_gym.gait.reference import GaitReference

N_SAMPLES = 2000


def _rms_deg(x: np.ndarray) -> float:
    return float(np.rad2deg(np.sqrt(np.mean(np.square(x)))))


def build_report(ref: GaitReference) -> dict[str, Any]:
    """Measure a reference on a dense phase grid.

    Parameters
    ----------
    ref : GaitReference
        The reference.

    Returns
    -------
    dict
        ``departure_rms_deg`` (joint -> RMS of reference - normative curve, deg; the
        normative curve in the model's zero, the waist against the default profile),
        ``fit_residual_rms_deg`` (normative curve -> RMS of data - Fourier fit, deg),
        ``pelvis_symmetrisation_rms_deg`` (tilt fit vs its half-stride-periodic part),
        ``clearance_min_m`` (lowest swing sole point through mid-swing),
        ``clearance_min_swing_m`` (lowest over the whole swing, lift-off and landing
        instants excluded; >= 0 means no ground penetration),
        ``trailing_foot_max_height_double_support_m``, ``landing_height_error_m``,
        ``landing_pitch_error_rad``, ``landing_speed_m_s``, ``step_length_m``,
        ``walking_speed_m_s``, ``range_deg`` (joint -> (min, max)),
        ``closure_converged``.
    """
    T = ref.stride_time_s
    phi = np.arange(N_SAMPLES) / N_SAMPLES
    q, dq, _ = ref.evaluate_many(phi * T)
    c = ref.closure
    normative = {"hip": c.hip_normative, "knee": c.knee_normative, "ankle": c.ankle_normative}
    dep: dict[str, float] = {}
    for side, shift in zip(SIDES, (0.0, 0.5), strict=True):
        for j in leg_indices(side):
            nominal = fourier_eval(normative[KIND[JOINT_NAMES[j]]], phi + shift)
            dep[JOINT_NAMES[j]] = _rms_deg(q[:, j] - nominal)
    default_waist = WaistProfile.default().evaluate(phi)[0]
    dep["waist"] = _rms_deg(q[:, JOINT_INDEX["waist"]] - default_waist)

    nf = normative_fit(ref.harmonics)
    resid = dict(nf.residual_rms_deg)
    resid["trunk_flexion"] = nf.trunk_residual_rms_deg
    tilt = nf.coefficients["pelvis_anterior_tilt"].copy()
    tilt[0] = 0.0
    sym = _rms_deg(fourier_eval(tilt, phi) - ref.pelvis_pitch(phi * T))

    body = ref.body
    clear_mid, clear_all, trail = np.inf, np.inf, 0.0
    for stance, start in (("right", 0.0), ("left", 0.5)):
        sel = (phi > start) & (phi < start + 0.5)
        foot = kinematics.swing_foot(q[sel], dq[sel], stance, body)
        rel = phi[sel] - start
        mid = (rel >= MID_SWING[0]) & (rel <= MID_SWING[1])
        clear_mid = min(clear_mid, float(foot["sole_min_z"][mid].min()))
        clear_all = min(clear_all, float(foot["sole_min_z"].min()))
        pts = kinematics.points(q[sel], stance, 0.0, body)
        sw = "l" if stance == "right" else "r"
        ds = rel < 0.1
        top = np.maximum(pts[f"heel_{sw}"][ds, 1], pts[f"toe_{sw}"][ds, 1])
        trail = max(trail, float(top.max()))

    q5, dq5, _ = ref.evaluate(0.5 * T)
    land = kinematics.swing_foot(q5, dq5, "right", body)
    step = float(kinematics.points(q5, "right", 0.0, body)["ankle_l"][0])
    lo, hi = q.min(axis=0), q.max(axis=0)
    return {
        "departure_rms_deg": dep,
        "fit_residual_rms_deg": resid,
        "pelvis_symmetrisation_rms_deg": sym,
        "clearance_min_m": clear_mid,
        "clearance_min_swing_m": clear_all,
        "trailing_foot_max_height_double_support_m": trail,
        "landing_height_error_m": float(land["sole_min_z"]),
        "landing_pitch_error_rad": float(land["pitch"]),
        "landing_speed_m_s": float(np.linalg.norm(land["ankle_velocity"])),
        "step_length_m": step,
        "walking_speed_m_s": 2.0 * step / T,
        "range_deg": {n: (float(np.rad2deg(lo[i])), float(np.rad2deg(hi[i])))
                      for i, n in enumerate(JOINT_NAMES)},
        "closure_converged": c.success,
    }
