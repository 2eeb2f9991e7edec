"""The pickle-free agent format: network weights as a torch state dict, the rest as JSON.

An agent directory (``baselines/agents/<name>/``) holds::

    policy.pt          the SB3 policy network's state dict (tensors only)
    agent.json         how to rebuild the network: algorithm, policy class, constructor
                       arguments (spaces, layer sizes, activation...), the weights' SHA-256
    obs_norm.json      observation normalisation statistics (absent: none)
    config.yml         the exact hyperparameter entry it was trained with
    training.json      algorithm, key, seed, budget, command, versions, evaluation

Nothing of it is unpickled: ``policy.pt`` is read with ``torch.load(weights_only=True)``
(tensors and plain containers only; anything else is refused), classes are named in
``agent.json`` and looked up in a fixed table (:func:`allowed_classes`), spaces are
plain numbers. The network rebuilt from them computes the same actions, bit for bit, as
the SB3 model it was exported from (same weights, same modules, same ``predict``).

An SB3 ``model.zip`` stores parts of the model with cloudpickle, so loading one can run
code: :func:`load_network` refuses it unless ``trust_pickle=True``.
:func:`export_network` writes the format from a loaded SB3 model; ``python -m
exo_gym.rl.export PATH`` converts a zip (or an agent directory holding one).
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "exo_gym-sb3-policy/1"
"""Version tag of ``agent.json``."""
WEIGHTS_FILE = "policy.pt"
AGENT_FILE = "agent.json"
ZIP_FILE = "model.zip"


@functools.lru_cache(maxsize=1)
def allowed_classes() -> dict[str, type]:
    """Every class ``agent.json`` may name: policies, activations, optimisers, extractors."""
    import torch
    from stable_baselines3 import PPO, SAC, TD3
    from stable_baselines3.common import torch_layers

    table: dict[str, type] = {}
    for algo in (PPO, SAC, TD3):
        for cls in algo.policy_aliases.values():
            table[f"{cls.__module__}.{cls.__qualname__}"] = cls
    for name in ("Tanh", "ReLU", "ELU", "LeakyReLU", "GELU", "SiLU", "Identity"):
        cls = getattr(torch.nn, name)
        table[f"{cls.__module__}.{cls.__qualname__}"] = cls
    for name in ("Adam", "AdamW", "RMSprop", "SGD"):
        cls = getattr(torch.optim, name)
        table[f"{cls.__module__}.{cls.__qualname__}"] = cls
    for name in ("FlattenExtractor", "MlpExtractor"):
        cls = getattr(torch_layers, name)
        table[f"{cls.__module__}.{cls.__qualname__}"] = cls
    return table


def _class_name(cls: type) -> str:
    name = f"{cls.__module__}.{cls.__qualname__}"
    if name not in allowed_classes():
        raise ValueError(f"class {name} cannot be exported to the pickle-free format (allowed: "
                         f"{', '.join(sorted(allowed_classes()))})")
    return name


def _floats(values: np.ndarray) -> list[Any]:
    """Array -> nested lists of floats, non-finite values as the strings 'inf', '-inf', 'nan'."""
    out = []
    for v in np.asarray(values, dtype=np.float64).ravel().tolist():
        out.append(v if np.isfinite(v) else str(v))
    return out


def _unfloats(values: list[Any], shape: tuple[int, ...], dtype: str) -> np.ndarray:
    return np.array([float(v) for v in values], dtype=np.float64).reshape(shape).astype(dtype)


def _encode(value: Any, where: str) -> Any:
    """A constructor argument as plain JSON (spaces, allowed classes, containers)."""
    import gymnasium as gym

    if isinstance(value, gym.spaces.Box):
        return {"__space__": "Box", "shape": list(value.shape), "dtype": str(value.dtype),
                "low": _floats(value.low), "high": _floats(value.high)}
    if isinstance(value, type):
        return {"__class__": _class_name(value)}
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, list | tuple):
        return [_encode(v, where) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _encode(v, f"{where}.{k}") for k, v in value.items()}
    raise ValueError(f"policy argument {where} ({type(value).__name__}) has no pickle-free form")


def _decode(value: Any, where: str) -> Any:
    """Inverse of :func:`_encode`; unknown classes raise ValueError."""
    import gymnasium as gym

    if isinstance(value, list):
        return [_decode(v, where) for v in value]
    if not isinstance(value, dict):
        return value
    if "__space__" in value:
        if value["__space__"] != "Box":
            raise ValueError(f"{where}: only Box spaces are supported, got {value['__space__']!r}")
        shape = tuple(int(s) for s in value["shape"])
        low = _unfloats(value["low"], shape, value["dtype"])
        high = _unfloats(value["high"], shape, value["dtype"])
        return gym.spaces.Box(low, high, shape, dtype=np.dtype(value["dtype"]))  # type: ignore[arg-type]
    if "__class__" in value:
        table = allowed_classes()
        if value["__class__"] not in table:
            raise ValueError(f"{where}: class {value['__class__']!r} is not one the pickle-free "
                             f"format allows ({', '.join(sorted(table))})")
        return table[value["__class__"]]
    return {k: _decode(v, f"{where}.{k}") for k, v in value.items()}


def _constant_schedule(_: float) -> float:
    """Learning-rate schedule of a network that is only evaluated (the optimiser is unused)."""
    return 0.0


def sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def export_network(model: Any, directory: str | Path, algo: str) -> Path:
    """Write ``policy.pt`` and ``agent.json`` for a loaded SB3 model.

    Parameters
    ----------
    model : stable_baselines3 BaseAlgorithm
        The trained model (its ``policy`` network is exported; optimiser state is not).
    directory : str or Path
        Agent directory (created if needed).
    algo : str
        ``"ppo"``, ``"sac"`` or ``"td3"``.

    Returns
    -------
    Path
        The ``agent.json`` written.

    Raises
    ------
    ValueError
        If the policy uses a class or argument outside the pickle-free format.
    """
    import torch

    policy = model.policy
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    kwargs = dict(policy._get_constructor_parameters())
    kwargs.pop("lr_schedule", None)
    kwargs.pop("features_extractor", None)  # SAC's actor argument; rebuilt by the policy
    if hasattr(policy, "share_features_extractor"):
        kwargs["share_features_extractor"] = bool(policy.share_features_extractor)
    data = {"format": FORMAT, "algo": str(algo).lower(),
            "policy_class": _class_name(type(policy)),
            "policy_kwargs": _encode(kwargs, "policy_kwargs"), "weights": WEIGHTS_FILE}
    state = {k: v.detach().cpu().clone() for k, v in policy.state_dict().items()}
    weights = directory / WEIGHTS_FILE
    torch.save(state, weights)
    data["weights_sha256"] = sha256(weights)
    path = directory / AGENT_FILE
    path.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    return path


def load_network(directory: str | Path) -> Any:
    """The SB3 policy network of a pickle-free agent directory (CPU, evaluation mode).

    Parameters
    ----------
    directory : str or Path
        Holds ``agent.json`` and the weights it names.

    Returns
    -------
    stable_baselines3.common.policies.BasePolicy
        With ``predict(obs, state, episode_start, deterministic)``,
        ``observation_space`` and ``action_space``, as the model's own ``policy``.

    Raises
    ------
    ValueError
        On a missing file, another format, a class outside :func:`allowed_classes`,
        weights whose SHA-256 differs from the record, or weights that are not a plain
        state dict (``torch.load(weights_only=True)`` refuses anything else).
    """
    import torch

    directory = Path(directory)
    path = directory / AGENT_FILE
    if not path.is_file():
        raise ValueError(f"agent {str(directory)!r} has no {AGENT_FILE}")
    data = json.loads(path.read_text(encoding="utf-8"))
    if data.get("format") != FORMAT:
        raise ValueError(f"{path}: format must be {FORMAT!r}, got {data.get('format')!r}")
    weights = directory / str(data.get("weights", WEIGHTS_FILE))
    if weights.parent.resolve() != directory.resolve() or not weights.is_file():
        raise ValueError(f"{path}: weights file {str(weights)!r} not found in the agent directory")
    digest = sha256(weights)
    if digest != data.get("weights_sha256"):
        raise ValueError(f"{weights}: SHA-256 {digest} differs from {AGENT_FILE}'s "
                         f"{data.get('weights_sha256')}")
    table = allowed_classes()
    if data.get("policy_class") not in table:
        raise ValueError(f"{path}: policy_class {data.get('policy_class')!r} is not allowed")
    kwargs = _decode(data["policy_kwargs"], "policy_kwargs")
    policy = table[data["policy_class"]](lr_schedule=_constant_schedule, **kwargs)
    try:
        state = torch.load(weights, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises UnpicklingError (and others) on foreign content
        raise ValueError(f"{weights}: not a plain tensor state dict "
                         f"(torch.load(weights_only=True) refused it: {exc})") from exc
    if not isinstance(state, Mapping) or not all(isinstance(v, torch.Tensor)
                                                 for v in state.values()):
        raise ValueError(f"{weights}: must hold a mapping of names to tensors")
    policy.load_state_dict(state, strict=True)
    policy.set_training_mode(False)
    return policy


def is_pickle_free(directory: str | Path) -> bool:
    """Whether a directory holds the pickle-free format (``agent.json``)."""
    return (Path(directory) / AGENT_FILE).is_file()
