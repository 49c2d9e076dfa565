"""Where a sweep's chunks run: locally, one batch-engine call per chunk on every core; or on
a ``concurrent.futures`` executor or a Dask cluster, one task per chunk with a bounded
number in flight. Either way each finished chunk goes to the sink as soon as it is back.

Ctrl-C is deferred (``lfsmc._signals.DeferredInterrupt``) while chunks run: it stops the
engine's batch at its next poll, and KeyboardInterrupt is raised only after every run that
finished has gone to the sink, whatever moment the signal hit (in the engine, between its
return and the write, during the write)."""

from __future__ import annotations

import concurrent.futures as cf
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any

from .._signals import DeferredInterrupt
from ..errors import ScenarioError
from .engine import ChunkInputs, ChunkResult, GroupBases, call_engine, invalid_result, run_chunk
from .table import TableBuilder

if TYPE_CHECKING:  # pragma: no cover
    from .spec import SweepSpec

#: Most runs in one chunk: writing a chunk's parquet part takes about 3 KB of memory a run
#: for a moment, so this keeps a sweep's peak within about 10 MB of a small sweep's.
MAX_CHUNK = 2_500

#: Local chunks are sized to take about this long in the engine: each chunk also costs
#: about 10 ms of table and file work (1 % of it), and the progress bar moves once a chunk.
CHUNK_SECONDS = 1.0

#: How often the wait for an executor's tasks looks for a Ctrl-C [s].
POLL_SECONDS = 0.05

#: What a chunk's result is handed to: (its first run, its inputs, the engine's result).
Finish = Callable[[int, ChunkInputs, ChunkResult], None]


def execute(
    spec: SweepSpec, sink: Any, *, workers: int | None, chunk_size: int | None, executor: Any, progress: bool
) -> int:
    """Runs every chunk not yet in ``sink``, handing each finished one to it.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    sink : MemorySink or DiskSink
        Where the chunks go (:mod:`lfsmc.sweep.storage`): its ``done()`` ranges are skipped,
        each chunk's rows go to its ``write(a, b, table)``.
    workers : int or None
        Locally: the engine's threads (None: every core); with ``executor``: the chunks in
        flight (None: twice the executor's workers).
    chunk_size : int or None
        Runs per chunk (None: sized as :class:`ChunkSizer` or :func:`executor_chunk` do).
    executor : concurrent.futures.Executor, dask.distributed.Client or None
        Where the tasks run (None: locally).
    progress : bool
        Show a tqdm bar on stderr.

    Returns
    -------
    int
        The number of runs computed (written to the sink) by this call, invalid ones included.

    Raises
    ------
    ScenarioError
        ``executor`` is neither kind.
    KeyboardInterrupt
        On Ctrl-C, after every run that finished has gone to the sink.
    """
    from tqdm import tqdm

    done = sink.done()
    bases = GroupBases(spec)
    rows = TableBuilder(spec)
    bar = tqdm(
        total=spec.n_runs,
        initial=sum(b - a for a, b in done),
        unit="runs",
        disable=not progress,
        file=sys.stderr,
        dynamic_ncols=True,
        smoothing=0.05,
        mininterval=0.25,
    )
    computed = 0

    def finish(a: int, inputs: ChunkInputs, result: ChunkResult) -> None:
        nonlocal computed
        n = len(result.kinds)
        if n:
            sink.write(a, a + n, rows(inputs, bases(inputs.group)[0], result))
            computed += n
            bar.update(n)

    def jobs(size: Callable[[int], int]) -> Iterator[tuple[int, ChunkInputs]]:
        return ((a, ChunkInputs(spec, a, b)) for a, b in plan_chunks(spec, done, size))

    try:
        with DeferredInterrupt() as stop:
            if executor is None:
                sizer = ChunkSizer(workers, chunk_size)
                _run_locally(jobs(sizer), bases, workers or 0, sizer, finish, stop)
            else:
                executor, in_flight = resolve_executor(executor, workers)
                chunk = chunk_size or executor_chunk(spec.n_runs, in_flight)
                _run_on_executor(jobs(lambda group: chunk), bases, executor, in_flight, finish, stop)
            stop.check()  # a Ctrl-C after the last chunk's last poll
    finally:
        bar.close()
    return computed


class ChunkSizer:
    """Runs per local chunk: ``chunk_size`` if given; else 128 a thread for a group's first
    chunk, then what the engine ran in about CHUNK_SECONDS on the group's previous chunk
    (groups can differ tenfold: the wheel-level plant against ideal unicycles).

    ``sizer(group)`` is the length of that group's next chunk, at most :data:`MAX_CHUNK`.

    Parameters
    ----------
    threads : int or None
        The engine's threads (None: every core), for the first chunk's size.
    chunk_size : int or None
        A fixed size for every chunk (None: sized by the engine's rate).
    """

    def __init__(self, threads: int | None, chunk_size: int | None) -> None:
        self.fixed = chunk_size
        self.first = min(128 * (threads or os.cpu_count() or 1), MAX_CHUNK)
        self.rates: dict[int, float] = {}  # runs per second, by group

    def __call__(self, group: int) -> int:
        if self.fixed:
            return self.fixed
        rate = self.rates.get(group)
        return self.first if rate is None else max(1, min(math.floor(rate * CHUNK_SECONDS), MAX_CHUNK))

    def record(self, group: int, runs: int, seconds: float) -> None:
        """Records that the engine ran ``runs`` runs of ``group`` in ``seconds`` (its rate for
        the group's next chunk; an empty or instant call is ignored).

        Parameters
        ----------
        group : int
            The group of the chunk.
        runs : int
            The runs that finished.
        seconds : float
            The wall time of the engine's call [s].
        """
        if runs and seconds > 0:
            self.rates[group] = runs / seconds


def _run_locally(
    jobs: Iterator[tuple[int, ChunkInputs]],
    bases: GroupBases,
    threads: int,
    sizer: ChunkSizer,
    finish: Finish,
    stop: DeferredInterrupt,
) -> None:
    """One engine call per chunk, here, on ``threads`` threads (0: every core). On Ctrl-C the
    runs of the interrupted chunk that finished are handed on before KeyboardInterrupt."""
    for a, inputs in jobs:
        stop.check()
        base, error = bases(inputs.group)
        if base is None:
            finish(a, inputs, invalid_result(len(inputs.runs), error))
            continue
        began = time.perf_counter()
        result, interrupted = call_engine(base, inputs.keys, inputs.values, inputs.seeds, threads)
        sizer.record(inputs.group, len(result.kinds), time.perf_counter() - began)
        finish(a, inputs, result)
        if interrupted or stop():
            raise KeyboardInterrupt


def _run_on_executor(
    jobs: Iterator[tuple[int, ChunkInputs]],
    bases: GroupBases,
    executor: Any,
    in_flight: int,
    finish: Finish,
    stop: DeferredInterrupt,
) -> None:
    """One :func:`run_chunk` task per chunk, at most ``in_flight`` submitted at a time, each
    handed on as it completes (in any order: the sinks key chunks by their runs). On Ctrl-C
    the chunks already back are handed on, the others cancelled, then KeyboardInterrupt."""
    pending: dict[Any, tuple[int, ChunkInputs]] = {}

    def submit() -> None:
        while len(pending) < in_flight and not stop():
            job = next(jobs, None)
            if job is None:
                return
            a, inputs = job
            base, error = bases(inputs.group)
            if base is None:
                finish(a, inputs, invalid_result(len(inputs.runs), error))
                continue
            f = executor.submit(run_chunk, base, inputs.keys, inputs.values, inputs.seeds, 1)
            pending[f] = (a, inputs)

    try:
        submit()
        while pending:
            # with a timeout: the deferred Ctrl-C is seen within a poll
            ready, _ = cf.wait(list(pending), timeout=POLL_SECONDS, return_when=cf.FIRST_COMPLETED)
            for f in ready:
                a, inputs = pending.pop(f)
                if stop() and f.exception() is not None:
                    continue  # a task the stop itself cut short (a thread pool shares the signal)
                finish(a, inputs, f.result())
            stop.check()
            submit()
    finally:
        for f in pending:
            f.cancel()


def plan_chunks(spec: SweepSpec, done: list[tuple[int, int]], size: Callable[[int], int]) -> Iterator[tuple[int, int]]:
    """The chunks still to run: the runs not in ``done``, in run order, inside one group
    each; ``size(group)`` is asked for each chunk's length as it is planned.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    done : list of (int, int)
        Ranges of runs (a, b) already computed, b exclusive.
    size : callable
        ``size(group)``: the next chunk's number of runs.

    Yields
    ------
    a, b : int
        Each chunk's first run and one past its last.
    """
    per = spec.runs_per_group
    for g in range(spec.n_groups):
        for a, b in _gaps(sorted(done), g * per, (g + 1) * per):
            while a < b:
                end = min(a + size(g), b)
                yield a, end
                a = end


def _gaps(done: list[tuple[int, int]], lo: int, hi: int) -> list[tuple[int, int]]:
    """The ranges of lo..hi-1 not covered by the sorted ranges ``done``."""
    gaps, at = [], lo
    for a, b in done:
        if b <= at or a >= hi:
            continue
        if a > at:
            gaps.append((at, a))
        at = max(at, b)
    if at < hi:
        gaps.append((at, hi))
    return gaps


def executor_chunk(n_runs: int, in_flight: int) -> int:
    """Runs per task: about four chunks per task slot in flight, so the workers stay busy to
    the end, at most MAX_CHUNK.

    Parameters
    ----------
    n_runs : int
        The sweep's runs.
    in_flight : int
        The tasks kept in flight.

    Returns
    -------
    int
        ``ceil(n_runs / (4 in_flight))``, within 1 to :data:`MAX_CHUNK`.
    """
    return max(1, min(math.ceil(n_runs / (4 * in_flight)), MAX_CHUNK))


def resolve_executor(executor: Any, workers: int | None) -> tuple[Any, int]:
    """A concurrent.futures-style executor and the number of chunks to keep in flight.

    Parameters
    ----------
    executor : concurrent.futures.Executor or dask.distributed.Client
        Anything with ``submit`` (a Client gives its ``get_executor()``).
    workers : int or None
        The chunks to keep in flight (None: twice the executor's workers: a Client's
        threads, an executor's ``_max_workers``, else the cores).

    Returns
    -------
    executor : concurrent.futures.Executor
        What the tasks are submitted to.
    in_flight : int
        The chunks kept in flight.

    Raises
    ------
    ScenarioError
        ``executor`` has no ``submit`` and is no Client.
    """
    if hasattr(executor, "get_executor") and hasattr(executor, "nthreads"):  # dask.distributed.Client
        slots = sum(executor.nthreads().values()) or 1
        return executor.get_executor(), workers or 2 * slots
    if not hasattr(executor, "submit"):
        raise ScenarioError(
            f"executor: must be a concurrent.futures.Executor or a dask.distributed.Client (got {type(executor).__name__})"
        )
    slots = getattr(executor, "_max_workers", None) or os.cpu_count() or 1
    return executor, workers or 2 * slots
