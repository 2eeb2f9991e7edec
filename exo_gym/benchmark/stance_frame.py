"""The ZMP in the stance foot's frame, and the desired ZMP of the gait reference.

A stored trace has the ZMP and the support polygon in world x (m), which grows by a step
length every half stride: over a 20 s walk the support band is a few centimetres wide on
an axis metres long. The paper's Fig. 1 draws the ZMP against the desired one in the
frame of the stance foot, where the support is a fixed band. This module puts a trace in
that frame.

Frame. The foot whose heel strike began the current half stride of the reference
(the right foot for gait phase in [0, 0.5), the left in [0.5, 1)): on ``ExoFault-v0``
that is the pinned stance foot throughout (stance passes at each heel strike of the
reference), and it is the foot the designed ZMP is written relative to. With the
event-driven stance (``heel_strike="event"``, the default) the pinned foot trails
through double support, but the frame's foot is still the front one: the frame is the
same once both feet carry load, and a foot that lands after the reference's heel strike
is framed at the trailing foot until it carries load (the few control periods it is
late). A row's ZMP and
support are read at the instant its step started from (``docs/env.md``), one control
period before the row's time, so the phase is taken there: on the row of a heel strike
they still belong to the foot that was stance. Its ankle is
``x_a = support_max - toe`` (the foot's toe is the front edge of the support, in single
support and in double support alike, where the support runs from the trailing heel to
this foot's toe; ``toe`` is the ankle-to-toe length of the wearer's foot). On the contact
ground the support is the feet actually in contact, and with both down either foot may
be in front (a swing foot that lands before the reference's heel strike, a trailing
toe that scuffs): :func:`ankles_on_contact` follows which foot is where; rows in which
the frame's foot is not on the floor have no frame and are NaN. A rolled foot shortens
its horizontal extent by ``1 - cos(pitch)`` (under 2 mm for 10 deg). As in the ZMP
metrics, a row whose vertical ground reaction is below
:data:`~exo_gym.benchmark.metrics.LOAD_SHARE_MIN` of the body weight has no ZMP (the
ratio runs away as the reaction nears zero): NaN.

Desired ZMP. The ZMP that the reference motion (``q_ref`` and its derivatives, the
episode's own waist profile included) produces on the nominal multi-body model with that
foot pinned at the origin (:class:`exo_gym.gait.dynamics.ReferenceDynamics`): what the
controller would give by tracking perfectly on the nominal model. The reference is
periodic in the gait phase, so it is evaluated once on a phase grid of
:data:`PHASE_POINTS` points and interpolated.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from exo_gym.benchmark.metrics import LOAD_SHARE_MIN

PHASE_POINTS: Final[int] = 1000
"""Phase grid of the desired ZMP (one stride)."""


@dataclass(frozen=True)
class FootGeometry:
    """What places a trace in the stance foot's frame.

    Attributes
    ----------
    heel_m, toe_m : float
        Ankle-to-heel and ankle-to-toe lengths of the foot (m).
    stride_s : float
        Stride time of the reference (s).
    dt_s : float
        Control period (s).
    body_weight_n : float
        Weight of wearer and device (N).
    phase : ndarray, shape (M,)
        Phase grid in [0, 1).
    desired_m : ndarray, shape (M,)
        Desired ZMP (m) relative to the ankle of the frame's foot, on ``phase``.
    """

    heel_m: float
    toe_m: float
    stride_s: float
    dt_s: float
    body_weight_n: float
    phase: np.ndarray
    desired_m: np.ndarray


def desired_zmp(reference: Any, phase: np.ndarray) -> np.ndarray:
    """The ZMP of a gait reference on its nominal model, relative to the leading ankle.

    Parameters
    ----------
    reference : exo_gym.gait.reference.GaitReference
        The reference (its ``body`` is the nominal model).
    phase : ndarray, shape (M,)
        Gait phases in [0, 1).

    Returns
    -------
    ndarray, shape (M,)
        x (m) of the ZMP relative to the ankle of the foot that struck the ground at the
        start of the half stride (right for phase < 0.5).
    """
    from exo_gym.gait.dynamics import ReferenceDynamics

    phase = np.asarray(phase, dtype=float)
    q, dq, ddq = reference.evaluate_many(phase * reference.stride_time_s)
    rd = ReferenceDynamics(reference.body)
    out = np.empty(phase.size)
    for side, mask in (("right", phase < 0.5), ("left", phase >= 0.5)):
        if mask.any():
            out[mask] = rd.evaluate(q[mask], dq[mask], ddq[mask], side)["zmp"]
    return out


def gait_geometry(env_id: str, env_kwargs: Mapping[str, Any] | None, scenario: str,
                  seed: int) -> FootGeometry | None:
    """The foot and the desired ZMP of one episode's env, built and reset as the episode
    was.

    Parameters
    ----------
    env_id : str
        The env's id.
    env_kwargs : mapping, optional
        Its effective ``gym.make`` arguments (the record's ``env_kwargs``).
    scenario : str
        Scenario name.
    seed : int
        The episode's seed (a wearer's varied gait is drawn at reset).

    Returns
    -------
    FootGeometry or None
        None for an env without a gait reference and a wearer's body (the synthetic env).
    """
    from exo_gym.benchmark.episode import make_env

    env = make_env(scenario, dict(env_kwargs or {}), env_id)
    try:
        env.reset(seed=int(seed))
        u = env.unwrapped
        reference, body = getattr(u, "reference", None), getattr(u, "body", None)
        if reference is None or body is None or not hasattr(reference, "evaluate_many"):
            return None
        grid = np.arange(PHASE_POINTS) / PHASE_POINTS
        return FootGeometry(float(body.heel_m), float(body.toe_m),
                            float(reference.stride_time_s), float(u.dt),
                            float(u.body_weight_n), grid,
                            desired_zmp(reference, grid))
    finally:
        env.close()


_CACHE: dict[str, FootGeometry | None] = {}


def geometry_of(row: Mapping[str, Any]) -> FootGeometry | None:
    """:func:`gait_geometry` of a stored episode (a row of ``load_results``), cached on
    its env id, env arguments, scenario and seed."""
    kw = row.get("env_kwargs")
    kw = kw if isinstance(kw, Mapping) else {}
    env_id = str(row.get("env_id") or "ExoFault-v0")
    key = json.dumps([env_id, kw, str(row["scenario"]), int(row["seed"])], sort_keys=True,
                     default=str)
    if key not in _CACHE:
        _CACHE[key] = gait_geometry(env_id, kw, str(row["scenario"]), int(row["seed"]))
    return _CACHE[key]


def ankles_on_contact(on: np.ndarray, lo: np.ndarray, hi: np.ndarray, heel_m: float,
                      toe_m: float, lead_right: np.ndarray) -> np.ndarray:
    """The x (m) of each foot's ankle while it is on the floor, from the support.

    A foot alone on the floor spans the support (ankle ``hi - toe``). With both down the
    support runs from the rear heel to the front toe, and the ankles are ``lo + heel``
    and ``hi - toe``: a foot that was down alone on the row before keeps the one nearer
    to where it stood (a planted foot does not jump), and the other foot gets the other;
    through double support the feet keep their places. Both down from the first row: the
    reference's leading foot is the front one.

    Parameters
    ----------
    on : ndarray of bool, shape (N, 2)
        Feet in contact (right, left).
    lo, hi : ndarray, shape (N,)
        Support edges (m).
    heel_m, toe_m : float
        Ankle-to-heel and ankle-to-toe lengths (m).
    lead_right : ndarray of bool, shape (N,)
        The reference's leading foot is the right one.

    Returns
    -------
    ndarray, shape (N, 2)
        Right and left ankle x (m); NaN where the foot is off the floor.
    """
    n = on.shape[0]
    out = np.full((n, 2), np.nan)
    single = hi - toe_m
    rear, front = lo + heel_m, hi - toe_m
    right_front = bool(lead_right[0]) if n else True
    last = np.full(2, np.nan)
    for k in range(n):
        r, left = bool(on[k, 0]), bool(on[k, 1])
        if r and left:
            was = on[k - 1] if k else np.array([True, True])
            if not (was[0] and was[1]):
                alone = 0 if was[0] else 1 if was[1] else None
                if alone is not None and np.isfinite(last[alone]):
                    near_front = abs(last[alone] - front[k]) < abs(last[alone] - rear[k])
                    right_front = near_front if alone == 0 else not near_front
                else:
                    right_front = bool(lead_right[k])
            out[k] = (front[k], rear[k]) if right_front else (rear[k], front[k])
        elif r or left:
            out[k, 0 if r else 1] = single[k]
        last = np.where(np.isfinite(out[k]), out[k], last)
    return out


def stance_frame(trace: Mapping[str, np.ndarray],
                 geometry: FootGeometry | None) -> dict[str, np.ndarray]:
    """A trace's ZMP, support and desired ZMP in the stance foot's frame (module notes).

    Parameters
    ----------
    trace : mapping of str to ndarray
        A store trace: ``time`` (N,) s, ``zmp`` (N,) m, ``support`` (N, 2) m, and if
        recorded ``grf_z_n`` (N,) N and, on the contact ground, ``in_contact`` (N, 2) bool
        (right, left).
    geometry : FootGeometry or None
        The episode's foot and desired ZMP; None: the frame's origin is the support's
        rear edge and there is no desired ZMP.

    Returns
    -------
    dict of str to ndarray
        ``time`` (s), ``zmp``, ``lo``, ``hi`` (support edges) and ``desired`` (m, NaN
        without a geometry), all (N,) and relative to the frame's origin; ``origin``
        (m, world x of that origin).
    """
    t = np.asarray(trace["time"], dtype=float)
    sup = np.asarray(trace["support"], dtype=float).reshape(t.size, 2)
    zmp = np.asarray(trace["zmp"], dtype=float).reshape(t.size)
    lo, hi = sup[:, 0], sup[:, 1]
    if geometry is None:
        origin = lo.copy()
        desired = np.full(t.size, np.nan)
    else:
        phase = ((t - geometry.dt_s) / geometry.stride_s) % 1.0
        origin = hi - geometry.toe_m
        if "in_contact" in trace:
            on = np.asarray(trace["in_contact"], dtype=bool).reshape(t.size, 2)
            lead_right = phase < 0.5
            ankles = ankles_on_contact(on, lo, hi, geometry.heel_m, geometry.toe_m,
                                       lead_right)
            origin = np.where(lead_right, ankles[:, 0], ankles[:, 1])
        desired = np.interp(phase, geometry.phase, geometry.desired_m, period=1.0)
        if "grf_z_n" in trace:
            grf = np.asarray(trace["grf_z_n"], dtype=float).reshape(t.size)
            zmp = np.where(grf >= LOAD_SHARE_MIN * geometry.body_weight_n, zmp, np.nan)
    return {"time": t, "zmp": zmp - origin, "lo": lo - origin, "hi": hi - origin,
            "desired": desired, "origin": origin}
