"""Tuning results: parameter files from studies, convergence figure, ``results/tuning.md``.

A tuned parameter file ``envs/params/<policy>.yaml`` (format of
:func:`exo_gym.controllers.params.read_param_file`)::

    params:            # controller Params fields, loaded by exo_gym.controllers.make
      k1: [...]        # per-joint values in the order of exo_gym.joints
    env:               # gym.make keyword arguments the parameters were tuned with
      waist_profile: [...]
    tuning:            # provenance
      study: aftc-harmony-s0
      sampler: harmony
      ...

``python -m exo_gym.tuning.report --storage URL --out results --study LABEL=NAME ...``
writes the convergence figure and ``tuning.md`` from the stored studies.
"""

from __future__ import annotations

import argparse
import datetime as dt
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

from exo_gym.tuning.objective import Candidate, candidate_from_attrs

__all__ = [
    "best_so_far",
    "default_trial",
    "plot_convergence",
    "trial_summary",
    "validate",
    "write_tuned_params",
]

from exo_gym.tuning.command import DEFAULT_ATTR


def _complete(study: optuna.Study) -> list[FrozenTrial]:
    return sorted(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)),
                  key=lambda t: t.number)


def default_trial(study: optuna.Study) -> FrozenTrial | None:
    """The completed trial that evaluated the code defaults (None if there is none)."""
    return next((t for t in _complete(study) if t.user_attrs.get(DEFAULT_ATTR)), None)


def best_so_far(study: optuna.Study) -> np.ndarray:
    """Best objective after each finished trial, in trial order.

    Returns
    -------
    ndarray, shape (n_finished,)
        Running minimum of the completed values; a failed trial repeats the previous best
        (``inf`` before any completed trial).
    """
    finished = sorted(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,
                                                               TrialState.FAIL)),
                      key=lambda t: t.number)
    values = [t.value if t.state == TrialState.COMPLETE and t.value is not None else math.inf
              for t in finished]
    return np.minimum.accumulate(np.asarray(values, dtype=float)) if values else np.zeros(0)


def trial_summary(study: optuna.Study) -> dict[str, Any]:
    """Best trial, its value, the defaults' value and the trial count of a study."""
    complete = _complete(study)
    if not complete:
        raise ValueError(f"study {study.study_name!r} has no completed trial")
    best = min(complete, key=lambda t: (t.value, t.number))
    default = default_trial(study)
    return {
        "study": study.study_name,
        "trials": len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,
                                                               TrialState.FAIL))),
        "best_trial": best.number,
        "objective": float(best.value),  # type: ignore[arg-type]
        "default_objective": None if default is None else float(default.value),  # type: ignore[arg-type]
        "candidate": candidate_from_attrs(best.user_attrs),
        "best_attrs": dict(best.user_attrs),
        "default_attrs": {} if default is None else dict(default.user_attrs),
    }


def write_tuned_params(study: optuna.Study, command: str, params_dir: str | Path | None = None,
                       *, storage: str = "", suite: str = "tune") -> Path:
    """Write the best trial of a study as ``<params_dir>/<policy>.yaml``.

    Parameters
    ----------
    study : optuna.Study
        A study made by :func:`exo_gym.tuning.command.tune`.
    command : str
        The exact command that made it (provenance).
    params_dir : str, Path or None
        None: :func:`exo_gym.controllers.params.params_dir` (the shipped sets).
    storage, suite : str
        Provenance.

    Returns
    -------
    Path
    """
    from exo_gym.benchmark.spec import code_version
    from exo_gym.controllers.params import params_dir as shipped_dir
    from exo_gym.controllers.params import write_param_file

    summary = trial_summary(study)
    problem = study.user_attrs["problem"]
    cand: Candidate = summary["candidate"]
    provenance = {
        "env": cand.env_overrides(),
        "tuning": {
            "study": study.study_name,
            "storage": storage,
            "sampler": study.user_attrs.get("sampler"),
            "sampler_seed": study.user_attrs.get("seed"),
            "trials": summary["trials"],
            "best_trial": summary["best_trial"],
            "objective": summary["objective"],
            "default_objective": summary["default_objective"],
            "objective_definition": "exo_gym.tuning.objective (mean episode J_e)",
            "weights": problem["weights"],
            "suite": suite,
            "episodes": problem["episodes"],
            "env_kwargs": problem["env_kwargs"],
            "grouping": problem["grouping"],
            "waist_bound_rad": problem["waist_bound"],
            "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "code_version": code_version(),
            "command": command,
        },
    }
    target = Path(params_dir) if params_dir is not None else shipped_dir()
    return write_param_file(target / f"{problem['policy']}.yaml", cand.params, provenance,
                            merge=False)


def validate(study: optuna.Study, episodes: Sequence[tuple[str, int]], store_dir: str | Path,
             *, workers: int = 1) -> dict[str, float]:
    """Objective of the defaults and of the best trial on other episodes.

    Parameters
    ----------
    study : optuna.Study
        A tuning study (its stored problem gives the env settings and weights).
    episodes : sequence of (str, int)
        ``(scenario, seed)`` pairs, typically tune-suite episodes not used by the study.
    store_dir : str or Path
        Episode store.

    Returns
    -------
    dict
        ``{"default": J, "tuned": J}`` on ``episodes``.
    """
    from exo_gym.tuning.command import TuningProblem
    from exo_gym.tuning.objective import ObjectiveWeights

    p = study.user_attrs["problem"]
    problem = TuningProblem(p["policy"], tuple((s, int(k)) for s, k in episodes),
                            dict(p["env_kwargs"]), p["grouping"], p["waist_bound"],
                            ObjectiveWeights(**p["weights"]), p["env_id"])
    summary = trial_summary(study)
    out = {}
    for label, attrs in (("default", summary["default_attrs"]),
                         ("tuned", summary["best_attrs"])):
        out[label], _ = problem.evaluate(candidate_from_attrs(attrs), store_dir,
                                         workers=workers)
    return out


def plot_convergence(curves: Mapping[str, np.ndarray], path: str | Path,
                     title: str = "") -> Path:
    """Best objective against trials, one line per sampler.

    Parameters
    ----------
    curves : mapping of str to ndarray
        Label -> :func:`best_so_far` of a study.
    path : str or Path
        PNG file to write.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 3.8), dpi=120)
    for label, curve in curves.items():
        ax.step(np.arange(1, curve.size + 1), curve, where="post", label=label)
    ax.set_xlabel("trial")
    ax.set_ylabel("best objective J (lower is better)")
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def _fmt(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def controller_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """Markdown table: policy, trials, default J, tuned J, change, held-out J's."""
    lines = ["| policy | trials | J defaults | J tuned | change | held-out J defaults | "
             "held-out J tuned |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        d, t = r["default_objective"], r["objective"]
        change = f"{100.0 * (t - d) / d:+.1f} %" if d else "n/a"
        hd, ht = r.get("heldout_default"), r.get("heldout_tuned")
        lines.append(f"| {r['policy']} | {r['trials']} | {_fmt(d)} | {_fmt(t)} | {change} | "
                     f"{_fmt(hd) if hd is not None else '-'} | "
                     f"{_fmt(ht) if ht is not None else '-'} |")
    return "\n".join(lines)


def params_table(summary: Mapping[str, Any]) -> str:
    """Markdown table of the parameters found (and the trial means of the metrics)."""
    cand: Candidate = summary["candidate"]
    lines = ["| parameter | tuned value |", "|---|---|"]
    lines += [f"| {k} | {_fmt(v)} |" for k, v in cand.params.items()]
    lines.append(f"| env.waist_profile | {_fmt(list(cand.waist_profile))} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the convergence and controller tables of stored studies; write the figure."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--storage", required=True)
    parser.add_argument("--study", action="append", default=[], metavar="LABEL=NAME",
                        help="a study for the convergence figure (repeatable)")
    parser.add_argument("--figure", default="results/figures/tuning_convergence.png")
    args = parser.parse_args(argv)
    curves = {}
    for item in args.study:
        label, _, name = item.partition("=")
        study = optuna.load_study(study_name=name, storage=args.storage)
        curves[label] = best_so_far(study)
        s = trial_summary(study)
        print(f"{label}: {s['trials']} trials, best {s['objective']:.4f} (trial "
              f"{s['best_trial']}), defaults {s['default_objective']}")
    if curves:
        print(f"wrote {plot_convergence(curves, args.figure)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
