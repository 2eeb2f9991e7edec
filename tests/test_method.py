"""The paper's method as written: the PFTC/AFTC variants, their diagnostics, fair tuning.

Known cases: the Xi floor's share of a sinusoidal velocity error, the torque shares of a
constructed decomposition, the paper variant's adaptation law integrated exactly, the
tuned variant's law (dead zone, leakage, anti-windup) rebuilt in numpy, the constraint's
penalty, and the fair plan end to end on a tiny budget.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_controllers import STRUCT, FakeEnv, rollout

import exo_gym.controllers as C
from exo_gym.benchmark.metrics import (
    DIAGNOSTIC_NAMES,
    controller_diagnostics,
    floor_active_fraction,
    torque_shares,
)
from exo_gym.benchmark.record import Recorder
from exo_gym.controllers.pftc import PAPER_LAW
from exo_gym.joints import N_JOINTS

# ----------------------------------------------------------------- diagnostics


def _sine_error_record(name: str, amp: float, eps: float, n: int) -> tuple[object, float]:
    """A controller fed observations whose velocity error is ``amp sin(2 pi k / n)`` on
    every joint for one period (e = 0), recorded; and the theory's floor share."""
    env = FakeEnv()
    pol = C.make(name, env, params_path=False, eps=eps)
    obs, _ = env.reset(0)
    pol.reset()
    rec = Recorder(n)
    for k in range(n):
        o = obs.copy()
        o[STRUCT["q"]] = o[STRUCT["q_ref"]]
        o[STRUCT["dq"]] = o[STRUCT["dq_ref"]] + amp * np.sin(2 * np.pi * k / n)
        action, _ = pol.predict(o)
        rec.add(o, action, {"time": (k + 1) * env.dt}, pol.diagnostics())
    # |sin| < eps / amp on a share (2 / pi) arcsin(eps / amp) of a period.
    return rec.finish({"dt": env.dt}), 2.0 / np.pi * np.arcsin(eps / amp)


@pytest.mark.parametrize("name", ["pftc", "aftc"])
def test_floor_share_of_a_sinusoidal_velocity_error(name: str) -> None:
    n, amp = 4000, 0.4
    for eps in (0.02, 0.1, 0.3):
        record, want = _sine_error_record(name, amp, eps, n)
        d = controller_diagnostics(record)  # type: ignore[arg-type]
        assert set(d) == set(DIAGNOSTIC_NAMES)
        # Sampling a period at n points resolves the share to a few 1/n.
        assert d["xi_floor_active_frac"] == pytest.approx(want, abs=4.0 / n), eps


def test_floor_fraction_and_torque_shares_known_cases() -> None:
    floored = np.zeros((10, N_JOINTS), dtype=bool)
    floored[:3, :2] = True
    assert floor_active_fraction(floored) == pytest.approx(6 / 70)
    assert np.isnan(floor_active_fraction(np.zeros((0, N_JOINTS), dtype=bool)))
    rng = np.random.default_rng(1)
    nominal, switching, comp = (rng.normal(size=(50, N_JOINTS)) for _ in range(3))
    law = nominal + switching - comp  # the law subtracts the compensation
    total = np.abs(nominal).sum() + np.abs(switching).sum() + np.abs(comp).sum()
    s, c = torque_shares(law, switching, comp)
    assert s == pytest.approx(np.abs(switching).sum() / total)
    assert c == pytest.approx(np.abs(comp).sum() / total)
    s0, c0 = torque_shares(nominal + switching, switching, None)
    assert c0 == 0.0 and 0.0 < s0 < 1.0
    assert all(np.isnan(torque_shares(np.zeros((3, 7)), np.zeros((3, 7)), None)))


def test_the_switching_torque_is_the_u_as_part_of_the_law() -> None:
    """From one state, the law's torque with U_as and with U_as = 0 differ by the
    reported switching torque (up to the rounding of M^ (a + b) = M^ a + M^ b)."""
    env = FakeEnv(duration=0.3)
    obs_seq = []
    obs, _ = env.reset(0)
    first = C.make("pftc", env, params_path=False)
    for _ in range(300):
        obs_seq.append(obs)
        action, _ = first.predict(obs)
        obs, *_ = env.step(action)
    # Two controllers fed the same observations hold the same state; one forgets U_as.
    pols = [C.make("pftc", env, params_path=False) for _ in range(2)]
    for p in pols:
        for o in obs_seq[:-1]:
            p.predict(o)
    assert np.any(pols[0].u_as != 0.0)
    pols[1].u_as[:] = 0.0
    with_as, without = ((p.predict(obs_seq[-1]), p.diagnostics())[1] for p in pols)
    assert np.all(without["torque_switching"] == 0.0)
    assert np.abs(with_as["torque_switching"]).max() > 1e-3
    diff = with_as["torque_law"] - without["torque_law"]
    np.testing.assert_allclose(diff, with_as["torque_switching"], rtol=1e-9, atol=1e-9)
    assert with_as["torque_switching"].shape == (N_JOINTS,)
    assert with_as["xi_floor_active"].dtype == bool


def test_other_policies_report_no_diagnostics() -> None:
    env = FakeEnv(duration=0.05)
    pol = C.make("smc", env, params_path=False)
    obs, _ = env.reset(0)
    rec = Recorder()
    action, _ = pol.predict(obs)
    rec.add(obs, action, {"time": env.dt}, pol.diagnostics())
    assert controller_diagnostics(rec.finish({"dt": env.dt})) == {}


# -------------------------------------------------------------------- variants


def test_paper_variant_integrates_the_papers_adaptation_law_exactly() -> None:
    """A^_k = A^_(k-1) + dt |v3_k| / delta, bit for bit, also while the torque saturates
    (no anti-windup) and with no leakage: A^ never decreases."""
    env = FakeEnv(duration=0.6, limits=20.0, q0_offset=0.2)
    pol = C.make("pftc", env, params_path=False, variant="paper", delta=0.5, a_hat0=0.1)
    assert pol.params.anti_windup is False and pol.params.sigma == (0.0,) * N_JOINTS
    run = rollout(env, pol)
    a = np.array([d["A_hat"] for d in run["diag"]])
    v3 = np.array([d["v3"] for d in run["diag"]])
    law = np.array([d["torque_law"] for d in run["diag"]])
    assert np.any(np.abs(law) > 20.0), "the case must saturate"
    prev = np.vstack([np.full(N_JOINTS, 0.1), a[:-1]])
    assert np.array_equal(a, prev + env.dt * (np.abs(v3) / 0.5))
    assert np.all(np.diff(a, axis=0) >= 0.0)


def test_tuned_variant_is_the_law_with_its_safeguards() -> None:
    """Dead zone, sigma-modification and anti-windup as documented, rebuilt in numpy."""
    env = FakeEnv(duration=0.6, limits=20.0, q0_offset=0.2)
    kw = {"delta": 0.5, "a_hat0": 0.1, "dead_zone": 0.05, "sigma": 2.0,
          "switch_freeze_s": 0.0}
    pol = C.make("pftc", env, params_path=False, variant="tuned", **kw)
    run = rollout(env, pol)
    a = np.array([d["A_hat"] for d in run["diag"]])
    v3 = np.array([d["v3"] for d in run["diag"]])
    law = np.array([d["torque_law"] for d in run["diag"]])
    want, prev = np.empty_like(a), np.full(N_JOINTS, 0.1)
    for k in range(a.shape[0]):
        rate = np.abs(v3[k]) / 0.5
        rate = np.where(np.abs(v3[k]) >= 0.05, rate, 0.0) - 2.0 * (prev - 0.1)
        step = np.where(np.abs(law[k]) > 20.0, 0.0, env.dt * rate)
        want[k] = prev = prev + step
    assert np.array_equal(a, want)


@pytest.mark.parametrize("name", ["pftc", "aftc"])
def test_tuned_variant_is_todays_controller_bit_for_bit(name: str) -> None:
    """The shipped sets resolve to the tuned variant; naming it changes no bit."""
    env = FakeEnv(duration=0.4)
    default = C.make(name, env)
    assert default.params.variant == "tuned"
    tuned = C.make(name, env, variant="tuned")
    a, b = rollout(env, default), rollout(env, tuned)
    assert np.array_equal(a["tau"], b["tau"])
    assert C.shipped_param_path(name) == C.shipped_param_path(name, variant="tuned")
    assert C.shipped_param_path(name).name == f"{name}.yaml"  # type: ignore[union-attr]


def test_variant_values_and_errors() -> None:
    env = FakeEnv(duration=0.1)
    pol = C.make("aftc", env, variant="paper")
    for key, value in PAPER_LAW.items():
        got = getattr(pol.params, key)
        assert all(v == value for v in (got if isinstance(got, tuple) else (got,))), key
    with pytest.raises(ValueError, match=r"sigma must be 0.0 under variant='paper'"):
        C.make("pftc", env, variant="paper", sigma=1.0)
    with pytest.raises(ValueError, match="variant must be one of"):
        C.make("pftc", env, variant="bogus")
    with pytest.raises(ValueError, match="variant"):
        C.make("ctc", env, variant="paper")


def test_variant_labels() -> None:
    from exo_gym.benchmark.spec import PolicySpec

    assert PolicySpec.parse("aftc?variant=paper").label == "aftc[paper]"
    assert PolicySpec.parse("pftc?variant=tuned").label == "pftc[tuned]"


# ---------------------------------------------------------------------- tuning


def test_penalty_ranks_every_infeasible_candidate_below_the_feasible() -> None:
    from exo_gym.tuning.objective import ObjectiveWeights
    from exo_gym.tuning.problem import TuningProblem

    p = TuningProblem("aftc", (("tune_paper", 100000),), variant="paper", floor_limit=0.05)
    worst = ObjectiveWeights().failure_value()
    assert p.penalised(12.5, 0.05) == 12.5 and p.penalised(12.5, 0.0) == 12.5
    bad = [p.penalised(1.0, c) for c in (0.06, 0.5, 1.0)]
    assert all(b > worst for b in bad) and bad == sorted(bad)
    assert p.penalised(1.0, float("nan")) == pytest.approx(worst + 1.0)
    assert TuningProblem("aftc", (("tune_paper", 1),)).penalised(3.0, 0.9) == 3.0
    with pytest.raises(ValueError, match="floor_limit"):
        TuningProblem("aftc", (("tune_paper", 1),), floor_limit=1.5)
    with pytest.raises(ValueError, match="no variant parameter"):
        TuningProblem("ctc", (("tune_paper", 1),), variant="paper").fixed_params()


def test_paper_search_space_leaves_the_fixed_values_out() -> None:
    from exo_gym.tuning.objective import searched_space
    from exo_gym.tuning.problem import TuningProblem

    p = TuningProblem("aftc", (("tune_paper", 100000),), grouping="shared", variant="paper")
    names = set(p.start_trial_params())
    assert not any(n.split(".")[0] in PAPER_LAW for n in names)
    tuned = set(TuningProblem("aftc", (("tune_paper", 100000),), grouping="shared",
                              variant="tuned").start_trial_params())
    assert names < tuned and {"sigma.all", "integral_leak.all"} <= tuned - names
    space = searched_space(C.AFTCParams, p.fixed_params())
    assert space["eps"].high <= 0.1  # the floor searched below most |e'|


def test_sampler_settings_and_startup() -> None:
    from exo_gym.tuning.plan import fair_sampler_kwargs, startup_trials

    assert startup_trials(18, 300) == 36 and startup_trials(3, 300) == 10
    assert startup_trials(18, 3) == 2
    hs = fair_sampler_kwargs("harmony", 18, 300)
    assert hs["hms"] == 36 and hs["variant"] == "improved"
    assert fair_sampler_kwargs("tpe", 18, 300) == {"n_startup_trials": 36,
                                                   "multivariate": True}
    assert fair_sampler_kwargs("cmaes", 18, 300) == {}
    assert "variant" not in fair_sampler_kwargs("harmony", 18, 1)  # no trial to schedule


def test_harmony_reads_no_private_study_attribute() -> None:
    src = (Path(__file__).parents[1] / "exo_gym" / "tuning" / "harmony.py").read_text()
    assert "._storage" not in src and "._study_id" not in src


def test_fair_plan_on_a_tiny_budget(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every study of the plan runs to its budget, a rerun resumes without a trial, the
    paper variant's trials carry the constraint, and finalize and the report follow."""
    import optuna

    from exo_gym.tuning.fair_report import write_fair_report
    from exo_gym.tuning.objective import ObjectiveWeights
    from exo_gym.tuning.plan import FairPlan, estimate_seconds, finalize, run_plan

    plan = FairPlan(tmp_path / "fair", trials=3, seeds=(0,),
                    controllers=("ctc", "aftc[paper]"), episodes_per_trial=1,
                    scenarios=("tune_noise_only",), duration=0.3)
    assert [s.name for s in plan.studies()][:3] == ["ctc-harmony-s0", "ctc-cmaes-s0",
                                                   "ctc-tpe-s0"]
    run_plan(plan, jobs=1, progress=False)
    stamps = {}
    for spec in plan.studies():
        study = optuna.load_study(study_name=spec.name, storage=plan.storage)
        trials = study.get_trials()
        assert len(trials) == 3, spec.name
        stamps[spec.name] = [t.datetime_complete for t in trials]
        if spec.variant == "paper":
            for t in trials:
                frac = t.user_attrs["xi_floor_active_frac"]
                assert t.user_attrs["feasible"] == (frac is not None and frac <= 0.05)
                if not t.user_attrs["feasible"]:
                    assert t.value > ObjectiveWeights().failure_value()
        if spec.sampler == "harmony":
            assert study.user_attrs["sampler_kwargs"]["hms"] == 2
    run_plan(plan, jobs=1, progress=False)  # resumes: nothing left to run
    for spec in plan.studies():
        study = optuna.load_study(study_name=spec.name, storage=plan.storage)
        assert [t.datetime_complete for t in study.get_trials()] == stamps[spec.name]
    est = estimate_seconds(plan, 2, tmp_path / "scratch")
    assert est["seconds"] == 0.0 and all(m == "stored" for m in est["measured"].values())
    assert all(s > 0 for s in est["per_trial"].values())
    import exo_gym.controllers.fdi as fdi

    calls: list[tuple[str, tuple[int, ...], object]] = []
    warmups: list[float] = []
    monkeypatch.setattr(fdi, "calibrate_scenario", lambda card, seeds, **kw: (calls.append(
        (card, tuple(seeds), kw["params_path"])), warmups.append(kw["warmup_s"])))
    written, notes = finalize(plan, tmp_path / "params", "exo-gym tune-all ...",
                              progress=False)
    assert written["aftc[paper]"].name == "aftc-paper.yaml"
    assert written["ctc"].name == "ctc.yaml" and not notes
    values, prov = C.params.read_param_file(written["aftc[paper]"])
    assert values["variant"] == "paper" and "tuning" in prov
    # Every tuned AFTC set, and only those, is recalibrated on its own file, from the time
    # its detector starts detecting (the residual before it is never tested).
    from exo_gym.controllers.aftc import AFTCParams

    assert warmups == [AFTCParams().fdi_warmup_s] * 2
    assert calls == [("nominal", tuple(range(10, 18)), written["aftc[paper]"]),
                     ("noise_only", tuple(range(10, 18)), written["aftc[paper]"])]
    # Controllers of different dimensions have different start-up lengths: the
    # convergence table's columns stay the same for every row.
    import exo_gym.tuning.fair_report as fair_report

    assert plan.dims("ctc") != plan.dims("aftc[paper]")
    monkeypatch.setattr(fair_report, "startup_trials", lambda d, n: 1 + d % 2)
    assert len({tuple(r) for r in fair_report.convergence_rows(plan)}) == 1
    report = write_fair_report(plan, tmp_path / "tuning.md", written, "cmd", notes)
    text = report.read_text()
    assert "aftc[paper]" in text and "median over the study seeds" in text
    assert (tmp_path / "figures" / "tuning_convergence.png").stat().st_size > 10_000


# ------------------------------------------------------------ harness and table


@pytest.mark.parametrize("spec", ["pftc", "aftc?variant=paper"])
def test_diagnostics_over_copies_equal_one_by_one(spec: str) -> None:
    """The batched path stores the one-copy path's diagnostics, bit for bit."""
    from exo_gym.benchmark.episode import execute, execute_batch
    from exo_gym.benchmark.spec import PolicySpec

    ps = PolicySpec.parse(spec)
    scenarios, seeds, kw = ["nominal", "knee_loe50"], [0, 1], {"duration": 0.3}
    batch = execute_batch(ps, scenarios, seeds, kw)
    for res, sc, seed in zip(batch, scenarios, seeds, strict=True):
        one = execute(ps, sc, seed, kw)
        assert set(one["meta"]["diagnostics"]) == set(DIAGNOSTIC_NAMES)
        assert res["meta"]["diagnostics"] == one["meta"]["diagnostics"]


def test_leaderboard_shows_the_diagnostics_unranked(tmp_path: Path) -> None:
    import pandas as pd

    from exo_gym.benchmark.leaderboard import diagnostics_summary, write_leaderboard
    from exo_gym.benchmark.metrics import METRIC_NAMES

    rows = []
    for label, frac in (("pftc", 0.9), ("aftc[paper]", 0.03), ("smc", None)):
        for scenario in ("nominal", "knee_loe50"):
            for seed in range(3):
                row = {"label": label, "scenario": scenario, "seed": seed,
                       "oracle": False, **dict.fromkeys(METRIC_NAMES, 1.0)}
                if frac is not None:
                    row.update({"xi_floor_active_frac": frac, "a_hat_end": 0.1,
                                "a_hat_max": 0.2, "switching_torque_share": 0.3,
                                "compensation_torque_share": 0.0})
                rows.append(row)
    results = pd.DataFrame(rows)
    diag = diagnostics_summary(results)
    assert set(diag["policy"]) == {"pftc", "aftc[paper]"}
    got = diag.set_index(["metric", "policy"]).loc[("xi_floor_active_frac", "aftc[paper]")]
    assert got["mean"] == pytest.approx(0.03) and got["n"] == 6
    write_leaderboard(results, tmp_path, {"suite": "test"}, n_resamples=50)
    text = (tmp_path / "leaderboard.md").read_text()
    table = text[text.index("### Controller diagnostics"):].split("\n\n")[1]
    assert "`xi_floor_active_frac`" in table and "| aftc[paper] | 0.03 [0.03, 0.03]" in table
    assert "`xi_floor_active_frac` (nominal)" in table
    assert "smc" not in table
    csv = pd.read_csv(tmp_path / "leaderboard.csv")
    assert "xi_floor_active_frac" not in set(csv["metric"])  # not ranked


def test_tune_command_tunes_one_variant_under_the_constraint(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture) -> None:
    import optuna

    from exo_gym.cli import main

    rc = main(["tune", "--policy", "pftc", "--variant", "paper", "--floor-limit", "0.05",
               "--trials", "2", "--sampler", "tpe", "--episodes-per-trial", "1",
               "--scenario", "tune_noise_only", "--duration", "0.2", "--waist-bound", "0",
               "--out", str(tmp_path), "--no-progress", "--write-params",
               "--params-dir", str(tmp_path / "params")])
    assert rc == 0
    study = optuna.load_study(study_name="pftc-paper-tpe-s0",
                              storage=f"sqlite:///{tmp_path / 'tuning.db'}")
    problem = study.user_attrs["problem"]
    assert problem["variant"] == "paper" and problem["floor_limit"] == 0.05
    for t in study.trials:
        assert not any(n.split(".")[0] in PAPER_LAW for n in t.params)
        assert "xi_floor_active_frac" in t.user_attrs
    values, _ = C.params.read_param_file(tmp_path / "params" / "pftc-paper.yaml")
    assert values["variant"] == "paper"
    capsys.readouterr()
    assert main(["tune", "--policy", "ctc", "--variant", "paper", "--trials", "1"]) == 2
    assert "--variant applies to" in capsys.readouterr().err
    assert main(["tune", "--policy", "pftc", "--floor-limit", "1.5", "--trials", "1"]) == 2


def test_the_plans_problems_do_not_read_the_parameter_files(tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch
                                                           ) -> None:
    """The sets the plan writes (and their thresholds) cannot change a resumed study."""
    import exo_gym.controllers.params as params
    from exo_gym.tuning.plan import FairPlan

    plan = FairPlan(tmp_path, trials=3, seeds=(0,), episodes_per_trial=1)
    before = {c: plan.problem(c).describe() for c in plan.controllers}
    (tmp_path / "sets").mkdir()
    for stem in ("aftc", "aftc-paper", "pftc", "ctc"):
        (tmp_path / "sets" / f"{stem}.yaml").write_text(
            "params:\n  fdi_threshold: 3.0\n" if stem.startswith("aftc") else "params: {}\n")
    monkeypatch.setattr(params, "params_dir", lambda: tmp_path / "sets")
    assert {c: plan.problem(c).describe() for c in plan.controllers} == before
