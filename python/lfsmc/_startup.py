"""The ``lfsmc`` command's first guard: SIGINT and SIGTERM recorded, not raised, while lfsmc
is imported (numpy, the extension: a few tenths of a second), so that the command exits with
its one line (:func:`lfsmc._signals.end_startup` hands the signal on).

It imports built-in modules only, and the package imports it first, so the guard is in place
a fraction of a millisecond after lfsmc's first line runs. What comes before that line (the
interpreter's own start-up, ``site``, finding the package) is Python's: a signal there ends
the process as Python ends it.
"""

import _signal
import sys

#: Every signal recorded during the start-up, in order.
received: list[int] = []

_state = {"guarding": False}


def is_cli_process() -> bool:
    """Whether this process is the ``lfsmc`` command (the console script, or ``python -m
    lfsmc.cli``), rather than a program that imports lfsmc."""
    main = sys.modules.get("__main__")
    script = (getattr(main, "__file__", None) or "").replace("\\", "/").rsplit("/", 1)[-1]
    if script in ("lfsmc", "lfsmc.exe", "lfsmc-script.py"):
        return True
    argv = list(getattr(sys, "orig_argv", sys.argv))
    return any(a == "-m" and argv[i + 1 : i + 2] == ["lfsmc.cli"] for i, a in enumerate(argv))


def record(signum: int, frame: object) -> None:
    """The start-up's handler: the signal is kept for the command to act on."""
    received.append(signum)


def guard() -> None:
    """In the ``lfsmc`` command: SIGINT (over Python's handler) and SIGTERM (over its
    default) recorded from now on, until :func:`lfsmc._signals.end_startup`."""
    if _state["guarding"] or not is_cli_process():
        return
    try:
        if _signal.getsignal(_signal.SIGINT) is _signal.default_int_handler:
            _signal.signal(_signal.SIGINT, record)
        if _signal.getsignal(_signal.SIGTERM) == _signal.SIG_DFL:
            _signal.signal(_signal.SIGTERM, record)
    except ValueError:  # pragma: no cover - not the main thread: nothing to guard
        return
    _state["guarding"] = True


def guarding() -> bool:
    """Whether :func:`guard` is in place."""
    return _state["guarding"]


def stop_guarding() -> None:
    _state["guarding"] = False
