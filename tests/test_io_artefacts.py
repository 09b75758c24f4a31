"""Tests of the logger artefacts undone by the readers: repeated rows dropped, a jittered robot clock rebuilt."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest
from _logs import joint_state_csv, pushed_ur5, robot
from hypothesis import given, settings
from hypothesis import strategies as st

import nldob
from nldob.exceptions import InvalidParameterError
from nldob.io.artefacts import MAX_REPEAT_RUN, RepeatFinder, frozen_channels, tick_clock
from nldob.io.chunked import open_chunks
from nldob.io.log import JointLog, differentiate
from nldob.io.read import read_log
from nldob.io.timeline import Timeline

NAMES = ("a", "b")


def _logger(n: int, rng: np.random.Generator, jitter: float = 2e-4, stale: float = 0.06, dt: float = 1e-3):
    """A robot clock of ``n`` ticks read by a logger: (stamps, source row of each logged row, true tick times).

    Each logged row k reads the robot's state k, stamped t_k + U(-jitter, jitter); with probability
    ``stale`` it reads the previous row's state again (the robot's state k is lost: a dropout).
    """
    source = np.arange(n)
    for k in np.flatnonzero(rng.random(n) < stale):
        if k > 0:
            source[k] = source[k - 1]
    ticks = dt * np.arange(n)
    return ticks + rng.uniform(-jitter, jitter, n), source, ticks


def _states(n: int, rng: np.random.Generator):
    """Positions and efforts (n, 2) that change at every row (noisy, as real channels are)."""
    t = 1e-3 * np.arange(n)
    position = np.column_stack([np.sin(t), np.cos(2 * t)]) + 1e-6 * rng.standard_normal((n, 2))
    return position, rng.standard_normal((n, 2))


def test_repeated_rows_are_dropped_across_chunk_joins_and_counted(tmp_path):
    """Rows equal to the previous one in every channel are dropped, at every chunk size; the note counts them."""
    rng = np.random.default_rng(0)
    position, effort = _states(200, rng)
    stamps, source, _ = _logger(200, rng, jitter=0.0)
    path = joint_state_csv(tmp_path / "log.csv", stamps, NAMES, position[source], None, effort[source])
    kept = np.flatnonzero(np.diff(source, prepend=-1) != 0)  # the first read of each state
    assert 0 < 200 - kept.size
    whole = read_log(path, clock="logged")
    np.testing.assert_array_equal(whole.t, stamps[kept])
    np.testing.assert_array_equal(whole.position, position[source][kept])
    np.testing.assert_array_equal(whole.velocity, differentiate(stamps[kept], position[source][kept]))
    assert any(f"dropped {200 - kept.size} repeated rows of 200" in note for note in whole.notes)
    for rows in (2, 7, 64):
        chunks = open_chunks(path, rows=rows, clock="logged")
        timeline = Timeline.of(chunks.times(), 5.0)
        parts = list(chunks.chunks(timeline.uniform_step))
        for field in ("t", "position", "velocity", "effort"):
            np.testing.assert_array_equal(np.concatenate([getattr(p, field) for p in parts]), getattr(whole, field))
        window = list(chunks.chunks(timeline.uniform_step, 50, 120))  # rows numbered without the repeats
        np.testing.assert_array_equal(np.concatenate([p.t for p in window]), whole.t[50:120])
    npz = tmp_path / "log.npz"  # the same rows in another format: the same reader drops the same rows
    np.savez(npz, t=stamps, position=position[source], effort=effort[source], joint_names=np.array(NAMES))
    other = read_log(npz, clock="logged")
    np.testing.assert_array_equal(other.t, whole.t)
    np.testing.assert_array_equal(other.effort, whole.effort)


def test_a_repeated_position_with_a_new_effort_is_not_a_repeat(tmp_path):
    """With derived velocities, a position that repeats while the effort changes is kept (a joint standing still)."""
    rng = np.random.default_rng(1)
    position, effort = _states(40, rng)
    position[10:13] = position[10]  # the joints stand still for three rows; the torque keeps changing
    path = joint_state_csv(tmp_path / "log.csv", 1e-3 * np.arange(40), NAMES, position, None, effort)
    log = read_log(path)
    assert len(log) == 40
    assert not any("repeated" in note for note in log.notes)


def test_a_logged_velocity_that_changes_keeps_the_row(tmp_path):
    """With logged velocities, a row whose velocity differs from the previous row's is not a repeat."""
    rng = np.random.default_rng(2)
    position, effort = _states(30, rng)
    velocity = rng.standard_normal((30, 2))
    position[5], effort[5] = position[4], effort[4]
    path = joint_state_csv(tmp_path / "log.csv", 1e-3 * np.arange(30), NAMES, position, velocity, effort)
    assert len(read_log(path)) == 30
    velocity[5] = velocity[4]
    path = joint_state_csv(tmp_path / "same.csv", 1e-3 * np.arange(30), NAMES, position, velocity, effort)
    assert len(read_log(path)) == 29


def test_a_robot_at_rest_is_not_a_repeat():
    """A run of more than MAX_REPEAT_RUN equal rows (a robot at rest) is kept; shorter runs lose all but the first."""
    rows = np.array([0, 1, 1, 2, 2, 2] + [3] * (MAX_REPEAT_RUN + 1) + [4, 4], dtype=np.float64)[:, None]
    finder = RepeatFinder()
    for part in np.array_split(rows, 5):
        finder.push(part)
    np.testing.assert_array_equal(finder.finish(), [2, 4, 5, len(rows) - 1])


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.integers(0, 2), min_size=1, max_size=60),
    st.lists(st.integers(1, 9), min_size=1, max_size=10),
)
def test_repeats_are_the_short_runs_whatever_the_chunks(values, sizes):
    """RepeatFinder drops all but the first row of each run of 2..MAX_REPEAT_RUN equal rows, for any chunking.

    The reference groups the rows with itertools.groupby.
    """
    rows = np.array(values, dtype=np.float64)[:, None] * np.array([[1.0, -1.0]])
    expected: list[int] = []
    index = 0
    for _, group in itertools.groupby(values):
        length = len(list(group))
        if 2 <= length <= MAX_REPEAT_RUN:
            expected.extend(range(index + 1, index + length))
        index += length
    finder, start, k = RepeatFinder(), 0, 0
    while start < len(rows):
        size = sizes[k % len(sizes)]
        finder.push(rows[start : start + size])
        start, k = start + size, k + 1
    np.testing.assert_array_equal(finder.finish(), expected)


def test_auto_clock_rebuilds_jittered_stamps_on_their_ticks_keeping_dropouts(tmp_path):
    """Stamps jittered by +-0.2 ms around a 1 ms clock become the ticks (to 1 us), whole-tick dropouts kept."""
    rng = np.random.default_rng(3)
    n = 3000
    position, effort = _states(n, rng)
    stamps, _, ticks = _logger(n, rng, stale=0.0)
    lost = rng.random(n) < 0.05
    lost[0] = False
    path = joint_state_csv(tmp_path / "log.csv", stamps[~lost], NAMES, position[~lost], None, effort[~lost])
    log = read_log(path)
    # every step is a whole number of one tick (to rounding): the clock's ticks, the dropouts as multiples
    steps = np.diff(log.t) / np.median(np.diff(log.t))
    np.testing.assert_allclose(steps, np.diff(np.flatnonzero(~lost)), rtol=0, atol=1e-9)
    # the fitted line's own error at its ends is about 2 sigma / sqrt(N) = 4 us (sigma = 0.115 ms, the
    # jitter's); 20 us (a tenth of the jitter) is five times that
    np.testing.assert_allclose(log.t - log.t[0], ticks[~lost] - ticks[0], rtol=0, atol=2e-5)
    dropouts = int(np.count_nonzero(np.diff(np.flatnonzero(~lost)) > 1))
    assert any(note.startswith("clock rebuilt") and f"{dropouts} dropout" in note for note in log.notes)
    logged = read_log(path, clock="logged")
    np.testing.assert_array_equal(logged.t, stamps[~lost])
    assert not any("clock" in note for note in logged.notes)


def test_streamed_chunks_give_the_in_memory_rebuilt_times_exactly(tmp_path):
    """The rebuilt times of a chunked reading equal those of the whole log bit for bit, at every chunk size."""
    rng = np.random.default_rng(4)
    position, effort = _states(500, rng)
    stamps, source, _ = _logger(500, rng)
    path = joint_state_csv(tmp_path / "log.csv", stamps, NAMES, position[source], None, effort[source])
    whole = read_log(path)
    assert any(note.startswith("clock rebuilt") for note in whole.notes)
    for rows in (3, 64, 499):
        chunks = open_chunks(path, rows=rows)
        np.testing.assert_array_equal(np.concatenate(list(chunks.times())), whole.t)
        timeline = Timeline.of(chunks.times(), 5.0)
        parts = list(chunks.chunks(timeline.uniform_step))
        np.testing.assert_array_equal(np.concatenate([p.t for p in parts]), whole.t)
        np.testing.assert_array_equal(np.concatenate([p.velocity for p in parts]), whole.velocity)


@pytest.mark.parametrize(
    "kind",
    ["irregular", "clean", "drifting"],
)
def test_auto_clock_leaves_other_stamps_alone(kind):
    """Irregular stamps, a clean clock and a logger whose rate drifts are not a jittered tick clock."""
    rng = np.random.default_rng(5)
    n = 2000
    if kind == "irregular":
        t = np.cumsum(rng.uniform(0.6e-3, 1.4e-3, n))
    elif kind == "clean":
        t = 1e-3 * np.arange(n, dtype=np.float64)
    else:  # the step drifts from 1 ms to 1.5 ms: the ticks' line leaves the stamps by whole ticks
        t = np.cumsum(np.linspace(1e-3, 1.5e-3, n))
    steps = np.diff(t)
    assert tick_clock(lambda: iter(np.array_split(t, 3)), float(np.median(steps))) is None


def test_uniform_clock_and_a_bad_clock(tmp_path):
    """clock='uniform' gives t0 + k * (median step), said in a note; another clock is refused in one line."""
    rng = np.random.default_rng(6)
    position, effort = _states(50, rng)
    stamps = np.cumsum(rng.uniform(0.9e-3, 1.1e-3, 50))
    path = joint_state_csv(tmp_path / "log.csv", stamps, NAMES, position, None, effort)
    log = read_log(path, clock="uniform")
    np.testing.assert_allclose(log.t, stamps[0] + np.median(np.diff(stamps)) * np.arange(50), rtol=0, atol=1e-12)
    assert any("clock='uniform'" in note for note in log.notes)
    with pytest.raises(InvalidParameterError, match=r"^clock must be one of auto, logged, uniform, got 'robot'$"):
        read_log(path, clock="robot")  # type: ignore[arg-type]


@pytest.mark.slow
def test_derived_velocities_on_a_logger_log_are_as_good_as_on_a_clean_one(tmp_path):
    """With positions only, jitter of +-0.2 ms and 6 % repeated reads, the estimate is the clean log's.

    The UR5 is pushed by a known torque; its 1 ms log is read by a logger as in :func:`_logger`. On the
    clean log (true ticks, no repeats) the NDOB's error is the derivative's and the model's; with the
    clock rebuilt (to well below 1 us) and the repeats dropped (the states they hid are 2-tick steps of
    a second-order difference) it may differ by a few per cent (20 % allowed). Read as it is (what the
    readers did before: every stamp and every row, velocities by numpy.gradient) the repeats give zero
    velocities and the jitter 20 % velocity errors: the error is ten times larger at least.
    """
    run = pushed_ur5(2.0)
    ur5 = robot("ur5")
    log = run.to_log(ur5)
    rng = np.random.default_rng(7)
    stamps, source, _ = _logger(len(log), rng)
    position, effort = log.position[source], log.effort[source]
    clean = joint_state_csv(tmp_path / "clean.csv", log.t, ur5.dof_names, log.position, None, log.effort)
    logged = joint_state_csv(tmp_path / "logged.csv", stamps, ur5.dof_names, position, None, effort)
    raw = JointLog(stamps, position, differentiate(stamps, position), effort, ur5.dof_names)

    def error(joint_log: JointLog) -> float:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the dropouts' gap warnings
            estimate = nldob.estimate_log(joint_log, ur5, 60.0).external_effort
        size = np.array([0.5, 4.0, 3.0, 1.0, 0.2, 0.05])
        truth = size * (0.5 - 0.5 * np.cos(np.pi * joint_log.t))[:, None]  # pushed_ur5's raised cosine
        late = joint_log.t > 0.3  # after the observer's start-up
        return float(np.sqrt(np.mean((estimate[late] - truth[late]) ** 2)))

    reference, fixed, before = error(read_log(clean, ur5)), error(read_log(logged, ur5)), error(raw)
    assert fixed <= 1.2 * reference
    assert before >= 10.0 * fixed


@pytest.mark.slow
def test_estimate_says_what_it_did_to_the_clock(tmp_path, capsys):
    """`nldob estimate` notes the rebuilt clock and the dropped repeats; --clock logged keeps the stamps."""
    from nldob.apps.cli import main

    slider = robot("slider")
    rng = np.random.default_rng(8)
    stamps, source, ticks = _logger(400, rng)
    position = 0.05 * np.sin(3 * ticks)[:, None] + 1e-6 * rng.standard_normal((400, 1))
    effort = rng.standard_normal((400, 1))
    path = joint_state_csv(tmp_path / "log.csv", stamps, slider.dof_names, position[source], None, effort[source])
    out = tmp_path / "out.csv"
    assert main(["estimate", str(path), "--robot", "slider", "--gain", "30", "-o", str(out), "-q"]) == 0
    err = capsys.readouterr().err
    assert "note: clock rebuilt" in err and "repeated rows" in err
    assert (
        main(["estimate", str(path), "--robot", "slider", "--gain", "30", "-o", str(out), "-q", "--clock", "logged"])
        == 0
    )
    err = capsys.readouterr().err
    assert "clock rebuilt" not in err and "repeated rows" in err


def _dead_elbow(tmp_path):
    """A moving UR5 log whose elbow torque channel reads 0 throughout: the file, and the robot."""
    ur5 = robot("ur5")
    log = pushed_ur5().to_log(ur5)
    effort = log.effort.copy()
    effort[:, 2] = 0.0
    return joint_state_csv(tmp_path / "dead.csv", log.t, ur5.dof_names, log.position, log.velocity, effort), ur5


@pytest.mark.slow
def test_a_dead_torque_channel_is_warned_by_joint_in_one_line(tmp_path):
    """Reading a log whose elbow effort is all zeros warns once, naming the joint and the channel."""
    path, ur5 = _dead_elbow(tmp_path)
    with pytest.warns(nldob.LogWarning) as caught:
        read_log(path, ur5)
    lines = [str(w.message) for w in caught if "dead or frozen" in str(w.message)]
    assert lines == [
        "dead.csv: dead or frozen channels: effort of 'elbow_joint' (always 0); the fits (identify, "
        "identify-friction) refuse them"
    ]


@pytest.mark.slow
def test_the_streamed_estimate_warns_of_a_dead_channel_once(tmp_path, capsys):
    """`nldob estimate -o X.csv` opens the log twice (a scan for the timeline, then the chunks): one warning."""
    from nldob.apps.cli import main

    path, _ = _dead_elbow(tmp_path)
    argv = ["estimate", str(path), "--robot", "ur5", "--gain", "30", "-o", str(tmp_path / "out.csv"), "-q"]
    assert main(argv) == 0
    assert capsys.readouterr().err.count("dead or frozen channels") == 1


@pytest.mark.slow
def test_the_fits_refuse_a_dead_torque_channel_naming_it(tmp_path):
    """Identify's samples and identify-friction refuse the log in one line naming the joint and the channel."""
    from nldob.fit_samples import log_samples

    path, ur5 = _dead_elbow(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nldob.LogWarning)
        log = read_log(path, ur5)
    message = r"^dead\.csv: joint 'elbow_joint': effort is 0 in every sample: .* cannot fit a dead or frozen channel"
    with pytest.raises(nldob.LogFormatError, match=message):
        log_samples(ur5, log, 5.0)
    with pytest.raises(nldob.LogFormatError, match=message):
        nldob.identify_friction(log, ur5)


@pytest.mark.slow
def test_identify_friction_refuses_a_dead_channel_in_one_line(tmp_path, capsys):
    """`nldob identify-friction` warns of the dead channel and stops with one error line naming it, exit 2."""
    from nldob.apps.cli import main

    path, _ = _dead_elbow(tmp_path)
    assert main(["identify-friction", str(path), "--robot", "ur5", "-o", str(tmp_path / "f.yaml")]) == 2
    lines = capsys.readouterr().err.splitlines()
    errors = [line for line in lines if "error:" in line]
    assert errors == [
        "nldob identify-friction: error: dead.csv: joint 'elbow_joint': effort is 0 in every sample: the friction "
        "fit cannot fit a dead or frozen channel; log the joint moving, with its torque"
    ]
    assert any("warning: dead.csv: dead or frozen channels: effort of 'elbow_joint'" in line for line in lines)
    assert not (tmp_path / "f.yaml").exists()


def test_a_log_at_rest_is_not_a_dead_channel():
    """A log in which no joint moves is left to the fits' own refusal (no motion), not called a dead channel."""
    ur5 = robot("ur5")
    n = 100
    log = JointLog(
        1e-3 * np.arange(n, dtype=np.float64), np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6)), ur5.dof_names
    )
    assert frozen_channels(log) == []


@pytest.mark.parametrize("clock", ["auto", "uniform"])
def test_a_streamed_estimate_of_a_logger_log_is_the_whole_logs(tmp_path, clock):
    """stream_estimate over chunks of a jittered log with repeats writes write_estimate's text, byte for byte."""
    from nldob.streaming import stream_estimate

    slider = robot("slider")
    rng = np.random.default_rng(9)
    stamps, source, ticks = _logger(700, rng)
    position = 0.05 * np.sin(3 * ticks)[:, None] + 1e-6 * rng.standard_normal((700, 1))
    effort = rng.standard_normal((700, 1))
    path = joint_state_csv(tmp_path / "log.csv", stamps, slider.dof_names, position[source], None, effort[source])
    streamed, whole = tmp_path / "streamed.csv", tmp_path / "whole.csv"
    stream_estimate(path, streamed, slider, 30.0, rows=61, clock=clock)
    nldob.write_estimate(whole, nldob.estimate_log(read_log(path, slider, clock=clock), slider, 30.0))
    assert streamed.read_text() == whole.read_text()
