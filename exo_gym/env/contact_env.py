"""``ExoFaultContact-v0``: the exoskeleton on a floor, with real contact and real falls.

Same scenarios, faults, metrics, observation, ``info`` and API as ``ExoFault-v0``
(:class:`exo_gym.env.exo_env.ExoFaultEnv`); what differs:

* the plant has a planar floating base and box feet in frictional contact with the
  floor (:mod:`exo_gym.model.contact`), stepped by :class:`exo_gym.env.contact.ContactPhysics`;
* stance (``obs["stance"]``, the foot of the pinned nominal model) passes to the
  leading foot once per step, when the designed ZMP crosses into it and that foot is in
  contact, or to whichever foot holds the body when the stance foot has lost the ground
  (:meth:`ExoFaultContactEnv._update_stance`, :mod:`exo_gym.env.contact`);
* the ZMP is the multi-body formula and the centre of pressure of all foot contacts;
  the support interval spans the feet actually in contact;
* a fall is real: the episode ends when the hip height drops below
  ``fall_height_fraction`` of its standing value or the trunk pitches past
  ``fall_trunk_pitch_deg`` (the ZMP margin is reported, not used);
* optionally (``balance="simbicon"``) the reference adapts online as a wearer's balance
  would (:mod:`exo_gym.gait.balance`), and a body-weight-support harness can hold the
  pelvis (off by default, and off in the leaderboard).

Extra ``info`` keys: ``foot_force_n`` (vertical reaction on right and left foot, N),
``in_contact`` (bool pair), ``pelvis_height_m``, ``trunk_pitch_rad``, ``base``
(x, z, pitch of the floating base), ``harness_force_n``, ``balance_offset`` (rad, (7,),
the balance adaptation added to the reference).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from exo_gym.env.contact import ContactPhysics, Harness, StanceRule
from exo_gym.env.exo_env import OBSERVATION_STRUCTURE, ExoFaultEnv
from exo_gym.env.zmp import support_margin
from exo_gym.gait.balance import Simbicon
from exo_gym.joints import N_JOINTS, Side
from exo_gym.model.builder import JointParams
from exo_gym.model.contact import ContactParams, compile_contact


class ExoFaultContactEnv(ExoFaultEnv):
    """The exoskeleton with a floating base and foot-floor contact.

    Keyword arguments: those of :class:`exo_gym.env.config.EnvConfig`; ``ground`` is
    forced to ``"contact"``.
    """

    physics: ContactPhysics  # type: ignore[assignment]

    def __init__(self, **kwargs: Any) -> None:
        kwargs["ground"] = "contact"
        super().__init__(**kwargs)
        cfg = self.config
        self.balance = (Simbicon(self.reference, cd=cfg.simbicon_cd, cv=cfg.simbicon_cv,
                                 torso_gain=cfg.simbicon_torso_gain,
                                 nominal_models={s: c.model
                                                 for s, c in self.nominal.chains.items()})
                        if cfg.balance == "simbicon" else None)
        self._offset = np.zeros(N_JOINTS)
        self._standing_hip_m = self.body.ankle_height_m + self.body.shank_m + self.body.thigh_m
        self._fall_height_m = cfg.fall_height_fraction * self._standing_hip_m
        self.switch_half_phase = _zmp_crossing(self.reference, self.body)

    # ------------------------------------------------------------ construction
    def _compile(self, body: Any, jp: JointParams) -> tuple[dict[str, mujoco.MjModel],
                                                            dict[str, mujoco.MjModel]]:
        cfg = self.config
        m = compile_contact(body, joints=jp, friction=cfg.friction, timestep_s=self._timestep,
                            contact=ContactParams(friction=cfg.foot_friction))
        return {"right": m, "left": m}, {}

    def _new_physics(self, models: dict[str, mujoco.MjModel],  # type: ignore[override]
                     floating: dict[str, mujoco.MjModel]) -> ContactPhysics:
        cfg = self.config
        b = self.body
        harness = Harness(cfg.harness_stiffness_n_m, cfg.harness_damping_n_s_m,
                          b.ankle_height_m + b.shank_m + b.thigh_m)
        return ContactPhysics(models["right"], cfg.n_substeps, StanceRule(), harness)

    # ------------------------------------------------------------ step parts
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """As :meth:`ExoFaultEnv.reset`: the right foot at heel strike, both soles flat."""
        self._offset = np.zeros(N_JOINTS)
        if self.balance is not None:
            self.balance.reset()
        obs, info = super().reset(seed=seed, options=options)
        st = self.scheduled_stance(0.0)
        self.physics.stance = st
        obs[OBSERVATION_STRUCTURE["stance"]] = self._obs[OBSERVATION_STRUCTURE["stance"]] = (
            1.0 if st == "right" else 0.0)
        info["stance"] = st
        return obs, info

    def scheduled_stance(self, t: float) -> Side:
        """The pinned foot the schedule asks for at ``t`` (s).

        The designed ZMP passes from the trailing to the leading foot during double
        support; the pinned model of a foot holds only while the ZMP is over that foot,
        so stance passes when the designed ZMP reaches the middle of the overlap of the
        trailing toe and the leading heel (half-phase :attr:`switch_half_phase`).
        """
        phase = self.reference.phase(t)
        half = (phase % 0.5) * 2.0
        lead: Side = "right" if phase < 0.5 else "left"
        if half >= self.switch_half_phase:
            return lead
        return "left" if lead == "right" else "right"

    def _update_stance(self, t: float) -> bool:
        """Scheduled hand-over (:meth:`scheduled_stance`) once the new foot touches the
        floor; a stance foot that has lost the ground to the other also hands over."""
        ph = self.physics
        target = self.scheduled_stance(t)
        if target != ph.stance and ph.in_contact()[0 if target == "right" else 1]:
            ph.switch_stance()
            return True
        return ph.update_stance()

    def _update_fall(self, margin: float) -> None:
        ph = self.physics
        limit = np.deg2rad(self.config.fall_trunk_pitch_deg)
        if ph.pelvis_height() < self._fall_height_m or abs(ph.trunk_pitch()) > limit:
            self._fell = True

    def _zmp_info(self, zmp_mb: float, zmp_cop: float, t: float) -> dict[str, Any]:
        ph = self.physics
        on = ph.in_contact()
        support = ph.support()
        margin = (support_margin(zmp_mb, support) if np.isfinite(zmp_mb) and any(on)
                  else -np.inf)
        return {"zmp": zmp_mb, "zmp_cop": zmp_cop, "support": support,
                "zmp_margin": margin, "double_support": bool(on[0] and on[1])}

    def _write_obs(self, q_meas: np.ndarray, t: float) -> None:
        super()._write_obs(q_meas, t)
        if self.balance is None:
            return
        ph = self.physics
        q_ref, dq_ref, ddq_ref = self._ref_now
        off, doff = self.balance.offset(t, ph.stance, ph.com(), ph.com_velocity(),
                                        ph.ankle_x(ph.stance), ph.trunk_pitch(), self.dt,
                                        reference=(q_ref, dq_ref))
        self._offset = off
        o, s = self._obs, OBSERVATION_STRUCTURE
        o[s["q_ref"]] += off
        o[s["dq_ref"]] += doff
        self._ref_now = (q_ref + off, dq_ref + doff, ddq_ref)

    def _info(self, tau_cmd: np.ndarray, tau_del: np.ndarray, saturated: np.ndarray, *,
              switched: bool, diverged: bool, reward_terms: dict[str, float]) -> dict[str, Any]:
        info = super()._info(tau_cmd, tau_del, saturated, switched=switched, diverged=diverged,
                             reward_terms=reward_terms)
        ph = self.physics
        info["foot_force_n"] = ph.foot_force_n.copy()
        info["in_contact"] = ph.in_contact()
        info["pelvis_height_m"] = ph.pelvis_height()
        info["trunk_pitch_rad"] = ph.trunk_pitch()
        info["base"] = ph.base()
        info["harness_force_n"] = ph.harness_force_n
        info["balance_offset"] = self._offset.copy()
        return info



def _zmp_crossing(reference: Any, body: Any) -> float:
    """Half-phase in double support at which the designed ZMP reaches the middle of the
    overlap between the trailing toe and the leading heel (relative to the leading ankle)."""
    from exo_gym.gait.design import DOUBLE, zmp_reference

    d = reference.design
    step = d.pattern.step
    mid = 0.5 * ((body.toe_m - step) - body.heel_m)
    s = np.linspace(0.0, DOUBLE, 2001)
    z = zmp_reference(s, step, d.p_start)
    idx = np.flatnonzero(z >= mid)
    return float(s[idx[0]]) if idx.size else DOUBLE


def make_exo_env(**kwargs: Any) -> ExoFaultEnv:
    """Entry point of ``ExoFault-v0``: the pinned env, or the contact env for
    ``ground="contact"`` (the same as ``ExoFaultContact-v0``)."""
    if kwargs.get("ground", "pinned") == "contact":
        return ExoFaultContactEnv(**kwargs)
    return ExoFaultEnv(**kwargs)
