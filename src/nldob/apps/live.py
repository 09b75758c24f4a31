"""``nldob live``: external joint torques (and the wrench at a frame) while the robot runs, over Zenoh.

``nldob live --robot SOURCE --rate HZ (--gain C | --bandwidth HZ) [observer options] [--frame FRAME]
[--events CALIBRATION] [--joint-states TOPIC] [--domain-id N] [--connect ENDPOINT ...] [--plain] [--stats [SECONDS]]``
subscribes to the joint states and publishes ``/external_effort`` (``sensor_msgs/msg/JointState``,
the estimate in its effort field) and, with ``--frame``, ``/external_wrench``
(``geometry_msgs/msg/WrenchStamped``) and, with ``--events``, ``/contact_events`` (``std_msgs/msg/String``,
JSON), each stamped with its joint state's stamp
(:mod:`nldob.live.loop` states the rules). By default the topics are rmw_zenoh's, so that ROS 2 on
rmw_zenoh sees the node ``nldob``; ``--plain`` uses the keys ``nldob/<topic>`` instead. Zenoh is the
``live`` extra: without it this command says how to install it, and nothing else needs it.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from typing import Any

from nldob.apps.gain_options import add_gain_arguments, chosen_gain, observer_options
from nldob.apps.vocabulary import add_discretization, add_friction, add_robot

COMMAND = "live"


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``nldob live`` on the ``nldob`` command's subparsers."""
    from nldob.live.loop import DEFAULT_JOINT_STATES, RESET_AFTER

    parser: argparse.ArgumentParser = subparsers.add_parser(
        COMMAND, help="estimate while the robot runs: joint states in, /external_effort out, over Zenoh (ROS 2 too)"
    )
    add_robot(parser)
    parser.add_argument(
        "--rate", type=float, required=True, help="the joint states' rate [Hz] (the observer's nominal step 1/rate)"
    )
    add_gain_arguments(parser)
    add_discretization(parser)
    add_friction(parser)
    parser.add_argument("--frame", default=None, help="also publish /external_wrench at this frame (e.g. tool0)")
    parser.add_argument(
        "--events",
        default=None,
        metavar="CALIBRATION",
        help="publish /contact_events with this detector (nldob events --save-calibration FILE)",
    )
    parser.add_argument("--joint-states", default=DEFAULT_JOINT_STATES, help="JointState topic (default: %(default)s)")
    parser.add_argument("--domain-id", type=int, default=0, help="ROS 2 domain id (default: %(default)s)")
    parser.add_argument("--connect", nargs="+", default=[], metavar="ENDPOINT", help="e.g. tcp/localhost:7447")
    parser.add_argument("--listen", nargs="+", default=[], metavar="ENDPOINT", help="endpoints to listen on")
    parser.add_argument("--plain", action="store_true", help="plain Zenoh keys nldob/<topic> instead of ROS 2's")
    parser.add_argument(
        "--reset-after",
        type=float,
        default=RESET_AFTER,
        help="a pause or jump back longer than this resets the observer [s] (default: %(default)s)",
    )
    parser.add_argument(
        "--queue",
        type=int,
        default=1024,
        help="joint states kept waiting when the estimator falls behind, the oldest dropped (default: %(default)s)",
    )
    parser.add_argument(
        "--stats", nargs="?", type=float, const=1.0, default=None, metavar="SECONDS", help="print statistics every 1 s"
    )
    parser.add_argument("--duration", type=float, default=None, help="stop after this long [s] (default: run until ^C)")
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Open the transport, run the estimator until interrupted, print the final statistics."""
    from nldob.contact.saved import load_calibration
    from nldob.exceptions import InvalidParameterError
    from nldob.live import loop
    from nldob.live.zenoh_transport import ZenohTransport
    from nldob.robots import load_robot

    if not args.rate > 0:
        raise InvalidParameterError(f"--rate {args.rate} Hz is not a positive rate")
    if args.queue < 1:
        raise InvalidParameterError(f"--queue {args.queue} is not a positive number of messages")
    robot = load_robot(args.robot)
    step = 1.0 / args.rate
    setting = chosen_gain(args, robot, step)
    options = observer_options(args)

    detector = None if args.events is None else load_calibration(args.events, robot, dt=step)

    def make(effort: Any, wrench: Any, events: Any) -> loop.LiveEstimator:
        return loop.LiveEstimator(
            robot,
            None if setting is None else setting.gain,
            step,
            effort,
            observer=args.observer,
            discretization=args.discretization,
            options=options,
            friction=args.friction,
            frame=args.frame,
            publish_wrench=wrench,
            topic=args.joint_states,
            reset_after=args.reset_after,
            detector=detector,
            publish_events=events,
        )

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    transport = ZenohTransport(ros=not args.plain, domain_id=args.domain_id, connect=args.connect, listen=args.listen)
    with transport:
        where = "plain keys nldob/<topic>" if args.plain else f"ROS 2 domain {args.domain_id} (rmw_zenoh)"
        print(f"nldob live: {robot.name} on {args.joint_states}, {where}, Zenoh id {transport.zid}", flush=True)
        estimator = loop.run(
            transport, make, args.joint_states, stop, args.queue, stats_every=args.stats, duration=args.duration
        )
    print(
        f"nldob live: {estimator.stats.line(final=True)}",
        file=sys.stderr if args.stats is None else sys.stdout,
        flush=True,
    )
    return 0
