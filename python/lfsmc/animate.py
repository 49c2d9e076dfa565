"""An animation of a run, for any number of robots (``lfsmc animate``, :func:`animate_run`).

Every robot is drawn as it is modelled (docs/model.md): its body (a circle of
``robot.body_radius`` around the axle midpoint), its two wheels (``robot.wheel_radius``
long, ``robot.wheelbase`` apart), a line to its front point at ``robot.l`` and the front
point itself. Around them: every front point's trail, the leader-follower links (front point
to front point: what d and alpha measure), the reference path with chi*(t) on it, and a
clock.

Frames. A run of duration T (the last recorded sample's time) at ``fps`` frames a second of
video and ``speed`` seconds of run a second of video has

    n = round(fps * T / speed) + 1

frames: frame j shows the run at t_j = min(j * speed / fps, T) (the sample nearest it), so
frame 0 is t = 0 and the last frame is t = T. The video lasts n / fps seconds.

Speed and memory. The still parts of a frame (axes, grid, reference, legend, title) are
drawn once; each frame redraws only the robots, links, trails and clock over them
(matplotlib's blitting, on its Agg canvas), and goes to the writer as soon as it is drawn:
no frame is kept but the one before, so the memory does not grow with the run's length.

- GIF (the default suffix): one palette of 255 colours, taken from the first frame (the
  robots', the reference's and the background's colours: every frame holds the same
  ones); each later frame is written as the rectangle that changed, its unchanged pixels
  transparent, so a frame costs what moved. The LZW coding is Pillow's.
- MP4 (H.264, yuv420p): the frames are piped to the ffmpeg binary that imageio-ffmpeg
  bundles (``pip install ".[animate]"``), no system package needed. Recommended for long
  runs: smaller files, and players seek in them.

The file is written aside and renamed into place (:mod:`lfsmc._files`).
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from ._files import atomic_path, atomic_write, checked_path, show_path
from .errors import FileError, MissingExtraError, ScenarioError

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.artist import Artist

    from .simulate import SimulationResult

#: The formats :func:`animate_run` writes, by suffix.
FORMATS: tuple[str, ...] = (".gif", ".mp4")

#: The most frames an animation may have (a guard against a typo such as --speed 0.0001).
MAX_FRAMES = 20_000

#: The highest frame rate [frames/s] (GIF players round a frame's time to 10 ms).
MAX_FPS = 100.0

#: The lowest frame rate [frames/s] (a GIF's frame lasts at most 655.35 s).
MIN_FPS = 0.01

#: Frames a second of video and dots per inch when none are given, per format: a GIF is
#: every pixel of every frame's changes, so it gets fewer and smaller frames (512 x 480 at
#: 10 frames/s); an MP4 codes motion, so it gets more and larger ones (640 x 600 at 25).
DEFAULTS: dict[str, tuple[float, int]] = {".gif": (10.0, 80), ".mp4": (25.0, 100)}

DEFAULT_SPEED = 1.0

#: The frame's size [inches]: 640 x 600 pixels at 100 dots per inch (rounded to even
#: pixel counts, which H.264 needs).
FRAME_INCHES = (6.4, 6.0)

_MIN_DPI, _MAX_DPI = 20, 400

#: The palette index that marks a GIF frame's unchanged pixels (the first frame's colours
#: take the other 255).
_TRANSPARENT = 255


# frame_count and frame_times take the same three numbers; each public function carries its
# own numpydoc (tests/test_docstrings.py), so the Parameters blocks repeat by design
def frame_count(duration: float, fps: float, speed: float) -> int:
    """The frames of an animation of a run of ``duration`` [s].

    Parameters
    ----------
    duration : float
        The run's duration T [s] (its last sample's time).
    fps : float
        Frames a second of video.
    speed : float
        Seconds of run a second of video.

    Returns
    -------
    int
        round(fps * duration / speed) + 1: frame 0 is t = 0, the last t = duration.
    """
    return round(fps * duration / speed) + 1


def frame_times(duration: float, fps: float, speed: float) -> np.ndarray:
    """The run's time [s] each frame shows: min(j * speed / fps, duration), j = 0 ..
    :func:`frame_count` - 1.

    Parameters
    ----------
    duration : float
        The run's duration T [s].
    fps : float
        Frames a second of video.
    speed : float
        Seconds of run a second of video.

    Returns
    -------
    numpy.ndarray
        (n,) times [s] from 0, the last ``duration``.
    """
    n = frame_count(duration, fps, speed)
    times: np.ndarray = np.minimum(np.arange(n) * (speed / fps), duration)  # numpy's stubs: Any
    return times


def frame_pixels(dpi: int) -> tuple[int, int]:
    """(width, height) of a frame [pixels] at ``dpi``: :data:`FRAME_INCHES`, even.

    Parameters
    ----------
    dpi : int
        Dots per inch.

    Returns
    -------
    width, height : int
        :data:`FRAME_INCHES` times ``dpi``, each rounded to an even number (H.264 needs it).
    """
    return 2 * round(FRAME_INCHES[0] / 2 * dpi), 2 * round(FRAME_INCHES[1] / 2 * dpi)


def _number(name: str, value: Any) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ScenarioError(f"{name}: must be a number (got {value!r})") from None
    return x


def check_options(
    fps: Any, speed: Any, trail: Any, dpi: Any, *, suffix: str = ".gif", prefix: str = ""
) -> tuple[float, float, float | None, int]:
    """The options checked, as (fps, speed, trail, dpi).

    Parameters
    ----------
    fps, dpi : number or None
        None: the format's default (:data:`DEFAULTS`).
    speed, trail : number, number or None
        As :func:`animate_run` takes them.
    suffix : str
        The format (.gif or .mp4), for the defaults.
    prefix : str
        Put before an option's name in a refusal (``--`` on the command line).

    Returns
    -------
    tuple of (float, float, float or None, int)

    Raises
    ------
    ScenarioError
        An option breaks its rule; the line names it.
    """
    default_fps, default_dpi = DEFAULTS[suffix]
    fps = default_fps if fps is None else fps
    dpi = default_dpi if dpi is None else dpi
    f = _number(f"{prefix}fps", fps)
    if not (math.isfinite(f) and MIN_FPS <= f <= MAX_FPS):
        raise ScenarioError(f"{prefix}fps: must be a number >= {MIN_FPS:g} and <= {MAX_FPS:g} [frames/s] (got {fps!r})")
    s = _number(f"{prefix}speed", speed)
    if not (math.isfinite(s) and s > 0):
        raise ScenarioError(
            f"{prefix}speed: must be a finite number > 0, seconds of run a second of video (got {speed!r})"
        )
    tr = None
    if trail is not None:
        tr = _number(f"{prefix}trail", trail)
        if not (math.isfinite(tr) and tr >= 0):
            raise ScenarioError(f"{prefix}trail: must be a finite number >= 0 [s] (got {trail!r})")
    if isinstance(dpi, bool) or not isinstance(dpi, (int, np.integer)) or not _MIN_DPI <= dpi <= _MAX_DPI:
        raise ScenarioError(f"{prefix}dpi: must be a whole number from {_MIN_DPI} to {_MAX_DPI} (got {dpi!r})")
    return f, s, tr, int(dpi)


def check_out(out: Path, prefix: str = "") -> str:
    """The format (.gif or .mp4) of ``out``.

    Parameters
    ----------
    out : pathlib.Path
        The animation's file.
    prefix : str
        Put before ``out`` in a refusal (``"--"`` on the command line).

    Returns
    -------
    str
        Its suffix, lower case: ``".gif"`` or ``".mp4"``.

    Raises
    ------
    FileError
        The suffix is another, its folder does not exist, or it is a folder.
    """
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        got = f'"{out.suffix}"' if out.suffix else "no suffix"
        raise FileError(
            f"{prefix}out: {show_path(out)}: the animation's format comes from its suffix, .gif or .mp4 (got {got})"
        )
    if not out.parent.is_dir():
        raise FileError(f"{prefix}out: {show_path(out)}: no such folder {show_path(out.parent)!r}")
    if out.is_dir():
        raise FileError(f"{prefix}out: {show_path(out)}: is a folder (give the .gif or .mp4 file to write)")
    return suffix


def animate_run(
    result: SimulationResult,
    out: str | os.PathLike[str],
    *,
    fps: float | None = None,
    speed: float = DEFAULT_SPEED,
    trail: float | None = None,
    dpi: int | None = None,
    progress: bool = False,
    option_prefix: str = "",
) -> Path:
    """Writes the animation of ``result`` to ``out`` (see the module's docstring for the
    frames) and returns its path.

    Parameters
    ----------
    result : SimulationResult
        The run: the pair or a formation of ``[[robots]]``, with at least one sample.
    out : str or path-like
        The .gif or .mp4 to write, in a folder that exists.
    fps : float, optional
        Frames a second of video, >= :data:`MIN_FPS` and <= :data:`MAX_FPS` (default: the format's, 10 for
        a GIF, 25 for an MP4).
    speed : float
        Seconds of run a second of video, > 0 (1: real time).
    trail : float, optional
        Seconds of front-point trail behind every robot (None: all of the run so far; 0:
        none).
    dpi : int, optional
        The resolution, 20 to 400: the frame is :data:`FRAME_INCHES` (default: the format's,
        80 for a GIF, 100 for an MP4).
    progress : bool
        A progress bar on stderr (``lfsmc animate`` shows one on a terminal).
    option_prefix : str
        Put before an option's name in a refusal (``"--"`` for the command line).

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    ScenarioError
        A bad option, a run with no sample, or more than :data:`MAX_FRAMES` frames.
    FileError
        ``out`` has another suffix, its folder does not exist, or it cannot be written.
    MissingExtraError
        An .mp4 without imageio-ffmpeg installed.
    """
    p = option_prefix
    target = checked_path(out, f"{p}out")
    suffix = check_out(target, p)
    fps, speed, trail, dpi = check_options(fps, speed, trail, dpi, suffix=suffix, prefix=p)
    t = np.asarray(result.t)
    if len(t) == 0:
        why = f": {result.stop[1]}" if result.stop else ""
        raise ScenarioError(f"the run has no samples (it stopped at t = 0{why}): nothing to animate")
    duration = float(t[-1] - t[0])
    exact = fps * duration / speed  # a float first: --speed 1e-320 makes it inf, which round() refuses
    if not exact < MAX_FRAMES or round(exact) + 1 > MAX_FRAMES:
        shown = f"{round(exact) + 1}" if exact < 1e15 else f"{exact:.3g}"
        raise ScenarioError(
            f"{p}fps, {p}speed: the animation would have {shown} frames (round(fps * {duration:g} s / speed) + 1), "
            f"more than {MAX_FRAMES}; lower {p}fps or raise {p}speed"
        )
    n = frame_count(duration, fps, speed)
    if suffix == ".mp4":
        ffmpeg = _ffmpeg(p)
    scene = Scene(result, frame_times(duration, fps, speed) + t[0], speed=speed, trail=trail, dpi=dpi)
    frames = _with_progress(scene.frames(), n, progress)
    with np.errstate(all="ignore"):
        if suffix == ".gif":
            with atomic_write(target, f"{p}out") as fh:
                write_gif(fh, frames, scene.size, fps)
        else:
            with atomic_path(target, f"{p}out") as tmp:
                write_mp4(ffmpeg, tmp, frames, scene.size, fps)
    return target


def _with_progress(frames: Iterator[np.ndarray], n: int, progress: bool) -> Iterator[np.ndarray]:
    """The frames, counted by a tqdm bar on stderr when ``progress``."""
    from tqdm import tqdm

    with tqdm(total=n, unit="frame", disable=not progress, file=sys.stderr, dynamic_ncols=True, desc="animate") as bar:
        for frame in frames:
            yield frame
            bar.update(1)


# ------------------------------------------------------------------------- drawing


def _body_outlines(poses: np.ndarray, wheel_radius: float, wheelbase: float) -> np.ndarray:
    """The (R, 2, 4, 2) corners of every robot's two wheels (right, left): rectangles 2 r
    long along the heading, centred wheelbase / 2 to either side of the axle midpoint."""
    x, y, th = poses[:, 0], poses[:, 1], poses[:, 2]
    c, s = np.cos(th), np.sin(th)
    ahead = np.stack([c, s], axis=-1)  # (R, 2)
    left = np.stack([-s, c], axis=-1)
    centre = np.stack([x, y], axis=-1)
    half_l, half_w = wheel_radius, max(0.35 * wheel_radius, 0.04 * wheelbase)
    corners = np.array([(1, 1), (1, -1), (-1, -1), (-1, 1)], dtype=float)
    out = np.empty((len(poses), 2, 4, 2))
    for w, side in enumerate((-1.0, 1.0)):  # right, then left
        hub = centre + side * 0.5 * wheelbase * left
        for k, (a, b) in enumerate(corners):
            out[:, w, k] = hub + a * half_l * ahead + b * half_w * left
    return out


class Scene:
    """The figure of an animation and its moving parts: :meth:`draw` sets them for frame j,
    :meth:`render` draws them over the still background and returns the frame's pixels.

    The moving parts are eight artists whatever the number of robots (one collection each of
    the trails, links, bodies, wheels, noses and front points, chi*(t), the clock), so a
    frame costs a few matplotlib calls. The whole-run trails (``trail=None``) only grow:
    each frame adds its new piece to the background, so a frame does not grow heavier with
    the run; a trail of ``trail`` seconds is drawn whole each frame. The clock's box is in
    the background too (its width that of the longest time shown).

    Parameters
    ----------
    result : SimulationResult
        The run.
    times : numpy.ndarray
        The run's time [s] of each frame (:func:`frame_times`).
    speed : float
        Seconds of run a second of video (for the title).
    trail : float or None
        Seconds of front-point trail (None: the whole run so far).
    dpi : int
        Dots per inch of :data:`FRAME_INCHES`.
    """

    def __init__(
        self, result: SimulationResult, times: np.ndarray, *, speed: float, trail: float | None, dpi: int
    ) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import EllipseCollection, LineCollection, PolyCollection
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D
        from matplotlib.patches import Circle

        from .plot._common import reference_path, robot_colors

        s = result.scenario
        r = result.robots
        self.times = np.asarray(times, dtype=float)
        self.t = np.asarray(r.t)
        self.robots = r
        self.trail = trail
        self.ts = float(s.sim.ts)
        self.names = list(r.names)
        self.leaders = [int(p) for p in r.leader_index]
        self.followers = [i for i in range(len(self.names)) if self.leaders[i] >= 0]
        self.wheel_radius, self.wheelbase = s.robot.wheel_radius, s.robot.wheelbase
        step = float(self.times[1] - self.times[0]) if len(self.times) > 1 else 1.0
        self.size = frame_pixels(dpi)
        self.colors = colors = robot_colors(len(self.names))
        # the trails opaque, in their colour at 0.8 over white: a trail drawn in pieces
        # then shows no seam where two pieces meet
        trail_colors = [tuple(0.8 * np.asarray(c[:3]) + 0.2) for c in colors]
        body = s.robot.body_radius

        self.fig = fig = Figure(figsize=(self.size[0] / dpi, self.size[1] / dpi), dpi=dpi, layout="constrained")
        self.canvas = FigureCanvasAgg(fig)
        self.ax = ax = fig.add_subplot()
        rx, ry = reference_path(result)
        reach = body + self.wheel_radius
        xs = np.concatenate([r.poses[:, :, 0].ravel(), r.fronts[:, :, 0].ravel(), rx])
        ys = np.concatenate([r.poses[:, :, 1].ravel(), r.fronts[:, :, 1].ravel(), ry])
        xs, ys = xs[np.isfinite(xs)], ys[np.isfinite(ys)]
        ax.set_xlim(xs.min() - 1.2 * reach, xs.max() + 1.2 * reach)
        ax.set_ylim(ys.min() - 1.2 * reach, ys.max() + 1.2 * reach)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(True, alpha=0.3)
        ax.set_title(f"lfsmc: {len(self.names)} robots, x{speed:g} speed", fontsize=9)
        ax.plot(rx, ry, "--", color="black", lw=1.0, alpha=0.7)

        n = len(self.names)
        empty = np.zeros((0, 2))
        self.trails = LineCollection([empty] * n, colors=trail_colors, linewidths=1.0, zorder=3)
        self.links = LineCollection([empty] * len(self.followers), colors="tab:gray", linewidths=1.2, zorder=4)
        self.bodies = EllipseCollection(
            np.full(n, 2 * body),
            np.full(n, 2 * body),
            np.zeros(n),
            units="xy",
            offsets=np.zeros((n, 2)),
            offset_transform=ax.transData,
            facecolors=colors,
            edgecolors=colors,
            alpha=0.35,
            linewidths=1.2,
            zorder=5,
        )
        self.wheels = PolyCollection([np.zeros((4, 2))] * (2 * n), facecolors="0.15", edgecolors="none", zorder=6)
        self.noses = LineCollection([empty] * n, colors=colors, linewidths=1.4, zorder=6)
        self.fronts = ax.scatter(np.zeros(n), np.zeros(n), c=colors, s=16, zorder=7)
        for artist in (self.trails, self.links, self.bodies, self.wheels, self.noses):
            ax.add_collection(artist, autolim=False)
        (self.target,) = ax.plot([], [], "x", color="black", ms=7, mew=1.6, zorder=8)
        # enough decimals that every frame's clock differs from the one before (the last frame
        # is at least half a step after the one before it)
        self.decimals = min(6, max(1, math.ceil(math.log10(2.0 / step))))
        clock: dict[str, Any] = {
            "transform": ax.transAxes,
            "va": "top",
            "ha": "left",
            "fontsize": 9,
            "family": "monospace",
        }
        self.clock = ax.text(0.02, 0.97, "", **clock)
        ax.text(
            0.02,
            0.97,
            self.clock_text(float(np.max(np.abs(self.times)))),
            color=(0, 0, 0, 0),
            zorder=2.5,
            bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "0.7"},
            **clock,
        )  # the box alone
        self.moving = [self.links, self.bodies, self.wheels, self.noses, self.fronts, self.target, self.clock]
        if trail is not None:
            self.moving.insert(0, self.trails)
        for part in [self.trails, *self.moving]:
            part.set_animated(True)  # not in the background: drawn each frame
        # the legend, below the axes (off the robots), from stand-ins: a legend entry copies
        # its artist's properties, "animated" too, and would then be left out of the background
        handles: list[Artist] = [
            Line2D([], [], ls="--", color="black", lw=1.0, alpha=0.7),
            Line2D([], [], ls="", marker="x", color="black", ms=7, mew=1.6),
        ]
        labels = [f"reference ({s.reference.kind})", "$\\chi^*(t)$"]
        for i in range(n):
            handles.append(Circle((0, 0), 1, facecolor=colors[i], edgecolor=colors[i], alpha=0.35))
            labels.append(self.label(i))
        fig.legend(handles, labels, loc="outside lower center", ncol=min(4, len(labels)), fontsize=7, frameon=False)
        # lay the figure out once, with the first frame's clock: every frame has this layout
        self.draw(0)
        self.canvas.draw()
        fig.set_layout_engine("none")
        self.canvas.draw()
        self.still = self.canvas.copy_from_bbox(fig.bbox)  # what no frame changes
        self.background, self.baked = self.still, 0  # and the whole-run trails up to sample `baked`

    def clock_text(self, now: float) -> str:
        """The clock at ``now`` [s].

        Parameters
        ----------
        now : float
            The run's time [s].

        Returns
        -------
        str
            ``"t = ... s"``, with enough decimals that consecutive frames' clocks differ.
        """
        return f"t = {now:.{self.decimals}f} s"

    # Scene's public methods each carry their own numpydoc (tests/test_docstrings.py), however
    # short: the Parameters/Returns blocks of one index in, one index out repeat by design.
    def label(self, i: int) -> str:
        """Robot i's legend entry: its name and whom it follows.

        Parameters
        ----------
        i : int
            The robot's index, in the scenario's order.

        Returns
        -------
        str
            ``"NAME (root)"`` or ``"NAME (follows LEADER)"``.
        """
        role = "root" if self.leaders[i] < 0 else f"follows {self.names[self.leaders[i]]}"
        return f"{self.names[i]} ({role})"

    def sample(self, j: int) -> int:
        """The sample frame j shows: the one nearest its time.

        Parameters
        ----------
        j : int
            The frame.

        Returns
        -------
        int
            The sample k, within the record.
        """
        return int(np.clip(round((float(self.times[j]) - self.t[0]) / self.ts), 0, len(self.t) - 1))

    def trail_start(self, k: int) -> int:
        """The first sample of the trails at sample k: ``trail`` seconds before it, or 0.

        Parameters
        ----------
        k : int
            The sample shown.

        Returns
        -------
        int
            The first sample at or after t_k - ``trail`` (0 for the whole-run trails).
        """
        if self.trail is None:
            return 0
        return int(np.searchsorted(self.t, self.t[k] - self.trail - 1e-12 * self.ts, side="left"))

    def draw(self, j: int) -> int:
        """Sets every moving part for frame j (nothing is drawn yet).

        Parameters
        ----------
        j : int
            The frame.

        Returns
        -------
        int
            The sample k it shows (:meth:`sample`).
        """
        r = self.robots
        k = self.sample(j)
        poses, front = r.poses[k], r.fronts[k]
        trail = r.fronts[self.trail_start(k) : k + 1]  # (samples, R, 2)
        self.trails.set_segments([trail[:, i] for i in range(len(self.names))])
        self.links.set_segments([np.array([front[self.leaders[i]], front[i]]) for i in self.followers])
        self.bodies.set_offsets(poses[:, :2])
        # both take an (n, k, 2) array, set_verts by its fast path (matplotlib's stubs: a Sequence)
        outlines = _body_outlines(poses, self.wheel_radius, self.wheelbase).reshape(-1, 4, 2)
        self.wheels.set_verts(outlines)  # type: ignore[arg-type]
        self.noses.set_segments(np.stack([poses[:, :2], front], axis=1))  # type: ignore[arg-type]
        self.fronts.set_offsets(front)
        self.target.set_data([r.reference[k, 0]], [r.reference[k, 1]])
        self.clock.set_text(self.clock_text(float(self.times[j])))
        return k

    def render(self, j: int) -> np.ndarray:
        """Frame j's pixels: the background, then the moving parts.

        Parameters
        ----------
        j : int
            The frame.

        Returns
        -------
        numpy.ndarray
            (height, width, 4) uint8 RGBA, a view of the canvas: valid until the next frame
            is drawn.
        """
        k = self.draw(j)
        if self.trail is None:
            self._bake_trails(k)
        self.canvas.restore_region(self.background)
        for artist in self.moving:
            self.ax.draw_artist(artist)
        return np.asarray(self.canvas.buffer_rgba())

    def _bake_trails(self, k: int) -> None:
        """Adds the whole-run trails up to sample k to the background (from the still one
        again, if k is before what it holds)."""
        if k < self.baked:
            self.background, self.baked = self.still, 0
        if k == self.baked and self.baked > 0:
            return
        piece = self.robots.fronts[self.baked : k + 1]
        self.trails.set_segments([piece[:, i] for i in range(len(self.names))])
        self.canvas.restore_region(self.background)
        self.ax.draw_artist(self.trails)
        self.background, self.baked = self.canvas.copy_from_bbox(self.fig.bbox), k
        self.trails.set_segments([self.robots.fronts[: k + 1, i] for i in range(len(self.names))])

    def frames(self) -> Iterator[np.ndarray]:
        """Every frame's RGBA pixels, in order, drawn as they are asked for.

        Yields
        ------
        numpy.ndarray
            Frame j's pixels (:meth:`render`), j = 0, 1, ...
        """
        for j in range(len(self.times)):
            yield self.render(j)


# --------------------------------------------------------------------------- writers


def _palette(first: np.ndarray) -> np.ndarray:
    """The animation's 255 colours ((256, 3), the last, transparent one unused): median cut
    of the first frame's RGBA pixels, which hold every colour the frames draw."""
    from PIL import Image

    image = Image.fromarray(np.ascontiguousarray(first[:, :, :3]))
    quantized = image.quantize(colors=_TRANSPARENT, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    used = np.frombuffer(bytes(quantized.getpalette() or []), dtype=np.uint8).reshape(-1, 3)[:_TRANSPARENT]
    colors = np.zeros((256, 3), dtype=np.uint8)
    colors[: len(used)] = used
    return colors


class _Indexer:
    """Maps RGBA pixels to the nearest of a palette's first 255 colours through a table over
    every colour at 6 bits a channel (built once, 2^18 entries: a frame then costs a few
    integer operations on its pixels and one look-up)."""

    BITS = 6

    def __init__(self, palette: np.ndarray) -> None:
        b = self.BITS
        index = np.arange(1 << (3 * b))
        mask = (1 << b) - 1
        centre = 1 << (7 - b)  # of a bin of 2^(8 - b) levels
        grid = np.stack([((index >> (c * b)) & mask) << (8 - b) for c in range(3)], axis=1) + centre
        grid = grid.astype(np.float32)
        colors = palette[:_TRANSPARENT].astype(np.float32)
        self.table = np.empty(len(grid), dtype=np.uint8)
        for a in range(0, len(grid), 8192):  # (8192, 255) squared distances at a time
            block = grid[a : a + 8192]
            d = (colors * colors).sum(1)[None, :] - 2.0 * block @ colors.T
            self.table[a : a + 8192] = d.argmin(axis=1)

    def __call__(self, rgba: np.ndarray) -> np.ndarray:
        """The (height, width) palette indices of (height, width, 4) uint8 RGBA pixels."""
        v = np.ascontiguousarray(rgba).view("<u4")[:, :, 0]  # R | G << 8 | B << 16 | A << 24
        shift = 8 - self.BITS
        r = (v >> shift) & 0x3F
        g = (v >> (8 + shift - self.BITS)) & (0x3F << self.BITS)
        b = (v >> (16 + shift - 2 * self.BITS)) & (0x3F << (2 * self.BITS))
        indices: np.ndarray = self.table[r | g | b]  # numpy's stubs: Any for an index array
        return indices


def _gif_delay(j: int, fps: float) -> int:
    """Frame j's time on screen [1/100 s]: rounded so that the frames' ends stay on the clock
    (the times sum to the video's length, whatever fps)."""
    return max(1, round((j + 1) * 100.0 / fps) - round(j * 100.0 / fps))


def write_gif(fh: IO[bytes], frames: Iterator[np.ndarray], size: tuple[int, int], fps: float) -> None:
    """Writes ``frames`` ((height, width, 4) uint8 RGBA each, ``size`` = (width, height)) to ``fh``
    as a looping GIF89a at ``fps``, one frame at a time: the first whole, each later one as
    the rectangle that changed, its unchanged pixels transparent (disposal 1: frames pile up).

    Parameters
    ----------
    fh : binary file
        Where the GIF goes (open for writing).
    frames : iterator of numpy.ndarray
        (height, width, 4) uint8 RGBA pixels, one array a frame (:meth:`Scene.frames`).
    size : (int, int)
        (width, height) of every frame [pixels] (:func:`frame_pixels`).
    fps : float
        Frames a second of video.

    Raises
    ------
    ScenarioError
        ``frames`` held no frame.
    """
    from PIL import GifImagePlugin, Image

    indexer: _Indexer | None = None
    before: np.ndarray | None = None
    for j, rgba in enumerate(frames):
        if indexer is None:
            palette = _palette(rgba)
            indexer = _Indexer(palette)
            fh.write(b"GIF89a" + _u16(size[0]) + _u16(size[1]) + bytes([0xF7, 0, 0]) + palette.tobytes())
            fh.write(b"!\xff\x0bNETSCAPE2.0\x03\x01" + _u16(0) + b"\x00")  # loop for ever
        index = indexer(rgba)
        if before is None:
            x0, y0, patch = 0, 0, index
        else:
            changed = index != before
            rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
            if len(rows) == 0:  # nothing moved: one transparent pixel holds the frame's time
                x0, y0, patch = 0, 0, np.full((1, 1), _TRANSPARENT, dtype=np.uint8)
            else:
                y0, y1, x0, x1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
                patch = np.where(changed[y0:y1, x0:x1], index[y0:y1, x0:x1], np.uint8(_TRANSPARENT))
        # graphic control: disposal 1 (leave the frame), the transparent index, the delay
        fh.write(
            b"!\xf9\x04"
            + bytes([(1 << 2) | (before is not None)])
            + _u16(_gif_delay(j, fps))
            + bytes([_TRANSPARENT, 0])
        )
        for chunk in GifImagePlugin.getdata(Image.fromarray(np.ascontiguousarray(patch)), offset=(int(x0), int(y0))):
            fh.write(chunk)
        before = index
    if before is None:
        raise ScenarioError("the animation has no frame")  # pragma: no cover - frame_count >= 1
    fh.write(b";")


def _u16(value: int) -> bytes:
    return int(value).to_bytes(2, "little")


def _ffmpeg(prefix: str) -> Any:
    """imageio-ffmpeg, whose ffmpeg binary writes the MP4s."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise MissingExtraError.of(f"{prefix}out: an .mp4 (or write a .gif)", "imageio-ffmpeg", "animate") from None
    return imageio_ffmpeg


def write_mp4(imageio_ffmpeg: Any, path: Path, frames: Iterator[np.ndarray], size: tuple[int, int], fps: float) -> None:
    """Pipes ``frames`` (RGBA) to ffmpeg: H.264, yuv420p (what browsers and players read), at
    ``fps``; ``size`` = (width, height), even.

    Parameters
    ----------
    imageio_ffmpeg : module
        The ``imageio_ffmpeg`` module, whose ffmpeg binary writes the file.
    path : pathlib.Path
        The .mp4 file.
    frames : iterator of numpy.ndarray
        (height, width, 4) uint8 RGBA pixels, one array a frame (:meth:`Scene.frames`).
    size : (int, int)
        (width, height) of every frame [pixels], both even.
    fps : float
        Frames a second of video.
    """
    writer = imageio_ffmpeg.write_frames(
        os.fspath(path),
        size,
        fps=fps,
        codec="libx264",
        pix_fmt_in="rgba",
        pix_fmt_out="yuv420p",
        macro_block_size=2,
        ffmpeg_log_level="error",
        output_params=["-movflags", "+faststart"],
    )
    writer.send(None)  # start ffmpeg
    try:
        for rgba in frames:
            writer.send(rgba)
    finally:
        writer.close()
