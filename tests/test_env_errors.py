"""Bad input to ``gym.make`` and ``env.step``: one-line errors naming what is wrong.

* every ``gym.make`` error names its argument and what is allowed (one line, a
  ``ValueError``, not gymnasium's re-wrapped ``TypeError``);
* numpy scalars are accepted wherever a number (or bool) is;
* an action has exactly shape (7,) (the vector env: (n, 7)) and a real numeric dtype;
* a huge action is clipped before any arithmetic: no overflow warning leaks.
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import exo_gym  # noqa: F401 (registers the envs)
from exo_gym.joints import JOINT_NAMES

SHORT = {"duration": 0.05}


@pytest.mark.parametrize(("kwargs", "name", "allowed"), [
    ({"subject": {"mass_kg": "heavy"}}, "subject.mass_kg", "[30, 150]"),
    ({"subject": {"height_m": None}}, "subject.height_m", "[1.2, 2.1]"),
    ({"subject": ("a", 1.7)}, "subject.mass_kg", "[30, 150]"),
    ({"subject": "heavy"}, "subject", "mapping {mass_kg, height_m}"),
    ({"torque_limits": "heavy"}, "torque_limits", "7 numbers"),
    ({"torque_limits": [100.0] * 6}, "torque_limits", "7 numbers"),
    ({"torque_limits": [100.0] * 6 + ["x"]}, "torque_limits[6] (ankle_l)", "(0, 1000]"),
    ({"torque_limits": {"a": 1}}, "torque_limits", "7 numbers"),
    ({"waist_profile": 100}, "waist_profile", "sequence of numbers"),
    ({"waist_profile": [0.0, "x", 0.0]}, "waist_profile", "sequence of numbers"),
    ({"waist_profile": [0.0, 0.1]}, "waist_profile", "odd length"),
    ({"stride_time": [1.0]}, "stride_time", "[1, 1.6]"),
    ({"duration": "10"}, "duration", "(0, 600]"),
    ({"control_hz": True}, "control_hz", "[50, 5000]"),
    ({"friction": "yes"}, "friction", "bool"),
    ({"render_width": 100.5}, "render_width", "integer in [16, 4096]"),
    ({"ground": 5}, "ground", "pinned"),
    ({"bogus": 1}, "bogus", "allowed"),
])
def test_gym_make_errors_name_the_argument_and_the_allowed_values(
        kwargs: dict, name: str, allowed: str) -> None:
    with pytest.raises(ValueError) as exc:
        gym.make("ExoFault-v0", **kwargs)
    msg = str(exc.value)
    assert name in msg and allowed in msg, msg
    assert "\n" not in msg and "environment creator" not in msg, msg


def test_numpy_scalars_are_accepted_wherever_a_number_is() -> None:
    env = gym.make("ExoFault-v0", stride_time=np.float32(1.25), control_hz=np.int64(1000),
                   physics_hz=np.float64(2000), duration=np.float32(0.5),
                   cuff_stiffness_n_m=np.int32(4000), w_zmp=np.float16(0.5),
                   render_width=np.int64(64), friction=np.bool_(False),
                   subject={"mass_kg": np.float32(70.0), "height_m": np.float64(1.7)},
                   torque_limits=np.full(7, 120.0, dtype=np.float32))
    cfg = env.unwrapped.config  # type: ignore[attr-defined]
    assert cfg.stride_time == float(np.float32(1.25)) and cfg.control_hz == 1000.0
    assert cfg.render_width == 64 and cfg.friction is False
    assert cfg.subject.mass_kg == 70.0
    np.testing.assert_array_equal(env.unwrapped.torque_limits, 120.0)  # type: ignore[attr-defined]
    env.close()


def test_one_torque_limit_is_broadcast_to_every_joint() -> None:
    env = gym.make("ExoFault-v0", torque_limits=100, **SHORT)
    np.testing.assert_array_equal(env.unwrapped.torque_limits, np.full(7, 100.0))  # type: ignore[attr-defined]
    np.testing.assert_array_equal(env.action_space.high, np.full(7, 100.0))
    env.close()


@pytest.mark.parametrize("action", [
    np.zeros((1, 7)), np.zeros((7, 1)), np.zeros(6), np.zeros(8), 0.0,
])
def test_action_of_another_shape_is_refused(action: np.ndarray) -> None:
    env = gym.make("ExoFault-v0", **SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(7,\)"):
        env.step(action)


@pytest.mark.parametrize(("action", "dtype"), [
    (np.zeros(7, dtype=bool), "bool"), (np.zeros(7, dtype=object), "object"),
    (np.zeros(7, dtype=complex), "complex"), (np.array(["0"] * 7), "<U1"),
    ([True] * 7, "bool"), (["1.0"] * 7, "<U3"),
])
def test_action_of_a_non_real_dtype_is_refused(action: object, dtype: str) -> None:
    env = gym.make("ExoFault-v0", **SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=rf"real numbers .*got dtype {dtype}"):
        env.step(action)
    # Real numbers of any int or float dtype are the same torques as float64.
    obs = [gym.make("ExoFault-v0", **SHORT) for _ in range(3)]
    outs = []
    for e, a in zip(obs, (np.full(7, 3, dtype=np.int64), [3] * 7, np.full(7, 3.0)),
                    strict=True):
        e.reset(seed=0)
        outs.append(e.step(a)[0])
    np.testing.assert_array_equal(outs[0], outs[2])
    np.testing.assert_array_equal(outs[1], outs[2])


def test_huge_action_is_clipped_without_an_overflow_warning() -> None:
    env = gym.make("ExoFault-v0", **SHORT)
    env.reset(seed=0)
    a = np.array([1e300, -1e300, 1e308, -1e308, 1e300, 0.0, np.finfo(float).max])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        obs, r, *_, info = env.step(a)
    lim = env.unwrapped.torque_limits  # type: ignore[attr-defined]
    np.testing.assert_array_equal(info["torque_command"], np.clip(a, -lim, lim))
    assert info["saturated"].tolist() == [True] * 5 + [False, True]
    assert np.isfinite(obs).all() and np.isfinite(r)
    a[3] = np.inf
    with pytest.raises(ValueError, match=JOINT_NAMES[3]):
        env.step(a)


def test_vector_env_checks_actions_as_the_single_env() -> None:
    n = 3
    vec = gym.make_vec("ExoFault-v0", num_envs=n, **SHORT)
    vec.reset(seed=0)
    for bad in (np.zeros(n * 7), np.zeros((n, 7, 1)), np.zeros((1, n, 7)), np.zeros((n, 6))):
        with pytest.raises(ValueError, match=rf"shape \({n}, 7\)"):
            vec.step(bad)
    for bad in (np.zeros((n, 7), dtype=bool), np.zeros((n, 7), dtype=complex),
                np.zeros((n, 7), dtype=object)):
        with pytest.raises(ValueError, match="real numbers"):
            vec.step(bad)
    singles = [gym.make("ExoFault-v0", **SHORT) for _ in range(n)]
    for i, e in enumerate(singles):
        e.reset(seed=i)
    a = np.zeros((n, 7))
    a[:, 1] = 1e300
    a[1, 4] = -1e308
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        obs_v, r_v, *_, info_v = vec.step(a)
        for i, e in enumerate(singles):
            obs_i, r_i, *_, info_i = e.step(a[i])
            np.testing.assert_array_equal(obs_v[i], obs_i)
            assert r_v[i] == r_i
            np.testing.assert_array_equal(info_v["saturated"][i], info_i["saturated"])
    a[2, 0] = -np.inf
    with pytest.raises(ValueError, match=r"env 2 .*waist"):
        vec.step(a)
    vec.close()
