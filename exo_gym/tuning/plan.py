"""The fair tuning plan: every controller at the same budget (``exo-gym tune-all``).

The plan tunes every controller of the leaderboard, ``ctc``, ``smc`` and both declared
variants of the PFTC and the AFTC (``pftc[paper]``, ``pftc[tuned]``, ``aftc[paper]``,
``aftc[tuned]``), with the same three samplers (harmony search, CMA-ES, TPE), the same
study seeds, the same trial budget per study, the same episodes and the same objective
(:mod:`exo_gym.tuning.objective`). The ``paper`` variants are tuned under the constraint
``xi_floor_active_frac <= floor_limit`` on a nominal episode
(:meth:`~exo_gym.tuning.problem.TuningProblem.penalised`): the Xi floor must stay a
numerical safeguard, not the law.

Sampler settings (:func:`fair_sampler_kwargs`), for a search of ``d`` dimensions (the
controller's parameters plus the five waist offsets):

* start-up: ``n0 = max(10, 2 d)`` trials (36 for the 18 dimensions of ``aftc[paper]``,
  12 % of a 300-trial study): the harmony memory of harmony search (``hms = n0``, filled
  by uniform draws) and TPE's ``n_startup_trials``. The samplers' defaults (10) do not
  grow with the dimension, so in 17-18 dimensions their first model (TPE's densities,
  the harmony memory) rests on fewer points than dimensions; two per dimension covers
  each dimension before a model is fitted. CMA-ES draws no uniform start: it samples a
  Gaussian around the defaults (``x0``) from its first generation (population
  ``4 + 3 ln d``, Optuna's default).
* harmony search: Mahdavi's improved schedule over the study's budget, ``hmcr = 0.95``,
  PAR from 0.35 to 0.99, bandwidth from 5 % to 0.1 % of each range (the ranges of
  Mahdavi et al. 2007 and of :mod:`exo_gym.tuning.harmony`; explore early, refine late).
* TPE: ``multivariate=True``: the gains act jointly (the loop's poles depend on products
  such as ``xi1 xi2``), which the independent TPE cannot model.
* every study's trial 0 is the code defaults (with the variant's fixed values), so each
  holds the defaults' objective on its episodes.

The plan is one Optuna storage (``OUT/tuning.db``); rerunning the same command resumes
every study up to its budget (``exo-gym tune``'s resume), so it may be stopped and run
again at any time. When every study is complete it writes each controller's best set
(the best trial over its samplers and seeds, the same choice for every controller) to
``--params-dir`` and recalibrates the FDI thresholds of each tuned AFTC set for its own
gains, on the residual from its detector's warm-up (``fdi_warmup_s``) on
(:func:`exo_gym.controllers.fdi.calibrate_scenario`, nominal and noise-only cards), then
the report (:mod:`exo_gym.tuning.fair_report`).

The command is :mod:`exo_gym.tuning.tune_all`. Module level imports only the standard
library and :mod:`exo_gym.tuning.problem`, so ``exo-gym --help`` stays fast.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from exo_gym.tuning.problem import TuningProblem, select_episodes

__all__ = ["CONTROLLERS", "FairPlan", "StudySpec", "estimate_seconds", "fair_sampler_kwargs",
           "finalize", "parse_controller", "run_plan", "startup_trials", "study_seconds"]

CONTROLLERS: tuple[str, ...] = ("ctc", "smc", "pftc[paper]", "pftc[tuned]", "aftc[paper]",
                                "aftc[tuned]")
"""The controllers of the fair plan, as leaderboard labels ``name[variant]``."""
SAMPLERS: tuple[str, ...] = ("harmony", "cmaes", "tpe")
"""The samplers every controller is tuned with."""
FAIR_TRIALS = 300
"""Trials per sampler, controller and study seed of the full plan."""
FLOOR_LIMIT = 0.05
"""Largest share of joint-steps with the Xi floor active on nominal for a ``paper`` set."""
CALIBRATION = {"nominal": tuple(range(10, 18)), "noise_only": tuple(range(10, 18))}
"""Fault-free cards and seeds the FDI thresholds of a tuned AFTC set are calibrated on
(those of the shipped set's provenance, margin 2, warm-up 0.5 s)."""


def parse_controller(label: str) -> tuple[str, str | None]:
    """``"aftc[paper]"`` -> ``("aftc", "paper")``, ``"ctc"`` -> ``("ctc", None)``."""
    m = re.fullmatch(r"([A-Za-z0-9_.-]+)(?:\[(paper|tuned)\])?", label)
    if m is None:
        raise ValueError(f"controller must be NAME or NAME[paper|tuned], got {label!r}")
    name, variant = m.group(1), m.group(2)
    from exo_gym.tuning.command import VARIANT_POLICIES

    if variant is not None and name not in VARIANT_POLICIES:
        raise ValueError(f"controller {label!r}: only {', '.join(VARIANT_POLICIES)} have "
                         "variants")
    return name, variant


@dataclass(frozen=True)
class StudySpec:
    """One study of the plan: a controller (and variant), a sampler, a seed."""

    policy: str
    variant: str | None
    sampler: str
    seed: int

    @property
    def label(self) -> str:
        """The controller's label, ``aftc[paper]``."""
        return self.policy + (f"[{self.variant}]" if self.variant else "")

    @property
    def name(self) -> str:
        """The study name, ``aftc-paper-cmaes-s0`` (as ``exo-gym tune --variant``)."""
        variant = f"-{self.variant}" if self.variant else ""
        return f"{self.policy}{variant}-{self.sampler}-s{self.seed}"


@dataclass(frozen=True)
class FairPlan:
    """The studies of the fair tuning plan and what they share.

    Parameters
    ----------
    out : Path
        Directory of the storage (``tuning.db``), the episode stores and the sets.
    trials : int
        Trials per study (>= 1; the full plan's is :data:`FAIR_TRIALS`).
    seeds : tuple of int
        Study seeds (the samplers' seeds).
    samplers, controllers : tuple of str
        :data:`SAMPLERS` and :data:`CONTROLLERS` by default.
    suite, episodes_per_trial, scenarios, duration, grouping, waist_bound, env_id
        The problem every trial is scored on (:class:`TuningProblem`).
    floor_limit : float
        The ``paper`` variants' constraint (:data:`FLOOR_LIMIT`).
    calibration_duration : float or None
        Length (s) of the FDI calibration episodes; None: the cards' own (as the
        shipped set's thresholds).
    """

    out: Path
    trials: int = FAIR_TRIALS
    seeds: tuple[int, ...] = (0, 1, 2)
    samplers: tuple[str, ...] = SAMPLERS
    controllers: tuple[str, ...] = CONTROLLERS
    suite: str = "tune"
    episodes_per_trial: int = 9
    scenarios: tuple[str, ...] = ()
    duration: float = 5.0
    grouping: str = "shared"
    waist_bound: float = 0.05
    env_id: str = "ExoFault-v0"
    floor_limit: float = FLOOR_LIMIT
    calibration_duration: float | None = None
    episodes: tuple[tuple[str, int], ...] = field(default=(), compare=False)

    def __post_init__(self) -> None:
        from exo_gym.tuning.studies import SAMPLER_NAMES

        if isinstance(self.trials, bool) or not isinstance(self.trials, int) or self.trials < 1:
            raise ValueError(f"trials must be an integer >= 1, got {self.trials!r}")
        if not self.seeds or any(isinstance(s, bool) or not isinstance(s, int) or s < 0
                                 for s in self.seeds):
            raise ValueError(f"seeds must be one or more ints >= 0, got {self.seeds!r}")
        bad = [s for s in self.samplers if s not in SAMPLER_NAMES]
        if not self.samplers or bad:
            raise ValueError(f"samplers must be among {SAMPLER_NAMES}, got {self.samplers!r}")
        from exo_gym.tuning.objective import declared_space

        if not self.controllers:
            raise ValueError("controllers must name at least one controller")
        for label in self.controllers:
            declared_space(parse_controller(label)[0])  # a tunable policy, or a clear error
        if not self.duration > 0:
            raise ValueError(f"duration must be > 0 s, got {self.duration!r}")
        if not 0.0 <= self.floor_limit < 1.0:
            raise ValueError(f"floor_limit must be in [0, 1), got {self.floor_limit!r}")
        episodes = select_episodes(self.suite, self.episodes_per_trial,
                                   list(self.scenarios) or None)
        object.__setattr__(self, "episodes", episodes)

    @property
    def storage(self) -> str:
        """The plan's Optuna storage URL."""
        return f"sqlite:///{Path(self.out) / 'tuning.db'}"

    def studies(self) -> list[StudySpec]:
        """Every study, controller by controller, then sampler, then seed."""
        return [StudySpec(*parse_controller(c), sampler, seed) for c in self.controllers
                for sampler in self.samplers for seed in self.seeds]

    def problem(self, label: str) -> TuningProblem:
        """The problem a controller's studies share (its variant's constraint).

        Every candidate is the code defaults (with the variant's fixed values) under the
        searched values: no parameter file enters the search, so the sets the plan
        writes at the end (and their recalibrated thresholds, which do not act on the
        control) never change the problem of a study being resumed.
        """
        policy, variant = parse_controller(label)
        return TuningProblem(
            policy, self.episodes, {"duration": float(self.duration)}, self.grouping,
            float(self.waist_bound), env_id=self.env_id, variant=variant,
            floor_limit=self.floor_limit if variant == "paper" else None)

    def dims(self, label: str) -> int:
        """Search dimensions of a controller's studies (parameters and waist offsets)."""
        return len(self.problem(label).start_trial_params())


def startup_trials(n_dims: int, n_trials: int) -> int:
    """Uniform start-up trials of harmony search and TPE: ``max(10, 2 d)``, and fewer
    than the study's trials (a budget smaller than that, as in a test, keeps one trial
    for the sampler's own rule)."""
    if n_dims < 1 or n_trials < 1:
        raise ValueError(f"n_dims and n_trials must be >= 1, got {n_dims}, {n_trials}")
    return max(1, min(max(10, 2 * int(n_dims)), int(n_trials) - 1))


def fair_sampler_kwargs(sampler: str, n_dims: int, n_trials: int) -> dict[str, Any]:
    """The plan's settings of a sampler for a ``n_dims``-dimensional search.

    Parameters
    ----------
    sampler : {"harmony", "cmaes", "tpe", "random"}
    n_dims : int
        Search dimensions (>= 1).
    n_trials : int
        The study's trials (>= 1): the span of harmony search's improved schedule.

    Returns
    -------
    dict
        Constructor arguments (module notes; start-up :func:`startup_trials`).
    """
    n0 = startup_trials(n_dims, n_trials)
    if sampler == "harmony":
        if n_trials <= n0:  # no trial left for the schedule: Geem's constant PAR and bw
            return {"hms": n0, "hmcr": 0.95, "par": 0.35, "bw": 0.05}
        return {"hms": n0, "hmcr": 0.95, "par": 0.35, "par_final": 0.99, "bw": 0.05,
                "bw_final": 0.001, "variant": "improved"}
    if sampler == "tpe":
        return {"n_startup_trials": n0, "multivariate": True}
    return {}


def study_seconds(storage: str, name: str) -> list[float]:
    """Wall times (s) of a stored study's completed trials (none if it does not exist)."""
    import optuna
    from optuna.trial import TrialState

    try:
        study = optuna.load_study(study_name=name, storage=storage)
    except KeyError:
        return []
    return [(t.datetime_complete - t.datetime_start).total_seconds()
            for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
            if t.datetime_complete is not None and t.datetime_start is not None]


def probe_seconds(plan: FairPlan, label: str, scratch: Path) -> float:
    """Wall time (s) of one trial of a controller's defaults, measured here.

    The trial's episodes run in a fresh episode store under ``scratch`` (nothing is
    reused), with the constraint's episode for a ``paper`` variant.
    """
    import optuna

    from exo_gym.tuning.objective import suggest_candidate

    problem = plan.problem(label)
    trial = optuna.trial.FixedTrial(problem.start_trial_params())
    cand = suggest_candidate(trial, problem.policy, problem.grouping,  # type: ignore[arg-type]
                             problem.waist_bound, problem.fixed_params())
    store = scratch / label.replace("[", "-").replace("]", "")
    start = time.perf_counter()
    problem.evaluate(cand, store)
    if problem.floor_limit is not None:
        problem.floor_fraction(cand, store)
    return time.perf_counter() - start


def estimate_seconds(plan: FairPlan, jobs: int, scratch: Path) -> dict[str, Any]:
    """Wall time the plan still needs on this machine, from measured trial times.

    Per controller, the mean time of the trials its studies completed in the plan's
    storage, or (none yet) of one probe trial of its defaults (:func:`probe_seconds`,
    after one throwaway trial that pays the process's start-up); times the trials its
    studies still need, summed, over ``jobs`` studies at a time. The defaults' trial is
    one sample of a trial's cost: a candidate that falls early runs shorter, one that
    saturates may run longer; two studies at a time on two cores assume the cores are
    otherwise idle.

    Returns
    -------
    dict
        ``seconds`` (the estimate), ``per_trial`` (controller -> s), ``measured``
        (controller -> "stored" or "probe"), ``remaining`` (controller -> trials).
    """
    per_trial: dict[str, float] = {}
    measured: dict[str, str] = {}
    remaining: dict[str, int] = {}
    warm = False
    for label in plan.controllers:
        specs = [s for s in plan.studies() if s.label == label]
        times = [t for s in specs for t in study_seconds(plan.storage, s.name)]
        remaining[label] = sum(max(plan.trials - len(study_seconds(plan.storage, s.name)), 0)
                               for s in specs)
        if times:
            per_trial[label], measured[label] = sum(times) / len(times), "stored"
            continue
        if not warm:
            # The process's first trial also loads the compiled kernels and builds the
            # models: a throwaway trial first, so that no probe carries that cost.
            probe_seconds(plan, label, scratch / "warm-up")
            warm = True
        per_trial[label], measured[label] = probe_seconds(plan, label, scratch), "probe"
    total = sum(per_trial[k] * remaining[k] for k in plan.controllers) / max(jobs, 1)
    return {"seconds": total, "per_trial": per_trial, "measured": measured,
            "remaining": remaining}


def _run_study(plan: FairPlan, spec: StudySpec) -> str:
    """Run (or resume) one study to the plan's budget; returns its name."""
    import optuna

    from exo_gym.tuning.command import tune

    problem = plan.problem(spec.label)
    storage = optuna.storages.RDBStorage(
        plan.storage, engine_kwargs={"connect_args": {"timeout": 120}})
    kwargs = fair_sampler_kwargs(spec.sampler, len(problem.start_trial_params()),
                                 plan.trials)
    tune(problem, plan.trials, sampler=spec.sampler, seed=spec.seed, storage=storage,
         study_name=spec.name, store_dir=Path(plan.out) / "episodes" / spec.name,
         sampler_kwargs=kwargs)
    return spec.name


def _finished(plan: FairPlan) -> int:
    """Finished trials of the plan's studies in its storage (at most the budget each)."""
    import optuna

    summaries = optuna.get_all_study_summaries(plan.storage, include_best_trial=False)
    names = {s.name for s in plan.studies()}
    return sum(min(s.n_trials, plan.trials) for s in summaries if s.study_name in names)


def run_plan(plan: FairPlan, jobs: int = 2, progress: bool = True) -> None:
    """Run every study of the plan, ``jobs`` at a time in separate processes.

    Resumable: a complete study runs no trial, an interrupted one continues. The progress
    bar counts the finished trials of every study in the storage.
    """
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    Path(plan.out).mkdir(parents=True, exist_ok=True)
    specs = plan.studies()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(specs) * plan.trials, initial=_finished(plan), unit="trial",
                   desc="tune-all")
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=max(1, jobs), mp_context=ctx) as pool:
        pending = {pool.submit(_run_study, plan, s) for s in specs}
        while pending:
            done, pending = wait(pending, timeout=10.0, return_when=FIRST_COMPLETED)
            for f in done:
                f.result()  # a study that raised stops the plan with its error
            if bar is not None:
                bar.n = _finished(plan)
                bar.refresh()
    if bar is not None:
        bar.close()


def best_study(plan: FairPlan, label: str) -> Any:
    """The study holding a controller's best trial over its samplers and seeds."""
    import optuna

    studies = [optuna.load_study(study_name=s.name, storage=plan.storage)
               for s in plan.studies() if s.label == label]
    return min(studies, key=lambda st: (st.best_value, st.study_name))


def finalize(plan: FairPlan, params_dir: Path, command: str,
             progress: bool = True) -> tuple[dict[str, Path], dict[str, str]]:
    """Write each controller's best set and recalibrate every tuned AFTC set's thresholds.

    Parameters
    ----------
    plan : FairPlan
        A plan whose studies are complete.
    params_dir : Path
        Where the sets go (``<name>.yaml``, ``<name>-paper.yaml``).
    command : str
        The command that ran the plan (the sets' provenance).
    progress : bool
        Progress bars of the calibration episodes.

    Returns
    -------
    written : dict
        Controller label -> the written file.
    notes : dict
        Controller label -> why its thresholds could not be recalibrated (a set that
        does not walk a fault-free card to its end has no fault-free residual to
        calibrate on; the file then keeps the thresholds it had).
    """
    from exo_gym.controllers.aftc import AFTCParams
    from exo_gym.controllers.fdi import calibrate_scenario
    from exo_gym.controllers.params import read_param_file
    from exo_gym.tuning.report import write_tuned_params

    written: dict[str, Path] = {}
    notes: dict[str, str] = {}
    for label in plan.controllers:
        study = best_study(plan, label)
        path = write_tuned_params(study, command, params_dir, storage=plan.storage,
                                  suite=plan.suite)
        written[label] = path
        if parse_controller(label)[0] != "aftc":
            continue
        # The residual is calibrated from the time the set's detector starts detecting.
        warmup = float(read_param_file(path)[0].get("fdi_warmup_s",
                                                   AFTCParams().fdi_warmup_s))
        for card, seeds in CALIBRATION.items():
            try:
                calibrate_scenario(card, seeds, margin=2.0, warmup_s=warmup,
                                   duration=plan.calibration_duration, store=True,
                                   env_id=plan.env_id, params_path=path, progress=progress)
            except ValueError as exc:
                notes[label] = f"{card}: {exc}"
                break
    return written, notes
