"""Planar forward kinematics of the 7-joint model rooted at a flat stance foot.

Frame: x forward, z up, origin on the ground. A segment with absolute pitch ``p``
(rotation about +y, see :mod:`exo_gym.joints`) hanging from its proximal joint points
along ``(-sin p, -cos p)``; an upright one along ``(sin p, cos p)``; a foot's forward
axis is ``(cos p, -sin p)``. The stance foot is flat (pitch 0) with its sole on z = 0 and
its ankle's ground projection at ``stance_x``. Both hips coincide (planar model).

Every function accepts ``q`` of shape ``(7,)`` or ``(..., 7)`` (canonical joint order,
rad) and broadcasts: points come back with shape ``(..., 2)`` (x, z in m).
"""

from __future__ import annotations

import numpy as np

from exo_gym.joints import JOINT_INDEX, check_side, leg_indices, other_side
from exo_gym.model.anthropometry import BodyModel, body_model

POINTS: tuple[str, ...] = (
    "hip", "waist",
    "knee_r", "ankle_r", "heel_r", "toe_r",
    "knee_l", "ankle_l", "heel_l", "toe_l",
)
"""Names of the points returned by :func:`points`."""

_SUFFIX = {"right": "r", "left": "l"}


def _q(q: np.ndarray) -> np.ndarray:
    arr = np.asarray(q, dtype=float)
    if arr.shape[-1:] != (7,):
        raise ValueError(f"q must have shape (7,) or (..., 7), got {arr.shape}")
    return arr


def pitches_from_pelvis(q: np.ndarray, pelvis_pitch: np.ndarray | float) -> dict[str, np.ndarray]:
    """Absolute segment pitches (rad) given the joint angles and the pelvis pitch.

    Parameters
    ----------
    q : ndarray, shape (..., 7)
        Joint angles (rad).
    pelvis_pitch : float or ndarray, shape (...)
        Pelvis pitch (rad).

    Returns
    -------
    dict of str to ndarray, shape (...)
        ``pelvis``, ``trunk``, ``thigh_r``, ``shank_r``, ``foot_r``, ``thigh_l``, ...
    """
    q = _q(q)
    p_pel = np.broadcast_to(np.asarray(pelvis_pitch, dtype=float), q.shape[:-1])
    out = {"pelvis": p_pel, "trunk": p_pel + q[..., JOINT_INDEX["waist"]]}
    for side in ("right", "left"):
        ih, ik, ia = leg_indices(side)  # type: ignore[arg-type]
        s = _SUFFIX[side]
        thigh = p_pel - q[..., ih]
        shank = thigh + q[..., ik]
        out[f"thigh_{s}"], out[f"shank_{s}"] = thigh, shank
        out[f"foot_{s}"] = shank - q[..., ia]
    return out


def segment_pitches(q: np.ndarray, stance: str) -> dict[str, np.ndarray]:
    """Absolute segment pitches (rad) with the ``stance`` foot flat (pitch 0).

    Parameters
    ----------
    q : ndarray, shape (..., 7)
        Joint angles (rad).
    stance : {"right", "left"}
        The flat stance foot.

    Returns
    -------
    dict of str to ndarray, shape (...)
        As :func:`pitches_from_pelvis`; the pelvis pitch is
        ``hip - knee + ankle`` of the stance leg.
    """
    q = _q(q)
    ih, ik, ia = leg_indices(check_side(stance))
    return pitches_from_pelvis(q, q[..., ih] - q[..., ik] + q[..., ia])


def _down(p: np.ndarray, length: float) -> np.ndarray:
    return length * np.stack([-np.sin(p), -np.cos(p)], axis=-1)


def _foot_point(p: np.ndarray, forward: float, below: float) -> np.ndarray:
    # A point of the foot ``forward`` ahead of the ankle and ``below`` under it, when flat.
    c, s = np.cos(p), np.sin(p)
    return np.stack([forward * c - below * s, -forward * s - below * c], axis=-1)


def points(q: np.ndarray, stance: str, stance_x: float = 0.0,
           body: BodyModel | None = None) -> dict[str, np.ndarray]:
    """Positions of the model's landmarks with the stance foot flat on the ground.

    Parameters
    ----------
    q : ndarray, shape (7,) or (..., 7)
        Joint angles (rad), canonical order.
    stance : {"right", "left"}
        The stance foot: flat, sole on z = 0.
    stance_x : float
        x of the stance ankle's ground projection (m).
    body : BodyModel, optional
        Segment lengths; default ``body_model()``.

    Returns
    -------
    dict of str to ndarray, shape (..., 2)
        x, z (m) of every name in :data:`POINTS`.
    """
    body = body if body is not None else body_model()
    q = _q(q)
    check_side(stance)
    pit = segment_pitches(q, stance)
    st, sw = _SUFFIX[stance], _SUFFIX[other_side(stance)]  # type: ignore[arg-type]
    shape = (*q.shape[:-1], 2)
    ankle_st = np.broadcast_to(np.array([stance_x, body.ankle_height_m]), shape)
    knee_st = ankle_st - _down(pit[f"shank_{st}"], body.shank_m)
    hip = knee_st - _down(pit[f"thigh_{st}"], body.thigh_m)
    knee_sw = hip + _down(pit[f"thigh_{sw}"], body.thigh_m)
    ankle_sw = knee_sw + _down(pit[f"shank_{sw}"], body.shank_m)
    out = {
        "hip": hip,
        "waist": hip - _down(pit["pelvis"], body.waist_above_hip_m),
        f"knee_{st}": knee_st, f"ankle_{st}": ankle_st,
        f"knee_{sw}": knee_sw, f"ankle_{sw}": ankle_sw,
    }
    for s, ankle in ((st, ankle_st), (sw, ankle_sw)):
        p = pit[f"foot_{s}"]
        out[f"heel_{s}"] = ankle + _foot_point(p, -body.heel_m, body.ankle_height_m)
        out[f"toe_{s}"] = ankle + _foot_point(p, body.toe_m, body.ankle_height_m)
    return {name: out[name] for name in POINTS}


def swing_foot(q: np.ndarray, dq: np.ndarray, stance: str,
               body: BodyModel | None = None) -> dict[str, np.ndarray]:
    """Swing foot pose and ankle velocity relative to the flat stance foot.

    Parameters
    ----------
    q, dq : ndarray, shape (..., 7)
        Joint angles (rad) and velocities (rad/s, or rad per stride for phase rates).
    stance : {"right", "left"}
        The flat stance foot.
    body : BodyModel, optional
        Segment lengths; default ``body_model()``.

    Returns
    -------
    dict of str to ndarray
        ``sole_min_z`` (..., m): lowest of heel and toe; ``pitch`` (..., rad);
        ``ankle_velocity`` (..., 2), m/s (or m per stride); ``pitch_rate`` (...).
    """
    body = body if body is not None else body_model()
    q, dq = _q(q), _q(dq)
    pts = points(q, stance, 0.0, body)
    sw = _SUFFIX[other_side(check_side(stance))]  # type: ignore[arg-type]
    pit = segment_pitches(q, stance)
    rate = segment_pitches(dq, stance)  # the pitch map is linear in q
    # Ankle = sum of segment vectors from the stance ankle; d/dt (L sin p, L cos p) =
    # L p' (cos p, -sin p) going up, and the opposite sign going down.
    vel = np.zeros((*q.shape[:-1], 2))
    chain = ((f"shank_{_SUFFIX[stance]}", body.shank_m, 1.0),
             (f"thigh_{_SUFFIX[stance]}", body.thigh_m, 1.0),
             (f"thigh_{sw}", body.thigh_m, -1.0), (f"shank_{sw}", body.shank_m, -1.0))
    for seg, length, sign in chain:
        p, w = pit[seg], rate[seg]
        vel += sign * length * np.stack([np.cos(p) * w, -np.sin(p) * w], axis=-1)
    sole = np.minimum(pts[f"heel_{sw}"][..., 1], pts[f"toe_{sw}"][..., 1])
    return {"sole_min_z": sole, "pitch": pit[f"foot_{sw}"], "ankle_velocity": vel,
            "pitch_rate": rate[f"foot_{sw}"]}
