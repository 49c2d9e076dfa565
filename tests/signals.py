"""Signals to lfsmc processes at moments that mean something: counted from the moment the
child's start-up guard (lfsmc._startup) is in place, which /proc/PID/status shows as SIGTERM
among the caught signals (Python itself catches SIGINT only). Before it, a signal is the
interpreter's, not lfsmc's (docs: README, "Every error is one line")."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

#: Where /proc says nothing (not Linux): wait this long instead [s].
FALLBACK_SECONDS = 0.5


def caught(pid: int) -> int:
    """The mask of the signals process ``pid`` catches (0 where /proc cannot say)."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("SigCgt:"):
                    return int(line.split()[1], 16)
    except OSError:
        pass
    return 0


def wait_for_guard(proc: subprocess.Popen, timeout: float = 60.0) -> float:
    """Waits until lfsmc's start-up guard of ``proc`` is in place (or it ended); returns
    time.monotonic() at that moment."""
    if not sys.platform.startswith("linux"):
        time.sleep(FALLBACK_SECONDS)
        return time.monotonic()
    deadline = time.monotonic() + timeout
    bit = 1 << (signal.SIGTERM - 1)
    while not caught(proc.pid) & bit and proc.poll() is None:
        if time.monotonic() > deadline:
            raise TimeoutError(f"pid {proc.pid}: lfsmc's guard not up in {timeout} s")
        time.sleep(0.0002)
    return time.monotonic()
