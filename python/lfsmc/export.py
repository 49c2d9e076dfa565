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
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, NoReturn

import numpy as np

from ._files import atomic_write
from .errors import MissingExtraError, ScenarioError
from .simulate import SimulationResult

__all__ = ["ROS2_TOPICS", "TOPICS", "export_mcap"]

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


def export_mcap(
    run: SimulationResult,
    path: str | os.PathLike[str],
    *,
    ros2: bool = False,
    epoch_ns: int = 0,
    frame: str = "world",
    trail_period: float = 1.0,
    trail_step: float = 0.1,
) -> dict[str, int]:
    """Writes ``run`` to the MCAP file ``path``; returns the message count of every topic.

    Foxglove's JSON schemas by default (:data:`TOPICS`): a ``foxglove.FrameTransform`` per
    robot and for the reference point chi* every sample, the trails as
    ``foxglove.PosesInFrame`` (a message every ``trail_period`` [s] and at the last sample,
    with the poses every ``trail_step`` [s] from t = 0), and JSON channels for the relative
    state (d, alpha, e, det B, singular) and each robot's controller (v, omega, e, sigma,
    nu). With ``ros2``, ROS 2 messages in CDR (:data:`ROS2_TOPICS`): ``/tf``,
    ``geometry_msgs/PoseStamped``, ``geometry_msgs/TwistStamped`` (the command in the
    robot's frame), ``std_msgs`` for sigma, d, alpha, det B and the singular flag. Every
    per-sample topic has one message per sample of the run.

    Stamps are ``epoch_ns + round(t_k * 1e9)`` ns (see the module's docstring).

    Parameters
    ----------
    run : SimulationResult
        The run, with at least one sample.
    path : path
        The MCAP file, written aside and renamed into place.
    ros2 : bool
        ROS 2 messages (:data:`ROS2_TOPICS`) instead of Foxglove's JSON (:data:`TOPICS`).
    epoch_ns : int
        The Unix time of t = 0 [ns], 0 <= epoch_ns < 2**62.
    frame : str
        The name of the fixed frame the poses are in.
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
    if not isinstance(epoch_ns, (int, np.integer)) or isinstance(epoch_ns, bool) or not 0 <= epoch_ns < 2**62:
        raise ScenarioError(f"epoch_ns: must be an integer >= 0 [ns] (got {epoch_ns!r})")
    if not frame or not isinstance(frame, str):
        raise ScenarioError(f"frame: must be a non-empty name (got {frame!r})")
    trail = _trail(run, trail_period, trail_step)
    if len(run.t) == 0:
        raise ScenarioError("run: has no samples to export")
    ns = stamps(run.t, int(epoch_ns))
    metadata = {
        "scenario_toml": run.scenario.to_toml(),
        "build": run.build,
        "epoch_ns": str(int(epoch_ns)),
        "stamps": "epoch_ns + round(t * 1e9) ns, t the run's time from 0",
        "frame": frame,
        "stop": json.dumps(run.stop),
    }
    # written beside the target and renamed when complete: never a truncated log under its name
    with atomic_write(path) as file:
        if ros2:
            counts = _write_ros2(run, file, ns, frame, metadata)
        else:
            counts = _write_foxglove(run, file, ns, frame, trail, metadata)
    return counts


def _write_foxglove(
    run: SimulationResult, file: Any, ns: np.ndarray, frame: str, trail: _Trail, metadata: dict[str, str]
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
    channels = {
        topic: writer.register_channel(topic=topic, message_encoding="json", schema_id=schema_ids[schema])
        for topic, schema in TOPICS.items()
    }
    counts = dict.fromkeys(TOPICS, 0)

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

    a = run.arrays
    poses = {"leader": a["leader"], "follower": a["follower"]}
    inputs = {"leader": a["u_leader"], "follower": a["u_follower"]}
    errors = {"leader": a["e_leader"], "follower": a["e_eta"]}
    trail_at = set(trail.samples(len(run.t)))
    for k in range(len(run.t)):
        sec, nsec = _time(int(ns[k]))
        stamp = {"sec": sec, "nsec": nsec}
        for who in ROBOTS:
            x, y, theta = poses[who][k].tolist()
            put(
                f"/{who}/transform",
                k,
                {
                    "timestamp": stamp,
                    "parent_frame_id": frame,
                    "child_frame_id": who,
                    "translation": {"x": x, "y": y, "z": 0.0},
                    "rotation": _quaternion(theta),
                },
            )
        rx, ry = a["reference"][k].tolist()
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
        put(
            "/formation",
            k,
            {
                "timestamp": stamp,
                "t": float(a["t"][k]),
                "d": _number(float(a["d"][k])),
                "alpha": _number(float(a["alpha"][k])),
                "e_d": _number(float(a["e_eta"][k, 0])),
                "e_alpha": _number(float(a["e_eta"][k, 1])),
                "det_b": _number(float(a["det_b"][k])),
                "singular": bool(a["singular"][k]),
            },
        )
        for who in ROBOTS:
            v, omega = inputs[who][k].tolist()
            put(
                f"/{who}/control",
                k,
                {
                    "timestamp": stamp,
                    "t": float(a["t"][k]),
                    "v": v,
                    "omega": omega,
                    "e": [_number(x) for x in errors[who][k].tolist()],
                    "sigma": [_number(x) for x in a[f"sigma_{who}"][k].tolist()],
                    "nu": [_number(x) for x in a[f"nu_{who}"][k].tolist()],
                },
            )
        if k in trail_at:
            for who in ROBOTS:
                path = [
                    {
                        "position": {"x": float(p[0]), "y": float(p[1]), "z": 0.0},
                        "orientation": _quaternion(float(p[2])),
                    }
                    for p in poses[who][trail.poses(k)]
                ]
                put(f"/{who}/trail", k, {"timestamp": stamp, "frame_id": frame, "poses": path})
    writer.add_metadata("lfsmc", metadata)
    writer.finish()
    return counts


def _write_ros2(
    run: SimulationResult, file: Any, ns: np.ndarray, frame: str, metadata: dict[str, str]
) -> dict[str, int]:
    try:
        from mcap_ros2.writer import Writer
    except ImportError:
        _needs("mcap-ros2-support")
    writer = Writer(file)
    schemas = {name: writer.register_msgdef(name, text) for name, text in _MSGDEFS.items()}
    counts = dict.fromkeys(ROS2_TOPICS, 0)

    def put(topic: str, stamp: int, message: dict[str, Any]) -> None:
        writer.write_message(
            topic, schemas[ROS2_TOPICS[topic]], message, log_time=stamp, publish_time=stamp, sequence=counts[topic]
        )
        counts[topic] += 1

    a = run.arrays
    poses = {"leader": a["leader"], "follower": a["follower"]}
    inputs = {"leader": a["u_leader"], "follower": a["u_follower"]}
    scalar: dict[str, Callable[[int], Any]] = {
        "/formation/d": lambda k: float(a["d"][k]),
        "/formation/alpha": lambda k: float(a["alpha"][k]),
        "/formation/det_b": lambda k: float(a["det_b"][k]),
        "/formation/singular": lambda k: bool(a["singular"][k]),
    }
    for k in range(len(run.t)):
        stamp = int(ns[k])
        sec, nanosec = _time(stamp)
        header = {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame}
        transforms = []
        for who in ROBOTS:
            x, y, theta = poses[who][k].tolist()
            q = _quaternion(theta)
            put(
                f"/{who}/pose",
                stamp,
                {"header": header, "pose": {"position": {"x": x, "y": y, "z": 0.0}, "orientation": q}},
            )
            transforms.append(
                {
                    "header": header,
                    "child_frame_id": who,
                    "transform": {"translation": {"x": x, "y": y, "z": 0.0}, "rotation": q},
                }
            )
            v, omega = inputs[who][k].tolist()
            put(
                f"/{who}/cmd_vel",
                stamp,
                {
                    "header": {"stamp": header["stamp"], "frame_id": who},
                    "twist": {"linear": {"x": v, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": omega}},
                },
            )
            put(
                f"/{who}/sigma",
                stamp,
                {
                    "layout": {"dim": [{"label": "sigma", "size": 2, "stride": 2}], "data_offset": 0},
                    "data": a[f"sigma_{who}"][k].tolist(),
                },
            )
        put("/tf", stamp, {"transforms": transforms})
        for topic, value in scalar.items():
            put(topic, stamp, {"data": value(k)})
    writer.add_metadata("lfsmc", metadata)
    writer.finish()
    return counts
