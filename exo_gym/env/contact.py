"""Floating-base plant on a floor: stepping, contact readers, stance choice, harness.

Only this module steps the contact model (:mod:`exo_gym.model.contact`). It offers the
reader interface of :class:`exo_gym.env.physics.PinnedPhysics` (joint state, ZMP,
support, CoM, clearance), computed from the contacts that actually exist.

Stance (what ``obs["stance"]`` names, and the pinned model ``nominal.dynamics`` returns
outside the shared-support model of double support, :mod:`exo_gym.env.support`): the
environment hands it over once per step on the gait's schedule
(:meth:`ExoFaultContactEnv._update_stance`, when the leading foot is in contact); this
module adds the lost-ground rule
(:meth:`ContactPhysics.update_stance`): a stance foot that carries less than
``contact_n`` while the other carries more than ``touchdown_n`` for ``lost_dwell_s``
hands over to the loaded foot.

Harness (optional, off by default): a spring-damper from a trolley moving with the
pelvis to the pelvis, vertical only, pulling the pelvis towards ``harness_height_m``;
it pulls up only (a strap cannot push), and its force is reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from exo_gym.env import zmp as zmp_mod
from exo_gym.joints import Side, other_side
from exo_gym.model.chain import Chain
from exo_gym.model.contact import BASE_JOINTS


@dataclass(frozen=True)
class StanceRule:
    """Thresholds of the stance choice.

    Parameters
    ----------
    touchdown_n : float
        Vertical reaction (N) above which the other foot counts as loaded.
    contact_n : float
        Vertical reaction (N) above which a foot is in contact (and in the support
        polygon); below it the stance foot has lost the ground.
    lost_dwell_s : float
        How long (s) the stance foot must have lost the ground to a loaded other foot
        before stance passes to that foot.
    """

    touchdown_n: float = 50.0
    contact_n: float = 1.0
    lost_dwell_s: float = 0.01


@dataclass(frozen=True)
class Harness:
    """Body-weight-support harness on the pelvis.

    Parameters
    ----------
    stiffness_n_m : float
        Vertical stiffness (N/m); 0 switches the harness off.
    damping_n_s_m : float
        Vertical damping (N s/m).
    height_m : float
        Pelvis (hip joint) height (m) at which the strap is slack.
    """

    stiffness_n_m: float = 0.0
    damping_n_s_m: float = 0.0
    height_m: float = 0.0

    @property
    def active(self) -> bool:
        """True if the harness exerts force."""
        return self.stiffness_n_m > 0.0 or self.damping_n_s_m > 0.0


class ContactPhysics:
    """The contact plant with the reader interface of :class:`PinnedPhysics`.

    Parameters
    ----------
    model : mujoco.MjModel
        From :func:`exo_gym.model.contact.compile_contact`.
    n_substeps : int
        Physics steps per control step.
    stance_rule : StanceRule, optional
        Thresholds of the stance choice.
    harness : Harness, optional
        Pelvis support (off by default).
    settle_s : float
        At reset, time (s) the body is let sink into the floor with its joints held,
        so the episode starts with the contact loaded (0 places the soles exactly on
        the floor, unloaded).
    """

    def __init__(self, model: mujoco.MjModel, n_substeps: int,
                 stance_rule: StanceRule | None = None, harness: Harness | None = None,
                 settle_s: float = 0.1) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        c = Chain(model, "right")
        self.chain = c
        self.chains = {"right": c, "left": c}
        self.datas = {"right": self.data, "left": self.data}
        self.n_substeps = int(n_substeps)
        self.dt = float(model.opt.timestep) * self.n_substeps
        self.settle_s = float(settle_s)
        self.rule = stance_rule or StanceRule()
        self.harness = harness or Harness()
        self.stance: Side = "right"
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in BASE_JOINTS]
        self.base_qadr = np.array([model.jnt_qposadr[j] for j in jid], dtype=np.intp)
        self.base_dadr = np.array([model.jnt_dofadr[j] for j in jid], dtype=np.intp)
        self._sole_geom = {s: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"sole_{s[0]}")
                           for s in ("right", "left")}
        self._geom_side = {g: s for s, g in self._sole_geom.items()}
        self._sites = {k: c.site_id[k] for k in ("heel_r", "toe_r", "heel_l", "toe_l")}
        self._pelvis = c.body_id["pelvis"]
        self._trunk = c.body_id["trunk"]
        self._hip_site = c.site_id["hip"]
        self._foot = {"right": c.body_id["foot_r"], "left": c.body_id["foot_l"]}
        self._ankle_joint = {s: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT,
                                                  f"ankle_{s[0]}") for s in ("right", "left")}
        self._force6 = np.zeros(6)
        self._vel6 = np.zeros(6)
        self.foot_force_n = np.zeros(2)
        """Vertical ground reaction (N) on the right and left foot, last step."""
        self.cop_x = float("nan")
        self.harness_force_n = 0.0
        self._lost_s = 0.0
        self.landing = np.full(4, np.nan)
        self._warn_bad = np.array([int(w) for w in (mujoco.mjtWarning.mjWARN_BADQACC,
                                                    mujoco.mjtWarning.mjWARN_BADQVEL,
                                                    mujoco.mjtWarning.mjWARN_BADQPOS)])

    # ------------------------------------------------------------ state
    def reset(self, q: np.ndarray, dq: np.ndarray, stance: Side = "right",
              stance_x: float = 0.0) -> None:
        """Joint state (rad, rad/s) with the ``stance`` sole flat on the floor at rest.

        The ``stance`` foot's sole reference point is placed at ``x = stance_x`` (m), on
        the floor, level, and with zero velocity; the other foot follows from ``q``.
        """
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self.chain.set_state(d, q, dq)
        mujoco.mj_kinematics(m, d)
        if stance == "left":
            # Re-express the pose so that the left foot is level at the origin.
            foot = self._foot["left"]
            d.qpos[self.base_qadr[2]] = -self.body_pitch(foot)
            mujoco.mj_kinematics(m, d)
            pos = d.site_xpos[self.chain.site_id["sole_l"]]
            d.qpos[self.base_qadr[0]] -= pos[0]
            d.qpos[self.base_qadr[1]] -= pos[2]
            # Base velocity that holds the left foot at rest.
            mujoco.mj_forward(m, d)
            jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
            mujoco.mj_jacBody(m, d, jacp, jacr, foot)
            J = np.vstack([jacp[0], jacp[2], jacr[1]])
            rhs = -J[:, self.chain.dadr] @ dq
            d.qvel[self.base_dadr] = np.linalg.solve(J[:, self.base_dadr], rhs)
        d.qpos[self.base_qadr[0]] += stance_x
        if self.settle_s > 0.0:
            self._settle(q, d.qvel[self.base_dadr].copy(), dq)
        mujoco.mj_forward(m, d)  # cacc, cfrc_int included (the model's sensor)
        self.stance = stance
        self._lost_s = 0.0
        self.landing[:] = np.nan
        self.harness_force_n = 0.0
        self._read_contacts()

    def _settle(self, q: np.ndarray, base_vel: np.ndarray, dq: np.ndarray) -> None:
        """Let the body sink vertically into the floor to its static contact load.

        Placed with the soles exactly on the floor, the body carries no contact force and
        would drop into the floor at the first step (an impact of the whole weight).
        With the joint angles, the base x and the base pitch held, only the vertical
        base coordinate moves: the body sinks onto the soft contact and the contact's
        damping brings it to rest within ``settle_s``. Velocities are then restored. The
        pose changes by the static penetration alone (a fraction of a millimetre).
        """
        m, d, c = self.model, self.data, self.chain
        hold_q = np.concatenate([c.qadr, self.base_qadr[[0, 2]]])
        hold_v = np.concatenate([c.dadr, self.base_dadr[[0, 2]]])
        held = d.qpos[hold_q].copy()
        d.qvel[:] = 0.0
        for _ in range(round(self.settle_s / float(m.opt.timestep))):
            mujoco.mj_step(m, d)
            d.qpos[hold_q] = held
            d.qvel[hold_v] = 0.0
        d.qvel[c.dadr] = dq
        d.qvel[self.base_dadr] = base_vel
        d.qacc_warmstart[:] = 0.0
        d.time = 0.0

    def q(self) -> np.ndarray:
        """True joint positions (rad), shape (7,), a copy."""
        return self.chain.get_q(self.data)

    def dq(self) -> np.ndarray:
        """True joint velocities (rad/s), shape (7,), a copy."""
        return self.chain.get_dq(self.data)

    def base(self) -> np.ndarray:
        """Floating base (right foot frame) x (m), z (m), pitch (rad), a copy."""
        return self.data.qpos[self.base_qadr]

    def step(self, torque: np.ndarray, qfrc_extra: np.ndarray) -> bool:
        """Advance one control period; False if the simulation diverged.

        Parameters
        ----------
        torque : ndarray, shape (7,)
            Actuator torques (N m), canonical order.
        qfrc_extra : ndarray, shape (7,)
            Further joint torques (N m): interaction and disturbance.
        """
        m, d, c = self.model, self.data, self.chain
        d.ctrl[:] = torque
        d.qfrc_applied[c.dadr] = qfrc_extra
        h = self.harness
        for _ in range(self.n_substeps):
            if h.active:
                self._apply_harness()
            mujoco.mj_step(m, d)
        # cacc and cfrc_int: computed inside the last mj_step (the model's sensor).
        bad = int(d.warning.number[self._warn_bad].sum())
        ok = bool(bad == 0 and np.isfinite(d.qvel).all() and np.abs(d.qvel).max() < 1e3)
        if ok:
            self._read_contacts()
        return ok

    def _apply_harness(self) -> None:
        h, d = self.harness, self.data
        z = d.site_xpos[self._hip_site, 2]
        vel = self._vel6
        mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_SITE, self._hip_site, vel, 0)
        f = max(0.0, h.stiffness_n_m * (h.height_m - z) - h.damping_n_s_m * vel[5])
        self.harness_force_n = f
        d.xfrc_applied[self._pelvis, :] = 0.0
        d.xfrc_applied[self._pelvis, 2] = f
        # The force acts at the hip joint, not the pelvis CoM: add its moment.
        arm = d.site_xpos[self._hip_site] - d.xipos[self._pelvis]
        d.xfrc_applied[self._pelvis, 3:] = np.cross(arm, (0.0, 0.0, f))

    def _read_contacts(self) -> None:
        """Per-foot vertical reaction and the centre of pressure of all contacts."""
        m, d = self.model, self.data
        fz = self.foot_force_n
        fz[:] = 0.0
        sx = 0.0
        for i in range(d.ncon):
            con = d.contact[i]
            side = self._geom_side.get(int(con.geom[0])) or self._geom_side.get(int(con.geom[1]))
            if side is None:
                continue
            mujoco.mj_contactForce(m, d, i, self._force6)
            # Contact frame: first axis is the normal (world z on a flat floor).
            fn = float(self._force6[0]) * float(con.frame[2])
            fz[0 if side == "right" else 1] += fn
            sx += fn * float(con.pos[0])
        total = fz.sum()
        self.cop_x = sx / total if total > 1e-9 else float("nan")

    # ------------------------------------------------------------ stance
    def foot_interval(self, side: Side) -> tuple[float, float]:
        """Heel and toe x (m) of one foot."""
        k, xp = side[0], self.data.site_xpos
        return float(xp[self._sites[f"heel_{k}"], 0]), float(xp[self._sites[f"toe_{k}"], 0])

    def update_stance(self) -> bool:
        """Pass stance to the other foot if the stance foot has lost the ground to it.

        True if the stance foot carried less than ``contact_n`` while the other carried
        more than ``touchdown_n`` for ``lost_dwell_s``; the scheduled switch is the
        environment's.
        """
        r = self.rule
        st = 0 if self.stance == "right" else 1
        lost = self.foot_force_n[st] < r.contact_n and self.foot_force_n[1 - st] > r.touchdown_n
        self._lost_s = self._lost_s + self.dt if lost else 0.0
        if self._lost_s < r.lost_dwell_s:
            return False
        self.switch_stance()
        return True

    def switch_stance(self) -> None:
        """Pass stance to the other foot (the contact itself is whatever the floor gives)."""
        new = other_side(self.stance)
        self._record_landing(new)
        self.stance = new
        self._lost_s = 0.0

    def _record_landing(self, side: Side) -> None:
        d = self.data
        foot = self._foot[side]
        pitch = self.body_pitch(foot)
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_BODY, foot, vel, 0)
        sole = d.site_xpos[self.chain.site_id["sole_r" if side == "right" else "sole_l"]]
        self.landing[:] = (float(sole[2]), pitch, float(np.linalg.norm(vel[3:])), 0.0)

    # ------------------------------------------------------------ readers
    def zmp(self) -> tuple[float, float]:
        """ZMP x (m): multi-body formula and centre of pressure of all foot contacts."""
        return zmp_mod.zmp_multibody(self.chain, self.data), self.cop_x

    def com(self) -> np.ndarray:
        """Whole-body CoM (x, z) in m."""
        c = self.data.subtree_com[self.chain.root_body]
        return np.array([c[0], c[2]])

    def com_velocity(self) -> np.ndarray:
        """Whole-body CoM velocity (x, z) in m/s."""
        v = np.zeros(3)
        mujoco.mj_subtreeVel(self.model, self.data)
        v[:] = self.data.subtree_linvel[self.chain.root_body]
        return np.array([v[0], v[2]])

    def feet_x(self) -> dict[str, float]:
        """Heel and toe x (m) of both feet."""
        xp = self.data.site_xpos
        return {k: float(xp[i, 0]) for k, i in self._sites.items()}

    def ankle_x(self, side: Side) -> float:
        """World x (m) of a foot's ankle joint."""
        return float(self.data.xanchor[self._ankle_joint[side], 0])

    def in_contact(self) -> tuple[bool, bool]:
        """Whether the right and left foot carry more than ``contact_n``."""
        fz = self.foot_force_n
        return bool(fz[0] > self.rule.contact_n), bool(fz[1] > self.rule.contact_n)

    def swing_clearance(self) -> float:
        """Lowest height (m) of the swing foot's heel and toe above the floor."""
        sw = "l" if self.stance == "right" else "r"
        xp = self.data.site_xpos
        return float(min(xp[self._sites[f"heel_{sw}"], 2], xp[self._sites[f"toe_{sw}"], 2]))

    def support(self, double: bool | None = None) -> tuple[float, float]:
        """Support interval (x_min, x_max) in m over the feet actually in contact.

        ``double`` is ignored: contact decides. With no foot in contact the interval is
        empty, ``(nan, nan)``.
        """
        xp = self.data.site_xpos
        xs: list[float] = []
        for (side, on) in zip(("r", "l"), self.in_contact(), strict=True):
            if on:
                xs += [float(xp[self._sites[f"heel_{side}"], 0]),
                       float(xp[self._sites[f"toe_{side}"], 0])]
        if not xs:
            return float("nan"), float("nan")
        return min(xs), max(xs)

    def pelvis_height(self) -> float:
        """Hip joint height (m) above the floor."""
        return float(self.data.site_xpos[self._hip_site, 2])

    def body_pitch(self, body: int) -> float:
        """Pitch (rad) of a body in the world, about +y (a level foot or upright trunk: 0)."""
        xmat = self.data.xmat[body]  # row-major 3x3: [0, 0] at 0, [0, 2] at 2
        return float(np.arctan2(xmat[2], xmat[0]))

    def trunk_pitch(self) -> float:
        """Trunk pitch (rad) in the world, positive leaning forward (about +y)."""
        return self.body_pitch(self._trunk)
