"""The tutorial runs: ``docs/custom_controller.md``'s code, and the README points to it.

Every ```python block of the tutorial runs, in order, in one namespace (the block that
shows ``docs/examples/my_pd.py`` must be that file, character for character), and every
command of a ```bash block that starts with ``exo-gym`` runs through the venv's
``exo-gym``, both in a scratch directory holding a copy of ``docs/examples``. What each
command is said to produce is checked: the labels from the policy's ``name``, the best
parameters printed as a policy spec, the video's frames, the leaderboard's rows.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "custom_controller.md"
EXAMPLE = ROOT / "docs" / "examples" / "my_pd.py"
FENCE = re.compile(r"^```(\w*)\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)


def blocks(language: str) -> list[str]:
    """The fenced blocks of the tutorial in one language, in document order."""
    return [body for lang, body in FENCE.findall(DOC.read_text(encoding="utf-8"))
            if lang == language]


def commands() -> list[str]:
    """Every command line of the ```bash blocks that start with ``exo-gym``."""
    out = []
    for body in blocks("bash"):
        text = body.replace("\\\n", " ")
        lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
        if lines and lines[0].startswith("exo-gym"):
            out += [ln for ln in lines if not ln.startswith("#")]
    return out


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("tutorial")
    (root / "docs" / "examples").mkdir(parents=True)
    shutil.copy(EXAMPLE, root / "docs" / "examples" / EXAMPLE.name)
    return root


def test_the_tutorial_shows_the_example_file_as_it_is() -> None:
    shown = [b for b in blocks("python") if b.startswith('"""A joint PD controller')]
    assert shown == [EXAMPLE.read_text(encoding="utf-8")]


def test_the_tutorial_python_blocks_run(workdir: Path, monkeypatch: pytest.MonkeyPatch,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    from exo_gym import controllers

    monkeypatch.chdir(workdir)
    before = set(controllers.registered())
    namespace: dict[str, object] = {"__name__": "tutorial"}
    code = [b for b in blocks("python") if not b.startswith('"""A joint PD controller')]
    assert len(code) >= 4
    try:
        for i, body in enumerate(code):
            exec(compile(body, f"{DOC.name}, python block {i + 1}", "exec"), namespace)
    finally:
        for name in set(controllers.registered()) - before:
            controllers.unregister(name)
    out = capsys.readouterr().out
    assert "PDParams make_pd_vector" in out and "my_pd_bounds?kp=" in out


def _check_bench(workdir: Path, out: str) -> None:
    # Labels come from the policy's name, with a hash of the spec's parameters.
    assert re.search(r"^my_pd\s", out, re.MULTILINE) and "my_pd[" in out, out


def _check_tune(workdir: Path, out: str) -> None:
    assert "best: --policy 'docs/examples/my_pd.py:make_pd?kp=" in out, out


def _check_render(workdir: Path, out: str) -> None:
    import imageio.v2 as imageio

    # 0.4 s at 10 frames/s: the first frame, then one every 100 steps of the 400.
    assert len(imageio.mimread(workdir / "scratch" / "my_pd.gif")) == 5


def _check_leaderboard(workdir: Path, out: str) -> None:
    table = (workdir / "scratch" / "leaderboard" / "leaderboard.md").read_text(encoding="utf-8")
    assert "\n| aftc |" in table and "\n| my_pd |" in table


CHECKS: dict[str, Callable[[Path, str], None]] = {
    "bench": _check_bench, "tune": _check_tune, "render": _check_render,
    "leaderboard": _check_leaderboard,
}


@pytest.mark.parametrize("command", commands(), ids=lambda c: shlex.split(c)[1])
def test_the_tutorial_commands_run(workdir: Path, command: str) -> None:
    args = shlex.split(command)
    assert args[0] == "exo-gym" and args[1] in CHECKS
    exe = Path(sys.executable).with_name("exo-gym")
    proc = subprocess.run([str(exe), *args[1:]], cwd=workdir, capture_output=True, text=True,
                          env={**os.environ, "MUJOCO_GL": "egl"}, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    CHECKS[args[1]](workdir, proc.stdout)


def test_the_readme_points_to_the_tutorial() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    sections = re.findall(r"^## (.+)$", readme, re.MULTILINE)
    assert sections[0] == "Bring your own controller"  # right after the first usage example
    start = readme.index("## Bring your own controller")
    body = readme[start:readme.index("\n## ", start + 1)]
    assert "docs/custom_controller.md" in body
