"""The ``lfsmc`` command line.

Every failure ends as one line on stderr (``lfsmc: error: ...``) and a non-zero exit: 2 for
bad input (a file or argument that breaks a rule, or a file that cannot be read or
written), 3 for a run that stopped early, 69 for a feature whose optional dependency is not
installed (the line names the extra: ``pip install ".[tune]"``), 75 for an output that another
lfsmc process is writing, 70 for an internal error (a bug: one line asking to report it), 130
for Ctrl-C, 143 for SIGTERM.
Never a traceback (``LFSMC_BACKTRACE=1`` shows one for an internal error). Every output is
checked before work starts: a file output must be a regular file or a new name in a folder
that exists, a folder output a folder or a new name (``lfsmc._files``).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import logging
import os
import re
import socket
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import _lfsmc, _signals
from ._files import check_output, check_output_folder, checked_path, show_path, written_together
from .errors import FileError, InternalError, LfsmcError, MissingExtraError, OutputBusyError, ScenarioError
from .scenario import Scenario
from .sweep import STATUSES, load_sweep
from .sweep.executors import MAX_CHUNK, execute
from .sweep.spec import BUILTIN_SCENARIOS, MAX_WORKERS, check_count, show
from .sweep.storage import DiskSink

if TYPE_CHECKING:  # pragma: no cover
    from .simulate import SimulationResult

EXIT_ERROR = 1
EXIT_BAD_INPUT = 2
EXIT_STOPPED_EARLY = 3
EXIT_INTERNAL = 70  # EX_SOFTWARE
EXIT_BUSY = 75  # EX_TEMPFAIL: try again when the other process is done
EXIT_MISSING_EXTRA = 69  # EX_UNAVAILABLE: an optional dependency is not installed (the line names its extra)
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141  # as a shell reports a command killed by SIGPIPE

#: Seconds to wait for a Dask scheduler's port, then for its handshake.
SCHEDULER_CONNECT_SECONDS = 5.0
SCHEDULER_HANDSHAKE_SECONDS = 10.0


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

    out = checked_path(args.out, "--out")
    if out.is_dir():
        raise FileError(f"--out: {show_path(out)}: is a folder (give the .npz file to write)")
    check_output(out, "--out")
    result = simulate(_load_scenario(args.scenario))
    result.save(out)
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

    return _run_exit_code(reproduce(check_output_folder(args.out, "--out")))


def _cmd_plot(args: argparse.Namespace) -> int:
    from .plot import plot_run
    from .simulate import SimulationResult

    out = check_output_folder(args.out, "--out")
    result = SimulationResult.load(args.run)
    try:
        paths = plot_run(result, out)
    except ScenarioError as exc:
        if len(result.t):
            raise
        raise ScenarioError(f"{show_path(args.run)}: {exc}") from None
    for path in paths:
        print(path)
    return 0


def _cmd_animate(args: argparse.Namespace) -> int:
    from .animate import animate_run, check_options, check_out, frame_count
    from .simulate import SimulationResult

    out = checked_path(args.out, "--out")
    suffix = check_out(out, "--")  # before the run is read
    check_output(out, "--out")
    fps, speed, trail, dpi = check_options(args.fps, args.speed, args.trail, args.dpi, suffix=suffix, prefix="--")
    result = SimulationResult.load(args.run)
    try:
        path = animate_run(
            result, out, fps=fps, speed=speed, trail=trail, dpi=dpi, progress=sys.stderr.isatty(), option_prefix="--"
        )
    except ScenarioError as exc:
        if len(result.t):
            raise
        raise ScenarioError(f"{show_path(args.run)}: {exc}") from None
    duration = float(result.t[-1] - result.t[0])
    print(
        f"wrote {show_path(path)}: {frame_count(duration, fps, speed)} frames at {fps:g} frames/s "
        f"(t = 0 to {duration:g} s at x{speed:g} speed)"
    )
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    workers = _workers(args.workers)
    chunk_size = None if args.chunk_size is None else check_count("--chunk-size", args.chunk_size, 1, MAX_CHUNK)
    out = checked_path(args.out, "--out")
    check_output(out, "--out")
    spec = load_sweep(args.sweep)
    client = _dask_client(args.scheduler)
    try:
        with DiskSink(spec, out, args.resume) as disk:
            began = time.perf_counter()
            try:
                computed = execute(
                    spec, disk, workers=workers, chunk_size=chunk_size, executor=client, progress=sys.stderr.isatty()
                )
            except KeyboardInterrupt as stop:
                print(
                    f"lfsmc: {_signals.said(stop)}: {disk.n_saved()} of {spec.n_runs} runs are saved in "
                    f"{show_path(disk.parts)}; run the same command with --resume to finish",
                    file=sys.stderr,
                )
                return _signals.exit_code(stop)
            seconds = time.perf_counter() - began
            try:
                _, counts = disk.finish(collect=False)
            except KeyboardInterrupt as stop:
                if disk.written:  # only the removal of the parts was left: the next sweep ends it
                    print(
                        f"lfsmc: {_signals.said(stop)} after {show_path(out)} was written: all {spec.n_runs} runs "
                        "are in it",
                        file=sys.stderr,
                    )
                else:
                    print(
                        f"lfsmc: {_signals.said(stop)} while writing {show_path(out)}: all {spec.n_runs} runs are "
                        f"saved in {show_path(disk.parts)}; run the same command with --resume to write it",
                        file=sys.stderr,
                    )
                return _signals.exit_code(stop)
    finally:
        if client is not None:
            client.close()
    summary = ", ".join(f"{counts[s]} {s}" for s in STATUSES if counts[s])
    rate = f", {computed / seconds:.0f} runs/s" if computed and seconds > 0 else ""
    print(f"wrote {args.out}: {spec.n_runs} runs ({summary}); {computed} computed in {seconds:.1f} s{rate}")
    return 0


def _workers(value: int | None) -> int | None:
    return None if value is None else check_count("--workers", value, 1, MAX_WORKERS)


def _out_file(text: str, what: str = "--out") -> Path:
    """An output file: a regular file or a new name in a folder that exists (checked before
    a long computation, not after)."""
    out = checked_path(text, what)
    if out.is_dir():
        raise FileError(f"{what}: {show_path(out)}: is a folder (give the file to write)")
    check_output(out, what)
    return out


def _cmd_tune(args: argparse.Namespace) -> int:
    from .tune import TuneInterrupted, load_tune, report_dir, tune, write_report, write_tuned
    from .tune.checkpoint import Checkpoint, tune_digest
    from .tune.search import require_cma

    spec = load_tune(args.tune)
    workers = _workers(args.workers)
    out = _out_file(args.out)
    report = check_output_folder(args.report if args.report else report_dir(out), "--report")
    require_cma()  # before the checkpoint: a missing extra leaves nothing beside the output
    began = time.perf_counter()
    with Checkpoint(out, "tune", tune_digest(spec), args.resume) as checkpoint:  # and the output's lock
        try:
            result = tune(spec, workers=workers, progress=sys.stderr.isatty(), checkpoint=checkpoint)
        except TuneInterrupted as stop:
            r = stop.result
            best = f"; the best so far has training cost {r.cost:.4g}" if r.generations else ""
            print(
                f"lfsmc: {_signals.said(stop)} after {r.generations} of {spec.budget.generations} generations: "
                f"{show_path(out)} is unchanged; the finished generations are saved in "
                f"{show_path(checkpoint.folder)}{best}; run the same command with --resume to continue",
                file=sys.stderr,
            )
            return _signals.exit_code(stop)
        # the file and its report: all new, or as they were
        with _complete_or_said(out, checkpoint.retire) as then, written_together(then=then):
            write_tuned(result, out)
            write_report(result, report)
        if then.stopped is not None:
            return then.stopped
    seconds = time.perf_counter() - began
    assert result.table is not None  # tune() returns its result with the start-against-tuned table
    held = result.table.set_index(["set", "gains"])["cost"]
    print(
        f"wrote {out}: training cost {result.start_cost:.4g} -> {result.cost:.4g}, held-out "
        f"{held['held-out', 'start']:.4g} -> {held['held-out', 'tuned']:.4g}; {result.generations} generations x "
        f"{spec.budget.population} candidates on {spec.training.n_runs} runs in {seconds:.1f} s "
        f"(stop: {result.stop}); report in {report}"
    )
    return 0


# the steps of _cmd_tune (a checkpoint, the interruption's one line, the outputs written
# together through _complete_or_said): the shape repeats, what each says differs
def _cmd_compare(args: argparse.Namespace) -> int:
    from .compare import compare, load_compare, write_comparison
    from .tune.checkpoint import Checkpoint, compare_digest
    from .tune.search import require_cma

    spec = load_compare(args.compare)
    workers = _workers(args.workers)
    out = check_output_folder(args.out, "--out")
    if any(row.gains for row in spec.rows):
        require_cma()  # before the checkpoint: a missing extra leaves nothing beside the output
    began = time.perf_counter()
    with Checkpoint(out, "compare", compare_digest(spec), args.resume) as checkpoint:  # and the output's lock
        try:
            result = compare(spec, workers=workers, progress=sys.stderr.isatty(), checkpoint=checkpoint)
        except KeyboardInterrupt as stop:
            print(
                f"lfsmc: {_signals.said(stop)}: {show_path(out)} is unchanged; the finished tunings' "
                f"generations and held-out evaluations are saved in {show_path(checkpoint.folder)}; run the "
                "same command with --resume to continue",
                file=sys.stderr,
            )
            return _signals.exit_code(stop)
        # every file of the folder: all new, or as they were
        with _complete_or_said(out, checkpoint.retire) as then, written_together(then=then):
            write_comparison(result, out)
        if then.stopped is not None:
            return then.stopped
    seconds = time.perf_counter() - began
    print(
        f"wrote {out}/comparison.csv, comparison.md and figures: {len(spec.rows)} controllers x "
        f"{len(spec.conditions)} conditions in {seconds:.1f} s"
    )
    return 0


class _Retire:
    """The ``then`` of a command's :func:`written_together`: retires the checkpoint once the
    outputs are in place and remembers that they are (``done``); ``stopped`` is the exit
    code of a signal that came during the renames (held, raised after them)."""

    def __init__(self, retire: Callable[[], None]) -> None:
        self.retire, self.done, self.stopped = retire, False, None  # type: Callable[[], None], bool, int | None

    def __call__(self) -> None:
        self.done = True
        self.retire()


@contextlib.contextmanager
def _complete_or_said(out: Path, retire: Callable[[], None]) -> Iterator[_Retire]:
    """A signal held during the outputs' renames is raised after them: the outputs are then
    complete, and the one line says so (as a sweep's does), not that they are unchanged."""
    then = _Retire(retire)
    try:
        yield then
    except KeyboardInterrupt as stop:
        if not then.done:
            raise
        print(f"lfsmc: {_signals.said(stop)} after {show_path(out)} was written: it is complete", file=sys.stderr)
        then.stopped = _signals.exit_code(stop)


_ADDRESS = re.compile(r"(?:(?P<scheme>tcp|tls)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(?P<port>[0-9]{1,5})")


def _dask_client(address: str | None) -> Any:
    """A client of the Dask scheduler at ``address`` (None without one): the address is
    checked, then its port tried for a few seconds, before Dask is asked to connect (Dask
    alone waits its whole timeout for a port that refuses, then fails in a destructor)."""
    if address is None:
        return None
    m = _ADDRESS.fullmatch(address)
    if (
        m and not m["host"].startswith("[") and (len(m["host"]) > 253 or any(len(x) > 63 for x in m["host"].split(".")))
    ):  # the resolver would fail with a traceback-like error, or hang on a long name
        raise ScenarioError(
            f"--scheduler: {show(address)}: a host name has at most 253 characters, each of its labels (between the "
            "dots) at most 63"
        )
    if not m or not 0 < int(m["port"]) < 65536:
        raise ScenarioError(
            f"--scheduler: {show(address)}: must be HOST:PORT, tcp://HOST:PORT or tls://HOST:PORT "
            "(e.g. tcp://127.0.0.1:8786)"
        )
    try:
        from distributed import Client
    except ImportError:
        raise MissingExtraError.of("--scheduler", "Dask (the distributed package)", "dask") from None
    host, port = m["host"].strip("[]"), int(m["port"])
    try:
        socket.create_connection((host, port), timeout=SCHEDULER_CONNECT_SECONDS).close()
    except socket.gaierror as exc:
        raise LfsmcError(f"--scheduler {address}: cannot connect (unknown host: {exc.strerror})") from None
    except TimeoutError:
        raise LfsmcError(
            f"--scheduler {address}: cannot connect (no answer in {SCHEDULER_CONNECT_SECONDS:g} s)"
        ) from None
    except OSError as exc:
        raise LfsmcError(f"--scheduler {address}: cannot connect ({exc.strerror or exc})") from None
    # Dask waits for the scheduler's handshake without a timeout (a port that accepts and
    # never speaks hangs it): the client is made on a daemon thread and given a deadline
    made: dict[str, Any] = {}

    def connect() -> None:
        try:
            made["client"] = Client(address, timeout=SCHEDULER_HANDSHAKE_SECONDS, set_as_default=False)
        except BaseException as exc:
            made["error"] = exc

    worker = threading.Thread(target=connect, name="lfsmc-dask-connect", daemon=True)
    worker.start()
    worker.join(SCHEDULER_HANDSHAKE_SECONDS + 1.0)
    if "client" in made:
        return made["client"]
    if "error" in made:
        reason = " ".join(str(made["error"]).split())[:200] or type(made["error"]).__name__
    else:
        reason = f"no handshake in {SCHEDULER_HANDSHAKE_SECONDS:g} s"
    raise LfsmcError(f"--scheduler {address}: not a Dask scheduler, or it did not answer ({reason})")


def _cmd_plot_sweep(args: argparse.Namespace) -> int:
    from ._files import figure_format
    from .plot import plot_sweep_file

    out = checked_path(args.out, "--out")
    figure_format(out)
    check_output(out, "--out")
    print(plot_sweep_file(Path(args.results), x=args.x, y=args.y, metric=args.metric, out=out))
    return 0


def _cmd_irsim(args: argparse.Namespace) -> int:
    from .adapters import irsim

    out = _out_file(args.out)
    scenario = _load_scenario(args.scenario)
    env = irsim.make(args.world, display=args.display, external=args.external)
    try:
        if args.external:
            external = irsim.run_external(env, scenario, t_final=args.t_final, render=args.display)
            result, first = external.result, external.first_collision
            hits = "no collisions" if first is None else f"first collision at t = {first:g} s"
            how = f"lfsmc's loop, IR-SIM {irsim.version()} drawing and detecting: {hits}"
        else:
            result = irsim.run(env, scenario, t_final=args.t_final, render=args.display)
            how = f"IR-SIM {irsim.version()}'s loop"
    finally:
        env.end(2.0 if args.display else 0.0)
    result.save(out)
    m = result.metrics()
    print(
        f"wrote {args.out}: {m['samples']} samples ({how}), converged={m['converged']}, "
        f"rms_e_d={m['rms_e_d']:.3e} m, rms_e_alpha={m['rms_e_alpha']:.3e} rad, rms_e_leader={m['rms_e_leader']:.3e} m"
    )
    return _run_exit_code(result)


def _cmd_export(args: argparse.Namespace) -> int:
    from .export import export_mcap
    from .simulate import SimulationResult

    out = _out_file(args.out)
    run = SimulationResult.load(args.run)
    counts = export_mcap(run, out, ros2=args.ros2, epoch_ns=args.epoch_ns, frame=args.frame, option_prefix="--")
    print(
        f"wrote {args.out}: {len(counts)} topics, {sum(counts.values())} messages"
        f" ({'ROS 2 messages' if args.ros2 else 'Foxglove JSON schemas'})"
    )
    return 0


def _cmd_formation(args: argparse.Namespace) -> int:
    from .formation import formation

    base = _load_scenario(args.base)
    scenario = formation(
        args.shape, args.n, args.spacing, angle=args.angle, jitter=args.jitter, seed=args.seed, base=base, prefix="--"
    )
    sys.stdout.write(scenario.to_toml())
    return 0


#: Stands for matplotlib on the Agg backend among a command's ``libraries`` (see
#: :func:`_import_libraries`).
FIGURES = "figures"


def _import_libraries(libraries: Sequence[str]) -> None:
    """Imports the libraries a command will (its parser's ``libraries``), a signal meanwhile
    held and raised once all are in; a library that is not installed is left to the
    command, whose one line names the extra.

    Elsewhere they are imported where first used (``lfsmc --help`` and a plain run start
    fast), and a Ctrl-C inside an import lands in the library's own code: numpy's C modules
    turn it into an ImportError, cma's bare ``except:`` swallows it, a ``namedtuple`` or
    ``exec`` on the way makes Python end the process by SIGINT after its one line."""
    with _signals.held():
        for name in libraries:
            try:
                if name == FIGURES:
                    from .plot import pyplot

                    pyplot()
                else:
                    importlib.import_module(name)
            except ImportError:
                continue


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = _Parser(prog="lfsmc", description=__doc__.splitlines()[0])
    parser.add_argument(
        "-V",
        "--version",
        action="version",
        version=_lfsmc.BUILD,
        help="print the version and the numerics of this build, then exit",
    )
    # one add_parser block a command, declaring all its arguments: the blocks (--out, --workers,
    # --resume, ...) repeat by design, each with its own help text
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("simulate", help="run one scenario and save its record to .npz")
    p.add_argument("scenario", help='a scenario TOML file, or "paper" / "experiment"')
    p.add_argument("--out", required=True, help="the .npz file to write")
    p.set_defaults(handler=_cmd_simulate, libraries=("lfsmc.simulate",))

    p = sub.add_parser("scenario", help="print a built-in scenario as TOML")
    p.add_argument("name", choices=sorted(BUILTIN_SCENARIOS))
    p.set_defaults(handler=_cmd_scenario)

    p = sub.add_parser("reproduce", help="run the paper's experiment and write its figures and metrics")
    p.add_argument("--out", default="reproduce", help="the output folder (default: ./reproduce)")
    p.set_defaults(handler=_cmd_reproduce, libraries=("lfsmc.reproduce", FIGURES))

    p = sub.add_parser("plot", help="draw the paper's figures for a saved run")
    p.add_argument("run", help="a .npz file written by lfsmc simulate")
    p.add_argument("--out", required=True, help="the output folder")
    p.set_defaults(handler=_cmd_plot, libraries=("lfsmc.simulate", FIGURES))

    p = sub.add_parser("animate", help="animate a saved run (any number of robots) to a .gif or .mp4")
    p.add_argument("run", help="a .npz file written by lfsmc simulate")
    p.add_argument("--out", required=True, help='the .gif or .mp4 to write (.mp4: pip install ".[animate]")')
    p.add_argument(
        "--fps",
        type=float,
        default=None,
        help="frames a second of video, 0.01 to 100 (default 10 for a .gif, 25 for an .mp4)",
    )
    p.add_argument(
        "--speed", type=float, default=1.0, help="seconds of run a second of video, > 0 (default 1: real time)"
    )
    p.add_argument(
        "--trail",
        type=float,
        default=None,
        help="seconds of front-point trail behind every robot, >= 0 (default: the whole run so far)",
    )
    p.add_argument(
        "--dpi",
        type=int,
        default=None,
        help="the resolution, 20 to 400: 6.4 x 6 inches (default 80 for a .gif: 512 x 480 pixels; "
        "100 for an .mp4: 640 x 600)",
    )
    p.set_defaults(handler=_cmd_animate, libraries=("lfsmc.animate", "lfsmc.simulate", "tqdm", "PIL.Image", FIGURES))

    p = sub.add_parser("sweep", help="run a Monte-Carlo sweep file to a table")
    p.add_argument("sweep", help="a sweep TOML file")
    p.add_argument("--out", required=True, help="RESULTS.parquet, or .csv")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help=f"threads (local) or tasks in flight (cluster), 1 to {MAX_WORKERS}; default: all cores",
    )
    p.add_argument(
        "--chunk-size",
        type=int,
        default=None,
        help=f"runs per chunk, 1 to {MAX_CHUNK} (a chunk is written to disk when done)",
    )
    p.add_argument("--resume", action="store_true", help="keep the chunks already done and compute only the rest")
    p.add_argument("--scheduler", default=None, help="a Dask scheduler address, e.g. tcp://host:8786")
    p.set_defaults(handler=_cmd_sweep, libraries=("pandas", "pyarrow.parquet", "tqdm"))

    p = sub.add_parser("tune", help="tune a controller's gains by CMA-ES on a training set of scenarios")
    p.add_argument("tune", help="a tuning TOML file (docs/comparison.md)")
    p.add_argument("--out", required=True, help="the tuned scenario TOML to write")
    p.add_argument("--report", default=None, help="the report folder (default: OUT's name + -report, beside it)")
    p.add_argument("--workers", type=int, default=None, help="threads of the batch engine; default: all cores")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted tune from its checkpoint (OUT.checkpoint/): its finished generations",
    )
    p.set_defaults(handler=_cmd_tune, libraries=("lfsmc.tune", "cma", "pandas", "tqdm", FIGURES))

    p = sub.add_parser("compare", help="tune controllers alike and compare them on held-out runs per condition")
    p.add_argument("compare", help="a comparison TOML file (docs/comparison.md)")
    p.add_argument("--out", required=True, help="the output folder (created if needed)")
    p.add_argument("--workers", type=int, default=None, help="threads of the batch engine; default: all cores")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted comparison from its checkpoint (DIR.checkpoint/)",
    )
    p.set_defaults(handler=_cmd_compare, libraries=("lfsmc.compare", "lfsmc.tune", "cma", "pandas", "tqdm", FIGURES))

    p = sub.add_parser("plot-sweep", help="heatmap (two keys) or box plots (one key) of a sweep's metric")
    p.add_argument("results", help="a sweep's .parquet or .csv")
    p.add_argument("--x", required=True, help="the swept key on the x axis")
    p.add_argument("--y", default=None, help="the swept key on the y axis (heatmap); omit for box plots")
    p.add_argument("--metric", default="success", help='a metric column, or "success" (the rate of converged runs)')
    p.add_argument(
        "--out", required=True, help="the figure to write; its suffix names the format (.png, .pdf, .svg, ...)"
    )
    p.set_defaults(handler=_cmd_plot_sweep, libraries=("pandas", "pyarrow.parquet", FIGURES))

    p = sub.add_parser("irsim", help='run a scenario with an IR-SIM world (pip install ".[irsim]")')
    p.add_argument("world", help="an IR-SIM world YAML file")
    p.add_argument("scenario", help='a scenario TOML file, or "paper" / "experiment"')
    p.add_argument("--out", required=True, help="the .npz file to write (lfsmc's run format)")
    p.add_argument("--t-final", type=float, default=None, help="the run's duration [s] (default: sim.t_final)")
    p.add_argument("--display", action="store_true", help="draw the world while it runs (default: headless)")
    p.add_argument(
        "--external",
        action="store_true",
        help="lfsmc's loop moves the robots (its plant, sensing, disturbances); IR-SIM draws and detects collisions",
    )
    # irsim itself: the adapter imports it quietly (its import prints the backends it tries)
    p.set_defaults(handler=_cmd_irsim, libraries=("lfsmc.adapters.irsim", "yaml"))

    p = sub.add_parser("export", help='write a saved run as an MCAP log (pip install ".[mcap]")')
    p.add_argument("run", help="a .npz file written by lfsmc simulate or lfsmc irsim")
    p.add_argument("--out", required=True, help="the .mcap file to write")
    p.add_argument("--ros2", action="store_true", help="ROS 2 messages (CDR) instead of Foxglove's JSON schemas")
    p.add_argument(
        "--epoch-ns", type=int, default=0, help="the Unix time [ns] of t = 0 (default 0: the stamps are the run's time)"
    )
    p.add_argument("--frame", default="world", help="the fixed frame of the poses (default: world)")
    p.set_defaults(handler=_cmd_export, libraries=("lfsmc.export", "lfsmc.simulate", "mcap.writer"))

    p = sub.add_parser(
        "formation", help="print a formation shape as a scenario TOML with [[robots]] (docs/formations.md)"
    )
    from .formation import SHAPES

    p.add_argument("shape", choices=SHAPES)
    p.add_argument("--n", type=int, required=True, help="the number of robots, the root included (2 to 1024)")
    p.add_argument("--spacing", type=float, required=True, help="d* of every edge [m]")
    p.add_argument(
        "--angle",
        type=float,
        default=None,
        help="wedge and diamond: the arms' angle from the rear axis [rad] (default pi/4)",
    )
    p.add_argument(
        "--jitter", type=float, default=0.0, help="move each follower's x and y by up to this [m] (default 0)"
    )
    p.add_argument("--seed", type=int, default=0, help="the seed of the jitter (default 0)")
    p.add_argument(
        "--base",
        default="paper",
        help='the scenario the robots go into: "paper", "experiment" or a TOML file (default paper)',
    )
    p.set_defaults(handler=_cmd_formation, libraries=("lfsmc.formation",))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lfsmc`` console script; returns the exit code."""
    command = _signals.is_cli_process()
    try:
        signum = _signals.end_startup()  # SIGTERM raises from now on, in the command
        _signals.forget(keep=signum)  # a command run in-process (tests) starts afresh
        if signum is not None:
            raise _signals.interrupt_for(signum)  # a signal while lfsmc was being imported
        with _quiet_libraries():
            args = build_parser().parse_args(argv)
            _import_libraries(getattr(args, "libraries", ()))
            code: int = args.handler(args)  # every command's handler returns its exit code
            return code
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (Terminated)
        print(f"lfsmc: {_signals.said(exc)}", file=sys.stderr)
        return _signals.exit_code(exc)
    except BrokenPipeError:
        _quiet_stdout()  # the reader of stdout went away: nothing more to say to it
        return EXIT_BROKEN_PIPE
    except (LfsmcError, OSError) as exc:
        if isinstance(exc, InternalError):
            return _internal_error(exc)
        message = " ".join(str(exc).split()) or type(exc).__name__
        print(f"lfsmc: error: {message}", file=sys.stderr)
        if isinstance(exc, OutputBusyError):
            return EXIT_BUSY
        if isinstance(exc, MissingExtraError):
            return EXIT_MISSING_EXTRA
        return EXIT_BAD_INPUT if isinstance(exc, (ScenarioError, OSError)) else EXIT_ERROR
    except SystemExit:
        raise
    except BaseException as exc:
        return _internal_error(exc)
    finally:
        if command:
            _signals.ignore_from_now_on()
            _signals.forget_unhandled_interrupt()


@contextlib.contextmanager
def _quiet_libraries() -> Iterator[None]:
    """Library warnings (numpy's overflow, matplotlib's, IR-SIM's) and log records off:
    what the command says on stderr is its own one line."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        previous = logging.root.manager.disable
        logging.disable(logging.CRITICAL)
        try:
            yield
        finally:
            logging.disable(previous)


def _internal_error(exc: BaseException) -> int:
    """One line for what should never happen (70); the traceback with LFSMC_BACKTRACE=1."""
    if os.environ.get("LFSMC_BACKTRACE", "") not in ("", "0"):
        raise exc
    if type(exc).__name__ != "PanicException":  # a Rust panic's hook has printed its line
        message = " ".join(str(exc).split())[:300] or "no message"
        print(
            f"lfsmc: internal error: {type(exc).__name__}: {message}; please report it "
            "(LFSMC_BACKTRACE=1 shows a traceback)",
            file=sys.stderr,
        )
    return EXIT_INTERNAL


def _quiet_stdout() -> None:
    """Points stdout at /dev/null, so that the interpreter's last flush finds no broken pipe."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # pragma: no cover
        pass


if __name__ == "__main__":
    sys.exit(main())
