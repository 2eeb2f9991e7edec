"""A sweep's processes end with its driver: kill -9 the driver of a 2-worker sweep, and
its workers, forkserver and resource tracker are gone within seconds."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").is_file(),
                                reason="reads the process tree from /proc")

DRIVER = textwrap.dedent("""
    import sys
    from exo_gym.benchmark.spec import PolicySpec
    from exo_gym.benchmark.sweep import run_sweep

    run_sweep([PolicySpec("ctc")], ["nominal"], [0, 1, 2, 3], sys.argv[1], workers=2,
              batch=1, env_kwargs={"duration": 120.0})
""")


def _stat(pid: int) -> list[str] | None:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return [text.split(" ", 1)[0], *text.rsplit(")", 1)[1].split()]


def _running(pid: int, started: str) -> bool:
    """Whether ``pid`` is still the process that started at ``started`` and not a zombie
    (an ended process its new parent has not reaped yet)."""
    s = _stat(pid)
    return s is not None and s[20] == started and s[1] != "Z"


def _descendants(root: int) -> dict[int, str]:
    """pid -> start time of every descendant of ``root``."""
    children: dict[int, list[int]] = {}
    starts: dict[int, str] = {}
    for name in os.listdir("/proc"):
        if name.isdigit() and (s := _stat(int(name))) is not None:
            children.setdefault(int(s[2]), []).append(int(name))
            starts[int(name)] = s[20]
    out, todo = {}, [root]
    while todo:
        for child in children.get(todo.pop(), []):
            out[child] = starts[child]
            todo.append(child)
    return out


def test_killing_the_driver_ends_its_workers_forkserver_and_resource_tracker(
        tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    env.pop("EXO_GYM_SWEEP_DRIVER", None)
    driver = subprocess.Popen([sys.executable, "-c", DRIVER, str(tmp_path / "store")], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120.0
        tree: dict[int, str] = {}
        # Resource tracker, forkserver and two workers (the workers are the forkserver's).
        while time.monotonic() < deadline and driver.poll() is None:
            tree = _descendants(driver.pid)
            grandchildren = set(tree) - set(_descendants_direct(driver.pid))
            if len(tree) >= 4 and len(grandchildren) >= 2:
                break
            time.sleep(0.2)
        assert driver.poll() is None, driver.stderr.read().decode() if driver.stderr else ""
        assert len(tree) >= 4, tree
        time.sleep(1.0)  # the workers are in their episodes
        tree = _descendants(driver.pid)
        driver.send_signal(signal.SIGKILL)
        driver.wait(10)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 5.0:
            left = [p for p, started in tree.items() if _running(p, started)]
            if not left:
                break
            time.sleep(0.1)
        left = {p: Path(f"/proc/{p}/cmdline").read_bytes()[:80] for p, started in tree.items()
                if _running(p, started)}
        assert not left, f"still running 5 s after the driver's kill -9: {left}"
    finally:
        if driver.poll() is None:
            driver.kill()
        driver.wait(10)


def _descendants_direct(root: int) -> set[int]:
    return {int(n) for n in os.listdir("/proc")
            if n.isdigit() and (s := _stat(int(n))) is not None and int(s[2]) == root}
