"""The live estimator (nldob.live.loop) on the in-process transport: equal to offline, and its stated rules."""

from __future__ import annotations

import functools
import json

import _contact_logs as contact_logs
import numpy as np
import pytest
from _logs import messages_from, pushed_ur5, write_bag
from _robots import robot

import nldob
from nldob.contact import ContactDetector
from nldob.exceptions import LogFormatError
from nldob.io.ros_output import in_frame_axes
from nldob.live import wire
from nldob.live.loop import EFFORT_TOPIC, EVENTS_TOPIC, WRENCH_TOPIC, LiveEstimator
from nldob.live.transport import InProcess
from nldob.observers.registry import make_observer

T0 = 1_700_000_000_000_000_000  # an epoch stamp [ns], as a robot's clock gives


def _messages(duration: float = 0.4):
    ur5 = robot("ur5")
    run = pushed_ur5()
    keep = run.t <= duration
    return ur5, messages_from(run.t[keep], ur5.dof_names, run.q[keep], run.v[keep], run.tau[keep], T0)


def _payload(message) -> bytes:
    encoder = wire.EffortEncoder(message["name"])
    return encoder.encode(
        message["stamp"],
        np.asarray(message["position"]),
        np.asarray(message["velocity"]) if message["velocity"] else None,
        np.asarray(message["effort"]) if message["effort"] else None,
    )


def _live(ur5, messages, frame=None, **kwargs):
    transport = InProcess()
    reports: list[str] = []
    estimator = LiveEstimator(
        ur5,
        kwargs.pop("gain", 30.0),
        kwargs.pop("step", 1e-3),
        transport.publisher(EFFORT_TOPIC, wire.JOINT_STATE),
        frame=frame,
        publish_wrench=transport.publisher(WRENCH_TOPIC, wire.WRENCH_STAMPED),
        report=reports.append,
        **kwargs,
    )
    transport.subscribe("/joint_states", wire.JOINT_STATE, estimator.take)
    for message in messages:
        transport.feed("/joint_states", _payload(message))
    effort = [wire.decode_joint_state(payload) for payload, _ in transport.taken(EFFORT_TOPIC)]
    return estimator, effort, transport.taken(WRENCH_TOPIC), reports


@pytest.mark.slow
def test_live_equals_nldob_estimate_of_the_recorded_bag(tmp_path):
    """The live estimate of a stream is, bit for bit, the estimate_log of the same messages recorded as a bag."""
    ur5, messages = _messages()
    log = nldob.read_log(write_bag(tmp_path / "run", messages), ur5)
    offline = nldob.estimate_log(log, ur5, 30.0, frame="tool0")
    assert np.median(log.steps) == pytest.approx(1e-3, rel=1e-9)
    estimator, effort, wrenches, reports = _live(ur5, messages, frame="tool0", step=float(np.median(log.steps)))
    assert not reports and estimator.stats.estimated == len(messages)
    assert [m.stamp_ns for m in effort] == [m["stamp"] for m in messages]  # stamped with the joint state's stamp
    assert effort[0].name == tuple(ur5.dof_names) and effort[0].position.size == 0
    assert np.array_equal(np.array([m.effort for m in effort]), offline.external_effort)
    live_wrench = np.array([np.frombuffer(p[-48:], "<f8") for p, _ in wrenches])
    # In frame_id's axes: the world-aligned wrench is the same bit for bit, the rotation of one row (live)
    # and of all rows at once (offline) may round the 3-term sums apart, by an ulp (2.2e-16 on 1.1 N seen).
    rotated = in_frame_axes(offline.wrench, offline.frame_rotation)
    np.testing.assert_allclose(live_wrench, rotated, rtol=0, atol=4 * np.finfo(float).eps * np.abs(rotated).max())
    assert np.abs(offline.external_effort).max() > 0.5  # the push is seen: the comparison is not of zeros


def test_out_of_order_and_repeated_messages_are_dropped_and_counted():
    """A late message is dropped (never reordered), a repeat too; the estimate is the one without them."""
    ur5, messages = _messages(0.05)
    _, clean, _, _ = _live(ur5, messages)
    disturbed = [*messages[:10], messages[5], messages[9], *messages[10:]]
    estimator, effort, _, reports = _live(ur5, disturbed)
    assert (estimator.stats.late, estimator.stats.repeated) == (1, 1) and not reports
    assert [m.stamp_ns for m in effort] == [m.stamp_ns for m in clean]
    assert np.array_equal([m.effort for m in effort], [m.effort for m in clean])


def test_split_and_reordered_messages_give_the_same_estimate():
    """Whole messages (the direct path), shuffled columns, and each stamp split in two messages (the merger)."""
    ur5, messages = _messages(0.05)
    _, whole, _, _ = _live(ur5, messages)
    order = [3, 0, 5, 1, 4, 2]
    shuffled = [
        {
            **m,
            **{f: [m[f][j] for j in order] for f in ("position", "velocity", "effort")},
            "name": [m["name"][j] for j in order],
        }
        for m in messages
    ]
    halves = [
        {**m, "name": m["name"][part], **{f: m[f][part] for f in ("position", "velocity", "effort")}}
        for m in messages
        for part in (slice(0, 3), slice(3, 6))
    ]
    for stream in (shuffled, halves):
        estimator, effort, _, reports = _live(ur5, stream)
        assert not reports and estimator.stats.resets == 0
        assert np.array_equal([m.effort for m in effort], [m.effort for m in whole])


def test_a_gap_is_one_step_and_a_stall_resets_the_observer():
    """Missing samples: the step covers them as offline does; a step over reset_after resets (reported)."""
    ur5, messages = _messages(0.3)
    gapped = messages[:50] + messages[60:]
    estimator, effort, _, reports = _live(ur5, gapped)
    assert estimator.stats.gaps == 1 and estimator.stats.resets == 0 and len(effort) == len(gapped)
    position, velocity, joint_effort = (np.array([m[f] for m in gapped]) for f in ("position", "velocity", "effort"))
    log = nldob.JointLog(
        (np.array([m["stamp"] for m in gapped]) - T0) * 1e-9, position, velocity, joint_effort, tuple(ur5.dof_names)
    )
    observer = make_observer(ur5, "ndob", 1e-3, gain=30.0)
    expected = [
        observer.update(q, v, tau, dt=None if k == 0 else float(log.t[k] - log.t[k - 1]))
        for k, (q, v, tau) in enumerate(zip(log.position, log.velocity, log.effort))
    ]
    assert np.allclose([m.effort for m in effort], expected, rtol=0, atol=1e-9)
    estimator, effort, _, reports = _live(ur5, gapped, reset_after=0.005)
    assert estimator.stats.resets == 1 and "no sample for 0.011 s: observer reset" in reports[0]
    assert np.array_equal(effort[50].effort, np.zeros(6))  # sample 0 again: the initial estimate


def test_a_jump_back_restarts_the_stream():
    """Stamps that jump back by more than reset_after (a restarted publisher) reset the observer, reported."""
    ur5, messages = _messages(0.05)
    again = [dict(m, stamp=m["stamp"] - 10**9) for m in messages]
    estimator, effort, _, reports = _live(ur5, messages + again)
    assert estimator.stats.resets == 1 and "jumped back 1.050 s" in reports[0]
    assert len(effort) == 2 * len(messages)
    assert np.array_equal([m.effort for m in effort[len(messages) :]], [m.effort for m in effort[: len(messages)]])


def test_a_changed_joint_set_resets_and_a_foreign_stream_is_reported_once():
    """New joint names reset the observer (reported); a stream without the robot's joints is reported, not fatal."""
    ur5, messages = _messages(0.05)
    extended = [
        dict(
            m,
            name=[*m["name"], "gripper"],
            position=[*m["position"], 0.0],
            velocity=[*m["velocity"], 0.0],
            effort=[*m["effort"], 0.0],
        )
        for m in messages[20:]
    ]
    estimator, effort, _, reports = _live(ur5, messages[:20] + extended)
    assert estimator.stats.resets == 1 and "joint set changed" in reports[0] and len(effort) == len(messages)
    foreign = [dict(m, name=[f"other_{j}" for j in range(6)]) for m in messages[:5]]
    estimator, effort, _, reports = _live(ur5, foreign)
    assert not effort and estimator.stats.refused == 5 and len(reports) == 1
    assert "none of its joints" in reports[0] and "reported once" in reports[0]


def test_samples_without_velocity_are_refused_with_a_message():
    """A live estimate needs measured velocities: samples without them are refused, said once."""
    ur5, messages = _messages(0.01)
    estimator, effort, _, reports = _live(ur5, [dict(m, velocity=[]) for m in messages])
    assert not effort and estimator.stats.refused == len(messages)
    assert len(reports) == 1 and "has no velocity for joint 'shoulder_pan_joint'" in reports[0]


def test_undecodable_payloads_are_refused_not_fatal():
    """A damaged payload is counted and reported once; the stream goes on."""
    ur5, messages = _messages(0.01)
    transport = InProcess()
    reports: list[str] = []
    estimator = LiveEstimator(
        ur5, 30.0, 1e-3, transport.publisher(EFFORT_TOPIC, wire.JOINT_STATE), report=reports.append
    )
    for message in messages:
        estimator.take(_payload(message)[:-3])
        estimator.take(_payload(message))
    assert estimator.stats.refused == len(messages) and estimator.stats.estimated == len(messages)
    assert len(reports) == 1 and "truncated" in reports[0]


def test_a_rounded_nominal_step_changes_only_the_last_bits():
    """With 1/rate = 1 ms where the bag's median step is 1 ms + 9e-19 s, the estimates agree to 1e-12 relative.

    The nominal step enters the discretised observer (the per-sample steps snap to it), so a different
    rounding of the same rate moves the estimate by a few ulps per step; 1e-12 of the peak bounds 400 steps.
    """
    ur5, messages = _messages()
    t = (np.array([m["stamp"] for m in messages]) - T0) * 1e-9
    position, velocity, joint_effort = (np.array([m[f] for m in messages]) for f in ("position", "velocity", "effort"))
    log = nldob.JointLog(t, position, velocity, joint_effort, tuple(ur5.dof_names))
    offline = nldob.estimate_log(log, ur5, 30.0).external_effort
    _, effort, _, _ = _live(ur5, messages, step=1e-3)
    live = np.array([m.effort for m in effort])
    assert np.median(log.steps) != 1e-3 and not np.array_equal(live, offline)
    assert np.abs(live - offline).max() <= 1e-12 * np.abs(offline).max()


def test_a_bad_step_is_refused():
    """The nominal step must be a positive number."""
    with pytest.raises(LogFormatError, match="nominal step 0"):
        LiveEstimator(robot("ur5"), 30.0, 0, lambda payload, stamp: None)


# ---------------------------------------------------------------------------------------------- contact events


@functools.cache
def _calibrated():
    """The contact fixture's detector, calibrated on its free logs (test_contact_saved's), and a pushed log."""
    detector = ContactDetector.calibrate(
        contact_logs.model(), contact_logs.free_logs(), bandwidth=10.0, false_alarm_rate=1.0
    )
    log, _, _ = contact_logs.pushed_log("wrist_2_link", 1)
    return detector, log


def _live_events(detector, log, keep=None, stamps=None, gain=None):
    """The events a live estimator declares and ends over ``log``'s samples ``keep``, stamped ``stamps`` [ns]."""
    robot = detector.robot
    transport = InProcess()
    reports: list[str] = []
    estimator = LiveEstimator(
        robot,
        detector.gain if gain is None else gain,
        detector.dt,
        transport.publisher(EFFORT_TOPIC, wire.JOINT_STATE),
        detector=detector,
        publish_events=transport.publisher(EVENTS_TOPIC, wire.STRING),
        report=reports.append,
    )
    stamps = np.round(log.t * 1e9).astype(np.int64) if stamps is None else stamps
    encoder = wire.EffortEncoder(robot.dof_names)
    for k in np.arange(len(log)) if keep is None else np.flatnonzero(keep):
        estimator.take(encoder.encode(int(stamps[k]), log.position[k], log.velocity[k], log.effort[k]))
    events = [json.loads(wire.decode_string(payload)) for payload, _ in transport.taken(EVENTS_TOPIC)]
    effort = np.array([wire.decode_joint_state(p).effort for p, _ in transport.taken(EFFORT_TOPIC)])
    return estimator, [e for e in events if e["phase"] == "ended"], effort, reports


def _same_events(live, offline, tolerance=1e-9):
    assert len(live) == len(offline) > 0
    for event, found in zip(live, offline, strict=True):
        assert (event["kind"], event["link"]) == (found.kind, found.link)
        assert event["detected"] == pytest.approx(found.detected, abs=tolerance)


@pytest.mark.slow
def test_live_events_share_the_estimates_observer_and_equal_offline():
    """With the calibration's gain and step the estimate is the detector's residual: one observer, same events.

    The published estimate equals the residual ContactDetector.events computes offline bit for bit, and the
    events (declared at the same samples, same kind and link) equal those of offline and of a live estimator
    whose observer differs from the detector's (gain 30: the detector then runs its own). Each lists the
    links that can explain its flagged joints (``candidates``, offline's among them), the isolated one first.
    """
    detector, log = _calibrated()
    offline = detector.events(log)
    residual = detector.ratios(log)[0]
    shared, ended, effort, reports = _live_events(detector, log)
    assert shared.shared and not reports
    assert np.array_equal(effort, residual)
    _same_events(ended, offline)
    for event, found in zip(ended, offline, strict=True):  # the kinematic candidates, the isolated link first
        assert event["candidates"][0] == event["link"] and set(found.candidates) <= set(event["candidates"])
        assert event["point_status"] == "none"
    own, ended_own, _, _ = _live_events(detector, log, gain=30.0)
    assert not own.shared
    assert [(e["detected"], e["end"], e["kind"], e["link"]) for e in ended_own] == [
        (e["detected"], e["end"], e["kind"], e["link"]) for e in ended
    ]


@pytest.mark.slow
def test_dropped_samples_declare_the_offline_events():
    """A stream missing a fifth of its samples, in bursts of 1-8 (an overflowing queue), declares the offline events.

    Same count, kind and link; each declared within 30 ms of offline: the minimum duration is counted in
    samples (5 at the log's 2 ms), so the run that declares an event may span a burst or two more (8
    samples, 16 ms each), and the residual over a gap is the observer's over the longer step.
    """
    detector, log = _calibrated()
    rng = np.random.default_rng(5)
    keep = np.ones(len(log), dtype=bool)
    k = 1
    while k < len(log):
        if rng.random() < 0.05:
            burst = int(rng.integers(1, 9))
            keep[k : k + burst] = False
            k += burst
        k += 1
    assert 0.15 < 1.0 - keep.mean() < 0.3
    estimator, ended, _, _ = _live_events(detector, log, keep)
    assert estimator.stats.gaps > 30 and estimator.stats.resets == 0
    _same_events(ended, detector.events(log), tolerance=0.03)


@pytest.mark.slow
def test_bunched_send_time_stamps_are_counted_and_make_extra_events():
    """Stamps taken as messages leave a stalling sender bunch: counted short, reported once, and events follow.

    The diagnosis of bench_live.py's extra events: the same samples with their own stamps declare the
    offline events; stamped by a sender that stalls 20 ms every 50 samples and then sends the overdue
    samples 5 us apart, the observer takes a sample's 2 ms of motion in 5 us and declares events that are
    not the push's.
    """
    detector, log = _calibrated()
    stamps = np.round(log.t * 1e9).astype(np.int64)
    sent, resume = stamps.copy(), 0
    for k in range(1, len(log)):
        if k % 50 == 0:
            resume = stamps[k] + 20_000_000
        sent[k] = max(stamps[k], resume + 5_000 * (k % 50), sent[k - 1] + 5_000)
    estimator, ended, _, reports = _live_events(detector, log, stamps=sent)
    assert estimator.stats.short > 100
    assert sum("stamps bunched like send times" in line for line in reports) == 1
    assert len(ended) > len(detector.events(log))
