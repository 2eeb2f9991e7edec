"""Bring your own policy: register(), entry points, file factories, forms over copies."""

from __future__ import annotations

import importlib.metadata
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from exo_gym import controllers
from exo_gym.benchmark.episode import batchable
from exo_gym.benchmark.spec import PolicySpec
from exo_gym.benchmark.sweep import jobs, plan, run_sweep
from exo_gym.controllers import registry

SHORT = {"duration": 0.15}


class PD:
    """A PD law on the joint error; its form over copies is the same law on (n, 7)."""

    name = "test_pd"

    def __init__(self, env: Any, kp: float = 150.0, kd: float = 15.0) -> None:
        self.s = env.unwrapped.observation_structure
        self.kp, self.kd = float(kp), float(kd)

    def reset(self, seed: int | None = None, mask: Any = None) -> None:
        pass

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        q, dq, q_ref = (obs[..., self.s[k]] for k in ("q", "dq", "q_ref"))
        return self.kp * (q_ref - q) - self.kd * dq, None

    def diagnostics(self) -> dict[str, Any]:
        return {}


def make_pd(env: Any, kp: float = 150.0, kd: float = 15.0) -> PD:
    return PD(env, kp, kd)


@pytest.fixture
def registered() -> Any:
    entry = controllers.register("test_pd", make_pd, make_pd,
                                 params={"kp": (10.0, 500.0, "log")})
    yield entry
    controllers.unregister("test_pd")


def numbers(df: pd.DataFrame) -> pd.DataFrame:
    cols = ["scenario", "seed", "rmse_deg", "effort_rms_nm", "n_steps"]
    return df[cols].sort_values(["scenario", "seed"]).reset_index(drop=True)


def test_a_registered_policy_runs_batched_with_the_bits_of_one_by_one(
        registered: Any, tmp_path: Path) -> None:
    spec = PolicySpec("test_pd", {"kp": 120.0})
    assert batchable(spec)
    tasks = plan([spec], ["nominal", "noise_only"], [0, 1], SHORT)
    assert len(jobs(tasks, batch=4)) == 1  # one vector env for the four episodes
    one = run_sweep([spec], ["nominal", "noise_only"], [0, 1], tmp_path / "a", batch=1,
                    env_kwargs=SHORT)
    together = run_sweep([spec], ["nominal", "noise_only"], [0, 1], tmp_path / "b", batch=4,
                         env_kwargs=SHORT)
    pd.testing.assert_frame_equal(numbers(one), numbers(together))
    assert set(one["label"]) == {"test_pd"}


def test_workers_know_the_driver_s_registrations(registered: Any, tmp_path: Path) -> None:
    spec = PolicySpec("test_pd")
    one = run_sweep([spec], ["nominal"], [0, 1], tmp_path / "a", batch=1, env_kwargs=SHORT)
    two = run_sweep([spec], ["nominal"], [0, 1], tmp_path / "b", batch=1, workers=2,
                    env_kwargs=SHORT)
    pd.testing.assert_frame_equal(numbers(one), numbers(two))


def test_register_refuses_bad_names_and_search_spaces() -> None:
    with pytest.raises(ValueError, match="name must be"):
        controllers.register("a:b", make_pd)
    with pytest.raises(ValueError, match="already registered"):
        controllers.register("aftc", make_pd)
    with pytest.raises(ValueError, match="kind"):
        controllers.register("bad_space", make_pd, params={"kp": (1.0, 2.0, "cubic")})
    assert "bad_space" not in controllers.registered()


def test_an_entry_point_names_a_policy(monkeypatch: pytest.MonkeyPatch) -> None:
    ep = importlib.metadata.EntryPoint("ep_pd", f"{__name__}:make_pd", registry.ENTRY_POINT_GROUP)

    def entry_points(group: str) -> list[importlib.metadata.EntryPoint]:
        return [ep] if group == registry.ENTRY_POINT_GROUP else []

    monkeypatch.setattr(registry.importlib.metadata, "entry_points", entry_points)
    entry = controllers.lookup("ep_pd")
    assert entry.factory is make_pd and not entry.builtin
    assert Path(__file__).resolve() in entry.source_files
    assert "ep_pd" in registry.known_names()


def test_unknown_names_suggest_a_close_match() -> None:
    with pytest.raises(ValueError, match="did you mean 'aftc'"):
        controllers.lookup("aftcc")


def test_a_file_factory_works_from_the_command_line_without_pythonpath(tmp_path: Path) -> None:
    src = Path(__file__).read_text(encoding="utf-8")
    body = src[src.index("class PD:"):src.index("@pytest.fixture")]
    (tmp_path / "ctrl").mkdir()
    (tmp_path / "ctrl" / "mine.py").write_text("from typing import Any\nimport numpy as np\n\n"
                                                + body, encoding="utf-8")
    exe = Path(sys.executable).with_name("exo-gym")
    out = subprocess.run([str(exe), "bench", "--policy", "ctrl/mine.py:make_pd", "--scenario",
                          "nominal", "--duration", "0.1", "--out", "store", "--no-progress"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300,
                         env={"PATH": "/usr/bin:/bin", "MUJOCO_GL": "egl"})
    assert out.returncode == 0, out.stderr
    assert "test_pd" in out.stdout  # labelled by the policy's own name


def test_workers_register_factories_of_a_file_loaded_by_its_path(tmp_path: Path) -> None:
    src = Path(__file__).read_text(encoding="utf-8")
    body = src[src.index("class PD:"):src.index("@pytest.fixture")]
    file = tmp_path / "mine.py"
    file.write_text("from typing import Any\nimport numpy as np\n\n" + body, encoding="utf-8")
    mine = registry.load_file_module(file)
    controllers.register("file_pd", mine.make_pd, mine.make_pd)
    try:
        spec = PolicySpec("file_pd")
        one = run_sweep([spec], ["nominal"], [0, 1], tmp_path / "a", batch=1, env_kwargs=SHORT)
        two = run_sweep([spec], ["nominal"], [0, 1], tmp_path / "b", batch=1, workers=2,
                        env_kwargs=SHORT)
    finally:
        controllers.unregister("file_pd")
    pd.testing.assert_frame_equal(numbers(one), numbers(two))


def test_the_built_in_policies_follow_the_protocol() -> None:
    import gymnasium as gym

    from exo_gym.controllers.protocol import Policy, VectorPolicy

    env = gym.make("ExoFault-v0")
    venv = gym.make_vec("ExoFault-v0", num_envs=2)
    for name in controllers.available():
        assert isinstance(controllers.make(name, env), Policy), name
        assert isinstance(controllers.make_vector(name, venv), VectorPolicy), name
    assert not isinstance(object(), Policy)


def test_the_leaderboard_names_a_user_policy_s_source(registered: Any) -> None:
    from exo_gym.benchmark.commands_leaderboard import policy_source

    assert policy_source("test_pd") == f"user policy test_pd, source digest " \
                                       f"{registered.source_digest()}"
