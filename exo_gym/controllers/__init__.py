"""Model-based controllers of exo_gym and their registry.

``make(name, env, **params)`` builds one of:

* ``"ctc"``: computed-torque PD (classical reference),
* ``"smc"``: conventional sliding mode control (baseline),
* ``"smc_oracle"``: SMC with the true fault torque cancelled (an oracle: reads ``info``),
* ``"pftc"``: adaptive back-stepping nonsingular fast integral terminal SMC,
* ``"aftc"``: the PFTC plus a third-order super-twisting observer, fault cancellation
  and fault detection and isolation.

Each returns an object with ``reset(seed=None)``, ``predict(obs, state=None,
episode_start=None, deterministic=True) -> (action, state)``, ``observe_info(info)``
(call it after every ``env.step``; only the oracle uses it) and ``diagnostics()``.
Parameters come from the code defaults, overridden by ``envs/params/<name>.yaml``
when present, overridden by the keyword arguments.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from exo_gym.controllers.aftc import AFTC, AFTCParams
from exo_gym.controllers.base import Controller, Measurement
from exo_gym.controllers.ctc import CTC, CTCParams
from exo_gym.controllers.params import ParamsBase, SearchDim, resolve
from exo_gym.controllers.pftc import PFTC, PFTCParams
from exo_gym.controllers.smc import SMC, SMCOracle, SMCParams

REGISTRY: dict[str, type[Controller]] = {
    "ctc": CTC,
    "smc": SMC,
    "smc_oracle": SMCOracle,
    "pftc": PFTC,
    "aftc": AFTC,
}
"""Controller name -> class."""


def available() -> tuple[str, ...]:
    """Names accepted by :func:`make`."""
    return tuple(REGISTRY)


def controller_class(name: str) -> type[Controller]:
    """The class registered under ``name`` (ValueError listing the names if unknown)."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; allowed: {', '.join(REGISTRY)}") from None


def make(name: str, env: Any, *, params_path: str | Path | bool | None = True,
         **params: Any) -> Controller:
    """Build a controller for an env.

    Parameters
    ----------
    name : str
        One of :func:`available`.
    env : gymnasium.Env
        The env it will control (reads ``unwrapped.nominal``, ``.dt``,
        ``.observation_structure``).
    params_path : str, Path, bool or None
        ``True`` (default): start from ``envs/params/<name>.yaml`` when it exists;
        a path: that file; ``False``/``None``: code defaults only.
    **params
        Parameter overrides (names of the controller's ``Params`` dataclass; unknown
        names raise ValueError). Gains accept a scalar or 7 per-joint values.

    Returns
    -------
    Controller
        A reset controller.
    """
    cls = controller_class(name)
    return cls(env, resolve(cls.Params, param_file_name(name), params, params_path))


def param_file_name(name: str) -> str:
    """Name of the parameter file (``envs/params/<file>.yaml``) a controller starts from."""
    return str(getattr(controller_class(name), "param_file", name))


def env_overrides(name: str, path: str | Path | None = None) -> dict:
    """Environment settings a controller's shipped parameter set comes with.

    A tuned set may carry the waist trajectory it was tuned with (``env:
    {waist_profile: [...]}`` in ``envs/params/<name>.yaml``, the paper's tuning of the
    upper-body motion); the benchmark builds that controller's env with it.

    Parameters
    ----------
    name : str
        Controller name.
    path : str or Path, optional
        Another parameter file than the shipped ``envs/params/<name>.yaml``.

    Returns
    -------
    dict
        ``gym.make`` keyword arguments ({} when the file or the section is absent).
    """
    from exo_gym.controllers.params import params_dir, read_param_file

    path = Path(path) if path is not None else params_dir() / f"{param_file_name(name)}.yaml"
    if not path.exists():
        return {}
    _, provenance = read_param_file(path)
    env = provenance.get("env") or {}
    if not isinstance(env, dict):
        raise ValueError(f"{path}: 'env' must be a mapping of gym.make keyword arguments")
    return dict(env)


__all__ = [
    "AFTC", "CTC", "PFTC", "REGISTRY", "SMC", "AFTCParams", "CTCParams", "Controller",
    "Measurement", "PFTCParams", "ParamsBase", "SMCOracle", "SMCParams", "SearchDim",
    "available", "controller_class", "env_overrides", "make", "param_file_name",
]
