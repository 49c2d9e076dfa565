"""Where a sweep's chunks go: memory, or parquet parts in ``OUT.parts/`` with a manifest
(so an interrupted sweep resumes), assembled in run order into the output file at the end.

Nothing on disk is trusted by its name, and nothing is ever half-written:

- the output is locked while a sweep writes it (``OUT.lock``, :class:`lfsmc._files.OutputLock`):
  a second process on the same output is refused with one line naming the holder;
- the parts folder appears whole, its manifest inside (made aside and renamed);
- every part is written aside and renamed (:func:`lfsmc._files.atomic_write`), then recorded
  in ``parts.jsonl`` (one JSON line a part: its runs, rows, size, SHA-256 and schema); a
  resume checks every part against its record and recomputes, naming it in one line, any
  part that is unrecorded, cut short, changed or corrupt;
- the manifest's shape is checked like any input;
- the output is written aside and renamed; the parts folder is then renamed aside and
  removed, so an interruption leaves either the parts (``--resume`` finishes) or the output.

The output's parquet row groups hold :data:`ROW_GROUP` rows whatever the chunks were, so a
resumed sweep writes the same file, byte for byte, as an uninterrupted one.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import secrets
import shutil
import stat
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import _json, _lfsmc
from .._files import (
    OutputLock,
    atomic_write,
    beside,
    check_output,
    checked_path,
    create_whole,
    hidden_prefix,
    hidden_sibling,
    make_folder,
    open_regular,
    read_regular,
    retire_folder,
    show_path,
    write_bytes,
    write_text,
    written_together,
)
from .._signals import held
from ..errors import FileError, InternalError, LfsmcError, ScenarioError
from .spec import FORMAT, show
from .table import read_results, status_counts

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    import pyarrow as pa

    from .spec import SweepSpec

_PART = re.compile(r"runs-(\d{12})-(\d{12})\.parquet")

#: The parts' records in the parts folder, one JSON line a part.
RECORDS = "parts.jsonl"

#: Rows per row group of a parquet output (the most runs a chunk holds).
ROW_GROUP = 2_500

#: The most bytes a manifest may have (lfsmc writes about 300).
MAX_MANIFEST_BYTES = 1 << 16

#: The most bytes a part's record may have (lfsmc writes about 250): parts.jsonl is read
#: only up to this times the sweep's runs (a part holds at least one).
MAX_RECORD_BYTES = 1024

#: The manifest's keys and their types.
_MANIFEST = {"format": str, "digest": str, "runs": int, "lfsmc": str, "build": str}

_KIND_NAMES = {str: "a string", int: "an integer", list: "a list"}

#: A record's keys and their types.
_RECORD = {"part": str, "runs": list, "rows": int, "bytes": int, "sha256": str, "schema": str}


class MemorySink:
    """The chunks' tables in memory (``sweep()`` without ``out``)."""

    def __init__(self) -> None:
        self.tables: dict[int, pa.Table] = {}

    def done(self) -> list[tuple[int, int]]:
        """The ranges of runs already held: none (memory starts empty).

        Returns
        -------
        list of (int, int)
            Always empty.
        """
        return []

    def write(self, a: int, b: int, table: pa.Table) -> None:
        """Keeps a chunk's rows.

        Parameters
        ----------
        a : int
            The chunk's first run (its key).
        b : int
            One past its last run.
        table : pyarrow.Table
            Its rows (:class:`~lfsmc.sweep.table.TableBuilder`'s).
        """
        self.tables[a] = table

    def frame(self) -> pd.DataFrame:
        """The whole table, in run order.

        Returns
        -------
        pandas.DataFrame
            Every chunk's rows concatenated by first run (index ``run``).
        """
        import pyarrow as pa

        # a sweep has at least one run, so at least one table
        return pa.concat_tables([self.tables[a] for a in sorted(self.tables)]).to_pandas()


def _say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open_regular(path) as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _schema_digest(schema: pa.Schema) -> str:
    return hashlib.sha256(schema.serialize().to_pybytes()).hexdigest()


def _is(value: Any, kind: type) -> bool:
    return isinstance(value, kind) and not (kind is int and isinstance(value, bool))


class DiskSink:
    """Chunks as parquet parts in ``OUT.parts/``; the final file assembled from them.

    A context manager: it holds the output's lock from its creation to :meth:`close` (which
    :meth:`finish` calls). ``notify`` gets the one-line notes about parts found bad on a
    resume (default: printed on stderr).

    Parameters
    ----------
    spec : SweepSpec
        The sweep (its digest and run count go into the manifest and are checked on resume).
    out : path
        The output, ``.parquet`` or ``.csv``; the parts go to ``OUT.parts/``.
    resume : bool
        Keep the parts a previous, interrupted sweep of the same spec left (each checked);
        with a finished parquet of this sweep and no parts, nothing is run again.
    notify : callable, optional
        ``notify(line)`` for each note (a bad part, a lock taken over from a dead process).

    Raises
    ------
    ScenarioError
        ``out`` does not end in .parquet or .csv; a parts folder is there without
        ``resume``; it is no folder, its manifest is missing or malformed, or it was made
        by another sweep or build; a part overlaps another.
    OutputBusyError
        Another process holds the output's lock.
    FileError
        The output or its folder cannot be used, or a bad part cannot be removed.
    """

    def __init__(
        self, spec: SweepSpec, out: str | os.PathLike[str], resume: bool, notify: Callable[[str], None] | None = None
    ) -> None:
        self.spec = spec
        self.out = checked_path(out, "out")
        suffix = self.out.suffix.lower()
        if suffix not in (".parquet", ".csv"):
            raise ScenarioError(f"out: {show(os.fspath(out))}: must end in .parquet or .csv")
        self.csv = suffix == ".csv"
        self.parts = beside(self.out, ".parts")
        self.manifest = self.parts / "manifest.json"
        self.records = self.parts / RECORDS
        self.notify = notify or _say
        self.complete = False
        self.schema: str | None = None  # the parts' schema digest
        #: whether the output is in place (a signal after that loses nothing)
        self.written = False
        make_folder(self.out.parent, "out")
        check_output(self.out, "out")  # a link, a FIFO or a device in its place: refused before any run
        self.lock = OutputLock(self.out, self.notify)
        try:
            self.lock.acquire()
            self._open(resume)
        except BaseException:  # Ctrl-C included: the lock is never left held
            self.lock.release()
            raise

    # ------------------------------------------------------------------ opening

    def _open(self, resume: bool) -> None:
        self._remove_leftovers()
        if self.parts.exists() or self.parts.is_symlink():
            if self.parts.is_symlink() or not self.parts.is_dir():
                raise ScenarioError(
                    f"{show_path(self.parts)}: is not a folder (lfsmc never follows a link there): remove it"
                )
            if not resume:
                raise ScenarioError(
                    f"{show_path(self.parts)}: holds the chunks of an unfinished sweep: pass --resume (resume=True) "
                    "to finish it, or remove the folder to start over"
                )
            self._check_manifest()
            self._verify_parts()
        else:
            if resume and self._already_complete():
                self.complete = True
                return
            self._create_parts()

    def _sibling(self, kind: str) -> Path:
        """A hidden name next to the output for work in progress (``.OUT.parts.KIND-XXXX``)."""
        return hidden_sibling(self.out, f"parts.{kind}-{secrets.token_hex(4)}")

    def _remove_leftovers(self) -> None:
        """What a killed sweep of this output left (the lock says no other process writes
        it): a half-made or half-removed parts folder, temporary files of the output and of
        parts."""
        hidden = hidden_prefix(self.out)
        for name in os.listdir(self.out.parent):
            if name.startswith((hidden + "parts.new-", hidden + "parts.trash-")):
                shutil.rmtree(self.out.parent / name, ignore_errors=True)
            elif name.startswith(hidden) and name.endswith(".tmp"):
                with contextlib.suppress(OSError):
                    os.unlink(self.out.parent / name)
        if self.parts.is_dir():
            for name in os.listdir(self.parts):
                if name.endswith(".tmp"):
                    with contextlib.suppress(OSError):
                        os.unlink(self.parts / name)

    def _create_parts(self) -> None:
        """The parts folder with its manifest and an empty record, made aside and renamed."""
        manifest = {
            "format": FORMAT,
            "digest": self.spec.digest,
            "runs": self.spec.n_runs,
            "lfsmc": _lfsmc.__version__,
            "build": _lfsmc.BUILD,
        }
        create_whole(
            self.parts,
            {"manifest.json": (json.dumps(manifest, indent=1) + "\n").encode(), RECORDS: b""},
            self._sibling("new"),
        )

    def _refuse(self, problem: str) -> ScenarioError:
        return ScenarioError(
            f"{show_path(self.manifest)}: {problem}: not the parts folder of an lfsmc sweep that can be resumed; "
            f"remove the folder to start over (rm -r {show_path(self.parts)})"
        )

    def _check_manifest(self) -> None:
        try:
            raw = read_regular(self.manifest, MAX_MANIFEST_BYTES)
        except FileNotFoundError:
            raise self._refuse("missing") from None
        except OSError as exc:
            raise self._refuse(f"cannot be read ({exc.strerror})") from None
        try:
            manifest = _json.loads(raw)
        except ValueError as exc:
            raise self._refuse(f"not JSON ({' '.join(str(exc).split())[:80]})") from None
        if not isinstance(manifest, dict):
            raise self._refuse("must be a JSON object")
        build = manifest.get("build")
        if isinstance(build, str) and build != _lfsmc.BUILD:  # first: the most useful line
            raise ScenarioError(
                f"{show_path(self.parts)}: written by {build}, but this is {_lfsmc.BUILD}: its numbers "
                "may differ, so it cannot be resumed; remove the folder to start over"
            )
        for key, kind in _MANIFEST.items():
            if not _is(manifest.get(key), kind):
                raise self._refuse(f"{key}: missing or not {_KIND_NAMES[kind]}")
        if (
            manifest["format"] != FORMAT
            or manifest["digest"] != self.spec.digest
            or manifest["runs"] != self.spec.n_runs
        ):
            raise ScenarioError(
                f"{show_path(self.parts)}: was made by a different sweep (the sweep file, its base scenario or the "
                "lfsmc version changed): cannot resume; remove the folder to start over"
            )

    def _read_records(self) -> dict[str, dict[str, Any]]:
        """The parts' records by part name; lines that are not a valid record are dropped
        (a torn last line: the part it was about is then unrecorded, so computed again)."""
        try:
            text = read_regular(self.records, MAX_RECORD_BYTES * self.spec.n_runs).decode("utf-8", "replace")
        except FileNotFoundError:
            return {}
        except OSError as exc:
            raise self._refuse(f"{RECORDS} cannot be read ({exc.strerror})") from None
        records: dict[str, dict[str, Any]] = {}
        for line in text.splitlines():
            try:
                record = _json.loads(line)
            except ValueError:
                continue
            if _valid_record(record):
                records[record["part"]] = record
        return records

    def _verify_parts(self) -> None:
        """Every part against its record: a bad one is named, removed and computed again."""
        import pyarrow.parquet as pq

        records = self._read_records()
        good: list[dict[str, Any]] = []
        for (a, b), path in self._part_ranges(check=False):
            record = records.get(path.name)
            problem = _part_problem(path, a, b, record, self.spec.n_runs)
            if problem is None:
                try:
                    if pq.read_metadata(path).num_rows != b - a:
                        problem = "its row count differs from its name's"
                except Exception as exc:
                    problem = f"cannot be read ({' '.join(str(exc).split())[:120]})"
            if problem is None and self.schema is not None and record["schema"] != self.schema:  # type: ignore[index]
                problem = "its columns differ from the other parts'"
            if problem is not None:
                self.notify(f"lfsmc: {show_path(path)}: {problem}; its runs {a}..{b - 1} are computed again")
                try:
                    path.unlink()
                except OSError as exc:
                    raise FileError(f"{show_path(path)}: cannot remove the bad part ({exc.strerror})") from None
                continue
            assert record is not None
            self.schema = self.schema or record["schema"]
            good.append(record)
        self._part_ranges()  # overlaps among the good ones: refused
        # the records of the good parts only, whole lines: appends start on a clean file
        write_text(self.records, "".join(json.dumps(r) + "\n" for r in good))

    def _already_complete(self) -> bool:
        """With --resume and no parts folder: a finished parquet of this very sweep is there."""
        if self.csv or not self.out.exists():
            return False
        try:
            import pyarrow.parquet as pq

            meta = pq.read_schema(self.out).metadata or {}
            info = _json.loads(meta.get(b"lfsmc.sweep", b"{}"))
            # a JSON value and pyarrow's count (untyped): each comparison is a bool
            return bool(
                info.get("digest") == self.spec.digest and pq.read_metadata(self.out).num_rows == self.spec.n_runs
            )
        except Exception:
            return False

    def _part_ranges(self, check: bool = True) -> list[tuple[tuple[int, int], Path]]:
        out = []
        for p in self.parts.iterdir():
            m = _PART.fullmatch(p.name)
            if m:
                out.append(((int(m[1]), int(m[2])), p))
        out.sort()
        if check:
            last = 0
            for (a, b), p in out:
                if a < last or b <= a or b > self.spec.n_runs:
                    raise ScenarioError(
                        f"{show_path(self.parts)}: overlapping or out-of-range part {p.name}: remove the folder "
                        f"to start over (rm -r {show_path(self.parts)})"
                    )
                last = b
        return out

    # ------------------------------------------------------------------ writing

    def done(self) -> list[tuple[int, int]]:
        """The ranges of runs (a, b), b exclusive, already on disk, in run order (every run
        where the output was found complete).

        Returns
        -------
        list of (int, int)
        """
        if self.complete:
            return [(0, self.spec.n_runs)]
        return [r for r, _ in self._part_ranges()]

    def n_saved(self) -> int:
        """How many runs are on disk.

        Returns
        -------
        int
            The runs of the parts on disk (every run where the output was found complete;
            0 once the parts folder is gone).
        """
        if self.complete:
            return self.spec.n_runs
        return sum(b - a for a, b in self.done()) if self.parts.exists() else 0

    def write(self, a: int, b: int, table: pa.Table) -> None:
        """Runs a..b-1 as a part, atomically (written aside, fsynced, renamed), then recorded.

        Parameters
        ----------
        a : int
            The chunk's first run.
        b : int
            One past its last run.
        table : pyarrow.Table
            Its rows, runs a..b-1 in order, with the columns of the parts before.

        Raises
        ------
        InternalError
            The table holds other runs, or other columns than the parts before (a bug).
        FileError
            The part or its record cannot be written (a part written but unrecorded is
            computed again on resume).
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        if table.num_rows != b - a or not np.array_equal(table.column("run").to_numpy(), np.arange(a, b)):
            raise InternalError(f"the table of runs {a}..{b - 1} holds other runs")  # pragma: no cover
        schema = _schema_digest(table.schema)
        if self.schema is not None and schema != self.schema:
            raise InternalError(
                f"the table of runs {a}..{b - 1} has other columns than the parts before"
            )  # pragma: no cover
        self.schema = schema
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink)
        data = sink.getvalue().to_pybytes()
        name = f"runs-{a:012d}-{b:012d}.parquet"
        path = self.parts / name
        write_bytes(path, data)
        record = {
            "part": name,
            "runs": [a, b],
            "rows": b - a,
            "bytes": len(data),
            "sha256": hashlib.sha256(data).hexdigest(),
            "schema": schema,
        }
        try:
            with open(self.records, "ab") as fh:
                fh.write((json.dumps(record) + "\n").encode())
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            # the part is there but unrecorded: a resume computes it again
            raise FileError(f"{show_path(self.records)}: cannot write ({exc.strerror})") from None

    # ------------------------------------------------------------------ the end

    def finish(self, collect: bool) -> tuple[pd.DataFrame | None, Counter[str]]:
        """Concatenates the parts in run order into the output and removes the parts folder.
        Releases the lock, whatever happens.

        Parameters
        ----------
        collect : bool
            Also return the whole table (else only the counts are kept in memory).

        Returns
        -------
        frame : pandas.DataFrame or None
            The table (index ``run``) if ``collect``, else None.
        counts : collections.Counter
            Runs by status.

        Raises
        ------
        LfsmcError
            Some runs have no part (execute ran every chunk: not expected).
        ScenarioError
            A part cannot be read or does not hold its runs (``--resume`` computes it again).
        FileError
            The output cannot be written, or the parts folder cannot be removed.
        """
        import pyarrow as pa

        try:
            if self.complete:
                return self._read_output(collect)
            parts = self._part_ranges()
            covered = sum(b - a for (a, b), _ in parts)
            if covered != self.spec.n_runs:  # pragma: no cover - execute() ran every chunk
                raise LfsmcError(f"{show_path(self.parts)}: {covered} of {self.spec.n_runs} runs present")
            # the output's rename and the parts folder's, one after the other, signals
            # held: an interruption leaves the parts (--resume writes the output) or the output
            with written_together(then=self._retire_parts):
                tables, counts = self._assemble(parts, collect)
            shutil.rmtree(self._trash, ignore_errors=True)  # interrupted: removed by the next sweep
            return (pa.concat_tables(tables).to_pandas() if collect else None), counts
        finally:
            self.close()

    def close(self) -> None:
        """Releases the output's lock (idempotent)."""
        self.lock.release()

    def __enter__(self) -> DiskSink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _read_output(self, collect: bool) -> tuple[pd.DataFrame | None, Counter[str]]:
        """(the table if ``collect``, the status counts) of an output already complete."""
        import pyarrow.parquet as pq

        if collect:
            frame = read_results(self.out)
            return frame, Counter(frame["status"].value_counts().to_dict())
        return None, status_counts(pq.read_table(self.out, columns=["status"]))

    def _assemble(
        self, parts: list[tuple[tuple[int, int], Path]], collect: bool
    ) -> tuple[list[pa.Table], Counter[str]]:
        """Streams the parts, in order, into a temporary file that is fsynced and renamed to
        the output; returns their tables (if ``collect``) and status counts."""
        import pyarrow.parquet as pq

        tables: list[pa.Table] = []
        counts: Counter[str] = Counter()
        with atomic_write(self.out) as fh, _TableStream(fh, self.csv, self._metadata()) as stream:
            for (a, b), path in parts:
                try:
                    table = pq.read_table(path)
                except Exception as exc:
                    raise ScenarioError(
                        f"{show_path(path)}: cannot be read ({' '.join(str(exc).split())[:120]}); "
                        "run the same command with --resume to compute it again"
                    ) from None
                if table.num_rows != b - a or not np.array_equal(table.column("run").to_numpy(), np.arange(a, b)):
                    raise ScenarioError(
                        f"{show_path(path)}: does not hold runs {a}..{b - 1}; "
                        "run the same command with --resume to compute it again"
                    )
                counts.update(status_counts(table))
                stream.write(table)
                if collect:
                    tables.append(table)
        return tables, counts

    def _retire_parts(self) -> None:
        """The parts folder renamed aside (one step: never half a folder under its name),
        right after the output's rename; removed after (:meth:`finish`)."""
        self.written = True
        self._trash = self._sibling("trash")
        retire_folder(self.parts, self._trash, self.out)

    def _metadata(self) -> bytes:
        """What the output's parquet metadata ``lfsmc.sweep`` holds: digest, build, resolved sweep."""
        return json.dumps(
            {"format": FORMAT, "digest": self.spec.digest, "build": _lfsmc.BUILD, "sweep": self.spec.to_dict()}
        ).encode()


def _valid_record(record: Any) -> bool:
    """Whether a line of parts.jsonl has the shape of a record and agrees with itself."""
    if not isinstance(record, dict) or any(not _is(record.get(k), t) for k, t in _RECORD.items()):
        return False
    runs = record["runs"]
    if len(runs) != 2 or not all(_is(v, int) for v in runs):
        return False
    # a str and an int of the JSON record (checked above): each comparison is a bool
    return bool(record["part"] == f"runs-{runs[0]:012d}-{runs[1]:012d}.parquet" and record["rows"] == runs[1] - runs[0])


def _part_problem(path: Path, a: int, b: int, record: dict[str, Any] | None, n_runs: int) -> str | None:
    """What is wrong with a part, or None."""
    if b <= a or b > n_runs:
        return f"names runs outside the sweep's 0..{n_runs - 1}"
    if record is None:
        return f"is not in {RECORDS} (the sweep stopped while writing it, or it is not this sweep's)"
    try:
        st = os.lstat(path)
        if not stat.S_ISREG(st.st_mode):
            return "is not a regular file (a link, a FIFO or a device: not a part lfsmc wrote)"
        size = st.st_size
        if size != record["bytes"]:
            return f"has {size} bytes, but {record['bytes']} were written (cut short or changed)"
        if _sha256(path) != record["sha256"]:
            return "its checksum differs from the one recorded when it was written (corrupt or changed)"
    except OSError as exc:
        return f"cannot be read ({exc.strerror})"
    return None


class _TableStream:
    """Writes tables one after the other into one open file: CSV (one header), or parquet
    (one writer, the first table's schema with the sweep's metadata added, row groups of
    :data:`ROW_GROUP` rows whatever the tables' sizes)."""

    def __init__(self, fh: Any, csv: bool, sweep_metadata: bytes) -> None:
        self.fh, self.csv, self.sweep_metadata = fh, csv, sweep_metadata
        self.writer: Any = None
        self.schema: pa.Schema | None = None
        self.first = True
        self.pending: list[pa.Table] = []
        self.pending_rows = 0

    def write(self, table: pa.Table) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        if self.csv:
            table.to_pandas().to_csv(self.fh, header=self.first)
            self.first = False
            return
        if self.writer is None:
            meta = dict(table.schema.metadata or {})
            meta[b"lfsmc.sweep"] = self.sweep_metadata
            self.schema = table.schema.with_metadata(meta)
            self.writer = pq.ParquetWriter(self.fh, self.schema)
        self.pending.append(table.replace_schema_metadata(self.schema.metadata))  # type: ignore[union-attr]
        self.pending_rows += table.num_rows
        if self.pending_rows >= ROW_GROUP:
            rows = pa.concat_tables(self.pending)
            while rows.num_rows >= ROW_GROUP:
                self.writer.write_table(rows.slice(0, ROW_GROUP), row_group_size=ROW_GROUP)
                rows = rows.slice(ROW_GROUP)
            self.pending, self.pending_rows = [rows], rows.num_rows

    def __enter__(self) -> _TableStream:
        return self

    def __exit__(self, kind: type[BaseException] | None, *exc: object) -> None:
        if self.writer is None:
            return
        if kind is not None:
            # the first error is the one to report: closing a failed stream fails again,
            # and a second Ctrl-C must not stop the cleanup
            with held(raise_at_end=False), contextlib.suppress(Exception):
                self.writer.close()
            return
        import pyarrow as pa

        if self.pending_rows:
            self.writer.write_table(pa.concat_tables(self.pending), row_group_size=ROW_GROUP)
        self.writer.close()
