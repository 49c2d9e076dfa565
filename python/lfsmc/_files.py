"""Every file lfsmc writes goes through here, so that nothing is ever half-written.

- :func:`atomic_write` writes to a temporary file in the target's folder (``.NAME.XXXX.tmp``),
  flushes and fsyncs it, renames it over the target and fsyncs the folder. Until the rename
  the previous file is untouched; a failure (a full disk, Ctrl-C, any exception) removes the
  temporary file and, for an ``OSError``, raises :class:`~lfsmc.errors.FileError` with one
  line naming the file and the reason. Two processes writing the same file each write their
  own temporary file: the last rename wins and the file is always one of theirs, complete.
  Only a SIGKILL or a power cut can leave a ``.NAME.XXXX.tmp`` behind (never the target).
- :class:`OutputLock` is an advisory lock (``fcntl.flock``) on ``NAME.lock`` next to an output,
  holding the holder's PID and host, so a second process on the same output is refused with
  one line that names the holder. The kernel releases it when the holder dies, however it
  dies; a lock file left by a killed process is reused.
- :func:`atomic_path` is the same for writers that take a file name, not a file object
  (ffmpeg, Pillow's GIF writer): a temporary path next to the target with the target's
  suffix (``.NAME.XXXX.tmp.SUFFIX``, so the writer picks the format from it), renamed over
  the target when the block ends without an exception, removed otherwise.
- :func:`checked_path` refuses a path that is not valid UTF-8 before anything is written.
"""

from __future__ import annotations

import contextlib
import datetime
import errno
import os
import secrets
import socket
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from .errors import FileError, OutputBusyError

try:  # pragma: no cover - fcntl is there on every POSIX system
    import fcntl
except ImportError:  # pragma: no cover - Windows: no lock (documented)
    fcntl = None  # type: ignore[assignment]

#: The suffix of the lock file next to an output (``RESULTS.parquet.lock``).
LOCK_SUFFIX = ".lock"


def show_path(path: str | os.PathLike) -> str:
    """A path for a message: one line, with bytes that are not UTF-8 as ``\\xNN``."""
    text = os.fsdecode(path)
    text = text.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
    return " ".join(text.split()) if text.strip() else repr(text)


def checked_path(path: str | os.PathLike, what: str) -> Path:
    """``path`` as a Path, refused (one line naming ``what``) when it is empty or not valid
    UTF-8 (such names cannot be written into the files' metadata nor shown)."""
    try:
        text = os.fsdecode(path)
    except TypeError:
        raise FileError(f"{what}: must be a path (got {type(path).__name__})") from None
    if not text:
        raise FileError(f"{what}: an empty path")
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise FileError(f"{what}: {show_path(text)}: the path is not valid UTF-8; use a UTF-8 name") from None
    return Path(text)


def fsync_folder(folder: str | os.PathLike) -> None:
    """Makes a folder's entries (a rename, a new file) durable; a no-op where the file system
    cannot."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _reason(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    return " ".join(str(exc).split()) or type(exc).__name__


def write_error(target: Path, exc: BaseException, existed: bool) -> FileError:
    """The one-line error of a failed write of ``target``."""
    kept = "the previous file is unchanged" if existed else "nothing was written"
    return FileError(f"{show_path(target)}: cannot write ({_reason(exc)}); {kept}")


def _discard(path: Path) -> None:
    with contextlib.suppress(OSError):
        path.unlink()


def _temporary(target: Path, suffix: str = "") -> tuple[int, Path]:
    """A new temporary file next to ``target`` (ending in ``suffix``), created with the
    default permissions."""
    for _ in range(100):
        tmp = target.with_name(f".{target.name}.{secrets.token_hex(4)}.tmp{suffix}")
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o666), tmp
        except FileExistsError:  # pragma: no cover - 32 random bits
            continue
    raise FileExistsError(errno.EEXIST, "no free temporary name", str(target))  # pragma: no cover


def _begin(path: str | os.PathLike, what: str, keep_suffix: bool) -> tuple[Path, bool, int, Path]:
    """The checked target, whether it existed, and a new temporary file next to it (with the
    target's suffix if ``keep_suffix``): what both atomic writers start from."""
    target = checked_path(path, what)
    existed = target.exists()
    if target.is_dir():
        raise FileError(f"{show_path(target)}: cannot write: is a folder")
    try:
        fd, tmp = _temporary(target, target.suffix if keep_suffix else "")
    except OSError as exc:
        raise write_error(target, exc, existed) from None
    return target, existed, fd, tmp


@contextlib.contextmanager
def _replacing(target: Path, tmp: Path, existed: bool) -> Iterator[None]:
    """``tmp`` replaces ``target`` when the block ends without an exception (the block has
    fsynced it), and is removed otherwise; an OSError becomes one FileError line."""
    try:
        yield
        os.replace(tmp, target)
    except BaseException as exc:
        _discard(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, FileError):
            raise write_error(target, exc, existed) from None
        raise
    fsync_folder(target.parent)


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, what: str = "out") -> Iterator[IO[bytes]]:
    """A binary file object whose content replaces ``path`` when the block ends without an
    exception (see the module's docstring); ``what`` names the path in a refusal."""
    target, existed, fd, tmp = _begin(path, what, keep_suffix=False)
    with _replacing(target, tmp, existed), os.fdopen(fd, "wb") as fh:
        yield fh
        fh.flush()
        os.fsync(fh.fileno())


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, what: str = "out") -> Iterator[Path]:
    """A temporary path next to ``path``, with its suffix, for a writer that takes a file
    name: the file written there is fsynced and replaces ``path`` when the block ends without
    an exception, and is removed otherwise (see the module's docstring). A writer that leaves
    no file there is an error: nothing is replaced."""
    target, existed, fd, tmp = _begin(path, what, keep_suffix=True)
    os.close(fd)
    with _replacing(target, tmp, existed):
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_bytes(path: str | os.PathLike, data: bytes, what: str = "out") -> None:
    """Writes ``data`` to ``path`` atomically."""
    with atomic_write(path, what) as fh:
        fh.write(data)


def write_text(path: str | os.PathLike, text: str, what: str = "out") -> None:
    """Writes ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"), what)


def make_folder(path: str | os.PathLike, what: str = "out") -> Path:
    """Creates a folder (and its parents) if needed; one line naming it when it cannot."""
    folder = checked_path(path, what)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise FileError(f"{show_path(folder)}: cannot create the folder: a file of that name exists") from None
    except OSError as exc:
        raise FileError(f"{show_path(folder)}: cannot create the folder ({_reason(exc)})") from None
    return folder


# ---------------------------------------------------------------------------- figures


def figure_format(path: str | os.PathLike, what: str = "--out") -> str:
    """The matplotlib format a figure's file name asks for (its suffix), or a refusal that
    lists the formats (matplotlib would otherwise pick one itself, or fail after drawing)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    formats = sorted(FigureCanvasAgg.get_supported_filetypes())
    suffix = Path(os.fsdecode(path)).suffix.lower().lstrip(".")
    if suffix not in formats:
        got = f'".{suffix}"' if suffix else "no suffix"
        raise FileError(
            f"{what}: {show_path(path)}: the figure's format comes from its suffix, one of "
            f"{', '.join('.' + f for f in formats)} (got {got})"
        )
    return suffix


def save_figure(fig: Any, path: str | os.PathLike, *, dpi: float, what: str = "--out") -> Path:
    """Saves a matplotlib figure atomically in the format of its suffix; returns the path."""
    fmt = figure_format(path, what)
    target = checked_path(path, what)
    with atomic_write(target, what) as fh:
        fig.savefig(fh, format=fmt, dpi=dpi)
    return target


def save_animation(anim: Any, path: str | os.PathLike, *, writer: Any, dpi: float, what: str = "--out") -> Path:
    """Saves a matplotlib animation with ``writer`` (a MovieWriter: Pillow's for .gif,
    ffmpeg's for .mp4) atomically (:func:`atomic_path`); returns the path."""
    target = checked_path(path, what)
    with atomic_path(target, what) as tmp:
        anim.save(os.fspath(tmp), writer=writer, dpi=dpi)
    return target


# ------------------------------------------------------------------------------- lock


def lock_path(target: str | os.PathLike) -> Path:
    """The lock file of an output: ``NAME.lock`` in the same folder."""
    target = Path(target)
    return target.with_name(target.name + LOCK_SUFFIX)


class OutputLock:
    """An exclusive advisory lock on an output (see the module's docstring); a context
    manager, or :meth:`acquire` / :meth:`release`."""

    def __init__(self, target: str | os.PathLike) -> None:
        self.target = Path(target)
        self.path = lock_path(self.target)
        self.fd: int | None = None

    def acquire(self) -> OutputLock:
        """Takes the lock, or raises OutputBusyError naming the process that holds it."""
        if fcntl is None or self.fd is not None:  # pragma: no cover - no locks on this system
            return self
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o666)
            except OSError as exc:
                raise FileError(f"{show_path(self.path)}: cannot create the lock file ({_reason(exc)})") from None
            try:
                same = self._lock(fd)
                if same:
                    self.fd = fd
            except BaseException:  # refused, or Ctrl-C: never keep a descriptor (or a lock) behind
                if self.fd is None:
                    os.close(fd)
                raise
            if same:
                break
            os.close(fd)  # pragma: no cover - a race with a releasing holder
        since = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
        note = f"pid {os.getpid()} on {socket.gethostname()} since {since}\n".encode()
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)
            os.pwrite(fd, note, 0)
        return self

    def _lock(self, fd: int) -> bool:
        """Locks ``fd``; whether it is still the file at the lock's path (see acquire)."""
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise OutputBusyError(
                    f"{show_path(self.target)}: is being written by another lfsmc process ({_holder(fd)}, "
                    f"lock file {show_path(self.path)}); wait for it to end, or stop it"
                ) from None
            raise FileError(f"{show_path(self.path)}: cannot lock ({_reason(exc)})") from None
        # the holder before us removes the file as it releases it: a lock on a removed
        # file locks nothing, so lock the file that is there now
        try:
            here, there = os.fstat(fd), os.stat(self.path)
        except OSError:
            return False
        return (here.st_dev, here.st_ino) == (there.st_dev, there.st_ino)

    def release(self) -> None:
        """Removes the lock file and releases the lock (both idempotent)."""
        if self.fd is None:
            return
        with contextlib.suppress(OSError):
            os.unlink(self.path)
        os.close(self.fd)
        self.fd = None

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def _holder(fd: int) -> str:
    """What a lock file says about its holder ("pid N on HOST since ...")."""
    try:
        text = os.pread(fd, 300, 0).decode("utf-8", "replace").strip()
    except OSError:  # pragma: no cover
        text = ""
    return " ".join(text.split()) or "a process that has not yet written its PID"
