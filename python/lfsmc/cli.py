"""The ``lfsmc`` command line.

Every failure the user can cause ends as one line on stderr (``lfsmc: error: ...``) and a
non-zero exit: 2 for bad input, 3 for a run that stopped early, 130 for Ctrl-C. Never a
traceback.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import LfsmcError, ScenarioError
from .scenario import Scenario
from .sweep import STATUSES, load_sweep
from .sweep.executors import execute
from .sweep.spec import BUILTIN_SCENARIOS, check_count
from .sweep.storage import DiskSink

if TYPE_CHECKING:  # pragma: no cover
    from .simulate import SimulationResult

EXIT_BAD_INPUT = 2
EXIT_STOPPED_EARLY = 3
EXIT_INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    """argparse, but its usage errors are one line like every other error."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _load_scenario(text: str) -> Scenario:
    """A built-in scenario's name or a scenario TOML path."""
    if text in BUILTIN_SCENARIOS and not Path(text).exists():
        return BUILTIN_SCENARIOS[text]()
    return Scenario.from_toml(text)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .simulate import simulate

    result = simulate(_load_scenario(args.scenario))
    result.save(args.out)
    m = result.metrics()
    print(
        f"wrote {args.out}: {m['samples']} samples, converged={m['converged']}, "
        f"rms_e_d={m['rms_e_d']:.3e} m, rms_e_alpha={m['rms_e_alpha']:.3e} rad, "
        f"rms_e_leader={m['rms_e_leader']:.3e} m"
    )
    return _run_exit_code(result)


def _run_exit_code(result: SimulationResult) -> int:
    """0 for a run that completed; for one that stopped early, a line on stderr and 3."""
    if result.stop is None:
        return 0
    print(f"lfsmc: the run stopped early: {result.stop[1]}; the samples before it are saved", file=sys.stderr)
    return EXIT_STOPPED_EARLY


def _cmd_scenario(args: argparse.Namespace) -> int:
    sys.stdout.write(BUILTIN_SCENARIOS[args.name]().to_toml())
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduce import reproduce

    return _run_exit_code(reproduce(Path(args.out)))


def _cmd_plot(args: argparse.Namespace) -> int:
    from .plot import plot_run
    from .simulate import SimulationResult

    for path in plot_run(SimulationResult.load(args.run), Path(args.out)):
        print(path)
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    spec = load_sweep(args.sweep)
    workers = _workers(args.workers)
    chunk_size = None if args.chunk_size is None else check_count("--chunk-size", args.chunk_size, 1)
    client = _dask_client(args.scheduler)
    try:
        disk = DiskSink(spec, args.out, args.resume)
        began = time.perf_counter()
        try:
            computed = execute(spec, disk, workers=workers, chunk_size=chunk_size, executor=client,
                               progress=sys.stderr.isatty())
        except KeyboardInterrupt:
            print(
                f"lfsmc: interrupted: {disk.n_saved()} of {spec.n_runs} runs are saved in {disk.parts}; "
                "run the same command with --resume to finish",
                file=sys.stderr,
            )
            return EXIT_INTERRUPTED
        seconds = time.perf_counter() - began
        _, counts = disk.finish(collect=False)
    finally:
        if client is not None:
            client.close()
    summary = ", ".join(f"{counts[s]} {s}" for s in STATUSES if counts[s])
    rate = f", {computed / seconds:.0f} runs/s" if computed and seconds > 0 else ""
    print(f"wrote {args.out}: {spec.n_runs} runs ({summary}); {computed} computed in {seconds:.1f} s{rate}")
    return 0


def _workers(value: int | None) -> int | None:
    return None if value is None else check_count("--workers", value, 1)


def _out_path(text: str) -> Path:
    """An output file or folder whose parent folder exists (checked before a long
    computation, not after)."""
    out = Path(text)
    if not out.parent.is_dir():
        raise ScenarioError(f"--out {text}: no such folder {str(out.parent)!r}")
    return out


def _cmd_tune(args: argparse.Namespace) -> int:
    from .tune import TuneInterrupted, load_tune, report_dir, tune, write_report, write_tuned

    spec = load_tune(args.tune)
    workers = _workers(args.workers)
    out = _out_path(args.out)
    report = Path(args.report) if args.report else report_dir(out)
    began = time.perf_counter()
    try:
        result = tune(spec, workers=workers, progress=sys.stderr.isatty())
    except TuneInterrupted as stop:
        write_tuned(stop.result, out)
        write_report(stop.result, report)
        best = (f"the best gains so far (training cost {stop.result.cost:.4g})" if stop.result.generations
                else "the start gains (no generation finished)")
        print(f"lfsmc: interrupted after {stop.result.generations} of {spec.budget.generations} generations: "
              f"wrote {out} with {best}", file=sys.stderr)
        return EXIT_INTERRUPTED
    seconds = time.perf_counter() - began
    write_tuned(result, out)
    write_report(result, report)
    held = result.table.set_index(["set", "gains"])["cost"]
    print(
        f"wrote {out}: training cost {result.start_cost:.4g} -> {result.cost:.4g}, held-out "
        f"{held['held-out', 'start']:.4g} -> {held['held-out', 'tuned']:.4g}; {result.generations} generations x "
        f"{spec.budget.population} candidates on {spec.training.n_runs} runs in {seconds:.1f} s "
        f"(stop: {result.stop}); report in {report}"
    )
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from .compare import compare, load_compare, write_comparison

    spec = load_compare(args.compare)
    workers = _workers(args.workers)
    out = _out_path(args.out)
    began = time.perf_counter()
    result = compare(spec, workers=workers, progress=sys.stderr.isatty())
    seconds = time.perf_counter() - began
    write_comparison(result, out)
    print(f"wrote {out}/comparison.csv, comparison.md and figures: {len(spec.rows)} controllers x "
          f"{len(spec.conditions)} conditions in {seconds:.1f} s")
    return 0


def _dask_client(address: str | None) -> Any:
    """A client of the Dask scheduler at ``address`` (None without one)."""
    if address is None:
        return None
    try:
        from distributed import Client
    except ImportError:
        raise LfsmcError("--scheduler: needs Dask: pip install 'lfsmc[dask]'") from None
    try:
        return Client(address, timeout=30, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise LfsmcError(f"--scheduler {address}: cannot connect ({' '.join(str(exc).split())})") from None


def _cmd_plot_sweep(args: argparse.Namespace) -> int:
    from .plot import plot_sweep_file

    print(plot_sweep_file(Path(args.results), x=args.x, y=args.y, metric=args.metric, out=Path(args.out)))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = _Parser(prog="lfsmc", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("simulate", help="run one scenario and save its record to .npz")
    p.add_argument("scenario", help='a scenario TOML file, or "paper" / "experiment"')
    p.add_argument("--out", required=True, help="the .npz file to write")
    p.set_defaults(handler=_cmd_simulate)

    p = sub.add_parser("scenario", help="print a built-in scenario as TOML")
    p.add_argument("name", choices=sorted(BUILTIN_SCENARIOS))
    p.set_defaults(handler=_cmd_scenario)

    p = sub.add_parser("reproduce", help="run the paper's experiment and write its figures and metrics")
    p.add_argument("--out", default="reproduce", help="the output folder (default: ./reproduce)")
    p.set_defaults(handler=_cmd_reproduce)

    p = sub.add_parser("plot", help="draw the paper's figures for a saved run")
    p.add_argument("run", help="a .npz file written by lfsmc simulate")
    p.add_argument("--out", required=True, help="the output folder")
    p.set_defaults(handler=_cmd_plot)

    p = sub.add_parser("sweep", help="run a Monte-Carlo sweep file to a table")
    p.add_argument("sweep", help="a sweep TOML file")
    p.add_argument("--out", required=True, help="RESULTS.parquet, or .csv")
    p.add_argument("--workers", type=int, default=None, help="threads (local) or tasks in flight (cluster); default: all cores")
    p.add_argument("--chunk-size", type=int, default=None, help="runs per chunk (a chunk is written to disk when done)")
    p.add_argument("--resume", action="store_true", help="keep the chunks already done and compute only the rest")
    p.add_argument("--scheduler", default=None, help="a Dask scheduler address, e.g. tcp://host:8786")
    p.set_defaults(handler=_cmd_sweep)

    p = sub.add_parser("tune", help="tune a controller's gains by CMA-ES on a training set of scenarios")
    p.add_argument("tune", help="a tuning TOML file (docs/comparison.md)")
    p.add_argument("--out", required=True, help="the tuned scenario TOML to write")
    p.add_argument("--report", default=None, help="the report folder (default: OUT's name + -report, beside it)")
    p.add_argument("--workers", type=int, default=None, help="threads of the batch engine; default: all cores")
    p.set_defaults(handler=_cmd_tune)

    p = sub.add_parser("compare", help="tune controllers alike and compare them on held-out runs per condition")
    p.add_argument("compare", help="a comparison TOML file (docs/comparison.md)")
    p.add_argument("--out", required=True, help="the output folder (created if needed)")
    p.add_argument("--workers", type=int, default=None, help="threads of the batch engine; default: all cores")
    p.set_defaults(handler=_cmd_compare)

    p = sub.add_parser("plot-sweep", help="heatmap (two keys) or box plots (one key) of a sweep's metric")
    p.add_argument("results", help="a sweep's .parquet or .csv")
    p.add_argument("--x", required=True, help="the swept key on the x axis")
    p.add_argument("--y", default=None, help="the swept key on the y axis (heatmap); omit for box plots")
    p.add_argument("--metric", default="success", help='a metric column, or "success" (the rate of converged runs)')
    p.add_argument("--out", required=True, help="the PNG to write")
    p.set_defaults(handler=_cmd_plot_sweep)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lfsmc`` console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except KeyboardInterrupt:
        print("lfsmc: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (LfsmcError, OSError) as exc:
        message = " ".join(str(exc).split()) or type(exc).__name__
        print(f"lfsmc: error: {message}", file=sys.stderr)
        return EXIT_BAD_INPUT if isinstance(exc, (ScenarioError, OSError)) else 1


if __name__ == "__main__":
    sys.exit(main())
