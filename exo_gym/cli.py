"""The ``exo-gym`` command line: one entry point, one sub-command per job.

Each sub-command lives in its own module, which provides ``add_arguments(parser)`` and
``run(args) -> int``; this file only dispatches, and imports a module only when its
sub-command runs (``exo-gym --help`` stays fast).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

COMMANDS: dict[str, tuple[str, str]] = {
    "bench": ("exo_gym.benchmark.commands_bench", "run any policies x scenarios x seeds"),
    "leaderboard": ("exo_gym.benchmark.commands_leaderboard", "run a suite, write the leaderboard"),
    "tune": ("exo_gym.tuning.command", "tune a policy's parameters (harmony search, TPE, CMA-ES)"),
    "calibrate": ("exo_gym.controllers.fdi", "calibrate the AFTC's fault-detection thresholds"),
    "perf": ("exo_gym.perf", "measure speed against raw MuJoCo stepping"),
    "render": ("exo_gym.render", "write a video of one episode"),
}


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every sub-command registered."""
    parser = argparse.ArgumentParser(prog="exo-gym", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module)
        try:
            importlib.import_module(module).add_arguments(p)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise
            p.set_defaults(_missing=True)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit code."""
    args = build_parser().parse_args(argv)
    if getattr(args, "_missing", False):
        print(f"exo-gym {args.command}: not available in this build", file=sys.stderr)
        return 2
    return int(importlib.import_module(args._module).run(args) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
