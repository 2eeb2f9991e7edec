"""Pinned-stance plant: two MuJoCo models (one rooted at each foot) and the switch.

Only this module steps MuJoCo. It reads named quantities (joint state, ZMP, support,
foot clearance); the environment decides what they mean.

Stance switch (heel strike of the reference, at 0 % and 50 % of the stride): the new
stance foot is placed flat on the ground with its ankle where it is, and becomes the
root of the other model. Joint positions carry over; joint velocities pass through the
rigid inelastic impact map of :mod:`exo_gym.env.impact`, which stops the landing foot
while conserving momentum (a landing at rest, as the reference prescribes, changes
nothing). The landing foot's height, pitch and speed just before the switch are
reported (``info["landing"]``), so the size of the flat-landing idealisation is
visible; with the reference tracked well they are small.
"""

from __future__ import annotations

import mujoco
import numpy as np

from exo_gym.env import zmp as zmp_mod
from exo_gym.env.impact import ImpactMap
from exo_gym.joints import Side, other_side
from exo_gym.model.chain import Chain


class PinnedPhysics:
    """The plant: stepping, stance switching and named readers.

    Parameters
    ----------
    models : dict
        ``{"right": MjModel, "left": MjModel}`` of the (possibly perturbed) plant.
    n_substeps : int
        Physics steps per control step.
    floating_models : dict, optional
        The same plant with a floating root (``compile_pair(..., floating=True)``) for the
        impact map; without it joint velocities are carried over unchanged.
    """

    def __init__(self, models: dict[str, mujoco.MjModel], n_substeps: int,
                 floating_models: dict[str, mujoco.MjModel] | None = None) -> None:
        self.impact = ImpactMap(floating_models) if floating_models is not None else None
        self.chains: dict[str, Chain] = {s: Chain(m, s) for s, m in models.items()}  # type: ignore[arg-type]
        self.datas = {s: mujoco.MjData(m) for s, m in models.items()}
        self.n_substeps = int(n_substeps)
        self._stance: Side = "right"
        self._sites: dict[str, dict[str, int]] = {
            s: {k: c.site_id[k] for k in ("heel_r", "toe_r", "heel_l", "toe_l")}
            for s, c in self.chains.items()
        }
        self.landing = np.full(4, np.nan)
        self._warn_bad = tuple(int(w) for w in (mujoco.mjtWarning.mjWARN_BADQACC,
                                                mujoco.mjtWarning.mjWARN_BADQVEL,
                                                mujoco.mjtWarning.mjWARN_BADQPOS))
        # Per-stance bindings for the per-step readers: views into each MjData (its
        # buffers never move) and the site indices the readers need, fixed once.
        self._bound = {s: _Bound(c, self.datas[s]) for s, c in self.chains.items()}
        self._b = self._bound["right"]

    @property
    def stance(self) -> Side:
        """The pinned foot, ``"right"`` or ``"left"``."""
        return self._stance

    @stance.setter
    def stance(self, side: Side) -> None:
        self._stance = side
        self._b = self._bound[side]

    @property
    def chain(self) -> Chain:
        """Chain of the current stance model."""
        return self.chains[self.stance]

    @property
    def data(self) -> mujoco.MjData:
        """MjData of the current stance model."""
        return self.datas[self.stance]

    @property
    def model(self) -> mujoco.MjModel:
        """MjModel of the current stance model."""
        return self.chains[self.stance].model

    def reset(self, q: np.ndarray, dq: np.ndarray, stance: Side = "right",
              stance_x: float = 0.0) -> None:
        """Set the state with the ``stance`` foot's ankle projection at ``stance_x`` (m)."""
        self.stance = stance
        for s, d in self.datas.items():
            mujoco.mj_resetData(self.chains[s].model, d)
        self.chain.set_root_x(stance_x)
        self.chain.set_state(self.data, q, dq)
        mujoco.mj_forward(self.model, self.data)  # cacc, cfrc_int included (sensor)
        self.landing[:] = np.nan

    def q(self) -> np.ndarray:
        """True joint positions (rad), shape (7,), a copy."""
        b = self._b
        return b.qpos[b.qadr]

    def dq(self) -> np.ndarray:
        """True joint velocities (rad/s), shape (7,), a copy."""
        b = self._b
        return b.qvel[b.dadr]

    def step(self, torque: np.ndarray, qfrc_extra: np.ndarray) -> bool:
        """Advance one control period.

        Parameters
        ----------
        torque : ndarray, shape (7,)
            Actuator torques (N m), canonical order (actuators are in that order).
        qfrc_extra : ndarray, shape (7,)
            Further joint torques (N m): interaction and disturbance.

        Returns
        -------
        bool
            False if the simulation diverged (non-finite state, or MuJoCo's reset after
            a bad qpos/qvel/qacc); the state is then left as MuJoCo left it.
        """
        b = self._b
        m, d = b.model, b.data
        b.ctrl[:] = torque
        b.qfrc_applied[b.dadr] = qfrc_extra
        step = mujoco.mj_step
        for _ in range(self.n_substeps):
            step(m, d)
        # After mj_step the derived fields (kinematics, velocities, qacc, and cacc and
        # cfrc_int, which the model's acceleration sensor has mj_step compute) belong to
        # the start of the last substep: a consistent set for the ZMP and the reaction.
        # MuJoCo answers a bad qpos/qvel/qacc by resetting the data and counting a
        # warning; a NaN velocity fails the comparison too.
        w = b.warnings
        i, j, k = self._warn_bad
        if w[i] or w[j] or w[k]:
            return False
        # Python comparisons on the floats (False for NaN) cost less than two reductions.
        return all(-1e3 < v < 1e3 for v in b.qvel.tolist())

    def switch_stance(self) -> None:
        """Pass stance to the other foot, pinned flat where its ankle is."""
        old_c, old_d = self.chain, self.data
        new: Side = other_side(self.stance)
        q, dq = old_c.get_q(old_d), old_c.get_dq(old_d)
        foot = old_c.body_id["foot_r" if new == "right" else "foot_l"]
        # Positions, then velocities, of the state the step ended in.
        mujoco.mj_kinematics(old_c.model, old_d)
        mujoco.mj_comPos(old_c.model, old_d)
        ankle = old_d.xpos[foot].copy()
        xmat = old_d.xmat[foot].reshape(3, 3)
        pitch = float(np.arctan2(xmat[0, 2], xmat[0, 0]))
        sole = old_d.site_xpos[old_c.site_id["sole_r" if new == "right" else "sole_l"]]
        vel = np.zeros(6)
        mujoco.mj_comVel(old_c.model, old_d)
        mujoco.mj_objectVelocity(old_c.model, old_d, mujoco.mjtObj.mjOBJ_BODY, foot, vel, 0)
        loss = 0.0
        if self.impact is not None:
            dq = self.impact.apply(self.stance, q, dq)
            loss = self.impact.energy_before_j - self.impact.energy_after_j
        self.landing[:] = (float(sole[2]), pitch, float(np.linalg.norm(vel[3:])), loss)
        self.stance = new
        c, d = self.chain, self.data
        c.set_root_x(float(ankle[0]))
        mujoco.mj_resetData(c.model, d)
        c.set_state(d, q, dq)
        d.time = old_d.time
        mujoco.mj_forward(c.model, d)

    # ----------------------------------------------------------------- readers
    def zmp(self) -> tuple[float, float]:
        """ZMP x (m): multi-body formula and stance-foot centre of pressure.

        The values of :func:`exo_gym.env.zmp.zmp_multibody` and
        :func:`exo_gym.env.zmp.zmp_cop` (same bits), read through bound views.
        """
        z = self._b.zmp
        return z.multibody(), z.cop()

    def vertical_reaction(self) -> float:
        """Vertical ground reaction on the stance foot (N), the ``f_z`` of
        :func:`exo_gym.env.zmp.zmp_cop` (``cfrc_int`` of the root body), at the instant
        :meth:`zmp` reads."""
        return float(self._b.wrench[5])

    def com(self) -> np.ndarray:
        """Whole-body CoM (x, z) in m."""
        return self._b.com_xz.copy()

    def feet_x(self) -> dict[str, float]:
        """Heel and toe x (m) of both feet."""
        s, xp = self._sites[self.stance], self.data.site_xpos
        return {k: float(xp[i, 0]) for k, i in s.items()}

    def swing_clearance(self) -> float:
        """Lowest height (m) of the swing foot's heel and toe above the ground."""
        b = self._b
        xp = b.site_xpos
        return float(min(xp[b.swing_heel, 2], xp[b.swing_toe, 2]))

    def support(self, double: bool) -> tuple[float, float]:
        """Support interval (x_min, x_max) in m: stance foot, or both feet if ``double``."""
        b = self._b
        xp = b.site_xpos
        if not double:
            return float(xp[b.stance_heel, 0]), float(xp[b.stance_toe, 0])
        xs = xp[b.feet, 0]
        return float(np.minimum.reduce(xs)), float(np.maximum.reduce(xs))


class _Bound:
    """One stance model's data views and indices, taken once (MjData buffers never move)."""

    def __init__(self, chain: Chain, data: mujoco.MjData) -> None:
        self.model, self.data = chain.model, data
        self.qadr, self.dadr = chain.qadr, chain.dadr
        self.qpos, self.qvel = data.qpos, data.qvel
        self.ctrl, self.qfrc_applied = data.ctrl, data.qfrc_applied
        self.warnings = data.warning.number
        self.site_xpos = data.site_xpos
        self.com_xz = data.subtree_com[chain.root_body][::2]
        self.zmp = zmp_mod.ZmpReader(chain, data)
        self.wrench = data.cfrc_int[chain.root_body]
        sid = chain.site_id
        st, sw = ("r", "l") if chain.stance == "right" else ("l", "r")
        self.stance_heel, self.stance_toe = sid[f"heel_{st}"], sid[f"toe_{st}"]
        self.swing_heel, self.swing_toe = sid[f"heel_{sw}"], sid[f"toe_{sw}"]
        self.feet = np.array([sid["heel_r"], sid["toe_r"], sid["heel_l"], sid["toe_l"]])
