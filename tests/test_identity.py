"""What identifies a result: content, not names (exo_gym.benchmark.identity)."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest
import yaml

from exo_gym.benchmark.identity import agent_digest
from exo_gym.benchmark.spec import PolicySpec
from exo_gym.benchmark.sweep import plan, run_sweep
from exo_gym.controllers.params import params_dir, read_param_file

SHORT = {"duration": 0.1}


def _ctc_file(path: Path, kp: float, env: dict | None = None) -> Path:
    values, prov = read_param_file(params_dir() / "ctc.yaml")
    values = {**values, "omega_n": kp}
    prov = {k: v for k, v in prov.items() if k != "env"}
    if env is not None:
        prov["env"] = env
    path.write_text(yaml.safe_dump({"params": values, **prov}), encoding="utf-8")
    return path


def test_an_edited_parameter_file_is_a_new_result(tmp_path: Path) -> None:
    path = _ctc_file(tmp_path / "ctc.yaml", 30.0)
    spec = PolicySpec("ctc", {"params_path": str(path)})
    first = run_sweep([spec], ["paper"], [0], tmp_path / "store", env_kwargs=SHORT)
    _ctc_file(path, 3.0)
    second = run_sweep([spec], ["paper"], [0], tmp_path / "store", env_kwargs=SHORT)
    assert first["key_id"][0] != second["key_id"][0]
    assert first["rmse_deg"][0] != second["rmse_deg"][0]


def test_the_same_values_from_another_path_are_the_same_policy(tmp_path: Path) -> None:
    a = _ctc_file(tmp_path / "a.yaml", 30.0)
    b = _ctc_file(tmp_path / "b.yaml", 30.0)
    ka = plan([PolicySpec("ctc", {"params_path": str(a)}, "x")], ["nominal"], [0], SHORT)
    kb = plan([PolicySpec("ctc", {"params_path": str(b)}, "x")], ["nominal"], [0], SHORT)
    assert ka[0].key.param_hash == kb[0].key.param_hash


FACTORY = """
import numpy as np

class PD:
    name = "my_pd"

    def __init__(self, env, kp):
        base = env.unwrapped
        self.s = base.observation_structure
        self.kp = kp

    def reset(self, seed=None):
        pass

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        e = obs[self.s["q_ref"]] - obs[self.s["q"]]
        return self.kp * e - 0.1 * self.kp * obs[self.s["dq"]], None

    def diagnostics(self):
        return {{}}


def make(env, kp={kp}):
    return PD(env, kp)
"""


def test_an_edited_factory_file_is_a_new_result(tmp_path: Path) -> None:
    file = tmp_path / "my_pd.py"
    file.write_text(FACTORY.format(kp=200.0), encoding="utf-8")
    spec = PolicySpec(f"{file}:make")
    first = run_sweep([spec], ["nominal"], [0], tmp_path / "store", env_kwargs=SHORT)
    file.write_text(FACTORY.format(kp=20.0), encoding="utf-8")
    second = run_sweep([spec], ["nominal"], [0], tmp_path / "store", env_kwargs=SHORT)
    assert first["label"][0] == "my_pd"  # the policy's own name
    assert first["key_id"][0] != second["key_id"][0]
    assert first["rmse_deg"][0] != second["rmse_deg"][0]


def test_every_file_of_an_agent_directory_counts(tmp_path: Path) -> None:
    agent = tmp_path / "agent"
    agent.mkdir()
    (agent / "policy.pt").write_bytes(b"weights")
    (agent / "obs_norm.json").write_text(json.dumps({"mean": [0.0]}))
    (agent / "config.yml").write_text("algo: ppo\n")
    before = agent_digest(agent)
    assert agent_digest(agent / "policy.pt") == before
    (agent / "obs_norm.json").write_text(json.dumps({"mean": [1.0]}))
    after_norm = agent_digest(agent)
    (agent / "config.yml").write_text("algo: sac\n")
    assert len({before, after_norm, agent_digest(agent)}) == 3


def test_a_parameter_file_may_not_change_the_conditions(tmp_path: Path) -> None:
    path = _ctc_file(tmp_path / "ctc.yaml", 300.0, env={"torque_limits": 1000,
                                                        "terminate_on_fall": False})
    with pytest.raises(ValueError, match=r"terminate_on_fall', 'torque_limits'.*waist_profile"):
        plan([PolicySpec("ctc", {"params_path": str(path)})], ["nominal"], [0], SHORT)


def test_the_record_and_the_key_carry_the_effective_env(tmp_path: Path) -> None:
    waist = [0.05, -0.01, 0.0, 0.0, 0.0]
    _, prov = read_param_file(params_dir() / "ctc.yaml")
    shipped = prov["env"]["waist_profile"]
    waist = [float(v) + 0.01 for v in shipped]
    path = _ctc_file(tmp_path / "ctc.yaml", 300.0, env={"waist_profile": waist})
    specs = [PolicySpec("ctc", {"params_path": str(path)}, "mine"), PolicySpec("ctc")]
    df = run_sweep(specs, ["nominal"], [0], tmp_path / "store", env_kwargs=SHORT)
    rows = df.set_index("label")
    assert rows.loc["mine", "env_kwargs"]["waist_profile"] == pytest.approx(waist)
    assert rows.loc["ctc", "env_kwargs"]["waist_profile"] == pytest.approx(shipped)
    assert rows.loc["mine", "env_kwargs"]["duration"] == SHORT["duration"]
    assert rows.loc["mine", "env_hash"] != rows.loc["ctc", "env_hash"]


def test_two_cards_with_one_name_are_an_error(tmp_path: Path) -> None:
    card = textwrap.dedent("""
        name: twin
        duration: 1.0
        noise: {{torque: {std}}}
    """)
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text(card.format(std=0.01))
    b.write_text(card.format(std=0.02))
    with pytest.raises(ValueError, match=r"a\.yaml.*b\.yaml.*'twin'"):
        plan([PolicySpec("ctc")], [str(a), str(b)], [0], SHORT)


def test_two_policies_with_one_label_are_an_error(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="share the label 'same'"):
        plan([PolicySpec("ctc", {}, "same"), PolicySpec("smc", {}, "same")], ["nominal"], [0])
