"""Per-joint torque limits: each of the 7 limits acts on its own joint.

The plant (MuJoCo's actuator ``ctrlrange``), the action space, ``info`` (delivered
torque, ``saturated``) and the vector env all apply limit ``i`` to joint ``i``; left
and right differ here on purpose.
"""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import exo_gym  # noqa: F401 (registers the envs)
from exo_gym.joints import JOINT_INDEX, JOINT_NAMES

# waist, hip_r, knee_r, ankle_r, hip_l, knee_l, ankle_l: every value different.
LIMITS = (120.0, 150.0, 130.0, 200.0, 100.0, 110.0, 180.0)
HIP_R, HIP_L = JOINT_INDEX["hip_r"], JOINT_INDEX["hip_l"]


def _models(env: gym.Env) -> list[mujoco.MjModel]:
    ph = env.unwrapped.physics  # type: ignore[attr-defined]
    return [c.model for c in ph.chains.values()] if hasattr(ph, "chains") else [ph.model]


def _command() -> np.ndarray:
    a = np.zeros(7)
    a[HIP_R] = 140.0   # inside hip_r's 150 N m
    a[HIP_L] = 140.0   # beyond hip_l's 100 N m
    return a


@pytest.mark.parametrize("env_id", ["ExoFault-v0", "ExoFaultContact-v0"])
def test_plant_actuators_have_each_joints_limit(env_id: str) -> None:
    env = gym.make(env_id, torque_limits=LIMITS, duration=0.05)
    for m in _models(env):
        for i, name in enumerate(JOINT_NAMES):
            a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
            assert tuple(m.actuator_ctrlrange[a]) == (-LIMITS[i], LIMITS[i]), name
    np.testing.assert_array_equal(env.action_space.high, LIMITS)
    np.testing.assert_array_equal(env.unwrapped.nominal.torque_limits, LIMITS)  # type: ignore[attr-defined]
    env.close()


@pytest.mark.parametrize("env_id", ["ExoFault-v0", "ExoFaultContact-v0"])
def test_delivered_torque_and_saturation_per_joint(env_id: str) -> None:
    env = gym.make(env_id, torque_limits=LIMITS, duration=0.05, friction=False,
                   interaction=False)
    env.reset(seed=0)
    _, _, _, _, info = env.step(_command())
    tau = info["torque_delivered"]
    assert tau[HIP_R] == 140.0 and not info["saturated"][HIP_R]
    assert tau[HIP_L] == 100.0 and info["saturated"][HIP_L]
    # What MuJoCo applied in the step is what info reports.
    d = env.unwrapped.physics.data  # type: ignore[attr-defined]
    m = env.unwrapped.physics.model  # type: ignore[attr-defined]
    for name in ("hip_r", "hip_l"):
        a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        assert d.actuator_force[a] == tau[JOINT_INDEX[name]], name
    env.close()


def test_vector_env_applies_each_joints_limit_as_single_envs() -> None:
    n = 3
    kw = {"torque_limits": LIMITS, "duration": 0.05}
    vec = gym.make_vec("ExoFault-v0", num_envs=n, **kw)
    singles = [gym.make("ExoFault-v0", **kw) for _ in range(n)]
    obs_v, _ = vec.reset(seed=4)
    for i, e in enumerate(singles):
        obs_i, _ = e.reset(seed=4 + i)
        np.testing.assert_array_equal(obs_v[i], obs_i)
    a = np.tile(_command(), (n, 1))
    a[1, HIP_R] = 160.0  # beyond hip_r's limit: clipped to 150
    for _ in range(5):
        obs_v, r_v, _, _, info_v = vec.step(a)
        for i, e in enumerate(singles):
            obs_i, r_i, _, _, info_i = e.step(a[i])
            np.testing.assert_array_equal(obs_v[i], obs_i)
            assert r_v[i] == r_i
            np.testing.assert_array_equal(info_v["torque_delivered"][i],
                                          info_i["torque_delivered"])
    tau = info_v["torque_delivered"]
    assert tau[0, HIP_R] == 140.0 and not info_v["saturated"][0, HIP_R]
    assert tau[1, HIP_R] == 150.0 and info_v["saturated"][1, HIP_R]
    assert (tau[:, HIP_L] == 100.0).all() and info_v["saturated"][:, HIP_L].all()
    np.testing.assert_array_equal(info_v["fault"]["torque_limit"], np.tile(LIMITS, (n, 1)))
    vec.close()
