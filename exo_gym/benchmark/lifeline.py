"""A sweep's helper processes end with its driver, whatever ends the driver.

A local sweep runs on a ``ProcessPoolExecutor`` with the forkserver start method: the
driver starts a forkserver (and Python's resource tracker), the forkserver forks the
workers. A worker waits on the pool's queues, whose write ends the other workers hold
too, so it never sees the driver go; nor does the forkserver. Killing the driver alone
(``kill -9``) would leave them all running. Two lifelines end them within a second:

* The forkserver imports this module first (a preload module of
  :func:`exo_gym.benchmark.sweep.local_pool`). The driver names itself in the
  environment (:data:`DRIVER_ENV`) before the forkserver starts; when this module is
  imported in a direct child of that process, the child asks Linux to send it SIGKILL
  when its parent dies (``prctl(PR_SET_PDEATHSIG)``), or exits at once if the parent is
  already gone.
* Each worker, in its initializer (:func:`guard_worker`), asks for SIGKILL when its own
  parent (the forkserver) dies, and watches the driver's process from a daemon thread
  (every 0.2 s; the only lifeline where ``prctl`` does not exist).

The resource tracker ends by itself once every process holding its pipe is gone.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from typing import Final

DRIVER_ENV: Final[str] = "EXO_GYM_SWEEP_DRIVER"
"""Environment variable: ``"<pid>:<start time>"`` of the process that runs a local pool."""
POLL_S: Final[float] = 0.2
"""Interval (s) at which a worker's watchdog looks for the driver."""
_PR_SET_PDEATHSIG: Final[int] = 1


def start_time(pid: int) -> str | None:
    """The start time of process ``pid`` (clock ticks after boot, Linux ``/proc``), which
    tells a process from a later one with the same pid; None if there is no such process
    or no ``/proc``."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            stat = fh.read()
    except OSError:
        return None
    # Field 22; the command name (field 2) may hold spaces and parentheses.
    return stat.rsplit(")", 1)[1].split()[19]


def alive(pid: int, started: str | None) -> bool:
    """Whether process ``pid`` (started at ``started``, if known) still runs."""
    if started is not None and sys.platform.startswith("linux"):
        return start_time(pid) == started
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def driver_token() -> str:
    """``"<pid>:<start time>"`` of this process (the value of :data:`DRIVER_ENV`)."""
    pid = os.getpid()
    return f"{pid}:{start_time(pid) or ''}"


def _parse(token: str) -> tuple[int, str | None]:
    pid, _, started = token.partition(":")
    return int(pid), (started or None)


def die_with_parent() -> bool:
    """Have the kernel send this process SIGKILL when its parent dies.

    Returns
    -------
    bool
        True where ``prctl(PR_SET_PDEATHSIG)`` exists (Linux) and took effect.
    """
    if not sys.platform.startswith("linux"):
        return False
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return int(libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def _watch(pid: int, started: str | None) -> None:
    while alive(pid, started):
        time.sleep(POLL_S)
    os._exit(1)  # the driver is gone: nobody will collect this worker's results


def guard_worker(driver: str) -> None:
    """Tie a pool worker's life to its parent and to the driver ``driver``
    (:func:`driver_token` of the driver): called in the worker's initializer.

    Parameters
    ----------
    driver : str
        ``"<pid>:<start time>"`` of the driver process.
    """
    parent = os.getppid()
    die_with_parent()
    pid, started = _parse(driver)
    if os.getppid() != parent or not alive(pid, started):
        os._exit(1)  # parent or driver died before the lifeline was in place
    threading.Thread(target=_watch, args=(pid, started), daemon=True,
                     name="exo-gym-driver-watch").start()


def _guard_direct_child() -> None:
    """In a direct child of the driver named by :data:`DRIVER_ENV` (the forkserver):
    SIGKILL when the driver dies."""
    token = os.environ.get(DRIVER_ENV, "")
    if not token:
        return
    pid, started = _parse(token)
    if os.getppid() != pid or pid == os.getpid():
        return
    die_with_parent()
    if not alive(pid, started) or os.getppid() != pid:
        os._exit(1)


_guard_direct_child()
