"""``exo-gym leaderboard``: run a suite, write ``DIR/leaderboard.{md,csv}`` and figures.

::

    exo-gym leaderboard --suite paper --seeds 10 --out results

Runs every policy (``--policy``, else the suite's ``policies``, else
:data:`DEFAULT_POLICIES`) on every scenario of the suite (or ``--scenario``) for seeds
``0..N-1`` (``--seeds``, else the suite's), stores episodes in ``DIR`` (resumable),
stores traces of the first seed, then writes the tables (see
:mod:`exo_gym.benchmark.leaderboard`), ``DIR/provenance.json`` and ``DIR/figures/``.
"""

from __future__ import annotations

import argparse
import os
import shlex
from pathlib import Path
from typing import Any

from exo_gym.benchmark.commands_bench import (
    add_common,
    check_common,
    env_kwargs,
    parse_seeds,
    split_list,
    with_trust,
)

DEFAULT_POLICIES: tuple[str, ...] = ("ctc", "smc", "smc_oracle", "pftc", "pftc_oracle", "aftc",
                                   "aftc_oracle")
DEFAULT_OUT = "results"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register ``exo-gym leaderboard`` options."""
    parser.add_argument("--suite", default="paper", help="suite name (default paper)")
    parser.add_argument("--seeds", default=None, metavar="N|A-B|a,b",
                        help="seed count, range or list (default: the suite's)")
    add_common(parser, DEFAULT_OUT, min(2, os.cpu_count() or 1))
    parser.add_argument("--resamples", type=int, default=2000, metavar="B",
                        help="bootstrap resamples (default 2000)")
    parser.add_argument("--bootstrap-seed", type=int, default=0, metavar="S",
                        help="bootstrap seed (default 0)")
    parser.add_argument("--no-figures", action="store_true", help="skip the figures")
    parser.add_argument("--force", action="store_true",
                        help="allow writing into the committed results/ of this checkout")
    parser.add_argument("--section", action="append", default=None, metavar="DIR",
                        help="append another leaderboard directory's overall table and time "
                             "walked (e.g. results/contact; repeatable)")


def committed_results_dir() -> Path | None:
    """The ``results/`` directory of the git checkout exo_gym runs from (None if none)."""
    root = Path(__file__).resolve().parents[2]
    return root / "results" if (root / ".git").exists() else None


def check_out_dir(out: str | os.PathLike[str], force: bool) -> None:
    """Refuse to write into the checkout's committed ``results/`` without ``--force``.

    Parameters
    ----------
    out : path
        The ``--out`` directory.
    force : bool
        ``--force`` was given.
    """
    committed = committed_results_dir()
    if committed is None or force:
        return
    target = Path(out).resolve()
    if target == committed or committed in target.parents:
        raise ValueError(f"--out {os.fspath(out)} is inside the committed results "
                         f"({committed}); pass --force to regenerate them, or choose "
                         "another --out")


def _suite_seeds(seeds: Any) -> list[int]:
    if isinstance(seeds, int):
        return list(range(seeds))
    return [int(s) for s in seeds]


def command_line(args: argparse.Namespace) -> str:
    """The ``exo-gym leaderboard`` command that reproduces this run."""
    parts = ["exo-gym", "leaderboard", "--suite", args.suite]
    if args.seeds is not None:
        parts += ["--seeds", str(args.seeds)]
    if args.duration is not None:
        parts += ["--duration", f"{args.duration:g}"]
    for p in split_list(args.policy):
        parts += ["--policy", p]
    for s in split_list(args.scenario):
        parts += ["--scenario", s]
    if args.env_id != "ExoFault-v0":
        parts += ["--env-id", args.env_id]
    if args.resamples != 2000:
        parts += ["--resamples", str(args.resamples)]
    if args.bootstrap_seed:
        parts += ["--bootstrap-seed", str(args.bootstrap_seed)]
    for d in getattr(args, "section", None) or []:
        parts += ["--section", os.fspath(d)]
    if getattr(args, "trust_pickle", False):
        parts += ["--trust-pickle"]
    parts += ["--out", os.fspath(args.out)]
    if getattr(args, "force", False):
        parts += ["--force"]
    return shlex.join(parts)


def machine_description() -> str:
    """Processor model (``/proc/cpuinfo`` where there is one), architecture and CPU count:
    with the versions, what decides the last bits of a run's numbers."""
    import os
    import platform

    model = platform.processor() or ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.partition(":")[2].strip()
                    break
    except OSError:
        pass
    return f"{model or 'unknown processor'}, {platform.machine()}, {os.cpu_count()} CPUs"


def provenance(args: argparse.Namespace, suite: str, seeds: list[int],
               policies: list[str], scenarios: list[str]) -> dict[str, Any]:
    """Versions, selection, date and command of a leaderboard run."""
    import datetime
    import platform
    from importlib import metadata

    import exo_gym
    from exo_gym.benchmark.spec import code_version

    def version(dist: str) -> str:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return "not installed"

    return {
        "command": command_line(args),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "exo_gym": exo_gym.__version__,
        "code_version": code_version(),
        "mujoco": version("mujoco"),
        "numpy": version("numpy"),
        "gymnasium": version("gymnasium"),
        "python": platform.python_version(),
        "machine": machine_description(),
        "suite": suite,
        "scenarios": ", ".join(scenarios),
        "policies": ", ".join(policies),
        "seeds": f"{len(seeds)} ({seeds[0]}..{seeds[-1]})" if len(seeds) > 1 else str(seeds),
        "duration_s": "scenario default" if args.duration is None else f"{args.duration:g}",
        "env_id": args.env_id,
        "bootstrap": f"{args.resamples} resamples, seed {args.bootstrap_seed}, 95 % percentile",
        "executor": f"{args.executor}, {args.workers} workers (results do not depend on it)",
    }


def policy_source(name: str, params: dict[str, Any] | None = None,
                  ground: str = "pinned") -> str:
    """Where a policy's parameters come from, for the leaderboard's provenance.

    Controllers: the parameter file (by default the shipped set of ``ground``) and how
    it was tuned (or code defaults, also when ``params`` holds ``params_path=False``);
    SB3 agents: algorithm and training budget from the agent's ``training.json``.
    """
    import json
    from pathlib import Path

    from exo_gym.benchmark.spec import SB3_PREFIX

    if name.startswith(SB3_PREFIX):
        agent = Path(name[len(SB3_PREFIX):])
        info = agent.parent / "training.json" if agent.suffix == ".zip" else agent / "training.json"
        if not info.exists():
            return f"agent {agent}, no training.json"
        t = json.loads(info.read_text(encoding="utf-8"))
        b = t.get("budget", {})
        base = f", residual on {b['controller']}" if b.get("residual_fraction") else ""
        return (f"{t.get('algo', '?').upper()} agent{base}: {b.get('agent_steps', '?')} agent "
                f"steps at {b.get('agent_hz', '?')} Hz ({b.get('env_steps', '?')} env steps, "
                f"{b.get('wall_time_s', '?')} s wall), trained on suite {b.get('suite', '?')}")
    from exo_gym import controllers

    if name not in controllers.available():
        entry = controllers.lookup(name)
        digest = entry.source_digest()
        return f"user policy {name}" + (f", source digest {digest}" if digest else "")
    from exo_gym.controllers.params import params_dir, read_param_file

    pp = params.get("params_path") if params is not None else None
    if pp is False:
        return "code defaults (shipped parameter file not read, default waist)"
    path = (Path(pp) if isinstance(pp, str)
            else controllers.shipped_param_path(name.split("?")[0], ground,
                                                str((params or {}).get("variant", "tuned"))))
    if path is None or not path.exists():
        return "code defaults"
    _, prov = read_param_file(path)
    tuning = prov.get("tuning")
    where = (str(pp) if isinstance(pp, str)
             else f"envs/params/{path.relative_to(params_dir()).as_posix()}")
    if not isinstance(tuning, dict):
        return f"{where} (untuned)"
    return (f"{where}: {tuning.get('sampler')} search, {tuning.get('trials')} trials on suite "
            f"{tuning.get('suite')} of {tuning.get('env_id', 'ExoFault-v0')} "
            f"(objective {tuning.get('objective', float('nan')):.3g}, "
            f"defaults {tuning.get('default_objective', float('nan')):.3g}), "
            f"{tuning.get('date', '')}")


def selection(args: argparse.Namespace) -> tuple[list[Any], list[int], list[Any]]:
    """The scenarios, seeds and policy specs of a leaderboard command: the options', else
    the suite's, else :data:`DEFAULT_POLICIES`."""
    from exo_gym.benchmark.spec import PolicySpec

    scenarios: list[Any] = split_list(args.scenario)
    suite_policies: list[str] = []
    seeds = parse_seeds(args.seeds) if args.seeds is not None else []
    if not scenarios or not seeds:
        from exo_gym.faults import load_suite

        suite = load_suite(args.suite)
        scenarios = scenarios or list(suite.scenarios)
        seeds = seeds or _suite_seeds(suite.seeds)
        suite_policies = list(getattr(suite, "policies", None) or [])
    names = split_list(args.policy) or suite_policies or list(DEFAULT_POLICIES)
    from exo_gym.benchmark.recipes import expand_recipes

    specs = expand_recipes([PolicySpec.parse(p) for p in names])  # a recipe: one per seed
    return scenarios, seeds, [with_trust(s, args.trust_pickle) for s in specs]


def run(args: argparse.Namespace) -> int:
    """Run the suite and write the leaderboard; returns the exit code."""
    import json

    from exo_gym.benchmark.leaderboard import write_leaderboard
    from exo_gym.benchmark.sweep import run_sweep
    from exo_gym.controllers import registered_ground

    check_common(args)
    check_out_dir(args.out, args.force)
    if args.resamples < 1:
        raise ValueError(f"--resamples must be >= 1, got {args.resamples}")
    for d in args.section or []:
        if not (Path(d) / "leaderboard.csv").is_file():
            raise ValueError(f"--section {d}: no leaderboard.csv there (write that "
                             f"leaderboard first, e.g. make leaderboard-contact)")
    scenarios, seeds, policies = selection(args)
    df = run_sweep(policies, scenarios, seeds, os.fspath(args.out), env_kwargs=env_kwargs(args),
                   env_id=args.env_id, workers=args.workers, executor=args.executor,
                   address=args.address, trace_seeds=seeds[:1], progress=not args.no_progress,
                   batch=args.batch)
    scenario_names = sorted(df["scenario"].unique()) if len(df) else []
    prov = provenance(args, args.suite, seeds, [p.label for p in policies], scenario_names)
    ground = registered_ground(args.env_id, env_kwargs(args))
    for p in policies:
        prov[f"parameters of {p.label}"] = policy_source(p.name, p.params, ground)
    out = Path(args.out)
    from exo_gym.benchmark.leaderboard import HEADLINE
    from exo_gym.benchmark.recipes import write_recipes

    recipes = write_recipes(df, out, HEADLINE, args.resamples, args.bootstrap_seed)
    summary = write_leaderboard(df, out, prov, n_resamples=args.resamples,
                                seed=args.bootstrap_seed, sections=args.section or (),
                                recipes=recipes)
    (out / "provenance.json").write_text(json.dumps(prov, indent=2) + "\n", encoding="utf-8")
    written = [out / "leaderboard.md", out / "leaderboard.csv"]
    if not args.no_figures:
        from exo_gym.benchmark.figures import make_figures

        written += make_figures(out, df, summary)
    print(f"{len(df)} episodes; wrote {len(written)} files to {out}/ (leaderboard.md)")
    return 0

