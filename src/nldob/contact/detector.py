r"""The contact detector: calibrate on contact-free logs, then find events in a log or sample by sample.

The pipeline of Haddadin et al. 2017 on the observers' residual :math:`r`
(the external-torque estimate):

1. *Detection.* Thresholds per joint that grow with the motion,
   :math:`T_j = a_j + b_j|\bar v_j| + c_j|\bar a_j|`
   (:mod:`~nldob.contact.thresholds`, :mod:`~nldob.contact.features`),
   scaled for a stated false-alarm rate (:mod:`~nldob.contact.calibration`);
   hysteresis and a minimum duration decide when an event starts and ends,
   a multiple of the threshold or a force makes it a collision
   (:mod:`~nldob.contact.trigger`).
2. *Isolation.* The links that can explain the joints above threshold
   (:mod:`~nldob.contact.isolation`). At an event's peak, only the joints
   above :data:`ISOLATION_FACTOR` times their threshold restrict the
   candidates (if any joint is): a push shakes the robot, and with an
   imperfect model the joints beyond the pushed link see an inertial
   residual :math:`\Delta D(q)\ddot q` of a few thresholds during the impact
   (on a UR5 model with 5 % mass errors, see docs/contact-events.md), which
   would exclude the pushed link. The geometry then decides among the
   candidates, weighing each joint by its threshold.
3. *Localization and identification.* The point on those links' collision
   surfaces and the force that best explain the residual at the event's peak
   (:mod:`~nldob.contact.localization`): every link from the most distal
   significant joint's on is fitted; the event lists the links whose fits
   explain the torques equally well (``candidates``) and gives a point only
   where their points agree (``point_status``).

:meth:`ContactDetector.events` runs 1–3 over a log; :meth:`ContactDetector.update`
runs 1–2 sample by sample for a control loop (the link is the isolated one,
without the geometry), declaring the same events at the same samples when
given the log's time steps. Both use the observer of
:func:`nldob.estimate_log` and the robot's friction as it is set.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from nldob import _checks
from nldob.bandwidth import observer_gain
from nldob.contact.calibration import RateFit, calibration_pieces, choose_scale, held_ratio
from nldob.contact.event import ContactEvent, ContactState
from nldob.contact.features import MotionFilter, motion_features
from nldob.contact.geometry import CollisionGeometry
from nldob.contact.isolation import KinematicTree
from nldob.contact.localization import Localizer
from nldob.contact.thresholds import Thresholds, quantile_shape
from nldob.contact.trigger import Episode, Rules, Trigger, episodes
from nldob.estimation import estimate_log
from nldob.exceptions import InvalidParameterError, LogWarning, SingularityWarning
from nldob.io import JointLog, read_log
from nldob.model import RobotModel
from nldob.observers import registry
from nldob.observers.base import Observer
from nldob.typing import BandwidthDirection, Discretization, Matrix, ObserverName, Vector
from nldob.wrench import contact_wrench

#: ``progress(step, done, total)`` of :meth:`ContactDetector.calibrate`, one step after the other.
CalibrationProgress = Callable[[str, int, int], None]
#: The observers the detector runs: those whose spec says so (:data:`nldob.observers.registry.OBSERVERS`).
CONTACT_OBSERVERS: tuple[ObserverName, ...] = registry.CONTACT_OBSERVERS  # type: ignore[assignment]

#: A calibration part this many times above the other parts' thresholds (held for the minimum duration) is said.
CALIBRATION_CONTACT = 3.0
#: Default false-alarm rate, events per minute of contact-free motion like the calibration's.
FALSE_ALARM_RATE = 0.1
#: Default quantile of the threshold shape.
QUANTILE = 0.99
#: Default minimum duration of an event (s).
MIN_DURATION = 0.01
#: Default release fraction of the hysteresis.
RELEASE = 0.5
#: Default release time (s): a flag clears after this long at or below its threshold.
RELEASE_TIME = 0.1
#: Default collision level, a multiple of the contact threshold.
COLLISION_FACTOR = 3.0
#: Ratio to the threshold above which a joint's residual restricts the candidate links (see the module docstring).
ISOLATION_FACTOR = 3.0
#: Observer time constants after a reset (the start of a log) during which no event starts and the fit is not made.
SETTLE_TIME_CONSTANTS = 5.0


def contact_gain(
    robot: RobotModel,
    observer: ObserverName,
    gain: float | None,
    bandwidth: float | None,
    dt: float,
    direction: BandwidthDirection = "slowest",
) -> tuple[float, float]:
    r"""The observer gain and its slowest cut-off (Hz) from exactly one of ``gain`` and ``bandwidth``.

    :func:`nldob.bandwidth.observer_gain` computes both (the NDOB's gain for a bandwidth is
    :func:`nldob.gain_for_bandwidth`'s for ``direction``, by default the slowest; the momentum
    observer's K is 2 pi f in every direction). The detector runs the NDOB or the momentum observer.
    """
    _checks.choice("observer", observer, CONTACT_OBSERVERS)
    setting = observer_gain(robot, observer, bandwidth, dt, gain=gain, direction=direction)
    return setting.gain, setting.range_hz[0]


def make_rules(dt: float, min_duration: float, release: float, release_time: float, collision_factor: float) -> Rules:
    """The event rules at a sample period ``dt``: durations in seconds rounded to whole samples (at least one)."""
    duration = _checks.positive("min_duration", min_duration)
    hold = _checks.positive("release_time", release_time)
    return Rules(max(1, round(duration / dt)), release, max(1, round(hold / dt)), collision_factor)


def settle_samples(bandwidth_hz: float, dt: float) -> int:
    r"""Samples in :data:`SETTLE_TIME_CONSTANTS` observer time constants :math:`1/(2\pi f)` (no event starts then)."""
    return math.ceil(SETTLE_TIME_CONSTANTS / (2.0 * math.pi * bandwidth_hz) / dt)


def settled(ratio: Matrix, samples: int) -> Matrix:
    """The ratios with the first ``samples`` rows (the observer settling after its reset) set to zero."""
    out = np.array(ratio, dtype=np.float64)
    out[:samples] = 0.0
    return out


def log_terms(
    log: JointLog,
    robot: RobotModel,
    gain: float,
    observer: ObserverName,
    discretization: Discretization | None,
    cutoff_hz: float,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[Matrix, Matrix, Matrix]:
    """Residual (:func:`nldob.estimate_log`), filtered speed and acceleration of a log, each (N, nv).

    ``progress(samples done, samples)`` is called as the observer goes through the log.
    """
    residual = estimate_log(log, robot, gain, observer, discretization, progress=progress).external_effort
    speed, acceleration = motion_features(log.t, log.velocity, cutoff_hz)
    return residual, speed, acceleration


class ContactDetector:
    """Contact and collision events from an observer's residual (see the module docstring).

    Build one with :meth:`calibrate`; the constructor takes thresholds already known.

    Args:
        robot: The robot.
        thresholds: Contact thresholds per joint (scale included).
        gain: Observer gain.
        dt: Nominal sample period (s) of the live :meth:`update`.
        observer: ``"ndob"`` or ``"momentum"``.
        discretization: The observer's discretization (``None``: its default).
        feature_cutoff_hz: Cut-off of the motion features' low-pass (the observer's bandwidth).
        min_duration: Minimum duration of an event (s); rounded to whole samples of ``dt``, at least one.
        release: Release fraction of the hysteresis, in (0, 1).
        release_time: A joint's flag clears after this long at or below its threshold (s).
        collision_factor: Collision level as a multiple (> 1) of the contact threshold.
        collision_force: Collision level as a force (N) instead, if given.
        geometry: Localize on the URDF's collision geometry (``True``), a loaded
            :class:`~nldob.contact.geometry.CollisionGeometry`, or lines of action only (``False``).
        calibration: How the thresholds were scaled (set by :meth:`calibrate`).
    """

    def __init__(
        self,
        robot: RobotModel,
        thresholds: Thresholds,
        gain: float,
        dt: float,
        observer: ObserverName = "ndob",
        discretization: Discretization | None = None,
        feature_cutoff_hz: float | None = None,
        min_duration: float = MIN_DURATION,
        release: float = RELEASE,
        release_time: float = RELEASE_TIME,
        collision_factor: float = COLLISION_FACTOR,
        collision_force: float | None = None,
        geometry: bool | CollisionGeometry = True,
        calibration: RateFit | None = None,
    ) -> None:
        """Check the settings and build the live pipeline."""
        if not isinstance(robot, RobotModel):
            raise TypeError(f"robot must be a RobotModel from nldob.load_robot, got {type(robot).__name__}")
        if tuple(thresholds.joint_names) != tuple(robot.dof_names):
            raise InvalidParameterError(
                f"thresholds are for {thresholds.joint_names}, not {robot.name}'s {robot.dof_names}"
            )
        self.robot = robot
        self.thresholds = thresholds
        self.observer: ObserverName = _checks.choice("observer", observer, CONTACT_OBSERVERS)  # type: ignore[assignment]
        self.gain = _checks.positive("gain", gain)
        self.dt = _checks.positive("dt", dt)
        self.discretization = discretization
        self.bandwidth_hz = contact_gain(robot, observer, self.gain, None, self.dt)[1]
        self.feature_cutoff_hz = (
            self.bandwidth_hz if feature_cutoff_hz is None else _checks.positive("feature_cutoff_hz", feature_cutoff_hz)
        )
        self.settle_samples = settle_samples(self.bandwidth_hz, self.dt)
        self.min_duration = _checks.positive("min_duration", min_duration)
        self.rules = make_rules(self.dt, min_duration, release, release_time, collision_factor)
        self.collision_force = None if collision_force is None else _checks.positive("collision_force", collision_force)
        self.calibration = calibration
        if geometry is True:
            geometry = CollisionGeometry(robot)
        self.geometry = geometry if isinstance(geometry, CollisionGeometry) else None
        self.tree = KinematicTree(robot)
        self._localizer = Localizer(robot, self.geometry)
        self._observer = registry.make_observer(
            robot, self.observer, self.dt, gain=self.gain, discretization=discretization
        )
        self._motion = MotionFilter(robot.nv, self.feature_cutoff_hz, self.dt)
        self._trigger = Trigger(robot.nv, self.rules)
        self._forced_collision = False
        self._zeros = np.zeros(robot.nv)

    def __repr__(self) -> str:
        """Robot, observer and rules."""
        return (
            f"ContactDetector({self.robot.name!r}, observer={self.observer!r}, gain={self.gain:.4g}, "
            f"min_duration={self.min_duration:g}, rules={self.rules}"
            + (f", collision_force={self.collision_force:g}" if self.collision_force is not None else "")
            + ")"
        )

    # ------------------------------------------------------------ calibration
    @classmethod
    def calibrate(
        cls,
        robot: RobotModel,
        free_logs: Sequence[JointLog | str | os.PathLike[str]],
        gain: float | None = None,
        bandwidth: float | None = None,
        observer: ObserverName = "ndob",
        discretization: Discretization | None = None,
        false_alarm_rate: float = FALSE_ALARM_RATE,
        quantile: float = QUANTILE,
        min_duration: float = MIN_DURATION,
        release: float = RELEASE,
        release_time: float = RELEASE_TIME,
        collision_factor: float = COLLISION_FACTOR,
        collision_force: float | None = None,
        feature_cutoff_hz: float | None = None,
        geometry: bool | CollisionGeometry = True,
        progress: CalibrationProgress | None = None,
        bandwidth_direction: BandwidthDirection = "slowest",
    ) -> ContactDetector:
        """Fit the thresholds on contact-free logs for a false-alarm rate.

        Args:
            robot: The robot.
            free_logs: Contact-free logs of the motion to be monitored: :class:`~nldob.JointLog`
                aligned to the robot, or paths read with :func:`nldob.read_log`.
            gain: Observer gain (NDOB c, momentum K); or give ``bandwidth``.
            bandwidth: Observer bandwidth in Hz (:func:`observer_gain`).
            observer: ``"ndob"`` or ``"momentum"``.
            discretization: The observer's discretization (``None``: its default).
            false_alarm_rate: Expected false events per minute of motion like the calibration logs'.
            quantile: Quantile of the threshold shape (:mod:`~nldob.contact.thresholds`).
            min_duration: Minimum duration of an event (s).
            release: Release fraction of the hysteresis.
            release_time: A joint's flag clears after this long at or below its threshold (s).
            collision_factor: Collision level as a multiple of the contact threshold.
            collision_force: Collision level as a force (N) instead.
            feature_cutoff_hz: Cut-off of the motion features (default: the observer's bandwidth).
            geometry: See the class.
            progress: Called with ``(step, done, total)`` as the calibration goes: ``"residuals"`` in
                samples (the observer over every log), ``"threshold fits"`` (one quantile regression per
                joint for the shape and per part held against the others), ``"false-alarm scale"`` (0, then 1).
            bandwidth_direction: ``"ndob"`` with ``bandwidth``: the direction of D(q) whose cut-off it sets
                (:func:`nldob.gain_for_bandwidth`: ``"slowest"``, ``"fastest"`` or ``"neutral"``).

        Raises:
            InvalidParameterError: Bad settings, no logs, or logs too short or too quiet to calibrate.
            LogFormatError: A log that is not the robot's.
        """
        rate = float(false_alarm_rate)
        if not math.isfinite(rate) or rate <= 0.0:  # checked again by choose_scale; here before the long part
            raise InvalidParameterError(
                f"the false-alarm rate must be a positive number of events per minute, got {false_alarm_rate!r}"
            )
        _checks.choice("observer", observer, CONTACT_OBSERVERS)
        logs = [read_log(log, robot) if isinstance(log, str | os.PathLike) else log for log in free_logs]
        if not logs:
            raise InvalidParameterError("calibrate needs at least one contact-free log")
        for log in logs:
            if not isinstance(log, JointLog):
                raise TypeError(f"free_logs must hold JointLogs or paths, got {type(log).__name__}")
        steps = np.concatenate([log.steps for log in logs])
        if steps.size == 0:
            raise InvalidParameterError("the calibration logs have a single sample each: nothing to calibrate on")
        dt = float(np.median(steps))
        gain_value, hz = contact_gain(robot, observer, gain, bandwidth, dt, bandwidth_direction)
        cutoff = hz if feature_cutoff_hz is None else _checks.positive("feature_cutoff_hz", feature_cutoff_hz)
        rules = make_rules(dt, min_duration, release, release_time, collision_factor)
        if not 0.0 < float(quantile) < 1.0:
            raise InvalidParameterError(f"quantile must be in (0, 1), got {quantile!r}")
        settle = settle_samples(hz, dt)
        report: CalibrationProgress = progress if progress is not None else lambda step, done, total: None
        starts = np.cumsum([0, *(len(log.t) for log in logs)]).tolist()
        samples = starts[-1]

        def residuals_of(start: int) -> Callable[[int, int], None]:
            return lambda done, _: report("residuals", start + done, samples)

        terms = [
            log_terms(log, robot, gain_value, observer, discretization, cutoff, residuals_of(start))
            for log, start in zip(logs, starts, strict=False)
        ]
        report("residuals", samples, samples)
        residuals, speeds, accelerations = terms_by_kind = [list(x) for x in zip(*terms, strict=True)]
        R, S, A = (np.concatenate([x[settle:] for x in series]) for series in (residuals, speeds, accelerations))
        if len(R) < 10:
            raise InvalidParameterError(
                f"the calibration logs are shorter than the observer's settling time ({settle * dt:.3g} s)"
            )

        pieces = calibration_pieces([len(log.t) for log in logs], settle)
        fits = robot.nv * (1 + len(pieces))
        fitted = 0

        def shape_of(R: Matrix, S: Matrix, A: Matrix) -> Thresholds:
            nonlocal fitted
            coefficients = []
            for j, name in enumerate(robot.dof_names):
                report("threshold fits", fitted, fits)
                try:
                    coefficients.append(quantile_shape(R[:, j], S[:, j], A[:, j], quantile))
                except InvalidParameterError as error:
                    raise InvalidParameterError(f"joint {name!r}: {error}") from error
                fitted += 1
            a, b, c = (np.array(column) for column in zip(*coefficients, strict=True))
            return Thresholds(tuple(robot.dof_names), a, b, c)

        shape = shape_of(R, S, A)
        # Each part against the shape of the others: a contact in one stands out there, not in the joint fit.
        held = [np.zeros(len(log.t)) for log in logs]
        for k, lo, hi, training in pieces:
            R_, S_, A_ = (np.concatenate([x[i][a:b] for i, a, b in training]) for x in terms_by_kind)
            ratio = settled(np.abs(residuals[k]) / shape_of(R_, S_, A_).level(speeds[k], accelerations[k]), settle)
            held[k][lo:hi] = held_ratio(ratio, rules)[lo:hi]
        for log, part in zip(logs, held, strict=True):
            above = np.flatnonzero(part >= CALIBRATION_CONTACT)
            if above.size:
                first = max(0, int(above[0]) - rules.min_samples + 1)  # held: the n samples up to it are above
                warnings.warn(
                    f"{log.source}: a calibration log holding {part.max():.3g} times the thresholds of "
                    f"{'the other logs' if len(logs) > 1 else 'the rest of the log'} from t = {log.t[first]:.3f} "
                    f"to {log.t[above[-1]]:.3f} s: if it is a contact, calibrating on it raises every threshold "
                    "and masks such contacts; calibrate on contact-free logs",
                    LogWarning,
                    stacklevel=2,
                )
        ratios = [
            settled(np.abs(r) / shape.level(s, acc), settle)
            for r, s, acc in zip(residuals, speeds, accelerations, strict=True)
        ]
        minutes = sum(float(log.t[-1] - log.t[0]) for log in logs) / 60.0
        report("threshold fits", fits, fits)
        report("false-alarm scale", 0, 1)
        fit = choose_scale(ratios, minutes, false_alarm_rate, rules)
        report("false-alarm scale", 1, 1)
        return cls(
            robot,
            shape.scaled(fit.scale),
            gain_value,
            dt,
            observer,
            discretization,
            cutoff,
            min_duration,
            release,
            release_time,
            collision_factor,
            collision_force,
            geometry,
            fit,
        )

    # ------------------------------------------------------------------ logs
    def ratios(self, log: JointLog) -> tuple[Matrix, Matrix, Matrix]:
        """Residual r, thresholds T and ratios ``|r| / T`` over a log, each (N, nv)."""
        residual, speed, acceleration = log_terms(
            log, self.robot, self.gain, self.observer, self.discretization, self.feature_cutoff_hz
        )
        threshold = self.thresholds.level(speed, acceleration)
        return residual, threshold, settled(np.abs(residual) / threshold, self.settle_samples)

    def events(
        self, log: JointLog | str | os.PathLike[str], residuals: tuple[Matrix, Matrix] | None = None
    ) -> list[ContactEvent]:
        """The contact events of a log, localized at their peaks.

        Args:
            log: A :class:`~nldob.JointLog` aligned to the robot, or a path read with :func:`nldob.read_log`.
            residuals: ``(residual, threshold)`` of this log from :meth:`ratios`, to avoid running the
                observer twice (e.g. to plot them too).
        """
        data = read_log(log, self.robot) if isinstance(log, str | os.PathLike) else log
        if residuals is None:
            residual, threshold, ratio = self.ratios(data)
        else:
            residual, threshold = residuals
            ratio = settled(np.abs(residual) / threshold, self.settle_samples)
        found = episodes(ratio, self.rules)
        return [self._event(data, residual, threshold, ratio, episode) for episode in found]

    def peak(self, residual: Matrix, episode: Episode) -> int:
        r"""The event's sample with the largest residual in thresholds at rest, :math:`\sum_j (r_j/a_j)^2`.

        The thresholds at rest :math:`a_j` make the joints comparable without the time-varying motion terms,
        which would favour the first samples of a push (when the robot is still and the thresholds low)
        over the ones where the residual has caught up with the force.
        """
        window = residual[episode.start : episode.end + 1] / self.thresholds.offset
        return episode.start + int(np.argmax(np.einsum("kj,kj->k", window, window)))

    def _event(
        self, log: JointLog, residual: Matrix, threshold: Matrix, ratio: Matrix, episode: Episode
    ) -> ContactEvent:
        k = self.peak(residual, episode)
        significant = ratio[k] > 1.0
        strong = ratio[k] > ISOLATION_FACTOR
        # An event held on by its release rules may peak below every threshold: the joint nearest its own.
        nearest = significant if significant.any() else ratio[k] == ratio[k].max()
        q = self.robot.configuration(log.position[k])
        candidates = self.tree.candidates(strong if strong.any() else nearest)
        found = self._localizer.localize(q, residual[k], 1.0 / threshold[k], candidates)
        if found is None:
            link = self.tree.links[candidates[0]]
            force = np.asarray(contact_wrench(self.robot, q, residual[k], link))[:3]
            point, fit_residual, method = None, None, "none"
            listed, status, spread = tuple(self.tree.links[j] for j in candidates), "none", None
        else:
            link, force, point, fit_residual, method = (
                found.link,
                found.force,
                found.point,
                found.residual,
                found.method,
            )
            listed, status = found.candidates, found.point_status
            spread = found.spread if found.spread is not None and math.isfinite(found.spread) else None
        peak_force = float(np.linalg.norm(force))
        collision = episode.collision is not None or (
            self.collision_force is not None and peak_force >= self.collision_force
        )
        names = self.robot.dof_names
        return ContactEvent(
            start=float(log.t[episode.start]),
            end=float(log.t[episode.end]),
            kind="collision" if collision else "contact",
            link=link,
            peak_time=float(log.t[k]),
            peak_force=peak_force,
            force=np.array(force, dtype=np.float64),
            point=None if point is None else np.array(point, dtype=np.float64),
            detected=float(log.t[episode.detected]),
            joints=tuple(names[j] for j in np.flatnonzero(significant)),
            fit_residual=fit_residual,
            localization=method,
            candidates=listed,
            point_status=status,
            point_spread=spread,
        )

    # ------------------------------------------------------------------ live
    def reset(self) -> None:
        """Forget the past: the next :meth:`update` is the first sample."""
        self._observer.reset()
        self._motion.reset()
        self._trigger.reset()
        self._forced_collision = False

    def shares(self, observer: Observer) -> bool:
        """Whether ``observer`` is built as the detector's own (class, step, discretization, gain, velocity).

        Such an observer's estimate of a sample is the residual the detector's own observer would compute
        from the same inputs, bit for bit: pass it to :meth:`update` as ``residual`` and the detector runs no
        observer of its own.
        """
        own = self._observer
        return (
            type(observer) is type(own)
            and observer.robot is own.robot
            and observer.dt == own.dt
            and observer.discretization == own.discretization
            and getattr(observer, "velocity", None) == getattr(own, "velocity", None)
            and np.array_equal(getattr(observer, "gain", math.nan), getattr(own, "gain", math.nan))
        )

    def update(
        self, q: Any, v: Any, tau: Any = None, dt: float | None = None, residual: Vector | None = None
    ) -> ContactState:
        """Take one sample and return the detector's state (flags per joint, kind, isolated link).

        Args:
            q: Configuration (``nq``, or ``nv`` joint angles).
            v: Joint velocity (nv,).
            tau: Torque applied from this sample to the next; leave it out and call :meth:`apply` in a
                control loop whose torque depends on the state (as with the observers).
            dt: Time since the previous sample (``None``: the detector's ``dt``).
            residual: This sample's estimate from an observer the detector :meth:`shares` (the caller's,
                which took ``q``, ``v`` and ``tau`` checked): the detector's own observer is then not run
                (nor ``tau`` used), one observer and one residual for the estimate and the events.
        """
        if residual is None:
            residual = self._observer.update(q, v, tau, dt)  # checks q, v and tau
        velocity = v if type(v) is np.ndarray and v.dtype == np.float64 else self.robot.velocity(v)
        speed, acceleration = self._motion.update(velocity, dt)
        threshold = self.thresholds.level(speed, acceleration)
        trigger = self._trigger
        ratio = np.abs(residual) / threshold if trigger.sample >= self.settle_samples else self._zeros
        active = trigger.update(ratio)
        if not active:
            self._forced_collision = False
            return ContactState(False, None, None, trigger.flags, residual, threshold)
        joint = self.tree.isolated(trigger.flags)
        link = self.tree.links[joint] if joint is not None else None
        if self.collision_force is not None and not self._forced_collision and link is not None:
            with warnings.catch_warnings():  # near a singularity the damped wrench is what we want, every sample
                warnings.simplefilter("ignore", SingularityWarning)
                force = np.asarray(contact_wrench(self.robot, q, residual, link))[:3]
            self._forced_collision = float(np.linalg.norm(force)) >= self.collision_force
        kind = "collision" if trigger.collision or self._forced_collision else "contact"
        return ContactState(True, kind, link, trigger.flags, residual, threshold)

    def apply(self, tau: Any) -> None:
        """Record the torque actually applied since the last :meth:`update` (see the observers' ``apply``)."""
        self._observer.apply(tau)
