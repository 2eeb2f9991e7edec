"""What identifies an episode: policy specs, episode keys, canonical hashes, code version.

An episode's result is a pure function of (policy name and parameters, scenario content,
env keyword arguments, seed, code); :class:`EpisodeKey` names all of them, so a store can
tell done work from new work and results of different code never mix.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

DEFAULT_BATCH = 64
"""Most episodes a sweep runs together on one vector env (``run_sweep(batch=...)``)."""
MAX_BATCH = 4096
"""Largest accepted ``batch``."""

SB3_PREFIX = "sb3:"


def _canonical(obj: Any) -> Any:
    """A JSON-able, order-independent form of ``obj`` (dicts sorted, tuples as lists)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return _canonical(dataclasses.asdict(obj))
    if isinstance(obj, Mapping):
        return {str(k): _canonical(obj[k]) for k in sorted(obj, key=str)}
    if isinstance(obj, list | tuple):
        return [_canonical(v) for v in obj]
    if hasattr(obj, "tolist"):  # numpy scalars and arrays
        return _canonical(obj.tolist())
    if isinstance(obj, float):
        return repr(obj) if not math.isfinite(obj) else obj
    if obj is None or isinstance(obj, bool | int | str):
        return obj
    if isinstance(obj, Path):
        return str(obj)
    raise ValueError(f"cannot hash a parameter of type {type(obj).__name__}: {obj!r}")


def canonical_json(obj: Any) -> str:
    """Canonical JSON text of ``obj`` (sorted keys, no whitespace)."""
    return json.dumps(_canonical(obj), sort_keys=True, separators=(",", ":"))


def stable_hash(obj: Any, n: int = 16) -> str:
    """First ``n`` hex digits of the SHA-256 of :func:`canonical_json`."""
    return hashlib.sha256(canonical_json(obj).encode()).hexdigest()[:n]


def _file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class PolicySpec:
    """A policy to evaluate.

    Parameters
    ----------
    name : str
        A controller name for ``exo_gym.controllers.make`` (``"aftc"``...), an SB3 model
        ``"sb3:path/to/agent_dir"``, or a factory ``"package.module:function"`` called as
        ``function(env, **params)``.
    params : dict
        Keyword arguments of the factory; part of the episode key via :attr:`param_hash`.
    label : str, optional
        Display name in tables (default: ``name``, with a short hash if params are set;
        ``name[defaults]`` for ``params_path=false``, a controller on its code defaults;
        ``name[dir]`` for ``params_path="<dir>/<name>.yaml"``, another parameter file;
        ``name[pinned]`` for a set directly in ``envs/params``, those tuned on the pinned
        stance foot of ``ExoFault-v0``; ``name[value]`` for one other parameter whose
        value is a string, a choice such as ``oracle_model=effectiveness``).
    """

    name: str
    params: dict[str, Any] = field(default_factory=dict)
    label: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"PolicySpec name must be a non-empty str, got {self.name!r}")
        canonical_json(self.params)  # fail early on an unhashable parameter
        if not self.label:
            pp = self.params_path if len(self.params) == 1 else True
            if pp is False:
                label = f"{self.name}[defaults]"
            elif isinstance(pp, str):
                where = Path(pp).parent.name
                label = f"{self.name}[{'pinned' if where == 'params' else where}]"
            elif self._choice() is not None:
                label = f"{self.name}[{self._choice()}]"
            else:
                label = self.name if not self.params else f"{self.name}[{self.param_hash[:6]}]"
            object.__setattr__(self, "label", label)

    def _choice(self) -> str | None:
        """The value of the spec's only parameter when it is a string (not params_path)."""
        if len(self.params) != 1 or "params_path" in self.params:
            return None
        value = next(iter(self.params.values()))
        return value if isinstance(value, str) else None

    @property
    def params_path(self) -> bool | str:
        """A controller's parameter source: True (its shipped file), False (its code
        defaults) or the path of another parameter file (``params_path`` of ``make``)."""
        return self.params.get("params_path", True)

    @property
    def param_hash(self) -> str:
        """Hash of the spec's parameters (and of an SB3 model file's bytes), for labels.

        An episode key's ``param_hash`` is the fuller identity of
        :func:`exo_gym.benchmark.identity.policy_identity` (resolved parameter values,
        factory sources, every file of an agent's directory).
        """
        content: dict[str, Any] = {"params": self.params}
        if self.name.startswith(SB3_PREFIX):
            path = Path(self.name[len(SB3_PREFIX) :])
            if not path.exists():
                raise ValueError(f"policy {self.name!r}: agent {str(path)!r} not found")
            content["model_sha256"] = _file_digest(path) if path.is_file() else str(path)
        return stable_hash(content)

    @classmethod
    def parse(cls, text: str) -> PolicySpec:
        """A spec from the command line: ``name`` or ``name?key=value&key=value``.

        Values are parsed as JSON when possible (``kp=300``, ``adaptive=true``), else kept
        as strings.
        """
        name, _, query = text.partition("?")
        params: dict[str, Any] = {}
        for item in filter(None, query.split("&")):
            key, sep, value = item.partition("=")
            if not sep or not key:
                raise ValueError(f"policy parameter must be key=value, got {item!r} in {text!r}")
            try:
                params[key] = json.loads(value)
            except json.JSONDecodeError:
                params[key] = value
        return cls(name=name, params=params)


@dataclass(frozen=True, order=True)
class EpisodeKey:
    """The identity of one stored episode (see the module docstring).

    ``env_hash`` (hash of the env keyword arguments and env id) is an addition to the
    contract's six fields; it keeps, e.g., 4 s and 10 s episodes apart.
    """

    policy: str
    param_hash: str
    scenario: str
    scenario_hash: str
    seed: int
    code_version: str
    env_hash: str = ""

    @property
    def id(self) -> str:
        """A short file-name-safe digest of the whole key."""
        return stable_hash(dataclasses.asdict(self), n=20)

    def as_dict(self) -> dict[str, Any]:
        """The key's fields as a plain dict."""
        return dataclasses.asdict(self)


@functools.cache
def code_version() -> str:
    """``exo_gym`` version plus a digest of its sources and shipped scenario/param files.

    Any edit to the code or the cards changes it, so results of different code are never
    taken for one another.
    """
    import exo_gym

    root = Path(exo_gym.__file__).resolve().parent
    suffixes = {".py", ".csv", ".yaml", ".yml"}
    files = sorted(p for p in root.rglob("*") if p.suffix in suffixes)
    envs = root.parent / "envs"
    if envs.is_dir():
        files += sorted(p for p in envs.rglob("*") if p.suffix in suffixes)
    h = hashlib.sha256()
    for path in files:
        if "__pycache__" in path.parts:
            continue
        h.update(str(path.relative_to(root.parent)).encode())
        h.update(path.read_bytes())
    return f"{exo_gym.__version__}+{h.hexdigest()[:12]}"
