"""SIMBICON-style balance: the wearer's reference adapts online to the body's state.

Yin, Loken and van de Panne (2007, "SIMBICON: simple biped locomotion control") keep a
biped upright with two feedback laws on top of joint-space tracking:

* the torso is held at its target pitch in the world *through the stance hip*;
* the swing hip's target is shifted by ``c_d d + c_v v``, with ``d`` the horizontal
  distance from the stance ankle to the centre of mass and ``v`` the CoM velocity, so a
  body falling forward steps further forward.

Here they act on the reference the exoskeleton tracks, as the wearer's own balance
would, and on the *deviations* from the designed gait (the designed gait already has
its nominal ``d`` and ``v``, which would otherwise be corrected away):

    stance hip:  delta = -k_t (theta_trunk - theta_trunk,ref)
    swing hip:   delta =  w(t) [c_d (d - d_ref) + c_v (v - v_ref)]

``theta_trunk,ref``, ``d_ref`` and ``v_ref`` come from the reference posture with the
stance foot flat (:mod:`exo_gym.gait.kinematics` and the nominal pinned model).
``w`` is 0 in double support and 1 in single support, so the trailing foot is never
pushed into the floor; the swing correction keeps its value through the landing and
decays with ``release_s`` once the foot is stance. Offsets pass a first-order low-pass
of time constant ``tau_s`` so the reference stays smooth (its rate is the filter's
derivative, added to ``dq_ref``); each offset is bounded by ``max_offset_rad``.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from exo_gym.gait.kinematics import segment_pitches
from exo_gym.joints import JOINT_NAMES, N_JOINTS, Side


def _check(name: str, value: float, lo: float, hi: float) -> float:
    v = float(value)
    if not lo <= v <= hi:
        raise ValueError(f"{name} must be in [{lo:g}, {hi:g}], got {value!r}")
    return v


class Simbicon:
    """Online reference offsets from CoM placement and trunk pitch feedback.

    Parameters
    ----------
    reference : GaitReference
        The designed gait (its body model gives ``d_ref`` and ``v_ref``).
    cd : float
        Swing-hip gain on the CoM position error (rad/m), in [0, 5].
    cv : float
        Swing-hip gain on the CoM velocity error (rad s/m), in [0, 5].
    torso_gain : float
        Stance-hip correction per trunk pitch error (rad/rad), in [0, 2].
    tau_s : float
        Low-pass time constant of the offsets (s), in (0, 0.5].
    max_offset_rad : float
        Bound of each offset (rad), in (0, 0.6].
    release_s : float
        Decay time constant (s) of a swing correction once its foot is stance.
    nominal_models : dict, optional
        ``{"right": MjModel, "left": MjModel}`` pinned models for the reference CoM;
        built from the reference's body when omitted.
    """

    def __init__(self, reference: Any, cd: float = 0.5, cv: float = 0.3,
                 torso_gain: float = 1.0, tau_s: float = 0.03, max_offset_rad: float = 0.3,
                 release_s: float = 0.15,
                 nominal_models: dict[str, mujoco.MjModel] | None = None) -> None:
        self.reference = reference
        self.cd = _check("simbicon_cd", cd, 0.0, 5.0)
        self.cv = _check("simbicon_cv", cv, 0.0, 5.0)
        self.torso_gain = _check("simbicon_torso_gain", torso_gain, 0.0, 2.0)
        self.tau_s = _check("tau_s", tau_s, 1e-4, 0.5)
        self.max_offset_rad = _check("max_offset_rad", max_offset_rad, 1e-6, 0.6)
        self.release_s = _check("release_s", release_s, 1e-3, 2.0)
        if nominal_models is None:
            from exo_gym.model.builder import compile_pair

            nominal_models = compile_pair(reference.body, friction=False)
        self._models = nominal_models
        self._datas = {s: mujoco.MjData(m) for s, m in nominal_models.items()}
        self._qadr = {}
        self._dadr = {}
        self._root = {}
        for s, m in nominal_models.items():
            ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
            self._qadr[s] = np.array([m.jnt_qposadr[j] for j in ids], dtype=np.intp)
            self._dadr[s] = np.array([m.jnt_dofadr[j] for j in ids], dtype=np.intp)
            foot = "foot_r" if s == "right" else "foot_l"
            self._root[s] = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, foot)
        self._hip = {"right": JOINT_NAMES.index("hip_r"), "left": JOINT_NAMES.index("hip_l")}
        self.reset()

    def reset(self) -> None:
        """Clear the filter state."""
        self._y = np.zeros(N_JOINTS)
        self._held = np.zeros(N_JOINTS)
        self.target = np.zeros(N_JOINTS)
        """Last unfiltered offset (rad), shape (7,)."""

    def reference_com(self, q_ref: np.ndarray, dq_ref: np.ndarray,
                      stance: Side) -> tuple[float, float]:
        """CoM x relative to the stance ankle (m) and CoM x velocity (m/s) of the reference.

        Parameters
        ----------
        q_ref, dq_ref : ndarray, shape (7,)
            Reference joint angles (rad) and velocities (rad/s).
        stance : {"right", "left"}
            The flat stance foot.
        """
        m, d = self._models[stance], self._datas[stance]
        d.qpos[self._qadr[stance]] = q_ref
        d.qvel[self._dadr[stance]] = dq_ref
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_subtreeVel(m, d)
        r = self._root[stance]
        return (float(d.subtree_com[r, 0] - d.xpos[r, 0]), float(d.subtree_linvel[r, 0]))

    def offset(self, t: float, stance: Side, com: np.ndarray, com_vel: np.ndarray,
               stance_ankle_x: float, trunk_pitch: float, dt: float,
               reference: tuple[np.ndarray, np.ndarray] | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """Advance the filter one control period and return the reference offsets.

        Parameters
        ----------
        t : float
            Time (s).
        stance : {"right", "left"}
            The stance foot.
        com, com_vel : ndarray, shape (2,)
            Whole-body CoM (x, z) in m and its velocity in m/s.
        stance_ankle_x : float
            World x of the stance ankle (m).
        trunk_pitch : float
            Trunk pitch in the world (rad, forward positive).
        dt : float
            Control period (s).
        reference : (q_ref, dq_ref), optional
            The designed reference at ``t`` (rad, rad/s; (7,) each) when the caller has
            it already; evaluated here otherwise.

        Returns
        -------
        offset : ndarray, shape (7,)
            Added to ``q_ref`` (rad).
        rate : ndarray, shape (7,)
            Added to ``dq_ref`` (rad/s).
        """
        if reference is None:
            q_ref, dq_ref, _ = self.reference.evaluate(t)
        else:
            q_ref, dq_ref = reference
        swing: Side = "left" if stance == "right" else "right"
        i_st, i_sw = self._hip[stance], self._hip[swing]
        held = self._held
        if self.reference.double_support(t):
            held *= np.exp(-dt / self.release_s)
        else:
            d_ref, v_ref = self.reference_com(q_ref, dq_ref, stance)
            held[i_sw] = (self.cd * ((com[0] - stance_ankle_x) - d_ref)
                          + self.cv * (com_vel[0] - v_ref))
            held[i_st] *= np.exp(-dt / self.release_s)
        target = held.copy()
        trunk_ref = float(segment_pitches(q_ref, stance)["trunk"])
        target[i_st] += -self.torso_gain * (trunk_pitch - trunk_ref)
        target = np.clip(target, -self.max_offset_rad, self.max_offset_rad)
        self.target = target
        a = dt / (self.tau_s + dt)
        rate = (target - self._y) * (a / dt)
        self._y = self._y + a * (target - self._y)
        return self._y.copy(), rate
