r"""Time series written for ROS tooling: an MCAP file, a ROS 2 bag directory or a ROS 1 bag (``rosbags``).

So that an estimate opens in Foxglove, PlotJuggler or RViz beside the
original recording, :func:`write_ros_estimate` writes

- ``/external_effort``, ``sensor_msgs/msg/JointState``: ``name`` = the joint
  names, ``effort`` = the estimated external joint torque :math:`\hat d_k`
  (``position`` and ``velocity`` left empty, as the message allows);
- with a frame, ``/external_wrench``, ``geometry_msgs/msg/WrenchStamped``:
  ``header.frame_id`` = the frame, ``wrench.force`` and ``wrench.torque`` =
  the first and last three columns of the wrench *in the frame's own axes*,
  :math:`R_{wf}^\top f` and :math:`R_{wf}^\top m` with :math:`R_{wf}` the
  frame's orientation at that sample (:func:`in_frame_axes`):
  a ``WrenchStamped`` is read in the axes of its ``frame_id``, and RViz and
  Foxglove draw it at that frame's origin rotated by that frame's
  orientation, as they draw a force-torque sensor's. The estimate's tables
  keep the world-aligned values;
- with a frame and the flags of the damped samples, ``/external_wrench_singular``,
  ``std_msgs/msg/Bool``: ``data`` is true where the wrench's damped least
  squares was active (:func:`nldob.wrench.contact_wrench_result`), so a plot of
  the wrench can be read next to it. ``WrenchStamped`` has no field for it,
  and a topic of its own plots in Foxglove and PlotJuggler as 0 / 1 on the
  same clock. ``Bool`` has no header: its stamp is the message's record time,
  the same :math:`s_k` as the wrench's header.

:func:`write_joint_states` writes a ``/joint_states`` log (position,
velocity, effort) that :func:`nldob.read_log` reads back.

The writers take plain arrays, names and times, not an
:class:`~nldob.estimation.Estimate`, so that this module stays in the I/O
layer below the estimation (data flows io -> ... -> estimation).

**Formats**, by the name of the target: ``.mcap`` is one MCAP file (ROS 2
profile, CDR messages with their ``ros2msg`` schemas, what ``ros2 bag record
-s mcap`` writes inside its directory); ``.bag`` is a ROS 1 bag (Noetic
message definitions); a name without extension is a ROS 2 bag directory
(``metadata.yaml`` and a ``.db3`` sqlite3 file, or ``storage="mcap"``).

**Time.** Sample :math:`k` is stamped
:math:`s_k = s_0 + \operatorname{round}(10^9 t_k)` nanoseconds, in the
header and as the bag's record time, where :math:`s_0` is ``start_ns``, the
epoch of :math:`t = 0` in integer nanoseconds (pass the original log's first
stamp to line the output up with it). Times are seconds from that start:
float64 seconds are exact to the nanosecond only below :math:`2^{53}` ns
(104 days), so epoch times in seconds are refused.

**Atomic.** The bag is written into a temporary directory next to the
target; a file target is then renamed into place with
:func:`nldob.io.writers.atomic_path`, a directory target with
:func:`os.rename`. An error leaves neither a partial output nor a temporary
behind. An existing file is replaced, unless it is read-only or one of the
``inputs`` (:func:`nldob.io.writers.check_output`); an existing directory is
not (remove it first).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from nldob import _checks
from nldob.exceptions import DimensionError, InvalidParameterError, NonFiniteError
from nldob.io.bag import DEFAULT_TOPIC, JOINT_STATE
from nldob.io.writers import Inputs, atomic_path, check_output
from nldob.typing import Matrix, Vector

#: Integer nanosecond stamps (N,).
Stamps = npt.NDArray[np.int64]

#: Topic of the estimated external joint torques.
EFFORT_TOPIC = "/external_effort"
#: Topic of the estimated wrench at the frame.
WRENCH_TOPIC = "/external_wrench"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
#: Topic of the flags of the damped (near-singular) wrench samples.
SINGULAR_TOPIC = "/external_wrench_singular"
BOOL = "std_msgs/msg/Bool"
#: A ROS output by the target's name: ``.mcap`` file, ROS 2 bag directory, ROS 1 ``.bag`` file.
RosFormat = Literal["mcap", "ros2", "ros1"]
#: Storage of a ROS 2 bag directory.
Storage = Literal["sqlite3", "mcap"]
ROS_SUFFIXES: dict[str, RosFormat] = {".mcap": "mcap", ".bag": "ros1", "": "ros2"}
#: Largest stamp written [ns]: the signed 32-bit seconds of ROS 2's ``builtin_interfaces/Time`` (year 2038).
MAX_STAMP_NS = 2**31 * 1_000_000_000 - 1
#: Times in seconds at or beyond this are not exact to the nanosecond in float64.
EXACT_SECONDS = 2.0**53 * 1e-9


def ros_format(path: str | os.PathLike[str]) -> RosFormat | None:
    """The ROS output ``path`` names (``.mcap``, ``.bag``, no extension: a ROS 2 directory), or ``None``."""
    return ROS_SUFFIXES.get(Path(path).suffix.lower())


def check_ros_target(path: str | os.PathLike[str]) -> RosFormat:
    """The ROS format of ``path``, or raise :class:`~nldob.exceptions.InvalidParameterError` before any work.

    Raises:
        InvalidParameterError: Another extension, or an existing directory as a ROS 2 bag target.
    """
    kind = ros_format(path)
    if kind is None:
        raise InvalidParameterError(
            f"cannot write {path} as ROS output: the name must end in .mcap (an MCAP file), .bag (a ROS 1 bag) "
            f"or have no extension (a ROS 2 bag directory), got {Path(path).suffix!r}"
        )
    if kind == "ros2" and Path(path).exists():
        raise InvalidParameterError(
            f"cannot write the ROS 2 bag directory {path}: it exists already and is not overwritten; "
            "remove it or choose another name"
        )
    return kind


def write_ros_estimate(
    path: str | os.PathLike[str],
    t: Any,
    joint_names: Sequence[str],
    external_effort: Any,
    *,
    frame: str | None = None,
    wrench: Any = None,
    rotation: Any = None,
    singular: Any = None,
    start_ns: int = 0,
    storage: Storage = "sqlite3",
    inputs: Inputs = (),
) -> Path:
    """Write ``/external_effort`` (and, with a frame, ``/external_wrench``) as ROS messages; returns the path.

    Args:
        path: ``out.mcap``, ``out.bag`` or a new directory name (see the module docstring).
        t: Sample times in seconds from ``start_ns`` (N,), strictly increasing.
        joint_names: The joint of each column of ``external_effort`` (n names).
        external_effort: The estimated external joint torques (N, n).
        frame: The frame of ``wrench`` (its ``header.frame_id``); given together with ``wrench``.
        wrench: Force and torque at ``frame``, world-aligned axes (N, 6).
        rotation: The frame's orientation in the world at each sample, :math:`R_{wf}` (N, 3, 3), given
            with ``wrench``: the messages carry the wrench in the frame's axes (:func:`in_frame_axes`).
        singular: Where the wrench is damped (N,) booleans, written as ``/external_wrench_singular``;
            only with a wrench.
        start_ns: The epoch of ``t = 0`` in nanoseconds (the original log's first stamp).
        storage: Storage of a ROS 2 bag directory.
        inputs: Files that must not be overwritten (:func:`nldob.io.writers.check_output`).

    Returns:
        ``path``.

    Raises:
        InvalidParameterError: A bad target (see :func:`check_ros_target`), times, names or frame.
        DimensionError: Arrays whose shapes do not fit ``t`` and the names.
        NonFiniteError: NaN or infinity in ``t`` or an array.
    """
    stamps = _stamps(t, start_ns)
    names = _names(joint_names)
    effort = _checks.samples("external_effort", external_effort, len(names), len(stamps))
    empty = np.empty(0)
    streams = [_joint_states(EFFORT_TOPIC, names, lambda k: (empty, empty, effort[k]))]
    if not (frame is None) == (wrench is None) == (rotation is None):
        raise InvalidParameterError(
            "frame, wrench and rotation go together: give all three (the wrench, its frame and the frame's "
            "orientation per sample) or none"
        )
    if frame is not None:
        if not isinstance(frame, str) or not frame:
            raise InvalidParameterError(f"frame must be a non-empty frame name, got {frame!r}")
        forces = in_frame_axes(_checks.samples("wrench", wrench, 6, len(stamps)), rotation)
        streams.append(_wrench_stamped(WRENCH_TOPIC, frame, forces))
    if singular is not None:
        if frame is None:
            raise InvalidParameterError("singular flags the wrench's samples: give them with the frame and wrench")
        streams.append(_bools(SINGULAR_TOPIC, _flags("singular", singular, len(stamps))))
    return _write(path, stamps, streams, storage, inputs)


def in_frame_axes(wrench: Any, rotation: Any) -> Matrix:
    r"""World-aligned wrenches (N, 6) in the axes of their frame: :math:`(R_{wf}^\top f, R_{wf}^\top m)` per row.

    Args:
        wrench: ``(fx, fy, fz, mx, my, mz)`` per sample, world-aligned axes (N, 6).
        rotation: The frame's orientation :math:`R_{wf}` at each sample (N, 3, 3).

    Raises:
        DimensionError: ``rotation`` is not one 3 x 3 matrix per row of ``wrench``.
    """
    W = _checks.samples("wrench", wrench, 6)
    R = _checks.real_array("rotation", rotation)
    if R.shape != (len(W), 3, 3):
        raise DimensionError(f"rotation has shape {R.shape}, expected ({len(W)}, 3, 3): one per wrench sample")
    force = np.einsum("nji,nj->ni", R, W[:, :3])
    moment = np.einsum("nji,nj->ni", R, W[:, 3:])
    return np.hstack([force, moment])


def write_joint_states(
    path: str | os.PathLike[str],
    t: Any,
    joint_names: Sequence[str],
    position: Any,
    velocity: Any,
    effort: Any,
    *,
    topic: str = DEFAULT_TOPIC,
    start_ns: int = 0,
    storage: Storage = "sqlite3",
    inputs: Inputs = (),
) -> Path:
    """Write a joint log as ``sensor_msgs/msg/JointState`` messages on ``topic``; returns the path.

    Args:
        path: ``out.mcap``, ``out.bag`` or a new directory name (see the module docstring).
        t: Sample times in seconds from ``start_ns`` (N,), strictly increasing.
        joint_names: The joint of each column (n names).
        position: Joint angles (N, n).
        velocity: Joint velocities (N, n).
        effort: Applied joint torques (N, n).
        topic: The topic.
        start_ns: The epoch of ``t = 0`` in nanoseconds.
        storage: Storage of a ROS 2 bag directory.
        inputs: Files that must not be overwritten (:func:`nldob.io.writers.check_output`).

    Returns:
        ``path``.

    Raises:
        InvalidParameterError: A bad target (see :func:`check_ros_target`), times or names.
        DimensionError: Arrays whose shapes do not fit ``t`` and the names.
        NonFiniteError: NaN or infinity in ``t`` or an array.
    """
    stamps = _stamps(t, start_ns)
    names = _names(joint_names)
    given = {"position": position, "velocity": velocity, "effort": effort}
    fields = [_checks.samples(label, value, len(names), len(stamps)) for label, value in given.items()]
    return _write(path, stamps, [_joint_states(topic, names, lambda k: tuple(f[k] for f in fields))], storage, inputs)


@dataclass(frozen=True)
class _Stream:
    """One topic: its message type and ``message(types, header, k)`` building sample k's message."""

    topic: str
    msgtype: str
    message: Callable[[dict[str, Any], Any, int], Any]
    frame_id: str = ""


def _joint_states(topic: str, names: list[str], values: Callable[[int], tuple[Vector, ...]]) -> _Stream:
    def message(types: dict[str, Any], header: Any, k: int) -> Any:
        position, velocity, effort = values(k)
        return types[JOINT_STATE](header=header, name=names, position=position, velocity=velocity, effort=effort)

    return _Stream(topic, JOINT_STATE, message)


def _wrench_stamped(topic: str, frame: str, wrench: Matrix) -> _Stream:
    def message(types: dict[str, Any], header: Any, k: int) -> Any:
        vector = types["geometry_msgs/msg/Vector3"]
        fx, fy, fz, mx, my, mz = (float(x) for x in wrench[k])
        body = types["geometry_msgs/msg/Wrench"](force=vector(x=fx, y=fy, z=fz), torque=vector(x=mx, y=my, z=mz))
        return types[WRENCH_STAMPED](header=header, wrench=body)

    return _Stream(topic, WRENCH_STAMPED, message, frame_id=frame)


def _bools(topic: str, flags: list[bool]) -> _Stream:
    def message(types: dict[str, Any], header: Any, k: int) -> Any:
        return types[BOOL](data=flags[k])

    return _Stream(topic, BOOL, message)


def _flags(name: str, values: Any, length: int) -> list[bool]:
    """``values`` as N booleans, or raise: a bool array, or 0 / 1 numbers."""
    array = np.asarray(values)
    if array.shape != (length,):
        raise DimensionError(f"{name} has shape {array.shape}, expected ({length},), one flag per sample")
    if array.dtype != np.bool_ and not (array.dtype.kind in "iuf" and np.isin(array, (0, 1)).all()):
        raise InvalidParameterError(f"{name} must hold booleans (or 0 and 1), got {array.dtype} values")
    return [bool(x) for x in array]


def _stamps(t: Any, start_ns: int) -> Stamps:
    """Integer nanosecond stamps ``start_ns + round(1e9 t)``, checked to increase and to fit ROS time."""
    times = _checks.real_array("t", t)
    if times.ndim != 1 or times.size == 0:
        raise DimensionError(f"t has shape {times.shape}, expected (N,) with N >= 1 sample times")
    if not np.isfinite(times).all():
        bad = int(np.flatnonzero(~np.isfinite(times))[0])
        raise NonFiniteError(f"t[{bad}] is {times[bad]}, expected a finite time")
    start = _checks.count("start_ns", start_ns)
    reach = float(np.abs(times).max())
    if reach >= EXACT_SECONDS:
        raise InvalidParameterError(
            f"t reaches {reach:.6g} s: float64 seconds are not exact to the nanosecond beyond {EXACT_SECONDS:.4g} s; "
            "pass times from the start of the log and the start's epoch as start_ns (integer nanoseconds)"
        )
    stamps = start + np.rint(times * 1e9).astype(np.int64)
    steps = np.diff(stamps)
    if (steps <= 0).any():
        k = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise InvalidParameterError(
            f"t must increase by at least 1 ns per sample: t[{k}] = {times[k]!r} s "
            f"after t[{k - 1}] = {times[k - 1]!r} s"
        )
    if stamps[0] < 0 or stamps[-1] > MAX_STAMP_NS:
        raise InvalidParameterError(
            f"stamps from {stamps[0]} ns to {stamps[-1]} ns are outside ROS time [0, {MAX_STAMP_NS}] ns "
            "(start_ns + t must not be negative)"
        )
    return stamps


def _names(joint_names: Sequence[str]) -> list[str]:
    if isinstance(joint_names, str) or not all(isinstance(name, str) and name for name in joint_names):
        raise InvalidParameterError(f"joint_names must be a sequence of non-empty names, got {joint_names!r:.80}")
    names = list(joint_names)
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise InvalidParameterError(f"joint_names repeat {', '.join(repeated)}: each column needs its own joint")
    return names


def _write(
    path: str | os.PathLike[str], stamps: Stamps, streams: list[_Stream], storage: Storage, inputs: Inputs
) -> Path:
    """Write every stream's message at every stamp into a staging directory, then move the result to ``path``."""
    kind = check_ros_target(path)
    inputs = tuple(inputs)  # checked twice: before the work and at the rename
    check_output(path, inputs)
    _checks.choice("storage", storage, ("sqlite3", "mcap"))
    target = Path(path)
    with tempfile.TemporaryDirectory(prefix=f".{target.name}.", dir=target.parent) as staging:
        # the storage file inside a ROS 2 bag is named after its directory: name the staged bag as the target
        bag = Path(staging, target.stem if kind == "mcap" else target.name)
        _write_bag(bag, kind, storage, stamps, streams)
        if kind == "ros2":
            os.rename(bag, target)
        else:
            with atomic_path(target, inputs) as temporary:
                os.replace(bag / f"{bag.name}.mcap" if kind == "mcap" else bag, temporary)
    return target


def _write_bag(bag: Path, kind: RosFormat, storage: Storage, stamps: Stamps, streams: list[_Stream]) -> None:
    """Write the bag with rosbags: ROS 1 (Noetic types, ROS 1 serialization) or ROS 2 (Humble types, CDR)."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    ros1 = kind == "ros1"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    serialize = store.serialize_ros1 if ros1 else store.serialize_cdr
    header_type, time_type = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    plugin = StoragePlugin.MCAP if kind == "mcap" or storage == "mcap" else StoragePlugin.SQLITE3
    writer = Writer1(bag) if ros1 else Writer2(bag, version=Writer2.VERSION_LATEST, storage_plugin=plugin)
    with writer:
        connections = [writer.add_connection(s.topic, s.msgtype, typestore=store) for s in streams]
        for k, stamp in enumerate(stamps.tolist()):
            seconds, nanoseconds = divmod(stamp, 1_000_000_000)
            time = time_type(sec=seconds, nanosec=nanoseconds)
            for stream, connection in zip(streams, connections, strict=True):
                sequence = {"seq": k} if ros1 else {}  # ROS 1 headers count their messages
                header = header_type(**sequence, stamp=time, frame_id=stream.frame_id)
                writer.write(connection, stamp, serialize(stream.message(store.types, header, k), stream.msgtype))
