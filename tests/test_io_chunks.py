"""Tests of the chunked log readers: the chunks of a CSV, NPZ or bag are read_log's log bit for bit, errors alike."""

from __future__ import annotations

import re
import zipfile

import numpy as np
import pytest
from _logs import annotated_csv, joint_state_csv, messages_from, pushed_ur5, robot, write_bag
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nldob.exceptions import LogFileNotFoundError, LogFormatError
from nldob.io.bag import JointStateMerger
from nldob.io.chunked import open_chunks
from nldob.io.log import differentiate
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


@pytest.mark.parametrize("rows", [1, 16, 1000])
@pytest.mark.parametrize("version", [1, 2])
def test_bag_chunks_equal_read_log(tmp_path, version, rows):
    """A bag with partial, held and dropped samples and an extra joint, chunked, is read_log's log bit for bit."""
    path = write_bag(tmp_path / ("ur5.bag" if version == 1 else "ur5"), _partial_messages(), version=version)
    chunks, joined = _concatenated(path, rows)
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


# --- one reader: read_log is the concatenation of the chunks, whatever their size ---------------------------------

PROPERTY = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
#: Lines a CSV may hold between rows that are not rows (numpy.loadtxt skips them).
NOT_ROWS = ["# a comment", "", "#", "# t,position.a"]


def _streamed(path, rows):
    """The chunks of ``path`` (its own joints) joined, each chunk checked to be C-contiguous and at most ``rows``."""
    chunks = open_chunks(path, rows=rows)
    timeline = Timeline.of(chunks.times(), 5.0)
    parts = list(chunks.chunks(timeline.uniform_step))
    for part in parts:
        assert len(part) <= rows
        assert all(getattr(part, field).flags.c_contiguous for field in ("t", *FIELDS))
    return chunks, {field: np.concatenate([getattr(part, field) for part in parts]) for field in ("t", *FIELDS)}


@st.composite
def _csv_logs(draw):
    """A valid CSV log: 1-3 joints, some without velocity, irregular times in seconds, non-rows in between."""
    n = draw(st.integers(2, 30))
    joints = draw(st.integers(1, 3))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, n)) + draw(st.sampled_from([0.0, 12.345]))
    q = rng.uniform(-3.2, 3.2, (n, joints))  # wraps: unwrapped before differentiation
    v, tau = rng.normal(size=(n, joints)), rng.normal(size=(n, joints))
    measured = [draw(st.booleans()) for _ in range(joints)]
    header, columns = ["t"], [t]
    for j in range(joints):
        header += [f"position.j{j}", f"effort.j{j}"] + ([f"velocity.j{j}"] if measured[j] else [])
        columns += [q[:, j], tau[:, j]] + ([v[:, j]] if measured[j] else [])
    between = draw(st.dictionaries(st.integers(0, n), st.lists(st.sampled_from(NOT_ROWS), min_size=1, max_size=3)))
    return header, np.column_stack(columns), between, measured


@PROPERTY
@given(log=_csv_logs(), rows=st.integers(1, 32))
def test_any_chunk_size_gives_the_whole_csv_log(tmp_path, log, rows):
    """Whole and streamed reads of any valid CSV log, any chunk size (1..N+1), are equal bit for bit, notes too.

    And both are the file's numbers: t and positions as written, velocities as written or numpy.gradient of
    the unwrapped positions (nldob.io.log.differentiate, the whole-array reference).
    """
    header, table, between, measured = log
    path = tmp_path / "log.csv"
    annotated_csv(path, header, table.tolist(), between)
    whole = read_log(path)
    chunks, joined = _streamed(path, min(rows, len(table) + 1))
    assert chunks.notes == whole.notes
    assert chunks.joint_names == whole.joint_names
    for field in ("t", *FIELDS):
        assert np.array_equal(joined[field], getattr(whole, field)), field
        assert getattr(whole, field).flags.c_contiguous, field
    np.testing.assert_array_equal(whole.t, table[:, 0])
    for j, name in enumerate(whole.joint_names):
        np.testing.assert_array_equal(whole.position[:, j], table[:, header.index(f"position.{name}")])
        expected = (
            table[:, header.index(f"velocity.{name}")]
            if measured[j]
            else differentiate(whole.t, whole.position[:, [j]])[:, 0]
        )
        np.testing.assert_array_equal(whole.velocity[:, j], expected)


@PROPERTY
@given(log=_csv_logs(), rows=st.integers(1, 32), data=st.data())
def test_any_corrupted_csv_log_fails_alike_at_its_physical_line(tmp_path, log, rows, data):
    """A bad cell, a NaN or time going back at a random row: both paths raise one message naming its file line."""
    header, table, between, _ = log
    cells: list[list[object]] = table.tolist()
    k = data.draw(st.integers(1, len(cells) - 1))
    kind = data.draw(st.sampled_from(["cell", "nan", "repeat", "back"]))
    column = data.draw(st.integers(1, len(header) - 1))
    expected = {
        "cell": f"line {{}}, column '{header[column]}': 'x1' is not a number",
        "nan": f"line {{}}: column '{header[column]}' is nan",
        "repeat": "line {}: time repeats",
        "back": "line {}: time goes back",
    }[kind]
    if kind in ("cell", "nan"):
        cells[k][column] = "x1" if kind == "cell" else "nan"
    else:
        cells[k][0] = cells[k - 1][0] if kind == "repeat" else float(cells[k - 1][0]) - 1e-4
    path = tmp_path / "log.csv"
    lines = annotated_csv(path, header, cells, between)
    with pytest.raises(LogFormatError) as whole:
        read_log(path)
    with pytest.raises(LogFormatError) as streamed:
        _streamed(path, min(rows, len(cells) + 1))
    assert str(streamed.value) == str(whole.value)
    assert f"log.csv: {expected.format(lines[k])}" in str(whole.value), (str(whole.value), lines[k])


@st.composite
def _npz_logs(draw):
    """A valid NPZ log of either schema, stored or compressed, with or without velocity."""
    n = draw(st.integers(2, 30))
    joints = draw(st.integers(1, 3))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, n))
    q, v, tau = rng.uniform(-3.2, 3.2, (n, joints)), rng.normal(size=(n, joints)), rng.normal(size=(n, joints))
    names = np.array([f"j{j}" for j in range(joints)])
    velocity = draw(st.booleans())
    if draw(st.booleans()):
        arrays = {"t": t, "position": q, "effort": tau, "joint_names": names} | ({"velocity": v} if velocity else {})
    else:
        time = {"t": t} if draw(st.booleans()) else {"dt": np.float64(1e-3)}
        arrays = {"q": q, "tau": tau, "joint_names": names, **time} | ({"v": v} if velocity else {})
    return arrays, draw(st.booleans())


@pytest.mark.slow
@PROPERTY
@given(log=_npz_logs(), rows=st.integers(1, 32), data=st.data())
def test_any_chunk_size_gives_the_whole_npz_log(tmp_path, log, rows, data):
    """Whole and streamed reads of any NPZ log (either schema, any chunk size) are equal.

    A NaN or time going back at a random sample fails both alike, naming that sample.
    """
    arrays, compressed = log
    path = tmp_path / "log.npz"
    (np.savez_compressed if compressed else np.savez)(path, **arrays)
    whole = read_log(path)
    n = len(whole)
    chunks, joined = _streamed(path, min(rows, n + 1))
    assert chunks.notes == whole.notes
    for field in ("t", *FIELDS):
        assert np.array_equal(joined[field], getattr(whole, field)), field
    position = arrays.get("position", arrays.get("q"))
    np.testing.assert_array_equal(whole.position, position)
    k = data.draw(st.integers(1, n - 1))
    if "t" in arrays and data.draw(st.booleans()):
        arrays["t"] = arrays["t"].copy()
        arrays["t"][k] = arrays["t"][k - 1]
        expected = f"sample {k}: time repeats"
    else:
        position = position.copy()
        position[k, 0] = np.nan
        arrays["position" if "position" in arrays else "q"] = position
        expected = f"sample {k}: {'position' if 'position' in arrays else 'q'}[:, 0] (joint 'j0') is nan"
    (np.savez_compressed if compressed else np.savez)(path, **arrays)
    with pytest.raises(LogFormatError, match=re.escape(expected)) as caught:
        read_log(path)
    with pytest.raises(LogFormatError) as streamed:
        _streamed(path, min(rows, n + 1))
    assert str(streamed.value) == str(caught.value)


# --- time units: decided from the whole column, applied to every chunk ------------------------------------------


def _unit_logs(tmp_path):
    """60 samples (about 1 kHz, jittered) in integer units, as CSV and NPZ, and the same log in float seconds.

    Returns the (path, unit name, path of the seconds log) of each log; the seconds are Python's correctly
    rounded ``(x - x_0) / unit`` of the integers.
    """
    rng = np.random.default_rng(3)
    position = rng.normal(size=(60, 2))
    header = ["t", "position.a", "position.b", "effort.a", "effort.b"]
    epoch = 1_765_600_000_123_456_789
    variants = {
        "ms": (5_000, (1, 3), 1_000, "milliseconds"),
        "us": (0, (900, 1_100), 1_000_000, "microseconds"),
        "ns-epoch": (epoch, (900_000, 1_100_000), 1_000_000_000, "nanoseconds"),
        "ns-zero": (0, (900_000, 1_100_000), 1_000_000_000, "nanoseconds"),
    }
    logs = []
    for name, (start, (low, high), per_second, unit) in variants.items():
        raw = [start]
        for step in rng.integers(low, high, 59):
            raw.append(raw[-1] + int(step))
        seconds = tmp_path / f"{name}-seconds.csv"
        annotated_csv(
            seconds, header, [[(x - raw[0]) / per_second, *position[k], *position[k]] for k, x in enumerate(raw)]
        )
        integers = [[x, *position[k], *position[k]] for k, x in enumerate(raw)]
        annotated_csv(tmp_path / f"{name}.csv", header, integers, {5: ["# c"]})
        logs.append((tmp_path / f"{name}.csv", unit, seconds))
        if name == "ms":  # milliseconds written as whole-number floats
            annotated_csv(tmp_path / "ms-float.csv", header, [[float(x), *row[1:]] for x, row in zip(raw, integers)])
            logs.append((tmp_path / "ms-float.csv", unit, seconds))
        arrays = {"t": np.array(raw, dtype=np.int64), "position": position, "effort": position}
        np.savez(tmp_path / f"{name}.npz", joint_names=np.array(["a", "b"]), **arrays)  # type: ignore[arg-type]
        logs.append((tmp_path / f"{name}.npz", unit, seconds))
    return logs


@pytest.mark.parametrize("rows", [1, 7, 1000])
def test_integer_time_units_read_as_seconds_by_both_paths(tmp_path, rows):
    """Integer ms, us, ns (epoch and from zero) and whole-number float ms read as the same log in seconds.

    To 1e-12 s, with one note naming the unit, by read_log and by chunks of any size, alike bit for bit.
    """
    for path, unit, seconds in _unit_logs(tmp_path):
        reference = read_log(seconds).t
        whole = read_log(path)
        chunks, joined = _streamed(path, rows)
        for t in (whole.t, joined["t"]):
            np.testing.assert_allclose(t, reference, rtol=0, atol=1e-12, err_msg=path.name)
        assert np.array_equal(joined["t"], whole.t), path.name
        assert chunks.notes == whole.notes, path.name
        converted = [note for note in whole.notes if "converted to seconds" in note]
        assert len(converted) == 1 and converted[0].startswith(f"t read as integer {unit}"), whole.notes


@pytest.mark.parametrize("rows", [1, 2, 7])
def test_a_seconds_log_with_a_whole_number_head_stays_seconds(tmp_path, rows):
    """A seconds log starting 0, 1.000, 1.001, ... is seconds (not milliseconds: 1.001 is not an integer)."""
    t = np.concatenate([[0.0], 1.0 + 1e-3 * np.arange(40)])
    header = ["t", "position.a", "effort.a"]
    path = tmp_path / "log.csv"
    annotated_csv(path, header, [[x, 0.1 * k, 1.0] for k, x in enumerate(t.tolist())])
    whole = read_log(path)
    chunks, joined = _streamed(path, rows)
    np.testing.assert_array_equal(whole.t, t)
    np.testing.assert_array_equal(joined["t"], t)
    assert not any("converted" in note for note in (*whole.notes, *chunks.notes))


def test_time_going_back_in_integer_units_is_named_as_written(tmp_path):
    """Before the unit is known, time going back is named with the file's own values (no unit guessed)."""
    header = ["t", "position.a", "effort.a"]
    path = tmp_path / "log.csv"
    lines = annotated_csv(path, header, [[0, 0.0, 1.0], [1, 0.0, 1.0], [3, 0.0, 1.0], [2, 0.0, 1.0]], {2: [""]})
    for read in (lambda: read_log(path), lambda: _streamed(path, 2)):
        with pytest.raises(LogFormatError, match=rf"line {lines[3]}: time goes back to t = 2 after t = 3 \("):
            read()
