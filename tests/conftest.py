"""Test configuration: offscreen rendering through EGL, set before MuJoCo is imported."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")


import importlib.util
import json
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
TINY_SUITE = {"name": "tiny", "scenarios": ["tune_noise_only", "tune_loe"],
              "seeds": [100000, 100001]}
"""Training episodes of the tiny agents: tune-suite cards, seeds of no leaderboard."""


def train_module() -> Any:
    """``baselines/train.py`` as a module (the training command line)."""
    path = ROOT / "baselines" / "train.py"
    spec = importlib.util.spec_from_file_location("baselines_train", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="session")
def tiny_agents(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Two agents exported by the training command, on the current env: a pure SAC and
    a residual PPO over the PFTC, 256 agent steps each (what the agent tests load; the
    committed agents may have been trained on an earlier observation layout)."""
    pytest.importorskip("stable_baselines3")
    root = tmp_path_factory.mktemp("tiny_agents")
    suite = root / "tiny_suite.yaml"
    suite.write_text(json.dumps(TINY_SUITE))
    train = train_module()
    out = {}
    for name, algo, key in (("sac_pure", "sac", "ExoFault-v0"),
                            ("ppo_residual_pftc", "ppo", "ExoFault-v0-residual")):
        agent = root / name
        argv = ["--algo", algo, "--key", key, "--seed", "1", "--n-timesteps", "256",
                "--run-dir", str(root / f"{name}_run"), "--agent-dir", str(agent),
                "--set", "env_kwargs.duration=0.5", "--set", f"suite={suite}",
                "--no-progress"]
        argv += (["--set", "learning_starts=64", "--set", "buffer_size=1000"] if algo == "sac"
                 else ["--set", "n_steps=128", "--set", "batch_size=64", "--set", "n_epochs=2"])
        assert train.main(argv) == 0
        out[name] = agent
    return out
