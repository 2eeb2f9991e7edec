"""Tests of the rl_zoo3 hyperparameter files (baselines/hyperparams/rl_zoo3/).

What the issue asks: ``python -m rl_zoo3.train --algo ppo --env ExoFault-v0
--gym-packages exo_gym --conf-file <a committed file>`` trains. The fast test reads each
file the way rl_zoo3 does (its wrapper chain, its ``policy_kwargs`` string) and checks
that the env it builds is the project's agent task: unit actions mapped to the torque
limits (or a bounded residual around the PFTC), each held for 10 env steps. The smoke
test runs the command itself with a tiny budget.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import exo_gym  # noqa: F401  (registers ExoFault-v0)

pytest.importorskip("rl_zoo3")

ROOT = Path(__file__).resolve().parents[1]
ZOO = ROOT / "baselines" / "hyperparams" / "rl_zoo3"
FILES = sorted(ZOO.glob("*.yml"))


def test_zoo_files_build_the_agent_task() -> None:
    import torch.nn as nn
    from rl_zoo3.utils import get_wrapper_class

    from exo_gym.rl.wrappers import ActionHold, NormalizedTorque, ResidualController, unit_box

    assert {f.name for f in FILES} >= {"ppo.yml", "ppo_residual.yml"}
    for path in FILES:
        entry = yaml.safe_load(path.read_text())["ExoFault-v0"]
        # rl_zoo3 evaluates policy_kwargs with torch.nn in scope.
        pk = eval(entry["policy_kwargs"], {"nn": nn, "dict": dict})
        assert pk["activation_fn"] is nn.Tanh
        wrap = get_wrapper_class(entry)
        assert wrap is not None
        env = wrap(gym.make("ExoFault-v0", duration=0.05))
        assert isinstance(env, ActionHold) and env.k == 10
        inner = env.env
        residual = isinstance(inner, ResidualController)
        assert residual == ("residual" in path.stem)
        assert residual or isinstance(inner, NormalizedTorque)
        assert env.action_space == unit_box()
        env.reset(seed=0)
        _, _, _, _, info = env.step(np.ones(7, dtype=np.float32))
        assert info["hold_steps"] == 10
        lim = env.unwrapped.torque_limits
        tau = info["torque_command"]
        if residual:
            assert np.all(np.abs(tau - inner.controller.last_action) <= 0.1 * lim + 1e-9)
        else:
            np.testing.assert_array_equal(tau, lim)
        env.close()


@pytest.mark.parametrize("name", ["ppo.yml",
                                  pytest.param("ppo_residual.yml", marks=pytest.mark.slow)])
def test_rl_zoo3_trains_from_a_committed_file(tmp_path: Path, name: str) -> None:
    """The issue's command, with a budget of 256 agent steps (one short rollout)."""
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "ExoFault-v0",
           "--gym-packages", "exo_gym", "--conf-file", str(ZOO / name), "-n", "256",
           "-f", str(tmp_path / "logs"), "--seed", "0", "--eval-freq", "-1",
           "--env-kwargs", "duration:0.5",
           "--hyperparams", "n_steps:128", "batch_size:64", "n_epochs:1"]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path,
                         env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    run = tmp_path / "logs" / "ppo" / "ExoFault-v0_1"
    assert (run / "ExoFault-v0.zip").is_file()
    assert (run / "ExoFault-v0" / "config.yml").is_file()
    # The model the zoo trained acts on the env's observations with unit actions.
    from stable_baselines3 import PPO

    model = PPO.load(run / "ExoFault-v0.zip", device="cpu")  # the test's own output
    assert model.observation_space.shape == (39,)
    assert model.action_space.shape == (7,) and float(model.action_space.high[0]) == 1.0
    assert model.num_timesteps >= 256
