"""Hyperparameter files (plain values) and the agent specification they describe.

A file (``baselines/hyperparams/<algo>.yml``) maps a key (the env id, or a variant such
as ``ExoFault-v0-residual``) to plain values; no code in strings. Reserved keys describe
the task and the wrappers, every other key is a keyword argument of the SB3 algorithm::

    ExoFault-v0-residual:
      n_timesteps: 100000          # agent steps
      policy: MlpPolicy
      agent_hz: 100                # agent decision rate (Hz); the env runs at control_hz
      residual: {fraction: 0.1, controller: pftc}     # or null for a pure agent
      normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
      env_kwargs: {duration: 10.0}
      suite: tune                  # training suite (name or card), disjoint from the leaderboard
      n_envs: 1
      vec_env: false               # true: the batched vector env (n_envs >= suite scenarios)
      fault_features: false        # true (or {params: {...}}): the AFTC's fault estimate and
                                   # FDI flags appended to the observation (exo_gym.rl.features)
      learning_rate: 3.0e-4        # ... algorithm keyword arguments
      policy_kwargs: {net_arch: [64, 64], activation_fn: tanh}

``policy_kwargs.activation_fn`` is a name from :data:`ACTIVATIONS`; ``action_noise``
(TD3) is ``{type: normal | ornstein_uhlenbeck, sigma: float}``; ``train_freq`` a number or
``[n, step | episode]``.
"""

from __future__ import annotations

import copy
import inspect
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from exo_gym.rl.types import algorithm_class

ACTIVATIONS: tuple[str, ...] = ("tanh", "relu", "elu", "leaky_relu", "gelu", "silu")
"""Names accepted for ``policy_kwargs.activation_fn``."""

RESERVED: tuple[str, ...] = ("n_timesteps", "policy", "agent_hz", "residual", "normalize",
                             "env_kwargs", "suite", "n_envs", "vec_env", "fault_features")
NORMALIZE_KEYS: tuple[str, ...] = ("norm_obs", "norm_reward", "clip_obs", "clip_reward",
                                   "gamma", "epsilon")


@dataclass(frozen=True)
class AgentSpec:
    """Everything but the network weights that defines an agent's task and wrappers.

    Attributes
    ----------
    algo : str
        ``"ppo"``, ``"sac"`` or ``"td3"``.
    agent_hz : float or None
        Agent decision rate (Hz); None for the env's rate.
    residual_fraction : float or None
        Correction bound (fraction of the torque limits) of a residual agent; None: pure.
    controller : str
        Base controller of a residual agent.
    controller_params : dict or None
        Its full parameter set (None: the shipped defaults at build time).
    env_kwargs : dict
        ``gym.make`` keyword arguments of the training env (not ``scenario``).
    suite : str or dict
        Training suite.
    normalize : dict
        ``VecNormalize`` keyword arguments (empty: no normalisation).
    fault_features : dict or None
        The AFTC parameters of the fault features appended to the observation
        (:mod:`exo_gym.rl.features`; ``{}`` before :func:`exo_gym.rl.training.resolve_config`
        fills in the full set); None: the env's observation only.
    """

    algo: str
    agent_hz: float | None = None
    residual_fraction: float | None = None
    controller: str = "pftc"
    controller_params: dict[str, Any] | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    suite: Any = "tune"
    normalize: dict[str, Any] = field(default_factory=dict)
    fault_features: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain form for YAML."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> AgentSpec:
        """Inverse of :meth:`to_dict` (unknown keys raise ValueError)."""
        names = set(cls.__dataclass_fields__)
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown agent spec key(s) {unknown}; allowed: {sorted(names)}")
        return cls(**dict(data))


@dataclass(frozen=True)
class RunConfig:
    """A resolved hyperparameter entry: the agent spec, the budget and the algorithm kwargs."""

    key: str
    spec: AgentSpec
    n_timesteps: int
    policy: str
    n_envs: int
    algo_kwargs: dict[str, Any]
    vec_env: bool = False

    def to_yaml_dict(self) -> dict[str, Any]:
        """The entry as it would appear in a hyperparameter file (plain values)."""
        s = self.spec
        residual = (None if s.residual_fraction is None else
                    {"fraction": s.residual_fraction, "controller": s.controller,
                     "params": s.controller_params})
        features = ({} if s.fault_features is None
                    else {"fault_features": {"params": s.fault_features}})
        return {self.key: {"n_timesteps": self.n_timesteps, "policy": self.policy,
                           "agent_hz": s.agent_hz, "residual": residual,
                           "normalize": dict(s.normalize), "env_kwargs": dict(s.env_kwargs),
                           "suite": s.suite, "n_envs": self.n_envs,
                           **({"vec_env": True} if self.vec_env else {}), **features,
                           **self.algo_kwargs}}


def read_hyperparams(path: str | Path, key: str) -> dict[str, Any]:
    """The raw entry ``key`` of a hyperparameter file.

    Raises
    ------
    ValueError
        If the file is not a mapping or lacks ``key`` (the message lists the keys).
    """
    with open(path, encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    if not isinstance(data, Mapping):
        raise ValueError(f"{path}: a hyperparameter file must map keys to entries")
    if key not in data:
        raise ValueError(f"{path}: no entry {key!r}; available: {', '.join(map(str, data))}")
    entry = data[key]
    if not isinstance(entry, Mapping):
        raise ValueError(f"{path}: entry {key!r} must be a mapping")
    return dict(entry)


def parse_entry(algo: str, key: str, entry: Mapping[str, Any]) -> RunConfig:
    """Validate a raw entry into a :class:`RunConfig`.

    Raises
    ------
    ValueError
        Naming the offending key and what is allowed.
    """
    cls = algorithm_class(algo)
    e = dict(entry)
    n_timesteps = e.pop("n_timesteps", None)
    if isinstance(n_timesteps, float) and n_timesteps.is_integer():
        n_timesteps = int(n_timesteps)
    if not isinstance(n_timesteps, int) or isinstance(n_timesteps, bool) or n_timesteps < 1:
        raise ValueError(f"n_timesteps must be a positive int (agent steps), got {n_timesteps!r}")
    policy = str(e.pop("policy", "MlpPolicy"))
    n_envs = e.pop("n_envs", 1)
    if not isinstance(n_envs, int) or n_envs < 1:
        raise ValueError(f"n_envs must be an int >= 1, got {n_envs!r}")
    vec_env = e.pop("vec_env", False)
    if not isinstance(vec_env, bool):
        raise ValueError(f"vec_env must be true or false, got {vec_env!r}")
    agent_hz = e.pop("agent_hz", None)
    if agent_hz is not None and not (isinstance(agent_hz, int | float) and agent_hz > 0):
        raise ValueError(f"agent_hz must be a positive number (Hz) or null, got {agent_hz!r}")
    residual = e.pop("residual", None)
    fraction, controller, cparams = None, "pftc", None
    if residual is not None:
        if not isinstance(residual, Mapping):
            raise ValueError("residual must be null or {fraction, controller, params}")
        bad = sorted(set(residual) - {"fraction", "controller", "params"})
        if bad:
            raise ValueError(f"residual: unknown key(s) {bad}; allowed: fraction, controller, "
                             "params")
        fraction = float(residual.get("fraction", 0.1))
        if not 0.0 < fraction <= 1.0:
            raise ValueError(f"residual.fraction must be in (0, 1], got {fraction!r}")
        controller = str(residual.get("controller", "pftc"))
        cparams = residual.get("params")
        cparams = None if cparams is None else dict(cparams)
    features = _fault_features(e.pop("fault_features", None))
    normalize = dict(e.pop("normalize", None) or {})
    bad = sorted(set(normalize) - set(NORMALIZE_KEYS))
    if bad:
        raise ValueError(f"normalize: unknown key(s) {bad}; allowed: {', '.join(NORMALIZE_KEYS)}")
    env_kwargs = dict(e.pop("env_kwargs", None) or {})
    suite = e.pop("suite", "tune")
    allowed = set(inspect.signature(cls.__init__).parameters) - {"self", "policy", "env"}
    bad = sorted(set(e) - allowed)
    if bad:
        raise ValueError(f"unknown {algo.upper()} argument(s) {bad}; reserved keys: "
                         f"{', '.join(RESERVED)}; algorithm arguments: "
                         f"{', '.join(sorted(allowed))}")
    spec = AgentSpec(algo=algo.lower(), agent_hz=None if agent_hz is None else float(agent_hz),
                     residual_fraction=fraction, controller=controller,
                     controller_params=cparams, env_kwargs=env_kwargs, suite=suite,
                     normalize=normalize, fault_features=features)
    return RunConfig(key=key, spec=spec, n_timesteps=n_timesteps, policy=policy,
                     n_envs=n_envs, algo_kwargs=e, vec_env=vec_env)


def _fault_features(value: Any) -> dict[str, Any] | None:
    """``fault_features``: null/false (off), true (on, shipped AFTC set) or {params: {...}}."""
    if value is None or value is False:
        return None
    if value is True:
        return {}
    if isinstance(value, Mapping) and set(value) <= {"params"}:
        return dict(value.get("params") or {})
    raise ValueError(f"fault_features must be true, false, null or {{params: {{...}}}} (AFTC "
                     f"parameters), got {value!r}")


def activation(name: str) -> Any:
    """The torch activation class for a name in :data:`ACTIVATIONS`."""
    import torch.nn as nn

    table = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU,
             "gelu": nn.GELU, "silu": nn.SiLU}
    if name not in table:
        raise ValueError(f"policy_kwargs.activation_fn must be one of {', '.join(ACTIVATIONS)}, "
                         f"got {name!r}")
    return table[name]


def algo_kwargs_to_objects(kwargs: Mapping[str, Any], n_actions: int) -> dict[str, Any]:
    """Turn the plain values of algorithm kwargs into the objects SB3 expects.

    Parameters
    ----------
    kwargs : mapping
        Algorithm keyword arguments from a file.
    n_actions : int
        Action dimension (for action noise).
    """
    import numpy as np
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    out = dict(kwargs)
    pk = dict(out.get("policy_kwargs") or {})
    if "activation_fn" in pk:
        pk["activation_fn"] = activation(str(pk["activation_fn"]))
    if "net_arch" in pk and isinstance(pk["net_arch"], Mapping):
        pk["net_arch"] = {str(k): list(v) for k, v in pk["net_arch"].items()}
    if pk:
        out["policy_kwargs"] = pk
    noise = out.get("action_noise")
    if noise is not None:
        if not isinstance(noise, Mapping) or "sigma" not in noise:
            raise ValueError("action_noise must be {type: normal|ornstein_uhlenbeck, sigma: x}")
        kind = noise.get("type", "normal")
        mean, sigma = np.zeros(n_actions), float(noise["sigma"]) * np.ones(n_actions)
        if kind == "normal":
            out["action_noise"] = NormalActionNoise(mean, sigma)
        elif kind == "ornstein_uhlenbeck":
            out["action_noise"] = OrnsteinUhlenbeckActionNoise(mean, sigma)
        else:
            raise ValueError(f"action_noise.type must be normal or ornstein_uhlenbeck, "
                             f"got {kind!r}")
    tf = out.get("train_freq")
    if isinstance(tf, list):
        out["train_freq"] = (int(tf[0]), str(tf[1]))
    return out


def apply_overrides(entry: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Entry with dotted-key overrides (``env_kwargs.duration=0.5``) applied."""
    out: dict[str, Any] = copy.deepcopy(dict(entry))
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        node = out
        for p in parts[:-1]:
            nxt = node.get(p)
            if not isinstance(nxt, dict):
                nxt = {} if nxt is None else dict(nxt)
                node[p] = nxt
            node = nxt
        node[parts[-1]] = value
    return out
