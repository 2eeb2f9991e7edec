"""Gymnasium's conventions: ``unwrapped.model`` / ``.data`` and ``spec.max_episode_steps``.

* ``env.unwrapped.model`` and ``env.unwrapped.data`` are the plant's ``MjModel`` and
  ``MjData`` (those MuJoCo steps), as in Gymnasium's MuJoCo envs;
* ``gym.make(...).spec.max_episode_steps`` is the episode length the env truncates at,
  following the chosen ``duration`` and ``control_hz`` (or the scenario's duration).
"""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import exo_gym  # noqa: F401 (registers the envs)
from exo_gym.faults import Scenario


@pytest.mark.parametrize("env_id", ["ExoFault-v0", "ExoFaultContact-v0"])
def test_unwrapped_model_and_data_are_the_plants(env_id: str) -> None:
    env = gym.make(env_id, duration=0.2, physics_hz=4000.0)
    u = env.unwrapped
    env.reset(seed=0)
    assert isinstance(u.model, mujoco.MjModel) and isinstance(u.data, mujoco.MjData)
    assert u.model.opt.timestep == 1.0 / 4000.0
    qadr = u.physics.chain.qadr  # type: ignore[attr-defined]
    for k in range(1, 4):
        *_, info = env.step(np.zeros(7))
        # The data MuJoCo stepped: its clock and its joint state are the step's.
        assert u.data.time == pytest.approx(k * 1e-3, abs=1e-12)
        np.testing.assert_array_equal(u.data.qpos[qadr], info["q_true"])
    env.close()


def test_pinned_model_follows_the_stance() -> None:
    env = gym.make("ExoFault-v0", duration=1.0, interaction=False, terminate_on_fall=False)
    u = env.unwrapped
    env.reset(seed=0)
    # The walk starts at the right heel strike, both feet down, the left one pinned.
    assert u.model is u.physics.chains["left"].model  # type: ignore[attr-defined]
    from exo_gym import controllers

    policy = controllers.make("ctc", u)
    obs, _ = env.reset(seed=0)
    for _ in range(1000):
        obs, *_, info = env.step(policy.predict(obs)[0])
        if info["stance_switched"]:
            break
    assert info["stance_switched"] and info["stance"] == "right"
    assert u.model is u.physics.chains["right"].model  # type: ignore[attr-defined]
    assert u.data is u.physics.datas["right"]  # type: ignore[attr-defined]
    env.close()


@pytest.mark.parametrize(("kwargs", "steps"), [
    ({}, 10_000),                                     # the nominal card's 10 s at 1 kHz
    ({"duration": 0.5}, 500),
    ({"duration": 0.5, "control_hz": 500.0, "interaction": False}, 250),
    ({"scenario": Scenario.from_dict({"name": "short", "duration": 0.3})}, 300),
])
def test_max_episode_steps_follows_the_duration(kwargs: dict, steps: int) -> None:
    env = gym.make("ExoFault-v0", terminate_on_fall=False, **kwargs)
    assert env.spec is not None and env.spec.max_episode_steps == steps
    if steps <= 500:  # the env truncates exactly there
        env.reset(seed=0)
        for k in range(1, steps + 1):
            *_, term, trunc, _ = env.step(np.zeros(7))
            assert not term and trunc == (k == steps)
    env.close()


def test_max_episode_steps_of_the_contact_env_and_a_given_time_limit() -> None:
    assert gym.make("ExoFaultContact-v0", duration=2.0).spec.max_episode_steps == 2000  # type: ignore[union-attr]
    env = gym.make("ExoFault-v0", max_episode_steps=100)
    assert env.spec.max_episode_steps == 100  # type: ignore[union-attr]
    # The spec recreates an env with the same episode length.
    again = gym.make(gym.make("ExoFault-v0", duration=0.4).spec)  # type: ignore[arg-type]
    assert again.spec.max_episode_steps == 400  # type: ignore[union-attr]
