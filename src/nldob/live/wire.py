r"""ROS 2's wire format on Zenoh (rmw_zenoh): key expressions, attachments, liveliness tokens, type hashes, CDR.

Pure Python (``struct`` and numpy; no Zenoh import), so that the format is testable without a session.

**Payloads** are CDR (XCDR1, little endian): a 4-byte encapsulation header ``00 01 00 00``, then each
field aligned to its own size counted from the end of the header; a string is a ``uint32`` length
that counts its terminating NUL, the UTF-8 bytes and the NUL; a sequence is a ``uint32`` count and
its elements (the first one aligned to its size when there is one). Written here for the three
message types nldob publishes and decoded for ``sensor_msgs/msg/JointState``, by ``struct`` packing
into layouts computed once per joint set (:class:`EffortEncoder`): no generic message machinery
per sample.

**Type hashes** are REP-2011's RIHS01: the SHA-256 of the type description (the type and the types
it refers to, sorted by name; each field's name, ``type_id``, capacities and nested type name) as
JSON with ``", "`` and ``": "`` separators, written ``RIHS01_<hex>``. The descriptions are in
:data:`TYPES`.

**Key expressions** of data: ``<domain id>/<topic without its leading slash>/<DDS type name>/<type hash>``,
the DDS type name being ``pkg::msg::dds_::Name_``.

**Attachment** of each sample (Zenoh's serialization format: little-endian fixed-size integers, a
byte sequence prefixed by its LEB128 length): the publisher's sequence number (``int64``, from 1),
the source timestamp (``int64`` nanoseconds) and the publisher's 16-byte GID: 33 bytes.

**Liveliness tokens** (what ``ros2 node list`` and ``ros2 topic list`` read):
``@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<kind>/<enclave>/<namespace>/<node>`` for a node
(kind ``NN``, entity id = node id) and, for a publisher (``MP``) or a subscription (``MS``), followed by
``/<topic>/<DDS type name>/<type hash>/<qos>``; names are *mangled*: every ``/`` becomes ``%``, an empty
name is ``%``. The QoS is ``<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:
<liveliness>,<lease s>,<ns>`` with every field equal to rmw_zenoh's default (reliable, volatile, keep
last, depth 42, infinite durations, automatic liveliness) left empty.

rmw_zenoh derives a GID from the entity's token by XXH3-128, which the standard library lacks; :func:`gid`
takes BLAKE2b-128 of the token instead. ROS 2 tools print the GID (``ros2 topic info --verbose``) but no
subscriber matches on it, so only that printout differs from what rmw_zenoh would show.
"""

from __future__ import annotations

import hashlib
import json
import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from nldob.exceptions import InvalidParameterError, LogFormatError
from nldob.typing import Vector

#: The CDR encapsulation header: XCDR1, little endian.
CDR_HEADER = b"\x00\x01\x00\x00"
#: Zenoh's admin space of ROS 2's liveliness tokens.
ADMIN_SPACE = "@ros2_lv"
#: Bytes of an entity's GID in the attachment.
GID_SIZE = 16
#: rmw_zenoh's default history depth (a QoS depth equal to it is left empty in a token).
DEFAULT_DEPTH = 42

JOINT_STATE = "sensor_msgs/msg/JointState"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
STRING = "std_msgs/msg/String"

# type_description_interfaces/msg/FieldType ids (REP-2011)
_NESTED, _INT32, _UINT32, _DOUBLE, _STRING = 1, 6, 7, 11, 17
_UNBOUNDED_SEQUENCE = 144

#: The type descriptions: each type's fields as (name, type_id, nested type name).
TYPES: dict[str, tuple[tuple[str, int, str], ...]] = {
    "builtin_interfaces/msg/Time": (("sec", _INT32, ""), ("nanosec", _UINT32, "")),
    "std_msgs/msg/Header": (("stamp", _NESTED, "builtin_interfaces/msg/Time"), ("frame_id", _STRING, "")),
    "geometry_msgs/msg/Vector3": (("x", _DOUBLE, ""), ("y", _DOUBLE, ""), ("z", _DOUBLE, "")),
    "geometry_msgs/msg/Wrench": (
        ("force", _NESTED, "geometry_msgs/msg/Vector3"),
        ("torque", _NESTED, "geometry_msgs/msg/Vector3"),
    ),
    WRENCH_STAMPED: (("header", _NESTED, "std_msgs/msg/Header"), ("wrench", _NESTED, "geometry_msgs/msg/Wrench")),
    JOINT_STATE: (
        ("header", _NESTED, "std_msgs/msg/Header"),
        ("name", _STRING + _UNBOUNDED_SEQUENCE, ""),
        ("position", _DOUBLE + _UNBOUNDED_SEQUENCE, ""),
        ("velocity", _DOUBLE + _UNBOUNDED_SEQUENCE, ""),
        ("effort", _DOUBLE + _UNBOUNDED_SEQUENCE, ""),
    ),
    STRING: (("data", _STRING, ""),),
}


def _known(type_name: str) -> tuple[tuple[str, int, str], ...]:
    try:
        return TYPES[type_name]
    except KeyError:
        raise InvalidParameterError(f"unknown message type {type_name!r}; nldob writes {', '.join(TYPES)}") from None


def _description(type_name: str) -> dict[str, object]:
    fields = [
        {
            "name": name,
            "type": {"type_id": type_id, "capacity": 0, "string_capacity": 0, "nested_type_name": nested},
        }
        for name, type_id, nested in _known(type_name)
    ]
    return {"type_name": type_name, "fields": fields}


def _referenced(type_name: str, found: set[str]) -> set[str]:
    for _, _, nested in _known(type_name):
        if nested and nested not in found:
            found.add(nested)
            _referenced(nested, found)
    return found


def type_hash(type_name: str) -> str:
    """REP-2011's RIHS01 hash of a message type (``"sensor_msgs/msg/JointState"`` ...), ``RIHS01_<64 hex>``."""
    hashable = {
        "type_description": _description(type_name),
        "referenced_type_descriptions": [_description(name) for name in sorted(_referenced(type_name, set()))],
    }
    text = json.dumps(hashable, separators=(", ", ": "), ensure_ascii=True, allow_nan=False)
    return "RIHS01_" + hashlib.sha256(text.encode("utf-8")).hexdigest()


def dds_type_name(type_name: str) -> str:
    """The type's name as rmw_zenoh writes it in keys: ``sensor_msgs::msg::dds_::JointState_``."""
    package, kind, name = type_name.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def _topic(topic: str) -> str:
    name = topic.strip("/")
    if not name or "//" in name or any(char in name for char in "*$?#% "):
        raise InvalidParameterError(f"topic {topic!r} is not a ROS 2 topic name (e.g. /joint_states)")
    return name


def topic_key(domain_id: int, topic: str, type_name: str) -> str:
    """The data key expression: ``<domain>/<topic>/<DDS type name>/<type hash>``."""
    return f"{_domain(domain_id)}/{_topic(topic)}/{dds_type_name(type_name)}/{type_hash(type_name)}"


def _domain(domain_id: int) -> int:
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= 232:
        raise InvalidParameterError(f"domain id {domain_id!r} is not a ROS 2 domain id (an integer 0 .. 232)")
    return domain_id


def mangle(name: str) -> str:
    """A name as a token key chunk: every ``/`` replaced by ``%`` (``%`` alone for an empty or root name)."""
    return name.replace("/", "%") if name.strip("/") else "%"


def qos_key(depth: int = 10, reliable: bool = True, transient_local: bool = False) -> str:
    """The QoS chunk of a token for keep-last ``depth`` (rmw_zenoh's defaults left empty)."""
    reliability = "" if reliable else "2"
    durability = "1" if transient_local else ""
    shown = "" if depth == DEFAULT_DEPTH else str(depth)
    return f"{reliability}:{durability}:,{shown}:,:,:,,"


def node_token(domain_id: int, zid: str, node_id: int, node: str, namespace: str = "/", enclave: str = "/") -> str:
    """The liveliness token of a node (kind ``NN``)."""
    return (
        f"{ADMIN_SPACE}/{_domain(domain_id)}/{zid}/{node_id}/{node_id}/NN/{mangle(enclave)}/{mangle(namespace)}/{node}"
    )


def entity_token(
    domain_id: int,
    zid: str,
    node_id: int,
    entity_id: int,
    kind: str,
    node: str,
    topic: str,
    type_name: str,
    qos: str,
    namespace: str = "/",
    enclave: str = "/",
) -> str:
    """The liveliness token of a publisher (``kind="MP"``) or subscription (``"MS"``) of ``node``."""
    if kind not in ("MP", "MS"):
        raise InvalidParameterError(f"entity kind {kind!r} is not MP (publisher) or MS (subscription)")
    return (
        f"{ADMIN_SPACE}/{_domain(domain_id)}/{zid}/{node_id}/{entity_id}/{kind}/{mangle(enclave)}/{mangle(namespace)}/"
        f"{node}/{mangle('/' + _topic(topic))}/{dds_type_name(type_name)}/{type_hash(type_name)}/{qos}"
    )


def gid(token: str) -> bytes:
    """A 16-byte GID for the entity of ``token`` (BLAKE2b-128 of the token; see the module docstring)."""
    return hashlib.blake2b(token.encode("utf-8"), digest_size=GID_SIZE).digest()


_ATTACHMENT = struct.Struct(f"<qqB{GID_SIZE}s")


def attachment(sequence_number: int, timestamp_ns: int, source_gid: bytes) -> bytes:
    """The attachment rmw_zenoh reads with each sample (33 bytes)."""
    if len(source_gid) != GID_SIZE:
        raise InvalidParameterError(f"a GID has {GID_SIZE} bytes, not {len(source_gid)}")
    return _ATTACHMENT.pack(sequence_number, timestamp_ns, GID_SIZE, source_gid)


def parse_attachment(data: bytes) -> tuple[int, int, bytes]:
    """(sequence number, source timestamp [ns], GID) of an rmw_zenoh attachment."""
    if len(data) != _ATTACHMENT.size or data[16] != GID_SIZE:
        raise LogFormatError(f"not an rmw_zenoh attachment: {len(data)} bytes, expected {_ATTACHMENT.size}")
    sequence, stamp, _, source = _ATTACHMENT.unpack(data)
    return int(sequence), int(stamp), bytes(source)


# -------------------------------------------------------------------------------------------------------------- CDR


def _string(text: str, at: int) -> bytes:
    """A CDR string starting at offset ``at`` (after the header), with the padding before it."""
    data = text.encode("utf-8")
    return b"\x00" * (-at % 4) + struct.pack("<I", len(data) + 1) + data + b"\x00"


def _stamp_parts(stamp_ns: int) -> tuple[int, int]:
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    if not -(2**31) <= sec < 2**31:
        raise InvalidParameterError(f"stamp {stamp_ns} ns does not fit builtin_interfaces/Time (int32 seconds)")
    return sec, nanosec


def _header(frame_id: str) -> bytes:
    """The Header after its stamp: the frame id (offset 8)."""
    return _string(frame_id, 8)


_STAMP = struct.Struct("<iI")


class EffortEncoder:
    """``sensor_msgs/msg/JointState`` payloads for fixed joint names and frame: the layout computed once.

    For each combination of the fields given (fields not given are empty sequences) the whole payload is
    laid out once, a template with the names, counts and padding in place; each :meth:`encode` writes the
    stamp and the values into that template where they go (``struct.pack_into`` and numpy views of it,
    nothing allocated) and returns one copy of it, the payload.

    Args:
        names: The joints, in the order of the values.
        frame_id: The header's frame id.
    """

    def __init__(self, names: Sequence[str], frame_id: str = "") -> None:
        """Lay out the header and names; the value blocks' offsets follow."""
        self.names = tuple(names)
        self._n = len(self.names)
        head = _header(frame_id)
        at = 8 + len(head)
        block = [b"\x00" * (-at % 4), struct.pack("<I", self._n)]
        at += len(block[0]) + 4
        for name in self.names:
            piece = _string(name, at)
            block.append(piece)
            at += len(piece)
        self._prefix = head + b"".join(block)
        self._end = 8 + len(self._prefix)  # offset after the names
        #: Per fields given (position, velocity, effort): the template and a float64 view per given field.
        self._layouts: dict[tuple[bool, bool, bool], tuple[bytearray, list[np.ndarray | None]]] = {}

    def _layout(self, given: tuple[bool, bool, bool]) -> tuple[bytearray, list[np.ndarray | None]]:
        """The template of a payload with the fields ``given`` and a view of each given field's doubles."""
        parts, at = [CDR_HEADER, b"\x00" * 8, self._prefix], self._end
        offsets: list[int | None] = []
        for present in given:
            pad = -at % 4
            if not present or self._n == 0:
                parts.append(b"\x00" * pad + b"\x00\x00\x00\x00")
                at += pad + 4
                offsets.append(None)
                continue
            at += pad + 4
            inner = -at % 8
            parts.append(b"\x00" * pad + struct.pack("<I", self._n) + b"\x00" * (inner + 8 * self._n))
            offsets.append(4 + at + inner)  # in the payload, after its 4-byte encapsulation header
            at += inner + 8 * self._n
        template = bytearray(b"".join(parts))
        views: list[np.ndarray | None] = [
            None if start is None else np.frombuffer(template, dtype="<f8", count=self._n, offset=start)
            for start in offsets
        ]
        return template, views

    def encode(
        self,
        stamp_ns: int,
        position: Vector | None = None,
        velocity: Vector | None = None,
        effort: Vector | None = None,
    ) -> bytes:
        """The payload of one message."""
        fields = (position, velocity, effort)
        given = (position is not None, velocity is not None, effort is not None)
        layout = self._layouts.get(given)
        if layout is None:
            layout = self._layouts[given] = self._layout(given)
        template, views = layout
        for values, view in zip(fields, views, strict=True):
            if view is not None and values is not None:
                if len(values) != self._n:
                    raise InvalidParameterError(f"{len(values)} values for {self._n} joints {', '.join(self.names)}")
                view[:] = values
        _STAMP.pack_into(template, 4, *_stamp_parts(stamp_ns))
        return bytes(template)


@dataclass(frozen=True)
class JointState:
    """A decoded ``sensor_msgs/msg/JointState`` (the attributes the log readers read of a message).

    Attributes:
        stamp_ns: The header stamp in integer nanoseconds.
        frame_id: The header's frame id.
        name: The joints.
        position: Joint positions, empty or one per name (read-only views of the payload).
        velocity: Joint velocities, likewise.
        effort: Joint efforts, likewise.
    """

    stamp_ns: int
    frame_id: str
    name: tuple[str, ...]
    position: Vector
    velocity: Vector
    effort: Vector


class _Reader:
    """Reads CDR fields from a payload after its header, each aligned to its size."""

    def __init__(self, data: bytes, what: str) -> None:
        if len(data) < 4 or data[:2] != CDR_HEADER[:2]:
            raise LogFormatError(f"{what}: not a little-endian CDR payload (header {data[:4].hex() or 'missing'})")
        self.data, self.at, self.what = memoryview(data)[4:], 0, what

    def _need(self, size: int, align: int) -> int:
        start = self.at + (-self.at % align)
        if start + size > len(self.data):
            raise LogFormatError(f"{self.what}: payload ends at byte {len(self.data) + 4}, truncated")
        self.at = start + size
        return start

    def uint32(self) -> int:
        return int(struct.unpack_from("<I", self.data, self._need(4, 4))[0])

    def int32(self) -> int:
        return int(struct.unpack_from("<i", self.data, self._need(4, 4))[0])

    def string(self) -> str:
        size = self.uint32()
        start = self._need(size, 1)
        if size == 0 or self.data[start + size - 1] != 0:
            raise LogFormatError(f"{self.what}: a string without its terminating NUL at byte {start + 4}")
        try:
            return bytes(self.data[start : start + size - 1]).decode("utf-8")
        except UnicodeDecodeError as error:
            raise LogFormatError(f"{self.what}: a string is not UTF-8 ({error.reason})") from None

    def doubles(self) -> Vector:
        count = self.uint32()
        if count == 0:
            return np.empty(0)
        start = self._need(8 * count, 8)
        return np.frombuffer(self.data, dtype="<f8", count=count, offset=start)


#: The names of the last payload decoded, by their bytes: a stream repeats them in every message.
_last_names: list[tuple[int, bytes, tuple[str, ...]]] = [(0, b"", ())]
_COUNT = struct.Struct("<I")
#: The layout of the last payload decoded in full: its length, frame id, names, the bytes from the frame id
#: to the names' end, and per sequence the offset of its count, the count and the offset of its doubles.
_last_layout: list[tuple[int, str, tuple[str, ...], bytes, tuple[tuple[int, int, int], ...]] | None] = [None]


def decode_joint_state(data: bytes, what: str = "JointState") -> JointState:
    """Decode a ``sensor_msgs/msg/JointState`` CDR payload; ``what`` names it in errors.

    The names are parsed once for a run of messages with the same name bytes (a stream's usual case), and
    a payload laid out as the last one decoded in full (its length, frame id, names and counts: a stream's
    every message) is read at that layout's offsets without walking it.
    """
    layout = _last_layout[0]
    if layout is not None and len(data) == layout[0] and data[:2] == CDR_HEADER[:2]:
        _, frame_id, names, head, sequences = layout
        if data[12 : 12 + len(head)] == head and all(
            _COUNT.unpack_from(data, at)[0] == count for at, count, _ in sequences
        ):
            sec, nanosec = _STAMP.unpack_from(data, 4)
            position, velocity, effort = (
                np.frombuffer(data, dtype="<f8", count=count, offset=start) if count else np.empty(0)
                for _, count, start in sequences
            )
            return JointState(sec * 1_000_000_000 + nanosec, frame_id, names, position, velocity, effort)
    reader = _Reader(data, what)
    sec = reader.int32()
    nanosec = reader.uint32()
    frame_id = reader.string()
    start = reader.at
    alignment, known, cached = _last_names[0]
    if known and alignment == start % 4 and bytes(reader.data[start : start + len(known)]) == known:
        names, reader.at = cached, start + len(known)
    else:
        count = reader.uint32()
        if count > len(data):
            raise LogFormatError(f"{what}: {count} names in a payload of {len(data)} bytes, truncated")
        names = tuple(reader.string() for _ in range(count))
        _last_names[0] = (start % 4, bytes(reader.data[start : reader.at]), names)
    names_end = reader.at
    blocks = []
    for _ in range(3):
        count_at = reader.at + (-reader.at % 4)
        values = reader.doubles()
        blocks.append((count_at + 4, len(values), reader.at - 8 * len(values) + 4, values))
    if isinstance(data, bytes):
        _last_layout[0] = (
            len(data),
            frame_id,
            names,
            bytes(data[12 : names_end + 4]),
            tuple((at, count, start) for at, count, start, _ in blocks),
        )
    position, velocity, effort = (values for *_, values in blocks)
    return JointState(sec * 1_000_000_000 + nanosec, frame_id, names, position, velocity, effort)


_WRENCH = struct.Struct("<6d")


def encode_wrench_stamped(stamp_ns: int, frame_id: str, wrench: Vector) -> bytes:
    """A ``geometry_msgs/msg/WrenchStamped`` payload: force then torque (6 values)."""
    head = _STAMP.pack(*_stamp_parts(stamp_ns)) + _header(frame_id)
    return CDR_HEADER + head + b"\x00" * (-len(head) % 8) + _WRENCH.pack(*wrench)


def encode_string(text: str) -> bytes:
    """A ``std_msgs/msg/String`` payload."""
    return CDR_HEADER + _string(text, 0)


def decode_string(data: bytes, what: str = "String") -> str:
    """Decode a ``std_msgs/msg/String`` payload."""
    return _Reader(data, what).string()
