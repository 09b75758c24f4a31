"""Tests of the chunked log readers: the chunks of a CSV, NPZ or bag are read_log's log bit for bit, errors alike."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from _logs import joint_state_csv, messages_from, pushed_ur5, robot, write_bag

from nldob.exceptions import LogFileNotFoundError, LogFormatError
from nldob.io.bag import JointStateMerger
from nldob.io.chunked import open_chunks
from nldob.io.read import read_log
from nldob.io.timeline import Timeline


def _concatenated(path, rows, start=0, stop=None, **options):
    """The chunks of ``path`` joined back into arrays, with the reader."""
    ur5 = robot("ur5")
    chunks = open_chunks(path, ur5.dof_names, ur5.name, rows=rows, **options)
    timeline = Timeline.of(chunks.times(), 5.0)
    parts = list(chunks.chunks(timeline.uniform_step, start, stop))
    assert all(len(part) <= rows for part in parts)
    joined = {field: np.concatenate([getattr(part, field) for part in parts]) for field in ("t", *FIELDS)}
    for field in FIELDS:
        contiguous = {getattr(part, field)[0].flags.c_contiguous for part in parts}
        assert len(contiguous) == 1, field
        joined[f"{field}_row_contiguous"] = contiguous.pop()
    return chunks, joined


FIELDS = ("position", "velocity", "effort")


def _assert_same(chunks, joined, log, rows=slice(None)):
    assert chunks.joint_names == log.joint_names
    assert chunks.notes == log.notes
    for field in ("t", *FIELDS):
        np.testing.assert_array_equal(joined[field], getattr(log, field)[rows], err_msg=field)
    for field in FIELDS:  # contiguous rows or not, as read_log's (the observers' rounding depends on it)
        assert joined[f"{field}_row_contiguous"] == getattr(log, field)[0].flags.c_contiguous, field


def _irregular_ur5(n=300, seed=0):
    """The pushed UR5 on irregular times (jittered), joints wrapped into (-pi, pi] on the first joint."""
    trajectory = pushed_ur5()
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, n))
    q = trajectory.q[:n].copy()
    q[:, 0] = np.angle(np.exp(1j * (q[:, 0] + np.linspace(0, 40, n))))  # wraps many times
    return t, q, trajectory.v[:n], trajectory.tau[:n]


@pytest.mark.parametrize("rows", [1, 2, 37, 10_000])
@pytest.mark.parametrize("velocity", [True, False], ids=["measured", "differentiated"])
def test_csv_chunks_equal_read_log(tmp_path, rows, velocity):
    """A CSV read in chunks of any size is read_log's log bit for bit, differentiated velocities included."""
    t, q, v, tau = _irregular_ur5()
    path = joint_state_csv(tmp_path / "ur5.csv", t, robot("ur5").dof_names, q, v if velocity else None, tau)
    chunks, joined = _concatenated(path, rows)
    _assert_same(chunks, joined, read_log(path, robot("ur5")))


@pytest.mark.parametrize("compressed", [False, True])
@pytest.mark.parametrize("velocity", [True, False], ids=["measured", "differentiated"])
@pytest.mark.parametrize("fortran", [False, True])
def test_npz_chunks_equal_read_log(tmp_path, compressed, velocity, fortran):
    """NPZ logs, stored (memory-mapped) or compressed (streamed), C or Fortran order, read as read_log reads them."""
    t, q, v, tau = _irregular_ur5()
    arrays = {"t": t, "position": q, "effort": tau, "joint_names": np.array(robot("ur5").dof_names)}
    if velocity:
        arrays["velocity"] = v
    if fortran:
        arrays = {key: np.asfortranarray(value) for key, value in arrays.items()}
    path = tmp_path / "ur5.npz"
    (np.savez_compressed if compressed else np.savez)(path, **arrays)
    chunks, joined = _concatenated(path, 41)
    log = read_log(path, robot("ur5"))
    assert chunks.notes[: len(log.notes)] == log.notes
    for field in ("t", *FIELDS):
        np.testing.assert_array_equal(joined[field], getattr(log, field), err_msg=field)
    for field in FIELDS:
        assert joined[f"{field}_row_contiguous"] == getattr(log, field)[0].flags.c_contiguous, field
    assert any("loaded whole" in note for note in chunks.notes) == (compressed and fortran)


def _partial_messages(n=120):
    """Arm joints and the wrist in separate messages, a gripper joint the UR5 lacks, the wrist first seen late."""
    trajectory = pushed_ur5()
    names = list(robot("ur5").dof_names)
    full = messages_from(
        trajectory.t[:n], names, trajectory.q[:n], trajectory.v[:n], trajectory.tau[:n], 1_700_000_000 * 10**9
    )
    messages = []
    for k, message in enumerate(full):
        arm = {key: (value[:5] if key != "stamp" else value) for key, value in message.items()}
        wrist = {key: (value[5:] if key != "stamp" else value) for key, value in message.items()}
        arm["name"] = [*arm["name"], "gripper"]
        for field in FIELDS:
            arm[field] = [*arm[field], 0.01]
        messages.append(arm)
        if k >= 3 and k % 4 != 1:  # the wrist from sample 3 on, some stamps without it (held)
            messages.append(wrist)
    return messages


@pytest.mark.parametrize("version", [1, 2])
def test_bag_chunks_equal_read_log(tmp_path, version):
    """A bag with partial, held and dropped samples and an extra joint, chunked, is read_log's log bit for bit."""
    path = write_bag(tmp_path / ("ur5.bag" if version == 1 else "ur5"), _partial_messages(), version=version)
    chunks, joined = _concatenated(path, 16)
    log = read_log(path, robot("ur5"))
    _assert_same(chunks, joined, log)
    assert any("held" in note or "hold" in note for note in log.notes)


def test_bag_without_velocity_is_differentiated_across_chunks(tmp_path):
    """A bag whose messages carry no velocity gets velocities equal to read_log's, chunk joins included."""
    messages = _partial_messages()
    for message in messages:
        message["velocity"] = []
    path = write_bag(tmp_path / "ur5", messages)
    chunks, joined = _concatenated(path, 7)
    _assert_same(chunks, joined, read_log(path, robot("ur5")))
    assert chunks.differentiated == tuple(range(6))


def test_merger_rules():
    """JointStateMerger (read_bag's merge, also used chunk by chunk): one sample per stamp, joints held.

    Messages with one stamp and different joints form one sample; an exact repeat is dropped and counted;
    a sample before every joint was seen is dropped; a joint absent at a stamp keeps its value (held);
    two different values for one joint at one stamp are refused.
    """

    def message(number, stamp, names, position):
        values = np.array(position, dtype=np.float64)
        fields = {"position": values, "velocity": values, "effort": values}
        return {"number": number, "stamp": stamp, "name": names, **fields}

    messages = [
        message(0, 10, ["a"], [1.0]),  # b unknown yet: dropped
        message(1, 20, ["a"], [2.0]),
        message(2, 20, ["b"], [3.0]),  # same stamp, other joint: one sample (2, 3)
        message(3, 20, ["b"], [3.0]),  # an exact repeat: dropped, counted
        message(4, 30, ["a"], [4.0]),  # b held at 3
    ]
    merger = JointStateMerger(["a", "b"], "bag", "/joint_states")
    samples = [s for s in map(merger.push, messages) if s is not None] + [merger.close()]
    assert [(s[0], s[1].tolist(), s[4]) for s in samples if s is not None] == [(20, [2.0, 3.0], 1), (30, [4.0, 3.0], 4)]
    assert (merger.dropped, merger.repeated, merger.held) == (1, 1, 1)
    conflict = JointStateMerger(["a"], "bag", "/joint_states")
    conflict.push(message(0, 10, ["a"], [1.0]))
    with pytest.raises(LogFormatError, match=r"messages 0 and 1 of /joint_states have the same stamp"):
        conflict.push(message(1, 10, ["a"], [1.5]))


@pytest.mark.parametrize("velocity", [True, False], ids=["measured", "differentiated"])
def test_windows_are_slices_of_the_log(tmp_path, velocity):
    """chunks(start, stop) gives rows start..stop-1 of the log; derived velocities exact where no angle wrapped."""
    t, _, v, tau = _irregular_ur5()
    q = pushed_ur5().q[: len(t)]  # no wrap, so a window's own unwrapping changes nothing
    path = joint_state_csv(tmp_path / "ur5.csv", t, robot("ur5").dof_names, q, v if velocity else None, tau)
    log = read_log(path, robot("ur5"))
    for start, stop in [(0, 10), (1, 2), (50, 173), (120, None), (299, None)]:
        chunks, joined = _concatenated(path, 16, start, stop)
        _assert_same(chunks, joined, log, slice(start, stop))


def _ur5_csv(tmp_path, n=200, name="ur5.csv"):
    trajectory = pushed_ur5()
    ur5 = robot("ur5")
    return joint_state_csv(
        tmp_path / name, trajectory.t[:n], ur5.dof_names, trajectory.q[:n], trajectory.v[:n], trajectory.tau[:n]
    )


def _error(path, rows=16):
    with pytest.raises(LogFormatError) as error:
        chunks = open_chunks(path, robot("ur5").dof_names, "ur5", rows=rows)
        list(chunks.times())
    return str(error.value)


def _whole_file_error(path):
    with pytest.raises(LogFormatError) as error:
        read_log(path, robot("ur5"))
    return str(error.value)


def _edit_line(path, line, column, text):
    lines = path.read_text().splitlines()
    cells = lines[line - 1].split(",")
    cells[column] = text
    lines[line - 1] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize(
    "line, column, text",
    [(150, 3, "nan"), (150, 4, "abc"), (150, 0, "0.001"), (3, 2, ""), (18, 0, "0.0")],
    ids=["nan-late", "bad-cell-late", "time-back-late", "empty-early", "time-back-at-join"],
)
def test_csv_errors_are_read_logs(tmp_path, line, column, text):
    """A bad cell, a NaN or time going back, early or in a later chunk or at a join, gives read_log's message."""
    path = _ur5_csv(tmp_path)
    _edit_line(path, line, column, text)
    assert _error(path) == _whole_file_error(path)


def test_npz_errors_are_read_logs(tmp_path):
    """A NaN in a later chunk, a missing array, a length mismatch: read_log's message (the length in its words)."""
    trajectory = pushed_ur5()
    names = np.array(robot("ur5").dof_names)
    q = trajectory.q[:200].copy()
    q[150, 2] = np.nan
    path = tmp_path / "ur5.npz"
    np.savez(path, t=trajectory.t[:200], position=q, effort=trajectory.tau[:200], joint_names=names)
    assert _error(path) == _whole_file_error(path)
    np.savez(path, t=trajectory.t[:200], position=trajectory.q[:200], joint_names=names)
    assert _error(path) == _whole_file_error(path)
    np.savez(path, t=trajectory.t[:200], position=trajectory.q[:199], effort=trajectory.tau[:200], joint_names=names)
    assert _error(path) == _whole_file_error(path)
    path.write_bytes(b"not a zip")
    assert _error(path) == _whole_file_error(path)


def test_structure_errors_are_read_logs(tmp_path):
    """Header, joint, topic and format errors are the whole-file readers' own messages."""
    path = _ur5_csv(tmp_path)
    path.write_text(path.read_text().replace("effort.wrist_3_joint", "effort.gripper", 1))
    assert _error(path) == _whole_file_error(path)
    bag = write_bag(tmp_path / "bag", _partial_messages(20))
    with pytest.raises(LogFormatError) as error:
        open_chunks(bag, robot("ur5").dof_names, "ur5", topic="/other")
    with pytest.raises(LogFormatError) as whole:
        read_log(bag, robot("ur5"), topic="/other")
    assert str(error.value) == str(whole.value)
    with pytest.raises(LogFileNotFoundError, match="not found"):
        open_chunks(tmp_path / "missing.csv")
    (tmp_path / "log.txt").write_text("t\n")
    with pytest.raises(LogFormatError, match="unknown log format"):
        open_chunks(tmp_path / "log.txt")


def test_bag_without_effort_is_an_error(tmp_path):
    """A bag of a position-controlled driver (no effort) is refused with read_log's message."""
    messages = _partial_messages(20)
    for message in messages:
        message["effort"] = []
    bag = write_bag(tmp_path / "bag", messages)
    assert _error(bag) == _whole_file_error(bag)


def test_npz_members_are_memory_mapped(tmp_path):
    """A stored NPZ member is read through a memory map at the right offset (not by loading the archive)."""
    path = tmp_path / "log.npz"
    t = 0.125 + 0.25 * np.arange(10.0)  # seconds (whole numbers would be read as milliseconds)
    np.savez(
        path, t=t, position=np.zeros((10, 6)), effort=np.ones((10, 6)), joint_names=np.array(robot("ur5").dof_names)
    )
    with zipfile.ZipFile(path) as archive:
        assert archive.getinfo("t.npy").compress_type == zipfile.ZIP_STORED
    chunks = open_chunks(path, robot("ur5").dof_names, "ur5", rows=3)
    np.testing.assert_array_equal(np.concatenate(list(chunks.times())), t)
