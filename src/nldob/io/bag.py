"""Joint logs from ROS bags, read without a ROS install (the ``rosbags`` package).

ROS 1 ``.bag`` files and ROS 2 bags (a directory with ``metadata.yaml``, or a
bare ``.db3`` / ``.mcap`` storage file) are opened with
``rosbags.highlevel.AnyReader``; messages of a ``sensor_msgs/JointState``
topic are deserialized with the bag's own message definitions, or with the
ROS 2 Humble typestore for bags that carry none.

Joints are mapped by name. A message may carry only some joints (arm and
gripper published separately) or joints the robot does not have: messages
with the same stamp form one sample, and a joint absent from a sample keeps
its last value (zero-order hold); samples before every joint of the robot has
been seen are dropped. Both are said in the log's notes. Times are the header
stamps, or the bag's receive times when some stamps are zero, measured from
the first sample (integer nanoseconds, so no float64 precision is lost on
epoch times); the first stamp is the log's ``start_ns``.

:class:`BagChunks` reads the bag one message at a time, in passes: the joint
names of the topic's messages (to map the robot's joints by name) and whether
some header stamps are zero; the merged samples (:class:`JointStateMerger`),
for their number, the first stamp and the joints that never carry an effort
or a velocity; then the samples a chunk at a time, checked, scaled and
differentiated by :mod:`nldob.io.chunks`. :func:`read_bag` is the
concatenation of the chunks.
"""

from __future__ import annotations

import sqlite3
import struct
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from nldob.exceptions import LogFileNotFoundError, LogFormatError
from nldob.io.artefacts import Clock
from nldob.io.chunks import CHUNK_ROWS, LogChunks, RawChunk
from nldob.io.log import ExtraJoints, JointLog, TimeScale, check_unique, select_joints
from nldob.typing import Vector

DEFAULT_TOPIC = "/joint_states"
JOINT_STATE = "sensor_msgs/msg/JointState"
BAG_SUFFIXES: tuple[str, ...] = (".bag", ".db3", ".mcap")


def is_bag(path: str | Path) -> bool:
    """Whether ``path`` names a ROS bag: a ``.bag``/``.db3``/``.mcap`` file or a ROS 2 bag directory."""
    path = Path(path)
    return path.suffix.lower() in BAG_SUFFIXES or (path.is_dir() and (path / "metadata.yaml").is_file())


def read_bag(
    path: str | Path,
    joints: Sequence[str] | None = None,
    robot_name: str = "the robot",
    extra_joints: ExtraJoints = "ignore",
    topic: str = DEFAULT_TOPIC,
) -> JointLog:
    """Read the ``sensor_msgs/JointState`` messages of ``topic`` from a ROS 1 or ROS 2 bag.

    Args:
        path: The bag (``.bag``, ``.db3``, ``.mcap`` or a ROS 2 bag directory).
        joints: The robot's joint names (``None``: every joint in the bag).
        robot_name: For messages.
        extra_joints: ``"ignore"`` (default: grippers and other devices often
            share the topic) or ``"error"``.
        topic: The JointState topic.

    Returns:
        The log, one row per distinct stamp, columns in the order of ``joints``.

    Raises:
        LogFileNotFoundError: No such bag.
        LogFormatError: Unreadable bag, no such topic, another message type,
            inconsistent messages, joints that do not fit, NaN, time going back.
    """
    return BagChunks(path, joints, robot_name, extra_joints, topic, in_memory=True).read()


def as_dict(source: str, topic: str, number: int, message: Any, received: int) -> dict[str, Any]:
    """A decoded JointState as the dict the readers merge (names, stamp, fields); raise for mismatched sizes."""
    names = [str(name) for name in message.name]
    check_unique(source, names, f"message {number} of {topic}: joint", lambda k: f"entry {k}")
    values = {}
    for field in ("position", "velocity", "effort"):
        array = np.asarray(getattr(message, field), dtype=np.float64)
        if array.size not in (0, len(names)):
            raise LogFormatError(
                f"{source}: message {number} of {topic} has {len(names)} names but {array.size} {field} values"
            )
        values[field] = array
    if values["position"].size == 0 and names:
        raise LogFormatError(f"{source}: message {number} of {topic} has names but no position")
    stamp = int(message.header.stamp.sec) * 1_000_000_000 + int(message.header.stamp.nanosec)
    return {"number": number, "stamp": stamp, "received": received, "name": names, **values}


#: One merged sample: (stamp [ns], position, velocity, effort, number of its first message).
Sample = tuple[int, Vector, Vector, Vector, int]
#: The JointState fields a sample carries.
FIELDS = ("position", "velocity", "effort")


class JointStateMerger:
    """Samples from JointState messages pushed in bag order: ``read_bag``'s merge, also used chunk by chunk.

    Messages with one stamp and different joints (arm and gripper) form one sample; a joint absent
    from it keeps its last value; a message that repeats another of its stamp exactly is dropped
    (counted in :attr:`repeated`); two that give one joint different values at one stamp are refused,
    as a CSV refuses a repeated time: which is the sample would be a guess. Samples before every
    wanted joint has been seen are dropped (:attr:`dropped`); samples holding a joint from an earlier
    stamp are counted in :attr:`held`.

    Args:
        wanted: The joints of a sample, in its column order.
        source: The bag's name, for messages.
        topic: The topic, for messages.
    """

    def __init__(self, wanted: Sequence[str], source: str = "the bag", topic: str = DEFAULT_TOPIC) -> None:
        """Start before the first message."""
        self._wanted, self._source, self._topic = list(wanted), source, topic
        self._column = {name: j for j, name in enumerate(wanted)}
        n = len(wanted)
        self._state = {field: np.full(n, np.nan) for field in FIELDS}
        self._known = np.zeros(n, dtype=bool)
        self._updated = np.zeros(n, dtype=bool)
        self._given_by = np.zeros(n, dtype=np.int64)  # the message that gave joint j its values at this stamp
        self._stamp: int | None = None
        self._first = 0
        self.held = self.dropped = self.repeated = 0

    def push(self, message: dict[str, Any]) -> Sample | None:
        """Take a message (:func:`as_dict`'s form); return the sample it closes, if any."""
        mine = [(k, self._column[name]) for k, name in enumerate(message["name"]) if name in self._column]
        if not mine:
            return None
        closed = None
        if message["stamp"] != self._stamp:
            closed = self.close()
            self._stamp, self._first = message["stamp"], message["number"]
            self._updated[:] = False
        fresh = [(k, j) for k, j in mine if not self._updated[j]]
        if len(fresh) < len(mine):
            for k, j in mine:
                if self._updated[j] and any(_differs(self._state[f][j], message[f], k) for f in FIELDS):
                    raise LogFormatError(
                        f"{self._source}: messages {int(self._given_by[j])} and {message['number']} of {self._topic} "
                        f"have the same stamp ({message['stamp']} ns) and different values for joint "
                        f"{self._wanted[j]!r}; which is the sample would be a guess (two publishers on one topic?)"
                    )
            self.repeated += not fresh
        for k, j in fresh:
            for field in FIELDS:
                values = message[field]
                self._state[field][j] = values[k] if values.size else np.nan
            self._known[j] = self._updated[j] = True
            self._given_by[j] = message["number"]
        return closed

    @property
    def complete(self) -> bool:
        """Whether every wanted joint has its values at the current stamp (the sample needs no later message)."""
        return self._stamp is not None and bool(self._updated.all())

    def close(self) -> Sample | None:
        """The sample of the current stamp (at the end of the bag, or when a new stamp starts)."""
        if self._stamp is None:
            return None
        if not self._known.all():
            self.dropped += 1
            return None
        self.held += int(not self._updated.all())
        position, velocity, effort = (self._state[field].copy() for field in FIELDS)
        return (self._stamp, position, velocity, effort, self._first)


#: What rosbags raises from its parsers on a foreign or damaged file (UnicodeDecodeError, struct.error, ...),
#: besides its own ``AnyReaderError``.
FOREIGN_FILE_ERRORS: tuple[type[Exception], ...] = (
    OSError,
    KeyError,
    ValueError,
    TypeError,
    IndexError,
    EOFError,
    struct.error,
    sqlite3.Error,
)


def unreadable_bag(source: str, error: Exception) -> LogFormatError:
    """The one-line error for a bag that rosbags cannot parse (corrupt, truncated or not a ROS bag)."""
    detail = " ".join(str(error).split()) or type(error).__name__
    return LogFormatError(f"cannot read bag {source} (corrupt, truncated or not a ROS bag): {detail}")


def _differs(held: float, values: np.ndarray, k: int) -> bool:
    """Whether entry k of a message's field differs from the value already taken at its stamp (NaN: absent)."""
    value = values[k] if values.size else np.nan
    return not (held == value or (np.isnan(held) and np.isnan(value)))


class BagChunks(LogChunks):
    """A ROS 1 or ROS 2 bag's JointState topic read by chunks; arguments as :func:`nldob.io.bag.read_bag`'s."""

    def __init__(
        self,
        path: str | Path,
        joints: Sequence[str] | None = None,
        robot_name: str = "the robot",
        extra_joints: ExtraJoints = "ignore",
        topic: str = DEFAULT_TOPIC,
        rows: int = CHUNK_ROWS,
        in_memory: bool = False,
        clock: Clock = "auto",
    ) -> None:
        """Read the bag twice (names, then samples) to know its joints, start and notes.

        With ``in_memory`` the decoded messages are kept for the later passes (for a log read whole,
        :func:`read_bag`), so the bag is deserialized once.
        """
        super().__init__(path, rows, clock)
        self.topic = topic
        self._in_memory: list[dict[str, Any]] | None = [] if in_memory else None
        self._kept_samples: list[Sample] | None = None
        if not self.path.exists():
            raise LogFileNotFoundError(f"bag not found: {self.path}")
        seen: list[str] = []
        self._received = False
        for message in self._messages(received=False):
            seen += [name for name in message["name"] if name not in seen]
            self._received = self._received or message["stamp"] <= 0
            if self._in_memory is not None:
                self._in_memory.append(message)
        indices, notes = select_joints(seen, joints, self.source, robot_name, extra_joints, what="JointState entry")
        self._wanted = [seen[i] for i in indices]
        self.samples, self._start, merger = self._survey(robot_name)
        self.start_ns = self._start
        self._fixed_scale = TimeScale(1e-9, self._start)  # nanosecond stamps from the first
        stamp_kind = "bag receive times (some header stamps are zero)" if self._received else "header stamps"
        notes.append(f"t from the {stamp_kind} of {topic}, 0 at {self._start * 1e-9:.9f} s")
        if merger.dropped:
            notes.append(f"dropped {merger.dropped} sample(s) before every joint of {robot_name} had been seen")
        if merger.repeated:
            notes.append(f"ignored {merger.repeated} repeated message(s): the same stamp and values as an earlier one")
        if merger.held:
            notes.append(
                f"{merger.held} sample(s) hold joints from earlier messages (messages with a subset of the joints)"
            )
        self._opened_notes = tuple(notes)
        self.joint_names = tuple(self._wanted)

    def _survey(self, robot_name: str) -> tuple[int, int, JointStateMerger]:
        """Samples, first stamp, merge counts; raise for joints never given an effort, note those without velocity."""
        merger = JointStateMerger(self._wanted, self.source, self.topic)
        n = len(self._wanted)
        samples, start = 0, 0
        effort, velocity = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        kept: list[Sample] | None = None if self._in_memory is None else []
        for sample in self._samples(merger):
            start = sample[0] if samples == 0 else start
            samples += 1
            if kept is not None:
                kept.append(sample)
            velocity |= ~np.isnan(sample[2])
            effort |= ~np.isnan(sample[3])
        if not samples:
            raise LogFormatError(
                f"{self.source}: no message of {self.topic} carries a joint of {robot_name} ({', '.join(self._wanted)})"
            )
        no_effort = [self._wanted[j] for j in range(n) if not effort[j]]
        if no_effort:
            raise LogFormatError(
                f"{self.source}: no message of {self.topic} carries an effort for joint {no_effort[0]!r}"
                f"{f' (nor for {len(no_effort) - 1} more)' if len(no_effort) > 1 else ''}; "
                "the observers need the applied torque (a position-controlled driver may not publish it)"
            )
        self.differentiated = tuple(j for j in range(n) if not velocity[j])
        self._kept_samples, self._in_memory = kept, None  # the merged samples replace the messages
        return samples, start, merger

    def _samples(self, merger: JointStateMerger) -> Iterator[Sample]:
        for message in self._messages(self._received):
            sample = merger.push(message)
            if sample is not None:
                yield sample
        last = merger.close()
        if last is not None:
            yield last

    def _messages(self, received: bool) -> Iterator[dict[str, Any]]:
        """The topic's messages as :func:`as_dict`'s dicts, one at a time; receive times as stamps if asked."""
        if self._in_memory:  # kept by the first pass
            for kept in self._in_memory:
                yield {**kept, "stamp": kept["received"]} if received else kept
            return
        # Imported here, not with nldob: a slow import that CSV and NPZ users need not pay (docs/architecture.md).
        try:
            from rosbags.highlevel import AnyReader, AnyReaderError
            from rosbags.typesys import Stores, get_typestore
        except ImportError as error:  # a core dependency, but say what to do if it was left out
            raise LogFormatError(
                f"reading ROS bags needs the rosbags package (pip install rosbags): {error}"
            ) from error
        try:
            with AnyReader([self.path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
                connections = [c for c in reader.connections if c.topic == self.topic]
                if not connections:
                    topics = sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections})
                    raise LogFormatError(
                        f"{self.source} has no topic {self.topic}; it has {', '.join(topics) or 'no topics'} (--topic)"
                    )
                types = {c.msgtype for c in connections}
                if types != {JOINT_STATE}:
                    raise LogFormatError(
                        f"{self.source}: topic {self.topic} carries {', '.join(sorted(types))}, not {JOINT_STATE}"
                    )
                count = 0
                for count, (connection, timestamp, raw) in enumerate(reader.messages(connections=connections), 1):
                    decoded = reader.deserialize(raw, connection.msgtype)
                    message = as_dict(self.source, self.topic, count - 1, decoded, int(timestamp))
                    if received:
                        message["stamp"] = message["received"]
                    yield message
                if count == 0:
                    raise LogFormatError(f"{self.source}: topic {self.topic} has no messages")
        except LogFormatError:
            raise
        except FileNotFoundError as error:
            raise LogFileNotFoundError(f"bag not found: {self.path}") from error
        except (AnyReaderError, *FOREIGN_FILE_ERRORS) as error:  # type: ignore[misc]  # rosbags is untyped
            raise unreadable_bag(self.source, error) from error

    def _column_label(self, field: str, j: int) -> str:
        return f"{field} of joint {self._wanted[j]!r}"

    def _raw(self, start: int, stop: int | None) -> Iterator[RawChunk]:
        merger = JointStateMerger(self._wanted, self.source, self.topic)
        samples = self._samples(merger) if self._kept_samples is None else iter(self._kept_samples)
        batch: list[Sample] = []
        offset = start
        for row, sample in enumerate(samples):
            if row < start:
                continue
            if stop is not None and row >= stop:
                break
            batch.append(sample)
            if len(batch) == self.rows:
                yield self._chunk(batch, offset)
                offset, batch = offset + len(batch), []
        if batch:
            yield self._chunk(batch, offset)

    def _chunk(self, batch: list[Sample], offset: int) -> RawChunk:
        stamps = np.array([sample[0] for sample in batch], dtype=np.int64)
        position, velocity, effort = (np.array([sample[k] for sample in batch]) for k in (1, 2, 3))
        first = [sample[4] for sample in batch]

        def row_label(k: int) -> str:
            return f"message {first[k]} of {self.topic} (t = {(stamps[k] - self._start) * 1e-9:.6f} s)"

        return RawChunk(offset, stamps, position, velocity, effort, row_label)
