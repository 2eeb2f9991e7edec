"""Named access to one compiled pinned-stance model, and the nominal dynamics.

:class:`Chain` maps the canonical joint order of :mod:`exo_gym.joints` to MuJoCo's
``qpos``/``qvel`` addresses of one model (they differ between the right- and
left-rooted trees) and reads named quantities. :class:`NominalDynamics` is what
controllers see: ``dynamics(q, dq, stance) -> (M, h)`` from models built with the
nominal parameters only, never from the (possibly perturbed) plant.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import mujoco.batch
import numpy as np

from exo_gym.joints import JOINT_NAMES, N_JOINTS, Side, check_side
from exo_gym.model.anthropometry import SEGMENTS


class Chain:
    """Index maps and named readers of one compiled model.

    Parameters
    ----------
    model : mujoco.MjModel
        A model from :func:`exo_gym.model.builder.build_spec`.
    stance : {"right", "left"}
        Which foot is its root.
    """

    def __init__(self, model: mujoco.MjModel, stance: Side) -> None:
        self.model = model
        self.stance: Side = stance
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
        self.qadr = np.array([model.jnt_qposadr[j] for j in jid], dtype=np.intp)
        self.dadr = np.array([model.jnt_dofadr[j] for j in jid], dtype=np.intp)
        # qpos index k holds canonical joint perm[k]; lets dense matrices be reordered.
        self.body_id = {n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n)
                        for n in SEGMENTS}
        self.site_id = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, i): i
                        for i in range(model.nsite)}
        self.root_body = self.body_id["foot_r" if stance == "right" else "foot_l"]
        # All bodies but the world, in MuJoCo's order: a slice reads without copying.
        self.body_slice = slice(1, model.nbody)
        self.body_mass = model.body_mass[1:].copy()
        self.body_inertia_y = model.body_inertia[1:, 1].copy()
        self.total_mass = float(self.body_mass.sum())
        self._ix = np.ix_(self.dadr, self.dadr)

    def set_state(self, data: mujoco.MjData, q: np.ndarray, dq: np.ndarray) -> None:
        """Write canonical-order joint positions (rad) and velocities (rad/s) into ``data``."""
        data.qpos[self.qadr] = q
        data.qvel[self.dadr] = dq

    def get_q(self, data: mujoco.MjData) -> np.ndarray:
        """Joint positions (rad), shape (7,), canonical order."""
        return data.qpos[self.qadr]

    def get_dq(self, data: mujoco.MjData) -> np.ndarray:
        """Joint velocities (rad/s), shape (7,), canonical order."""
        return data.qvel[self.dadr]

    def full_inertia(self, data: mujoco.MjData, out: np.ndarray) -> np.ndarray:
        """Dense joint-space inertia (kg m^2), canonical order; needs ``qM`` computed.

        Parameters
        ----------
        data : mujoco.MjData
            Data after ``mj_crb`` (or ``mj_forward``).
        out : ndarray, shape (7, 7)
            Scratch in MuJoCo order; overwritten.
        """
        mujoco.mj_fullM(self.model, data, out)
        return out[self._ix]

    def set_root_x(self, x: float) -> None:
        """Place the stance foot's ankle projection at world ``x`` (m), flat on the ground."""
        self.set_root_pose(x, 0.0, 0.0)

    def set_root_pose(self, x: float, z: float, pitch: float) -> None:
        """Place the stance foot's sole point at world (``x``, ``z``) (m), pitched by
        ``pitch`` (rad, about +y): where a foot that landed on the ground stands."""
        self.model.body_pos[self.root_body] = (x, 0.0, z)
        self.model.body_quat[self.root_body] = (math.cos(0.5 * pitch), 0.0,
                                                math.sin(0.5 * pitch), 0.0)

    def root_x(self) -> float:
        """World x (m) of the stance foot's ankle projection."""
        return float(self.model.body_pos[self.root_body, 0])

    def root_pitch(self) -> float:
        """Pitch (rad, about +y) the stance foot stands at (:meth:`set_root_pose`)."""
        w, _, y, _ = self.model.body_quat[self.root_body]
        return 2.0 * math.atan2(float(y), float(w))


class _SideBatch:
    """``n`` simulations of one stance's nominal model in MuJoCo's batch API, and the
    views :meth:`NominalDynamics.dynamics_many` reads and writes.

    One thread, and the simulations read the chain's own model (``set_models``), as
    :meth:`NominalDynamics.dynamics` does, so an edit of that model reaches both alike.
    The outputs are bound before the first call: the batch copies out only what is
    bound.

    Parameters
    ----------
    model : mujoco.MjModel
        The stance's nominal model.
    n : int
        Simulations.
    """

    def __init__(self, model: mujoco.MjModel, n: int) -> None:
        self.batch = mujoco.batch.Batch(model, n, nthread=1)
        self.batch.set_models(model)
        self.qpos, self.qvel = self.batch.bind("qpos"), self.batch.bind("qvel")
        self.inertia, self.bias = self.batch.bind("M"), self.batch.bind("qfrc_bias")


class NominalDynamics:
    """Nominal rigid-body model of the pinned chain, for controllers.

    ``dynamics(q, dq, stance)`` returns ``M`` (7x7, symmetric positive definite, kg m^2,
    armature included) and ``h = C(q, dq) dq + G(q)`` (N m) in the canonical joint
    order. Joint friction is not part of it: to a controller, friction is unmodelled.

    Parameters
    ----------
    models : dict
        ``{"right": MjModel, "left": MjModel}`` compiled from nominal parameters.
    torque_limits : ndarray, shape (7,)
        Actuator limits (N m).
    """

    joint_names: tuple[str, ...] = JOINT_NAMES

    def __init__(self, models: dict[str, mujoco.MjModel], torque_limits: np.ndarray) -> None:
        self.chains = {s: Chain(m, s) for s, m in models.items()}  # type: ignore[arg-type]
        self.datas = {s: mujoco.MjData(m) for s, m in models.items()}
        self.torque_limits = np.asarray(torque_limits, dtype=float).copy()
        self.total_mass_kg = self.chains["right"].total_mass
        self._scratch = np.zeros((N_JOINTS, N_JOINTS))
        self._bias = np.zeros(N_JOINTS)
        self._batches: dict[str, _SideBatch] = {}
        self._dense: dict[str, tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]] = {}

    def dynamics(self, q: np.ndarray, dq: np.ndarray, stance: str) -> tuple[np.ndarray, np.ndarray]:
        """Inertia matrix and bias forces of the chain pinned at the ``stance`` foot.

        Parameters
        ----------
        q : ndarray, shape (7,)
            Joint positions (rad), canonical order.
        dq : ndarray, shape (7,)
            Joint velocities (rad/s).
        stance : {"right", "left"}
            The pinned foot.

        Returns
        -------
        M : ndarray, shape (7, 7)
            Joint-space inertia (kg m^2).
        h : ndarray, shape (7,)
            Coriolis, centrifugal and gravity torques (N m).
        """
        try:
            chain = self.chains[stance]
        except KeyError:
            check_side(stance)
            raise
        d = self.datas[stance]
        chain.set_state(d, q, dq)
        m = chain.model
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_crb(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, self._bias)
        M = chain.full_inertia(d, self._scratch)
        return M, self._bias[chain.dadr].copy()

    def dynamics_many(self, q: np.ndarray, dq: np.ndarray,
                      stance: str | Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`dynamics` of ``n`` states at once, row by row the same bits.

        The states go through MuJoCo's batch API (position and velocity stages, one
        call per stance), not through one Python call each.

        Parameters
        ----------
        q, dq : ndarray, shape (n, 7)
            Joint positions (rad) and velocities (rad/s), canonical order.
        stance : str or sequence of str
            The pinned foot of every row, or of each row (``"right"``/``"left"``).

        Returns
        -------
        M : ndarray, shape (n, 7, 7)
            Joint-space inertias (kg m^2).
        h : ndarray, shape (n, 7)
            Coriolis, centrifugal and gravity torques (N m).
        """
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        if q.ndim != 2 or q.shape[1] != N_JOINTS or dq.shape != q.shape:
            raise ValueError(f"q and dq must both have shape (n, 7), got {q.shape} and "
                             f"{dq.shape}")
        n = q.shape[0]
        sides = [stance] * n if isinstance(stance, str) else list(stance)
        if len(sides) != n:
            raise ValueError(f"stance must be one side or {n} sides, got {len(sides)}")
        for s in set(sides):
            check_side(s)
        M = np.empty((n, N_JOINTS, N_JOINTS))
        h = np.empty((n, N_JOINTS))
        names = np.array(sides)
        for side, chain in self.chains.items():
            rows = np.flatnonzero(names == side)
            if rows.size == 0:
                continue
            b = self._batch(side, n)
            b.qpos[rows[:, None], chain.qadr] = q[rows]
            b.qvel[rows[:, None], chain.dadr] = dq[rows]
            try:
                # All rows (one stance for every copy, the usual case): no id list to check.
                b.batch.forward(None if rows.size == n else rows,
                                int(mujoco.mjtStage.mjSTAGE_VEL))
            except mujoco.batch.SimulationError as exc:
                i = int(exc.ids[0])
                raise RuntimeError(f"MuJoCo failed on row {i}: {b.batch.error(i)}") from exc
            idx, mask, ix = self._dense[side]
            full = np.where(mask, b.inertia[rows][:, idx], 0.0)
            M[rows] = full[:, ix[0], ix[1]]
            h[rows] = b.bias[rows][:, chain.dadr]
        return M, h

    def _batch(self, side: str, n: int) -> _SideBatch:
        """The batch of ``n`` simulations of the ``side`` model (made on first use)."""
        b = self._batches.get(side)
        if b is None or b.batch.nsim != n:
            m = self.chains[side].model  # type: ignore[index]
            b = _SideBatch(m, n)
            self._batches[side] = b
            if side not in self._dense:
                # Where mj_fullM puts each stored entry of the sparse inertia.
                probe = mujoco.MjData(m)
                probe.M[:] = np.arange(1, m.nM + 1)
                full = np.zeros((m.nv, m.nv))
                mujoco.mj_fullM(m, probe, full)
                idx = full.astype(np.intp) - 1
                mask = idx >= 0
                dadr = self.chains[side].dadr  # type: ignore[index]
                self._dense[side] = (np.where(mask, idx, 0), mask,
                                     (dadr[:, None], dadr[None, :]))
        return b

    def closed_chain(self, q: np.ndarray, dq: np.ndarray, stance: str
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The double-support model: the chain pinned at ``stance`` (the trailing foot)
        with the other foot's frame held, ``J ddq + J' dq = 0``.

        Parameters
        ----------
        q, dq : ndarray, shape (7,)
            Joint positions (rad) and velocities (rad/s), canonical order.
        stance : {"right", "left"}
            The pinned (trailing) foot.

        Returns
        -------
        M : ndarray, shape (7, 7)
            Joint-space inertia (kg m^2).
        h : ndarray, shape (7,)
            Coriolis, centrifugal and gravity torques (N m).
        J : ndarray, shape (3, 7)
            Jacobian of the held foot frame's x and z velocity (m/s) and pitch rate
            (rad/s) per joint rate, canonical columns.
        bias : ndarray, shape (3,)
            ``J' dq``: that frame's acceleration at ``ddq = 0`` (m/s^2, rad/s^2).

        Notes
        -----
        With the floor's wrench ``lam`` on the held foot (x and z force in N, pitch
        moment in N m) the dynamics are ``M ddq + h = tau + J^T lam``;
        :func:`constrained_acceleration` solves them for a torque.
        """
        M, h = self.dynamics(q, dq, stance)
        chain, d = self.chains[stance], self.datas[stance]
        m = chain.model
        body = chain.body_id["foot_l" if stance == "right" else "foot_r"]
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacBody(m, d, jacp, jacr, body)
        J = np.vstack((jacp[0], jacp[2], jacr[1]))
        mujoco.mj_jacDot(m, d, jacp, jacr, d.xpos[body], body)
        v = d.qvel
        bias = np.array([jacp[0] @ v, jacp[2] @ v, jacr[1] @ v])
        return M, h, J[:, chain.dadr], bias

    def gravity(self, q: np.ndarray, stance: str) -> np.ndarray:
        """Gravity torques G(q) (N m), shape (7,)."""
        return self.dynamics(q, np.zeros(N_JOINTS), stance)[1]


def constrained_acceleration(M: np.ndarray, h: np.ndarray, J: np.ndarray, bias: np.ndarray,
                             tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint accelerations of the closed chain under ``tau``: the projected dynamics.

    Solves ``M ddq + h = tau + J^T lam`` with ``J ddq + bias = 0`` (the held foot does
    not accelerate) by the constraint's Schur complement.

    Parameters
    ----------
    M, h, J, bias
        As returned by :meth:`NominalDynamics.closed_chain`.
    tau : ndarray, shape (7,)
        Joint torques (N m).

    Returns
    -------
    ddq : ndarray, shape (7,)
        Joint accelerations (rad/s^2).
    lam : ndarray, shape (3,)
        The floor's wrench on the held foot: x, z force (N), pitch moment (N m).
    """
    free = np.linalg.solve(M, tau - h)
    minv_jt = np.linalg.solve(M, J.T)
    lam = np.linalg.solve(J @ minv_jt, -(J @ free + bias))
    return free + minv_jt @ lam, lam
