"""Tests of nldob.io.ros_output: MCAP, ROS 2 bag directories and ROS 1 bags, read back with rosbags and read_log."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

import nldob
from nldob.exceptions import DimensionError, InvalidParameterError, NonFiniteError, OutputFileError
from nldob.io.ros_output import (
    EFFORT_TOPIC,
    SINGULAR_TOPIC,
    WRENCH_TOPIC,
    check_ros_target,
    ros_format,
    write_joint_states,
    write_ros_estimate,
)

START_NS = 1_765_600_000_123_456_789  # an epoch stamp: float64 seconds would lose its last digits
NAMES = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
#: target name and the format it selects
TARGETS = [("out.mcap", "mcap"), ("out.bag", "ros1"), ("out_bag", "ros2")]
#: values whose bits a careless conversion would change: negative zero, subnormal, extremes
SPECIAL = np.array([-0.0, 5e-324, -1.7976931348623157e308, 1e-300, 0.1, -2.5])


def _series(n: int = 300, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Irregular times (steps 0.5-1.5 ms) and random effort and wrench with special values in the first rows."""
    rng = np.random.default_rng(seed)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5e-3, 1.5e-3, n - 1))])
    effort = rng.normal(scale=10.0, size=(n, len(NAMES)))
    wrench = rng.normal(scale=30.0, size=(n, 6))
    effort[0], wrench[1] = SPECIAL, SPECIAL
    return t, effort, wrench


def _read(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """Every message per topic as (record time, deserialized message), with rosbags' own reader."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([path]) as reader:
        for connection, timestamp, raw in reader.messages():
            message = reader.deserialize(raw, connection.msgtype)
            out.setdefault(f"{connection.topic} {connection.msgtype}", []).append((timestamp, message))
    return out


def _stamp(message) -> int:
    return int(message.header.stamp.sec) * 1_000_000_000 + int(message.header.stamp.nanosec)


def _with(array: np.ndarray, index, value: float) -> np.ndarray:
    changed = np.array(array, dtype=np.float64)
    changed[index] = value
    return changed


def _identity(t: np.ndarray) -> np.ndarray:
    """One identity orientation per sample: the frame's axes are the world's."""
    return np.repeat(np.eye(3)[None], len(t), axis=0)


def _same_bits(actual, expected) -> None:
    np.testing.assert_array_equal(np.asarray(actual, dtype=np.float64).view(np.uint64), expected.view(np.uint64))


@pytest.mark.parametrize(("name", "kind"), TARGETS)
def test_estimate_round_trip(tmp_path, name, kind):
    """Effort comes back bit for bit, the wrench exactly under identity rotations, stamps start + round(1e9 t).

    Names and frame_id are kept. The wrench goes through R^T (the frame's axes, here R = I): its values are
    exact, but a -0.0 may come back as 0.0 (1 * -0.0 + 0 * y + 0 * z), so it is compared by value.
    """
    t, effort, wrench = _series()
    path = write_ros_estimate(
        tmp_path / name, t, NAMES, effort, frame="tool0", wrench=wrench, rotation=_identity(t), start_ns=START_NS
    )
    assert path == tmp_path / name and ros_format(path) == kind
    assert path.is_dir() == (kind == "ros2")
    topics = _read(path)
    assert set(topics) == {
        f"{EFFORT_TOPIC} sensor_msgs/msg/JointState",
        f"{WRENCH_TOPIC} geometry_msgs/msg/WrenchStamped",
    }
    expected_stamps = [START_NS + round(float(x) * 1e9) for x in t]
    joints = topics[f"{EFFORT_TOPIC} sensor_msgs/msg/JointState"]
    wrenches = topics[f"{WRENCH_TOPIC} geometry_msgs/msg/WrenchStamped"]
    for messages in (joints, wrenches):
        assert [_stamp(m) for _, m in messages] == expected_stamps
        assert [record for record, _ in messages] == expected_stamps  # the bag's record time too
    assert all(list(m.name) == list(NAMES) for _, m in joints)
    assert all(len(m.position) == 0 and len(m.velocity) == 0 for _, m in joints)
    _same_bits(np.array([m.effort for _, m in joints]), effort)
    assert {m.header.frame_id for _, m in wrenches} == {"tool0"}
    received = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for _, m in wrenches])
    received = np.hstack([received, [[m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z] for _, m in wrenches]])
    np.testing.assert_array_equal(received, wrench)
    if kind == "ros1":  # ROS 1 headers number their messages
        assert [m.header.seq for _, m in joints] == list(range(len(t)))
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left behind


@pytest.mark.parametrize(("name", "kind"), TARGETS)
def test_singular_flags_on_their_own_topic(tmp_path, name, kind):
    """The damped-sample flags are std_msgs/Bool on /external_wrench_singular, one per sample at the wrench's stamp."""
    t, effort, wrench = _series(40)
    flags = np.random.default_rng(4).random(40) < 0.3
    path = write_ros_estimate(
        tmp_path / name,
        t,
        NAMES,
        effort,
        frame="tool0",
        wrench=wrench,
        rotation=_identity(t),
        singular=flags,
        start_ns=START_NS,
    )
    topics = _read(path)
    booleans = topics[f"{SINGULAR_TOPIC} std_msgs/msg/Bool"]
    assert [bool(m.data) for _, m in booleans] == flags.tolist()
    wrench_records = [record for record, _ in topics[f"{WRENCH_TOPIC} geometry_msgs/msg/WrenchStamped"]]
    assert [record for record, _ in booleans] == wrench_records  # Bool has no header: the record time is the stamp


def test_mcap_is_one_self_contained_file(tmp_path):
    """The .mcap target is a single MCAP file (magic at both ends) with the ROS 2 profile, readable on its own."""
    t, effort, _ = _series(20)
    path = write_ros_estimate(tmp_path / "est.mcap", t, NAMES, effort)
    data = path.read_bytes()
    assert data[:8] == b"\x89MCAP0\r\n" and data[-8:] == b"\x89MCAP0\r\n"
    assert b"ros2" in data[8:40] and b"sensor_msgs/msg/JointState" in data
    assert list(tmp_path.iterdir()) == [path]


@pytest.mark.parametrize(("name", "kind"), TARGETS)
def test_joint_states_read_back_by_read_log(tmp_path, name, kind):
    """A /joint_states log written here reads back with nldob.read_log: the same arrays bit for bit, t to the ns."""
    ur5 = nldob.load_robot("ur5")
    t, effort, _ = _series(200, seed=1)
    rng = np.random.default_rng(2)
    position = rng.uniform(-1.0, 1.0, effort.shape)
    velocity = rng.normal(size=effort.shape)
    path = write_joint_states(tmp_path / name, t, NAMES, position, velocity, effort, start_ns=START_NS)
    log = nldob.read_log(path, ur5)
    stamps = START_NS + np.rint(t * 1e9).astype(np.int64)
    np.testing.assert_array_equal(log.t, (stamps - stamps[0]).astype(np.float64) * 1e-9)  # the reader's own rule
    np.testing.assert_allclose(log.t, t, rtol=0, atol=0.5e-9)
    for read, written in ((log.position, position), (log.velocity, velocity), (log.effort, effort)):
        _same_bits(read, written)
    assert log.joint_names == tuple(ur5.dof_names)
    assert any(f"0 at {START_NS * 1e-9:.9f} s" in note for note in log.notes)


def test_ros2_directory_with_mcap_storage(tmp_path):
    """storage="mcap" writes a ROS 2 bag directory holding metadata.yaml and an .mcap file."""
    t, effort, _ = _series(10)
    path = write_ros_estimate(tmp_path / "bag", t, NAMES, effort, storage="mcap")
    assert sorted(p.name for p in path.iterdir()) == ["bag.mcap", "metadata.yaml"]
    _same_bits(np.array([m.effort for _, m in next(iter(_read(path).values()))]), effort)


def test_existing_file_replaced_existing_directory_refused(tmp_path):
    """A file target is replaced (as the CSV writer does); an existing directory is never overwritten."""
    t, effort, _ = _series(10)
    (tmp_path / "old.bag").write_bytes(b"previous")
    write_ros_estimate(tmp_path / "old.bag", t, NAMES, effort)
    assert len(next(iter(_read(tmp_path / "old.bag").values()))) == len(t)
    (tmp_path / "bagdir").mkdir()
    with pytest.raises(InvalidParameterError, match="bagdir: it exists already and is not overwritten"):
        write_ros_estimate(tmp_path / "bagdir", t, NAMES, effort)
    with pytest.raises(InvalidParameterError, match=r"must end in \.mcap .* got '\.csv'"):
        check_ros_target(tmp_path / "x.csv")


@pytest.mark.parametrize(("name", "kind"), TARGETS)
def test_error_while_writing_leaves_nothing(tmp_path, monkeypatch, name, kind):
    """A failure in the middle of writing leaves the previous target untouched and no temporary file or directory."""
    from rosbags.typesys.store import Typestore

    t, effort, _ = _series(50)
    target = tmp_path / name
    if kind != "ros2":
        target.write_bytes(b"previous")
    calls = {"n": 0}
    original = Typestore.serialize_ros1 if kind == "ros1" else Typestore.serialize_cdr

    def failing(self, message, typename, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 20:
            raise RuntimeError("disk full")
        return original(self, message, typename, *args, **kwargs)

    monkeypatch.setattr(Typestore, "serialize_ros1" if kind == "ros1" else "serialize_cdr", failing)
    with pytest.raises(RuntimeError, match="disk full"):
        write_ros_estimate(target, t, NAMES, effort)
    assert calls["n"] == 20
    assert [p.name for p in tmp_path.iterdir()] == ([] if kind == "ros2" else [name])
    if kind != "ros2":
        assert target.read_bytes() == b"previous"


def test_bad_inputs(tmp_path):
    """Shapes, non-finite values, times, names and the frame/wrench pair are checked before anything is written."""
    t, effort, wrench = _series(10)
    out = tmp_path / "x.mcap"
    cases: list[tuple[type[Exception], str, dict[str, Any]]] = [
        (DimensionError, r"external_effort has shape \(10, 5\), expected", dict(external_effort=effort[:, :5])),
        (DimensionError, "external_effort has 9 rows, expected 10", dict(external_effort=effort[:9])),
        (DimensionError, r"t has shape \(0,\)", dict(t=np.array([]), external_effort=effort[:0])),
        (NonFiniteError, r"t\[3\] is nan", dict(t=_with(t, 3, np.nan))),
        (NonFiniteError, r"wrench\[2, 4\] is inf", dict(wrench=_with(wrench, (2, 4), np.inf))),
        (InvalidParameterError, r"at least 1 ns per sample: t\[5\]", dict(t=_with(t, 5, t[4]))),
        (InvalidParameterError, "not exact to the nanosecond", dict(t=1.7e9 + t)),
        (InvalidParameterError, "outside ROS time", dict(t=t - 1.0)),
        (InvalidParameterError, "start_ns must be an integer >= 0", dict(start_ns=-1)),
        (InvalidParameterError, "start_ns must be an integer >= 0", dict(start_ns=1.5e18)),
        (InvalidParameterError, "joint_names repeat elbow_joint", dict(joint_names=(*NAMES[:5], "elbow_joint"))),
        (InvalidParameterError, "frame, wrench and rotation go together", dict(frame=None)),
        (InvalidParameterError, "frame, wrench and rotation go together", dict(rotation=None)),
        (DimensionError, r"rotation has shape \(9, 3, 3\), expected \(10, 3, 3\)", dict(rotation=_identity(t)[:9])),
        (InvalidParameterError, "frame must be a non-empty frame name", dict(frame="")),
        (InvalidParameterError, r"storage 'rosbag' is not one of", dict(storage="rosbag")),
        (DimensionError, r"singular has shape \(9,\), expected \(10,\)", dict(singular=np.zeros(9, dtype=bool))),
        (InvalidParameterError, "singular must hold booleans", dict(singular=np.full(10, 0.5))),
        (
            InvalidParameterError,
            "give them with the frame",
            dict(singular=np.zeros(10, bool), frame=None, wrench=None, rotation=None),
        ),
    ]
    for error, message, change in cases:
        arguments: dict[str, Any] = dict(
            t=t, joint_names=NAMES, external_effort=effort, frame="tool0", wrench=wrench, rotation=_identity(t)
        )
        with pytest.raises(error, match=message):
            write_ros_estimate(out, **{**arguments, **change})
    with pytest.raises(InvalidParameterError, match="frame, wrench and rotation go together"):
        write_ros_estimate(out, t, NAMES, effort, wrench=wrench, rotation=_identity(t))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["in.bag", "in.mcap"])
def test_an_input_bag_is_never_replaced(tmp_path, name):
    """A ROS file target that is one of the inputs (itself, or a symlink to it) is refused; the input is unchanged."""
    t, effort, _ = _series(10)
    source = write_joint_states(tmp_path / name, t, NAMES, effort, effort, effort)
    before = source.read_bytes()
    (tmp_path / f"link{source.suffix}").symlink_to(source)
    for target in (source, tmp_path / f"link{source.suffix}"):
        with pytest.raises(OutputFileError, match="it is the input"):
            write_ros_estimate(target, t, NAMES, effort, inputs=[source])
        with pytest.raises(OutputFileError, match="it is the input"):
            write_joint_states(target, t, NAMES, effort, effort, effort, inputs=[source])
    assert source.read_bytes() == before
    with pytest.raises(OutputFileError, match=r"the folder .* does not exist"):
        write_ros_estimate(tmp_path / "missing" / "out.mcap", t, NAMES, effort)
    source.chmod(0o444)
    with pytest.raises(OutputFileError, match="read-only"):
        write_ros_estimate(source, t, NAMES, effort)
    assert source.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([name, f"link{source.suffix}"])


def test_wrench_stamped_is_in_the_axes_of_its_frame(tmp_path):
    """Rotated back by the tool's orientation (Pinocchio's oMf, computed here), the messages give the world wrench.

    A UR5 log with a nonzero external torque is estimated at tool0 (world-aligned wrench in the estimate) and
    written as MCAP; each message's force and torque times R_world_tool of that sample, from an independent
    forward kinematics, must equal the estimate's world-aligned wrench to round-off (1e-9 of its size).
    The tool turns by up to about a radian over the log, so world-aligned values under frame_id=tool0 would fail.
    """
    robot = nldob.load_robot("ur5")
    rng = np.random.default_rng(2)
    n = 50
    t = np.arange(n, dtype=np.float64) * 1e-3
    position = np.array([0.3, -1.2, 1.5, -1.0, -1.57, 0.0]) + np.linspace(0.0, 1.0, n)[:, None] * rng.uniform(
        -1.0, 1.0, 6
    )
    log = nldob.JointLog(
        t=t,
        position=position,
        velocity=np.zeros((n, 6)),
        effort=np.array([robot.gravity(q) for q in position]) + rng.normal(0.0, 2.0, (n, 6)),
        joint_names=robot.dof_names,
        source="turning",
    )
    estimate = nldob.estimate_log(log, robot, gain=50.0, frame="tool0")
    path = nldob.write_estimate(tmp_path / "est.mcap", estimate)
    messages = [m for _, m in _read(path)[f"{WRENCH_TOPIC} geometry_msgs/msg/WrenchStamped"]]
    assert {m.header.frame_id for m in messages} == {"tool0"}
    local = np.array(
        [
            [
                m.wrench.force.x,
                m.wrench.force.y,
                m.wrench.force.z,
                m.wrench.torque.x,
                m.wrench.torque.y,
                m.wrench.torque.z,
            ]
            for m in messages
        ]
    )
    data, frame = robot.model.createData(), robot.model.getFrameId("tool0")
    back = np.empty_like(local)
    for k, q in enumerate(position):
        pin.forwardKinematics(robot.model, data, q)
        rotation = pin.updateFramePlacement(robot.model, data, frame).rotation
        back[k] = np.concatenate([rotation @ local[k, :3], rotation @ local[k, 3:]])
    assert estimate.wrench is not None
    assert np.abs(estimate.wrench).max() > 1.0  # a wrench to rotate
    np.testing.assert_allclose(back, estimate.wrench, rtol=0, atol=1e-9 * np.abs(estimate.wrench).max())
    assert np.abs(local - estimate.wrench).max() > 0.1 * np.abs(estimate.wrench).max()  # the axes differ
