"""Ctrl-C at safe points only.

Python raises KeyboardInterrupt at whatever line runs when SIGINT arrives: between the
engine's return and the write of its results, in the middle of a write. Two tools keep that
from losing or corrupting anything:

- :class:`DeferredInterrupt`: within it, SIGINT is recorded instead of raised (and a batch
  running in the engine is asked to stop at its next poll, ``_lfsmc.request_stop``); the
  code asks (``stop()``) and raises KeyboardInterrupt itself where nothing is lost. Only on the main thread and only
  over Python's default handler (a program with its own handler keeps it).
- the command line's start-up: a Ctrl-C while lfsmc is being imported (numpy, the extension:
  a few tenths of a second) would print a traceback from whatever import ran. When the
  process is the ``lfsmc`` command, :func:`guard_startup` (called first thing by the package)
  records it instead, and :func:`end_startup` (called first thing by ``cli.main``) hands it
  on: the command exits 130 with its one line before doing anything.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from types import FrameType, TracebackType


def _on_main_thread_with_default_handler() -> bool:
    return threading.current_thread() is threading.main_thread() and (
        signal.getsignal(signal.SIGINT) is signal.default_int_handler
    )


class DeferredInterrupt:
    """A context in which Ctrl-C sets a flag (``stop()`` is then true) instead of raising."""

    def __init__(self) -> None:
        self.requested = False
        self._installed = False

    def _record(self, signum: int, frame: FrameType | None) -> None:
        self.requested = True
        from . import _lfsmc  # imported by now: the package imports it before any sweep

        _lfsmc.request_stop()  # a batch running now stops at its next poll

    def __call__(self) -> bool:
        """Whether Ctrl-C came (the engine's ``cancel``)."""
        return self.requested

    def check(self) -> None:
        """Raises KeyboardInterrupt if Ctrl-C came."""
        if self.requested:
            raise KeyboardInterrupt

    def __enter__(self) -> DeferredInterrupt:
        if _on_main_thread_with_default_handler():
            signal.signal(signal.SIGINT, self._record)
            self._installed = True
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._installed:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            self._installed = False


# ---------------------------------------------------------------- the CLI's start-up

_startup = {"guarding": False, "signalled": False}


def is_cli_process() -> bool:
    """Whether this process is the ``lfsmc`` command (the console script, or ``python -m
    lfsmc.cli``), rather than a program that imports lfsmc."""
    main = sys.modules.get("__main__")
    script = os.path.basename(getattr(main, "__file__", None) or "")
    if script in ("lfsmc", "lfsmc.exe", "lfsmc-script.py"):
        return True
    argv = list(getattr(sys, "orig_argv", sys.argv))
    return any(a == "-m" and argv[i + 1 : i + 2] == ["lfsmc.cli"] for i, a in enumerate(argv))


def _startup_handler(signum: int, frame: FrameType | None) -> None:
    _startup["signalled"] = True


def guard_startup() -> None:
    """In the ``lfsmc`` command: record a Ctrl-C during the imports (see the module)."""
    if not _startup["guarding"] and is_cli_process() and _on_main_thread_with_default_handler():
        signal.signal(signal.SIGINT, _startup_handler)
        _startup["guarding"] = True


def end_startup() -> bool:
    """Puts Python's handler back; returns whether Ctrl-C came during the start-up."""
    if _startup["guarding"]:
        if signal.getsignal(signal.SIGINT) is _startup_handler:
            signal.signal(signal.SIGINT, signal.default_int_handler)
        _startup["guarding"] = False
    return _startup["signalled"]


def ignore_from_now_on() -> None:
    """The command has said everything (its exit code is set): a Ctrl-C during the
    interpreter's shutdown must not print a traceback after it."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
