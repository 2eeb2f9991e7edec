"""The result store: round trips, checksums, torn lines, locking; keys and specs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from exo_gym.benchmark.metrics import METRIC_NAMES
from exo_gym.benchmark.spec import EpisodeKey, PolicySpec, canonical_json, code_version
from exo_gym.benchmark.store import (
    RESULTS_FILE,
    ResultStore,
    decode_line,
    encode_line,
    load_results,
    load_trace,
    read_records,
)


def key(seed: int) -> EpisodeKey:
    return EpisodeKey("aftc", "p" * 16, "paper", "s" * 12, seed, "0.1.0+abc", "e" * 16)


def metrics(x: float) -> dict[str, float]:
    return {m: x + i for i, m in enumerate(METRIC_NAMES)} | {"fdi_delay_s": float("nan")}


def fill(tmp: Path, n: int) -> None:
    with ResultStore(tmp) as store:
        for s in range(n):
            store.write(key(s), metrics(float(s)), {"label": "aftc", "oracle": False})


def test_round_trip_keeps_values_and_nan(tmp_path: Path) -> None:
    fill(tmp_path, 3)
    df = load_results(tmp_path)
    assert list(df["seed"]) == [0, 1, 2]
    assert list(df.columns[:4]) == ["policy", "label", "scenario", "seed"]
    assert df["rmse_deg"].tolist() == [0.0, 1.0, 2.0]
    assert df["fdi_delay_s"].isna().all()
    assert {"param_hash", "scenario_hash", "code_version", "env_hash", "key_id"} <= set(df)
    # pandas reads the store file directly, too.
    raw = pd.read_json(tmp_path / RESULTS_FILE, lines=True)
    assert len(raw) == 3 and raw["rmse_deg"].tolist() == [0.0, 1.0, 2.0]


def test_checksum_detects_any_changed_field() -> None:
    line = encode_line({"key_id": "k", "rmse_deg": 1.25, "seed": 3})
    assert decode_line(line) == {"key_id": "k", "rmse_deg": 1.25, "seed": 3}
    assert decode_line(line.replace("1.25", "1.26")) is None
    assert decode_line(line[: len(line) // 2]) is None
    assert decode_line("not json\n") is None


def test_torn_last_line_is_detected_redone_and_repaired(tmp_path: Path) -> None:
    fill(tmp_path, 3)
    path = tmp_path / RESULTS_FILE
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 40])  # kill -9 mid-write of the last record
    records, bad = read_records(tmp_path)
    assert len(records) == 2 and bad == 1
    with ResultStore(tmp_path) as store:
        assert store.n_repaired == 1
        assert store.done(key(0)) and store.done(key(1)) and not store.done(key(2))
        store.write(key(2), metrics(2.0), {"label": "aftc", "oracle": False})
    records, bad = read_records(tmp_path)
    assert bad == 0 and len(records) == 3
    assert path.read_text().count("\n") == 3
    assert load_results(tmp_path).equals(_uninterrupted(tmp_path.parent / "ref"))


def _uninterrupted(out: Path) -> pd.DataFrame:
    fill(out, 3)
    return load_results(out)


def test_corrupt_middle_line_is_dropped_and_duplicates_ignored(tmp_path: Path) -> None:
    fill(tmp_path, 3)
    path = tmp_path / RESULTS_FILE
    lines = path.read_text().splitlines(keepends=True)
    rec = json.loads(lines[1])
    rec["rmse_deg"] = 99.0  # checksum no longer matches
    lines[1] = json.dumps(rec) + "\n"
    path.write_text("".join([*lines, lines[0]]))  # and a duplicate of the first line
    records, bad = read_records(tmp_path)
    assert bad == 2 and sorted(r["seed"] for r in records.values()) == [0, 2]


def test_second_writer_is_refused(tmp_path: Path) -> None:
    with ResultStore(tmp_path), pytest.raises(RuntimeError, match="another sweep"):
        ResultStore(tmp_path)
    with ResultStore(tmp_path):  # released on exit
        pass


def test_trace_round_trip_is_written_with_the_record(tmp_path: Path) -> None:
    trace = {"time": np.linspace(0, 1, 5), "q_true": np.ones((5, 7), np.float32)}
    with ResultStore(tmp_path) as store:
        rec = store.write(key(0), metrics(0.0), {"label": "aftc"}, trace)
    assert rec["trace"].endswith(".npz") and not list(tmp_path.rglob("*.tmp"))
    back = load_trace(tmp_path, load_results(tmp_path).iloc[0])
    assert back is not None
    np.testing.assert_array_equal(back["q_true"], trace["q_true"])


def test_param_hash_is_canonical_and_content_sensitive() -> None:
    a = PolicySpec("aftc", {"xi": 1.0, "gains": {"a": 1, "b": [1, 2]}})
    b = PolicySpec("aftc", {"gains": {"b": (1, 2), "a": 1}, "xi": 1.0})
    c = PolicySpec("aftc", {"xi": 1.5, "gains": {"a": 1, "b": [1, 2]}})
    assert a.param_hash == b.param_hash != c.param_hash
    assert PolicySpec("smc").label == "smc" and a.label.startswith("aftc[")
    assert canonical_json({"x": np.float64(0.5)}) == canonical_json({"x": 0.5})
    with pytest.raises(ValueError, match="cannot hash"):
        PolicySpec("aftc", {"f": object()})
    with pytest.raises(ValueError, match="not found"):
        _ = PolicySpec("sb3:/nonexistent/model.zip").param_hash


def test_sb3_param_hash_follows_the_model_file(tmp_path: Path) -> None:
    model = tmp_path / "m.zip"
    model.write_bytes(b"one")
    h1 = PolicySpec(f"sb3:{model}").param_hash
    model.write_bytes(b"two")
    assert PolicySpec(f"sb3:{model}").param_hash != h1


def test_policy_spec_parse_and_episode_key_identity() -> None:
    spec = PolicySpec.parse("pftc?xi3=5&adaptive=true&mode=fast")
    assert spec.name == "pftc" and spec.params == {"xi3": 5, "adaptive": True, "mode": "fast"}
    with pytest.raises(ValueError, match="key=value"):
        PolicySpec.parse("pftc?xi3")
    assert key(1).id == key(1).id != key(2).id
    assert code_version().startswith("0.") and "+" in code_version()


def test_records_without_a_later_metric_read_as_nan() -> None:
    from exo_gym.benchmark.metrics import METRIC_NAMES
    from exo_gym.benchmark.store import records_frame

    rec = {"policy": "p", "label": "p", "scenario": "s", "seed": 0, "key_id": "k"}
    rec.update({m: 1.0 for m in METRIC_NAMES[:-1]})
    df = records_frame([rec])
    assert list(df.columns[4:4 + len(METRIC_NAMES)]) == list(METRIC_NAMES)
    assert df[METRIC_NAMES[-1]].isna().all() and (df[METRIC_NAMES[0]] == 1.0).all()


@pytest.mark.parametrize("name", ["../../etc/passwd", "/etc/passwd", "traces/../../outside.npz",
                                  "traces/../../../etc/hostname"])
def test_a_trace_path_outside_its_store_is_refused(tmp_path: Path, name: str) -> None:
    store = tmp_path / "store"
    store.mkdir()
    # A file the path would reach if it were followed (the refusal must not depend on it).
    np.savez(tmp_path / "outside.npz", x=np.zeros(2))
    with pytest.raises(ValueError, match=r"trace .*outside the store"):
        load_trace(store, {"trace": name, "key_id": "k"})


def test_a_trace_path_through_a_symlink_out_of_the_store_is_refused(tmp_path: Path) -> None:
    store, elsewhere = tmp_path / "store", tmp_path / "elsewhere"
    store.mkdir()
    elsewhere.mkdir()
    np.savez(elsewhere / "t.npz", x=np.zeros(2))
    (store / "traces").symlink_to(elsewhere, target_is_directory=True)
    with pytest.raises(ValueError, match="outside the store"):
        load_trace(store, {"trace": "traces/t.npz"})
    # Inside the store, a missing file is simply no trace.
    (store / "traces").unlink()
    assert load_trace(store, {"trace": "traces/missing.npz"}) is None


def test_a_resume_that_repairs_the_store_says_so_one_line_per_repair(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    fill(tmp_path, 4)
    path = tmp_path / RESULTS_FILE
    lines = path.read_text().splitlines(keepends=True)
    tampered = json.loads(lines[1])
    tampered["rmse_deg"] = 0.0  # a better number, written by hand
    lines[1] = json.dumps(tampered, sort_keys=True, separators=(",", ":")) + "\n"
    torn = lines[3][: len(lines[3]) // 2]  # kill -9 mid-write
    path.write_text("".join([lines[0], lines[1], lines[2], lines[0], torn]))
    with caplog.at_level("WARNING", logger="exo_gym.benchmark.store"), ResultStore(tmp_path):
        pass
    said = [r.getMessage() for r in caplog.records if r.name == "exo_gym.benchmark.store"]
    assert len(said) == 3, said
    assert all(str(path) in m and "repaired" in m for m in said)
    assert "line 2: checksum mismatch" in said[0] and key(1).id in said[0]
    assert "line 4: duplicate" in said[1] and key(0).id in said[1]
    assert "line 5: torn" in said[2]
    # Repaired: a second open has nothing to say.
    caplog.clear()
    with caplog.at_level("WARNING", logger="exo_gym.benchmark.store"), ResultStore(tmp_path):
        pass
    assert not caplog.records


def test_an_intact_store_opens_silently(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    fill(tmp_path, 2)
    with caplog.at_level("DEBUG", logger="exo_gym.benchmark.store"), ResultStore(tmp_path):
        pass
    assert not caplog.records
