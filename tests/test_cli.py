"""The command line: one-line errors before any work, version, plain help, safe defaults."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from exo_gym import cli
from exo_gym.benchmark import sweep
from exo_gym.benchmark.commands_leaderboard import committed_results_dir


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("argv, message", [
    (["bench", "--policy", "aftcc", "--scenario", "nominal"], "did you mean 'aftc'"),
    (["bench", "--policy", "aftc", "--scenario", "nominal", "--seeds", "0"], "--seeds"),
    (["bench", "--policy", "aftc?xi1=-3", "--scenario", "nominal"], "xi1 must be > 0"),
    (["bench", "--policy", "aftc?nope=1", "--scenario", "nominal"], "unknown AFTCParams"),
    (["bench", "--policy", "sb3:no/such/agent", "--scenario", "nominal"], "no/such/agent"),
    (["bench", "--policy", "ctc", "--scenario", "nominall"], "did you mean 'nominal'"),
    (["leaderboard", "--suite", "paperr", "--seeds", "1", "--out", "x"], "did you mean 'paper'"),
])  # fmt: skip
def test_bad_input_is_one_line_on_stderr_with_status_2_before_any_pool(
        capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
        argv: list[str], message: str) -> None:
    def no_pool(workers: int) -> None:
        raise AssertionError("a pool started before the input was checked")

    monkeypatch.setattr(sweep, "local_pool", no_pool)
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(capsys, *argv, "--workers", "2")
    assert code == 2
    assert err.count("\n") == 1 and err.startswith(f"exo-gym {argv[0]}: error: ")
    assert message in err
    assert "Traceback" not in err
    assert not (tmp_path / "results").exists() and not (tmp_path / "x").exists()


def test_debug_shows_the_traceback(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ValueError, match="did you mean"):
        cli.main(["bench", "--debug", "--policy", "aftcc", "--scenario", "nominal"])


def test_version_and_plain_help() -> None:
    exe = Path(sys.executable).with_name("exo-gym")
    version = subprocess.run([str(exe), "--version"], capture_output=True, text=True, check=True)
    assert version.stdout.startswith("exo-gym ") and version.stdout.split()[1][0].isdigit()
    text = subprocess.run([str(exe), "--help"], capture_output=True, text=True, check=True).stdout
    assert "``" not in text and ":func:" not in text and ":mod:" not in text
    assert "leaderboard" in text and "Examples" in text


def test_leaderboard_refuses_the_committed_results_without_force(
        capsys: pytest.CaptureFixture[str]) -> None:
    committed = committed_results_dir()
    if committed is None:
        pytest.skip("not a git checkout: there are no committed results to protect")
    code, _, err = run_cli(capsys, "leaderboard", "--seeds", "1", "--policy", "ctc",
                           "--out", str(committed / "contact"))
    assert code == 2 and "--force" in err


def test_a_policy_list_keeps_commas_inside_values() -> None:
    from exo_gym.benchmark.commands_bench import split_list

    assert split_list(["aftc,pftc?xi1=[1,2,3,4,5,6,7]", 'ctc?label="a,b",smc']) == [
        "aftc", "pftc?xi1=[1,2,3,4,5,6,7]", 'ctc?label="a,b"', "smc"]
