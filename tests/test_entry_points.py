"""An installed package offers a policy through the exo_gym.policies entry-point group."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from test_identity import FACTORY

PYPROJECT = """
[build-system]
requires = ["setuptools"]
build-backend = "setuptools.build_meta"

[project]
name = "exo-gym-test-mypkg"
version = "0.0.1"

[project.entry-points."exo_gym.policies"]
mypd = "mypkg.pd:make"
"""

PD = FACTORY.replace('name = "my_pd"', 'name = "mypd"')
"""The identity tests' PD factory (``make(env, kp)``), named ``mypd``."""


def _install(src: Path, target: Path) -> None:
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-build-isolation",
                    "--no-deps", "--no-index", "--upgrade", "--target", str(target),
                    str(src)], check=True, capture_output=True, timeout=300)


def _bench(cwd: Path, site: Path) -> subprocess.CompletedProcess[str]:
    exe = Path(sys.executable).with_name("exo-gym")
    env = {**os.environ, "PYTHONPATH": str(site), "MUJOCO_GL": "egl"}
    return subprocess.run([str(exe), "bench", "--policy", "mypd", "--scenario", "nominal",
                           "--duration", "0.1", "--out", "store", "--no-progress"],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


@pytest.mark.skipif(importlib.util.find_spec("setuptools") is None,
                    reason="building the test package needs setuptools in the environment")
def test_an_installed_package_s_policy_runs_by_its_name(tmp_path: Path) -> None:
    src = tmp_path / "pkg"
    (src / "mypkg").mkdir(parents=True)
    (src / "pyproject.toml").write_text(textwrap.dedent(PYPROJECT))
    (src / "mypkg" / "__init__.py").write_text("")
    (src / "mypkg" / "pd.py").write_text(PD.format(kp=150.0))
    site = tmp_path / "site"
    _install(src, site)
    first = _bench(tmp_path, site)
    assert first.returncode == 0, first.stderr
    assert "mypd" in first.stdout and "1 episodes in store" in first.stdout
    # An edit of the installed package is a new result, not the stored one.
    (site / "mypkg" / "pd.py").write_text(PD.format(kp=40.0))
    second = _bench(tmp_path, site)
    assert second.returncode == 0, second.stderr
    assert "1 episodes in store" in second.stdout
    lines = (tmp_path / "store" / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 2
