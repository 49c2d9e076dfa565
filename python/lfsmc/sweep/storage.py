"""Where a sweep's chunks go: memory, or parquet parts in ``OUT.parts/`` with a manifest
(so an interrupted sweep resumes), assembled in run order into the output file at the end."""

from __future__ import annotations

import json
import os
import re
import shutil
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .. import _lfsmc
from ..errors import LfsmcError, ScenarioError
from .spec import FORMAT, show
from .table import read_results, status_counts

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    import pyarrow as pa

    from .spec import SweepSpec

_PART = re.compile(r"runs-(\d{12})-(\d{12})\.parquet")


class MemorySink:
    """The chunks' tables in memory (``sweep()`` without ``out``)."""

    def __init__(self) -> None:
        self.tables: dict[int, pa.Table] = {}

    def done(self) -> list[tuple[int, int]]:
        return []

    def write(self, a: int, b: int, table: pa.Table) -> None:
        self.tables[a] = table

    def frame(self) -> pd.DataFrame:
        """The whole table, in run order."""
        import pyarrow as pa

        # a sweep has at least one run, so at least one table
        return pa.concat_tables([self.tables[a] for a in sorted(self.tables)]).to_pandas()


def _fsync(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. a folder on Windows
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


class DiskSink:
    """Chunks as parquet parts in ``OUT.parts/``; the final file assembled from them."""

    def __init__(self, spec: SweepSpec, out: str | os.PathLike, resume: bool) -> None:
        self.spec = spec
        self.out = Path(out)
        suffix = self.out.suffix.lower()
        if suffix not in (".parquet", ".csv"):
            raise ScenarioError(f"out: {show(os.fspath(out))}: must end in .parquet or .csv")
        self.csv = suffix == ".csv"
        self.parts = self.out.with_name(self.out.name + ".parts")
        self.manifest = self.parts / "manifest.json"
        self.complete = False
        if self.parts.exists():
            if not resume:
                raise ScenarioError(
                    f"{self.parts}: holds the chunks of an unfinished sweep: pass --resume (resume=True) "
                    "to finish it, or remove the folder to start over"
                )
            self._check_manifest()
        else:
            if resume and self._already_complete():
                self.complete = True
                return
            self.out.parent.mkdir(parents=True, exist_ok=True)
            self.parts.mkdir()
            tmp = self.parts / "manifest.json.tmp"
            tmp.write_text(json.dumps({"format": FORMAT, "digest": spec.digest, "runs": spec.n_runs,
                                       "lfsmc": _lfsmc.__version__, "build": _lfsmc.BUILD}, indent=1) + "\n")
            _fsync(tmp)
            os.replace(tmp, self.manifest)
            _fsync(self.parts)
        for leftover in self.parts.glob("*.tmp"):
            leftover.unlink()

    def _check_manifest(self) -> None:
        try:
            manifest = json.loads(self.manifest.read_text())
        except (OSError, ValueError):
            raise ScenarioError(f"{self.parts}: not an lfsmc sweep's parts folder (no readable manifest.json)") from None
        build = manifest.get("build") if isinstance(manifest, dict) else None
        if isinstance(build, str) and build != _lfsmc.BUILD:
            raise ScenarioError(
                f"{self.parts}: written by {build}, but this is {_lfsmc.BUILD}: its numbers may differ, "
                "so it cannot be resumed; remove the folder to start over"
            )
        if manifest.get("format") != FORMAT or manifest.get("digest") != self.spec.digest:
            raise ScenarioError(
                f"{self.parts}: was made by a different sweep (the sweep file, its base scenario or the "
                "lfsmc version changed): cannot resume; remove the folder to start over"
            )

    def _already_complete(self) -> bool:
        """With --resume and no parts folder: a finished parquet of this very sweep is there."""
        if self.csv or not self.out.exists():
            return False
        try:
            import pyarrow.parquet as pq

            meta = pq.read_schema(self.out).metadata or {}
            info = json.loads(meta.get(b"lfsmc.sweep", b"{}"))
            return info.get("digest") == self.spec.digest and pq.read_metadata(self.out).num_rows == self.spec.n_runs
        except Exception:  # noqa: BLE001 - an unreadable file is simply not "complete"
            return False

    def _part_ranges(self) -> list[tuple[tuple[int, int], Path]]:
        out = []
        for p in self.parts.iterdir():
            m = _PART.fullmatch(p.name)
            if m:
                out.append(((int(m[1]), int(m[2])), p))
        out.sort()
        last = 0
        for (a, b), p in out:
            if a < last or b <= a or b > self.spec.n_runs:
                raise ScenarioError(f"{self.parts}: overlapping or out-of-range part {p.name}: remove the folder")
            last = b
        return out

    def done(self) -> list[tuple[int, int]]:
        if self.complete:
            return [(0, self.spec.n_runs)]
        return [r for r, _ in self._part_ranges()]

    def n_saved(self) -> int:
        return sum(b - a for a, b in self.done()) if self.parts.exists() or self.complete else 0

    def write(self, a: int, b: int, table: pa.Table) -> None:
        """Runs a..b-1 as a part, atomically (written aside, fsynced, renamed)."""
        import pyarrow.parquet as pq

        name = f"runs-{a:012d}-{b:012d}.parquet"
        tmp = self.parts / (name + ".tmp")
        pq.write_table(table, tmp)
        _fsync(tmp)
        os.replace(tmp, self.parts / name)
        _fsync(self.parts)

    def finish(self, collect: bool) -> tuple[pd.DataFrame | None, Counter]:
        """Concatenates the parts in run order into the output and removes the parts folder;
        returns (the table if ``collect``, the status counts)."""
        import pyarrow as pa

        if self.complete:
            return self._read_output(collect)
        parts = self._part_ranges()
        covered = sum(b - a for (a, b), _ in parts)
        if covered != self.spec.n_runs:  # pragma: no cover - execute() ran every chunk
            raise LfsmcError(f"{self.parts}: {covered} of {self.spec.n_runs} runs present")
        tables, counts = self._assemble([p for _, p in parts], collect)
        shutil.rmtree(self.parts)
        return (pa.concat_tables(tables).to_pandas() if collect else None), counts

    def _read_output(self, collect: bool) -> tuple[pd.DataFrame | None, Counter]:
        """(the table if ``collect``, the status counts) of an output already complete."""
        import pyarrow.parquet as pq

        if collect:
            frame = read_results(self.out)
            return frame, Counter(frame["status"].value_counts().to_dict())
        return None, status_counts(pq.read_table(self.out, columns=["status"]))

    def _assemble(self, parts: list[Path], collect: bool) -> tuple[list[pa.Table], Counter]:
        """Streams the parts, in order, into a temporary file that is fsynced and renamed to
        the output; returns their tables (if ``collect``) and status counts."""
        import pyarrow.parquet as pq

        tmp = self.out.with_name(f".{self.out.name}.tmp")
        tables: list[pa.Table] = []
        counts: Counter = Counter()
        try:
            with open(tmp, "wb") as fh:
                with _TableStream(fh, self.csv, self._metadata()) as stream:
                    for path in parts:
                        table = pq.read_table(path)
                        counts.update(status_counts(table))
                        stream.write(table)
                        if collect:
                            tables.append(table)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self.out)
        finally:
            tmp.unlink(missing_ok=True)
        return tables, counts

    def _metadata(self) -> bytes:
        """What the output's parquet metadata ``lfsmc.sweep`` holds: digest, build, resolved sweep."""
        return json.dumps(
            {"format": FORMAT, "digest": self.spec.digest, "build": _lfsmc.BUILD, "sweep": self.spec.to_dict()}
        ).encode()


class _TableStream:
    """Writes tables one after the other into one open file: CSV (one header), or parquet
    (one writer, the first table's schema with the sweep's metadata added)."""

    def __init__(self, fh: Any, csv: bool, sweep_metadata: bytes) -> None:
        self.fh, self.csv, self.sweep_metadata = fh, csv, sweep_metadata
        self.writer: Any = None
        self.schema: pa.Schema | None = None
        self.first = True

    def write(self, table: pa.Table) -> None:
        import pyarrow.parquet as pq

        if self.csv:
            table.to_pandas().to_csv(self.fh, header=self.first)
        else:
            if self.writer is None:
                meta = dict(table.schema.metadata or {})
                meta[b"lfsmc.sweep"] = self.sweep_metadata
                self.schema = table.schema.with_metadata(meta)
                self.writer = pq.ParquetWriter(self.fh, self.schema)
            self.writer.write_table(table.replace_schema_metadata(self.schema.metadata))
        self.first = False

    def __enter__(self) -> _TableStream:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.writer is not None:
            self.writer.close()
