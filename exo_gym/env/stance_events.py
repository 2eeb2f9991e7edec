"""Heel strike and toe-off as events of the pinned plant (``heel_strike="event"``).

Per copy, the stance follows the feet, not the clock:

* **Heel strike** when the swing foot's lowest sole point reaches the ground moving
  down (``clearance <= 0`` and falling since the last step), once it has left the
  ground (risen :data:`ARM_CLEARANCE_M` since its toe-off). The foot lands where it
  is (:meth:`exo_gym.env.physics.PinnedPhysics.touch_down`): the chain closes there and
  double support begins; the stance foot (the root) stays the trailing foot.
* **Toe-off** when the trailing foot's vertical load reaches zero (the floor would have
  to pull): the leading foot becomes the root where it stands
  (:meth:`~exo_gym.env.physics.PinnedPhysics.lift_off`).

The reference accommodates the feet (:meth:`StanceEvents.reference`):

* From a touchdown to the end of the designed double-support window the reference is
  the designed one moved onto the closed chain of the actual feet
  (:func:`exo_gym.env.support.close_reference`, the contact ground's closed-chain
  reference), and the nominal model carries the designed split of the load, handed
  over from the landing on over the window's length
  (:class:`exo_gym.env.support.SharedSupportDynamics`: the trailing foot's pinned model
  with the leading foot's share on its sole, blended into the leading foot's pinned
  model as that share goes from 90 % to all of the load, as on the contact ground).
  A foot that lands before the designed heel strike holds the window's start in the
  reference (half-phase 0) until the design reaches it.
* The design is a posture in the world over a flat stance foot. A foot that landed
  pitched (its lowest point on the ground, the sole not flat) becomes the root at that
  pitch; the stance ankle's reference then takes the pitch up
  (:data:`PITCH_TO_ANKLE` times the root's pitch), so the shank, pelvis and swing leg
  stay posed in the world as designed and the next foot lands as flat as the tracking
  allows. Without it each landing's pitch would carry into the next stance and add up
  stride after stride.
* A swing foot still in the air after the designed heel strike keeps going down: its
  leg's reference is the designed landing pose lowered, speeding up from rest to
  :data:`LANDING_SPEED_M_S` over :data:`DESCENT_RAMP_S`
  (:func:`exo_gym.env.support.lowered_leg`) while the rest follows the design. If it is
  still in the air at the end of the designed window, the reference clock stops there
  (the copy's reference lags its time by ``delay``) until the foot lands.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from exo_gym.env.support import (
    LIFTOFF_TAU_S,
    ShareTable,
    Support,
    blend_weight,
    close_reference,
    close_reference_rows,
    lowered_leg,
    planted_trailing_leg,
    support_loads,
)
from exo_gym.gait.design import DOUBLE
from exo_gym.gait.pattern import Lengths
from exo_gym.gait.reference import GaitReference
from exo_gym.joints import N_JOINTS, SIDES, leg_indices

LANDING_SPEED_M_S = 0.01
"""Speed (m/s) at which a late swing foot's reference keeps descending below the
designed landing point."""
DESCENT_RAMP_S = 0.02
"""Time (s) over which a late foot's reference speeds up to :data:`LANDING_SPEED_M_S`
(from rest, as the design lands: no step in the velocity reference)."""
ARM_CLEARANCE_M = 0.002
"""A foot that lifted off counts a touchdown only after it has risen this high (m):
until then it has not left the ground."""
LIFT_LOAD_FRACTION = 0.01
"""The trailing foot's load counts as zero below this fraction of body weight: toe-off
then releases at most that much load in one step."""
NO_LEAD = -1
PITCH_TO_ANKLE = -1.0
"""Stance ankle reference offset (rad) per radian of the root foot's pitch about +y:
the ankle angle that keeps the shank's orientation in the world when the foot under it
is pitched."""


def _descent(late: float) -> tuple[float, float, float]:
    """Depth (m), speed (m/s) and acceleration (m/s^2) of a late foot's reference,
    ``late`` s after the designed heel strike: it accelerates from rest to
    :data:`LANDING_SPEED_M_S` over :data:`DESCENT_RAMP_S`, then goes on at that speed."""
    v, tau = LANDING_SPEED_M_S, DESCENT_RAMP_S
    if late < tau:
        a = v / tau
        return 0.5 * a * late * late, a * late, a
    return v * (late - 0.5 * tau), v, 0.0


class StanceEvents:
    """The event state of ``n`` copies and their accommodated reference.

    Parameters
    ----------
    n : int
        Copies.
    reference : GaitReference
        The designed gait.
    table : ShareTable
        The designed split of the load over double support.
    lengths : Lengths
        Thigh and shank lengths (m) of the nominal model.
    dt : float
        Control period (s).
    """

    def __init__(self, n: int, reference: GaitReference, table: ShareTable,
                 lengths: Lengths, dt: float) -> None:
        self.gait, self.table, self.lengths, self.dt = reference, table, lengths, dt
        self.closed = np.zeros(n, dtype=bool)
        """The chain is closed at the leading foot (double support)."""
        self.delay = np.zeros(n)
        """How far (s) each copy's reference clock lags its time."""
        self.lead = np.full(n, NO_LEAD, dtype=np.int64)
        """The foot (0 right, 1 left) that last landed, while the designed window of
        its double support lasts; :data:`NO_LEAD` otherwise."""
        self.clear_prev = np.full(n, np.inf)
        self.armed = np.zeros(n, dtype=bool)
        """The swing foot has risen :data:`ARM_CLEARANCE_M` since it lifted off."""
        self.step = np.zeros(n)
        """Distance (m) from the trailing to the leading ankle at the last landing."""
        self.touch_time = np.zeros(n)
        """Time (s) of the last landing: the handover of the load runs from it."""
        self.last_rows = np.zeros((n, 3 * N_JOINTS))
        self.fade: list[Any] = [None] * n
        """Per copy: the trailing leg's correction fading out after a toe-off, as
        (joints, q offset, dq offset, start time), or None."""
        self.supports: list[Support | None] = [None] * n
        """Per copy: the nominal model's support in double support (None: pinned)."""
        self.root = np.ones(n, dtype=np.int64)
        """Per copy: the root (stance) foot, 0 right, 1 left."""
        self.root_pitch = np.zeros(n)
        """Per copy: the root foot's pitch (rad, about +y)."""

    def reset(self, i: int) -> None:
        """Copy ``i`` starts an episode: single support on the right foot, clock aligned."""
        self.closed[i] = False
        self.delay[i] = 0.0
        self.lead[i] = NO_LEAD
        self.clear_prev[i] = np.inf
        self.armed[i] = False
        self.step[i] = 0.0
        self.touch_time[i] = 0.0
        self.fade[i] = None
        self.supports[i] = None
        self.root[i] = 1
        self.root_pitch[i] = 0.0

    def _pitched(self, i: int, row: np.ndarray) -> np.ndarray:
        """``row`` (21,) with the stance ankle's pitch offset added (in place); also
        copy ``i``'s last row."""
        if self.root_pitch[i] != 0.0:
            row[leg_indices(SIDES[int(self.root[i])])[2]] += (PITCH_TO_ANKLE
                                                             * self.root_pitch[i])
        self.last_rows[i] = row
        return row

    def detect(self, ok: np.ndarray, clearance: np.ndarray, trail_fz: np.ndarray,
               weight_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The copies that touch down and those that lift off this step.

        Parameters
        ----------
        ok : ndarray of bool, shape (n,)
            Copies that stepped and are healthy.
        clearance : ndarray, shape (n,)
            Swing foot's lowest sole point above the ground (m).
        trail_fz : ndarray, shape (n,)
            Vertical load on the stance (root) foot (N).
        weight_n : ndarray, shape (n,)
            Each copy's body weight (N).

        Returns
        -------
        touch, lift : ndarray of bool, shape (n,)
        """
        closed = self.closed
        self.armed |= ok & ~closed & (clearance > ARM_CLEARANCE_M)
        touch = ok & ~closed & self.armed & (clearance <= 0.0) & (clearance < self.clear_prev)
        lift = ok & closed & (trail_fz <= LIFT_LOAD_FRACTION * weight_n)
        return touch, lift

    def landed(self, i: int, lead: int, step_m: float, t: float) -> None:
        """Copy ``i``'s foot ``lead`` (0 right, 1 left) landed ``step_m`` (m) ahead of the
        trailing ankle at time ``t`` (s): the chain is closed."""
        self.closed[i] = True
        self.touch_time[i] = t
        self.armed[i] = False
        self.lead[i] = lead
        self.step[i] = step_m

    def references(self, t: np.ndarray, stance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every copy's reference at its time (:meth:`reference`, the same bits): the
        copies in single support on the designed foot with nothing to accommodate but a
        fading toe-off correction take the design evaluated once per distinct time.

        Parameters
        ----------
        t : ndarray, shape (n,)
            Each copy's time (s) at the end of the step.
        stance : ndarray of int, shape (n,)
            Each copy's root foot (0 right, 1 left).

        Returns
        -------
        rows : ndarray, shape (n, 21)
        phase : ndarray, shape (n,)
        """
        n = t.size
        rows = np.empty((n, 3 * N_JOINTS))
        phase = np.empty(n)
        ref = self.gait
        plain: dict[float, list[int]] = {}
        pending: dict[str, list[Any]] = {}
        for i in range(n):
            t_ref = float(t[i]) - float(self.delay[i])
            p = ref.phase(t_ref)
            lead_d = 0 if p < 0.5 else 1
            if self._settle(i, lead_d, (p % 0.5) * 2.0) and lead_d == stance[i]:
                self.supports[i] = None
                phase[i] = p
                plain.setdefault(t_ref, []).append(i)
            else:
                out = self._accommodated(i, float(t[i]), int(stance[i]), defer=True)
                phase[i] = out[3]
                if len(out) == 5:
                    pending.setdefault(out[4][0], []).append((i, out))
                else:
                    rows[i] = self._pitched(i, self._faded(
                        i, np.concatenate(out[:3]), float(t[i])))
        for lead, items in pending.items():
            self._close_rows(lead, items, t, rows)
        for t_ref, idx in plain.items():
            row = ref.evaluate_stacked(t_ref)
            for i in idx:
                rows[i] = self._pitched(i, row.copy() if self.fade[i] is None else
                                        self._faded(i, row.copy(), float(t[i])))
        return rows, phase

    def _close_rows(self, lead: str, items: list[Any], t: np.ndarray, rows: np.ndarray) -> None:
        """The deferred closed-chain references of one leading foot, in one call of
        :func:`exo_gym.env.support.close_reference_rows`, into ``rows``."""
        idx = [i for i, _ in items]
        q, dq, ddq = (np.array([out[j] for _, out in items]) for j in range(3))
        s, rate, step = (np.array([out[4][j] for _, out in items]) for j in (1, 2, 3))
        qc, dqc, ddqc, ok = close_reference_rows(q, dq, ddq, lead, s, rate, step,  # type: ignore[arg-type]
                                                 self.lengths)
        for r, i in enumerate(idx):
            row = (np.concatenate((qc[r], dqc[r], ddqc[r])) if ok[r]
                   else np.concatenate((q[r], dq[r], ddq[r])))
            rows[i] = self._pitched(i, self._faded(i, row, float(t[i])))

    def reference(self, i: int, t: float, stance: int) -> tuple[Any, ...]:
        """Copy ``i``'s reference at its time ``t`` (s), after this step's events.

        Parameters
        ----------
        i : int
            Copy.
        t : float
            The copy's time (s) at the end of the step.
        stance : int
            Its root foot (0 right, 1 left).

        Returns
        -------
        row : ndarray, shape (21,)
            q, dq, ddq of the reference (rad, rad/s, rad/s^2).
        phase : float
            The reference's gait phase.
        """
        q, dq, ddq, phase = self._accommodated(i, t, stance)
        row = self._pitched(i, self._faded(i, np.concatenate((q, dq, ddq)), t))
        return row, phase

    def _faded(self, i: int, row: np.ndarray, t: float) -> np.ndarray:
        """``row`` (21,) with copy ``i``'s fading toe-off correction added (in place)."""
        fade = self.fade[i]
        if fade is None:
            return row
        if isinstance(fade[0], int):
            # The first step after a toe-off: the trailing leg's correction to fade.
            leg = list(leg_indices(SIDES[fade[0]]))
            rates = [N_JOINTS + j for j in leg]
            last = self.last_rows[i]
            fade = self.fade[i] = (leg, last[leg] - row[leg], last[rates] - row[rates], t)
        leg, q_off, dq_off, t0 = fade
        k = math.exp(-(t - t0) / LIFTOFF_TAU_S)
        if k < 1e-4:
            self.fade[i] = None
            return row
        row[leg] += k * q_off
        row[[N_JOINTS + j for j in leg]] += k * dq_off - (k / LIFTOFF_TAU_S) * q_off
        return row

    def lifted(self, i: int, trail: int, pitch: float) -> None:
        """Copy ``i``'s foot ``trail`` (0 right, 1 left) lifted off: its leg's closed-chain
        correction fades out over :data:`exo_gym.env.support.LIFTOFF_TAU_S`; the other
        foot, now the root, stands at ``pitch`` (rad, about +y)."""
        self.closed[i] = False
        self.fade[i] = (trail,)
        self.root[i] = 1 - trail
        self.root_pitch[i] = pitch

    def _settle(self, i: int, lead_d: int, s: float) -> bool:
        """Forget copy ``i``'s last landing once it has lifted off and the designed window
        is over (``lead_d``: the designed leading foot, ``s``: the half-phase); whether it
        then has none to accommodate."""
        if (self.lead[i] != NO_LEAD and not self.closed[i] and lead_d == self.lead[i]
                and s >= DOUBLE):
            self.lead[i] = NO_LEAD
        return self.lead[i] == NO_LEAD

    def _accommodated(self, i: int, t: float, stance: int, defer: bool = False
                      ) -> tuple[Any, ...]:
        """The reference of :meth:`reference` before the toe-off fade: q, dq, ddq, phase.

        With ``defer`` a closed-chain reference is not computed but returned as a fifth
        element, the arguments of :func:`exo_gym.env.support.close_reference` beyond the
        state (lead, s, s_rate, step), for :meth:`references` to compute over copies."""
        ref = self.gait
        T = ref.stride_time_s
        t_ref = t - self.delay[i]
        phase = ref.phase(t_ref)
        lead_d = 0 if phase < 0.5 else 1
        s = (phase % 0.5) * 2.0
        self.supports[i] = None
        self._settle(i, lead_d, s)
        swing = 1 - stance
        if not self.closed[i] and self.lead[i] == NO_LEAD and lead_d == swing:
            # The swing foot is late: it keeps going down; past the window, the clock waits.
            if s >= DOUBLE:
                t_ref = (math.floor(t_ref / (0.5 * T)) + DOUBLE) * 0.5 * T
                self.delay[i] = t - t_ref
                s = DOUBLE
                phase = ref.phase(t_ref)
            q, dq, ddq = ref.evaluate(t_ref)
            depth, rate, accel = _descent(0.5 * s * T)
            low = lowered_leg(q, dq, ddq, SIDES[swing], depth, rate, accel, self.lengths)
            if low is not None:
                q, dq, ddq = low
            return q, dq, ddq, phase
        q, dq, ddq = ref.evaluate(t_ref)
        if self.lead[i] == NO_LEAD:
            return q, dq, ddq, phase
        lead = SIDES[int(self.lead[i])]
        early = lead_d != self.lead[i]
        s_eff, rate = (0.0, 0.0) if early else (s, 2.0 / T)
        step_m = float(self.step[i])
        if self.closed[i]:
            s_load = min(DOUBLE, 2.0 * (t - self.touch_time[i]) / T)
            a, on_lead, on_trail = support_loads(self.table, lead, s_load, step_m, 1.0)
            self.supports[i] = Support(lead, blend_weight(a), on_lead, on_trail)
        if s_eff < DOUBLE:
            if defer:
                return q, dq, ddq, phase, (lead, s_eff, rate, step_m)
            closed = close_reference(q, dq, ddq, lead, s_eff, rate, step_m, self.lengths)
        else:
            # Closed past the designed window: the trailing foot stays where it is.
            closed = planted_trailing_leg(q, dq, ddq, lead, step_m, self.lengths)
        if closed is not None:
            q, dq, ddq = closed
        return q, dq, ddq, phase


__all__ = ["ARM_CLEARANCE_M", "LANDING_SPEED_M_S", "NO_LEAD", "PITCH_TO_ANKLE", "StanceEvents"]
