"""Tests of the pickle-free agent format (exo_gym.rl.agent_format) and of its loading.

What the design predicts: an agent directory loads without unpickling anything; its
network computes the same actions, bit for bit, as the SB3 model it was exported from
(same weights, same modules); an SB3 zip, which SB3 reads with cloudpickle, loads only
with an explicit ``trust_pickle=True`` and is otherwise refused with a message saying why,
before it is opened; weights that are not a plain tensor state dict are refused.
"""

from __future__ import annotations

import base64
import json
import os
import pickle
import shutil
import sys
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import yaml

import exo_gym  # noqa: F401  (registers ExoFault-v0)

pytest.importorskip("stable_baselines3")

from exo_gym.rl import load_policy, load_policy_vector
from exo_gym.rl.agent_format import AGENT_FILE, WEIGHTS_FILE, load_network, sha256
from exo_gym.rl.export import main as export_main
from exo_gym.rl.wrappers import NormalizedTorque

ROOT = Path(__file__).resolve().parents[1]
AGENTS = sorted(p.parent for p in (ROOT / "baselines" / "agents").glob("**/agent.json"))
REFUSAL = r"is an SB3 zip, which loads by unpickling and can run code; pass trust_pickle=True"


def _agent_dir(tmp: Path, algo: str) -> Path:
    """An untrained SB3 model (random weights) saved as an agent directory with a zip."""
    from stable_baselines3 import PPO, SAC

    env = NormalizedTorque(gym.make("ExoFault-v0", duration=0.05, disable_env_checker=True))
    if algo == "ppo":
        model: Any = PPO("MlpPolicy", env, seed=3, device="cpu", n_steps=64, batch_size=32,
                         policy_kwargs={"net_arch": {"pi": [16, 16], "vf": [16]},
                                        "log_std_init": -0.5})
    else:
        model = SAC("MlpPolicy", env, seed=3, device="cpu", buffer_size=100,
                    policy_kwargs={"net_arch": [16, 16]})
    d = tmp / f"{algo}_agent"
    d.mkdir()
    model.save(d / "model.zip")
    entry = {"n_timesteps": 10, "agent_hz": 100, "residual": None, "normalize": {},
             "env_kwargs": {"duration": 0.05}}
    (d / "config.yml").write_text(yaml.safe_dump({"ExoFault-v0": entry}))
    (d / "training.json").write_text(json.dumps({"algo": algo, "key": "ExoFault-v0",
                                                 "budget": {"agent_steps": 10}}))
    env.close()
    return d


def _observations(n: int) -> np.ndarray:
    """Env observations (a rollout at zero torque, then its perturbations)."""
    env = gym.make("ExoFault-v0", duration=0.2, scenario="paper")
    obs, _ = env.reset(seed=5)
    seq = [obs]
    while len(seq) < n // 2:
        obs, _, term, trunc, _ = env.step(np.zeros(7))
        seq.append(obs)
        if term or trunc:
            obs, _ = env.reset()
    rng = np.random.default_rng(1)
    base = np.array(seq)
    return np.concatenate([base, base + rng.standard_normal(base.shape)])[:n]


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_converted_agent_gives_the_zips_actions_bit_for_bit(tmp_path: Path, algo: str) -> None:
    from exo_gym.rl.types import algorithm_class

    d = _agent_dir(tmp_path, algo)
    zipped = tmp_path / "kept.zip"
    shutil.copyfile(d / "model.zip", zipped)
    assert export_main([str(d), "--remove-zip", "--observations", "64"]) == 0
    assert not (d / "model.zip").exists()
    assert {p.name for p in d.iterdir()} >= {AGENT_FILE, WEIGHTS_FILE}
    env = gym.make("ExoFault-v0", duration=0.05)
    free = load_policy(d, env)
    sb3 = algorithm_class(algo).load(str(zipped), device="cpu")
    n = 0
    for obs in _observations(300):
        a, _ = sb3.predict(obs, deterministic=True)
        b = free.agent_action(obs)
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
        n += 1
    assert n == 300
    # The directory's agent.json names the same agent, and the vector loader takes it too.
    assert load_policy(d / AGENT_FILE, env).name == d.name
    venv = gym.make_vec("ExoFault-v0", num_envs=2, duration=0.05)
    assert load_policy_vector(d, venv).num_envs == 2


def test_sb3_zip_is_refused_without_trust_pickle(tmp_path: Path) -> None:
    d = _agent_dir(tmp_path, "ppo")
    env = gym.make("ExoFault-v0", duration=0.05)
    venv = gym.make_vec("ExoFault-v0", num_envs=2, duration=0.05)
    for target in (d, d / "model.zip"):
        with pytest.raises(ValueError, match=REFUSAL) as err:
            load_policy(target, env)
        assert "python -m exo_gym.rl.export" in str(err.value) and "\n" not in str(err.value)
        with pytest.raises(ValueError, match=REFUSAL):
            load_policy_vector(target, venv)
    assert load_policy(d / "model.zip", env, trust_pickle=True).k == 10
    assert load_policy_vector(d, venv, trust_pickle=True).num_envs == 2
    with pytest.raises(ValueError, match="trust_pickle must be True or False"):
        load_policy(d, env, trust_pickle="yes")


def _crafted_zip(path: Path, marker: Path) -> None:
    """An SB3-looking zip whose unpickling would create ``marker``."""

    class _Payload:
        def __reduce__(self) -> Any:
            return (os.mkdir, (str(marker),))

    blob = base64.b64encode(pickle.dumps(_Payload())).decode()
    data = {"policy_class": {":type:": "<class 'type'>", ":serialized:": blob}}
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("data", json.dumps(data))
        zf.writestr("_stable_baselines3_version", "2.9.2")


def test_crafted_zip_runs_no_code_without_trust(tmp_path: Path) -> None:
    d = _agent_dir(tmp_path, "ppo")
    marker = tmp_path / "code_ran"
    _crafted_zip(d / "model.zip", marker)
    env = gym.make("ExoFault-v0", duration=0.05)
    with pytest.raises(ValueError, match=REFUSAL):
        load_policy(d, env)
    with pytest.raises(ValueError, match=REFUSAL):
        load_policy(d / "model.zip", env)
    assert not marker.exists()


def test_weights_that_are_not_a_state_dict_are_refused(tmp_path: Path) -> None:
    d = _agent_dir(tmp_path, "ppo")
    assert export_main([str(d), "--remove-zip", "--observations", "8"]) == 0
    env = gym.make("ExoFault-v0", duration=0.05)
    # Tampered weights: the recorded digest no longer matches.
    good = (d / WEIGHTS_FILE).read_bytes()
    (d / WEIGHTS_FILE).write_bytes(good[:-1] + bytes([good[-1] ^ 1]))
    with pytest.raises(ValueError, match="SHA-256"):
        load_policy(d, env)
    # A pickle with code in it, recorded as if genuine: torch's weights-only reader refuses it.
    marker = tmp_path / "code_ran"

    class _Payload:
        def __reduce__(self) -> Any:
            return (os.mkdir, (str(marker),))

    (d / WEIGHTS_FILE).write_bytes(pickle.dumps({"w": _Payload()}))
    meta = json.loads((d / AGENT_FILE).read_text())
    meta["weights_sha256"] = sha256(d / WEIGHTS_FILE)
    (d / AGENT_FILE).write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="weights_only"):
        load_policy(d, env)
    assert not marker.exists()
    # A class outside the allowed table.
    meta["policy_class"] = "os.system"
    (d / AGENT_FILE).write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="policy_class"):
        load_network(d)


def test_committed_agents_load_without_unpickling(monkeypatch: pytest.MonkeyPatch,
                                                 tiny_agents: dict) -> None:
    """Every committed agent, and what the training command exports, is pickle-free and
    loads with pickle and cloudpickle disabled."""
    import cloudpickle

    from exo_gym.benchmark.episode import execute
    from exo_gym.benchmark.spec import PolicySpec

    for d in AGENTS:
        names = {p.name for p in d.iterdir()}
        assert {AGENT_FILE, WEIGHTS_FILE, "config.yml", "training.json"} <= names, d
        assert not [n for n in names if n.endswith((".zip", ".pkl"))], d

    def guard(original: Any) -> Any:
        def _no(*args: Any, **kwargs: Any) -> Any:
            # numba reads its on-disk cache of compiled kernels with pickle: allowed.
            if sys._getframe(1).f_globals.get("__name__", "").startswith("numba."):
                return original(*args, **kwargs)
            raise AssertionError("an agent was unpickled")
        return _no

    for mod, attr in ((pickle, "load"), (pickle, "loads"), (cloudpickle, "load"),
                      (cloudpickle, "loads")):
        monkeypatch.setattr(mod, attr, guard(getattr(mod, attr)))
    env = gym.make("ExoFault-v0", duration=0.05)
    # The committed agents and the export of the training command (tiny agents trained
    # now, on the current env).
    agents = AGENTS + list(tiny_agents.values())
    for d in agents:
        policy = load_policy(d, env)
        assert policy.name == d.name and policy.k == 10
    # The harness's spec names the directory.
    result = execute(PolicySpec(f"sb3:{agents[0]}"), "nominal", 0,
                     {"duration": 0.05})
    assert result["meta"]["n_steps"] == 50


def test_makefile_finds_agents_by_their_pickle_free_files() -> None:
    make = (ROOT / "Makefile").read_text()
    policies = make[make.index("POLICIES :="):make.index("\n\n", make.index("POLICIES :="))]
    assert "model.zip" not in policies
    assert "baselines/agents/*/agent.json" in policies


def test_a_zip_alone_converts_with_its_own_algorithm(tmp_path: Path) -> None:
    d = _agent_dir(tmp_path, "sac")
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copyfile(d / "model.zip", alone / "sac_model.zip")
    assert export_main([str(alone / "sac_model.zip"), "--observations", "16"]) == 0
    meta = json.loads((alone / AGENT_FILE).read_text())
    assert meta["algo"] == "sac" and meta["policy_class"].endswith("SACPolicy")
    assert export_main([str(tmp_path / "missing.zip")]) == 2
