"""Every command takes every policy: the tutorial's example controller, render, calibrate.

The example of ``docs/custom_controller.md`` (``docs/examples/my_pd.py``) must follow the
policy protocol, and its form over copies must give, row by row, the single policy's
bits (what the sweeps' batching relies on). ``exo-gym render`` takes factories with
parameters and trained agents, through the harness's ``make_policy``.
``exo-gym calibrate`` writes the parameter file only with ``--store`` and applies to the
AFTC's detector only.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import gymnasium as gym
import imageio.v2 as imageio
import numpy as np
import pytest

import exo_gym  # noqa: F401  (registers ExoFault-v0)
from exo_gym import controllers
from exo_gym.cli import main
from exo_gym.controllers.protocol import Policy, VectorPolicy, check_policy
from exo_gym.controllers.registry import load_file_module

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "examples" / "my_pd.py"


# ============================================================== the tutorial's example
def test_the_example_follows_the_protocol_and_its_rows_give_the_single_bits() -> None:
    entry = controllers.lookup(f"{EXAMPLE}:make_pd")
    module = load_file_module(EXAMPLE)
    assert entry.params is module.PDParams and entry.vector_factory is module.make_pd_vector
    scenarios, seeds, n = ["nominal", "hip_bias", "knee_loe50"], [0, 1, 2], 250
    venv = gym.make_vec("ExoFault-v0", num_envs=3, scenario=scenarios, duration=0.25)
    vpol = entry.vector_factory(venv, kp=800.0, kd=50.0)
    assert isinstance(vpol, VectorPolicy)
    obs, _ = venv.reset(seed=seeds)
    vpol.reset()
    rows = []
    for _ in range(n):
        action, _ = vpol.predict(obs, deterministic=True)
        assert action.shape == (3, 7) and vpol.diagnostics()["error"].shape == (3, 7)
        rows.append(action)
        obs, *_ = venv.step(action)
    venv.close()
    batched = np.array(rows)
    for i, (scenario, seed) in enumerate(zip(scenarios, seeds, strict=True)):
        env = gym.make("ExoFault-v0", scenario=scenario, duration=0.25)
        pol = entry.factory(env, kp=800.0, kd=50.0)
        check_policy(pol, "make_pd")
        assert isinstance(pol, Policy) and pol.name == "my_pd"
        o, _ = env.reset(seed=seed)
        pol.reset(seed=seed)
        for k in range(n):
            action, _ = pol.predict(o, deterministic=True)
            np.testing.assert_array_equal(action, batched[k, i])
            o, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                break
        env.close()
    with pytest.raises(ValueError, match="unknown PDParams parameter"):
        entry.factory(gym.make("ExoFault-v0", duration=0.01), kq=1.0)


# ============================================================== render
TINY = """
import numpy as np

CALLS = []


class Tiny:
    name = "tiny"

    def __init__(self, env, kp):
        self.s = env.unwrapped.observation_structure
        self.kp = kp

    def reset(self, seed=None):
        pass

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.kp * (obs[self.s["q_ref"]] - obs[self.s["q"]]), None

    def diagnostics(self):
        return {}


def make_tiny(env, kp=100.0):
    CALLS.append(kp)
    return Tiny(env, kp)
"""


def test_render_takes_a_file_factory_with_parameters(tmp_path: Path) -> None:
    path = tmp_path / "tiny.py"
    path.write_text(TINY, encoding="utf-8")
    out = tmp_path / "video" / "tiny.gif"
    # A policy without observe_info (optional in the protocol), with a parameter.
    assert main(["render", "--policy", f"{path}:make_tiny?kp=500", "--duration", "0.1",
                 "--fps", "50", "--width", "64", "--height", "48", "--out", str(out)]) == 0
    assert load_file_module(path).CALLS == [500]
    # The first frame, then one every round(1 / (fps dt)) = 20 steps of the 100.
    frames = imageio.mimread(out)
    assert len(frames) == 1 + 100 // 20 and frames[0].shape[:2] == (48, 64)


def test_render_takes_a_trained_agent(tmp_path: Path, tiny_agents: dict) -> None:
    out = tmp_path / "agent.gif"
    agent = tiny_agents["sac_pure"]
    assert main(["render", "--policy", f"sb3:{agent}", "--duration", "0.04", "--fps", "50",
                 "--width", "64", "--height", "48", "--out", str(out)]) == 0
    assert len(imageio.mimread(out)) == 1 + 40 // 20


# ============================================================== calibrate
def test_calibrate_stores_only_with_store_and_only_for_the_aftc(tmp_path: Path,
                                                                 capsys) -> None:
    shipped = controllers.shipped_param_path("aftc")
    assert shipped is not None
    target = tmp_path / "aftc.yaml"  # the file calibrated (and written with --store)
    shutil.copy(shipped, target)
    before = target.read_bytes()
    args = ["calibrate", "--seeds", "0", "--duration", "0.6", "--no-progress",
            "--params", str(target)]
    # The default run and --no-store (accepted: the default) print, without writing.
    for extra in ([], ["--no-store"]):
        assert main([*args, *extra]) == 0
        captured = capsys.readouterr()
        assert captured.out.strip().startswith("{'waist'") and "--store" in captured.err
        assert target.read_bytes() == before
    for policy, message in (("ctc", "no AFTC fault detector"),
                            ("aftc_oracle", "calibrate --policy aftc")):
        assert main([*args, "--policy", policy, "--store"]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1
    assert target.read_bytes() == before
    with pytest.raises(SystemExit):
        main([*args, "--store", "--no-store"])
    assert main([*args, "--store"]) == 0
    assert target.read_bytes() != before
