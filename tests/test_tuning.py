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


def _tune(tmp_path, trials: int, *extra: str) -> int:
    from exo_gym.cli import main

    return main(["tune", "--policy", "ctc", "--trials", str(trials), "--duration", "0.2",
                 "--episodes-per-trial", "2", "--out", str(tmp_path / "run"),
                 "--no-progress", "--write-params", "--params-dir", str(tmp_path / "params"),
                 *extra])


def test_tiny_study_end_to_end_writes_loadable_params_and_resumes(tmp_path) -> None:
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
    # Another problem under the same study name is refused.
    with pytest.raises(ValueError, match="another problem"):
        _tune(tmp_path, 5, "--grouping", "shared")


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
