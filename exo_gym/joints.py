"""The one definition of exo_gym's joints: names, order, sign conventions, ranges.

Every other module asks this one for an index (``JOINT_INDEX["knee_r"]``) or a
name; nothing else hard-codes a joint position.

Frames and signs
----------------
The model is planar (sagittal): x points forward (walking direction), z up, and every
hinge turns about the world y axis (pointing to the walker's left). A positive
rotation about +y turns z towards x, i.e. it tips an upright segment forward.

Joint angles follow the clinical convention, **flexion positive**:

* ``waist``: trunk flexion relative to the pelvis (trunk leaning forward).
* ``hip_*``: hip flexion (thigh forward relative to the pelvis).
* ``knee_*``: knee flexion (shank backward relative to the thigh).
* ``ankle_*``: ankle dorsiflexion (toes up relative to the shank).

With absolute segment pitches (rotation about +y, zero when a segment is in its
standing posture) ``p_pelvis``, ``p_trunk``, ``p_thigh``, ``p_shank``, ``p_foot``::

    waist =  p_trunk - p_pelvis
    hip   =  p_pelvis - p_thigh
    knee  =  p_shank - p_thigh
    ankle =  p_shank - p_foot

so, going from the proximal to the distal body, the child's pitch relative to its
parent is ``AXIS_SIGN[j] * angle``. :data:`AXIS_SIGN` is the hinge axis (as a
multiple of +y) for a joint whose parent is the proximal body; a model rooted at a
foot reverses the stance leg's joints and uses the opposite sign.
"""

from __future__ import annotations

from typing import Final, Literal

import numpy as np

JOINT_NAMES: Final[tuple[str, ...]] = (
    "waist",
    "hip_r",
    "knee_r",
    "ankle_r",
    "hip_l",
    "knee_l",
    "ankle_l",
)
"""Canonical joint order of every 7-vector in exo_gym (actions, observations, info)."""

N_JOINTS: Final[int] = len(JOINT_NAMES)
JOINT_INDEX: Final[dict[str, int]] = {name: i for i, name in enumerate(JOINT_NAMES)}

Side = Literal["right", "left"]
SIDES: Final[tuple[Side, Side]] = ("right", "left")
SIDE_SUFFIX: Final[dict[str, str]] = {"right": "_r", "left": "_l"}

LEG_JOINTS: Final[dict[str, tuple[str, str, str]]] = {
    "right": ("hip_r", "knee_r", "ankle_r"),
    "left": ("hip_l", "knee_l", "ankle_l"),
}
"""Hip, knee and ankle of each leg, proximal to distal."""

KIND: Final[dict[str, str]] = {name: name.split("_")[0] for name in JOINT_NAMES}
"""Joint kind without the side: ``waist``, ``hip``, ``knee`` or ``ankle``."""

AXIS_SIGN: Final[dict[str, float]] = {"waist": 1.0, "hip": -1.0, "knee": 1.0, "ankle": -1.0}
"""Hinge axis as a multiple of +y for a positive (flexion) angle, parent proximal."""

# Human-plausible ranges (deg), flexion positive; wide enough for gait and recovery,
# narrow enough to keep a diverging controller from folding the model through itself.
RANGE_DEG: Final[dict[str, tuple[float, float]]] = {
    "waist": (-30.0, 60.0),
    "hip": (-40.0, 120.0),
    "knee": (-5.0, 140.0),
    "ankle": (-50.0, 40.0),
}

# Default actuator torque limits (N m). See exo_gym.model.anthropometry.ExoHardware.
TORQUE_LIMIT_NM: Final[dict[str, float]] = {
    "waist": 150.0,
    "hip": 150.0,
    "knee": 150.0,
    "ankle": 200.0,
}


def leg_indices(side: Side) -> tuple[int, int, int]:
    """Indices of a leg's hip, knee and ankle in the canonical order.

    Parameters
    ----------
    side : {"right", "left"}
        The leg.

    Returns
    -------
    tuple of int
        ``(hip, knee, ankle)`` indices into a 7-vector.
    """
    check_side(side)
    hip, knee, ankle = LEG_JOINTS[side]
    return JOINT_INDEX[hip], JOINT_INDEX[knee], JOINT_INDEX[ankle]


def check_side(side: str) -> Side:
    """Validate a stance/leg name.

    Parameters
    ----------
    side : str
        ``"right"`` or ``"left"``.

    Returns
    -------
    str
        The same name, typed.

    Raises
    ------
    ValueError
        If ``side`` is neither.
    """
    if side not in SIDES:
        raise ValueError(f"stance/side must be 'right' or 'left', got {side!r}")
    return side  # type: ignore[return-value]


def other_side(side: Side) -> Side:
    """The contralateral leg (``"right"`` <-> ``"left"``)."""
    return "left" if check_side(side) == "right" else "right"


def range_rad() -> tuple[np.ndarray, np.ndarray]:
    """Joint ranges in radians in canonical order.

    Returns
    -------
    lower, upper : ndarray, shape (7,)
        Lower and upper joint limits (rad).
    """
    lo = np.array([np.deg2rad(RANGE_DEG[KIND[n]][0]) for n in JOINT_NAMES])
    hi = np.array([np.deg2rad(RANGE_DEG[KIND[n]][1]) for n in JOINT_NAMES])
    return lo, hi


def joint_index(name: str) -> int:
    """Index of a joint by name, with a clear error for an unknown name.

    Parameters
    ----------
    name : str
        One of :data:`JOINT_NAMES`.

    Returns
    -------
    int
        Its index in the canonical order.
    """
    try:
        return JOINT_INDEX[name]
    except KeyError:
        raise ValueError(f"unknown joint {name!r}; allowed: {', '.join(JOINT_NAMES)}") from None
