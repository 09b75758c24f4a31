r"""The live estimator: one ``sensor_msgs/JointState`` in, the estimate out, by stated rules.

Each message is decoded (:func:`nldob.live.wire.decode_joint_state`) and merged into samples as the
bag reader merges a bag's messages (:class:`nldob.io.bag.JointStateMerger`: joints by name, messages
of one stamp form one sample, a joint absent from a stamp holds its last value, joints the robot
lacks ignored; the mapping and its messages are :func:`nldob.io.log.select_joints`'). While every
message carries every joint of the robot with its three fields, in the order of the first (a driver's
usual stream), a message is its sample without the merger (the sample the merger would give); the
first message that does not switches to the merger for the rest of the run. A sample is
estimated as soon as every joint of the robot has its values at its stamp, with one
``Observer.update(q_k, v_k, tau_k - o, dt = t_k - t_{k-1})`` (:math:`o`: a friction model's offsets),
the per-sample form of the block run that ``nldob estimate`` makes of a log, bit for bit; the
estimate is published stamped with the sample's stamp.

Rules (each counted in :class:`Stats`; those marked *reported* also call ``report`` with one line):

- **out of order**: a message stamped before the last estimated sample, by less than ``reset_after``,
  is dropped (``late``); samples are never reordered;
- **repeated**: a message stamped at the last estimated sample is dropped (``repeated``);
- **missing samples** (a gap): the next step covers it with its real length, as offline;
- **bunched stamps** (*reported* once): a step shorter than half the nominal step is taken as it is
  (``short``): stamps taken as messages are sent, not when the samples were measured, bunch after any
  stall of the sender, and the observer, which takes each stamp difference as the time the sample's
  motion took, sees a momentum change in a fraction of its time, a residual peak (and, with a detector,
  events that are not contacts; ``benchmarks/bench_live.py`` once stamped so);
- **a stall or a jump** (*reported*): a step longer than ``reset_after``, or a stamp that far back
  (a publisher restarted, a clock reset), resets the observer: the sample is sample 0 again
  (``resets``);
- **the joint set changes** (*reported*): when the names of a sample's messages differ from the
  previous sample's, the observer is reset likewise;
- **refused** (*reported* the first time for each reason): an undecodable payload, a sample without
  a velocity or an effort for a joint of the robot (a live estimate cannot differentiate positions
  without waiting a sample), values the observer refuses (non-finite).

**Contact events** (with a detector calibrated by ``nldob events --save-calibration``): the detector's
:meth:`~nldob.contact.ContactDetector.update` runs on every estimated sample. When the estimate's
observer is built as the calibration's (:meth:`~nldob.contact.ContactDetector.shares`: the same
observer, step, discretization and gain, as ``--bandwidth`` equal to the calibration's gives) the
estimate is the detector's residual, one observer for both; otherwise the detector runs its own. Each
event is published twice on ``/contact_events`` as one JSON object with the columns of ``nldob events``
and a ``phase``: ``"declared"`` at the sample the detector declares it (``end`` null; the detection
latency is the publishing of this message) and ``"ended"`` when it ends (``start`` the first sample
above a threshold, the peak the sample most above its thresholds, the force at the isolated link from
that sample's residual, ``candidates`` the links that can explain the joints flagged at the peak, the
isolated one first, :meth:`nldob.contact.isolation.KinematicTree.candidates`; the point is not localized
live: ``point`` null, ``point_status`` ``"none"``). A reset ends the event on.

A slow consumer never blocks the estimator: :func:`run` takes the transport's deliveries into a
bounded queue that drops its oldest message when full (``overflow``), and a transport's publish never
waits (:mod:`nldob.live.transport`).
"""

from __future__ import annotations

import json
import math
import os
import sys
import threading
import time
import warnings
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from nldob.contact.detector import ContactDetector
from nldob.contact.event import ContactEvent
from nldob.estimation.pipeline import ObserverOptions, make_observer
from nldob.exceptions import LogFormatError, NldobError
from nldob.friction import FrictionModel, load_friction
from nldob.io.bag import JointStateMerger
from nldob.io.log import ExtraJoints, select_joints
from nldob.live import wire
from nldob.live.transport import Publish, Transport
from nldob.model import RobotModel
from nldob.typing import Discretization, ObserverName, Vector
from nldob.wrench import FrameWrench, contact_wrench

#: A step (or a stamp back) longer than this resets the observer, by default [s].
RESET_AFTER = 0.5
#: Latencies kept for the percentiles (the most recent).
LATENCY_WINDOW = 1 << 16

DEFAULT_JOINT_STATES = "/joint_states"
EFFORT_TOPIC = "/external_effort"
WRENCH_TOPIC = "/external_wrench"
EVENTS_TOPIC = "/contact_events"


@dataclass
class Stats:
    """What the live estimator did: counts and the latency from a sample's stamp to its published estimate.

    Attributes:
        received: Messages taken from the queue.
        estimated: Samples estimated and published.
        late: Messages dropped as out of order.
        repeated: Messages dropped as repeats of the last estimated stamp.
        overflow: Messages the input queue dropped (the estimator fell behind).
        refused: Messages or samples refused (undecodable, no velocity or effort, non-finite).
        resets: Observer resets (stalls, jumps, joint-set changes).
        gaps: Steps longer than 1.5 nominal steps (samples missing; the step covers them).
        short: Steps shorter than half the nominal step (stamps bunched: taken as messages were sent, not
            at the samples' times; reported once).
        held: Samples holding a joint's value from an earlier stamp.
        events: Contact events ended (and published).
    """

    received: int = 0
    estimated: int = 0
    late: int = 0
    repeated: int = 0
    overflow: int = 0
    refused: int = 0
    resets: int = 0
    gaps: int = 0
    short: int = 0
    held: int = 0
    events: int = 0
    started: float = field(default_factory=time.perf_counter)
    cpu_started: float = field(default_factory=time.process_time)
    _latency: Vector = field(default_factory=lambda: np.empty(LATENCY_WINDOW))
    _cursor: int = 0
    _since: tuple[float, int] | None = None  # (time, estimated) at the previous line
    _span: tuple[float, float] | None = None  # when the first and the last samples were estimated

    def record(self, latency_s: float) -> None:
        """Keep one latency (seconds) in the window, and when the sample was estimated."""
        now = time.perf_counter()
        self._span = (self._span[0] if self._span else now, now)
        self._latency[self._cursor % LATENCY_WINDOW] = latency_s
        self._cursor += 1

    def latencies(self) -> Vector:
        """The latencies in the window [s]."""
        kept: Vector = self._latency[: min(self._cursor, LATENCY_WINDOW)].copy()
        return kept

    def line(self, final: bool = False) -> str:
        """One line: rate, latency percentiles, CPU per sample, the counts.

        The rate is over the time since the previous line (``final``: from the first to the last sample).
        """
        now = time.perf_counter()
        before, done = self._since or (self.started, 0)
        self._since = (now, self.estimated)
        rate = (self.estimated - done) / max(now - before, 1e-9)
        if final:
            first, last = self._span or (now, now)
            rate = (self.estimated - 1) / (last - first) if last > first else 0.0
        kept = self.latencies()
        if kept.size:
            p50, p99 = np.percentile(kept, [50, 99]) * 1e3
            latency = f"latency p50 {p50:.3f} ms, p99 {p99:.3f} ms, max {kept.max() * 1e3:.3f} ms"
        else:
            latency = "latency -"
        cpu = (time.process_time() - self.cpu_started) / max(self.estimated, 1) * 1e6
        return (
            f"{rate:.1f} samples/s, {latency}, CPU {cpu:.0f} us/sample; "
            f"estimated {self.estimated}, late {self.late}, repeated {self.repeated}, overflow {self.overflow}, "
            f"refused {self.refused}, resets {self.resets}, gaps {self.gaps}, short {self.short}, held {self.held}, "
            f"events {self.events}"
        )


class LiveEstimator:
    """The observer of a joint-state stream, one message at a time (rules in the module docstring).

    Args:
        robot: The robot.
        gain: The observer gain (as :func:`nldob.estimate_log`'s; ``None`` for the gainless observers).
        step: The stream's nominal step [s] (``1/rate``; ``nldob estimate`` takes a log's median step): the
            observer's ``dt``; each step still takes the real difference of the stamps.
        publish_effort: Publishes ``/external_effort`` payloads.
        observer: The observer's name.
        discretization: Its discretization (``None``: its default).
        options: What the higher-order, Kalman and sliding-mode observers need.
        friction: A friction model or its YAML path (its offsets are removed from the effort).
        frame: A frame for the wrench (``None``: no wrench).
        publish_wrench: Publishes ``/external_wrench`` payloads (with ``frame``).
        topic: The joint-state topic, for messages.
        extra_joints: Joints the robot lacks: ``"ignore"`` (default, as bags) or ``"error"``.
        reset_after: A step or jump back longer than this resets the observer [s].
        report: Called with one line for each reported event (default: standard error).
        detector: A calibrated contact detector (:func:`nldob.contact.saved.load_calibration`) run on every
            sample, its events published as JSON by ``publish_events``.
        publish_events: Publishes ``/contact_events`` payloads (``std_msgs/msg/String``).
    """

    def __init__(
        self,
        robot: RobotModel,
        gain: float | None,
        step: float,
        publish_effort: Publish,
        observer: ObserverName = "ndob",
        discretization: Discretization | None = None,
        options: ObserverOptions | None = None,
        friction: FrictionModel | str | os.PathLike[str] | None = None,
        frame: str | None = None,
        publish_wrench: Publish | None = None,
        topic: str = DEFAULT_JOINT_STATES,
        extra_joints: ExtraJoints = "ignore",
        reset_after: float = RESET_AFTER,
        report: Callable[[str], None] | None = None,
        detector: ContactDetector | None = None,
        publish_events: Publish | None = None,
    ) -> None:
        """Build the observer; the first sample starts it."""
        if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
            raise LogFormatError(f"nominal step {step!r} s is not positive (the stream's rate is 1/step)")
        self.robot, self.topic, self.extra_joints = robot, topic, extra_joints
        self.reset_after_ns = int(reset_after * 1e9)
        self.frame = frame
        self._wrench = None if frame is None else FrameWrench(robot, frame)  # checks the frame
        model = load_friction(friction) if isinstance(friction, (str, os.PathLike)) else friction
        if model is not None:
            model.apply(robot)
        self.offsets = None if model is None else model.offsets(robot)
        self.observer = make_observer(robot, gain, float(step), observer, discretization, options=options)
        self._nominal_ns = step * 1e9
        self._publish_effort, self._publish_wrench = publish_effort, publish_wrench
        self._encoder = wire.EffortEncoder(robot.dof_names)
        self._report = report or (lambda line: print(f"nldob live: {line}", file=sys.stderr))
        self._reported: set[str] = set()
        self._seen: list[str] = []
        self._merger: JointStateMerger | None = None
        self._first_ns: int | None = None  # the first stamp, while the joints are not all mapped
        self._waiting: list[wire.JointState] = []  # the messages of that stamp, merged once they are
        #: Whole messages in one order skip the merger: (their names, the robot's columns or None, the name set).
        self._direct: tuple[tuple[str, ...], np.ndarray | None, frozenset[str]] | None = None
        self._last_ns: int | None = None  # the stamp of the last estimated sample
        self._names: frozenset[str] | None = None  # the names of the last estimated sample's messages
        self._stamp_names: set[str] = set()
        self._pending_ns: int | None = None
        self._handled_ns: int | None = None  # the stamp of the last sample estimated or refused
        self.stats = Stats()
        self.detector, self._publish_events = detector, publish_events
        if detector is not None:
            detector.reset()
        #: The detector takes the estimate as its residual when its observer is built as the estimate's.
        self.shared = detector is not None and detector.shares(self.observer)
        self._event: dict[str, Any] | None = None  # the event on, as nldob events' columns
        self._above_since: float | None = None  # when some joint last went above its threshold

    # ---------------------------------------------------------------------------------------------- messages

    def take(self, payload: bytes, received_ns: int = 0) -> None:
        """Take one JointState payload; estimate and publish the sample it completes, if any."""
        self.stats.received += 1
        try:
            message = wire.decode_joint_state(payload, f"a message of {self.topic}")
        except LogFormatError as error:
            self._refuse("decode", str(error))
            return
        stamp = message.stamp_ns
        if self._last_ns is not None and stamp <= self._last_ns:
            if stamp == self._last_ns:
                self.stats.repeated += 1
                return
            if self._last_ns - stamp <= self.reset_after_ns:
                self.stats.late += 1
                return
            self._restart(f"the stamps jumped back {(self._last_ns - stamp) * 1e-9:.3f} s: observer reset")
            self._merger = self._handled_ns = self._pending_ns = self._direct = None  # the samples start again
        if self._merger is None:
            if self._mapped(message) is None:
                if self._waiting and self._waiting[0].stamp_ns != stamp:
                    self._waiting.clear()
                self._waiting.append(message)  # this stamp's other messages may complete the joints
                return
            for earlier in self._waiting:
                self._merge(earlier)
            self._waiting.clear()
        direct = self._direct
        if direct is not None:
            names, index, name_set = direct
            n = len(names)
            if (message.name is names or message.name == names) and (
                len(message.position) == len(message.velocity) == len(message.effort) == n
            ):
                if index is None:
                    self._estimate(stamp, message.position, message.velocity, message.effort, name_set, True)
                else:
                    self._estimate(
                        stamp, message.position[index], message.velocity[index], message.effort[index], name_set, True
                    )
                return
            self._direct = None  # the first message that is not whole: the merger from here on
        self._merge(message)

    def _merge(self, message: wire.JointState) -> None:
        """Push a message into the merger; estimate the samples it closes or completes."""
        merger, stamp = self._merger, message.stamp_ns
        if merger is None:  # pragma: no cover - _mapped sets it
            return
        before = frozenset(self._stamp_names)  # the names of the stamp a new stamp closes
        if stamp != self._pending_ns:
            self._stamp_names = set()
            self._pending_ns = stamp
        self._stamp_names.update(message.name)
        try:
            closed = merger.push(
                {
                    "number": self.stats.received,
                    "stamp": stamp,
                    "name": message.name,
                    "position": message.position,
                    "velocity": message.velocity,
                    "effort": message.effort,
                }
            )
        except LogFormatError as error:
            self._refuse("conflict", str(error))
            return
        if closed is not None and (self._handled_ns is None or closed[0] > self._handled_ns):
            self.stats.held += 1  # a stamp some joint never came for: estimated with the held values, as offline
            self._estimate(closed[0], closed[1], closed[2], closed[3], before)
        if merger.complete:
            sample = merger.close()
            if sample is not None:
                self._estimate(sample[0], sample[1], sample[2], sample[3], frozenset(self._stamp_names))

    def _mapped(self, message: wire.JointState) -> JointStateMerger | None:
        """The merger, once the names seen so far map every joint of the robot (else ``None``, reported once).

        When this message alone carries every joint with its three fields, the direct path starts.
        """
        names = message.name
        self._seen += [name for name in names if name not in self._seen]
        try:
            select_joints(
                self._seen, self.robot.dof_names, self.topic, self.robot.name, self.extra_joints, "JointState entry"
            )
        except LogFormatError as error:
            if self._first_ns is None:
                self._first_ns = message.stamp_ns
            if message.stamp_ns != self._first_ns or not set(self.robot.dof_names) & set(self._seen):
                self._refuse("mapping", f"{error}; waiting for messages that complete the robot's joints")
            return None  # the first stamp's other messages may bring the rest: wait for them in silence
        self._merger = JointStateMerger(self.robot.dof_names, self.topic, self.topic)
        wanted = self.robot.dof_names
        if set(wanted) <= set(names) and len(message.position) == len(message.velocity) == len(message.effort):
            index = [names.index(name) for name in wanted]
            identity = index == list(range(len(names)))
            self._direct = (names, None if identity else np.array(index), frozenset(names))
        return self._merger

    # ---------------------------------------------------------------------------------------------- samples

    def _estimate(
        self, stamp: int, q: Vector, v: Vector, tau: Vector, names: frozenset[str], whole: bool = False
    ) -> None:
        """Estimate one sample; ``whole``: from one message with every field (no joint left without a value)."""
        self._handled_ns = stamp
        missing = (
            []
            if whole
            else [
                f"{kind} for joint {self.robot.dof_names[int(np.flatnonzero(np.isnan(values))[0])]!r}"
                for kind, values in (("velocity", v), ("effort", tau))
                if np.isnan(values).any()
            ]
        )
        if missing:
            self._refuse(
                "missing",
                f"sample at {stamp} ns of {self.topic} has no {missing[0]}: nldob live needs measured velocities "
                "and the applied effort in every sample",
            )
            return
        if self._names is not None and names != self._names:
            self._restart(f"the joint set changed from {sorted(self._names)} to {sorted(names)}: observer reset")
        elif self._last_ns is not None and stamp - self._last_ns > self.reset_after_ns:
            self._restart(f"no sample for {(stamp - self._last_ns) * 1e-9:.3f} s: observer reset")
        dt = None if self._last_ns is None else (stamp - self._last_ns) * 1e-9
        if dt is not None and dt * 1e9 > 1.5 * self._nominal_ns:
            self.stats.gaps += 1
        elif dt is not None and dt * 1e9 < 0.5 * self._nominal_ns:
            self.stats.short += 1
            self._note(
                "short",
                f"a step of {dt * 1e3:.3f} ms at {stamp} ns, under half the nominal {self._nominal_ns * 1e-6:g} ms: "
                "stamps bunched like send times, taken as the samples' times (the estimate and the events follow "
                "them; stamp samples when they are measured)",
            )
        effort = tau if self.offsets is None else tau - self.offsets
        try:
            estimate = self.observer.update(q, v, effort, dt)
        except NldobError as error:
            self._refuse("observer", f"sample at {stamp} ns refused: {error}")
            return
        self._last_ns, self._names = stamp, names
        self._publish_effort(self._encoder.encode(stamp, effort=estimate), stamp)
        if self._wrench is not None and self._publish_wrench is not None:
            self._send_wrench(stamp, q, estimate)
        if self.detector is not None:
            self._detect(stamp * 1e-9, q, v, effort, dt, estimate if self.shared else None)
        self.stats.estimated += 1
        self.stats.record(time.time_ns() * 1e-9 - stamp * 1e-9)

    def _send_wrench(self, stamp: int, q: Vector, estimate: Vector) -> None:
        r"""Publish the wrench at the frame in the frame's own axes (as ``nldob estimate``'s ROS outputs).

        :class:`~nldob.wrench.FrameWrench` is the solve :func:`~nldob.wrench.contact_wrench_result` makes of each
        row of a log; the rotation :math:`(R_{wf}^\top f, R_{wf}^\top m)` is
        :func:`nldob.io.ros_output.in_frame_axes`' on one row.
        """
        solver, frame = self._wrench, self.frame
        if solver is None or frame is None or self._publish_wrench is None:
            return
        wrench, _, rotation, _ = solver.solve(self.robot.configuration(q), estimate)
        if not np.isfinite(wrench).all():
            self._refuse("wrench", f"the wrench of the sample at {stamp} ns is not finite: not published")
            return
        axes = np.einsum("ji,kj->ki", rotation, wrench.reshape(2, 3)).reshape(6)
        self._publish_wrench(wire.encode_wrench_stamped(stamp, frame, axes), stamp)

    def _detect(
        self, t: float, q: Vector, v: Vector, effort: Vector, dt: float | None, residual: Vector | None
    ) -> None:
        """Step the detector (on the estimate, when shared); publish an event when declared and when it ends."""
        if self.detector is None:
            return
        state = self.detector.update(q, v, effort, dt, residual)
        ratio = np.abs(state.residual) / state.threshold
        worst = float(ratio.max())
        event = self._event
        if not state.active:
            if event is not None:
                self._end_event()
            self._above_since = (self._above_since or t) if worst > 1.0 else None
            return
        if event is None:
            event = self._event = {"start": self._above_since or t, "detected": t, "kind": state.kind, "peak": -1.0}
            event["link"] = state.link
        event["end"] = t
        if state.kind == "collision":
            event["kind"] = "collision"
        if worst > event["peak"]:
            flagged = tuple(name for name, on in zip(self.robot.dof_names, state.flags, strict=True) if on)
            event.update(peak=worst, peak_time=t, q=np.array(q), residual=state.residual.copy(), joints=flagged)
            event["link"] = state.link or event["link"]
            tree = self.detector.tree  # the links that can explain the flagged joints, the isolated one first
            listed = tuple(tree.links[j] for j in tree.candidates(state.flags))
            event["candidates"] = listed or event.get("candidates", ())
        if "declared" not in event:
            event["declared"] = True
            self._send_event("declared")

    def _end_event(self) -> None:
        self._send_event("ended")
        self._event = None

    def _send_event(self, phase: str) -> None:
        event = self._event
        if event is None or self._publish_events is None:
            return
        force = np.zeros(3)
        if event["link"] is not None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                force = np.asarray(contact_wrench(self.robot, event["q"], event["residual"], event["link"]))[:3]
        record = ContactEvent(
            event["start"],
            event["end"],
            event["kind"],
            event["link"] or "",
            event["peak_time"],
            float(np.linalg.norm(force)),
            force,
            None,
            event["detected"],
            event["joints"],
            candidates=event["candidates"],
        ).as_dict()
        if phase == "declared":
            record["end"] = None
        record["phase"] = phase
        self.stats.events += phase == "ended"
        stamp = round(event["end" if phase == "ended" else "detected"] * 1e9)
        self._publish_events(wire.encode_string(json.dumps(record)), stamp)

    def _restart(self, why: str) -> None:
        """Reset the observer (the next sample is sample 0) and report why."""
        self.observer.reset()
        if self.detector is not None:
            if self._event is not None:
                self._end_event()
            self.detector.reset()
            self._above_since = None
        self._last_ns = self._names = None
        self.stats.resets += 1
        self._report(why)

    def _refuse(self, kind: str, why: str) -> None:
        self.stats.refused += 1
        self._note(kind, why)

    def _note(self, kind: str, why: str) -> None:
        """Report ``why`` the first time for ``kind``."""
        if kind not in self._reported:
            self._reported.add(kind)
            self._report(why + " (reported once; counted in the statistics)")


def run(
    transport: Transport,
    make: Callable[[Publish, Publish, Publish], LiveEstimator],
    joint_states: str = DEFAULT_JOINT_STATES,
    stop: threading.Event | None = None,
    capacity: int = 1024,
    stats_every: float | None = None,
    duration: float | None = None,
) -> LiveEstimator:
    """Run a live estimator on ``transport`` until ``stop`` is set (or ``duration`` seconds pass).

    Deliveries go into a queue of ``capacity`` messages that drops its oldest when full; the estimator
    takes them in this thread.

    Args:
        transport: Where the joint states come from and the estimates go.
        make: Builds the estimator from the effort, wrench and events publishers.
        joint_states: The joint-state topic.
        stop: Set to stop (``None``: run for ``duration``, or until interrupted).
        capacity: The input queue's length.
        stats_every: Print :meth:`Stats.line` every so many seconds (``None``: never).
        duration: Stop after this long [s].

    Returns:
        The estimator, its statistics complete.
    """
    estimator = make(
        transport.publisher(EFFORT_TOPIC, wire.JOINT_STATE),
        transport.publisher(WRENCH_TOPIC, wire.WRENCH_STAMPED),
        transport.publisher(EVENTS_TOPIC, wire.STRING),
    )
    queue: deque[tuple[bytes, int]] = deque(maxlen=capacity)
    ready = threading.Event()

    def deliver(payload: bytes, received_ns: int) -> None:
        if len(queue) == capacity:
            estimator.stats.overflow += 1
        queue.append((payload, received_ns))
        ready.set()

    transport.subscribe(joint_states, wire.JOINT_STATE, deliver)
    stop = stop or threading.Event()
    end = math.inf if duration is None else time.perf_counter() + duration
    shown = time.perf_counter()
    try:
        while not stop.is_set() and time.perf_counter() < end:
            ready.wait(0.05)
            ready.clear()
            while queue:
                estimator.take(*queue.popleft())
            if stats_every is not None and time.perf_counter() - shown >= stats_every:
                shown = time.perf_counter()
                print(estimator.stats.line(), flush=True)
    except KeyboardInterrupt:  # ^C ends a run that has no duration
        pass
    return estimator
