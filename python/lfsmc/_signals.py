"""Ctrl-C (SIGINT) and SIGTERM at safe points only.

Python raises KeyboardInterrupt at whatever line runs when SIGINT arrives: between the
engine's return and the write of its results, in the middle of a write, in the cleanup of
a failed write. Three tools keep that from losing or corrupting anything:

- :class:`DeferredInterrupt`: within it, the signal is recorded instead of raised (and a
  batch running in the engine is asked to stop at its next poll, ``_lfsmc.request_stop``);
  the code asks (``stop()``) and raises the interrupt itself where nothing is lost.
  :func:`held` is the same for a short critical section (a rename, a cleanup, the moves of
  a set of outputs into place): the signal is raised when the section ends. Both act only
  on the main thread and only over a handler that raises (Python's for SIGINT, the
  command's for SIGTERM): a program with its own handler keeps it.
- the command line's SIGTERM: in the ``lfsmc`` command SIGTERM raises :class:`Terminated`
  (a KeyboardInterrupt, so every cleanup that Ctrl-C runs runs for it too) and the command
  exits 143 with one line; in a program that imports lfsmc, SIGTERM keeps its default.
- the command line's start-up: a signal while lfsmc is being imported (numpy, the
  extension: a few tenths of a second) would print a traceback from whatever import ran.
  When the process is the ``lfsmc`` command, :mod:`lfsmc._startup` (imported first thing
  by the package) records it instead, and :func:`end_startup` (called first thing by
  ``cli.main``) hands it on: the command exits 130 (143) with its one line before doing
  anything.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType, TracebackType
from typing import Any

from . import _startup

#: The signals lfsmc turns into an orderly stop, and the exit code of each (128 + N, as a
#: shell reports a command killed by it).
SIGNALS = (signal.SIGINT, signal.SIGTERM)
EXIT_CODES: dict[int, int] = {signal.SIGINT: 130, signal.SIGTERM: 143}


class Terminated(KeyboardInterrupt):
    """SIGTERM in the ``lfsmc`` command (a KeyboardInterrupt: everything Ctrl-C cleans up,
    it cleans up too)."""


#: Every signal of :data:`SIGNALS` this process has received through lfsmc's handlers, in
#: order (the first one decides the exit code: an interrupted engine call reports only
#: that it was interrupted).
_received: list[int] = []


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    _received.append(signum)
    raise Terminated


def forget(keep: int | None = None) -> None:
    """Forgets the signals received so far (a command starts afresh), but ``keep``."""
    _received.clear()
    if keep is not None:
        _received.append(keep)


def interrupt_for(signum: int) -> KeyboardInterrupt:
    """The exception a signal stands for: Terminated for SIGTERM, KeyboardInterrupt else."""
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def first_signal(exc: BaseException | None = None) -> int:
    """The signal that stopped the process: the first one received, else the one ``exc``
    stands for (SIGINT for a plain KeyboardInterrupt)."""
    if _received:
        return _received[0]
    return signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT


def exit_code(exc: BaseException | None = None) -> int:
    """130 for Ctrl-C, 143 for SIGTERM (see :func:`first_signal`)."""
    return EXIT_CODES[first_signal(exc)]


def said(exc: BaseException | None = None) -> str:
    """How the one line names the stop: "interrupted" or "terminated"."""
    return "terminated" if first_signal(exc) == signal.SIGTERM else "interrupted"


def _raises(signum: int, handler: Any) -> bool:
    """Whether ``handler`` (the current one of ``signum``) raises where the signal lands."""
    if signum == signal.SIGINT:
        return handler is signal.default_int_handler
    return handler is _raise_terminated


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


class DeferredInterrupt:
    """A context in which SIGINT and SIGTERM set a flag (``stop()`` is then true) instead of
    raising. ``stop_engine`` (default True) also asks a batch running in the engine to stop."""

    def __init__(self, stop_engine: bool = True) -> None:
        self.requested = False
        self.signum: int | None = None
        self.stop_engine = stop_engine
        self._previous: dict[int, Any] = {}

    def _record(self, signum: int, frame: FrameType | None) -> None:
        _received.append(signum)
        if self.signum is None:
            self.signum = signum
        self.requested = True
        if self.stop_engine:
            from . import _lfsmc  # imported by now: the package imports it before any sweep

            _lfsmc.request_stop()  # a batch running now stops at its next poll

    def __call__(self) -> bool:
        """Whether a signal came (the engine's ``cancel``)."""
        return self.requested

    def check(self) -> None:
        """Raises the interrupt (KeyboardInterrupt, Terminated) if a signal came."""
        if self.requested:
            raise interrupt_for(self.signum if self.signum is not None else signal.SIGINT)

    def __enter__(self) -> DeferredInterrupt:
        if _main_thread():
            for signum in SIGNALS:
                handler = signal.getsignal(signum)
                if _raises(signum, handler):
                    self._previous[signum] = handler
                    signal.signal(signum, self._record)
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()


@contextlib.contextmanager
def held(raise_at_end: bool = True) -> Iterator[DeferredInterrupt]:
    """A critical section: a signal within it is raised when it ends (``raise_at_end``;
    False for a cleanup while another exception is on its way, which then goes on), unless
    the block raised (its exception goes on). Either way the signal counts for the exit
    code."""
    with DeferredInterrupt(stop_engine=False) as stop:
        yield stop
    if raise_at_end:
        stop.check()


# ---------------------------------------------------------------- the CLI's start-up

is_cli_process = _startup.is_cli_process


def end_startup() -> int | None:
    """The command's handlers from now on, in place of the start-up's
    (:mod:`lfsmc._startup`): Python's for SIGINT, :class:`Terminated` for SIGTERM, each
    where the signal was not ignored; returns the signal that came during the start-up, or
    None."""
    if not _main_thread():
        return None
    cli = is_cli_process()
    if signal.getsignal(signal.SIGINT) is _startup.record:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if cli and (
        signal.getsignal(signal.SIGTERM) is _startup.record or signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
    ):
        signal.signal(signal.SIGTERM, _raise_terminated)
    _startup.stop_guarding()
    first = _startup.received[0] if _startup.received else None
    _received.extend(_startup.received)
    _startup.received.clear()  # handed on once
    return first


def ignore_from_now_on() -> None:
    """The command has said everything (its exit code is set): a signal during the
    interpreter's shutdown must not print a traceback after it."""
    if _main_thread():
        for signum in SIGNALS:
            signal.signal(signum, signal.SIG_IGN)


def forget_unhandled_interrupt() -> None:
    """Clears CPython's record that a KeyboardInterrupt went unhandled, for a command that
    handled it (and set its exit code).

    CPython records a KeyboardInterrupt that leaves any code run from a string (``exec``
    or ``eval`` of a string: ``namedtuple``, scipy's and numpy's lazy imports do it) and, at
    exit, then ends the process by SIGINT in place of its exit code, even where the
    interrupt was caught further up. Running code from a string resets the record (CPython's
    ``run_eval_code_obj``, 3.11 to 3.13): a no-op ``exec`` clears it.
    """
    exec("pass", {})  # a constant: see the docstring
