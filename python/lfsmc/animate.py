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

GIFs are written by Pillow (matplotlib's PillowWriter), MP4s (H.264) by the ffmpeg binary
that imageio-ffmpeg bundles (``pip install ".[animate]"``), so neither needs a system
package. The file is written aside and renamed into place (:func:`lfsmc._files.atomic_path`).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from ._files import checked_path, save_animation, show_path
from .errors import FileError, MissingExtraError, ScenarioError

if TYPE_CHECKING:  # pragma: no cover
    from .simulate import SimulationResult

#: The formats :func:`animate_run` writes, by suffix.
FORMATS: tuple[str, ...] = (".gif", ".mp4")

#: The most frames an animation may have (a guard against a typo such as --speed 0.0001).
MAX_FRAMES = 20_000

#: The highest frame rate [frames/s] (GIF players round a frame's time to 10 ms).
MAX_FPS = 100.0

DEFAULT_FPS = 20.0
DEFAULT_SPEED = 1.0
DEFAULT_DPI = 100

_MIN_DPI, _MAX_DPI = 20, 400


def frame_count(duration: float, fps: float, speed: float) -> int:
    """The frames of an animation of a run of ``duration`` [s]: round(fps * duration /
    speed) + 1 (frame 0 is t = 0, the last t = duration)."""
    return round(fps * duration / speed) + 1


def frame_times(duration: float, fps: float, speed: float) -> np.ndarray:
    """The run's time [s] each frame shows: min(j * speed / fps, duration)."""
    n = frame_count(duration, fps, speed)
    return np.minimum(np.arange(n) * (speed / fps), duration)


def _number(name: str, value: Any) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ScenarioError(f"{name}: must be a number (got {value!r})") from None
    return x


def check_options(fps: Any, speed: Any, trail: Any, dpi: Any, *, prefix: str = "") -> tuple[float, float, float | None, int]:
    """The options checked, as (fps, speed, trail, dpi); a refusal names the option
    (``prefix`` + its name: ``--fps`` on the command line) and the rule."""
    f = _number(f"{prefix}fps", fps)
    if not (math.isfinite(f) and 0 < f <= MAX_FPS):
        raise ScenarioError(f"{prefix}fps: must be a number > 0 and <= {MAX_FPS:g} [frames/s] (got {fps!r})")
    s = _number(f"{prefix}speed", speed)
    if not (math.isfinite(s) and s > 0):
        raise ScenarioError(f"{prefix}speed: must be a finite number > 0, seconds of run a second of video (got {speed!r})")
    tr = None
    if trail is not None:
        tr = _number(f"{prefix}trail", trail)
        if not (math.isfinite(tr) and tr >= 0):
            raise ScenarioError(f"{prefix}trail: must be a finite number >= 0 [s] (got {trail!r})")
    if isinstance(dpi, bool) or not isinstance(dpi, (int, np.integer)) or not _MIN_DPI <= dpi <= _MAX_DPI:
        raise ScenarioError(f"{prefix}dpi: must be a whole number from {_MIN_DPI} to {_MAX_DPI} (got {dpi!r})")
    return f, s, tr, int(dpi)


def check_out(out: Path, prefix: str = "") -> str:
    """The format (.gif or .mp4) of ``out``, refused where the suffix is another or its
    folder does not exist."""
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


def _writer(suffix: str, fps: float, prefix: str) -> tuple[Any, dict[str, Any]]:
    """The movie writer of a format and the rcParams it needs."""
    from matplotlib import animation

    if suffix == ".gif":
        return animation.PillowWriter(fps=fps), {}  # type: ignore[arg-type]  # a float works
    try:
        import imageio_ffmpeg
    except ImportError:
        raise MissingExtraError.of(f"{prefix}out: an .mp4 (or write a .gif)", "imageio-ffmpeg", "animate") from None
    exe = imageio_ffmpeg.get_ffmpeg_exe()
    writer = animation.FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])  # type: ignore[arg-type]
    return writer, {"animation.ffmpeg_path": exe}


def animate_run(
    result: SimulationResult,
    out: str | os.PathLike,
    *,
    fps: float = DEFAULT_FPS,
    speed: float = DEFAULT_SPEED,
    trail: float | None = None,
    dpi: int = DEFAULT_DPI,
    option_prefix: str = "",
) -> Path:
    """Writes the animation of ``result`` to ``out`` (.gif or .mp4; see the module's
    docstring for the frames) and returns its path.

    ``fps`` frames a second of video (<= :data:`MAX_FPS`); ``speed`` seconds of run a second
    of video; ``trail`` the seconds of front-point trail behind every robot (None: all of
    the run so far; 0: none); ``dpi`` the resolution (the figure is about 6.4 x 6 inches).
    ``option_prefix`` is put before an option's name in a refusal (``"--"`` for the command
    line).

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
    fps, speed, trail, dpi = check_options(fps, speed, trail, dpi, prefix=p)
    target = checked_path(out, f"{p}out")
    suffix = check_out(target, p)
    t = np.asarray(result.t)
    if len(t) == 0:
        why = f": {result.stop[1]}" if result.stop else ""
        raise ScenarioError(f"the run has no samples (it stopped at t = 0{why}): nothing to animate")
    duration = float(t[-1] - t[0])
    n = frame_count(duration, fps, speed)
    if n > MAX_FRAMES:
        raise ScenarioError(
            f"{p}fps, {p}speed: the animation would have {n} frames (round(fps * {duration:g} s / speed) + 1), "
            f"more than {MAX_FRAMES}; lower {p}fps or raise {p}speed"
        )
    writer, rc = _writer(suffix, fps, p)
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    with matplotlib.rc_context(cast(Any, rc)):
        fig, anim, _ = _animation(result, frame_times(duration, fps, speed) + t[0], speed, trail, dpi)
        try:
            with np.errstate(all="ignore"):
                return save_animation(anim, target, writer=writer, dpi=dpi, what=f"{p}out")
        finally:
            # matplotlib warns, when the object is collected, of an animation never drawn
            # (a save refused or interrupted before its first frame): that is not a mistake
            # here, and the warning would surface in whatever runs next
            anim._draw_was_started = True
            plt.close(fig)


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


def _animation(result: SimulationResult, times: np.ndarray, speed: float, trail: float | None,
               dpi: int) -> tuple[Any, Any, Any]:
    """The figure, its FuncAnimation (one frame a time of ``times``) and the function that
    draws frame j (returns the sample it shows)."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation
    from matplotlib.patches import Circle, Polygon

    from .plot._common import reference_path, robot_colors

    s = result.scenario
    r = result.robots
    t = np.asarray(r.t)
    names, leaders = r.names, [int(p) for p in r.leader_index]
    colors = robot_colors(len(names))
    body, wheel_r, wheelbase = s.robot.body_radius, s.robot.wheel_radius, s.robot.wheelbase
    # even pixel sizes (H.264 wants them)
    w_px, h_px = 2 * round(3.2 * dpi), 2 * round(3.0 * dpi)
    fig, ax = plt.subplots(figsize=(w_px / dpi, h_px / dpi), dpi=dpi, layout="constrained")
    rx, ry = reference_path(result)
    reach = body + wheel_r
    xs = np.concatenate([r.poses[:, :, 0].ravel(), r.fronts[:, :, 0].ravel(), rx])
    ys = np.concatenate([r.poses[:, :, 1].ravel(), r.fronts[:, :, 1].ravel(), ry])
    xs, ys = xs[np.isfinite(xs)], ys[np.isfinite(ys)]
    ax.set_xlim(xs.min() - 1.2 * reach, xs.max() + 1.2 * reach)
    ax.set_ylim(ys.min() - 1.2 * reach, ys.max() + 1.2 * reach)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    ax.plot(rx, ry, "--", color="black", lw=1.0, alpha=0.7, label=f"reference ({s.reference.kind})")
    (target,) = ax.plot([], [], "x", color="black", ms=7, mew=1.6, zorder=8, label="$\\chi^*(t)$")
    links = [ax.plot([], [], "-", color="tab:gray", lw=1.2, zorder=4)[0] for i in range(len(names)) if leaders[i] >= 0]
    trails, bodies, wheels, noses, fronts = [], [], [], [], []
    for i, name in enumerate(names):
        role = "root" if leaders[i] < 0 else f"follows {names[leaders[i]]}"
        trails.append(ax.plot([], [], "-", color=colors[i], lw=1.0, alpha=0.8, zorder=3)[0])
        circle = Circle((0.0, 0.0), body, facecolor=colors[i], edgecolor=colors[i], alpha=0.35, lw=1.2, zorder=5,
                        label=f"{name} ({role})")
        ax.add_patch(circle)
        bodies.append(circle)
        pair = [Polygon(np.zeros((4, 2)), closed=True, facecolor="0.15", edgecolor="none", zorder=6) for _ in range(2)]
        for w in pair:
            ax.add_patch(w)
        wheels.append(pair)
        noses.append(ax.plot([], [], "-", color=colors[i], lw=1.4, zorder=6)[0])
        fronts.append(ax.plot([], [], "o", color=colors[i], ms=4, zorder=7)[0])
    ax.legend(fontsize=7, loc="upper right", framealpha=0.8)
    # enough decimals that every frame's clock differs from the one before (the last frame
    # is at least half a step after the one before it)
    step = float(times[1] - times[0]) if len(times) > 1 else 1.0
    decimals = min(6, max(1, math.ceil(math.log10(2.0 / step))))
    clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", ha="left", fontsize=9, family="monospace",
                    bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "0.7"})
    ax.set_title(f"lfsmc: {len(names)} robots, x{speed:g} speed", fontsize=9)
    ts = float(s.sim.ts)

    def draw(j: int) -> int:
        now = float(times[j])
        k = int(np.clip(round((now - t[0]) / ts), 0, len(t) - 1))
        poses, front = r.poses[k], r.fronts[k]
        first = 0 if trail is None else int(np.searchsorted(t, t[k] - trail - 1e-12 * ts, side="left"))
        outlines = _body_outlines(poses, wheel_r, wheelbase)
        for i in range(len(names)):
            trails[i].set_data(r.fronts[first : k + 1, i, 0], r.fronts[first : k + 1, i, 1])
            bodies[i].center = (poses[i, 0], poses[i, 1])
            for w in range(2):
                wheels[i][w].set_xy(outlines[i, w])
            noses[i].set_data([poses[i, 0], front[i, 0]], [poses[i, 1], front[i, 1]])
            fronts[i].set_data([front[i, 0]], [front[i, 1]])
        for line, i in zip(links, [i for i in range(len(names)) if leaders[i] >= 0]):
            p = leaders[i]
            line.set_data([front[p, 0], front[i, 0]], [front[p, 1], front[i, 1]])
        target.set_data([r.reference[k, 0]], [r.reference[k, 1]])
        clock.set_text(f"t = {now:.{decimals}f} s")
        return k

    # lay the figure out once, for the first frame: every frame has the same layout
    draw(0)
    fig.canvas.draw()
    fig.set_layout_engine("none")
    def frame(j: int) -> None:
        draw(j)

    anim = FuncAnimation(fig, frame, frames=len(times), blit=False, repeat=False)
    return fig, anim, draw
