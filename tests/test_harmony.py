"""Tests of the harmony search sampler, the search-space helpers and ``run_study``.

Convergence budgets asserted here (default sampler settings unless stated, 2000 trials;
worst of seeds 0-4 measured in parentheses, random search at the same budget after it):

* sphere 5-D on [-5.12, 5.12]^5: best < 1e-2 (1.8e-3; random 1.3-4.4);
* Rosenbrock 2-D on [-2.048, 2.048]^2: best < 2e-2 (1.7e-3; random 9.5e-3-9.4e-2);
* Rastrigin 5-D on [-5.12, 5.12]^5: best < 10 (7.1, a local minimum; random 18-24);
* improved variant (bw 0.1 -> 1e-3), sphere 5-D: best < 1e-3 (3.6e-5).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import optuna
import pytest
from optuna.trial import TrialState

from exo_gym.tuning import (
    HarmonySearchSampler,
    odd_ratio_pairs,
    parse_odd_ratio,
    run_study,
    suggest_above,
    suggest_from_bounds,
    suggest_odd_ratio,
    validate_bounds,
)
from exo_gym.tuning.studies import cmaes_available

optuna.logging.set_verbosity(optuna.logging.WARNING)

Objective = Callable[[optuna.Trial], float]


def sphere(x: np.ndarray) -> float:
    return float(np.sum(x**2))


def rosenbrock(x: np.ndarray) -> float:
    return float(np.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2))


def rastrigin(x: np.ndarray) -> float:
    return float(10.0 * x.size + np.sum(x**2 - 10.0 * np.cos(2.0 * np.pi * x)))


def box_objective(f: Callable[[np.ndarray], float], dim: int, half_width: float) -> Objective:
    def objective(trial: optuna.Trial) -> float:
        x = np.array([trial.suggest_float(f"x{i}", -half_width, half_width) for i in range(dim)])
        return f(x)

    return objective


def hs_study(objective: Objective, n_trials: int, seed: int = 0, **kwargs) -> optuna.Study:
    study = optuna.create_study(sampler=HarmonySearchSampler(seed=seed, **kwargs))
    study.optimize(objective, n_trials=n_trials)
    return study


def param_sequence(study: optuna.Study) -> list[tuple[int, dict]]:
    return [(t.number, t.params) for t in study.trials]


# ----------------------------------------------------------------- convergence
@pytest.mark.parametrize(
    ("f", "dim", "half_width", "threshold"),
    [(sphere, 5, 5.12, 1e-2), (rosenbrock, 2, 2.048, 2e-2), (rastrigin, 5, 5.12, 10.0)],
    ids=["sphere5", "rosenbrock2", "rastrigin5"],
)
def test_converges_within_budget_and_beats_random_search(f, dim, half_width, threshold):
    objective = box_objective(f, dim, half_width)
    hs = run_study(objective, 2000, "harmony", seed=1)
    random = run_study(objective, 2000, "random", seed=1)
    assert hs.best_value < threshold
    assert hs.best_value < random.best_value


def test_improved_variant_refines_further_than_fixed_bandwidth():
    # A bandwidth that decays to 1e-3 of the range resolves the optimum more finely.
    objective = box_objective(sphere, 5, 5.12)
    kwargs = {"variant": "improved", "bw": 0.1, "bw_final": 1e-3}
    improved = run_study(objective, 2000, "harmony", seed=2, sampler_kwargs=kwargs)
    original = run_study(objective, 2000, "harmony", seed=2)
    assert improved.best_value < 1e-3
    assert improved.best_value < original.best_value


def test_maximize_direction():
    def objective(trial: optuna.Trial) -> float:
        return -sphere(np.array([trial.suggest_float(f"x{i}", -5.12, 5.12) for i in range(3)]))

    study = optuna.create_study(direction="maximize", sampler=HarmonySearchSampler(seed=0))
    study.optimize(objective, n_trials=1000)
    assert study.best_value > -1e-2


# ------------------------------------------------------------ algorithm steps
def memory_at(study: optuna.Study, number: int, hms: int) -> list[optuna.trial.FrozenTrial]:
    """Harmony memory seen by trial ``number``: the hms best complete trials before it."""
    done = [t for t in study.trials if t.number < number and t.state == TrialState.COMPLETE]
    sign = 1.0 if study.direction == optuna.study.StudyDirection.MINIMIZE else -1.0
    return sorted(done, key=lambda t: (sign * t.value, t.number))[:hms]


@pytest.mark.parametrize("direction", ["minimize", "maximize"])
def test_pure_memory_consideration_copies_from_the_hms_best(direction):
    # hmcr = 1, par = 0: once the memory is full every variable is a copy of a member of
    # the current memory, i.e. of one of the hms best complete trials so far (step 3).
    hms = 6

    def objective(trial: optuna.Trial) -> float:
        x, y = trial.suggest_float("x", -1, 1), trial.suggest_int("y", -5, 5)
        if trial.number % 4 == 3:
            raise optuna.TrialPruned()  # pruned trials never enter the memory
        return x**2 + 0.1 * y**2

    study = optuna.create_study(
        direction=direction, sampler=HarmonySearchSampler(seed=3, hms=hms, hmcr=1.0, par=0.0)
    )
    study.optimize(objective, n_trials=80)
    checked = 0
    for t in study.trials:
        memory = memory_at(study, t.number, hms)
        if len(memory) < hms:
            continue
        for name in ("x", "y"):
            assert t.params[name] in {m.params[name] for m in memory}
        checked += 1
    assert checked > 40


def test_pitch_adjustment_stays_within_bandwidth_and_bounds():
    hms, bw = 5, 0.1

    def objective(trial: optuna.Trial) -> float:
        x = trial.suggest_float("x", 0.0, 10.0)
        z = trial.suggest_float("z", 1e-3, 1e3, log=True)
        return (x - 3.0) ** 2 + math.log10(z) ** 2

    sampler = HarmonySearchSampler(seed=4, hms=hms, hmcr=1.0, par=1.0, bw=bw)
    study = optuna.create_study(sampler=sampler)
    study.optimize(objective, n_trials=150)
    for t in study.trials[hms:]:
        memory = memory_at(study, t.number, hms)
        x, z = t.params["x"], t.params["z"]
        assert 0.0 <= x <= 10.0 and 1e-3 <= z <= 1e3
        assert min(abs(x - m.params["x"]) for m in memory) <= bw * 10.0 + 1e-12
        # Log-scaled: the shift is a fraction of the log range.
        log_gap = min(abs(math.log(z) - math.log(m.params["z"])) for m in memory)
        assert log_gap <= bw * math.log(1e6) + 1e-9


def test_integer_step_and_categorical_neighbour_moves():
    hms = 5
    choices = ["a", "b", "c", "d", "e"]

    def objective(trial: optuna.Trial) -> float:
        n = trial.suggest_int("n", 2, 40, step=2)
        c = trial.suggest_categorical("c", choices)
        w = trial.suggest_float("w", -1.0, 1.0, step=0.25)
        return (n - 20) ** 2 + choices.index(c) + w**2

    sampler = HarmonySearchSampler(seed=5, hms=hms, hmcr=1.0, par=1.0, bw=0.01)
    study = optuna.create_study(sampler=sampler)
    study.optimize(objective, n_trials=120)
    for t in study.trials:
        n, c, w = t.params["n"], t.params["c"], t.params["w"]
        assert isinstance(n, int) and 2 <= n <= 40 and n % 2 == 0
        assert c in choices
        assert -1.0 <= w <= 1.0 and (w / 0.25) == round(w / 0.25)
        memory = memory_at(study, t.number, hms)
        if len(memory) < hms:
            continue
        # bw * range < one step, so an integer pitch adjustment is exactly one step from
        # the copied member (or stays put when clipped at a bound).
        gaps = {abs(n - m.params["n"]) for m in memory}
        assert 2 in gaps or (n in (2, 40) and 0 in gaps)
        assert 1 in {abs(choices.index(c) - choices.index(m.params["c"])) for m in memory}


def test_categorical_skip_keeps_copied_choice():
    hms = 5

    choices = ["p", "q", "r", "s"]

    def objective(trial: optuna.Trial) -> float:
        return float(choices.index(trial.suggest_categorical("c", choices)))

    sampler = HarmonySearchSampler(seed=6, hms=hms, hmcr=1.0, par=1.0, categorical_pitch="skip")
    study = optuna.create_study(sampler=sampler)
    study.optimize(objective, n_trials=60)
    for t in study.trials[hms:]:
        assert t.params["c"] in {m.params["c"] for m in memory_at(study, t.number, hms)}


def test_random_consideration_is_uniform_in_log_space():
    # hmcr = 0: every draw is uniform within bounds; log-uniform on [1e-3, 1e3] puts half
    # the mass below 1 (binomial sd 0.016 for 1000 draws).
    def objective(trial: optuna.Trial) -> float:
        return trial.suggest_float("z", 1e-3, 1e3, log=True)

    study = hs_study(objective, 1000, seed=7, hmcr=0.0)
    below = np.mean([t.params["z"] < 1.0 for t in study.trials])
    assert abs(below - 0.5) < 0.06


def test_initial_memory_is_random_whatever_the_objective():
    # The first hms trials are uniform draws: they cannot depend on the objective values.
    first = hs_study(box_objective(sphere, 3, 5.0), 12, seed=8, hms=12)
    second = hs_study(box_objective(rastrigin, 3, 5.0), 12, seed=8, hms=12)
    assert param_sequence(first) == param_sequence(second)


def test_improved_schedule_endpoints_and_shapes():
    s = HarmonySearchSampler(
        seed=0, hms=10, par=0.3, bw=0.1, variant="improved", n_iterations=110,
        par_final=0.9, bw_final=1e-3,
    )
    assert s.schedule(0) == pytest.approx((0.3, 0.1))
    assert s.schedule(10) == pytest.approx((0.3, 0.1))
    assert s.schedule(110) == pytest.approx((0.9, 1e-3))
    assert s.schedule(5000) == pytest.approx((0.9, 1e-3))
    par_mid, bw_mid = s.schedule(60)
    assert par_mid == pytest.approx(0.6)  # linear
    assert bw_mid == pytest.approx(math.sqrt(0.1 * 1e-3))  # exponential: geometric mean
    assert HarmonySearchSampler(seed=0, par=0.3, bw=0.1).schedule(500) == (0.3, 0.1)


# ------------------------------------------------------ determinism and resume
def test_same_seed_reproduces_and_other_seed_differs():
    objective = box_objective(rosenbrock, 3, 2.048)
    a, b = hs_study(objective, 150, seed=11), hs_study(objective, 150, seed=11)
    c = hs_study(objective, 150, seed=12)
    assert param_sequence(a) == param_sequence(b)
    assert param_sequence(a) != param_sequence(c)


def test_resumed_sqlite_study_continues_like_an_uninterrupted_run(tmp_path):
    objective = box_objective(rastrigin, 3, 5.12)
    storage = f"sqlite:///{tmp_path / 'tune.db'}"
    partial = run_study(objective, 40, "harmony", 21, storage, "hs")
    assert len(partial.trials) == 40
    resumed = run_study(objective, 100, "harmony", 21, storage, "hs")  # new sampler object
    reference = run_study(objective, 100, "harmony", 21)
    assert len(resumed.trials) == 100
    assert param_sequence(resumed) == param_sequence(reference)
    assert resumed.best_value == reference.best_value
    # Calling again with the same budget runs nothing more.
    again = run_study(objective, 100, "harmony", 21, storage, "hs")
    assert len(again.trials) == 100


def test_resume_after_keyboard_interrupt_inside_a_trial(tmp_path):
    # Ctrl-C in the middle of trial k: the interrupted trial is marked, does not count,
    # and the resumed study (improved schedule, same budget) matches an uninterrupted run.
    base = box_objective(sphere, 3, 5.12)
    kwargs = {"variant": "improved"}
    calls = {"n": 0}

    def interrupted_at_35(trial: optuna.Trial) -> float:
        calls["n"] += 1
        value = base(trial)
        if calls["n"] == 36:
            raise KeyboardInterrupt
        return value

    storage = f"sqlite:///{tmp_path / 'tune.db'}"
    with pytest.raises(KeyboardInterrupt):
        run_study(interrupted_at_35, 80, "harmony", 4, storage, "hs", sampler_kwargs=kwargs)
    resumed = run_study(base, 80, "harmony", 4, storage, "hs", sampler_kwargs=kwargs)
    reference = run_study(base, 80, "harmony", 4, sampler_kwargs=kwargs)
    kept = [t for t in resumed.trials if t.state == TrialState.COMPLETE]
    assert len(kept) == 80 and len(resumed.trials) == 81
    assert resumed.trials[35].user_attrs["interrupted"] is True
    assert [t.params for t in kept] == [t.params for t in reference.trials]
    assert resumed.best_value == reference.best_value


def test_workers_sharing_a_storage_cooperate_through_it():
    # Two sampler objects alternating on one storage behave as a single sampler: the
    # memory lives in the trials, not in a sampler.
    objective = box_objective(sphere, 2, 3.0)
    storage = optuna.storages.InMemoryStorage()
    workers = [
        optuna.create_study(
            storage=storage, study_name="s", sampler=HarmonySearchSampler(seed=5, hms=5),
            load_if_exists=True,
        )
        for _ in range(2)
    ]
    for i in range(60):
        workers[i % 2].optimize(objective, n_trials=1)
    reference = hs_study(objective, 60, seed=5, hms=5)
    assert param_sequence(workers[0]) == param_sequence(reference)


# ------------------------------------------------------------- search spaces
def test_conditional_and_dynamic_spaces():
    def objective(trial: optuna.Trial) -> float:
        kind = trial.suggest_categorical("kind", ["quad", "abs"])
        if kind == "quad":
            return trial.suggest_float("a", -2.0, 2.0) ** 2 + 0.5
        value = abs(trial.suggest_float("b", -3.0, 3.0))
        if trial.number >= 30:  # a parameter that appears later in the study
            value += trial.suggest_int("k", 0, 4)
        return value

    study = hs_study(objective, 300, seed=9)
    assert all(t.state == TrialState.COMPLETE for t in study.trials)
    for t in study.trials:
        assert -2.0 <= t.params.get("a", 0.0) <= 2.0 and -3.0 <= t.params.get("b", 0.0) <= 3.0
        assert t.params.get("k", 0) in range(5)
    assert study.best_params["kind"] == "abs" and study.best_value < 0.05


def test_failed_trials_are_ignored():
    def objective(trial: optuna.Trial) -> float:
        x = trial.suggest_float("x", -1.0, 1.0)
        return float("nan") if x < 0 else x  # NaN marks the trial failed

    study = hs_study(objective, 200, seed=10, hms=5)
    failed = [t for t in study.trials if t.state == TrialState.FAIL]
    assert failed and study.best_value < 1e-2


def test_odd_ratio_pairs_satisfy_the_terminal_conditions():
    pairs = odd_ratio_pairs(1.0, 2.0, max_odd=15)
    assert (3, 1) not in pairs and (3, 3) not in pairs and (9, 5) in pairs and (5, 3) in pairs
    ratios = [p / q for p, q in pairs]
    assert ratios == sorted(ratios) and len(set(ratios)) == len(ratios)
    for p, q in pairs:
        assert p % 2 == 1 and q % 2 == 1 and math.gcd(p, q) == 1 and 1 < p / q < 2
    brute = {p / q for p in range(1, 16, 2) for q in range(1, 16, 2) if 1 < p / q < 2}
    assert set(ratios) == brute
    assert parse_odd_ratio("7/5") == (7, 5)
    with pytest.raises(ValueError, match="lo"):
        odd_ratio_pairs(2.0, 1.0)


def test_controller_style_space_respects_its_constraints():
    bounds = {"k1": (0.1, 50.0, "log"), "offset": (-1.0, 1.0, "linear"), "n": (1, 9, "int")}

    def objective(trial: optuna.Trial) -> float:
        values = suggest_from_bounds(trial, bounds, prefix="pftc.")
        p, q = suggest_odd_ratio(trial, "p", "q")
        lam = suggest_above(trial, "lambda", p / q, 0.01, 2.0)
        assert 0.1 <= values["k1"] <= 50.0 and -1.0 <= values["offset"] <= 1.0
        assert isinstance(values["n"], int) and 1 <= values["n"] <= 9
        assert p % 2 == 1 and q % 2 == 1 and 1 < p / q < 2 and lam > p / q
        assert trial.user_attrs["p"] == p and trial.user_attrs["lambda"] == lam
        return (math.log(values["k1"]) - 1.0) ** 2 + values["offset"] ** 2 + lam

    study = hs_study(objective, 200, seed=13)
    assert set(study.best_params) == {"pftc.k1", "pftc.offset", "pftc.n", "p/q", "lambda_offset"}
    assert study.best_value < 1.5 + 0.3  # lambda > p/q > 1 bounds the objective below by 1


@pytest.mark.parametrize(
    ("bounds", "match"),
    [
        ({"a": (1.0, 1.0, "linear")}, "low < high"),
        ({"a": (0.0, 1.0, "log")}, "low must be > 0"),
        ({"a": (0.5, 3, "int")}, "integers"),
        ({"a": (0.0, 1.0, "cubic")}, "kind"),
        ({"a": (0.0, 1.0)}, "low, high, kind"),
    ],
)
def test_bad_bounds_are_rejected(bounds, match):
    with pytest.raises(ValueError, match=match):
        validate_bounds(bounds)


# --------------------------------------------------------- argument checking
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"hms": 0}, "hms"),
        ({"hmcr": 1.5}, "hmcr"),
        ({"par": -0.1}, "par"),
        ({"bw": 0.0}, "bw"),
        ({"seed": -1}, "seed"),
        ({"variant": "fancy"}, "variant"),
        ({"variant": "improved"}, "n_iterations"),
        ({"variant": "improved", "n_iterations": 100, "bw_final": 0.5}, "bw_final"),
        ({"variant": "improved", "n_iterations": 100, "par_final": 0.1}, "par_final"),
        ({"categorical_pitch": "random"}, "categorical_pitch"),
    ],
)
def test_bad_sampler_arguments_are_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        HarmonySearchSampler(**kwargs)


def test_multi_objective_is_rejected():
    study = optuna.create_study(directions=["minimize", "minimize"],
                                sampler=HarmonySearchSampler(seed=0))
    with pytest.raises(ValueError, match="multi-objective"):
        study.optimize(lambda t: (t.suggest_float("x", 0, 1), 0.0), n_trials=3)


def test_run_study_samplers():
    objective = box_objective(sphere, 2, 1.0)
    assert len(run_study(objective, 15, "tpe", seed=0).trials) == 15
    with pytest.raises(ValueError, match="sampler_name"):
        run_study(objective, 5, "annealing")
    with pytest.raises(ValueError, match="n_trials"):
        run_study(objective, 0)


@pytest.mark.skipif(not cmaes_available(), reason="the 'cmaes' package is not installed")
def test_run_study_cmaes():
    study = run_study(box_objective(sphere, 3, 2.0), 300, "cmaes", seed=0)
    assert study.best_value < 1e-2


@pytest.mark.skipif(cmaes_available(), reason="only meaningful without the 'cmaes' package")
def test_run_study_cmaes_missing_dependency_is_explained():
    with pytest.raises(ImportError, match="cmaes"):
        run_study(box_objective(sphere, 2, 1.0), 5, "cmaes")
