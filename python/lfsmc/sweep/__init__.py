"""Monte-Carlo sweeps: thousands to millions of closed-loop runs from one file, to one table.

A *sweep file* (TOML; the full format is ``docs/studies.md``) names a base scenario and the
dotted scenario keys to vary::

    [sweep]
    base = "paper"     # "paper", "experiment", or a scenario TOML path relative to this file
    seed = 1           # the sweep's seed, integer >= 0 (default 0)
    samples = 200      # random draws; required when [random] has entries
    repeats = 1        # runs (seeds) per parameter point, integer >= 1 (default 1)

    [grid]             # Cartesian product of these axes
    "follower.lambda[0]" = [1.0, 2.0, 4.0]
    "plant.kind" = ["kinematic", "wheels"]         # string values: separate base scenarios
    "follower.feedforward" = [false, true]         # booleans too
    "follower.beta" = [[2.0, 3.0], [4.0, 6.0]]     # a whole vector: one axis, its components
    [grid.gains]       # a table: keys that vary *together* (one axis; column "gains" = set 0, 1, ...)
    "follower.lambda" = [[2.0, 3.0], [4.0, 6.0]]
    "follower.m" = [[0.01, 0.01], [0.2, 0.2]]

    [random]           # every draw sets all of these
    "follower.pose[0]" = { uniform = [-0.5, 0.5] }
    "follower.pose[2]" = { normal = [1.57, 0.1] }      # [mean, std]
    "follower.m[0]" = { loguniform = [0.001, 1.0] }
    "sim.substeps" = { integers = [1, 4] }             # inclusive
    "leader.pose[1]" = { uniform = [-0.7, 0.7] }
    "follower.pose[1]" = { uniform = [-0.5, 0.5], relative_to = "leader.pose[1]" }

An entry with ``relative_to`` draws an offset: the run's value is the draw plus the value
that the named key has in the same run (a grid column, an earlier [random] entry, or the
base scenario), so a follower can start relative to a randomly placed leader. Its column
holds the value the run used.

Runs = grid points x samples x repeats (samples counts 1 when [random] is empty).

Run numbering (the table's ``run`` index, 0-based) is fixed by the file alone::

    run = ((point * samples) + draw) * repeats + repeat

where grid points are numbered in C order (the last axis fastest) over the axes in file
order, except that axes holding string or boolean values (``plant.kind``, ``follower.law``,
``follower.feedforward``, ...) come first: each combination of their values is a separate
base scenario, and its runs are one contiguous block, so a chunk never spans two bases.

Randomness (so that any run is computable alone: chunk sizes, worker counts, executors and
interruptions cannot change a result):

- the run's scenario seed (``sim.seed``, every random stream of the run: noise, random
  disturbances) is ``SeedSequence([seed, run]).generate_state(1, uint64)[0]``;
- draw j's values come from ``Generator(PCG64(SeedSequence([seed, j], spawn_key=(1,))))``,
  one value per [random] key in file order. Draw j is the same at every grid point and
  repeat (common random numbers: grid points are compared on the same draws; repeats of
  a point differ only in their seed).

:meth:`SweepSpec.scenario` gives any run's scenario, to rerun it alone with its full record.

The table (a pandas DataFrame, index ``run``): ``seed`` (uint64), one column per swept key
(named as the key; a whole-vector key gives one column per component, ``key[i]``; a zipped
table gives its set number under its name), ``d0`` [m] and ``alpha0`` [rad] (the initial
relative state, eqs. 7-8; of a formation: of the root and its first follower), every metric
of ``METRIC_NAMES`` (float64; NaN where the run never started), for a formation of
``[[robots]]`` every robot's metrics of its role as ``METRIC.ROBOT`` (``rms_e_d.f1``,
``rms_e_leader.lead``; docs/formations.md), and

- ``status``: ``"converged"``, ``"not-converged"`` (completed, not inside the bands),
  ``"invalid"`` (the run's scenario breaks a rule: it never started), ``"coincident"``
  (the front points met, d = 0: the run stopped), ``"diverged"`` (a non-finite value: the
  run stopped), ``"error"`` (any other failure the core reports; none is known);
- ``singular_engaged``: the singularity policy acted (``singular_samples > 0``);
- ``collision`` (a metric: 1.0 or 0.0, NaN where the run never started): two robots' axle
  midpoints came closer than ``2 robot.body_radius`` (``min_pair_distance < 2 body_radius``);
- ``front_points_close``: a follower's front point came closer than ``robot.l`` to its
  leader's (``min_d < l``);
- ``saturated``: some commanded input asked a wheel of either robot for more than the
  motor's no-load speed ``plant.free_speed``: ``max(peak_wheel_speed_leader,
  peak_wheel_speed_follower) > free_speed``, where a sample's wheel speed is
  (|v| + |omega| b / 2) / r (r = ``robot.wheel_radius``, b = ``robot.wheelbase``). It is
  computed whatever ``plant.kind`` (for the kinematic plant: the motors of the experiment
  could not have followed);
- ``message``: why the run did not complete ("" where it did).

A failing run is a row, never the end of the sweep.

Chunks, files and resuming: runs go in chunks of ``chunk_size`` (by default, locally, each
group's first chunk is 128 runs a thread and the next ones as many as the engine runs in
about a second, at most 2,500). With ``out``, the output is locked (``OUT.lock``: a second
process is refused, naming the first), and each finished chunk is written (parquet,
atomically, fsynced) to the sidecar folder ``OUT.parts/`` as ``runs-A-B.parquet`` (runs
A..B-1) and recorded with its checksum in ``OUT.parts/parts.jsonl`` before the next one is
counted; ``OUT.parts/manifest.json`` holds the sweep's digest (its resolved content: base
scenario, axes, seed, counts, build). At the end the parts are concatenated in run order
into ``OUT`` (parquet in row groups of 2,500 rows, or CSV when the name ends in ``.csv``;
written to a temporary file and renamed), and the folder is removed. Ctrl-C stops within a
block of runs (the engine is asked between blocks of about 0.1 s) and keeps every run that
finished, the interrupted chunk's included, whatever moment it lands at; ``resume=True``
checks every part against its record (a bad one is named on stderr and computed again),
computes only the runs not on disk and writes the same file, byte for byte, as an
uninterrupted sweep. A parts folder of a different sweep, or with a manifest lfsmc did not
write, is refused.

Executors: locally each chunk is one call of the Rust batch engine on ``workers`` threads
(the GIL released). With ``executor=`` (any ``concurrent.futures.Executor``, or a
``dask.distributed.Client``; the CLI's ``--scheduler ADDRESS``) each chunk is one task,
:func:`run_chunk`, running the same engine single-threaded on a worker, at most ``workers``
tasks in flight; chunks are written as they complete. The results are identical.

Progress: a tqdm bar on stderr (runs done, runs/s, time left), only when stderr is a
terminal (``progress=None``, the default) or when asked (``progress=True``).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from ..errors import ScenarioError
from .engine import run_chunk
from .executors import MAX_CHUNK, execute
from .spec import DISTRIBUTIONS, MAX_RUNS, MAX_WORKERS, Distribution, SweepSpec, as_spec, check_count, load_sweep
from .storage import DiskSink, MemorySink
from .table import STATUSES, read_results, results_base

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = [
    "DISTRIBUTIONS",
    "MAX_CHUNK",
    "MAX_RUNS",
    "MAX_WORKERS",
    "STATUSES",
    "Distribution",
    "SweepSpec",
    "load_sweep",
    "read_results",
    "results_base",
    "run_chunk",
    "sweep",
]


def sweep(
    spec: SweepSpec | str | os.PathLike[str] | Mapping[str, Any],
    *,
    out: str | os.PathLike[str] | None = None,
    workers: int | None = None,
    chunk_size: int | None = None,
    executor: Any = None,
    resume: bool = False,
    progress: bool | None = None,
) -> pd.DataFrame:
    """Runs a sweep; returns its table (one row per run, index ``run``).

    Parameters
    ----------
    spec : SweepSpec, path to a sweep TOML file, or a dict shaped like one
    out : path, optional
        ``.parquet`` or ``.csv``: write the table there, chunk by chunk (``OUT.parts/``),
        so an interruption keeps every finished run. Without it nothing is written.
    workers : int, optional
        Locally: threads of the batch engine (default: all cores). With ``executor``: chunks
        in flight (default: twice the executor's workers). 1 to ``MAX_WORKERS`` (1024).
    chunk_size : int, optional
        Runs per chunk (default: locally 128 per thread, then what the engine runs in about
        a second; with an executor the sweep in four chunks per task in flight), 1 to
        ``MAX_CHUNK`` (2,500). Never changes a result.
    executor : concurrent.futures.Executor or dask.distributed.Client, optional
        Run one task per chunk there instead of locally.
    resume : bool
        With ``out``: keep the chunks already in ``OUT.parts/`` and compute only the rest.
    progress : bool, optional
        Show a progress bar on stderr (default: when stderr is a terminal).

    Returns
    -------
    pandas.DataFrame
        The table (index ``run``; its columns in the module's docstring), every run of the
        sweep in run order; with ``out``, as written there.

    Raises
    ------
    ScenarioError
        A bad sweep, a bad argument, or a parts folder that cannot be resumed.
    OutputBusyError
        Another process is writing ``out`` (its lock file ``OUT.lock`` names it).
    FileError
        ``out`` cannot be written (the message names the file and the reason).
    KeyboardInterrupt
        On Ctrl-C, after the finished runs are on disk (with ``out``).
    """
    spec = as_spec(spec)
    workers = None if workers is None else check_count("workers", workers, 1, MAX_WORKERS)
    chunk_size = None if chunk_size is None else check_count("chunk_size", chunk_size, 1, MAX_CHUNK)
    progress = sys.stderr.isatty() if progress is None else progress
    if out is None:
        if resume:
            raise ScenarioError("resume: needs out (the file whose parts folder to resume)")
        sink = MemorySink()
        execute(spec, sink, workers=workers, chunk_size=chunk_size, executor=executor, progress=progress)
        return sink.frame()
    with DiskSink(spec, out, resume) as disk:
        execute(spec, disk, workers=workers, chunk_size=chunk_size, executor=executor, progress=progress)
        frame, _ = disk.finish(collect=True)
    return frame
