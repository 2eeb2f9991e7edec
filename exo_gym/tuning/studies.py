"""Study runners: create or resume an Optuna study with harmony search or a comparator.

``run_study`` is the single entry point the tuning command builds on. Samplers are chosen
by name so harmony search and its comparators (TPE, CMA-ES, random search) run at the
same budget through the same code path.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Mapping
from typing import Any, Literal

import optuna
from optuna.samplers import BaseSampler, RandomSampler, TPESampler
from optuna.storages import BaseStorage
from optuna.trial import FrozenTrial, Trial, TrialState

from exo_gym.tuning.harmony import INTERRUPTED_ATTR, HarmonySearchSampler

__all__ = ["SAMPLER_NAMES", "cmaes_available", "make_sampler", "run_study"]

SAMPLER_NAMES: tuple[str, ...] = ("harmony", "tpe", "cmaes", "random")

#: Trial states that count toward a study's budget (everything that has finished).
FINISHED_STATES: tuple[TrialState, ...] = (TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL)


def cmaes_available() -> bool:
    """Whether the ``cmaes`` package that Optuna's CMA-ES sampler needs is importable."""
    return importlib.util.find_spec("cmaes") is not None


def make_sampler(
    sampler_name: str, seed: int, sampler_kwargs: Mapping[str, Any] | None = None
) -> BaseSampler:
    """Build a seeded sampler by name.

    Parameters
    ----------
    sampler_name : {"harmony", "tpe", "cmaes", "random"}
        ``"harmony"``: :class:`HarmonySearchSampler`; ``"tpe"``: Optuna's TPE;
        ``"cmaes"``: Optuna's CMA-ES (needs the ``cmaes`` package); ``"random"``: uniform
        random search.
    seed : int
        Non-negative seed of the sampler.
    sampler_kwargs : mapping or None
        Extra keyword arguments for the sampler's constructor.

    Returns
    -------
    optuna.samplers.BaseSampler
    """
    kwargs = dict(sampler_kwargs or {})
    if sampler_name == "harmony":
        return HarmonySearchSampler(seed=seed, **kwargs)
    if sampler_name == "tpe":
        return TPESampler(seed=seed, **kwargs)
    if sampler_name == "random":
        return RandomSampler(seed=seed, **kwargs)
    if sampler_name == "cmaes":
        if not cmaes_available():
            raise ImportError(
                "sampler_name='cmaes' needs the 'cmaes' package, which is not installed"
            )
        return optuna.samplers.CmaEsSampler(seed=seed, **kwargs)
    raise ValueError(f"sampler_name must be one of {SAMPLER_NAMES}, got {sampler_name!r}")


def _marking_interrupts(objective: Callable[[Trial], float]) -> Callable[[Trial], float]:
    """Wrap ``objective`` so a trial stopped by KeyboardInterrupt is marked interrupted."""

    def wrapped(trial: Trial) -> float:
        try:
            return objective(trial)
        except KeyboardInterrupt:
            trial.set_user_attr(INTERRUPTED_ATTR, True)
            raise

    return wrapped


def run_study(
    objective: Callable[[Trial], float],
    n_trials: int,
    sampler_name: str = "harmony",
    seed: int = 0,
    storage: str | BaseStorage | None = None,
    study_name: str | None = None,
    *,
    direction: Literal["minimize", "maximize"] = "minimize",
    sampler_kwargs: Mapping[str, Any] | None = None,
    catch: tuple[type[Exception], ...] = (),
) -> optuna.Study:
    """Create (or load) a study and run it until it holds ``n_trials`` finished trials.

    Parameters
    ----------
    objective : callable
        Optuna objective ``objective(trial) -> float``.
    n_trials : int
        Total trial budget of the study, >= 1. Finished trials already in ``storage``
        (complete, pruned or failed) count toward it, so calling ``run_study`` again with
        the same arguments after an interruption resumes and stops at the same total.
        A trial stopped by ``KeyboardInterrupt`` is marked with the user attribute
        ``INTERRUPTED_ATTR`` and does not count: it is run again on resume, and with
        ``"harmony"`` the resumed study reproduces the uninterrupted one exactly.
    sampler_name : {"harmony", "tpe", "cmaes", "random"}
        See :func:`make_sampler`.
    seed : int
        Sampler seed. With ``"harmony"`` the same seed reproduces a sequential run exactly,
        also across a resume.
    storage : str, optuna.storages.BaseStorage or None
        Optuna storage (e.g. ``"sqlite:///tune.db"``); ``None`` for in-memory.
    study_name : str or None
        Study name; an existing study of that name in ``storage`` is loaded.
    direction : {"minimize", "maximize"}
        Optimisation direction.
    sampler_kwargs : mapping or None
        Extra sampler constructor arguments. For ``"harmony"`` with
        ``variant="improved"``, ``n_iterations`` defaults to ``n_trials``, so a resumed
        study must be given the same ``n_trials`` to continue the same schedule.
    catch : tuple of exception types
        Exceptions of the objective that mark a trial failed instead of stopping the run.

    Returns
    -------
    optuna.Study
    """
    if isinstance(n_trials, bool) or not isinstance(n_trials, int) or n_trials < 1:
        raise ValueError(f"n_trials must be an integer >= 1, got {n_trials!r}")
    if direction not in ("minimize", "maximize"):
        raise ValueError(f"direction must be 'minimize' or 'maximize', got {direction!r}")
    kwargs = dict(sampler_kwargs or {})
    if sampler_name == "harmony" and kwargs.get("variant") == "improved":
        kwargs.setdefault("n_iterations", n_trials)
    sampler = make_sampler(sampler_name, seed, kwargs)
    study = optuna.create_study(
        storage=storage,
        sampler=sampler,
        study_name=study_name,
        direction=direction,
        load_if_exists=True,
    )
    remaining = n_trials - _n_counted(study)
    if remaining > 0:
        study.optimize(
            _marking_interrupts(objective),
            n_trials=remaining,
            catch=catch,
            # Stops this worker too when other workers on the same storage fill the budget.
            callbacks=[_Budget(n_trials)],
        )
    return study


def _n_counted(study: optuna.Study) -> int:
    """Finished trials that count toward the budget (interrupted ones do not)."""
    trials = study.get_trials(deepcopy=False, states=FINISHED_STATES)
    return sum(1 for t in trials if t.user_attrs.get(INTERRUPTED_ATTR) is not True)


class _Budget:
    """Callback stopping the study once ``n_trials`` counted trials have finished."""

    def __init__(self, n_trials: int) -> None:
        self.n_trials = n_trials

    def __call__(self, study: optuna.Study, trial: FrozenTrial) -> None:
        if _n_counted(study) >= self.n_trials:
            study.stop()
