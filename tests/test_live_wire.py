"""nldob.live.wire against independent implementations: rosbags' RIHS01 hashes and CDR, Zenoh's serializer."""

from __future__ import annotations

from typing import cast

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.stores.ros2_humble import geometry_msgs__msg__WrenchStamped as WrenchStamped
from rosbags.typesys.stores.ros2_humble import sensor_msgs__msg__JointState as JointState
from rosbags.typesys.stores.ros2_humble import std_msgs__msg__String as String

from nldob.exceptions import InvalidParameterError, LogFormatError
from nldob.live import wire

STORE = get_typestore(Stores.ROS2_HUMBLE)
JointStateMsg = STORE.types[wire.JOINT_STATE]
Header = STORE.types["std_msgs/msg/Header"]
Time = STORE.types["builtin_interfaces/msg/Time"]

names = st.lists(st.text(min_size=0, max_size=12), min_size=0, max_size=8, unique=True)
frames = st.text(max_size=10)
stamps = st.integers(min_value=0, max_value=(2**31 - 1) * 1_000_000_000)
floats = st.floats(allow_nan=False, width=64)


def _header(stamp_ns: int, frame: str):
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame)


@pytest.mark.parametrize("type_name", sorted(wire.TYPES))
def test_type_hash_is_rosbags_rihs01(type_name):
    """The RIHS01 hash computed from nldob's type descriptions is rosbags' (an independent REP-2011 implementation)."""
    assert wire.type_hash(type_name) == STORE.hash_rihs01(type_name)


def test_string_hash_is_the_published_one():
    """std_msgs/msg/String's hash is the one ROS 2 Jazzy publishes (rmw_zenoh's docs and ros2 topic info)."""
    assert wire.type_hash(wire.STRING) == "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"


@settings(max_examples=60, deadline=None)
@given(names, frames, stamps, st.data())
def test_joint_state_cdr_is_rosbags_both_ways(joints, frame, stamp, data):
    """Every JointState payload equals rosbags' serialization of the same message, and decodes back to it."""
    n = len(joints)
    present = data.draw(st.tuples(st.booleans(), st.booleans(), st.booleans()))
    values = [
        np.array(data.draw(st.lists(floats, min_size=n, max_size=n)), dtype=np.float64) if keep else None
        for keep in present
    ]
    mine = wire.EffortEncoder(joints, frame).encode(stamp, *values)
    empty = np.empty(0)
    message = JointStateMsg(
        header=_header(stamp, frame),
        name=list(joints),
        position=values[0] if values[0] is not None else empty,
        velocity=values[1] if values[1] is not None else empty,
        effort=values[2] if values[2] is not None else empty,
    )
    assert mine == bytes(STORE.serialize_cdr(message, wire.JOINT_STATE))
    decoded = wire.decode_joint_state(mine)
    theirs = cast(JointState, STORE.deserialize_cdr(mine, wire.JOINT_STATE))
    assert decoded.stamp_ns == stamp and decoded.frame_id == theirs.header.frame_id == frame
    assert decoded.name == tuple(theirs.name) == tuple(joints)
    for field in ("position", "velocity", "effort"):
        assert np.array_equal(getattr(decoded, field), getattr(theirs, field))


@settings(max_examples=40, deadline=None)
@given(frames, stamps, st.lists(floats, min_size=6, max_size=6))
def test_wrench_stamped_cdr_is_rosbags(frame, stamp, values):
    """WrenchStamped payloads equal rosbags' serialization, and rosbags reads the force and torque back."""
    mine = wire.encode_wrench_stamped(stamp, frame, np.array(values))
    vector = STORE.types["geometry_msgs/msg/Vector3"]
    wrench = STORE.types["geometry_msgs/msg/Wrench"](force=vector(*values[:3]), torque=vector(*values[3:]))
    message = STORE.types[wire.WRENCH_STAMPED](header=_header(stamp, frame), wrench=wrench)
    assert mine == bytes(STORE.serialize_cdr(message, wire.WRENCH_STAMPED))
    back = cast(WrenchStamped, STORE.deserialize_cdr(mine, wire.WRENCH_STAMPED))
    assert [back.wrench.force.x, back.wrench.torque.z] == [values[0], values[5]]


@settings(max_examples=40, deadline=None)
@given(st.text(max_size=200))
def test_string_cdr_is_rosbags_both_ways(text):
    """String payloads (any Unicode) equal rosbags' serialization and decode back to the text."""
    mine = wire.encode_string(text)
    assert mine == bytes(STORE.serialize_cdr(STORE.types[wire.STRING](data=text), wire.STRING))
    assert wire.decode_string(mine) == text == cast(String, STORE.deserialize_cdr(mine, wire.STRING)).data


def test_truncated_or_foreign_payloads_are_refused_in_one_line():
    """A cut JointState payload or one without the CDR header is a LogFormatError naming the problem."""
    good = wire.EffortEncoder(["a", "b"]).encode(5, np.ones(2), np.ones(2), np.ones(2))
    for cut in (3, 10, 30, len(good) - 1):
        with pytest.raises(LogFormatError, match=r"truncated|CDR|NUL"):
            wire.decode_joint_state(good[:cut], "sample 7")
    with pytest.raises(LogFormatError, match="not a little-endian CDR"):
        wire.decode_joint_state(b"\x00\x00\x00\x00" + good[4:])


def test_encoder_refuses_a_wrong_number_of_values():
    """Values for another number of joints are refused, not packed into a wrong message."""
    with pytest.raises(InvalidParameterError, match="3 values for 2 joints"):
        wire.EffortEncoder(["a", "b"]).encode(0, effort=np.ones(3))


def test_keys_and_tokens_follow_rmw_zenoh():
    """Data keys and liveliness tokens have rmw_zenoh's layout (docs/design.md; the talker's tokens as ros2 shows)."""
    hash_ = wire.type_hash(wire.JOINT_STATE)
    assert wire.topic_key(3, "/joint_states", wire.JOINT_STATE) == (
        f"3/joint_states/sensor_msgs::msg::dds_::JointState_/{hash_}"
    )
    assert wire.topic_key(0, "/robot/joint_states", wire.JOINT_STATE).startswith("0/robot/joint_states/")
    assert wire.node_token(0, "abc", 0, "nldob") == "@ros2_lv/0/abc/0/0/NN/%/%/nldob"
    assert wire.node_token(0, "abc", 2, "nldob", namespace="/arm") == "@ros2_lv/0/abc/2/2/NN/%/%arm/nldob"
    token = wire.entity_token(0, "abc", 0, 5, "MP", "nldob", "/external_wrench", wire.WRENCH_STAMPED, wire.qos_key(10))
    assert token == (
        "@ros2_lv/0/abc/0/5/MP/%/%/nldob/%external_wrench/geometry_msgs::msg::dds_::WrenchStamped_/"
        f"{wire.type_hash(wire.WRENCH_STAMPED)}/::,10:,:,:,,"
    )
    assert wire.qos_key(wire.DEFAULT_DEPTH) == "::,:,:,:,," and wire.qos_key(5, reliable=False) == "2::,5:,:,:,,"
    with pytest.raises(InvalidParameterError, match="not MP"):
        wire.entity_token(0, "abc", 0, 1, "SS", "n", "/t", wire.STRING, "")
    with pytest.raises(InvalidParameterError, match="domain id"):
        wire.topic_key(-1, "/t", wire.STRING)
    with pytest.raises(InvalidParameterError, match="not a ROS 2 topic"):
        wire.topic_key(0, "/a*b", wire.STRING)


@settings(max_examples=40, deadline=None)
@given(st.integers(-(2**63), 2**63 - 1), st.integers(-(2**63), 2**63 - 1), st.binary(min_size=16, max_size=16))
def test_attachment_is_zenohs_serialization(sequence, stamp, gid):
    """The attachment is Zenoh's own serialization of (int64, int64, 16 bytes), and parses back."""
    ext = pytest.importorskip("zenoh.ext")
    mine = wire.attachment(sequence, stamp, gid)
    assert mine == bytes(ext.z_serialize((ext.Int64(sequence), ext.Int64(stamp), gid)))
    assert wire.parse_attachment(mine) == (sequence, stamp, gid)


def test_gid_is_sixteen_stable_bytes():
    """One token gives one 16-byte GID, two tokens two."""
    assert wire.gid("a") == wire.gid("a") and len(wire.gid("a")) == 16 and wire.gid("a") != wire.gid("b")
    with pytest.raises(LogFormatError, match="not an rmw_zenoh attachment"):
        wire.parse_attachment(b"\x00" * 20)


@settings(max_examples=40, deadline=None)
@given(
    joints=st.lists(st.text(min_size=1, max_size=4), min_size=1, max_size=4, unique=True),
    stamp=stamps,
    data=st.data(),
)
def test_payloads_of_the_last_layout_decode_as_rosbags_does(joints, stamp, data):
    """Decoding a run of payloads of one layout (the shortcut at the last layout's offsets) gives rosbags' values.

    Each payload follows one of the same length and layout but other values and stamp, and one with the names
    reversed (same length, other bytes), which must not be read at the shortcut with the old names.
    """
    n = len(joints)
    values = [np.array(data.draw(st.lists(floats, min_size=n, max_size=n))) for _ in range(3)]
    encoder = wire.EffortEncoder(joints)
    for names, stamp_ns, fields in (
        (joints, 0, [np.zeros(n)] * 3),
        (joints, stamp, values),
        (joints[::-1], stamp + 1, values[::-1]),
        (joints, stamp, [values[0], None, values[2]]),
    ):
        payload = (
            wire.EffortEncoder(names).encode(stamp_ns, *fields)
            if names != joints
            else encoder.encode(stamp_ns, *fields)
        )
        decoded = wire.decode_joint_state(payload)
        reference = cast(JointState, STORE.deserialize_cdr(payload, wire.JOINT_STATE))
        assert decoded.stamp_ns == stamp_ns and decoded.name == tuple(reference.name) == tuple(names)
        for mine, theirs in zip(
            (decoded.position, decoded.velocity, decoded.effort),
            (reference.position, reference.velocity, reference.effort),
            strict=True,
        ):
            assert np.array_equal(mine, theirs)
