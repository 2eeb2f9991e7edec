"""Episodes run together over the copies of a vector env: the single path's records and
stored numbers, bit for bit."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest

import exo_gym  # noqa: F401
from exo_gym import controllers
from exo_gym.benchmark import sweep as sweep_mod
from exo_gym.benchmark.episode import batchable, execute, execute_batch
from exo_gym.benchmark.metrics import METRIC_NAMES, compute_metrics
from exo_gym.benchmark.record import BatchRecorder, OneCopy, Recorder
from exo_gym.benchmark.runner import (
    OneCopyPolicy,
    OneCopyVectorEnv,
    fault_onsets,
    rollout,
    rollout_vector,
)
from exo_gym.benchmark.spec import PolicySpec
from exo_gym.benchmark.store import RESULTS_FILE
from exo_gym.benchmark.sweep import jobs, plan, run_job, run_sweep
from exo_gym.faults import Scenario, load_scenario


def _card(name: str, duration: float, onset: float | None = None) -> Scenario:
    """Scenario ``name`` cut to ``duration`` s, its faults moved to ``onset`` s."""
    d = load_scenario(name).to_dict()
    if onset is not None:
        for f in d.get("faults", []):
            f["onset"] = onset
    return Scenario.from_dict({**d, "name": f"{name}_{round(duration * 1000)}ms",
                               "duration": duration})


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Same dtype, shape and bits (NaN equal to NaN, sign of zero included)."""
    if a.dtype != b.dtype or a.shape != b.shape:
        return False
    if a.dtype == object:
        return all(type(x) is type(y) and x == y for x, y in zip(a.ravel(), b.ravel(),
                                                                  strict=True))
    if a.dtype.kind != "f":
        return bool(np.array_equal(a, b))
    eq = ((a == b) & (np.signbit(a) == np.signbit(b))) | (np.isnan(a) & np.isnan(b))
    return bool(eq.all())


def assert_same_record(single: Any, batched: Any) -> None:
    assert set(single.data) == set(batched.data), sorted(set(single.data) ^ set(batched.data))
    bad = [k for k in single.data if not _same(single.data[k], batched.data[k])]
    assert not bad, bad
    meta_a = {k: v for k, v in single.meta.items() if k != "wall_time_s"}
    meta_b = {k: v for k, v in batched.meta.items() if k != "wall_time_s"}
    assert meta_a == meta_b


def _same_metrics(a: dict[str, float], b: dict[str, float]) -> bool:
    return all(a[k] == b[k] or (np.isnan(a[k]) and np.isnan(b[k])) for k in METRIC_NAMES)


# ---------------------------------------------------------------------- recorder
def test_batch_recorder_equals_one_recorder_per_copy() -> None:
    """Missing values (None), strings, tuples of numbers and of strings, nested fault
    entries with masks, a key that appears late, NaN standing for None in diagnostics,
    and copies whose episodes end before a column's first value."""
    n, steps = 3, 12
    rng = np.random.default_rng(0)
    lengths = [12, 4, 9]
    batch = BatchRecorder(n, capacity=2, none_as_nan=("detection_time",))
    singles = [Recorder(capacity=2) for _ in range(n)]
    for k in range(steps):
        obs, act, rew = rng.normal(size=(n, 5)), rng.normal(size=(n, 7)), rng.normal(size=n)
        label = np.array([None if (k + i) % 3 else f"s{k}" for i in range(n)], dtype=object)
        support = np.empty(n, dtype=object)
        support[:] = [(float(k), float(k + i)) for i in range(n)]
        types = np.empty(n, dtype=object)
        types[:] = [("none", f"t{i}") for i in range(n)]
        info: dict[str, Any] = {
            "x": rng.normal(size=(n, 2)), "_x": np.ones(n, bool), "flag": rng.random(n) > 0.5,
            "count": np.arange(n) + k, "label": label, "support": support,
            "fault": {"type": types, "_type": np.ones(n, bool), "v": rng.normal(size=n)}}
        if k >= 5:
            info["late"] = np.full(n, float(k))
        det = np.where(np.arange(n) * 4 + 3 <= k, 0.1 * k, np.nan)
        iso = np.array([None if k < 6 + 2 * i else "knee_r" for i in range(n)], dtype=object)
        diag = {"r": rng.normal(size=(n, 7)), "detection_time": det, "isolated_joint": iso}
        batch.add(obs, act, info, diag, rew)
        for i, rec in enumerate(singles):
            if k >= lengths[i]:
                continue
            row = {key: (v[i] if not isinstance(v, dict) else
                         {s: w[i] for s, w in v.items() if not s.startswith("_")})
                   for key, v in info.items() if not key.startswith("_")}
            d = {"r": diag["r"][i], "detection_time": None if np.isnan(det[i]) else det[i],
                 "isolated_joint": iso[i]}
            rec.add(obs[i], act[i], row, d, float(rew[i]))
    records = batch.finish(lengths, [{"copy": i} for i in range(n)])
    for i, rec in enumerate(singles):
        assert_same_record(rec.finish({"copy": i}), records[i])
    # Copy 1 ended before its first detection and before "late": no such columns.
    assert "diag.detection_time" not in records[1].data and "late" not in records[1].data
    assert "diag.detection_time" in records[0].data and "late" in records[2].data


def test_batch_recorder_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="n must be an int >= 1"):
        BatchRecorder(0)
    rec = BatchRecorder(2)
    with pytest.raises(ValueError, match="'label' must have 2 rows"):
        rec.add(np.zeros((2, 3)), np.zeros((2, 7)), {"label": np.array(["a"], dtype=object)})
    with pytest.raises(ValueError, match=r"lengths must be 2 ints in \[0, 0\]"):
        rec.finish([1, 0])
    with pytest.raises(ValueError, match="metas must hold 2 mappings"):
        rec.finish([0, 0], [{}])


def test_batch_recorder_finish_ends_the_recording() -> None:
    # finish hands each batched column over to the copies and releases it: the records
    # are whole, and the recorder takes no further step nor a second finish.
    rec = BatchRecorder(2, capacity=4)
    for k in range(3):
        rec.add(np.full((2, 3), float(k)), np.zeros((2, 7)), {"t": np.array([k, -k])})
    first, second = rec.finish([3, 2])
    assert np.array_equal(first["obs"][:, 0], [0.0, 1.0, 2.0])
    assert np.array_equal(second["t"], [0.0, -1.0])
    with pytest.raises(RuntimeError, match="has finished"):
        rec.finish([3, 2])
    with pytest.raises(RuntimeError, match="has finished"):
        rec.add(np.zeros((2, 3)), np.zeros((2, 7)), {"t": np.zeros(2)})


def _resident_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2**20


@pytest.mark.skipif(sweep_mod._malloc_trim() is None, reason="needs glibc's malloc_trim")
def test_release_heap_returns_freed_memory() -> None:
    # Many heap blocks (below glibc's mmap threshold) freed behind one that stays: the
    # allocator keeps their pages until malloc_trim hands them back.
    blocks = [bytearray(4000) for _ in range(50_000)]  # ~200 MB of malloc'd blocks
    keep = bytearray(4000)
    del blocks
    before = _resident_mb()
    sweep_mod.release_heap()
    after = _resident_mb()
    assert before - after > 100.0, (before, after)
    del keep


def test_run_job_releases_the_heap_after_a_batch(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []
    monkeypatch.setattr(sweep_mod, "release_heap", lambda: calls.append(1) or True)
    tasks = plan([PolicySpec("ctc")], ["nominal"], [0, 1], {"duration": 0.02})
    (job,) = jobs(tasks, batch=2)
    assert len(job) == 2
    outcomes = run_job(job)
    assert calls == [1] and all(isinstance(r, dict) for _, r in outcomes)


# ---------------------------------------------------------------------- rollout
def _compare_rollouts(make_vec_policy: Any, make_single: Any, cards: list[Scenario],
                      seeds: list[int]) -> list[Any]:
    """rollout_vector of one vector policy against rollout of a single one per copy."""
    venv = gym.make_vec("ExoFault-v0", num_envs=len(cards), scenario=cards)
    policy = make_vec_policy(venv)
    metas = [{"label": f"copy {i}"} for i in range(len(cards))]
    records = rollout_vector(policy, venv, seeds, metas=metas)
    venv.close()
    for card, seed, meta, got in zip(cards, seeds, metas, records, strict=True):
        env = gym.make("ExoFault-v0", scenario=card, disable_env_checker=True)
        want = rollout(make_single(env), env, seed, meta=meta)
        env.close()
        assert_same_record(want, got)
        assert _same_metrics(compute_metrics(want), compute_metrics(got))
    return records


@pytest.mark.parametrize(("name", "opts"), [
    ("ctc", {}), ("aftc", {}), ("smc_oracle", {}), ("pftc_oracle", {}),
    ("aftc_oracle", {"oracle_model": "effectiveness"})])
def test_rollout_vector_records_equal_rollout(name: str, opts: dict[str, Any]) -> None:
    """Copies of different scenarios and lengths; one AFTC copy falls (terminated) while
    the others run on; the FDI detects in another; the oracles read the batched info."""
    cards = [_card("knee_loe50", 0.9, onset=0.3), _card("paper", 0.8, onset=0.3),
             _card("hip_bias", 1.2, onset=0.4), _card("nominal", 0.6)]
    if name == "aftc":
        cards[0] = _card("knee_loe50", 5.0)
    records = _compare_rollouts(lambda v: controllers.make_vector(name, v, **opts),
                                lambda e: controllers.make(name, e, **opts), cards,
                                [4, 0, 7, 2])
    if name == "aftc":
        assert records[0].meta["terminated"] and records[0].n_steps < 5000
        assert np.isfinite(records[2]["diag.detection_time"]).any()
    if name.endswith("oracle"):
        assert all(r.meta["uses_ground_truth"] for r in records)
        assert max(np.abs(r["diag.fault_cancelled"]).max() for r in records) > 0.0
    assert len({r.n_steps for r in records}) == len(records)


@pytest.mark.parametrize("agent", ["sac_pure", "ppo_residual_pftc"])
def test_rollout_vector_of_an_agent_equals_rollout(agent: str, tiny_agents: dict) -> None:
    """A trained agent over copies (pure, and residual on a controller over copies)."""
    from exo_gym.rl import load_policy, load_policy_vector

    path = tiny_agents[agent]
    cards = [_card("paper", 0.5, onset=0.2), _card("nominal", 0.4), _card("hip_bias", 0.3,
                                                                          onset=0.1)]
    _compare_rollouts(lambda v: load_policy_vector(path, v), lambda e: load_policy(path, e),
                      cards, [1, 2, 3])


class _Spy:
    """A zero-torque policy that keeps what the rollout hands it."""

    name = "spy"

    def __init__(self) -> None:
        self.starts: list[bool] = []
        self.infos: list[Any] = []
        self.seeds: list[Any] = []
        self.state_in: list[Any] = []

    def reset(self, seed: int | None = None) -> None:
        self.seeds.append(seed)

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        assert obs.shape == (39,)
        self.starts.append(bool(episode_start[0]))
        self.state_in.append(state)
        return np.zeros(7, dtype=np.float32), len(self.starts)

    def diagnostics(self) -> dict[str, Any]:
        return {"k": len(self.starts), "later": None if len(self.starts) < 3 else 1.0}

    def observe_info(self, info: dict[str, Any]) -> None:
        self.infos.append(info)


def test_one_copy_adapters_hand_the_single_policy_what_the_env_gives() -> None:
    env = gym.make("ExoFault-v0", scenario="paper", duration=0.006, disable_env_checker=True)
    spy = _Spy()
    rec = rollout(spy, env, 7)
    assert spy.seeds == [7] and spy.starts == [True] + [False] * (rec.n_steps - 1)
    assert spy.state_in == [None, *range(1, rec.n_steps)]  # its recurrent state, carried
    assert all(type(i) is dict and "fault" in i for i in spy.infos)  # the env's own info
    assert rec["action"].dtype == np.float64 and rec.n_steps == 6
    assert np.isnan(rec["diag.later"][:2]).all() and (rec["diag.later"][2:] == 1.0).all()
    venv = OneCopyVectorEnv(env)
    obs, info = venv.reset(seed=[7])
    assert len(obs) == 1 and obs[0].shape == (39,) and type(info) is OneCopy
    assert info["time"] == (info.mapping["time"],)
    policy = OneCopyPolicy(_Spy(), seed=7)
    policy.reset()
    action, _ = policy.predict(obs)
    _, reward, terminated, truncated, info = venv.step(action)
    assert len(action) == len(reward) == 1 and action[0].dtype == np.float32  # as returned
    assert type(reward[0]) is float and terminated.shape == truncated.shape == (1,)
    assert isinstance(info["fault"], OneCopy) and not terminated.flags.writeable
    assert dict(info.items())["fault"].mapping is info.mapping["fault"]
    assert len(info.values()) == len(info)


def test_fault_onsets_of_a_copy_are_its_cards() -> None:
    from types import SimpleNamespace

    card = load_scenario("multi_fault")
    env = gym.make("ExoFault-v0", scenario=card, disable_env_checker=True)
    env.reset(seed=0)
    want = fault_onsets(env)
    assert len(want) > 1 and want == sorted(want, key=lambda o: o[1])
    assert fault_onsets(SimpleNamespace(scenario=card)) == want  # a copy without an engine
    assert fault_onsets(SimpleNamespace()) == []


def test_rollout_vector_rejects_bad_seeds() -> None:
    venv = gym.make_vec("ExoFault-v0", num_envs=2, duration=0.05)
    policy = controllers.make_vector("ctc", venv)
    with pytest.raises(ValueError, match="seeds must hold num_envs=2 seeds"):
        rollout_vector(policy, venv, [0])
    with pytest.raises(ValueError, match="seeds must be non-negative ints"):
        rollout_vector(policy, venv, [0, -1])
    venv.close()


# ---------------------------------------------------------------------- episodes, sweeps
def test_execute_batch_equals_execute_with_traces() -> None:
    spec = PolicySpec("pftc")
    cards = [_card("hip_bias", 0.5, onset=0.2), _card("noise_only", 0.4)]
    got = execute_batch(spec, cards, [1, 3], {}, traces=[True, False])
    for card, seed, trace, res in zip(cards, [1, 3], [True, False], got, strict=True):
        want = execute(spec, card, seed, {}, trace=trace)
        assert _same_metrics(want["metrics"], res["metrics"])
        assert want["meta"] == res["meta"]
        assert (res["trace"] is None) == (not trace)
        if trace:
            assert set(want["trace"]) == set(res["trace"])
            assert all(_same(want["trace"][k], res["trace"][k]) for k in want["trace"])


def test_batchable_and_jobs_group_only_controllers_with_a_form_over_copies() -> None:
    factory = "exo_gym.benchmark.synthetic:make_policy"
    assert batchable(PolicySpec("aftc")) and batchable(PolicySpec("aftc_oracle"))
    assert not batchable(PolicySpec("aftc"), env_kwargs={"ground": "contact"})
    assert not batchable(PolicySpec("aftc"), env_id="ExoFaultContact-v0")
    assert not batchable(PolicySpec(factory))
    policies = [PolicySpec("ctc"), PolicySpec(factory), PolicySpec("aftc", {"k1": 2.0})]
    tasks = plan(policies, ["nominal", "paper", "hip_bias"], range(5))
    work = jobs(tasks, batch=4, workers=2)
    flat = [t.key.id for j in work for t in j]
    assert sorted(flat) == sorted(t.key.id for t in tasks)  # every task exactly once
    multi = [j for j in work if len(j) > 1]
    assert multi and all(len(j) <= 4 for j in work)
    for j in multi:
        assert len({(t.spec.label, t.spec.param_hash) for t in j}) == 1
        assert j[0].spec.name in ("ctc", "aftc")
    assert all(len(j) == 1 for j in work if j[0].spec.name == factory)
    assert all(len(j) == 1 for j in jobs(tasks, batch=1))
    for bad in (0, 5000, 2.0, True):
        with pytest.raises(ValueError, match=r"batch must be an int in \[1, 4096\]"):
            jobs(tasks, batch=bad)  # type: ignore[arg-type]


def _lines(out: Path) -> list[str]:
    return sorted((out / RESULTS_FILE).read_text().splitlines())


def test_stored_lines_are_the_same_for_every_batch_size_and_worker_count(tmp_path) -> None:
    """The store's lines (metrics, metadata and checksums) do not depend on how the
    episodes were grouped or on the worker count."""
    policies = [PolicySpec("smc"), PolicySpec("aftc"), PolicySpec("pftc_oracle")]
    cards = [_card("nominal", 0.4), _card("knee_loe50", 0.5, onset=0.2)]
    runs = {}
    for batch, workers in ((1, 1), (64, 1), (3, 2)):
        out = tmp_path / f"b{batch}w{workers}"
        df = run_sweep(policies, cards, [0, 1], out, batch=batch, workers=workers,
                       trace_seeds=[1])
        assert len(df) == 12
        runs[(batch, workers)] = _lines(out)
    assert runs[(1, 1)] == runs[(64, 1)] == runs[(3, 2)]


def test_a_failing_batch_is_run_again_episode_by_episode(monkeypatch) -> None:
    tasks = tuple(plan([PolicySpec("ctc")], [_card("nominal", 0.2)], [0, 1]))

    def broken(*args: Any, **kwargs: Any) -> Any:
        raise RuntimeError("batch lost")

    monkeypatch.setattr(sweep_mod, "execute_batch", broken)
    out = run_job(tasks)
    assert [t for t, _ in out] == list(tasks)
    for task, result in out:
        want = execute(task.spec, task.scenario, task.key.seed, {})
        assert _same_metrics(want["metrics"], result["metrics"])


def test_batched_sweep_resumes_without_duplicates(tmp_path, monkeypatch) -> None:
    """An interrupted batched sweep (some episodes stored) reruns only the missing ones,
    together, and ends with the lines of an uninterrupted run."""
    policies = [PolicySpec("ctc")]
    cards = [_card("nominal", 0.3), _card("paper", 0.3, onset=0.1)]
    ref = tmp_path / "ref"
    run_sweep(policies, cards, range(3), ref)
    cut = tmp_path / "cut"
    run_sweep(policies, cards, [0], cut)
    seen: list[int] = []
    original = sweep_mod.execute_batch
    monkeypatch.setattr(sweep_mod, "execute_batch",
                        lambda spec, sc, seeds, *a: seen.append(len(seeds))
                        or original(spec, sc, seeds, *a))
    df = run_sweep(policies, cards, range(3), cut)
    assert seen == [4] and len(df) == 6
    assert _lines(cut) == _lines(ref)
    assert isinstance(df, pd.DataFrame)


def test_an_oracle_over_copies_refuses_bad_info_naming_the_key() -> None:
    venv = gym.make_vec("ExoFault-v0", num_envs=2, duration=0.05)
    oracle = controllers.make_vector("pftc_oracle", venv)
    assert oracle.uses_ground_truth
    with pytest.raises(ValueError, match=r"info lacks \['fault'\]\['torque_added'\]"):
        oracle.observe_info({"time": np.zeros(2)})
    bad = {"fault": {"torque_added": np.zeros(7), "active_actuator": np.zeros((2, 7), bool)}}
    with pytest.raises(ValueError, match=r"'torque_added'\] must have shape \(2, 7\)"):
        oracle.observe_info(bad)
    venv.close()
