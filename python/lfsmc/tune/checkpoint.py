"""The checkpoint of a tuning or a comparison (``lfsmc tune --resume``, ``lfsmc compare
--resume``): what finished, on disk beside the output, so that an interruption loses at most
the generation or the held-out evaluation that was running.

The folder ``OUT.checkpoint/`` (``TUNED.toml.checkpoint/``, ``DIR.checkpoint/``) holds:

- ``manifest.json``: ``{"format": "lfsmc-checkpoint-1", "kind": "tune" | "compare",
  "digest": ..., "lfsmc": ..., "build": ...}``, the digest being the SHA-256 of the resolved
  file (:func:`tune_digest`, :func:`compare_digest`: training and held-out sets, gains,
  cost, budget, controllers and conditions) with the build; the folder appears whole,
  manifest inside (made under a hidden name and renamed);
- ``records.jsonl``: one JSON object a line, appended and fsynced as each piece of work
  finishes. ``{"search": NAME, "generation": G, "candidates": [[u, ...], ...], "costs": [c,
  ...]}`` is generation G of the search of NAME (``"tune"`` for ``lfsmc tune``, the
  controller's name in a comparison): the candidates CMA-ES asked for, in [0, 1]^n (each
  key's log range), and their training costs; generation 1 also has ``"start_cost"``.
  ``{"cell": [CONTROLLER, CONDITION], "file": NAME, "bytes": N, "sha256": HEX}`` is a
  comparison's held-out evaluation, whose metrics and run statuses are in the ``.npz``
  ``NAME`` beside (``metrics`` (1, runs, len(METRIC_NAMES)) float64, ``kinds`` (1, runs)
  text: the engine's output, from which the evaluation is computed as at first).

A resume replays each search's recorded generations through CMA-ES without running them:
CMA-ES is deterministic given its seed and the costs it is told, so it asks for the
recorded candidates again (checked, bit for bit) and the search goes on from the last
generation as if it had never stopped. The result is the uninterrupted run's, byte for
byte. Lines that are not a valid record (a torn last line) are ignored: that work is done
again. Records of unknown kinds are ignored too, so later versions can add kinds (issue 20's
restarts) without a new format; a new ``format`` is refused in one line.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import json
import os
import secrets
import shutil
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeGuard

import numpy as np

from .. import _json, _lfsmc
from .._files import (
    OutputLock,
    beside,
    create_whole,
    hidden_sibling,
    read_regular,
    retire_folder,
    show_path,
    write_bytes,
    write_text,
)
from .._signals import held
from ..errors import FileError, InternalError, ScenarioError

if TYPE_CHECKING:  # pragma: no cover
    from ..compare.spec import CompareSpec
    from .spec import TuneSpec

#: The version of the checkpoint's files.
FORMAT = "lfsmc-checkpoint-1"

#: The suffix of the checkpoint folder beside an output.
SUFFIX = ".checkpoint"

MANIFEST = "manifest.json"
RECORDS = "records.jsonl"

#: The most bytes the manifest may have (lfsmc writes about 250).
MAX_MANIFEST_BYTES = 1 << 16

#: The most bytes a cell's file may have per run (lfsmc writes about 8 bytes a metric).
_CELL_BYTES_PER_RUN = 4096


def _digest(payload: dict[str, Any]) -> str:
    text = json.dumps(
        {"format": FORMAT, "lfsmc": _lfsmc.__version__, "build": _lfsmc.BUILD, **payload}, sort_keys=True, default=repr
    )
    return hashlib.sha256(text.encode()).hexdigest()


def _budget(spec: TuneSpec | CompareSpec) -> dict[str, Any]:
    return dataclasses.asdict(spec.budget) | {"cost": spec.cost.to_dict()}


# tune_digest and compare_digest document alike (each public function carries its own
# numpydoc); what each digest holds differs
def tune_digest(spec: TuneSpec) -> str:
    """What a tuning's checkpoint belongs to: its training and held-out sets (their sweeps'
    digests, the base scenarios in full), gains, cost and budget, and the build.

    Parameters
    ----------
    spec : TuneSpec
        The tuning file.

    Returns
    -------
    str
        The SHA-256, hex, that the checkpoint's manifest holds.
    """
    return _digest(
        {
            "kind": "tune",
            "training": spec.training.digest,
            "heldout": spec.heldout.digest,
            "gains": [dataclasses.asdict(g) for g in spec.gains],
            **_budget(spec),
        }
    )


def compare_digest(spec: CompareSpec) -> str:
    """What a comparison's checkpoint belongs to: a tuning's, for every controller and
    condition, and the figures' metrics.

    Parameters
    ----------
    spec : CompareSpec
        The comparison file.

    Returns
    -------
    str
        The SHA-256, hex, that the checkpoint's manifest holds.
    """
    return _digest(
        {
            "kind": "compare",
            "training": spec.training.digest,
            **_budget(spec),
            "rows": [[r.name, r.values, [dataclasses.asdict(g) for g in r.gains]] for r in spec.rows],
            "conditions": [[c.name, c.values] for c in spec.conditions],
            "heldout": [spec.heldout(r, c).digest for r in spec.rows for c in spec.conditions],
            "error": spec.error,
            "chattering": spec.chattering,
        }
    )


def _is_number_list(value: Any) -> TypeGuard[list[float | int]]:
    return isinstance(value, list) and all(isinstance(x, float | int) and not isinstance(x, bool) for x in value)


def _generation(record: dict[str, Any]) -> bool:
    """Whether a record is a well-formed generation (its shapes are checked on replay)."""
    candidates, costs = record.get("candidates"), record.get("costs")
    return (
        isinstance(record.get("search"), str)
        and isinstance(record.get("generation"), int)
        and isinstance(candidates, list)
        and all(_is_number_list(c) for c in candidates)
        and _is_number_list(costs)
        and len(costs) == len(candidates)
        and (record["generation"] != 1 or isinstance(record.get("start_cost"), float | int))
    )


def _cell(record: dict[str, Any]) -> bool:
    cell = record.get("cell")
    return (
        isinstance(cell, list)
        and len(cell) == 2
        and all(isinstance(x, str) for x in cell)
        and isinstance(record.get("file"), str)
        and isinstance(record.get("bytes"), int)
        and isinstance(record.get("sha256"), str)
    )


class Checkpoint:
    """The checkpoint folder of the output ``out`` (see the module's docstring); a context
    manager that holds the output's lock (``OUT.lock``: one process at a time, as a sweep's)
    from its creation to :meth:`close`.

    Opening it: what a killed run of this output left aside is removed; where the folder
    exists, ``resume`` must be true (else one line says to pass --resume or to remove it)
    and its manifest must be this run's (``kind``, ``digest``: else one line says the file
    changed); its records are then read. Where it does not, it is made. :meth:`retire`
    renames it aside once the outputs are in place, :meth:`close` removes what was retired.

    Parameters
    ----------
    out : path
        The output (the tuned scenario file, or the comparison's folder); the checkpoint is
        ``OUT.checkpoint/`` beside it.
    kind : str
        ``"tune"`` or ``"compare"``.
    digest : str
        :func:`tune_digest` or :func:`compare_digest` of the file being run.
    resume : bool
        Continue from an existing checkpoint folder (refused without it).

    Raises
    ------
    ScenarioError
        The folder exists without ``resume``, is not a folder, or its manifest is missing,
        malformed, of another kind or build, or of a different file.
    OutputBusyError
        Another process holds the output's lock.
    FileError
        The folder or its records cannot be written.
    """

    def __init__(self, out: str | os.PathLike[str], kind: str, digest: str, resume: bool) -> None:
        self.out = Path(out)
        self.kind, self.digest = kind, digest
        self.folder = beside(self.out, SUFFIX)
        self.records_path = self.folder / RECORDS
        self._trash: Path | None = None
        self.generations: dict[str, dict[int, dict[str, Any]]] = {}
        self.cells: dict[tuple[str, str], dict[str, Any]] = {}
        self.lock = OutputLock(self.out)
        try:
            self.lock.acquire()
            self._remove_leftovers()
            if self.folder.exists() or self.folder.is_symlink():
                self._open(resume)
            else:
                self._create()
        except BaseException:  # Ctrl-C included: the lock is never left held
            self.lock.release()
            raise

    def _remove_leftovers(self) -> None:
        """What a killed run of this output left: half-made or half-removed folders, and
        temporary files in the folder."""
        prefix = hidden_sibling(self.folder, "").name
        for name in os.listdir(self.folder.parent):
            if name.startswith((prefix + "new-", prefix + "trash-")):
                shutil.rmtree(self.folder.parent / name, ignore_errors=True)
        if self.folder.is_dir() and not self.folder.is_symlink():
            for name in os.listdir(self.folder):
                if name.endswith(".tmp"):
                    with contextlib.suppress(OSError):
                        os.unlink(self.folder / name)

    # ----------------------------------------------------------------- opening

    def _refuse(self, problem: str) -> ScenarioError:
        return ScenarioError(
            f"{show_path(self.folder)}: {problem}; remove the folder to start over (rm -r {show_path(self.folder)})"
        )

    def _open(self, resume: bool) -> None:
        if self.folder.is_symlink() or not self.folder.is_dir():
            raise self._refuse("is not a folder (lfsmc never follows a link there)")
        if not resume:
            raise ScenarioError(
                f"{show_path(self.folder)}: holds the finished work of an interrupted lfsmc {self.kind} of "
                f"{show_path(self.out)}: pass --resume to continue it, or remove the folder to start over"
            )
        try:
            manifest = _json.loads(read_regular(self.folder / MANIFEST, MAX_MANIFEST_BYTES))
        except FileNotFoundError:
            raise self._refuse(f"{MANIFEST} is missing") from None
        except OSError as exc:
            raise self._refuse(f"{MANIFEST} cannot be read ({exc.strerror or exc})") from None
        except ValueError as exc:
            raise self._refuse(f"{MANIFEST}: not JSON ({' '.join(str(exc).split())[:100]})") from None
        if not isinstance(manifest, dict) or manifest.get("format") != FORMAT or manifest.get("kind") != self.kind:
            raise self._refuse(f"{MANIFEST}: not the checkpoint of an lfsmc {self.kind} ({FORMAT})")
        if manifest.get("build") != _lfsmc.BUILD:
            raise self._refuse(
                f"written by {str(manifest.get('build'))[:80]}, but this is {_lfsmc.BUILD}: its "
                "numbers may differ, so it cannot be resumed"
            )
        if manifest.get("digest") != self.digest:
            raise self._refuse(
                f"was made by a different {self.kind} file (its runs, gains, cost, budget or base "
                "scenario changed): cannot resume"
            )
        self._read_records()

    def _read_records(self) -> None:
        limit = None  # the records' size is bounded by the file's budget; each line by the parser's depth
        try:
            text = read_regular(self.records_path, limit).decode("utf-8", "replace")
        except FileNotFoundError:
            text = ""
        except OSError as exc:
            raise self._refuse(f"{RECORDS} cannot be read ({exc.strerror})") from None
        good: list[str] = []
        for line in text.splitlines():
            try:
                record = _json.loads(line)
            except ValueError:
                continue  # a torn last line: that work is done again
            if not isinstance(record, dict):
                continue
            if _generation(record):
                self.generations.setdefault(record["search"], {})[record["generation"]] = record
            elif _cell(record):
                self.cells[tuple(record["cell"])] = record
            else:
                continue  # a kind this version does not know: ignored
            good.append(line)
        # whole lines only, so that appends start on a clean file
        write_text(self.records_path, "".join(line + "\n" for line in good))

    def _create(self) -> None:
        """The folder with its manifest and an empty record, made aside and renamed."""
        manifest = {
            "format": FORMAT,
            "kind": self.kind,
            "digest": self.digest,
            "lfsmc": _lfsmc.__version__,
            "build": _lfsmc.BUILD,
        }
        create_whole(
            self.folder,
            {MANIFEST: (json.dumps(manifest, indent=1) + "\n").encode(), RECORDS: b""},
            hidden_sibling(self.folder, f"new-{secrets.token_hex(4)}"),
        )

    # ----------------------------------------------------------------- records

    def _append(self, record: dict[str, Any]) -> None:
        try:
            line = json.dumps(record, allow_nan=False) + "\n"
        except ValueError:  # pragma: no cover - costs and candidates are finite
            raise InternalError(f"a checkpoint record holds a value JSON cannot: {str(record)[:100]}") from None
        try:
            with held(), open(self.records_path, "ab") as fh:  # a whole line, or none
                fh.write(line.encode())
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            raise FileError(f"{show_path(self.records_path)}: cannot write ({exc.strerror})") from None

    def recorded(self, search: str) -> list[dict[str, Any]]:
        """A search's recorded generations 1, 2, ... (up to the first one missing).

        Parameters
        ----------
        search : str
            The search's name (``"tune"``, a comparison's controller).

        Returns
        -------
        list of dict
            The generations' records, in order (the module's docstring has their keys).
        """
        got = self.generations.get(search, {})
        out: list[dict[str, Any]] = []
        while len(out) + 1 in got:
            out.append(got[len(out) + 1])
        return out

    def add_generation(
        self, search: str, generation: int, candidates: np.ndarray, costs: np.ndarray, start_cost: float | None
    ) -> None:
        """Records a finished generation of ``search`` (see the module's docstring): one
        line appended to ``records.jsonl`` and fsynced.

        Parameters
        ----------
        search : str
            The search's name.
        generation : int
            The generation, 1, 2, ...
        candidates : numpy.ndarray
            (population, n) the candidates CMA-ES asked for, in [0, 1]^n.
        costs : numpy.ndarray
            (population,) their training costs.
        start_cost : float or None
            The start values' training cost (generation 1), else None.

        Raises
        ------
        FileError
            The record cannot be written.
        """
        record: dict[str, Any] = {
            "search": search,
            "generation": generation,
            "candidates": np.asarray(candidates, dtype=np.float64).tolist(),
            "costs": np.asarray(costs, dtype=np.float64).tolist(),
        }
        if start_cost is not None:
            record["start_cost"] = float(start_cost)
        self._append(record)
        self.generations.setdefault(search, {})[generation] = record

    def cell(self, row: str, condition: str, runs: int, width: int) -> tuple[np.ndarray, np.ndarray] | None:
        """A recorded held-out evaluation's (metrics, kinds), or None (not recorded, or its
        file is missing, changed or not of ``runs`` runs: evaluated again).

        Parameters
        ----------
        row : str
            The controller's name.
        condition : str
            The condition's name.
        runs : int
            The held-out set's runs.
        width : int
            The metrics per run (``len(METRIC_NAMES)``).

        Returns
        -------
        tuple of numpy.ndarray or None
            ``metrics`` (1, runs, width) float64 and ``kinds`` (1, runs) object (``""`` for a
            completed run), the engine's output; None where it must be evaluated again.
        """
        record = self.cells.get((row, condition))
        if record is None:
            return None
        path = self.folder / os.path.basename(record["file"])
        try:
            data = read_regular(path, _CELL_BYTES_PER_RUN * max(runs, 1) + (1 << 16))
            if len(data) != record["bytes"] or hashlib.sha256(data).hexdigest() != record["sha256"]:
                return None
            with np.load(io.BytesIO(data), allow_pickle=False) as npz:
                metrics, kinds = npz["metrics"], npz["kinds"]
        except (OSError, ValueError, KeyError):
            return None
        if (
            metrics.shape != (1, runs, width)
            or metrics.dtype != np.float64
            or kinds.shape != (1, runs)
            or kinds.dtype.kind != "U"
        ):
            return None
        return metrics, kinds.astype(object)

    def add_cell(self, index: int, row: str, condition: str, metrics: np.ndarray, kinds: np.ndarray) -> None:
        """Records a finished held-out evaluation (its file first, then its record).

        Parameters
        ----------
        index : int
            The cell's number, which names its file (``cell-000003.npz``).
        row : str
            The controller's name.
        condition : str
            The condition's name.
        metrics : numpy.ndarray
            (1, runs, len(METRIC_NAMES)) the engine's metrics.
        kinds : numpy.ndarray
            (1, runs) the runs' kinds (``""`` for a completed run).

        Raises
        ------
        FileError
            The file or its record cannot be written.
        """
        sink = io.BytesIO()
        np.savez(sink, metrics=np.asarray(metrics, dtype=np.float64), kinds=np.asarray(kinds, dtype=str))
        data = sink.getvalue()
        name = f"cell-{index:06d}.npz"
        write_bytes(self.folder / name, data)
        record = {
            "cell": [row, condition],
            "file": name,
            "bytes": len(data),
            "sha256": hashlib.sha256(data).hexdigest(),
        }
        self._append(record)
        self.cells[row, condition] = record

    # ----------------------------------------------------------------- the end

    def retire(self) -> None:
        """Renames the folder aside (one step), once the outputs are in place; :meth:`close`
        removes it."""
        self._trash = hidden_sibling(self.folder, f"trash-{secrets.token_hex(4)}")
        retire_folder(self.folder, self._trash, self.out)

    def close(self) -> None:
        """Removes a retired folder (an interrupted removal: the next run of the output
        removes it) and releases the output's lock (idempotent)."""
        try:
            if self._trash is not None:
                shutil.rmtree(self._trash, ignore_errors=True)
                self._trash = None
        finally:
            self.lock.release()

    def __enter__(self) -> Checkpoint:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
