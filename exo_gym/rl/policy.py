"""A trained agent as a benchmark policy: :func:`load_policy` and :class:`AgentPolicy`.

An agent directory (``baselines/agents/<name>/``) holds (see :mod:`exo_gym.rl.agent_format`)::

    policy.pt          the policy network's weights (a torch state dict)
    agent.json         how to rebuild the network (algorithm, policy class, arguments)
    obs_norm.json      observation normalisation statistics (absent: none)
    config.yml         the exact hyperparameter entry it was trained with
    training.json      algorithm, key, seed, budget, command, versions, evaluation

None of it is unpickled. A directory holding an SB3 ``model.zip`` instead (a training
run's own output), or a path to such a zip, loads only with ``trust_pickle=True``: SB3
reads parts of a zip with cloudpickle, which can run code.

:class:`AgentPolicyVector` runs an agent on the copies of a vector env and
:class:`AgentPolicy`, its one-copy case, on one env. Both take the env's own (1 kHz)
observations and reproduce the training wrappers exactly: observation normalisation, the
agent's action recomputed every ``k`` calls and held otherwise, the unit action mapped to
torque (pure, or as a bounded correction of a model-based controller that runs on every
call).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exo_gym.joints import N_JOINTS
from exo_gym.rl.agent_format import AGENT_FILE, WEIGHTS_FILE, is_pickle_free, load_network
from exo_gym.rl.config import AgentSpec, parse_entry, read_hyperparams
from exo_gym.rl.types import algorithm_class
from exo_gym.rl.wrappers import TorqueMap, hold_steps, make_controller

MODEL_FILE = "model.zip"
"""An SB3 zip (training checkpoints; loads only with ``trust_pickle=True``)."""
OBS_NORM_FILE = "obs_norm.json"
CONFIG_FILE = "config.yml"
TRAINING_FILE = "training.json"


@dataclass(frozen=True)
class ObsNormalizer:
    """VecNormalize's observation transform: clip((obs - mean) / sqrt(var + eps), +-clip).

    Attributes
    ----------
    mean, var : ndarray, shape (n_obs,)
        Running statistics of the training observations.
    clip_obs : float
        Bound of the normalised observation.
    epsilon : float
        Variance floor.
    """

    mean: np.ndarray
    var: np.ndarray
    clip_obs: float
    epsilon: float

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Normalised observation (same shape)."""
        return np.clip((obs - self.mean) / np.sqrt(self.var + self.epsilon),
                       -self.clip_obs, self.clip_obs)

    @classmethod
    def from_vecnormalize(cls, venv: Any) -> ObsNormalizer:
        """Copy the statistics of an SB3 ``VecNormalize``."""
        return cls(np.array(venv.obs_rms.mean, dtype=np.float64),
                   np.array(venv.obs_rms.var, dtype=np.float64),
                   float(venv.clip_obs), float(venv.epsilon))

    def save(self, path: str | Path) -> None:
        """Write as JSON (floats round-trip exactly)."""
        data = {"mean": self.mean.tolist(), "var": self.var.tolist(),
                "clip_obs": self.clip_obs, "epsilon": self.epsilon}
        Path(path).write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")

    @classmethod
    def load(cls, path: str | Path) -> ObsNormalizer:
        """Read :meth:`save`'s JSON."""
        d = json.loads(Path(path).read_text(encoding="utf-8"))
        return cls(np.array(d["mean"], dtype=np.float64), np.array(d["var"], dtype=np.float64),
                   float(d["clip_obs"]), float(d["epsilon"]))


class AgentPolicyVector:
    """An agent over the ``n`` copies of a vector env; :class:`AgentPolicy` is its
    one-copy case, so row ``i`` is the agent on copy ``i`` alone, bit for bit.

    The model runs on each due copy's observation alone (a batch of one, so that the
    network's arithmetic does not depend on the number of copies); the hold counters,
    the torque map and a residual agent's base controller (``controllers.make_vector``)
    work on all copies at once.

    Parameters
    ----------
    model : stable_baselines3 BasePolicy
        Trained policy network (or an SB3 model: anything with ``predict``,
        ``observation_space`` and ``action_space``) with a [-1, 1]^7 action space.
    spec : AgentSpec
        Agent rate, residual settings (the rest is informative here).
    venv : gymnasium.vector.VectorEnv
        ``gym.make_vec("ExoFault-v0", num_envs=n, ...)``: its ``unwrapped.dt``,
        ``torque_limits`` and, for a residual agent, the controller's needs.
    obs_norm : ObsNormalizer or None
        Observation normalisation.
    name : str
        Display name.
    training_budget : dict, optional
        What the agent's training cost (see ``training.json``).
    """

    uses_ground_truth = False
    controller: Any
    """A residual agent's base controller (None for a pure agent)."""
    features: Any
    """The fault features of a fault-aware agent (:class:`exo_gym.rl.features.FaultFeatures`;
    None for others)."""

    def __init__(self, model: Any, spec: AgentSpec, venv: Any, obs_norm: ObsNormalizer | None,
                 name: str = "agent", training_budget: dict[str, Any] | None = None) -> None:
        self._setup(model, spec, venv.unwrapped, venv.single_observation_space.shape,
                    int(venv.num_envs), obs_norm, name, training_budget)
        if spec.fault_features is not None:
            from exo_gym.rl.features import FaultFeatures

            self.features = FaultFeatures(venv, spec.fault_features, vector=True)
        if spec.residual_fraction is not None:
            from exo_gym import controllers

            params = spec.controller_params
            self.controller = (controllers.make_vector(spec.controller, venv) if params is None
                               else controllers.make_vector(spec.controller, venv,
                                                            params_path=False, **dict(params)))
        self.reset()

    def _setup(self, model: Any, spec: AgentSpec, base: Any, obs_shape: tuple[int, ...], n: int,
               obs_norm: ObsNormalizer | None, name: str,
               training_budget: dict[str, Any] | None) -> None:
        _check_model(model, obs_shape, spec.fault_features is not None)
        self.num_envs = n
        self.model, self.spec, self.name = model, spec, name
        self.training_budget = dict(training_budget or {})
        self.obs_norm = obs_norm
        self.k = hold_steps(float(base.dt), spec.agent_hz)
        self.torque_map = TorqueMap(base.torque_limits, spec.residual_fraction)
        self.controller = None
        self.features = None
        # The held unit actions keep the model's dtype (its action space's: float32).
        self._dtype = np.dtype(getattr(model.action_space, "dtype", np.float32))

    def reset(self, seed: int | None = None, mask: Any = None) -> None:
        """Forget the held actions (of the copies in ``mask``, default all) and reset the
        base controller's copies."""
        n = self.num_envs
        if mask is None:
            self._calls = np.zeros(n, dtype=np.int64)
            self._held = np.zeros((n, N_JOINTS), dtype=self._dtype)
            self._correction = np.zeros((n, N_JOINTS))
        else:
            rows = np.asarray(mask, dtype=bool).reshape(n)
            self._calls[rows] = 0
            self._held[rows] = 0.0
            self._correction[rows] = 0.0
        if self.controller is not None:
            self._reset_controller(seed, mask)
        if self.features is not None:
            self.features.reset(mask=mask)

    def _reset_controller(self, seed: int | None, mask: Any) -> None:
        self.controller.reset(mask=mask)

    def agent_action(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """The model's unit action (7,) for one env observation (normalised here)."""
        x = self.obs_norm(obs) if self.obs_norm is not None else obs
        action, _ = self.model.predict(x, deterministic=deterministic)
        return np.asarray(action).reshape(N_JOINTS)

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """Joint torques (N m, (n, 7)) for one observation per copy, shape (n, n_obs);
        ``episode_start`` (n bools) resets those copies first."""
        arr = np.asarray(obs, dtype=np.float64)
        n = self.num_envs
        if arr.ndim != 2 or arr.shape[0] != n:
            raise ValueError(f"obs must have shape ({n}, n_obs) for {n} copies, got "
                             f"{arr.shape}")
        if episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(n)
            if starts.any():
                self.reset(mask=starts)
        return self._torques(arr, deterministic), state

    def _torques(self, arr: np.ndarray, deterministic: bool) -> np.ndarray:
        """Torques (n, 7) for observations (n, n_obs): the agent's held unit actions
        mapped by the torque map, around the base controller's torques if residual; the
        fault features (if any) then advance on the observations and these torques."""
        feats = None if self.features is None else self.features.values()
        for i in np.flatnonzero(self._calls % self.k == 0).tolist():
            x = arr[i] if feats is None else np.concatenate([arr[i], feats[i]])
            self._held[i] = self.agent_action(x, deterministic)
        self._calls += 1
        corr = self.torque_map.scale * np.clip(self._held.astype(np.float64), -1.0, 1.0)
        if self.controller is None:
            tau = corr
        else:
            base = self._base_torques(arr)
            lim = self.torque_map.limits
            tau = np.clip(base + corr, -lim, lim)
            self._correction = tau - base
        if self.features is not None:
            self.features.update(arr, tau)
        return tau

    def _base_torques(self, arr: np.ndarray) -> np.ndarray:
        base, _ = self.controller.predict(self._rows(arr))
        return np.asarray(base).reshape(self.num_envs, N_JOINTS)

    def _rows(self, x: np.ndarray) -> np.ndarray:
        """What the base controller and the diagnostics take of a (n, ...) array: all."""
        return x

    def diagnostics(self) -> dict[str, Any]:
        """Residual agents: the base controller's diagnostics and ``residual_torque_nm``
        ((n, 7); (7,) for :class:`AgentPolicy`); pure agents: none."""
        if self.controller is None:
            return {}
        out = dict(self.controller.diagnostics())
        out["residual_torque_nm"] = self._rows(self._correction).copy()
        return out

    @property
    def diagnostics_none_as_nan(self) -> tuple[str, ...]:
        """The base controller's diagnostics whose NaN is the single one's None."""
        return tuple(getattr(self.controller, "diagnostics_none_as_nan", ()))

    def observe_info(self, info: dict[str, Any]) -> None:
        """Ground truth is not used."""


class AgentPolicy(AgentPolicyVector):
    """An SB3 model plus its wrappers, in the benchmark's policy shape: the one-copy case
    of :class:`AgentPolicyVector` on one env, its base controller the single one
    (``controllers.make``).

    Parameters
    ----------
    model, spec, obs_norm, name, training_budget
        As for :class:`AgentPolicyVector`.
    env : gymnasium.Env
        The env it will control (its ``unwrapped.dt``, ``torque_limits`` and, for a
        residual agent, the controller's needs).
    """

    def __init__(self, model: Any, spec: AgentSpec, env: Any, obs_norm: ObsNormalizer | None,
                 name: str = "agent", training_budget: dict[str, Any] | None = None) -> None:
        base = env.unwrapped
        self._setup(model, spec, base, base.observation_space.shape, 1, obs_norm, name,
                    training_budget)
        if spec.fault_features is not None:
            from exo_gym.rl.features import FaultFeatures

            self.features = FaultFeatures(env, spec.fault_features)
        if spec.residual_fraction is not None:
            self.controller = make_controller(env, spec.controller, spec.controller_params)
        self.reset()

    def _reset_controller(self, seed: int | None, mask: Any) -> None:
        self.controller.reset(seed=seed)

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """Joint torque (N m, float64, (7,), or (1, 7) for a batched observation) for one
        env-rate observation ((n_obs,) or (1, n_obs)); ``episode_start`` True resets
        first, ``state`` is passed through."""
        if episode_start is not None and bool(np.any(episode_start)):
            self.reset()
        arr = np.asarray(obs, dtype=np.float64)
        batched = arr.ndim == 2
        if batched and arr.shape[0] != 1:
            raise ValueError(f"obs batch must hold one observation, got shape {arr.shape}")
        tau = self._torques(arr.reshape(1, -1), deterministic)
        return (tau if batched else tau[0]), state

    def _rows(self, x: np.ndarray) -> np.ndarray:
        """The one copy's row: the single controller takes one observation."""
        return x[0]


def load_policy_vector(agent: str | Path, venv: Any, *, trust_pickle: bool = False,
                       **params: Any) -> AgentPolicyVector:
    """:func:`load_policy` for the copies of a vector env (:class:`AgentPolicyVector`).

    Raises
    ------
    ValueError
        As :func:`load_policy`.
    """
    model, spec, obs_norm, name, budget = _load_agent(agent, params, "load_policy_vector",
                                                      trust_pickle)
    return AgentPolicyVector(model, spec, venv, obs_norm, name=name, training_budget=budget)


def _load_agent(agent: str | Path, params: dict[str, Any], caller: str, trust_pickle: bool
                ) -> tuple[Any, AgentSpec, ObsNormalizer | None, str, Any]:
    """Network (on the CPU, one torch thread), spec, normaliser, name and training budget of
    an agent directory or model file."""
    if params:
        raise ValueError(f"{caller} takes no parameters but trust_pickle, got {sorted(params)}")
    if not isinstance(trust_pickle, bool):
        raise ValueError(f"trust_pickle must be True or False, got {trust_pickle!r}")
    spec, training, model_path, directory = read_agent(agent, trust_pickle=trust_pickle)
    import torch

    torch.set_num_threads(1)
    if model_path.suffix == ".zip":  # trusted by the caller (read_agent refused it otherwise)
        model = algorithm_class(spec.algo).load(str(model_path), device="cpu").policy
    else:
        model = load_network(directory)
    norm_path = directory / OBS_NORM_FILE
    obs_norm = ObsNormalizer.load(norm_path) if norm_path.is_file() else None
    return model, spec, obs_norm, directory.name, training.get("budget")


def _check_model(model: Any, obs_shape: tuple[int, ...], features: bool = False) -> None:
    """A model that fits an env of observation shape ``obs_shape`` (plus the 14 fault
    features when ``features``) and 7 torques."""
    from exo_gym.rl.features import N_FEATURES

    n_obs = int(np.prod(model.observation_space.shape))
    extra = N_FEATURES if features else 0
    if n_obs != int(np.prod(obs_shape)) + extra:
        raise ValueError(f"model expects {n_obs} observations, env gives {obs_shape}"
                         + (f" plus {extra} fault features" if extra else ""))
    if tuple(model.action_space.shape) != (N_JOINTS,):
        raise ValueError(f"model action space must be (7,), got {model.action_space.shape}")


def refuse_zip(path: Path) -> ValueError:
    """The error for an SB3 zip loaded without ``trust_pickle`` (one line, says why)."""
    return ValueError(f"agent {str(path)!r} is an SB3 zip, which loads by unpickling and can run "
                      "code; pass trust_pickle=True / --trust-pickle if you trust it, or convert "
                      f"it with `python -m exo_gym.rl.export {path}`")


def _agent_files(path: Path, trust_pickle: bool) -> tuple[Path, Path]:
    """(file the network loads from, agent directory) of an agent path.

    A directory with ``agent.json`` (or a path to its ``agent.json`` or ``policy.pt``)
    is pickle-free; a ``.zip`` (or a directory holding only ``model.zip``) needs
    ``trust_pickle``.
    """
    if path.is_dir():
        if is_pickle_free(path):
            return path / AGENT_FILE, path
        if (path / MODEL_FILE).is_file():
            if not trust_pickle:
                raise refuse_zip(path / MODEL_FILE)
            return path / MODEL_FILE, path
        raise ValueError(f"agent directory {str(path)!r} holds neither {AGENT_FILE} + "
                         f"{WEIGHTS_FILE} nor an SB3 {MODEL_FILE}")
    if path.is_file() and path.name in (AGENT_FILE, WEIGHTS_FILE):
        return _agent_files(path.parent, trust_pickle)
    if path.is_file() and path.suffix == ".zip":
        if not trust_pickle:
            raise refuse_zip(path)
        return path, path.parent
    hint = ""
    if path.suffix == ".zip" and is_pickle_free(path.parent):
        hint = (f"; {str(path.parent)!r} holds the agent in the pickle-free format: name the "
                "directory")
    raise ValueError(f"agent must be an agent directory (or its {AGENT_FILE}), or with "
                     f"trust_pickle an SB3 .zip, got {str(path)!r} (not found){hint}")


def read_agent(path: str | Path, trust_pickle: bool = False
               ) -> tuple[AgentSpec, dict[str, Any], Path, Path]:
    """Spec, training record, network file and directory of an agent.

    Parameters
    ----------
    path : str or Path
        Agent directory, its ``agent.json``, or (with ``trust_pickle``) an SB3 zip.
    trust_pickle : bool
        Accept an SB3 zip (nothing is loaded here; the flag only names the file).

    Raises
    ------
    ValueError
        If the directory lacks ``training.json`` or ``config.yml``, or the agent is an
        SB3 zip and ``trust_pickle`` is False.
    """
    model_path, directory = _agent_files(Path(path), trust_pickle)
    training_path, config_path = directory / TRAINING_FILE, directory / CONFIG_FILE
    if not training_path.is_file() or not config_path.is_file():
        raise ValueError(f"agent {str(directory)!r} needs {TRAINING_FILE} and {CONFIG_FILE} "
                         "beside the model (see exo_gym.rl.policy)")
    training = json.loads(training_path.read_text(encoding="utf-8"))
    entry = read_hyperparams(config_path, training["key"])
    run = parse_entry(training["algo"], training["key"], entry)
    return run.spec, training, model_path, directory


def load_policy(agent: str | Path, env: Any, *, trust_pickle: bool = False,
                **params: Any) -> AgentPolicy:
    """Load a trained agent (with its wrappers) as a policy for the benchmark harness.

    Parameters
    ----------
    agent : str or Path
        Agent directory (pickle-free: ``agent.json`` + ``policy.pt``), or its
        ``agent.json``; with ``trust_pickle`` also an SB3 ``model.zip`` (the other files
        are read beside it).
    env : gymnasium.Env
        The env the policy will control.
    trust_pickle : bool
        Allow an SB3 zip, which loads by unpickling and so can run code (default False:
        refused with an error saying so).
    **params
        None are accepted (the agent's configuration is fixed by its files).

    Returns
    -------
    AgentPolicy
        ``name`` is the directory's name; ``training_budget`` the recorded budget.

    Raises
    ------
    ValueError
        On a missing file, unknown parameters, an SB3 zip without ``trust_pickle``, or
        an agent that does not fit ``env``.
    """
    model, spec, obs_norm, name, budget = _load_agent(agent, params, "load_policy",
                                                      trust_pickle)
    return AgentPolicy(model, spec, env, obs_norm, name=name, training_budget=budget)
