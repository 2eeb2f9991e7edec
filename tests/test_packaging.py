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
