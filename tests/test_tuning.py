"""Tests of the tuning objective, the controller search-space adapter and ``exo-gym tune``.

The adapter must hand every sampler only valid parameter sets (p, q odd, 1 < p/q < 2,
lam > p/q, gains > 0 and inside the declared bounds, one value per group); the objective
must follow its documented formula term by term; a tiny study must run through the command
line, write a parameter file the controller factory loads, and resume without duplicates.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import optuna
import pandas as pd
import pytest
import yaml

from exo_gym import controllers
from exo_gym.controllers.params import read_param_file
from exo_gym.gait import WaistProfile
from exo_gym.joints import JOINT_NAMES, KIND
from exo_gym.tuning.objective import (
    GROUPINGS,
    ObjectiveWeights,
    default_trial_params,
    episode_objective,
    joint_groups,
    objective_value,
    suggest_candidate,
)

optuna.logging.set_verbosity(optuna.logging.WARNING)

POLICIES = ("ctc", "smc", "pftc", "aftc")


def _candidates(policy: str, grouping: str, n: int, seed: int = 0) -> list:
    out = []

    def objective(trial: optuna.Trial) -> float:
        out.append(suggest_candidate(trial, policy, grouping, waist_bound=0.05))
        return 0.0

    optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=seed)).optimize(
        objective, n_trials=n)
    return out


@pytest.mark.parametrize("grouping", GROUPINGS)
@pytest.mark.parametrize("policy", POLICIES)
def test_adapter_respects_structural_constraints(policy: str, grouping: str) -> None:
    params_cls = controllers.controller_class(policy).Params
    space = params_cls.search_space()
    groups = joint_groups(grouping)
    base = np.array(WaistProfile.default().to_list())
    for cand in _candidates(policy, grouping, 25, seed=len(policy) + len(grouping)):
        params_cls.from_mapping(cand.params)  # the controller's own validation accepts it
        if "p" in cand.params:
            p, q = cand.params["p"], cand.params["q"]
            assert p % 2 == 1 and q % 2 == 1 and 1 < p / q < 2
            assert cand.params["lam"] > p / q
        for key, dim in space.items():
            if isinstance(key, tuple) or dim.choices is not None:
                continue
            values = np.atleast_1d(np.asarray(cand.params[key], dtype=float))
            # lam = p/q + offset may sit below the box's low end (which is above every p/q).
            low = cand.params["p"] / cand.params["q"] if key == "lam" and "p" in cand.params \
                else dim.low
            assert np.all(values > 0) and np.all(values >= low - 1e-12)
            assert np.all(values <= dim.high + 1e-12)
            if dim.per_joint:
                assert values.shape == (len(JOINT_NAMES),)
                for joints in groups.values():
                    assert len({values[JOINT_NAMES.index(j)] for j in joints}) == 1
        waist = np.array(cand.waist_profile)
        assert waist.shape == base.shape and np.all(np.abs(waist - base) <= 0.05 + 1e-12)
        WaistProfile(tuple(waist))


def test_kind_grouping_ties_left_and_right_joints() -> None:
    groups = joint_groups("kind")
    assert set(groups) == set(KIND.values())
    assert sorted(j for js in groups.values() for j in js) == sorted(JOINT_NAMES)
    with pytest.raises(ValueError, match="grouping"):
        joint_groups("side")


@pytest.mark.parametrize("policy", POLICIES)
def test_default_trial_reproduces_code_defaults(policy: str) -> None:
    study = optuna.create_study()
    study.enqueue_trial(default_trial_params(policy))
    seen = []
    study.optimize(lambda t: seen.append(suggest_candidate(t, policy)) or 0.0, n_trials=1)
    cls = controllers.controller_class(policy).Params
    got, want = cls.from_mapping(seen[0].params), cls()
    for name in cls.names():
        a, b = getattr(got, name), getattr(want, name)
        if isinstance(b, float | tuple):
            np.testing.assert_allclose(a, b, rtol=1e-12)
        else:
            assert a == b
    np.testing.assert_allclose(seen[0].waist_profile, WaistProfile.default().to_list())



@pytest.mark.parametrize("policy", ["ctc", "aftc"])
def test_start_from_a_file_reproduces_its_searched_values(policy: str) -> None:
    """``--start-from``: the study's first trial is the file's set on the search space
    (shared grouping: the shipped sets have one value per parameter) and its waist."""
    from pathlib import Path

    from exo_gym.controllers.params import resolve
    from exo_gym.tuning.command import TuningProblem

    path = Path(__file__).resolve().parents[1] / "envs" / "params" / f"{policy}.yaml"
    problem = TuningProblem(policy, (("tune_paper", 100000),), grouping="shared",
                            waist_bound=0.2, start_from=str(path))
    study = optuna.create_study()
    study.enqueue_trial(problem.start_trial_params())
    seen = []
    study.optimize(lambda t: seen.append(suggest_candidate(t, policy, "shared", 0.2)) or 0.0,
                   n_trials=1)
    cls = controllers.controller_class(policy).Params
    want = resolve(cls, controllers.param_file_name(policy), {}, path)
    got = cls.from_mapping({**want.to_dict(), **seen[0].params})
    for name in seen[0].params:
        a, b = getattr(got, name), getattr(want, name)
        if isinstance(b, float | tuple):
            np.testing.assert_allclose(a, b, rtol=1e-9)
        else:
            assert a == b
    waist = controllers.env_overrides(policy, path)["waist_profile"]
    np.testing.assert_allclose(seen[0].waist_profile, waist, atol=1e-12)

def _frame(**cols: object) -> pd.DataFrame:
    row = {"rmse_deg": 0.0, "rmse_post_fault_deg": 0.0, "zmp_margin_mean_mm": 200.0,
           "zmp_outside_frac": 0.0,
           "effort_rms_nm": 0.0, "interaction_rms_n": 0.0, "fell": 0.0,
           "time_to_fall_s": math.nan, "duration_s": 5.0}
    row.update(cols)
    return pd.DataFrame([row])


def test_objective_terms_follow_the_formula() -> None:
    w = ObjectiveWeights()
    j = lambda **c: float(episode_objective(_frame(**c), w)[0])  # noqa: E731
    assert j() == 0.0
    # Tracking: 1 deg of RMSE is one unit; without a fault the overall RMSE counts twice.
    assert j(rmse_deg=3.0, rmse_post_fault_deg=5.0) == pytest.approx(8.0)
    assert j(rmse_deg=3.0, rmse_post_fault_deg=math.nan) == pytest.approx(6.0)
    assert j(rmse_deg=1e6, rmse_post_fault_deg=1e6) == pytest.approx(2 * w.cap_deg)
    # Mean-ZMP-margin shortfall below the target, linear, capped at twice the target.
    target = w.zmp_target_mm
    assert j(zmp_margin_mean_mm=target) == 0.0
    assert j(zmp_margin_mean_mm=0.75 * target) == pytest.approx(0.25 * w.w_zmp)
    assert j(zmp_margin_mean_mm=0.0) == pytest.approx(w.w_zmp)
    assert j(zmp_margin_mean_mm=-target) == pytest.approx(2.0 * w.w_zmp)
    assert j(zmp_margin_mean_mm=-5e4) == pytest.approx(2.0 * w.w_zmp)
    assert j(zmp_outside_frac=0.05) == pytest.approx(0.05 * w.w_outside)
    # Effort and interaction per 50 N m and 50 N.
    assert j(effort_rms_nm=100.0) == pytest.approx(2.0 * w.w_effort)
    assert j(interaction_rms_n=25.0) == pytest.approx(0.5 * w.w_interaction)
    assert j(interaction_rms_n=math.nan) == 0.0
    # A fall: the observed part weighted by its share, the lost part at the caps, + w_fall.
    s_cap = w.capped_score()
    assert j(fell=1.0, time_to_fall_s=5.0) == pytest.approx(w.w_fall)
    assert j(fell=1.0, time_to_fall_s=0.0) == pytest.approx(w.w_fall + s_cap)
    assert j(fell=1.0, time_to_fall_s=1.0, rmse_deg=3.0, rmse_post_fault_deg=math.nan) == (
        pytest.approx(0.2 * 6.0 + 0.8 * s_cap + w.w_fall))
    times = [0.1, 1.0, 2.5, 4.9]
    costs = [j(fell=1.0, time_to_fall_s=t) for t in times]
    assert all(a > b for a, b in itertools.pairwise(costs))
    # A fall at a fraction f costs at least w_fall + (1 - f) S_cap, whatever came before it:
    # falling before a fault at 2.5 s cannot beat surviving it with 20 deg of error.
    for t in [0.1, 1.0, 2.5, 4.0]:
        assert j(fell=1.0, time_to_fall_s=t) >= w.w_fall + (1.0 - t / 5.0) * s_cap - 1e-9
    assert j(fell=1.0, time_to_fall_s=2.4) > j(rmse_deg=10.0, rmse_post_fault_deg=20.0,
                                               zmp_outside_frac=0.05, effort_rms_nm=60.0)
    # Without the planned length, n_steps * dt is used.
    no_len = _frame(fell=1.0, time_to_fall_s=1.0).drop(columns="duration_s")
    no_len["n_steps"], no_len["dt"] = 200, 0.01
    assert episode_objective(no_len, w)[0] == pytest.approx(0.5 * s_cap + w.w_fall)
    # Terms add.
    both = j(rmse_deg=2.0, rmse_post_fault_deg=4.0, zmp_margin_mean_mm=0.0, effort_rms_nm=50.0,
             zmp_outside_frac=0.1)
    assert both == pytest.approx(6.0 + w.w_zmp + 0.1 * w.w_outside + w.w_effort)


def test_objective_value_is_the_mean_and_counts_missing_episodes_as_failures() -> None:
    w = ObjectiveWeights(w_zmp=1.0, w_fall=5.0)
    df = pd.concat([_frame(rmse_deg=1.0, rmse_post_fault_deg=1.0),
                    _frame(rmse_deg=3.0, rmse_post_fault_deg=5.0)], ignore_index=True)
    assert objective_value(df, 2, w) == pytest.approx((2.0 + 8.0) / 2)
    assert objective_value(df, 3, w) == pytest.approx((10.0 + w.failure_value()) / 3)
    worst = _frame(rmse_deg=1e9, rmse_post_fault_deg=1e9, zmp_margin_mean_mm=-1e9,
                   zmp_outside_frac=1.0,
                   effort_rms_nm=1e9, interaction_rms_n=1e9, fell=1.0, time_to_fall_s=0.0)
    assert episode_objective(worst, w)[0] == pytest.approx(w.failure_value())
    with pytest.raises(ValueError, match="n_expected"):
        objective_value(df, 1, w)
    with pytest.raises(ValueError, match="w_fall"):
        ObjectiveWeights(w_fall=-1.0)
    with pytest.raises(ValueError, match="zmp_target_mm"):
        ObjectiveWeights(zmp_target_mm=0.0)


def test_a_failed_episode_costs_the_failure_value_whatever_it_did_before() -> None:
    # Diverged physics or a policy that raised (a diverging candidate's non-finite
    # torque) is a failure: it ranks below every episode that ran, a late fall included.
    w = ObjectiveWeights()
    good = dict(rmse_deg=0.5, rmse_post_fault_deg=0.5, fell=1.0, time_to_fall_s=0.99,
                duration_s=1.0)
    late_fall = episode_objective(_frame(**good), w)[0]
    assert late_fall < w.failure_value()
    for flag in ("diverged", "policy_error"):
        assert episode_objective(_frame(**good, **{flag: 1.0}), w)[0] == w.failure_value()
        assert episode_objective(_frame(**good, **{flag: 0.0}), w)[0] == late_fall


def _tune(tmp_path, trials: int, *extra: str) -> int:
    from exo_gym.cli import main

    return main(["tune", "--policy", "ctc", "--trials", str(trials), "--duration", "0.2",
                 "--episodes-per-trial", "2", "--out", str(tmp_path / "run"),
                 "--no-progress", "--write-params", "--params-dir", str(tmp_path / "params"),
                 *extra])


def test_tiny_study_end_to_end_writes_loadable_params_and_resumes(tmp_path, capsys) -> None:
    import gymnasium as gym

    import exo_gym  # noqa: F401

    assert _tune(tmp_path, 3) == 0
    storage = f"sqlite:///{tmp_path / 'run' / 'tuning.db'}"
    study = optuna.load_study(study_name="ctc-harmony-s0", storage=storage)
    first = [(t.number, t.params, t.value) for t in study.trials]
    assert len(first) == 3 and all(t.state.name == "COMPLETE" for t in study.trials)
    assert study.trials[0].user_attrs["default"] is True
    path = tmp_path / "params" / "ctc.yaml"
    values, prov = read_param_file(path)
    best = min(study.trials, key=lambda t: t.value)
    assert prov["tuning"]["objective"] == pytest.approx(best.value)
    assert prov["tuning"]["default_objective"] == pytest.approx(study.trials[0].value)
    assert prov["tuning"]["trials"] == 3 and "exo-gym tune" in prov["tuning"]["command"]
    env = gym.make("ExoFault-v0", scenario="tune_bias", duration=0.2,
                   waist_profile=prov["env"]["waist_profile"], disable_env_checker=True)
    ctrl = controllers.make("ctc", env, params_path=path)
    for name, value in values.items():
        np.testing.assert_allclose(getattr(ctrl.params, name), value)
    env.close()

    # Resume: the same command adds nothing; a larger budget continues from trial 3.
    assert _tune(tmp_path, 3) == 0
    assert len(optuna.load_study(study_name="ctc-harmony-s0", storage=storage).trials) == 3
    assert _tune(tmp_path, 4) == 0
    study = optuna.load_study(study_name="ctc-harmony-s0", storage=storage)
    assert [(t.number, t.params, t.value) for t in study.trials][:3] == first
    assert len(study.trials) == 4 and sum(bool(t.user_attrs.get("default"))
                                          for t in study.trials) == 1
    with open(path, encoding="utf-8") as fh:
        assert yaml.safe_load(fh)["tuning"]["trials"] == 4
    # Another problem under the same study name is refused (one line, exit status 2).
    assert _tune(tmp_path, 5, "--grouping", "shared") == 2
    assert "another problem" in capsys.readouterr().err


def test_report_from_a_stored_study(tmp_path) -> None:
    from exo_gym.tuning.report import best_so_far, write_report

    assert _tune(tmp_path, 3) == 0
    storage = f"sqlite:///{tmp_path / 'run' / 'tuning.db'}"
    study = optuna.load_study(study_name="ctc-harmony-s0", storage=storage)
    curve = best_so_far(study)
    values = [t.value for t in sorted(study.trials, key=lambda t: t.number)]
    np.testing.assert_array_equal(curve, np.minimum.accumulate(values))
    md = write_report(storage, {"ctc": "ctc-harmony-s0"}, {"harmony": "ctc-harmony-s0"},
                      tmp_path / "res" / "tuning.md", tmp_path / "res" / "fig" / "conv.png")
    text = md.read_text(encoding="utf-8")
    assert (tmp_path / "res" / "fig" / "conv.png").stat().st_size > 0
    assert "](fig/conv.png)" in text
    row = next(line for line in text.splitlines() if line.startswith("| ctc | 3 |"))
    assert f"{min(values):.4g}" in row and f"{values[0]:.4g}" in row


def test_untuned_file_values_stay_under_every_trial_and_in_the_written_file(tmp_path) -> None:
    from exo_gym.cli import main

    params = tmp_path / "params"
    params.mkdir()
    (params / "smc.yaml").write_text("params:\n  phi: 0.05\n  k: 33.0\nnote: calibrated\n",
                                     encoding="utf-8")
    assert main(["tune", "--policy", "smc", "--trials", "2", "--duration", "0.2",
                 "--episodes-per-trial", "1", "--out", str(tmp_path / "run"), "--no-progress",
                 "--write-params", "--params-dir", str(params)]) == 0
    study = optuna.load_study(study_name="smc-harmony-s0",
                              storage=f"sqlite:///{tmp_path / 'run' / 'tuning.db'}")
    # phi is not searched: it comes from the file; k is searched: the file's value is not used.
    assert study.user_attrs["problem"]["base_params"] == {"phi": 0.05}
    assert study.trials[0].user_attrs["controller_params"]["k"] == [20.0] * len(JOINT_NAMES)
    values, prov = read_param_file(params / "smc.yaml")
    assert values["phi"] == 0.05 and prov["note"] == "calibrated"
    best = min(study.trials, key=lambda t: t.value)
    np.testing.assert_allclose(values["k"], best.user_attrs["controller_params"]["k"])
    assert prov["tuning"]["untuned_from_file"] == ["phi"]


# ============================================================== a user's controller
USER_PD = """
from dataclasses import dataclass, field

import numpy as np

from exo_gym.controllers.params import ParamsBase, SearchDim, spec

CALLS = {"single": [], "vector": []}


@dataclass(frozen=True)
class PDParams(ParamsBase):
    kp: float = field(default=300.0, metadata=spec(unit="N m/rad", doc="stiffness", gt=0.0,
                                                   search=SearchDim(100.0, 1000.0, log=True)))
    kd: float = field(default=30.0, metadata=spec(unit="N m s/rad", doc="damping", gt=0.0,
                                                  search=SearchDim(5.0, 100.0, log=True)))


class PD:
    name = "user_pd"

    def __init__(self, env, kp, kd):
        self.s = env.unwrapped.observation_structure
        self.kp, self.kd = float(kp), float(kd)

    def reset(self, seed=None, mask=None):
        pass

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        q, dq, q_ref, dq_ref = (obs[..., self.s[k]] for k in ("q", "dq", "q_ref", "dq_ref"))
        return self.kp * (q_ref - q) + self.kd * (dq_ref - dq), None

    def diagnostics(self):
        return {}


def make_pd(env, **params):
    CALLS["single"].append(dict(params))
    p = PDParams.from_mapping(params)
    return PD(env, p.kp, p.kd)


def make_pd_vector(venv, **params):
    CALLS["vector"].append(dict(params))
    p = PDParams.from_mapping(params)
    return PD(venv, p.kp, p.kd)


def make_pd_bounds(env, kp=250.0, kd=None):
    CALLS["single"].append({"kp": kp, "kd": kd})
    return PD(env, kp, kd)


def make_pd_bounds_vector(venv, kp=250.0, kd=None):
    CALLS["vector"].append({"kp": kp, "kd": kd})
    return PD(venv, kp, kd)


def make_fixed(env):
    return PD(env, 300.0, 30.0)


class Diverging(PD):
    def reset(self, seed=None, mask=None):
        self.k = 0

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.k += 1
        action, _ = super().predict(obs)
        return (action * np.nan if self.k > 50 else action), None


def make_diverging(env, kp=300.0):
    return Diverging(env, kp, 30.0)


make_diverging.search_space = {"kp": (100.0, 1000.0, "log")}


make_pd.vector_factory = make_pd_vector
make_pd.search_space = PDParams
make_pd_bounds.vector_factory = make_pd_bounds_vector
make_pd_bounds.search_space = {"kp": (100.0, 1000.0, "log"), "kd": (5, 100, "int")}
"""


@pytest.fixture
def user_pd(tmp_path):
    from exo_gym.controllers.registry import load_file_module

    path = tmp_path / "user_pd.py"
    path.write_text(USER_PD, encoding="utf-8")
    module = load_file_module(path)
    return path, module


def _tune_user(tmp_path, policy: str, trials: int, *extra: str) -> int:
    from exo_gym.cli import main

    return main(["tune", "--policy", policy, "--trials", str(trials), "--duration", "0.2",
                 "--episodes-per-trial", "2", "--out", str(tmp_path / "run"), "--no-progress",
                 *extra])


def _study(tmp_path, name: str) -> optuna.Study:
    return optuna.load_study(study_name=name, storage=f"sqlite:///{tmp_path / 'run' / 'tuning.db'}")


def test_tune_a_user_controller_declared_with_a_params_dataclass(tmp_path, user_pd,
                                                                  capsys) -> None:
    from exo_gym.benchmark import PolicySpec, run_sweep

    path, module = user_pd
    policy = f"{path}:make_pd"
    assert _tune_user(tmp_path, policy, 3) == 0
    study = _study(tmp_path, "user_pd.make_pd-harmony-s0")
    trials = sorted(study.trials, key=lambda t: t.number)
    assert len(trials) == 3 and all(t.state.name == "COMPLETE" for t in trials)
    # Trial 0 is the dataclass's defaults; every trial inside the declared box.
    assert trials[0].user_attrs["default"] is True
    assert trials[0].user_attrs["controller_params"] == {"kp": 300.0, "kd": 30.0}
    for t in trials:
        p = t.user_attrs["controller_params"]
        assert set(p) == {"kp", "kd"} and 100.0 <= p["kp"] <= 1000.0 and 5.0 <= p["kd"] <= 100.0
    # The factories get exactly the candidate's parameters (no params_path), and the two
    # episodes of each trial (one seed) run together through the form over copies.
    assert all(set(c) == {"kp", "kd"} for c in module.CALLS["single"] + module.CALLS["vector"])
    assert module.CALLS["vector"] == [t.user_attrs["controller_params"] for t in trials]
    # The printed spec is the best trial's parameters; run one by one (batch=1), its
    # episodes give the study's objective for that trial again.
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("best: "))
    spec = PolicySpec.parse(line.split("--policy ", 1)[1].strip("'"))
    best = min(trials, key=lambda t: (t.value, t.number))
    assert spec.name == policy and spec.params == best.user_attrs["controller_params"]
    from exo_gym.tuning.command import TuningProblem
    from exo_gym.tuning.objective import candidate_from_attrs, objective_value

    problem = TuningProblem(policy, tuple((s, int(k)) for s, k in
                                          study.user_attrs["problem"]["episodes"]),
                            {"duration": 0.2})
    cand = candidate_from_attrs(best.user_attrs)
    df = run_sweep([spec], [s for s, _ in problem.episodes], [problem.episodes[0][1]],
                   tmp_path / "alone", env_kwargs={"duration": 0.2, **cand.env_overrides()},
                   batch=1)
    df["duration_s"] = 0.2
    assert objective_value(df, len(problem.episodes)) == best.value


def test_tune_a_user_controller_declared_with_a_plain_mapping(tmp_path, user_pd,
                                                              capsys) -> None:
    path, module = user_pd
    policy = f"{path}:make_pd_bounds"
    assert _tune_user(tmp_path, policy, 2, "--waist-bound", "0", "--sampler", "random") == 0
    study = _study(tmp_path, "user_pd.make_pd_bounds-random-s0")
    trials = sorted(study.trials, key=lambda t: t.number)
    assert len(trials) == 2
    # Start: the factory's keyword default (kp), else the box's centre (kd, an int: the
    # rounded middle of [5, 100]); with --waist-bound 0 the waist is not searched.
    assert trials[0].user_attrs["controller_params"] == {"kp": 250.0, "kd": 52}
    for t in trials:
        assert set(t.params) == {"kp", "kd"}
        assert isinstance(t.params["kd"], int) and 5 <= t.params["kd"] <= 100
        assert 100.0 <= t.params["kp"] <= 1000.0
    assert module.CALLS["vector"][0] == {"kp": 250.0, "kd": 52}
    assert "best: --policy" in capsys.readouterr().out


def test_tune_refuses_policies_without_a_search_space_before_any_work(tmp_path, user_pd,
                                                                       capsys) -> None:
    path, _ = user_pd
    cases = [(f"{path}:make_fixed", "declares no search space"),
             ("sb3:baselines/agents/sac_pure", "trained agent"),
             ("cct", "did you mean 'ctc'"),
             (f"{path}:make_pd?kp=300", "without '?key=value'")]
    for policy, message in cases:
        assert _tune_user(tmp_path, policy, 2) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1
    assert _tune_user(tmp_path, f"{path}:make_pd", 2, "--write-params") == 2
    assert "--write-params" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()  # refused before the study or a store exists


def test_editing_a_user_controller_does_not_resume_its_study(tmp_path, user_pd,
                                                             capsys) -> None:
    path, _ = user_pd
    assert _tune_user(tmp_path, f"{path}:make_pd", 2, "--episodes-per-trial", "1") == 0
    path.write_text(USER_PD.replace("default=300.0", "default=310.0"), encoding="utf-8")
    assert _tune_user(tmp_path, f"{path}:make_pd", 3, "--episodes-per-trial", "1") == 2
    assert "another problem" in capsys.readouterr().err
    assert len(_study(tmp_path, "user_pd.make_pd-harmony-s0").trials) == 2


def test_a_trial_whose_policy_fails_mid_episode_scores_the_failure_value(tmp_path,
                                                                         user_pd) -> None:
    from exo_gym.gait import WaistProfile
    from exo_gym.tuning.command import TuningProblem
    from exo_gym.tuning.objective import Candidate

    path, _ = user_pd
    problem = TuningProblem(f"{path}:make_diverging", (("tune_noise_only", 100000),),
                            {"duration": 0.2})
    value, metrics = problem.evaluate(
        Candidate({"kp": 300.0}, tuple(WaistProfile.default().to_list())), tmp_path / "ep")
    assert len(metrics) == 1 and metrics["policy_error"].iloc[0] == 1.0
    assert value == ObjectiveWeights().failure_value()
