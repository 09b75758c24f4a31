"""``nldob events``: contact and collision events in a log, with thresholds calibrated on contact-free logs.

``nldob events LOG --robot SOURCE --calibrate FREE_LOG [FREE_LOG ...] (--gain C | --bandwidth HZ
[--bandwidth-direction slowest|fastest|neutral]) [--observer ndob|momentum] -o EVENTS.csv|.json [--plot PNG]
[--save-calibration FILE]`` calibrates a :class:`~nldob.contact.ContactDetector` on the contact-free logs, finds the
events of ``LOG`` (the same as :meth:`~nldob.contact.ContactDetector.events`)
and writes them (columns in :mod:`nldob.contact.event`); ``--save-calibration`` also saves the calibrated
detector (:mod:`nldob.contact.saved`) for ``nldob live --events FILE``. Library errors are
one line on standard error and exit code 2 (through ``nldob``'s ``main``);
the outputs are checked before the long part and written atomically.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from nldob.apps.console import one_line_warnings
from nldob.apps.gain_options import add_gain_arguments, bandwidth_direction
from nldob.apps.progress_bar import StageBar
from nldob.apps.vocabulary import (
    add_discretization,
    add_friction,
    add_log_reading,
    add_output,
    add_quiet,
    add_robot,
    extra_joints,
    robot_for_logs,
)
from nldob.exceptions import NldobError

if TYPE_CHECKING:
    from nldob.io.log import ExtraJoints

COMMAND = "events"


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``nldob events`` on the ``nldob`` command's subparsers."""
    from nldob.observers.registry import CONTACT_OBSERVERS

    parser: argparse.ArgumentParser = subparsers.add_parser(
        COMMAND, help="contact/collision events (start, end, link, force, point) with calibrated thresholds"
    )
    parser.add_argument("log", help="joint log to search: .csv, .npz, .bag, .db3, .mcap or a ROS 2 bag directory")
    add_robot(parser)
    parser.add_argument(
        "--calibrate", nargs="+", required=True, metavar="FREE_LOG", help="contact-free logs of the same kind of motion"
    )
    add_gain_arguments(parser, CONTACT_OBSERVERS)
    add_discretization(parser, CONTACT_OBSERVERS)
    add_friction(parser)
    parser.add_argument(
        "--false-alarm-rate",
        type=float,
        default=0.1,
        help="false events per minute of such motion (default: %(default)s)",
    )
    parser.add_argument("--min-duration", type=float, default=0.01, help="shortest event [s] (default: %(default)s)")
    parser.add_argument("--release", type=float, default=0.5, help="hysteresis: release below this fraction of T")
    parser.add_argument(
        "--release-time", type=float, default=0.1, help="or after this long at or below T [s] (default: %(default)s)"
    )
    parser.add_argument(
        "--collision-factor", type=float, default=3.0, help="collision level, a multiple of T (default: %(default)s)"
    )
    parser.add_argument("--collision-force", type=float, default=None, help="collision level as a force [N] instead")
    parser.add_argument("--no-geometry", action="store_true", help="localize on lines of action only (no meshes)")
    add_log_reading(parser)
    parser.add_argument("--plot", default=None, help="save a PNG of the torque traces with the events shaded")
    parser.add_argument(
        "--save-calibration",
        default=None,
        metavar="FILE",
        help="also save the calibrated detector (versioned JSON) for nldob live --events FILE",
    )
    add_output(parser, "output .csv or .json")
    add_quiet(parser)
    parser.set_defaults(func=run)
    return parser


def _point(values: Any) -> str:
    return "-" if values is None else "(" + ", ".join(f"{x:.3f}" for x in values) + ")"


def _where(event: Any) -> str:
    """The event's link, with the other candidates where the torques cannot tell them apart."""
    others = [link for link in event.candidates if link != event.link]
    return event.link if not others else f"{event.link} (or {', '.join(others)}: the torques cannot tell)"


def _located(event: Any) -> str:
    """The point, or why there is none where the candidates' points disagree."""
    if event.point_status == "open" and event.point_spread is not None:
        return f"point open (the candidates' points {event.point_spread:.3f} m apart)"
    return f"point {_point(event.point)} m"


def run(args: argparse.Namespace) -> int:
    """Calibrate, find the events, print a table, write the events (and the plot)."""
    from nldob.contact import ContactDetector, write_events
    from nldob.contact.event import event_format
    from nldob.friction import load_friction
    from nldob.io import read_log
    from nldob.plots import plot_format
    from nldob.units import gain_unit

    event_format(args.out)  # bad extensions fail before the long part
    if args.plot:
        plot_format(args.plot)
    extra: ExtraJoints | None = extra_joints(args)
    bar = StageBar(COMMAND, len(args.calibrate) + 4, quiet=args.quiet)
    try:
        with one_line_warnings(COMMAND), contextlib.closing(bar):
            robot = robot_for_logs(args, [*args.calibrate, args.log])
            free = []
            for path in args.calibrate:
                bar.begin(f"read {Path(path).name}")
                free.append(read_log(path, robot, topic=args.topic, extra_joints=extra, clock=args.clock))
            bar.begin(f"read {Path(args.log).name}")
            log = read_log(args.log, robot, topic=args.topic, extra_joints=extra, clock=args.clock)
            if args.friction is not None:  # as nldob estimate: the model's friction, its offsets off the effort
                friction = load_friction(args.friction)
                friction.apply(robot)
                offsets = friction.offsets(robot)
                free = [dataclasses.replace(item, effort=item.effort - offsets) for item in free]
                log = dataclasses.replace(log, effort=log.effort - offsets)
            bar.begin("calibrate")
            detector = ContactDetector.calibrate(
                robot,
                free,
                gain=args.gain,
                bandwidth=args.bandwidth,
                observer=args.observer,
                discretization=args.discretization,
                false_alarm_rate=args.false_alarm_rate,
                min_duration=args.min_duration,
                release=args.release,
                release_time=args.release_time,
                collision_factor=args.collision_factor,
                collision_force=args.collision_force,
                geometry=not args.no_geometry,
                progress=bar.within,
                bandwidth_direction=bandwidth_direction(args),
            )
            bar.begin("find the events")
            residual, threshold, _ = detector.ratios(log)
            events = detector.events(log, (residual, threshold))
            bar.begin("write")
            if args.plot:
                from nldob.contact.plots import plot_events

                plot_events(
                    args.plot, robot, log.t, residual, threshold, events, title=f"{robot.name}: {Path(args.log).name}"
                )
            write_events(args.out, events)
            if args.save_calibration:
                from nldob.contact.saved import save_calibration

                save_calibration(args.save_calibration, detector, inputs=(args.log, *args.calibrate, args.out))
            bar.finish()
    except OSError as error:
        if isinstance(error, NldobError):
            raise
        print(f"nldob {COMMAND}: error: {error}", file=sys.stderr)
        return 2
    for note in sorted({note for item in (*free, log) for note in item.notes}):
        print(f"note: {note}", file=sys.stderr)
    unit = gain_unit(robot, detector.observer)
    slowest = f"slowest cut-off {detector.bandwidth_hz:.4g} Hz"
    print(f"{detector.observer} observer: gain {detector.gain:.4g} {unit}, {slowest}")
    print(f"thresholds T = a + b|v| + c|a| ({detector.calibration}):")
    print(detector.thresholds.table())
    print(f"{len(events)} event(s) in {log.t[-1] - log.t[0]:.3f} s of {Path(args.log).name}:")
    for number, event in enumerate(events, start=1):
        print(
            f"  {number}: {event.kind} on {_where(event)} from {event.start:.3f} to {event.end:.3f} s, "
            f"peak {event.peak_force:.3g} N at {event.peak_time:.3f} s, {_located(event)}"
        )
    print(f"events written to {args.out}" + (f", plot to {args.plot}" if args.plot else ""))
    if args.save_calibration:
        print(f"calibration written to {args.save_calibration} (nldob live --events {args.save_calibration})")
    return 0
