"""A run as an MCAP log (``pip install ".[mcap]"``) for the tools robotics users already
have: Foxglove and Rerun (Foxglove's JSON schemas), ``ros2 bag`` and every ROS 2 tool (ROS 2
messages, ``ros2=True``), read by the ``mcap`` and ``mcap-ros2-support`` packages, without
lfsmc (docs/integration.md).

Timestamps: every message of sample k is stamped (log time, publish time and the message's
own stamp) ``epoch_ns + round(t_k * 1e9)`` ns, with t_k = k Ts the run's time. The default
epoch is 0: the stamps *are* the run's time (as a ROS 2 node sees simulated time with
``use_sim_time``), so a tool shows the run starting at 1970-01-01T00:00:00Z; give the Unix
time of t = 0 as ``epoch_ns`` to place it elsewhere. The file's ``lfsmc`` metadata record
holds the epoch, the scenario (TOML) and the build.

Frames: poses are in the frame ``frame`` ("world", z up); each robot's own frame is named
after it ("leader", "follower"); orientations are the yaw quaternion (0, 0, sin(theta/2),
cos(theta/2)), w set.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, NoReturn

import numpy as np

from ._files import atomic_write
from .errors import MissingExtraError, ScenarioError
from .simulate import SimulationResult

__all__ = ["MAX_STAMP_NS", "ROS2_TOPICS", "TOPICS", "export_mcap", "topics"]

ROBOTS = ("leader", "follower")

#: The topics of a Foxglove (JSON) file and their schemas; "trail" topics are at the trail
#: rate, every other at every sample.
TOPICS = {
    "/leader/transform": "foxglove.FrameTransform",
    "/follower/transform": "foxglove.FrameTransform",
    "/reference/transform": "foxglove.FrameTransform",
    "/leader/trail": "foxglove.PosesInFrame",
    "/follower/trail": "foxglove.PosesInFrame",
    "/formation": "lfsmc.Formation",
    "/leader/control": "lfsmc.Control",
    "/follower/control": "lfsmc.Control",
}

#: The topics of a ROS 2 file (``ros2=True``) and their message types, every sample.
ROS2_TOPICS = {
    "/tf": "tf2_msgs/msg/TFMessage",
    "/leader/pose": "geometry_msgs/msg/PoseStamped",
    "/follower/pose": "geometry_msgs/msg/PoseStamped",
    "/leader/cmd_vel": "geometry_msgs/msg/TwistStamped",
    "/follower/cmd_vel": "geometry_msgs/msg/TwistStamped",
    "/leader/sigma": "std_msgs/msg/Float64MultiArray",
    "/follower/sigma": "std_msgs/msg/Float64MultiArray",
    "/formation/d": "std_msgs/msg/Float64",
    "/formation/alpha": "std_msgs/msg/Float64",
    "/formation/det_b": "std_msgs/msg/Float64",
    "/formation/singular": "std_msgs/msg/Bool",
}

# ------------------------------------------------------------- JSON schemas (Foxglove)

# each message's schema stated in full, as Foxglove reads it: the common fields (timestamp,
# t, numbers) repeat by design
_TIME = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}
_VECTOR3 = {
    "title": "foxglove.Vector3",
    "type": "object",
    "properties": {k: {"type": "number"} for k in ("x", "y", "z")},
}
_QUATERNION = {
    "title": "foxglove.Quaternion",
    "type": "object",
    "properties": {k: {"type": "number"} for k in ("x", "y", "z", "w")},
}

_SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.FrameTransform": {
        "title": "foxglove.FrameTransform",
        "description": "A transform between two reference frames in 3D space",
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "parent_frame_id": {"type": "string"},
            "child_frame_id": {"type": "string"},
            "translation": _VECTOR3,
            "rotation": _QUATERNION,
        },
    },
    "foxglove.PosesInFrame": {
        "title": "foxglove.PosesInFrame",
        "description": "An array of timestamped poses for an object or reference frame in 3D space",
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "frame_id": {"type": "string"},
            "poses": {
                "type": "array",
                "items": {
                    "title": "foxglove.Pose",
                    "type": "object",
                    "properties": {"position": _VECTOR3, "orientation": _QUATERNION},
                },
            },
        },
    },
    "lfsmc.Formation": {
        "title": "lfsmc.Formation",
        "description": "The follower's relative state at one sample (docs/model.md): d [m], alpha [rad], the "
        "formation error e = (d - d*, wrap(alpha - alpha*)), det B, whether the singularity policy acted",
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "t": {"type": "number"},
            "d": {"type": "number"},
            "alpha": {"type": "number"},
            "e_d": {"type": "number"},
            "e_alpha": {"type": "number"},
            "det_b": {"type": ["number", "null"]},
            "singular": {"type": "boolean"},
        },
    },
    "lfsmc.Control": {
        "title": "lfsmc.Control",
        "description": "A robot's controller at one sample: the command (v [m/s], omega [rad/s]) held until the "
        "next sample, the error e, the sliding variable sigma and nu_k",
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "t": {"type": "number"},
            "v": {"type": "number"},
            "omega": {"type": "number"},
            **{k: {"type": "array", "items": {"type": ["number", "null"]}} for k in ("e", "sigma", "nu")},
        },
    },
}

# ------------------------------------------------------- ROS 2 message definitions

_SEP = "=" * 80
_TIME_MSG = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec"
_HEADER_MSG = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id"
_VECTOR3_MSG = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z"
_QUATERNION_MSG = "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1"
_POINT_MSG = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z"


def _msgdef(main: str, *deps: str) -> str:
    return f"\n{_SEP}\n".join((main, *deps)) + "\n"


_MSGDEFS = {
    "geometry_msgs/msg/PoseStamped": _msgdef(
        "std_msgs/Header header\nPose pose",
        "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation",
        _POINT_MSG,
        _QUATERNION_MSG,
        _HEADER_MSG,
        _TIME_MSG,
    ),
    "geometry_msgs/msg/TwistStamped": _msgdef(
        "std_msgs/Header header\nTwist twist",
        "MSG: geometry_msgs/Twist\nVector3 linear\nVector3 angular",
        _VECTOR3_MSG,
        _HEADER_MSG,
        _TIME_MSG,
    ),
    "tf2_msgs/msg/TFMessage": _msgdef(
        "geometry_msgs/TransformStamped[] transforms",
        "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\nTransform transform",
        "MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation",
        _VECTOR3_MSG,
        _QUATERNION_MSG,
        _HEADER_MSG,
        _TIME_MSG,
    ),
    "std_msgs/msg/Float64": _msgdef("float64 data"),
    "std_msgs/msg/Bool": _msgdef("bool data"),
    "std_msgs/msg/Float64MultiArray": _msgdef(
        "MultiArrayLayout layout\nfloat64[] data",
        "MSG: std_msgs/MultiArrayLayout\nMultiArrayDimension[] dim\nuint32 data_offset",
        "MSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride",
    ),
}


# ------------------------------------------------------------------------ helpers


def _needs(module: str) -> NoReturn:
    raise MissingExtraError.of("MCAP export", f"the {module} package", "mcap")


def stamps(t: np.ndarray, epoch_ns: int) -> np.ndarray:
    """Each sample's timestamp [ns]: epoch_ns + round(t_k * 1e9)."""
    return epoch_ns + np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def _time(ns: int) -> tuple[int, int]:
    return ns // 1_000_000_000, ns % 1_000_000_000


def _quaternion(theta: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(0.5 * theta), "w": math.cos(0.5 * theta)}


def _number(x: float) -> float | None:
    """JSON has no NaN or infinity: null."""
    return x if math.isfinite(x) else None


@dataclass(frozen=True)
class _Trail:
    """Trail messages at samples 0, p, 2p, ... and the last, each with the poses at samples
    0, s, 2s, ... up to it and the sample itself."""

    every: int
    step: int

    def samples(self, n: int) -> Iterator[int]:
        yield from range(0, n, self.every)
        if (n - 1) % self.every:
            yield n - 1

    def poses(self, k: int) -> list[int]:
        out = list(range(0, k + 1, self.step))
        return out if out[-1] == k else [*out, k]


def _trail(run: SimulationResult, period: float, step: float) -> _Trail:
    ts = run.scenario.sim.ts
    for name, value in (("trail_period", period), ("trail_step", step)):
        if not (math.isfinite(value) and value > 0):
            raise ScenarioError(f"{name}: must be a finite number > 0 [s] (got {value!r})")
    return _Trail(max(1, round(period / ts)), max(1, round(step / ts)))


#: The largest stamp each profile holds [ns]: ROS 2's builtin_interfaces/Time has int32
#: seconds; MCAP's log times are uint64 and lfsmc computes stamps in int64.
MAX_STAMP_NS = {"ros2": (2**31 - 1) * 1_000_000_000 + 999_999_999, "foxglove": 2**63 - 1}


def _check_epoch(epoch_ns: Any, run: SimulationResult, ros2: bool, name: str) -> int:
    """``epoch_ns`` checked: an integer >= 0 whose sum with the run's last time [ns] fits the
    profile's stamps (:data:`MAX_STAMP_NS`)."""
    if not isinstance(epoch_ns, (int, np.integer)) or isinstance(epoch_ns, bool) or epoch_ns < 0:
        raise ScenarioError(f"{name}: must be an integer >= 0 [ns] (got {epoch_ns!r})")
    profile = "ros2" if ros2 else "foxglove"
    last = float(np.rint(float(run.t[-1]) * 1e9))  # the last stamp's offset, as stamps() rounds it
    most = MAX_STAMP_NS[profile] - int(last) if last < 2.0**63 else -1  # integers: exact to the nanosecond
    if not most >= int(epoch_ns):
        held = "ROS 2's builtin_interfaces/Time (int32 seconds)" if ros2 else "a 64-bit stamp"
        raise ScenarioError(
            f"{name}: must be an integer >= 0 [ns] at most {max(0, int(most))}, so that the last stamp (the run "
            f"ends at t = {float(run.t[-1]):g} s) fits {held} (got {epoch_ns!r})"
        )
    return int(epoch_ns)


@dataclass(frozen=True)
class _Robot:
    """One robot as a log has it: its name (its frame), topic namespace, arrays as lists,
    its leader's index (None for the root) and what only the pair's record holds."""

    name: str
    topic: str
    poses: list[list[float]]
    u: list[list[float]]
    e: list[list[float]]
    leader: int | None
    sigma: list[list[float]] | None = None
    nu: list[list[float]] | None = None


@dataclass(frozen=True)
class _Relative:
    """A follower's relative state to its leader, sample by sample, and its topic."""

    topic: str
    d: list[float]
    alpha: list[float]
    e_eta: list[list[float]]
    det_b: list[float]
    singular: list[bool] | None


def _ros_name(name: str) -> str:
    """A robot's name as a ROS 2 topic namespace (letters, digits and _, not starting with a
    digit): '-' becomes '_', a leading digit gets an 'r' before it."""
    text = name.replace("-", "_")
    return "r" + text if text[:1].isdigit() else text


def _robots(run: SimulationResult, ros2: bool) -> tuple[list[_Robot], list[_Relative | None]]:
    """Every robot of the run (the pair: its two, from the record's own columns; a formation
    of ``[[robots]]``: each one, from ``robots.*``), and each follower's relative state."""
    a = run.arrays
    if not run.scenario.robots:
        robots = [
            _Robot(
                who,
                who,
                a[who].tolist(),
                a[f"u_{who}"].tolist(),
                a["e_leader" if who == "leader" else "e_eta"].tolist(),
                None if who == "leader" else 0,
                a[f"sigma_{who}"].tolist(),
                a[f"nu_{who}"].tolist(),
            )
            for who in ROBOTS
        ]
        pair = _Relative(
            "/formation",
            a["d"].tolist(),
            a["alpha"].tolist(),
            a["e_eta"].tolist(),
            a["det_b"].tolist(),
            a["singular"].tolist(),
        )
        return robots, [None, pair]
    r = run.robots
    if "reference" in r.names:
        raise ScenarioError(
            "robots.reference: is the name of the reference's frame in an MCAP log: rename the robot to export the run"
        )
    topics = [_ros_name(n) if ros2 else n for n in r.names]
    for i, t in enumerate(topics):
        if topics.index(t) != i:
            raise ScenarioError(
                f"robots.{r.names[i]}, robots.{r.names[topics.index(t)]}: share the ROS 2 topic "
                f"namespace /{t} ('-' is '_' there): rename one to export the run"
            )
    every: list[_Robot] = []
    relative: list[_Relative | None] = []
    error_root = r.fronts[:, :, :] - r.reference[:, None, :]  # the root's tracking error chi - chi*
    for i, name in enumerate(r.names):
        leader = int(r.leader_index[i])
        e = r.e_eta[:, i] if leader >= 0 else error_root[:, i]
        every.append(
            _Robot(
                name, topics[i], r.poses[:, i].tolist(), r.u[:, i].tolist(), e.tolist(), None if leader < 0 else leader
            )
        )
        relative.append(
            None
            if leader < 0
            else _Relative(
                f"/{topics[i]}/formation",
                r.d[:, i].tolist(),
                r.alpha[:, i].tolist(),
                r.e_eta[:, i].tolist(),
                r.det_b[:, i].tolist(),
                None,
            )
        )
    return every, relative


def topics(run: SimulationResult, ros2: bool = False) -> dict[str, str]:
    """The topics of the run's log and their schemas (Foxglove) or message types (ROS 2).

    :data:`TOPICS` / :data:`ROS2_TOPICS` for the pair; for a formation of ``[[robots]]``
    the same per robot (``/NAME/...``; a follower's relative state on ``/NAME/formation``
    (Foxglove) or ``/NAME/formation/d``, ``alpha``, ``det_b`` (ROS 2)), all robots on ``/tf``.

    Parameters
    ----------
    run : SimulationResult
        The run.
    ros2 : bool
        ROS 2's topics and message types instead of Foxglove's topics and schemas.

    Returns
    -------
    dict
        Topic to its schema (Foxglove) or message type (ROS 2).

    Raises
    ------
    ScenarioError
        A robot is named ``reference`` (the reference's frame), or two robots' names map
        to the same ROS 2 namespace.
    """
    if not run.scenario.robots:
        return dict(ROS2_TOPICS if ros2 else TOPICS)
    robots, relative = _robots(run, ros2)
    out: dict[str, str] = {}
    if ros2:
        out["/tf"] = ROS2_TOPICS["/tf"]
    else:
        out["/reference/transform"] = TOPICS["/reference/transform"]
    for robot, rel in zip(robots, relative):
        ns = f"/{robot.topic}"
        if ros2:
            out |= {f"{ns}/pose": ROS2_TOPICS["/leader/pose"], f"{ns}/cmd_vel": ROS2_TOPICS["/leader/cmd_vel"]}
            if rel is not None:
                out |= {f"{rel.topic}/{k}": ROS2_TOPICS[f"/formation/{k}"] for k in ("d", "alpha", "det_b")}
        else:
            out |= {
                f"{ns}/transform": TOPICS["/leader/transform"],
                f"{ns}/trail": TOPICS["/leader/trail"],
                f"{ns}/control": TOPICS["/leader/control"],
            }
            if rel is not None:
                out[rel.topic] = TOPICS["/formation"]
    return out


def export_mcap(
    run: SimulationResult,
    path: str | os.PathLike[str],
    *,
    ros2: bool = False,
    epoch_ns: int = 0,
    frame: str = "world",
    trail_period: float = 1.0,
    trail_step: float = 0.1,
    option_prefix: str = "",
) -> dict[str, int]:
    """Writes ``run`` to the MCAP file ``path``; returns the message count of every topic.

    Every robot of the run is written: the pair's two (the topics of :data:`TOPICS` /
    :data:`ROS2_TOPICS`), or every robot of a formation of ``[[robots]]`` under its name
    (:func:`topics`). Foxglove's JSON schemas by default: a ``foxglove.FrameTransform`` per
    robot and for the reference point chi* every sample, the trails as
    ``foxglove.PosesInFrame`` (a message every ``trail_period`` [s] and at the last sample,
    with the poses every ``trail_step`` [s] from t = 0), and JSON channels for each
    follower's relative state (d, alpha, e, det B; the pair's also whether the singularity
    policy acted) and each robot's controller (v, omega, e; the pair's also sigma, nu).
    With ``ros2``, ROS 2 messages in CDR: ``/tf`` with every robot, ``geometry_msgs/PoseStamped``,
    ``geometry_msgs/TwistStamped`` (the command in the robot's frame), ``std_msgs`` for d,
    alpha, det B (and the pair's sigma and singular flag). Every per-sample topic has one
    message per sample of the run.

    Stamps are ``epoch_ns + round(t_k * 1e9)`` ns (see the module's docstring); ``epoch_ns``
    must leave the last one within the profile's stamps (:data:`MAX_STAMP_NS`).

    Parameters
    ----------
    run : SimulationResult
        The run, with at least one sample.
    path : path
        The MCAP file, written aside and renamed into place.
    ros2 : bool
        ROS 2 messages (:data:`ROS2_TOPICS`) instead of Foxglove's JSON (:data:`TOPICS`).
    epoch_ns : int
        The Unix time of t = 0 [ns], >= 0, with the last stamp within :data:`MAX_STAMP_NS`.
    frame : str
        The name of the fixed frame the poses are in.
    option_prefix : str
        Put before an option's name in a refusal (``"--"``: the command line's ``--epoch-ns``).
    trail_period : float
        The time between two trail messages of a Foxglove file [s] (rounded to whole
        samples, at least one).
    trail_step : float
        The time between two poses of a trail [s] (rounded to whole samples, at least one).

    Returns
    -------
    dict
        Topic to the number of messages written on it.

    Raises
    ------
    ScenarioError
        An argument out of its range, or a run without samples.
    MissingExtraError
        The ``mcap`` (or, with ``ros2``, ``mcap-ros2-support``) package is not installed.
    FileError
        The file cannot be written.
    """
    if len(run.t) == 0:
        raise ScenarioError("run: has no samples to export")
    epoch_ns = _check_epoch(epoch_ns, run, ros2, f"{option_prefix}epoch-ns" if option_prefix else "epoch_ns")
    if not frame or not isinstance(frame, str):
        raise ScenarioError(f"{option_prefix}frame: must be a non-empty name (got {frame!r})")
    trail = _trail(run, trail_period, trail_step)
    robots, relative = _robots(run, ros2)
    ns = stamps(run.t, epoch_ns)
    metadata = {
        "scenario_toml": run.scenario.to_toml(),
        "build": run.build,
        "epoch_ns": str(epoch_ns),
        "stamps": "epoch_ns + round(t * 1e9) ns, t the run's time from 0",
        "frame": frame,
        "stop": json.dumps(run.stop),
    }
    # written beside the target and renamed when complete: never a truncated log under its name
    with atomic_write(path) as file:
        if ros2:
            counts = _write_ros2(run, file, ns, frame, robots, relative, metadata)
        else:
            counts = _write_foxglove(run, file, ns, frame, trail, robots, relative, metadata)
    return counts


# _write_foxglove and _write_ros2 take the same prepared run (ros2 only lacks the trail) and
# write it in two encodings: the signatures repeat, the bodies do not
def _write_foxglove(
    run: SimulationResult,
    file: Any,
    ns: np.ndarray,
    frame: str,
    trail: _Trail,
    robots: list[_Robot],
    relative: list[_Relative | None],
    metadata: dict[str, str],
) -> dict[str, int]:
    try:
        from mcap.writer import Writer
    except ImportError:
        _needs("mcap")
    writer = Writer(file)
    writer.start(profile="", library="lfsmc")
    schema_ids = {
        name: writer.register_schema(name=name, encoding="jsonschema", data=json.dumps(schema).encode())
        for name, schema in _SCHEMAS.items()
    }
    names = topics(run)
    channels = {
        topic: writer.register_channel(topic=topic, message_encoding="json", schema_id=schema_ids[schema])
        for topic, schema in names.items()
    }
    counts = dict.fromkeys(names, 0)

    def put(topic: str, k: int, message: dict[str, Any]) -> None:
        stamp = int(ns[k])
        writer.add_message(
            channels[topic],
            log_time=stamp,
            publish_time=stamp,
            sequence=counts[topic],
            data=json.dumps(message, allow_nan=False).encode(),
        )
        counts[topic] += 1

    t = run.t.tolist()
    reference = run.arrays["reference"].tolist()
    trail_at = set(trail.samples(len(t)))
    for k in range(len(t)):
        sec, nsec = _time(int(ns[k]))
        stamp = {"sec": sec, "nsec": nsec}
        for robot in robots:
            x, y, theta = robot.poses[k]
            put(
                f"/{robot.topic}/transform",
                k,
                {
                    "timestamp": stamp,
                    "parent_frame_id": frame,
                    "child_frame_id": robot.name,
                    "translation": {"x": x, "y": y, "z": 0.0},
                    "rotation": _quaternion(theta),
                },
            )
        rx, ry = reference[k]
        put(
            "/reference/transform",
            k,
            {
                "timestamp": stamp,
                "parent_frame_id": frame,
                "child_frame_id": "reference",
                "translation": {"x": rx, "y": ry, "z": 0.0},
                "rotation": _quaternion(0.0),
            },
        )
        for rel in relative:
            if rel is not None:
                message = {
                    "timestamp": stamp,
                    "t": t[k],
                    "d": _number(rel.d[k]),
                    "alpha": _number(rel.alpha[k]),
                    "e_d": _number(rel.e_eta[k][0]),
                    "e_alpha": _number(rel.e_eta[k][1]),
                    "det_b": _number(rel.det_b[k]),
                }
                if rel.singular is not None:
                    message["singular"] = bool(rel.singular[k])
                put(rel.topic, k, message)
        for robot in robots:
            v, omega = robot.u[k]
            message = {"timestamp": stamp, "t": t[k], "v": v, "omega": omega, "e": [_number(x) for x in robot.e[k]]}
            if robot.sigma is not None and robot.nu is not None:
                message |= {"sigma": [_number(x) for x in robot.sigma[k]], "nu": [_number(x) for x in robot.nu[k]]}
            put(f"/{robot.topic}/control", k, message)
        if k in trail_at:
            for robot in robots:
                path = [
                    {
                        "position": {"x": robot.poses[j][0], "y": robot.poses[j][1], "z": 0.0},
                        "orientation": _quaternion(robot.poses[j][2]),
                    }
                    for j in trail.poses(k)
                ]
                put(f"/{robot.topic}/trail", k, {"timestamp": stamp, "frame_id": frame, "poses": path})
    writer.add_metadata("lfsmc", metadata)
    writer.finish()
    return counts


def _write_ros2(
    run: SimulationResult,
    file: Any,
    ns: np.ndarray,
    frame: str,
    robots: list[_Robot],
    relative: list[_Relative | None],
    metadata: dict[str, str],
) -> dict[str, int]:
    try:
        from mcap_ros2.writer import Writer
    except ImportError:
        _needs("mcap-ros2-support")
    writer = Writer(file)
    schemas = {name: writer.register_msgdef(name, text) for name, text in _MSGDEFS.items()}
    names = topics(run, ros2=True)
    counts = dict.fromkeys(names, 0)

    def put(topic: str, stamp: int, message: dict[str, Any]) -> None:
        writer.write_message(
            topic, schemas[names[topic]], message, log_time=stamp, publish_time=stamp, sequence=counts[topic]
        )
        counts[topic] += 1

    prefix = "/formation" if not run.scenario.robots else None
    for k in range(len(run.t)):
        stamp = int(ns[k])
        sec, nanosec = _time(stamp)
        header = {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame}
        transforms = []
        for robot in robots:
            x, y, theta = robot.poses[k]
            q = _quaternion(theta)
            put(
                f"/{robot.topic}/pose",
                stamp,
                {"header": header, "pose": {"position": {"x": x, "y": y, "z": 0.0}, "orientation": q}},
            )
            transforms.append(
                {
                    "header": header,
                    "child_frame_id": robot.name,
                    "transform": {"translation": {"x": x, "y": y, "z": 0.0}, "rotation": q},
                }
            )
            v, omega = robot.u[k]
            put(
                f"/{robot.topic}/cmd_vel",
                stamp,
                {
                    "header": {"stamp": header["stamp"], "frame_id": robot.name},
                    "twist": {"linear": {"x": v, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": omega}},
                },
            )
            if robot.sigma is not None:
                put(
                    f"/{robot.topic}/sigma",
                    stamp,
                    {
                        "layout": {"dim": [{"label": "sigma", "size": 2, "stride": 2}], "data_offset": 0},
                        "data": robot.sigma[k],
                    },
                )
        put("/tf", stamp, {"transforms": transforms})
        for rel in relative:
            if rel is None:
                continue
            base = prefix or rel.topic
            for key, values in (("d", rel.d), ("alpha", rel.alpha), ("det_b", rel.det_b)):
                put(f"{base}/{key}", stamp, {"data": values[k]})
            if rel.singular is not None:
                put(f"{base}/singular", stamp, {"data": bool(rel.singular[k])})
    writer.add_metadata("lfsmc", metadata)
    writer.finish()
    return counts
