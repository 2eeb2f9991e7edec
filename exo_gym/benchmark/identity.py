"""What identifies a policy's results, checked before any episode runs.

:func:`resolve_policies` turns the specs of a sweep into :class:`ResolvedPolicy` objects in
the driver, before a worker starts: each policy is built once on the sweep's env, so an
unknown name, a bad parameter or an agent that does not load is an error before any work;
its label is fixed (a factory's label is its policy's ``name``) and checked unique; and
its identity hash covers the *content* of what determines its actions:

* a built-in controller: its resolved parameter values (code defaults, overridden by the
  parameter file, overridden by the spec), not the file's path;
* a factory (registered, entry point, ``file.py:function``, ``module:function``): the
  spec's parameters and the source of the factory's module, or of its whole top-level
  package (:attr:`exo_gym.controllers.registry.PolicyEntry.source_files`);
* a trained agent (``sb3:<dir or file>``): its parameters and the bytes of every file of
  its directory (weights, normalisation, configuration).

The env a policy's episodes run on is the sweep's env keyword arguments merged over the
parameter file's ``env:`` section (only :data:`exo_gym.controllers.PARAM_ENV_KEYS` may
appear there); that *effective* set is what the episode key's ``env_hash`` covers and
what the record stores.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from exo_gym.benchmark.spec import SB3_PREFIX, PolicySpec, stable_hash

TRUST_PICKLE = "trust_pickle"
"""An agent's loading option (not part of its identity: it changes how, not what, loads)."""


@dataclass(frozen=True)
class ResolvedPolicy:
    """A policy of a sweep, checked and identified.

    Attributes
    ----------
    spec : PolicySpec
        The spec, with its final label.
    identity : str
        Hash of everything that determines the policy's actions (module docstring).
    env_kwargs : dict
        The effective ``gym.make`` keyword arguments of its episodes.
    resolved_params : dict
        A built-in controller's resolved parameter values ({} otherwise), stored with
        each record.
    """

    spec: PolicySpec
    identity: str
    env_kwargs: dict[str, Any]
    resolved_params: dict[str, Any]


def agent_dir(path: str | Path) -> Path:
    """The directory of an agent given by its directory or by a file in it."""
    p = Path(path)
    return p if p.is_dir() else p.parent


def tree_digest(files: Sequence[Path], root: Path | None = None) -> str:
    """SHA-256 (16 hex digits) of files' relative names and bytes, in sorted order."""
    h = hashlib.sha256()
    for f in sorted(files):
        h.update(str(f.relative_to(root) if root is not None else f.name).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def agent_digest(path: str | Path) -> str:
    """Digest of every file of an agent's directory (ValueError if it does not exist)."""
    d = agent_dir(path)
    if not Path(path).exists():
        raise ValueError(f"agent {str(path)!r} not found")
    files = [f for f in d.rglob("*") if f.is_file() and "__pycache__" not in f.parts]
    return tree_digest(files, d)


def policy_identity(spec: PolicySpec, policy: Any) -> tuple[str, dict[str, Any]]:
    """Identity hash of a built policy, and its resolved parameters (built-ins only).

    Parameters
    ----------
    spec : PolicySpec
    policy : object
        What :func:`exo_gym.benchmark.episode.make_policy` built for ``spec``.

    Returns
    -------
    identity : str
    resolved_params : dict
    """
    params = {k: v for k, v in spec.params.items() if k != TRUST_PICKLE}
    content: dict[str, Any] = {"name": spec.name, "label": spec.label}
    resolved: dict[str, Any] = {}
    if spec.name.startswith(SB3_PREFIX):
        content.update(params=params, files=agent_digest(spec.name[len(SB3_PREFIX):]))
    else:
        from exo_gym import controllers

        entry = controllers.lookup(spec.name)
        if entry.builtin:
            resolved = policy.params.to_dict()
            content["resolved"] = resolved
            content["choices"] = {k: v for k, v in params.items()
                                  if k != "params_path" and k not in resolved}
        else:
            content.update(params=params, source=entry.source_digest())
    return stable_hash(content), resolved


def effective_env_kwargs(spec: PolicySpec, env_kwargs: Mapping[str, Any] | None,
                         ground: str) -> dict[str, Any]:
    """The sweep's env keyword arguments over the policy's parameter-file ``env:`` section."""
    from exo_gym.benchmark.episode import policy_env_kwargs

    return {**policy_env_kwargs(spec, ground), **dict(env_kwargs or {})}


def _factory_label(spec: PolicySpec, policy: Any) -> str | None:
    """The label a factory's policy gives itself (its ``name``), or None to keep the spec's.

    Only for a factory (not a built-in controller, not an agent) whose spec names no
    label of its own.
    """
    if spec.name.startswith(SB3_PREFIX) or spec.label != PolicySpec(spec.name, spec.params).label:
        return None
    from exo_gym import controllers

    if controllers.lookup(spec.name).builtin:
        return None
    name = getattr(policy, "name", None)
    return name if isinstance(name, str) and name else None


def _relabel(resolved: list[ResolvedPolicy], own: list[str | None]) -> list[ResolvedPolicy]:
    """Label factories by their policies' names; where two coincide, add the spec's hash."""
    counts: dict[str, int] = {}
    for name in own:
        if name is not None:
            counts[name] = counts.get(name, 0) + 1
    out = []
    for r, name in zip(resolved, own, strict=True):
        if name is not None:
            label = name if counts[name] == 1 or not r.spec.params else \
                f"{name}[{r.spec.param_hash[:6]}]"
            r = dataclasses.replace(r, spec=dataclasses.replace(r.spec, label=label))
        out.append(r)
    return out


def resolve_policies(specs: Sequence[PolicySpec], scenario: Any,
                     env_kwargs: Mapping[str, Any] | None, env_id: str) -> list[ResolvedPolicy]:
    """Build every policy once in the driver: check it, label it, identify it.

    Parameters
    ----------
    specs : sequence of PolicySpec
    scenario : str or Scenario
        A scenario of the sweep (the policy is built on its env).
    env_kwargs : mapping, optional
        The sweep's ``gym.make`` keyword arguments.
    env_id : str

    Returns
    -------
    list of ResolvedPolicy
        In the order of ``specs``.

    Raises
    ------
    ValueError
        A policy that cannot be built (naming it), or two policies with one label.
    """
    from exo_gym.benchmark.episode import make_env, make_policy
    from exo_gym.controllers import registered_ground
    from exo_gym.controllers.protocol import check_policy

    ground = registered_ground(env_id, env_kwargs)
    out: list[ResolvedPolicy] = []
    own: list[str | None] = []
    for spec in specs:
        kwargs = effective_env_kwargs(spec, env_kwargs, ground)
        env = make_env(scenario, kwargs, env_id)
        try:
            try:
                policy = make_policy(spec, env)
            except (TypeError, ValueError, KeyError, FileNotFoundError) as exc:
                raise ValueError(f"policy {spec.label!r}: {exc}") from exc
            check_policy(policy, spec.name)
            own.append(_factory_label(spec, policy))
            identity, resolved = policy_identity(spec, policy)
        finally:
            env.close()
        out.append(ResolvedPolicy(spec, identity, kwargs, resolved))
    out = _relabel(out, own)
    labels: dict[str, str] = {}
    for r in out:
        if r.spec.label in labels:
            raise ValueError(f"policies {labels[r.spec.label]!r} and {r.spec.name!r} share the "
                             f"label {r.spec.label!r}; labels must be unique (give one a "
                             "different name)")
        labels[r.spec.label] = r.spec.name
    return out


__all__ = [
    "TRUST_PICKLE",
    "ResolvedPolicy",
    "agent_digest",
    "agent_dir",
    "effective_env_kwargs",
    "policy_identity",
    "resolve_policies",
    "tree_digest",
]
