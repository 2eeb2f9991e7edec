"""``ExoFault-v0`` stepped ``num_envs`` at a time: :class:`ExoFaultVectorEnv`.

``gym.make_vec("ExoFault-v0", num_envs=n)`` gives this vector environment. It is the
same environment as ``n`` copies of ``gym.make("ExoFault-v0")`` in a
``gymnasium.vector.SyncVectorEnv``: for the same seeds the observations, rewards,
flags and ``info`` (batched the way ``SyncVectorEnv`` batches it, with its ``_key``
masks) are the same bit for bit, autoreset (next step) included; only the work is
organised differently:

* the plant of every copy is stepped in one call to MuJoCo's batch API
  (:class:`exo_gym.env.batch.PhysicsBatch`, one thread);
* what the single environment computes per step in Python (torque clipping, cuff
  forces, the two ZMPs, support and margin, the fall test, observation, rewards,
  ``info``) is computed for all copies at once with numpy, in the single
  environment's order of operations (so the same bits);
* the reference (and phase, stance, double support) is evaluated once per distinct
  time, not once per copy;
* the rare or stateful parts stay with each copy's own :class:`ExoFaultEnv`: reset,
  the stance switch with its impact map, and, for scenarios with faults, noise or a
  disturbance, the fault engine's calls (one per copy and step).

``ground="contact"`` and rendering are not batched: :func:`make_exo_vector_env` then
returns a ``SyncVectorEnv`` of single environments.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from itertools import repeat
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.vector.utils import batch_space

from exo_gym.env.batch import PhysicsBatch
from exo_gym.env.config import make_config
from exo_gym.env.exo_env import OBS_SIZE, OBSERVATION_STRUCTURE, ExoFaultEnv, action_array
from exo_gym.env.zmp import zmp_many
from exo_gym.faults.engine import NO_FAULT_TYPES
from exo_gym.joints import JOINT_NAMES, N_JOINTS, SIDES

MAX_ENVS = 65536
_S = OBSERVATION_STRUCTURE
_Q, _DQ, _QR, _DQR = _S["q"], _S["dq"], _S["q_ref"], _S["dq_ref"]
_REF = slice(_S["q_ref"].start, _S["ddq_ref"].stop)
_SIN, _COS, _STANCE = _S["phase"].start, _S["phase"].start + 1, _S["stance"].start
_FAULT_KEYS = ("active", "type", "torque_added", "sensor_error", "torque_noise",
               "torque_limit", "disturbance", "active_actuator", "active_sensor")


def make_exo_vector_env(num_envs: int = 1, **kwargs: Any) -> gym.vector.VectorEnv:
    """Vector entry point of ``ExoFault-v0`` (``gym.make_vec``).

    Parameters
    ----------
    num_envs : int
        Number of copies, 1 to 65536.
    **kwargs
        Keyword arguments of ``ExoFault-v0``; ``scenario`` may be a list of
        ``num_envs`` scenarios, one per copy.

    Returns
    -------
    gymnasium.vector.VectorEnv
        :class:`ExoFaultVectorEnv`; a ``SyncVectorEnv`` of single environments for
        ``ground="contact"`` or a ``render_mode``, which are not batched.
    """
    _check_num_envs(num_envs)
    if kwargs.get("ground", "pinned") == "contact" or kwargs.get("render_mode") is not None:
        from exo_gym.env.contact_env import make_exo_env

        per_copy = _copy_scenarios(kwargs.get("scenario", "nominal"), int(num_envs))
        return SyncVectorEnv([lambda sc=sc: make_exo_env(**{**kwargs, "scenario": sc})
                              for sc in per_copy])
    return ExoFaultVectorEnv(num_envs, **kwargs)


def _check_num_envs(num_envs: Any) -> None:
    if (isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer)
            or not 1 <= num_envs <= MAX_ENVS):
        raise ValueError(f"num_envs must be an integer in [1, {MAX_ENVS}], got {num_envs!r}")


def _copy_scenarios(scenario: Any, n: int) -> list[Any]:
    """The scenario of each of ``n`` copies: one for all, or a list or tuple of ``n``."""
    if not isinstance(scenario, list | tuple):
        return [scenario] * n
    if len(scenario) != n:
        raise ValueError(f"scenario must be one scenario or a list of num_envs={n} scenarios, "
                         f"got a list of {len(scenario)}")
    return list(scenario)


def _objects(values: Iterable[Any], count: int) -> np.ndarray:
    """A 1-D object array of the ``count`` ``values`` (tuples and lists kept as elements)."""
    return np.fromiter(values, dtype=object, count=count)


_SIDE_NAMES = np.array(SIDES, dtype=object)
_MASK_NAMES: dict[str, str] = {}  # info key -> its SyncVectorEnv mask key


def _groups(k: np.ndarray) -> list[tuple[int, Any]]:
    """``(value, rows)`` for each distinct step count in ``k`` (rows a mask or a slice)."""
    k0 = int(k[0])
    if (k == k0).all():
        return [(k0, slice(None))]
    return [(int(v), k == v) for v in np.unique(k).tolist()]


class ExoFaultVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` copies of ``ExoFault-v0`` (pinned ground) stepped together.

    Parameters
    ----------
    num_envs : int
        Number of copies, 1 to 65536.
    **kwargs
        Keyword arguments of ``ExoFault-v0`` (:class:`exo_gym.env.config.EnvConfig`),
        shared by every copy; ``ground`` must be ``"pinned"`` and ``render_mode`` None.
        ``scenario`` may also be a list of ``num_envs`` scenarios, one per copy (they
        must share the wearer's cuff stiffness and damping; their durations may differ).

    Attributes
    ----------
    scenarios : tuple of Scenario
        Each copy's scenario card.
    scenario : Scenario or None
        The card every copy shares, None when the copies' cards differ.

    Notes
    -----
    Seeds follow ``SyncVectorEnv``: ``reset(seed=s)`` seeds copy ``i`` with ``s + i``.
    Autoreset is gymnasium's next-step mode: the step after a copy's episode ended
    resets it (its action is ignored) and returns its first observation and reset
    ``info`` with reward 0 and both flags False. ``options={"reset_mask": mask}``
    resets only the masked copies.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (gymnasium's class attribute)
        "autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, **kwargs: Any) -> None:
        _check_num_envs(num_envs)
        per_copy = _copy_scenarios(kwargs.get("scenario", "nominal"), int(num_envs))
        cfg = make_config(**{**kwargs, "scenario": per_copy[0]})
        if cfg.ground != "pinned":
            raise ValueError("ExoFaultVectorEnv batches ground='pinned' only, got "
                             f"ground={cfg.ground!r}: use gym.make_vec('ExoFaultContact-v0', "
                             "num_envs=n, vectorization_mode='sync')")
        if cfg.render_mode is not None:
            raise ValueError("ExoFaultVectorEnv does not render (render_mode must be None); "
                             "render a single gym.make('ExoFault-v0', render_mode='rgb_array')")
        self.num_envs = int(num_envs)
        self.config = cfg
        self.envs = [ExoFaultEnv(**{**kwargs, "scenario": sc}) for sc in per_copy]
        e0 = self.envs[0]
        cuffs = {(env.cuffs.K, env.cuffs.B) for env in self.envs}
        if len(cuffs) > 1:
            raise ValueError("scenario: the copies' scenarios must share the wearer's cuff "
                             f"stiffness and damping (N/m, N s/m), got {sorted(cuffs)}")
        self.single_observation_space = e0.observation_space
        self.single_action_space = e0.action_space
        self.observation_space = batch_space(e0.observation_space, self.num_envs)
        self.action_space = batch_space(e0.action_space, self.num_envs)
        self.render_mode = None
        self.dt = e0.dt
        self.reference = e0.reference
        # What a controller reads (the same for every copy): the nominal model, the
        # observation layout and the scenario cards (their noise and uncertainty levels).
        self.nominal = e0.nominal
        self.observation_structure = e0.observation_structure
        self.scenarios: tuple[Any, ...] = tuple(env.scenario for env in self.envs)
        hashes = {sc.hash() for sc in self.scenarios}
        self.scenario = e0.scenario if len(hashes) == 1 else None
        self.torque_limits = e0.torque_limits.copy()
        # The limits repeated per copy: elementwise clipping in one contiguous loop.
        self._lim_n = np.tile(self.torque_limits, (self.num_envs, 1))
        self._neg_lim_n = -self._lim_n
        self._passive = all(env.fault_engine.is_passive for env in self.envs)
        self._interaction = cfg.interaction
        self._n_sub = cfg.n_substeps
        steps = {env.n_steps for env in self.envs}
        self._n_steps: Any = (e0.n_steps if len(steps) == 1
                              else np.array([env.n_steps for env in self.envs]))
        n = self.num_envs
        nb = e0.physics.model.nbody - 1
        # Body masses and y inertias per stance bank, (2, bodies, n): what zmp_many reads
        # (through a transpose) without a copy.
        self._mass = np.zeros((2, nb, n))
        self._iy = np.zeros((2, nb, n))
        # One bank of plants per stance. Without model uncertainty every copy's plant is
        # the same model but for where its stance foot stands: a bank then runs one
        # model with per-copy body positions.
        shared = all(getattr(sc.uncertainty, f) == 0.0 for sc in self.scenarios
                     for f in ("mass", "inertia", "com", "friction"))
        right, left = (_Bank([env.physics.chains[side].model for env in self.envs], shared,
                             e0.physics, side) for side in SIDES)
        self._banks: tuple[_Bank, _Bank] = (right, left)
        self._rows = np.arange(n)
        self._k = np.zeros(n, dtype=np.int64)
        self._stance = np.zeros(n, dtype=np.intp)
        self._obs = np.zeros((n, OBS_SIZE))
        self._q_prev = np.zeros((n, N_JOINTS))
        self._neg_margin = np.zeros(n)
        self._fell = np.zeros(n, dtype=bool)
        self._force_n = np.zeros((n, 4))
        # The last step's ZMP quantities, reported again by a step that diverges.
        self._lz = {"zmp": np.full(n, np.nan), "cop": np.full(n, np.nan),
                    "margin": np.full(n, np.nan), "double": np.ones(n, dtype=bool),
                    "lo": np.full(n, np.nan), "hi": np.full(n, np.nan),
                    "grf": np.full(n, np.nan)}
        self._autoreset = np.zeros(n, dtype=bool)
        self._everyone = np.ones(n, dtype=bool)  # the stepping mask when no copy resets
        self._everyone.flags.writeable = False
        # info["fault"]["type"] of a passive engine: the shared, immutable tuple per copy.
        self._no_types = _objects(repeat(NO_FAULT_TYPES, n), n)
        self._exact = np.ones(n, dtype=bool)  # the wearer intends the reference
        self._reward_names = e0.rewards.names
        self.closed = False

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every copy (or those of ``options["reset_mask"]``).

        Parameters
        ----------
        seed : int or list, optional
            ``s`` seeds copy ``i`` with ``s + i``; a list gives each copy its seed.
        options : dict, optional
            ``{"reset_mask": ndarray of bool, shape (num_envs,)}`` to reset some copies.

        Returns
        -------
        observations : ndarray, shape (num_envs, 38)
        info : dict
            Batched reset ``info`` of the reset copies (``SyncVectorEnv``'s layout).
        """
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)  # type: ignore[arg-type]
            if len(seeds) != n:
                raise ValueError(f"seed must be an int or a list of {n} seeds, got {seed!r}")
        mask = np.ones(n, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = options["reset_mask"]
            # The errors of SyncVectorEnv for the same mistakes.
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_:
                raise TypeError(f"options['reset_mask'] must be a numpy array of dtype bool, "
                                f"got {type(mask).__name__}")
            if mask.shape != (n,) or not mask.any():
                raise ValueError(f"options['reset_mask'] must have shape ({n},) and at least "
                                 f"one True, got {mask}")
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask):
            _, info = self.envs[i].reset(seed=seeds[i])
            self._adopt(int(i))
            infos = self._add_info(infos, info, int(i))
        self._autoreset[mask] = False
        return self._obs.copy(), infos

    def _adopt(self, i: int) -> None:
        """Make copy ``i``'s freshly reset state the batch's row ``i``."""
        env = self.envs[i]
        ph = env.physics
        self._banks[SIDES.index(ph.stance)].batch.load(i, ph.model, ph.data)
        for s, side in enumerate(SIDES):
            c = ph.chains[side]
            self._mass[s, :, i] = c.body_mass
            self._iy[s, :, i] = c.body_inertia_y
        self._k[i] = 0
        self._stance[i] = SIDES.index(ph.stance)
        self._obs[i] = env._obs
        self._q_prev[i] = env._q_meas_prev
        self._neg_margin[i] = 0.0
        self._fell[i] = False
        self._force_n[i] = env.cuffs.force_n
        self._exact[i] = env._intent is None or env._intent.exact
        for key, v in (("zmp", np.nan), ("cop", np.nan), ("margin", np.nan),
                       ("double", True), ("lo", np.nan), ("hi", np.nan), ("grf", np.nan)):
            self._lz[key][i] = v

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                 np.ndarray, dict[str, Any]]:
        """Step every copy one control period (reset those whose episode ended).

        Parameters
        ----------
        actions : array_like, shape (num_envs, 7)
            Commanded joint torques (N m) per copy: exactly that shape and a real
            numeric dtype (else ``ValueError``), as the single env's action; clipped to
            the limits before any arithmetic; non-finite values raise ``ValueError``
            (naming the copy and joints) in the copies that step.

        Returns
        -------
        observations : ndarray, shape (num_envs, 38)
        rewards : ndarray, shape (num_envs,)
        terminations, truncations : ndarray, shape (num_envs,), bool
        info : dict
            ``info`` of ``ExoFault-v0`` batched as ``SyncVectorEnv`` batches it.
        """
        # The common case (every copy steps, none diverges, one stance bank, one time)
        # takes short paths: whole-array writes instead of masked ones, scalars of the
        # reference broadcast instead of rows of it. The values are the same either way.
        n = self.num_envs
        a = action_array(actions, (n, N_JOINTS), "actions")
        resetting = self._autoreset
        any_reset = bool(resetting.any())
        stepping = ~resetting if any_reset else self._everyone
        # Clipped first (no arithmetic on a huge command), then one dot product of the
        # bounded torques screens for NaN; an infinite command is one that saturated.
        tau_cmd = np.minimum(np.maximum(a, self._neg_lim_n), self._lim_n)
        saturated = tau_cmd != a
        flat = tau_cmd.ravel()
        if not math.isfinite(flat.dot(flat)) or (saturated.any() and not np.isfinite(a).all()):
            bad = ~np.isfinite(a) & stepping[:, None]
            if bad.any():
                i = int(np.flatnonzero(bad.any(axis=1))[0])
                bad_j = [JOINT_NAMES[j] for j in np.flatnonzero(bad[i])]
                raise ValueError(f"action of env {i} is not finite for joint(s) {bad_j}: {a[i]}")
        live = np.flatnonzero(stepping) if any_reset else self._rows
        dt = self.dt
        k = self._k
        t = k * dt
        S = self._stance
        pick = _Picker(S)
        q, dq = self._joint_state(pick)
        envs = self.envs
        if self._passive:
            # The passive engine clips to the same limits again: the same values.
            tau_del = tau_cmd.copy()
            extra = None
        else:
            tau_del = tau_cmd.copy()
            extra = np.zeros((n, N_JOINTS))
            for i in live.tolist():
                eng = envs[i].fault_engine
                ti = float(t[i])
                tau_del[i] = eng.actuator(ti, tau_cmd[i], q[i], dq[i])
                extra[i] = eng.disturbance(ti)
        groups = _groups(k)
        synced = len(groups) == 1 and not any_reset  # one time, every copy stepping
        if self._interaction:
            if synced and self._exact.all():
                # Every copy's wearer intends the reference at the same time: one row.
                q_h, dq_h = self._obs[0, _QR], self._obs[0, _DQR]
            else:
                q_h, dq_h = self._obs[:, _QR], self._obs[:, _DQR]
            if not self._exact.all():
                q_h, dq_h = q_h.copy(), dq_h.copy()
                for i in live.tolist():
                    intent = envs[i]._intent
                    if intent is not None and not intent.exact:
                        qi, dqi, _ = intent.evaluate(float(t[i]))
                        q_h[i], dq_h[i] = qi, dqi
            cuff_tau, force_n = envs[0].cuffs.compute_many(q, dq, q_h, dq_h)
            # The single env adds the cuff torques to its disturbance (zero here):
            # 0 + x, which is x + 0 (a -0 becomes +0).
            extra = np.add(cuff_tau, 0.0, out=cuff_tau) if extra is None else extra + cuff_tau
            if any_reset:
                self._force_n[stepping] = force_n[stepping]
            else:
                self._force_n = force_n
        if extra is None:
            extra = np.zeros((n, N_JOINTS))
        # ---- physics
        banks = self._banks
        for b, bank in enumerate(banks):
            if pick.used[b]:
                bank.ctrl[:] = tau_del
                bank.qfrc[:, bank.dadr] = extra
        if pick.only >= 0 and not any_reset:
            failed = banks[pick.only].batch.step(self._n_sub)
        else:
            failed = np.zeros(n, dtype=bool)
            for b, bank in enumerate(banks):
                if pick.used[b]:
                    ids = np.flatnonzero((S == b) & stepping)
                    if ids.size:
                        failed |= bank.batch.step(self._n_sub, ids)
        k_new = k + stepping
        t_new = k_new * dt
        healthy = pick.of(banks, lambda bank, b: bank.healthy())
        ok = healthy & ~failed if failed.any() else healthy
        zmp, cop = pick.of(banks, lambda bank, b: bank.zmp(self._mass[b].T, self._iy[b].T),
                           pair=True)
        grf = pick.of(banks, lambda bank, b: bank.vertical_reaction())
        # ---- per distinct time: double support (at t), stance, phase, reference (at t_new)
        ref = self.reference
        if len(groups) == 1:
            kk = groups[0][0]
            double: Any = ref.double_support(kk * dt)
            tn = (kk + 1) * dt if synced else None
            if tn is not None:
                new_stance: Any = SIDES.index(ref.stance(tn))
                p = ref.phase(tn)
                phase: Any = np.full(n, p)
                ref_rows: Any = ref.evaluate_stacked(tn)
                sincos: Any = (math.sin(2 * math.pi * p), math.cos(2 * math.pi * p))
        else:
            double = np.zeros(n, dtype=bool)
            for kk, m in groups:
                double[m] = ref.double_support(kk * dt)
            tn = None
        if tn is None:
            new_stance = S.copy()
            phase = np.zeros(n)
            ref_rows = np.empty((n, 3 * N_JOINTS))
            sc = np.zeros((n, 2))
            for kk, m in _groups(k_new):
                tk = kk * dt
                new_stance[m] = SIDES.index(ref.stance(tk))
                p = ref.phase(tk)
                phase[m] = p
                ref_rows[m] = ref.evaluate_stacked(tk)
                sc[m] = (math.sin(2 * math.pi * p), math.cos(2 * math.pi * p))
            sincos = (sc[:, 0], sc[:, 1])
        lo, hi = pick.of(banks, lambda bank, b: bank.support(double), pair=True)
        finite = np.isfinite(zmp)
        margin = np.minimum(zmp - lo, hi - zmp)
        if not finite.all():
            margin[~finite] = -math.inf
        com = pick.of(banks, lambda bank, b: bank.com())
        clearance = pick.of(banks, lambda bank, b: bank.clearance())
        # ---- stance switches (each copy's own physics: impact map, new root)
        switched = (new_stance != S) & ok
        if any_reset:
            switched &= stepping
        landing = np.zeros((n, 4))
        sw_ids = np.flatnonzero(switched).tolist()
        for i in sw_ids:
            ph = envs[i].physics
            banks[S[i]].batch.save(i, ph.model, ph.data)
            ph.switch_stance()
            S[i] = SIDES.index(ph.stance)
            banks[S[i]].batch.load(i, ph.model, ph.data)
            landing[i] = ph.landing
            com[i] = ph.com()
            clearance[i] = ph.swing_clearance()
        if sw_ids:
            pick = _Picker(S)
        q_true, dq_true = self._joint_state(pick)
        if self._passive:
            q_meas = q_true
        else:
            q_meas = q_true.copy()
            for i in live.tolist():
                q_meas[i] = envs[i].fault_engine.sensor(float(t_new[i]), q_true[i])
        # ---- observation (rows that stepped and did not diverge)
        new_obs = np.empty_like(self._obs)
        new_obs[:, _Q] = q_meas
        dqo = new_obs[:, _DQ]
        np.subtract(q_meas, self._q_prev, out=dqo)
        dqo /= dt
        new_obs[:, _REF] = ref_rows
        new_obs[:, _SIN], new_obs[:, _COS] = sincos
        new_obs[:, _STANCE] = (S == 0)
        good = ok & stepping if any_reset else ok
        all_good = bool(good.all())
        # ---- fall, rewards, flags
        neg = np.where(margin < 0.0, self._neg_margin + dt, 0.0)
        if all_good:
            old_obs = self._obs
            self._obs = new_obs
            self._q_prev[:] = q_meas
            self._neg_margin = neg
            self._fell |= neg > self.config.fall_tolerance_s
        else:
            old_obs = self._obs.copy()
            self._obs[good] = new_obs[good]
            self._q_prev[good] = q_meas[good]
            self._neg_margin[good] = neg[good]
            self._fell[good] |= neg[good] > self.config.fall_tolerance_s
        terms = envs[0].rewards.compute_many(q_true - new_obs[:, _QR], margin, tau_cmd,
                                             self._force_n)
        names = self._reward_names
        reward = terms[names[0]] + terms[names[1]] + terms[names[2]] + terms[names[3]]
        terminated = self._fell & self.config.terminate_on_fall
        truncated = k_new >= self._n_steps
        all_ok = bool(ok.all())
        if all_ok:
            truncated &= ~terminated
        else:
            terminated[~ok] = True
            truncated &= ok & ~terminated
            reward[~ok] = 0.0
        if any_reset:
            self._k[stepping] = k_new[stepping]
        else:
            self._k = k_new
        # ---- info
        fault = self._fault_info(tau_cmd, tau_del, q_meas, q_true, live)
        bad_rows = ~ok & stepping
        lz = self._lz
        double_n = np.full(n, double) if np.ndim(double) == 0 else double
        zmp_info = {"zmp": zmp, "cop": cop, "margin": margin, "double": double_n,
                    "lo": lo, "hi": hi, "grf": grf}
        q_ref = new_obs[:, _QR].copy()
        dq_ref = new_obs[:, _DQR].copy()
        if all_good:
            for key, arr in zmp_info.items():
                lz[key][:] = arr
        else:
            if bad_rows.any():
                # A diverged copy reports its last step's ZMP quantities and reference.
                for key, arr in zmp_info.items():
                    arr[bad_rows] = lz[key][bad_rows]
                for i in np.flatnonzero(bad_rows).tolist():
                    phase[i] = ref.phase(float(t_new[i]))
                q_ref[bad_rows] = old_obs[bad_rows][:, _QR]
                dq_ref[bad_rows] = old_obs[bad_rows][:, _DQR]
                for name in names:
                    terms[name] = np.where(bad_rows, 0.0, terms[name])
            for key, arr in zmp_info.items():
                lz[key][good] = arr[good]
        info = self._batched({
            "time": t_new, "phase": phase, "q_true": q_true, "dq_true": dq_true,
            "q_ref": q_ref, "dq_ref": dq_ref, "torque_command": tau_cmd,
            "torque_delivered": tau_del, "saturated": saturated, "com": com,
            "cuff_force_n": self._force_n.copy(),
            "stance": _SIDE_NAMES[S],
            "stance_switched": switched, "landing": landing,
            "swing_clearance_m": clearance, "fell": self._fell.copy(),
            "diverged": ~ok, "fault": fault,
            "zmp": zmp, "zmp_cop": cop,
            "support": _objects(zip(lo.tolist(), hi.tolist(), strict=True), n),
            "zmp_margin": margin, "double_support": double_n, "grf_z_n": grf,
            **{f"reward_{k}": terms[k] for k in names},
        })
        obs = self._obs.copy()
        if any_reset:
            for i in np.flatnonzero(resetting).tolist():
                obs_i, info_i = envs[i].reset()
                self._adopt(i)
                obs[i] = obs_i
                reward[i] = 0.0
                terminated[i] = truncated[i] = False
                self._put_row(info, info_i, i)
        self._autoreset = terminated | truncated
        return obs, reward, terminated, truncated, info

    def _joint_state(self, pick: _Picker) -> tuple[np.ndarray, np.ndarray]:
        """Joint positions and velocities (canonical order) of every copy, (n, 7) each."""
        banks = self._banks
        return (pick.of(banks, lambda bank, b: bank.qpos[:, bank.qadr]),
                pick.of(banks, lambda bank, b: bank.qvel[:, bank.dadr]))

    # ------------------------------------------------------------------ info
    def _fault_info(self, tau_cmd: np.ndarray, tau_del: np.ndarray, q_meas: np.ndarray,
                    q_true: np.ndarray, live: np.ndarray) -> dict[str, Any]:
        """The ``fault`` entry of the batched ``info``."""
        n = self.num_envs
        if self._passive:
            shape = (n, N_JOINTS)
            return {
                "active": np.zeros(shape, dtype=bool),
                "type": self._no_types.copy(),
                "torque_added": tau_del - tau_cmd, "sensor_error": q_meas - q_true,
                "torque_noise": np.zeros(shape), "torque_limit": self._lim_n.copy(),
                "disturbance": np.zeros(shape),
                "active_actuator": np.zeros(shape, dtype=bool),
                "active_sensor": np.zeros(shape, dtype=bool),
            }
        rows = [self.envs[i].fault_engine.info() for i in range(n)]
        out: dict[str, Any] = {}
        for key in _FAULT_KEYS:
            vals = [r[key] for r in rows]
            out[key] = _objects(vals, n) if key == "type" else np.stack(vals)
        return out

    def _batched(self, values: dict[str, Any]) -> dict[str, Any]:
        """``values`` (each batched) with ``SyncVectorEnv``'s all-true ``_key`` masks."""
        masks = iter(np.ones((len(values), self.num_envs), dtype=bool))
        out: dict[str, Any] = {}
        for key, v in values.items():
            out[key] = self._batched(v) if type(v) is dict else v
            name = _MASK_NAMES.get(key)
            if name is None:
                name = _MASK_NAMES[key] = f"_{key}"
            out[name] = next(masks)
        return out

    def _put_row(self, info: dict[str, Any], row: dict[str, Any], i: int) -> None:
        """Write one copy's own ``info`` into row ``i`` of the batched ``info``."""
        for key, v in row.items():
            if isinstance(v, dict):
                self._put_row(info[key], v, i)
            else:
                info[key][i] = v

    def close_extras(self, **kwargs: Any) -> None:
        """Free the physics batches and the copies."""
        for bank in self._banks:
            bank.batch.close()
        for env in self.envs:
            env.close()




class _Picker:
    """Row-wise choice between the two stance banks' values, for stances ``S``."""

    def __init__(self, S: np.ndarray) -> None:
        self.right = S == 0
        n0 = int(self.right.sum())
        self.used = (n0 > 0, n0 < S.shape[0])
        self.only = 0 if not self.used[1] else 1 if not self.used[0] else -1

    def __call__(self, a: Any, b: Any) -> Any:
        """Rows of ``a`` where the stance is right, of ``b`` where it is left."""
        if self.only == 0:
            return a
        if self.only == 1:
            return b
        m = self.right.reshape((-1,) + (1,) * (np.ndim(a) - 1))
        return np.where(m, a, b)

    def of(self, banks: tuple[_Bank, _Bank], fn: Any, pair: bool = False) -> Any:
        """``fn(bank, index)`` of the banks in use, chosen row by row (members of a
        pair each)."""
        if self.only >= 0:
            return fn(banks[self.only], self.only)
        v = [fn(bank, b) for b, bank in enumerate(banks)]
        if not pair:
            return self(v[0], v[1])
        a, b = v
        return self(a[0], b[0]), self(a[1], b[1])


class _Bank:
    """The plants of every copy in one stance: a :class:`PhysicsBatch` and its readers.

    Row ``i`` is copy ``i``; it is live while that copy stands on this bank's foot.
    """

    def __init__(self, models: list[Any], shared: bool, physics: Any, side: str) -> None:
        self.batch = PhysicsBatch(models, shared)
        st, off = self.batch.state, self.batch.offset
        self.qpos, self.qvel = st[:, off["qpos"]], st[:, off["qvel"]]
        self.ctrl, self.qfrc = st[:, off["ctrl"]], st[:, off["qfrc_applied"]]
        chain, bound = physics.chains[side], physics._bound[side]
        self.qadr, self.dadr = chain.qadr, chain.dadr
        self.root = chain.root_body
        self.root_cop = int(chain.model.body_rootid[chain.root_body])
        self.heel, self.toe = bound.stance_heel, bound.stance_toe
        self.sw_heel, self.sw_toe = bound.swing_heel, bound.swing_toe
        self.feet = bound.feet
        warn = mujoco.mjtWarning
        self._bad = np.array([int(x) for x in (warn.mjWARN_BADQACC, warn.mjWARN_BADQVEL,
                                               warn.mjWARN_BADQPOS)])

    def healthy(self) -> np.ndarray:
        """Rows with no bad-state warning and bounded velocities (the single env's test)."""
        w = self.batch.warnings
        speed = np.abs(self.qvel)
        # |v| < 1e3 is False for NaN, as the single env's two-sided test is.
        if not w.any() and speed.max() < 1e3:
            return np.ones(w.shape[0], dtype=bool)
        return (speed < 1e3).all(axis=1) & ~w[:, self._bad].any(axis=1)

    def zmp(self, mass: np.ndarray, inertia_y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Multi-body ZMP and CoP x (m) of every row, as :class:`ZmpReader` gives them."""
        out = self.batch.out
        sc = out["subtree_com"]
        return zmp_many(out["xipos"][:, 1:], out["cvel"][:, 1:], out["cacc"][:, 1:],
                        sc[:, self.root], mass, inertia_y, out["cfrc_int"][:, self.root],
                        sc[:, self.root_cop])

    def vertical_reaction(self) -> np.ndarray:
        """Vertical ground reaction (N) on every row's stance foot, as
        :meth:`~exo_gym.env.physics.PinnedPhysics.vertical_reaction` gives it (a new array)."""
        return self.batch.out["cfrc_int"][:, self.root, 5].copy()

    def support(self, double: np.ndarray | bool) -> tuple[np.ndarray, np.ndarray]:
        """Support interval (m) of every row (new arrays): stance foot, or both feet where
        ``double`` (one bool for every row, or one per row)."""
        xp = self.batch.out["site_xpos"]
        if np.ndim(double) == 0:
            if not double:
                return xp[:, self.heel, 0].copy(), xp[:, self.toe, 0].copy()
            feet = xp[:, self.feet, 0]
            return np.minimum.reduce(feet, axis=1), np.maximum.reduce(feet, axis=1)
        feet = xp[:, self.feet, 0]
        lo = np.where(double, np.minimum.reduce(feet, axis=1), xp[:, self.heel, 0])
        hi = np.where(double, np.maximum.reduce(feet, axis=1), xp[:, self.toe, 0])
        return lo, hi

    def com(self) -> np.ndarray:
        """Whole-body CoM (x, z) in m of every row, shape (n, 2)."""
        return self.batch.out["subtree_com"][:, self.root, ::2].copy()

    def clearance(self) -> np.ndarray:
        """Swing-foot clearance (m) of every row."""
        xp = self.batch.out["site_xpos"]
        return np.minimum(xp[:, self.sw_heel, 2], xp[:, self.sw_toe, 2])
