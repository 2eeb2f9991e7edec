"""Tests of exo_gym.rl.make_sb3_vec_env: SB3's VecEnv over the batched vector env.

What the design predicts: the batched env gives the single env's bits copy by copy, and
the adapter applies the single wrappers' arithmetic (torque map, residual controller,
hold) row by row and resets a finished copy from the random state its single env would
reset from. So for the same seeds its observations, rewards, dones and SB3 infos
(``terminal_observation``, ``TimeLimit.truncated``) equal a ``DummyVecEnv`` of single
envs bit for bit, through episode ends by falls and by time, inside a hold or at its end.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import exo_gym  # noqa: F401  (registers ExoFault-v0)

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from exo_gym.rl import make_sb3_vec_env
from exo_gym.rl.wrappers import make_agent_env, unit_box


def _dummy(n: int, seed: int, normalize: bool, agent_hz: float | None,
           residual: float | None, **kw: Any) -> DummyVecEnv:
    def one() -> gym.Env:
        env = gym.make("ExoFault-v0", **kw)
        if not normalize and residual is None:
            return env
        return make_agent_env(env, agent_hz, residual)

    v = DummyVecEnv([one for _ in range(n)])
    v.seed(seed)
    return v


def _compare(n_steps: int, scale: float, normalize: bool = True, agent_hz: float | None = None,
             residual: float | None = None, **kw: Any) -> dict[str, int]:
    n, seed = 3, 11
    fast = make_sb3_vec_env("ExoFault-v0", n, seed=seed, normalize_actions=normalize,
                            agent_hz=agent_hz, residual=residual, **kw)
    ref = _dummy(n, seed, normalize, agent_hz, residual, **kw)
    assert isinstance(fast, VecEnv)
    assert fast.observation_space == ref.observation_space
    assert fast.action_space == ref.action_space
    a, b = fast.reset(), ref.reset()
    assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
    rng = np.random.default_rng(0)
    count = {"fell": 0, "time": 0, "inside_hold": 0}
    k = getattr(fast, "k", 1)
    for t in range(n_steps):
        act = (scale * rng.uniform(-1.0, 1.0, (n, 7))).astype(ref.action_space.dtype)
        oa, ra, da, ia = fast.step(act)
        ob, rb, db, ib = ref.step(act)
        assert oa.tobytes() == ob.tobytes(), f"observations differ at step {t}"
        assert ra.dtype == rb.dtype and ra.tobytes() == rb.tobytes(), f"rewards at step {t}"
        assert np.array_equal(da, db), f"dones at step {t}"
        for x, y in zip(ia, ib, strict=True):
            assert x["TimeLimit.truncated"] == y["TimeLimit.truncated"]
            assert ("terminal_observation" in x) == ("terminal_observation" in y)
            if "terminal_observation" in y:
                assert x["terminal_observation"].tobytes() == y["terminal_observation"].tobytes()
                count["time" if y["TimeLimit.truncated"] else "fell"] += 1
                count["inside_hold"] += int(y.get("hold_steps", k) < k)
            for key in ("time", "fell", "hold_steps"):
                if key in y:
                    assert x[key] == y[key], key
    fast.close()
    ref.close()
    return count


def test_raw_torques_match_dummy_vec_env_through_autoresets() -> None:
    count = _compare(160, 40.0, normalize=False, duration=0.05, scenario="paper")
    assert count["time"] >= 9  # every copy's episodes end by time, 50 steps each


def test_unit_actions_with_hold_match_through_falls_inside_a_hold() -> None:
    # Full random torques make the wearer fall; 0.205 s is not a whole number of holds.
    count = _compare(70, 1.0, agent_hz=100, duration=0.205, scenario="paper")
    assert count["fell"] >= 1 and count["inside_hold"] >= 1 and count["time"] >= 1


def test_residual_controller_with_hold_matches_dummy_vec_env() -> None:
    count = _compare(50, 1.0, agent_hz=100, residual=0.1, duration=0.105, scenario="hip_bias")
    assert count["time"] >= 3


def test_action_spaces_and_errors() -> None:
    env = make_sb3_vec_env("ExoFault-v0", 2, seed=0, duration=0.05,
                           info_keys=("time", "torque_command"))
    assert env.action_space == unit_box()  # symmetric, float32: no SB3 checker warning
    lim = gym.make("ExoFault-v0").unwrapped.torque_limits
    obs = env.reset()
    assert obs.shape == (2, 39)
    _, _, _, infos = env.step(np.array([[1.0] * 7, [-0.5] * 7], dtype=np.float32))
    assert infos[0]["time"] == pytest.approx(0.001)
    np.testing.assert_array_equal(infos[0]["torque_command"], lim)  # a = 1: the limits
    np.testing.assert_array_equal(infos[1]["torque_command"], -0.5 * lim)
    raw = make_sb3_vec_env("ExoFault-v0", 2, seed=0, normalize_actions=False, duration=0.05)
    assert raw.action_space == gym.make("ExoFault-v0").action_space
    for bad, match in (({"n_envs": 0}, "n_envs"), ({"seed": -1}, "seed"),
                       ({"residual": 1.5}, "residual"), ({"agent_hz": -5.0}, "agent_hz"),
                       ({"agent_hz": 300.0}, "agent_hz")):
        with pytest.raises(ValueError, match=match):
            make_sb3_vec_env("ExoFault-v0", **{"n_envs": 2, **bad}, duration=0.05)


def test_suite_copies_and_seeds_stay_in_the_suite() -> None:
    tiny = {"name": "tiny", "scenarios": ["tune_noise_only", "tune_loe"],
            "seeds": [100000, 100001, 100002]}
    env = make_sb3_vec_env("ExoFault-v0", 4, seed=2, suite=tiny, duration=0.02,
                           info_keys=("time", "scenario"))
    names = [sc.name for sc in env.venv.unwrapped.scenarios]
    assert names == ["tune_noise_only", "tune_loe"] * 2  # copy i runs scenario i mod 2
    seen: list[Any] = []
    reset = env.venv.reset

    def spy(**kwargs: Any) -> Any:
        seen.extend(s for s in kwargs.get("seed") or [] if s is not None)
        return reset(**kwargs)

    env.venv.reset = spy
    env.reset()
    infos: list[Any] = []
    for _ in range(45):  # two episode ends per copy
        infos = env.step(np.zeros((4, 7), dtype=np.float32))[3]
    assert [i["scenario"] for i in infos] == names
    assert len(seen) == 12 and set(seen) <= set(tiny["seeds"]) and len(set(seen)) > 1
    with pytest.raises(ValueError, match="n_envs must be at least the 9 scenarios"):
        make_sb3_vec_env("ExoFault-v0", 4, suite="tune", duration=0.02)
    with pytest.raises(ValueError, match="leaderboard"):
        make_sb3_vec_env("ExoFault-v0", 2, suite={"name": "bad", "scenarios": ["nominal"],
                                                  "seeds": [100000]})


def test_ppo_speed_measurement_times_both_sides() -> None:
    from exo_gym.perf import measure_ppo_vec_speed, ppo_vec_row

    r = measure_ppo_vec_speed(n_envs=2, timesteps=256, agent_hz=100.0, duration=0.1)
    assert r["vec_steps_per_s"] > 0 and r["dummy_steps_per_s"] > 0
    assert r["ratio"] == r["vec_steps_per_s"] / r["dummy_steps_per_s"]
    assert "2 copies" in ppo_vec_row(r) and "make_vec_env" in ppo_vec_row(r)
    with pytest.raises(ValueError, match="timesteps"):
        measure_ppo_vec_speed(n_envs=2, timesteps=100)
