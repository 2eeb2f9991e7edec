"""``exo-gym bench``: run any policies x scenarios x seeds into a store, print a summary.

Examples::

    exo-gym bench --policy aftc,smc --scenario knee_loe50 --seeds 0-9 --duration 6
    exo-gym bench --policy "pftc?xi3=5" --policy sb3:baselines/agents/sac_pure --seeds 4
    exo-gym bench --policy my_controller.py:make_pd --scenario nominal

Seeds: ``N`` (a count: 0..N-1), ``A-B`` (inclusive range) or ``1,5,7``. Policies: names
(comma lists or repeated ``--policy``; built-in, registered or from the entry-point group
``exo_gym.policies``), ``sb3:<agent dir>``, ``path/to/file.py:factory``,
``module:factory``, each optionally with parameters ``name?key=value&key=value``. Every
policy is built once before any episode runs, so a bad name or parameter is an error
before any work. Results go to ``--out`` (see
``exo_gym.benchmark.store``); a rerun skips what is done. Heavy modules are imported in
:func:`run` only, so ``--help`` stays fast.
"""

from __future__ import annotations

import argparse
import os
from typing import Any

from exo_gym.benchmark.spec import DEFAULT_BATCH, MAX_BATCH

DEFAULT_OUT = "results/bench"
DEFAULT_ENV_ID = "ExoFault-v0"


def parse_seeds(text: str) -> list[int]:
    """Seeds from ``"N"`` (count), ``"A-B"`` (inclusive) or ``"a,b,c"``.

    Raises
    ------
    ValueError
        On malformed text, a negative seed or an empty range.
    """
    text = str(text).strip()
    try:
        if "," in text:
            seeds = [int(s) for s in text.split(",") if s.strip()]
        elif "-" in text[1:]:
            a, b = text.split("-", 1)
            seeds = list(range(int(a), int(b) + 1))
        else:
            seeds = list(range(int(text)))
    except ValueError:
        raise ValueError(f"--seeds must be N, A-B or a,b,c with ints >= 0; got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise ValueError(f"--seeds must give at least one seed, all >= 0; got {text!r}")
    return seeds


def split_list(values: list[str] | None) -> list[str]:
    """Flatten repeated and comma-separated options, keeping order, dropping repeats.

    Commas inside brackets or quotes belong to a value (``"pftc?xi1=[1,2,3,4,5,6,7]"``).
    """
    out: list[str] = []
    for v in values or []:
        for item in _top_level_split(v):
            item = item.strip()
            if item and item not in out:
                out.append(item)
    return out


def _top_level_split(text: str) -> list[str]:
    """``text`` split at the commas outside brackets and quotes."""
    parts, depth, quote, start = [], 0, "", 0
    for i, ch in enumerate(text):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return parts


def add_common(parser: argparse.ArgumentParser, out_default: str, workers_default: int) -> None:
    """Options shared by ``bench`` and ``leaderboard``."""
    parser.add_argument("--policy", action="append", metavar="NAME",
                        help="policy name(s): comma list or repeated; sb3:AGENT_DIR; "
                             "file.py:factory; module:factory; name?k=v")
    parser.add_argument("--scenario", action="append", metavar="NAME",
                        help="scenario name(s) or card path(s): comma list or repeated")
    parser.add_argument("--duration", type=float, default=None, metavar="S",
                        help="episode length in s (default: the scenario's)")
    parser.add_argument("--out", default=out_default, metavar="DIR",
                        help=f"result directory (default {out_default})")
    parser.add_argument("--workers", type=int, default=workers_default, metavar="N",
                        help=f"parallel episodes (default {workers_default})")
    parser.add_argument("--batch", type=int, default=DEFAULT_BATCH, metavar="N",
                        help="most episodes of a controller run together on one vector env "
                             f"(1 to {MAX_BATCH}; 1: one by one; the numbers are the same; "
                             f"default {DEFAULT_BATCH})")
    parser.add_argument("--executor", choices=("local", "ray"), default="local",
                        help="local processes (default) or Ray")
    parser.add_argument("--address", default=None, metavar="A",
                        help="address of a running Ray cluster (with --executor ray)")
    parser.add_argument("--env-id", default=DEFAULT_ENV_ID, metavar="ID",
                        help=f"Gymnasium id of the env (default {DEFAULT_ENV_ID})")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--trust-pickle", action="store_true",
                        help="allow loading SB3 .zip agents, which unpickle (can run code)")


def with_trust(spec: Any, trust_pickle: bool) -> Any:
    """An ``sb3:`` spec with ``trust_pickle=True`` when ``--trust-pickle`` was given."""
    from exo_gym.benchmark.spec import SB3_PREFIX, PolicySpec

    if not trust_pickle or not spec.name.startswith(SB3_PREFIX):
        return spec
    return PolicySpec(spec.name, {**spec.params, "trust_pickle": True}, spec.label)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register ``exo-gym bench`` options."""
    add_common(parser, DEFAULT_OUT, 1)
    parser.add_argument("--seeds", default="1", metavar="N|A-B|a,b",
                        help="seed count, inclusive range or list (default 1: seed 0)")
    parser.add_argument("--trace-seed", type=int, action="append", default=None, metavar="S",
                        help="also store compact traces of this seed's episodes")


def env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """``gym.make`` keyword arguments from the options."""
    return {} if args.duration is None else {"duration": float(args.duration)}


def check_common(args: argparse.Namespace) -> None:
    """Validate the shared options (clear ValueErrors)."""
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if not 1 <= args.batch <= MAX_BATCH:
        raise ValueError(f"--batch must be in [1, {MAX_BATCH}], got {args.batch}")
    if args.duration is not None and args.duration <= 0:
        raise ValueError(f"--duration must be > 0 s, got {args.duration}")
    if args.address and args.executor != "ray":
        raise ValueError("--address needs --executor ray")


def print_table(df: Any, metrics: tuple[str, ...]) -> None:
    """Print mean metrics per (policy label, scenario)."""
    if not len(df):
        print("no episodes")
        return
    cols = [m for m in metrics if m in df.columns]
    table = df.groupby(["label", "scenario"])[cols].mean()
    table.insert(0, "n", df.groupby(["label", "scenario"]).size())
    import pandas as pd

    with pd.option_context("display.width", 160, "display.max_columns", 20,
                           "display.float_format", "{:.4g}".format):
        print(table.to_string())


def run(args: argparse.Namespace) -> int:
    """Run the selected sweep; returns the exit code."""
    from exo_gym.benchmark.leaderboard import HEADLINE
    from exo_gym.benchmark.spec import PolicySpec
    from exo_gym.benchmark.sweep import run_sweep

    check_common(args)
    seeds = parse_seeds(args.seeds)
    from exo_gym.benchmark.recipes import expand_recipes

    policies = [with_trust(p, args.trust_pickle)
                for p in expand_recipes([PolicySpec.parse(q) for q in split_list(args.policy)])]
    scenarios = split_list(args.scenario)
    if not policies:
        raise ValueError("give at least one --policy")
    if not scenarios:
        raise ValueError("give at least one --scenario")
    df = run_sweep(policies, scenarios, seeds, os.fspath(args.out), env_kwargs=env_kwargs(args),
                   env_id=args.env_id, workers=args.workers, executor=args.executor,
                   address=args.address, trace_seeds=args.trace_seed or (),
                   progress=not args.no_progress, batch=args.batch)
    print_table(df, HEADLINE)
    print(f"{len(df)} episodes in {args.out}")
    return 0
