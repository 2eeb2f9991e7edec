"""The results site (exo-gym site): its data, its trace encoding, and the page in a real
headless Chromium (Debian's chromium driven by Playwright; skipped, saying why, without
them). EXO_GYM_WRITE_PREVIEW=1 (make site) writes the committed site's screenshot to
results/site/preview.png."""

from __future__ import annotations

import base64
import functools
import http.server
import json
import os
import shutil
import threading
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from exo_gym.benchmark import site
from exo_gym.benchmark.leaderboard import write_leaderboard
from exo_gym.benchmark.metrics import DIRECTION, METRIC_NAMES
from exo_gym.benchmark.spec import PolicySpec
from exo_gym.benchmark.sweep import run_sweep
from exo_gym.cli import main

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
POLICIES = ("ctc", "smc", "aftc", "smc_oracle")
CLAIMS_MD = """# Claims

Paired differences over seeds.

| claim | scenario | difference | verdict |
|---|---|---|---|
| tracking | `knee_loe50` | -0.5 | holds |
| effort | `knee_loe50` | 2.5 | refuted |
"""


def read_js(path: Path) -> Any:
    """The JSON value a site data script assigns."""
    text = path.read_text(encoding="utf-8")
    return json.loads(text[text.index("= {") + 2:].rstrip().rstrip(";"))


def decode(trace: dict[str, Any]) -> dict[str, np.ndarray]:
    """Decode a packed trace as the page does (base64, inflate, int16 deltas)."""
    raw = zlib.decompress(base64.b64decode(trace["data"]))
    deltas = np.frombuffer(raw, dtype="<i2").reshape(len(trace["series"]), trace["n"])
    q = np.cumsum(deltas.astype(np.int64), axis=1)
    q = ((q + 32768) % 65536) - 32768  # int16 wrap-around
    out = {}
    for (name, offset, scale), row in zip(trace["series"], q, strict=True):
        out[name] = np.where(row == -32768, np.nan, offset + scale * row)
    return out


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small real store: four policies (one oracle) on ExoFault-v0, 0.2 s, two seeds,
    seed 0 traced; the leaderboard; a claims file; the same store copied as a second
    ground (a subdirectory with a leaderboard)."""
    root = tmp_path_factory.mktemp("results")
    df = run_sweep([PolicySpec.parse(p) for p in POLICIES], ["nominal", "knee_loe50"], [0, 1],
                   root, env_kwargs={"duration": 0.2}, trace_seeds=[0])
    prov = {"command": "exo-gym leaderboard --duration 0.2 (test)", "code_version":
            str(df["code_version"].iloc[0]), "suite": "test", "env_id": "ExoFault-v0",
            "policies": ", ".join(POLICIES)}
    write_leaderboard(df, root, prov, n_resamples=50)
    (root / "provenance.json").write_text(json.dumps(prov), encoding="utf-8")
    (root / "claims.md").write_text(CLAIMS_MD, encoding="utf-8")
    second = root / "contact"
    second.mkdir()
    for name in ("episodes.jsonl", "leaderboard.csv"):
        shutil.copyfile(root / name, second / name)
    shutil.copytree(root / "traces", second / "traces")
    (second / "provenance.json").write_text(json.dumps({**prov, "suite": "second"}),
                                            encoding="utf-8")
    return root


@pytest.fixture(scope="module")
def built(store: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("site") / "site"
    assert main(["site", "--from", str(store), "--out", str(out)]) == 0
    return out


# ---------- data and encoding ----------

def test_downsample_keeps_each_bucket_envelope_and_at_most_points() -> None:
    t = np.arange(10_000) * 1e-3
    y = np.column_stack([np.sin(2 * np.pi * t), np.zeros_like(t)])
    y[1234, 1], y[7777, 1] = 5.0, -3.0  # one-sample spikes survive min-max buckets
    y[5000:5200, 0] = np.nan
    td, yd = site.downsample(t, y, 250)
    assert td.shape == (250,) and yd.shape == (250, 2)
    assert np.all(np.diff(td) >= 0) and td[0] == t[0] and td[-1] == t[-1]
    assert np.nanmax(yd[:, 1]) == 5.0 and np.nanmin(yd[:, 1]) == -3.0
    assert np.nanmax(yd[:, 0]) == pytest.approx(1.0, abs=1e-6)
    assert np.nanmin(yd[:, 0]) == pytest.approx(-1.0, abs=1e-6)
    # A smooth signal: every kept point is a sample of it within its bucket (125 buckets of
    # 80 ms, slope at most 2 pi / s), placed at the bucket's first or last time.
    ok = np.isfinite(yd[:, 0])
    assert np.allclose(yd[ok, 0], np.sin(2 * np.pi * td[ok]), atol=2 * np.pi * 0.08)
    gap = (td >= 5.04) & (td <= 5.199)  # the buckets inside the gap
    assert gap.any() and np.isnan(yd[gap, 0]).all()  # a bucket without a value stays empty
    short_t, short_y = site.downsample(t[:100], y[:100], 250)  # fewer samples: all kept
    assert np.array_equal(short_t, t[:100]) and np.array_equal(short_y, y[:100])


def test_trace_encoding_round_trips_within_its_quantisation() -> None:
    n = 3000
    t = np.arange(1, n + 1) * 1e-3
    rng = np.random.default_rng(0)
    q = np.column_stack([0.3 * np.sin(t * k) for k in range(1, 8)])
    trace = {"time": t, "q_ref": q, "q_true": q + 1e-4 * rng.standard_normal(q.shape),
             "torque_command": 50 * rng.standard_normal((n, 7)),
             "fault.torque_added": np.zeros((n, 7)), "zmp": np.full(n, 0.05),
             "support": np.column_stack([np.zeros(n), np.full(n, 0.2)]),
             "diag.fault_detected": np.zeros((n, 7), dtype=bool)}
    trace["fault.torque_added"][1500:, 2] = -20.0
    trace["diag.fault_detected"][1600:2000, 2] = True
    enc = site.encode_trace(trace, 200)
    data = decode(enc)
    assert enc["n"] <= 200 and enc["n_samples"] == n
    for name, y in data.items():
        assert y.shape == (enc["n"],), name
    # Only the joint with a fault torque carries one; the ZMP is 50 mm behind the support's
    # centre (100 mm) and the support's half-length is 100 mm.
    assert [k for k in data if k.startswith("fault_true.")] == ["fault_true.knee_r"]
    assert np.allclose(data["zmp_rel"], -50.0, atol=1e-3)
    assert np.allclose(data["support_half"], 100.0, atol=1e-3)
    # The tracking error is its own series: precise to its own range (1e-4 rad), not the angle's.
    err = np.rad2deg(trace["q_true"] - trace["q_ref"])
    assert np.max(np.abs(data["err.knee_r"])) <= np.max(np.abs(err[:, 2])) * 1.01
    assert abs(data["time"][-1] - t[-1]) < 1e-3 and abs(data["time"][0] - t[0]) < 1e-3
    step = np.ptp(np.rad2deg(q[:, 3])) / (2 * site.LEVELS)
    td, yd = site.downsample(t, np.rad2deg(q[:, 3:4]), 200)
    assert np.max(np.abs(data["q_ref.ankle_r"] - yd[:, 0])) <= step
    # Flags are exact intervals, not downsampled.
    assert enc["detected"]["knee_r"] == [[pytest.approx(t[1600]), pytest.approx(t[1999])]]
    assert enc["detected"]["hip_r"] == []


def test_metric_units_are_the_documented_ones() -> None:
    table = {m["name"]: m for m in site.metric_table()}
    assert list(table) == list(METRIC_NAMES)
    for name, m in table.items():
        assert m["unit"], f"{name} has no unit"
        assert m["direction"] == DIRECTION[name]
    # The units of the metric table in exo_gym/benchmark/README.md.
    for name, unit in {"rmse_deg": "deg", "iae_deg_s": "deg s", "effort_rms_nm": "N m",
                       "energy_j": "J", "chattering_tv_nm_s": "N m/s", "interaction_peak_n": "N",
                       "zmp_margin_min_mm": "mm", "fell": "0/1", "time_to_fall_s": "s",
                       "chattering_hf": "1", "fault_est_rmse_nm": "N m"}.items():
        assert table[name]["unit"] == unit, name


def test_policy_families() -> None:
    assert [site.policy_family(p) for p in (
        "ctc", "smc_oracle", "pftc", "aftc_oracle", "sb3:baselines/agents/sac_pure",
        "my_ctrl.py:make", "pkg.mod:factory", "registered_law")] == [
        "ctc", "smc", "pftc", "aftc", "RL agents", "user policies", "user policies",
        "user policies"]


def test_claims_files_are_read_as_tables(tmp_path: Path) -> None:
    assert site.read_claims(tmp_path) == []  # no claims file yet: nothing to show
    (tmp_path / "claims.csv").write_text("claim,scenario,diff,low,high,verdict\n"
                                         "tracking,knee_loe50,-0.5,-0.7,-0.3,holds\n"
                                         "effort,knee_loe50,0.1,-0.2,0.4,not separable\n",
                                         encoding="utf-8")
    (tmp_path / "claims.md").write_text(CLAIMS_MD + "\n* one note\n  continued\n",
                                        encoding="utf-8")
    csv, md = site.read_claims(tmp_path)
    assert csv["columns"] == ["claim", "scenario", "diff", "low", "high", "verdict"]
    assert csv["rows"][1] == ["effort", "knee_loe50", 0.1, -0.2, 0.4, "not separable"]
    assert [b["type"] for b in md["blocks"]] == ["heading", "paragraph", "table", "item"]
    assert md["blocks"][2]["rows"][0] == ["tracking", "`knee_loe50`", "-0.5", "holds"]
    assert md["blocks"][3]["text"] == "one note continued"


def test_site_carries_tables_provenance_claims_and_traces(store: Path, built: Path) -> None:
    data = read_js(built / "data" / "results.js")
    assert [g["dir"] for g in data["grounds"]] == [store.as_posix(), (store / "contact").as_posix()]
    assert [g["suite"] for g in data["grounds"]] == ["test", "second"]
    g = data["grounds"][0]
    labels = {p["label"]: p for p in g["policies"]}
    assert set(labels) == set(POLICIES)
    assert labels["smc_oracle"]["oracle"] and not labels["aftc"]["oracle"]
    assert labels["smc_oracle"]["mean_rank"] is None and labels["ctc"]["mean_rank"] >= 1
    assert g["provenance"]["command"].startswith("exo-gym leaderboard")
    cell = g["summary"]["overall"]["ctc"]["rmse_deg"]
    assert cell[1] <= cell[0] <= cell[2] and cell[4] == 4  # mean inside its CI; 4 episodes
    assert set(g["walked"]["scenarios"]) == {"knee_loe50", "nominal"}
    assert g["walked"]["cells"]["ctc"]["nominal"]["n"] == 2
    table = next(b for b in g["claims"][0]["blocks"] if b["type"] == "table")
    assert table["columns"] == ["claim", "scenario", "difference", "verdict"]
    assert len(table["rows"]) == 2
    # One trace per policy and scenario (seed 0), each a data file of the site, <= 250 points.
    assert {(e["label"], e["scenario"], e["seed"]) for e in g["episodes"]} == {
        (p, s, 0) for p in POLICIES for s in ("nominal", "knee_loe50")}
    for e in g["episodes"]:
        tr = read_js(built / e["src"])
        assert tr["n"] <= site.DEFAULT_POINTS and tr["n_samples"] == 200
    # Self-contained: no address outside the site in the page or its own script.
    for name in ("index.html", "assets/site.js", "assets/site.css"):
        text = (built / name).read_text(encoding="utf-8")
        assert "http://" not in text and "https://" not in text and "//cdn" not in text, name
    assert (built / "assets" / "plotly.min.js").stat().st_size > 1e6
    size = sum(p.stat().st_size for p in built.rglob("*") if p.is_file())
    assert size < 8e6


def test_traces_kept_from_an_earlier_build_and_stale_ones_dropped(store: Path,
                                                                  tmp_path: Path) -> None:
    copy = tmp_path / "results"
    shutil.copytree(store, copy, ignore=shutil.ignore_patterns("contact"))
    out = tmp_path / "site"
    site.build_site(copy, out)
    files = sorted((out / "data" / "traces").rglob("*.js"))
    assert len(files) == 2 * len(POLICIES)
    shutil.rmtree(copy / "traces")  # traces are not committed; the site is
    stale = out / "data" / "traces" / "main" / "0000.js"
    stale.write_text("x", encoding="utf-8")
    site.build_site(copy, out)
    assert sorted((out / "data" / "traces").rglob("*.js")) == files
    g = read_js(out / "data" / "results.js")["grounds"][0]
    assert len(g["episodes"]) == len(files) and g["traces_missing"] == 0
    fresh = tmp_path / "fresh"
    site.build_site(copy, fresh)  # a new site without the store's traces has none
    g = read_js(fresh / "data" / "results.js")["grounds"][0]
    assert g["episodes"] == [] and g["traces_missing"] == len(files)


def test_bad_input_is_refused_before_writing(store: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ValueError, match=r"points must be an int in \[20, 500\]"):
        site.build_site(store, tmp_path / "a", points=10)
    with pytest.raises(ValueError, match=r"no leaderboard\.csv"):
        site.build_site(tmp_path, tmp_path / "b")
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine", encoding="utf-8")
    with pytest.raises(ValueError, match="not a site written by exo-gym site"):
        site.build_site(store, foreign)
    with pytest.raises(ValueError, match="must not be --from"):
        site.build_site(store, store)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
    assert main(["site", "--from", str(store), "--out", str(tmp_path / "c"), "--points",
                 "600"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("exo-gym site: error: points must be") and "\n" not in err


# ---------- the page in a real browser ----------

def _browser_or_skip() -> Any:
    if not CHROMIUM.is_file():
        pytest.skip(f"no browser: {CHROMIUM} is missing (apt-get install -y chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("no browser driver: the playwright package is missing (pip install "
                    "playwright)")
    return sync_playwright


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    sync_playwright = _browser_or_skip()
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()


class Page:
    """A page with every console error, page error and failed request recorded."""

    def __init__(self, browser: Any, url: str, width: int = 1366, height: int = 768) -> None:
        self.problems: list[str] = []
        self.page = browser.new_page(viewport={"width": width, "height": height})
        self.page.on("console", lambda m: m.type == "error" and self.problems.append(
            f"console: {m.text}"))
        self.page.on("pageerror", lambda e: self.problems.append(f"page error: {e}"))
        self.page.on("requestfailed", lambda r: self.problems.append(f"request: {r.url}"))
        self.page.goto(url)
        self.page.wait_for_selector("body[data-ready='1']", timeout=20_000)

    def column(self, metric: str) -> list[float]:
        cells = self.page.locator(f"#lb-table tbody td[data-metric='{metric}']")
        return [float(v) if v else float("nan")
                for v in cells.evaluate_all("cs => cs.map(c => c.dataset.value)")]

    def labels(self, table: str = "lb-table") -> list[str]:
        return self.page.locator(f"#{table} tbody tr").evaluate_all(
            "rs => rs.map(r => r.dataset.label || r.querySelector('th').textContent)")


@pytest.fixture()
def served(built: Path) -> Iterator[str]:
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(built))
    handler.log_message = lambda *a: None  # type: ignore[method-assign]
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}/index.html"
    server.shutdown()
    server.server_close()


def _check_loaded(p: Page) -> None:
    rows = p.labels()
    assert sorted(r.rstrip("\u2020") for r in rows) == sorted(POLICIES)
    oracle = p.page.locator("#lb-table tbody tr.oracle th").all_inner_texts()
    assert len(oracle) == 1 and oracle[0].replace("\n", "").startswith("smc_oracle\u2020")
    assert p.page.locator("#walked-table tbody tr").count() == len(POLICIES)
    assert p.page.locator("#claims-body table tbody tr").count() == 2
    assert p.page.locator("#provenance-body .card pre").count() == 3  # two grounds, the site
    assert "deg" in p.page.locator("#lb-table th[data-key='rmse_deg']").inner_text()


def test_page_loads_without_console_errors_from_file_and_http(browser: Any, built: Path,
                                                              served: str) -> None:
    for url in ((built / "index.html").as_uri(), served):
        p = Page(browser, url)
        _check_loaded(p)
        p.page.wait_for_selector("#trace-plots[data-episode] #plot-tracking .main-svg")
        assert p.problems == [], (url, p.problems)
        p.page.close()


def _sorted_as(values: list[float], direction: str) -> bool:
    finite = [v for v in values if np.isfinite(v)]
    tail = values[len(finite):]
    good = finite == sorted(finite, reverse=direction == "higher")
    return good and all(not np.isfinite(v) for v in tail)


def test_clicking_a_header_sorts_the_table_by_that_metric(browser: Any, built: Path) -> None:
    p = Page(browser, (built / "index.html").as_uri())
    p.page.select_option("#lb-group", "all")
    before = p.labels()
    changed = False
    for metric in ("rmse_deg", "effort_rms_nm", "zmp_margin_min_mm", "chattering_tv_nm_s"):
        header = p.page.locator(f"#lb-table th[data-key='{metric}']")
        header.click()
        values = p.column(metric)
        assert _sorted_as(values, DIRECTION[metric]), (metric, values)  # best first
        assert header.get_attribute("aria-sort") == ("ascending" if DIRECTION[metric] == "lower"
                                                    else "descending")
        changed |= p.labels() != before
        p.page.locator(f"#lb-table th[data-key='{metric}']").click()  # again: reversed
        back = p.column(metric)
        finite = [v for v in back if np.isfinite(v)]
        assert finite == sorted(finite, reverse=DIRECTION[metric] == "lower"), (metric, back)
    assert changed, "no metric's order differs from the leaderboard's"
    # Filters: a family off removes its rows, the oracles too.
    p.page.uncheck("#filters input[data-family='aftc']")
    assert "aftc" not in p.labels()
    p.page.uncheck("#show-oracles")
    assert "smc_oracle" not in p.labels() and len(p.labels()) == 2
    assert p.problems == []


def test_choosing_an_episode_draws_its_trace(browser: Any, built: Path, store: Path) -> None:
    p = Page(browser, (built / "index.html").as_uri())
    data = read_js(built / "data" / "results.js")
    for g in data["grounds"]:
        p.page.click(f"#ground-tabs button[data-ground='{g['id']}']")
        ep = next(e for e in g["episodes"] if e["label"] == "aftc" and e["scenario"] == "nominal")
        p.page.select_option("#tr-scenario", "nominal")
        p.page.select_option("#tr-policy", "aftc")
        p.page.select_option("#tr-joint", "hip_l")
        want = f"{g['id']}/{ep['key']}/hip_l"
        p.page.wait_for_selector(f"#trace-plots[data-episode='{want}']", timeout=20_000)
        for plot in ("tracking", "error", "torque", "zmp", "fault", "fdi"):
            assert p.page.locator(f"#plot-{plot} .main-svg").count() >= 1, plot
        lines = p.page.locator("#plot-tracking .scatterlayer .trace path.js-line")
        assert lines.count() == 2  # the reference and the true angle
        assert all(len(d or "") > 100 for d in lines.evaluate_all(
            "ps => ps.map(q => q.getAttribute('d'))"))
        assert p.page.locator("#plot-error .scatterlayer .trace").count() == 7
        # The page decodes the trace as the data file says (the Python decoder agrees).
        expect = decode(read_js(built / ep["src"]))
        got = p.page.evaluate(
            f"() => window.EXO_PAGE.decode(window.EXO_TRACES['{g['id']}/{ep['key']}'])"
            ".then(d => [d.series.time, d.series['q_true.hip_l']])")
        assert np.allclose(got[0], expect["time"])
        assert np.allclose(got[1], expect["q_ref.hip_l"] + expect["err.hip_l"])
        assert f"suite {g['suite']}," in p.page.locator("#lb-ground").inner_text()  # its tab
    # From the table: a policy's trace link shows its episode of the chosen scenario.
    p.page.select_option("#lb-scenario", "knee_loe50")
    p.page.click("#lb-table tr[data-label='ctc'] a.tr-link")
    ep = next(e for e in data["grounds"][-1]["episodes"]
              if e["label"] == "ctc" and e["scenario"] == "knee_loe50")
    p.page.wait_for_selector(f"#trace-plots[data-episode^='{data['grounds'][-1]['id']}/"
                             f"{ep['key']}/']", timeout=20_000)
    assert p.problems == []


def test_committed_site_preview(browser: Any, tmp_path: Path) -> None:
    """The site of the committed results/ (built into a temporary directory) loads without
    errors; its screenshot goes to results/site/preview.png with EXO_GYM_WRITE_PREVIEW=1."""
    out = tmp_path / "site"
    site.build_site(ROOT / "results", out)
    p = Page(browser, (out / "index.html").as_uri(), width=1366, height=900)
    assert p.page.locator("#ground-tabs button").count() == 1 + sum(
        1 for d in (ROOT / "results").iterdir() if (d / "leaderboard.csv").is_file())
    assert p.page.locator("#lb-table tbody tr").count() >= 7
    p.page.wait_for_timeout(300)
    target = (ROOT / "results" / "site" / "preview.png"
              if os.environ.get("EXO_GYM_WRITE_PREVIEW") == "1" else tmp_path / "preview.png")
    target.parent.mkdir(parents=True, exist_ok=True)
    p.page.screenshot(path=str(target))
    assert target.stat().st_size > 10_000
    assert p.problems == []


def test_committed_site_shows_the_committed_results(tmp_path: Path) -> None:
    """results/site is regenerated with the leaderboards: its tables and provenance are
    those of results/ now."""
    committed = ROOT / "results" / "site" / "data" / "results.js"
    if not committed.is_file():
        pytest.fail("results/site is missing: run exo-gym site --from results --out results/site")
    fresh = tmp_path / "site"
    site.build_site(ROOT / "results", fresh)
    now, was = (read_js(p)["grounds"] for p in (fresh / "data" / "results.js", committed))
    assert [g["id"] for g in now] == [g["id"] for g in was]
    for a, b in zip(now, was, strict=True):
        assert a["provenance"] == b["provenance"], a["id"]
        assert a["summary"] == b["summary"], a["id"]
