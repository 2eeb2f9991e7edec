"""A wheel built from the repository works on its own: no file read from the source tree."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROBE = """
import importlib.resources as r, os, sys
import gymnasium as gym
import exo_gym
from exo_gym.faults import list_scenarios, load_scenario
site = sys.argv[1]
assert exo_gym.__file__.startswith(site), exo_gym.__file__
assert str(r.files("exo_gym.envs")).startswith(site)
assert str(r.files("exo_gym.data")).startswith(site)
names = list_scenarios()
assert {"nominal", "paper", "knee_loe50"} <= set(names), names
load_scenario("paper")
env = gym.make("ExoFault-v0", scenario="knee_loe50", duration=0.05)
obs, info = env.reset(seed=0)
for _ in range(10):
    obs, *_ = env.step(env.action_space.sample() * 0.0)
from exo_gym.controllers import shipped_param_path
for name in ("ctc", "smc", "pftc", "aftc"):
    pinned, contact = shipped_param_path(name), shipped_param_path(name, "contact")
    assert str(pinned).startswith(site) and pinned.name == name + ".yaml", pinned
    assert str(contact).startswith(site) and contact.parent.name == "contact", contact
from exo_gym.cohorts import draw_subjects, list_cohorts
from exo_gym.cohorts.card import cohorts_dir
assert str(cohorts_dir()).startswith(site), cohorts_dir()
assert {"adults", "small", "large"} <= set(list_cohorts()), list_cohorts()
assert len(draw_subjects("adults")) == 40
print("ok", len(names))
"""


def test_wheel_installs_and_runs_outside_the_source_tree(tmp_path: Path) -> None:
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(wheels), str(ROOT)], check=True, cwd=tmp_path)
    (wheel,) = wheels.glob("exo_gym-*.whl")
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
                    str(site), str(wheel)], check=True)
    env = dict(os.environ, PYTHONPATH=str(site))
    out = subprocess.run([sys.executable, "-c", PROBE, str(site)], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("ok")


def test_perf_times_the_same_quick_leaderboard_as_make_run() -> None:
    """`exo-gym perf` times `make run`'s command: same suite, seeds, duration, policies."""
    import re
    from pathlib import Path

    from exo_gym.perf import quick_leaderboard_command

    root = Path(__file__).resolve().parents[1]
    make = (root / "Makefile").read_text()
    run_line = next(line for line in make.splitlines() if "leaderboard --suite paper --seeds 2"
                    in line)
    cmd = " ".join(quick_leaderboard_command("out", root))
    for opt in re.findall(r"--(?:suite|seeds|duration) \S+", run_line):
        assert opt in cmd
    from exo_gym.benchmark.commands_leaderboard import DEFAULT_POLICIES

    policies_def = make[make.index("POLICIES :="):make.index("\n\n", make.index("POLICIES :="))]
    assert re.findall(r"--policy (\w+)\s", policies_def) == list(DEFAULT_POLICIES)
    for name in DEFAULT_POLICIES:
        assert f"--policy {name} " in cmd + " "
    for agent in sorted(root.glob("baselines/agents/*/agent.json")):
        assert f"sb3:{agent.parent.as_posix()}" in cmd

