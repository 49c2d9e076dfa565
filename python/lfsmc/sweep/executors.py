"""Where a sweep's chunks run: locally, one batch-engine call per chunk on every core; or on
a ``concurrent.futures`` executor or a Dask cluster, one task per chunk with a bounded
number in flight. Either way each finished chunk goes to the sink as soon as it is back."""

from __future__ import annotations

import concurrent.futures as cf
import math
import os
import sys
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any

from ..errors import ScenarioError
from .engine import ChunkInputs, ChunkResult, GroupBases, call_engine, invalid_result, run_chunk
from .table import TableBuilder

if TYPE_CHECKING:  # pragma: no cover
    from .spec import SweepSpec

#: Most runs in one chunk.
MAX_CHUNK = 10_000

#: What a chunk's result is handed to: (its first run, its inputs, the engine's result).
Finish = Callable[[int, ChunkInputs, ChunkResult], None]


def execute(spec: SweepSpec, sink: Any, *, workers: int | None, chunk_size: int | None,
            executor: Any, progress: bool) -> int:
    """Runs every chunk not yet in ``sink``; returns the number of runs computed."""
    from tqdm import tqdm

    done = sink.done()
    in_flight = 0
    if executor is not None:
        executor, in_flight = resolve_executor(executor, workers)
    chunk = chunk_size or (default_chunk(spec.n_runs, workers) if executor is None
                           else executor_chunk(spec.n_runs, in_flight))
    bases = GroupBases(spec)
    rows = TableBuilder(spec)
    jobs = ((a, ChunkInputs(spec, a, b)) for a, b in plan_chunks(spec, done, chunk))
    bar = tqdm(total=spec.n_runs, initial=sum(b - a for a, b in done), unit="runs", disable=not progress,
               file=sys.stderr, dynamic_ncols=True, smoothing=0.05, mininterval=0.25)
    computed = 0

    def finish(a: int, inputs: ChunkInputs, result: ChunkResult) -> None:
        nonlocal computed
        n = len(result.kinds)
        if n:
            sink.write(a, a + n, rows(inputs, bases(inputs.group)[0], result))
            computed += n
            bar.update(n)

    try:
        if executor is None:
            _run_locally(jobs, bases, workers or 0, finish)
        else:
            _run_on_executor(jobs, bases, executor, in_flight, finish)
    finally:
        bar.close()
    return computed


def _run_locally(jobs: Iterator[tuple[int, ChunkInputs]], bases: GroupBases, threads: int, finish: Finish) -> None:
    """One engine call per chunk, here, on ``threads`` threads (0: every core). On Ctrl-C the
    runs of the interrupted chunk that finished are handed on before KeyboardInterrupt."""
    for a, inputs in jobs:
        base, base_json, error = bases(inputs.group)
        if base is None:
            finish(a, inputs, invalid_result(len(inputs.runs), error))
            continue
        result, interrupted = call_engine(base_json, inputs.keys, inputs.values, inputs.seeds, threads)
        finish(a, inputs, result)
        if interrupted:
            raise KeyboardInterrupt


def _run_on_executor(jobs: Iterator[tuple[int, ChunkInputs]], bases: GroupBases, executor: Any,
                     in_flight: int, finish: Finish) -> None:
    """One :func:`run_chunk` task per chunk, at most ``in_flight`` submitted at a time, each
    handed on as it completes (in any order: the sinks key chunks by their runs)."""
    pending: dict[Any, tuple[int, ChunkInputs]] = {}

    def submit() -> None:
        while len(pending) < in_flight:
            job = next(jobs, None)
            if job is None:
                return
            a, inputs = job
            base, base_json, error = bases(inputs.group)
            if base is None:
                finish(a, inputs, invalid_result(len(inputs.runs), error))
                continue
            f = executor.submit(run_chunk, base_json, inputs.keys, inputs.values, inputs.seeds, 1)
            pending[f] = (a, inputs)

    try:
        submit()
        while pending:
            ready, _ = cf.wait(list(pending), return_when=cf.FIRST_COMPLETED)
            for f in ready:
                a, inputs = pending.pop(f)
                finish(a, inputs, f.result())
            submit()
    finally:
        for f in pending:
            f.cancel()


def plan_chunks(spec: SweepSpec, done: list[tuple[int, int]], chunk: int) -> list[tuple[int, int]]:
    """The chunks still to run: the runs not in ``done``, in run order, inside one group each."""
    per = spec.runs_per_group
    done = sorted(done)
    out = []
    for g in range(spec.n_groups):
        lo, hi = g * per, (g + 1) * per
        gaps, at = [], lo
        for a, b in done:
            if b <= at or a >= hi:
                continue
            if a > at:
                gaps.append((at, a))
            at = max(at, b)
        if at < hi:
            gaps.append((at, hi))
        for a0, b0 in gaps:
            out += [(a, min(a + chunk, b0)) for a in range(a0, b0, chunk)]
    return out


def default_chunk(n_runs: int, threads: int | None) -> int:
    """Local runs per chunk: about 1/200 of the sweep, at least 128 a thread (below that the
    per-chunk table and file work is a large part of a chunk of short runs), at most 10,000."""
    width = threads or os.cpu_count() or 1
    return max(1, min(max(math.ceil(n_runs / 200), 128 * width), MAX_CHUNK))


def executor_chunk(n_runs: int, in_flight: int) -> int:
    """Runs per task: about four chunks per task slot in flight, so the workers stay busy to
    the end, at most 10,000."""
    return max(1, min(math.ceil(n_runs / (4 * in_flight)), MAX_CHUNK))


def resolve_executor(executor: Any, workers: int | None) -> tuple[Any, int]:
    """A concurrent.futures-style executor and the number of chunks to keep in flight."""
    if hasattr(executor, "get_executor") and hasattr(executor, "nthreads"):  # dask.distributed.Client
        slots = sum(executor.nthreads().values()) or 1
        return executor.get_executor(), workers or 2 * slots
    if not hasattr(executor, "submit"):
        raise ScenarioError(
            f"executor: must be a concurrent.futures.Executor or a dask.distributed.Client (got {type(executor).__name__})"
        )
    slots = getattr(executor, "_max_workers", None) or os.cpu_count() or 1
    return executor, workers or 2 * slots
