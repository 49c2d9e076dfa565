"""Every file lfsmc writes or reads goes through here, so that nothing is ever half-written,
nothing outside the output a user named is touched, and no read blocks or runs away.

Writing:

- :func:`check_output` and :func:`check_output_folder` say, before any work, whether an
  output can be written: a file output that exists must be a regular file (a symbolic link,
  a FIFO, a device, a socket or a folder in its place is refused in one line: a link is
  never written through, a node is never replaced), a folder output must be a folder (a
  link to one is followed: the files are made inside it) or a new name in a folder that
  exists.
- :func:`atomic_write` writes to a temporary file in the target's folder (``.NAME.XXXX.tmp``,
  shortened with a hash where the name is too long for that: every sibling lfsmc makes
  fits NAME_MAX), flushes and fsyncs it, renames it over the target and fsyncs the folder.
  Until the rename the previous file is untouched; a failure (a full disk, Ctrl-C,
  SIGTERM, any exception) removes the temporary file, with signals held while it does, and,
  for an ``OSError``, raises :class:`~lfsmc.errors.FileError` with one line naming the file
  and the reason. Two processes writing the same file each write their own temporary file:
  the last rename wins and the file is always one of theirs, complete. Only a SIGKILL or a
  power cut can leave a ``.NAME.XXXX.tmp`` behind (never the target).
- :func:`written_together` holds back the renames of every write within it until the block
  ends without an exception, then makes them one after the other with signals held: a
  command's outputs (a tuned scenario and its report, a comparison's folder) are all new or
  all as they were.
- :func:`atomic_path` is the same for writers that take a file name, not a file object
  (ffmpeg, Pillow's GIF writer): a temporary path next to the target with the target's
  suffix (``.NAME.XXXX.tmp.SUFFIX``, so the writer picks the format from it), renamed over
  the target when the block ends without an exception, removed otherwise.
- :class:`OutputLock` is an advisory lock (``fcntl.flock``) on ``NAME.lock`` next to an output,
  holding the holder's PID and host, so a second process on the same output is refused with
  one line that names the holder. The lock file is created with ``O_EXCL | O_NOFOLLOW``:
  never through a link, never truncating a file that is there. One left by a process that
  died (the kernel released its lock) is taken over with a note naming it; anything else
  of that name (a link, a node, a file that is not an lfsmc lock) is refused in one line.
- :func:`checked_path` refuses a path that is not valid UTF-8 before anything is written.

Reading: :func:`open_regular` and :func:`read_regular` open a file without blocking and
refuse, in one line, anything but a regular file (a FIFO would hang the reader for ever, a
device would never end), optionally above a size.
"""

from __future__ import annotations

import contextlib
import contextvars
import datetime
import errno
import hashlib
import os
import re
import secrets
import shutil
import socket
import stat
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from ._signals import held
from .errors import FileError, OutputBusyError

try:  # pragma: no cover - fcntl is there on every POSIX system
    import fcntl
except ImportError:  # pragma: no cover - Windows: no lock (documented)
    fcntl = None  # type: ignore[assignment]

#: The suffix of the lock file next to an output (``RESULTS.parquet.lock``).
LOCK_SUFFIX = ".lock"

#: The longest tag lfsmc puts after an output's hidden name (``.NAME.TAG``: a temporary
#: file's ``XXXXXXXX.tmp.mp4``, a sweep's ``parts.trash-XXXXXXXX``) [bytes].
SIBLING_TAG_BYTES = 32

#: NAME_MAX where the file system does not say (POSIX file systems: 255 bytes).
DEFAULT_NAME_MAX = 255

_O_CLOEXEC = getattr(os, "O_CLOEXEC", 0)
_O_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_O_NONBLOCK = getattr(os, "O_NONBLOCK", 0)


def show_path(path: str | os.PathLike[str]) -> str:
    """A path for a message: one line, with bytes that are not UTF-8 as ``\\xNN``."""
    text = os.fsdecode(path)
    text = text.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
    return " ".join(text.split()) if text.strip() else repr(text)


def checked_path(path: str | os.PathLike[str], what: str) -> Path:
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


def fsync_folder(folder: str | os.PathLike[str]) -> None:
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


# ------------------------------------------------------------------- names beside an output


def name_max(folder: str | os.PathLike[str]) -> int:
    """The longest file name [bytes] the folder's file system takes."""
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return DEFAULT_NAME_MAX


def fit_name(name: str, extra: int, folder: str | os.PathLike[str]) -> str:
    """``name``, or, where ``extra`` more bytes would not fit NAME_MAX, its first bytes and
    ``~`` and 8 hex digits of its SHA-256 (distinct names stay distinct)."""
    limit = name_max(folder) - extra
    raw = name.encode("utf-8", "surrogateescape")
    if len(raw) <= limit:
        return name
    digest = hashlib.sha256(raw).hexdigest()[:8]
    keep = raw[: max(1, limit - 9)].decode("utf-8", "ignore")  # never half a character
    return f"{keep}~{digest}"


def beside(target: str | os.PathLike[str], suffix: str) -> Path:
    """A visible companion of an output: ``NAME + suffix`` in its folder (``.lock``,
    ``.parts``, ``.checkpoint``), its name shortened to fit (:func:`fit_name`)."""
    target = Path(target)
    return target.with_name(fit_name(target.name, len(suffix.encode()), target.parent) + suffix)


def hidden_prefix(target: str | os.PathLike[str]) -> str:
    """The start of the name of every hidden sibling of an output, ``.NAME.``, with NAME
    shortened so that a tag of :data:`SIBLING_TAG_BYTES` after it fits NAME_MAX."""
    target = Path(target)
    return f".{fit_name(target.name, SIBLING_TAG_BYTES + 2, target.parent)}."


def hidden_sibling(target: str | os.PathLike[str], tag: str) -> Path:
    """A hidden name next to an output for work in progress: ``.NAME.TAG``."""
    if len(tag.encode()) > SIBLING_TAG_BYTES:  # pragma: no cover - lfsmc's own tags are short
        raise ValueError(f"tag: at most {SIBLING_TAG_BYTES} bytes (got {tag!r})")
    target = Path(target)
    return target.with_name(hidden_prefix(target) + tag)


# ---------------------------------------------------------------------- what is there


def _kind(mode: int) -> str:
    """What a file of this mode is, for a message."""
    for test, name in (
        (stat.S_ISLNK, "a symbolic link"),
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "not a regular file"  # pragma: no cover - a door, a whiteout


def check_output(path: str | os.PathLike[str], what: str = "out") -> bool:
    """Whether the file output ``path`` exists; refused (one line naming ``what``) where it
    is anything but a regular file or a new name in a folder that exists (a link is never
    written through: name its target; a FIFO or a device is never replaced)."""
    target = checked_path(path, what)
    existed = _existing(target, what)
    if not existed and not target.parent.is_dir():
        raise FileError(f"{what}: {show_path(target)}: no such folder {show_path(target.parent)!r}")
    return existed


def _existing(target: Path, what: str) -> bool:
    """Whether ``target`` exists as a regular file; refused where it is anything else."""
    try:
        st = os.lstat(target)
    except (FileNotFoundError, NotADirectoryError):
        return False
    except OSError as exc:
        raise FileError(f"{what}: {show_path(target)}: cannot use ({_reason(exc)})") from None
    if stat.S_ISREG(st.st_mode):
        return True
    if stat.S_ISDIR(st.st_mode):
        raise FileError(f"{show_path(target)}: cannot write: is a folder")
    if stat.S_ISLNK(st.st_mode):
        try:
            to = show_path(os.readlink(target))
        except OSError:  # pragma: no cover - removed meanwhile
            to = "?"
        raise FileError(
            f"{what}: {show_path(target)}: is a symbolic link (to {to}): lfsmc never writes through a "
            "link; name the file itself"
        )
    raise FileError(
        f"{what}: {show_path(target)}: is {_kind(st.st_mode)}, not a regular file: lfsmc writes only "
        "regular files (it never replaces a node)"
    )


def check_output_folder(path: str | os.PathLike[str], what: str = "out") -> Path:
    """The folder output ``path``, refused (one line naming ``what``) where it exists and is
    not a folder (a link to a folder is followed), or is new and its parent does not exist."""
    folder = checked_path(path, what)
    if folder.is_dir():
        return folder
    if folder.exists() or folder.is_symlink():
        kind = _kind(os.lstat(folder).st_mode) if folder.is_symlink() else "a file"
        raise FileError(f"{what}: {show_path(folder)}: is {kind}, not a folder (give the folder to write into)")
    if not folder.parent.is_dir():
        raise FileError(f"{what}: {show_path(folder)}: no such folder {show_path(folder.parent)!r}")
    return folder


class NotARegularFile(OSError):
    """A reader was pointed at a FIFO, a device, a socket or a folder."""


def open_regular(path: str | os.PathLike[str], limit: int | None = None) -> IO[bytes]:
    """A binary file object of the regular file ``path``, opened without blocking (a FIFO
    is refused, never waited on); raises NotARegularFile (an OSError whose ``strerror`` says
    what it is) for anything else, or for a file of more than ``limit`` bytes."""
    fd = os.open(path, os.O_RDONLY | _O_NONBLOCK | _O_CLOEXEC)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise NotARegularFile(errno.EINVAL, f"is {_kind(st.st_mode)}, not a regular file", os.fsdecode(path))
        if limit is not None and st.st_size > limit:
            raise NotARegularFile(
                errno.EFBIG, f"{st.st_size} bytes, more than the {limit} such a file may have", os.fsdecode(path)
            )
        if _O_NONBLOCK and fcntl is not None:
            fcntl.fcntl(fd, fcntl.F_SETFL, fcntl.fcntl(fd, fcntl.F_GETFL) & ~_O_NONBLOCK)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_regular(path: str | os.PathLike[str], limit: int | None = None) -> bytes:
    """The bytes of the regular file ``path`` (see :func:`open_regular`)."""
    with open_regular(path, limit) as fh:
        data = fh.read() if limit is None else fh.read(limit + 1)
    if limit is not None and len(data) > limit:  # it grew since fstat
        raise NotARegularFile(errno.EFBIG, f"more than the {limit} bytes such a file may have", os.fsdecode(path))
    return data


# ------------------------------------------------------------------------ atomic writes


def _temporary(target: Path, suffix: str = "") -> tuple[int, Path]:
    """A new temporary file next to ``target`` (ending in ``suffix``), created with the
    default permissions (``O_EXCL``: never through a link, never over a file)."""
    for _ in range(100):
        tmp = hidden_sibling(target, f"{secrets.token_hex(4)}.tmp{suffix[:16]}")
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _O_NOFOLLOW | _O_CLOEXEC, 0o666), tmp
        except FileExistsError:  # pragma: no cover - 32 random bits
            continue
    raise FileExistsError(errno.EEXIST, "no free temporary name", str(target))  # pragma: no cover


def _begin(path: str | os.PathLike[str], what: str, keep_suffix: bool) -> tuple[Path, bool, int, Path]:
    """The checked target, whether it existed, and a new temporary file next to it (with the
    target's suffix if ``keep_suffix``): what both atomic writers start from."""
    target = checked_path(path, what)
    existed = _existing(target, what)
    with held(raise_at_end=False) as stop:  # a signal now must not leave the new temporary file behind
        try:
            fd, tmp = _temporary(target, target.suffix if keep_suffix else "")
        except OSError as exc:
            raise write_error(target, exc, existed) from None
        if stop():
            os.close(fd)
            _discard(tmp)
    stop.check()
    return target, existed, fd, tmp


class OutputSet:
    """The writes of a :func:`written_together` block: their temporary files, moved into
    place by :meth:`commit`, removed by :meth:`discard` (with the folders the block made)."""

    def __init__(self) -> None:
        self.moves: list[tuple[Path, Path, bool]] = []
        self.folders: list[Path] = []

    def commit(self, then: Callable[[], None] | None = None) -> None:
        """Every temporary file renamed over its target, in order, then ``then()`` (what
        must follow the renames without a gap), signals held throughout."""
        with held():
            for i, (tmp, target, existed) in enumerate(self.moves):
                try:
                    _existing(target, "out")  # what is there now: never replace a node or a link
                    os.replace(tmp, target)
                except OSError as exc:
                    self.moves = self.moves[i:]
                    self.discard()
                    raise write_error(target, exc, existed) from None
            for folder in dict.fromkeys(target.parent for _, target, _ in self.moves):
                fsync_folder(folder)
            self.moves, self.folders = [], []
            if then is not None:
                then()

    def discard(self) -> None:
        """The temporary files removed, and the folders made for them where still empty."""
        with held(raise_at_end=False):
            for tmp, _, _ in self.moves:
                _discard(tmp)
            for folder in reversed(self.folders):
                with contextlib.suppress(OSError):
                    folder.rmdir()
            self.moves, self.folders = [], []


_together: contextvars.ContextVar[OutputSet | None] = contextvars.ContextVar("lfsmc_outputs", default=None)


@contextlib.contextmanager
def written_together(then: Callable[[], None] | None = None) -> Iterator[OutputSet]:
    """Every atomic write within the block is held back: its temporary file is written and
    fsynced, and all of them replace their targets when the block ends without an
    exception (:meth:`OutputSet.commit`); on an exception (Ctrl-C, SIGTERM, a full disk)
    none does, and every one is removed. The previous files are all as they were, or all
    replaced. ``then`` runs right after the renames, signals still held."""
    outputs = OutputSet()
    token = _together.set(outputs)
    try:
        yield outputs
    except BaseException:
        _together.reset(token)
        outputs.discard()
        raise
    _together.reset(token)
    outputs.commit(then)


@contextlib.contextmanager
def _replacing(target: Path, tmp: Path, existed: bool) -> Iterator[None]:
    """``tmp`` replaces ``target`` when the block ends without an exception (the block has
    fsynced it), and is removed otherwise; an OSError becomes one FileError line. Within
    :func:`written_together`, the rename waits for the end of that block."""
    together = _together.get()
    try:
        yield
        if together is not None:
            together.moves.append((tmp, target, existed))
            return
        with held():
            _existing(target, "out")  # what is there now: never replace a node or a link
            os.replace(tmp, target)
    except BaseException as exc:
        with held(raise_at_end=False):  # a second Ctrl-C must not stop the cleanup
            _discard(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, FileError):
            raise write_error(target, exc, existed) from None
        raise
    fsync_folder(target.parent)


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], what: str = "out") -> Iterator[IO[bytes]]:
    """A binary file object whose content replaces ``path`` when the block ends without an
    exception (see the module's docstring); ``what`` names the path in a refusal."""
    target, existed, fd, tmp = _begin(path, what, keep_suffix=False)
    with _replacing(target, tmp, existed), os.fdopen(fd, "wb") as fh:
        yield fh
        fh.flush()
        os.fsync(fh.fileno())


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], what: str = "out") -> Iterator[Path]:
    """A temporary path next to ``path``, with its suffix, for a writer that takes a file
    name: the file written there is fsynced and replaces ``path`` when the block ends without
    an exception, and is removed otherwise (see the module's docstring). A writer that leaves
    no file there is an error: nothing is replaced."""
    target, existed, fd, tmp = _begin(path, what, keep_suffix=True)
    os.close(fd)
    with _replacing(target, tmp, existed):
        yield tmp
        fd = os.open(tmp, os.O_RDONLY | _O_NOFOLLOW)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_bytes(path: str | os.PathLike[str], data: bytes, what: str = "out") -> None:
    """Writes ``data`` to ``path`` atomically."""
    with atomic_write(path, what) as fh:
        fh.write(data)


def write_text(path: str | os.PathLike[str], text: str, what: str = "out") -> None:
    """Writes ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"), what)


def make_folder(path: str | os.PathLike[str], what: str = "out") -> Path:
    """Creates a folder (and its parents) if needed; one line naming it when it cannot.
    Within :func:`written_together`, the folders it made are removed again (when empty)
    if the block fails."""
    folder = checked_path(path, what)
    missing = []
    probe = folder
    while not probe.is_dir() and probe != probe.parent:
        missing.append(probe)
        probe = probe.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise FileError(f"{show_path(folder)}: cannot create the folder: a file of that name exists") from None
    except OSError as exc:
        raise FileError(f"{show_path(folder)}: cannot create the folder ({_reason(exc)})") from None
    together = _together.get()
    if together is not None:
        together.folders.extend(reversed(missing))
    return folder


# ------------------------------------------------------------ work folders


def create_whole(folder: Path, files: dict[str, bytes], aside: Path) -> None:
    """A new folder holding ``files`` (name: bytes), made under the hidden name ``aside``
    beside it and renamed: it never appears without them."""
    try:
        aside.mkdir()
        for name, data in files.items():
            write_bytes(aside / name, data)
        with held():
            os.rename(aside, folder)
    except BaseException as exc:
        shutil.rmtree(aside, ignore_errors=True)
        if isinstance(exc, OSError) and not isinstance(exc, FileError):
            raise write_error(folder, exc, False) from None
        raise
    fsync_folder(folder.parent)


def retire_folder(folder: Path, trash: Path, complete: Path) -> None:
    """Renames ``folder`` to the hidden name ``trash`` in one step (never half a folder under
    its name), for removal later; the output ``complete`` names in a refusal."""
    try:
        os.rename(folder, trash)
    except OSError as exc:
        raise FileError(
            f"{show_path(folder)}: cannot remove ({exc.strerror}); {show_path(complete)} is complete"
        ) from None
    fsync_folder(folder.parent)


# ---------------------------------------------------------------------------- figures


def figure_format(path: str | os.PathLike[str], what: str = "--out") -> str:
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


def save_figure(fig: Any, path: str | os.PathLike[str], *, dpi: float, what: str = "--out") -> Path:
    """Saves a matplotlib figure atomically in the format of its suffix; returns the path."""
    fmt = figure_format(path, what)
    target = checked_path(path, what)
    with atomic_write(target, what) as fh, held():  # matplotlib's drawing turns a Ctrl-C inside it into errors
        fig.savefig(fh, format=fmt, dpi=dpi)
    return target


def save_animation(anim: Any, path: str | os.PathLike[str], *, writer: Any, dpi: float, what: str = "--out") -> Path:
    """Saves a matplotlib animation with ``writer`` (a MovieWriter: Pillow's for .gif,
    ffmpeg's for .mp4) atomically (:func:`atomic_path`); returns the path."""
    target = checked_path(path, what)
    with atomic_path(target, what) as tmp:
        anim.save(os.fspath(tmp), writer=writer, dpi=dpi)
    return target


# ------------------------------------------------------------------------------- lock


def lock_path(target: str | os.PathLike[str]) -> Path:
    """The lock file of an output: ``NAME.lock`` in the same folder (:func:`beside`)."""
    return beside(target, LOCK_SUFFIX)


#: What an lfsmc lock file holds (an empty one: its holder died before writing it).
_LOCK_NOTE = re.compile(r"(pid [0-9]+ on \S* since [^\n]*\n?)?")


def _say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


class OutputLock:
    """An exclusive advisory lock on an output (see the module's docstring); a context
    manager, or :meth:`acquire` / :meth:`release`. ``notify`` gets the one-line note about a
    lock taken over from a process that died (default: printed on stderr)."""

    def __init__(self, target: str | os.PathLike[str], notify: Callable[[str], None] | None = None) -> None:
        self.target = Path(target)
        self.path = lock_path(self.target)
        self.notify = notify or _say
        self.fd: int | None = None

    def acquire(self) -> OutputLock:
        """Takes the lock, or raises OutputBusyError naming the process that holds it, or
        FileError where something else has the lock file's name."""
        if fcntl is None or self.fd is not None:  # pragma: no cover - no locks on this system
            return self
        with held(raise_at_end=False) as stop:  # a signal now must leave neither a descriptor nor a lock file
            while True:
                fd, created = self._open()
                try:
                    same = self._lock(fd)
                    if same and not created:
                        self._take_over(fd)
                except BaseException:  # refused: never keep a descriptor (or a lock) behind
                    os.close(fd)
                    raise
                if same:
                    break
                os.close(fd)  # pragma: no cover - a race with a releasing holder
            self.fd = fd
            if stop():
                self.release()
        stop.check()
        since = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
        note = f"pid {os.getpid()} on {socket.gethostname()} since {since}\n".encode()
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)  # a regular file of one link, lfsmc's own (checked above)
            os.pwrite(fd, note, 0)
        return self

    def _open(self) -> tuple[int, bool]:
        """A descriptor of the lock file and whether this call created it: created with
        O_EXCL | O_NOFOLLOW, or, where one is there, opened without following a link once
        it is known to be a regular file of one link."""
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL | _O_NOFOLLOW | _O_CLOEXEC, 0o666)
                return fd, True
            except FileExistsError:
                pass
            except OSError as exc:
                raise FileError(f"{show_path(self.path)}: cannot create the lock file ({_reason(exc)})") from None
            try:
                st = os.lstat(self.path)
                if not stat.S_ISREG(st.st_mode) or st.st_nlink != 1:
                    raise self._foreign(
                        _kind(st.st_mode) if not stat.S_ISREG(st.st_mode) else f"a file of {st.st_nlink} links"
                    )
                fd = os.open(self.path, os.O_RDWR | _O_NOFOLLOW | _O_NONBLOCK | _O_CLOEXEC)
            except FileNotFoundError:
                continue  # its holder removed it meanwhile: create it
            except OSError as exc:
                if isinstance(exc, FileError):
                    raise
                if exc.errno == errno.ELOOP:  # a link put there since the lstat
                    raise self._foreign("a symbolic link") from None
                raise FileError(f"{show_path(self.path)}: cannot open the lock file ({_reason(exc)})") from None
            here = os.fstat(fd)
            if (here.st_dev, here.st_ino) != (st.st_dev, st.st_ino) or not stat.S_ISREG(here.st_mode):
                os.close(fd)  # pragma: no cover - replaced between the lstat and the open
                continue
            return fd, False

    def _foreign(self, kind: str) -> FileError:
        return FileError(
            f"{show_path(self.path)}: is {kind}, not an lfsmc lock file: lfsmc never writes through it; remove it "
            f"if no lfsmc process writes {show_path(self.target)}"
        )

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
            here, there = os.fstat(fd), os.lstat(self.path)
        except OSError:
            return False
        return (here.st_dev, here.st_ino) == (there.st_dev, there.st_ino)

    def _take_over(self, fd: int) -> None:
        """A lock file that nobody holds: one an lfsmc process left when it died is taken
        over (with a note); anything else is refused."""
        try:
            text = os.pread(fd, 400, 0).decode("utf-8")
        except (OSError, UnicodeDecodeError):
            text = "?"
        if not _LOCK_NOTE.fullmatch(text):
            raise self._foreign("a file that does not hold an lfsmc lock's note (pid N on HOST since TIME)")
        holder = " ".join(text.split()) or "a process that had not yet written its PID"
        self.notify(f"lfsmc: {show_path(self.path)}: left by {holder}, which no longer holds it; taken over")

    def release(self) -> None:
        """Removes the lock file (if it is still this lock's) and releases the lock (both
        idempotent)."""
        if self.fd is None:
            return
        with held():
            with contextlib.suppress(OSError):
                here, there = os.fstat(self.fd), os.lstat(self.path)
                if (here.st_dev, here.st_ino) == (there.st_dev, there.st_ino):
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
