"""The command-line options of an observer's gain, shared by every command that runs an observer.

:func:`add_gain_arguments` adds ``--observer`` and exactly one of ``--gain``
(the gain itself: the NDOB's c in N m s/rad, N s/m on linear joints; the
momentum observer's K in 1/s) and ``--bandwidth HZ`` (the NDOB's c from
:func:`nldob.gain_for_bandwidth`, the momentum observer's K = 2π·HZ);
:func:`chosen_gain` turns them into the gain with
:func:`nldob.bandwidth.observer_gain`, the one place that computes it, and
prints it with its unit.
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from nldob.bandwidth import ObserverGain, observer_gain
from nldob.exceptions import InvalidParameterError
from nldob.model import RobotModel
from nldob.observers import registry
from nldob.observers.registry import GAINLESS, OBSERVERS, ObserverOptions


def add_gain_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--observer``, ``--gain | --bandwidth`` and the observers' own parameters to ``parser``.

    The choices, the parameters' options and their help come from :data:`nldob.observers.registry.OBSERVERS`.
    One of ``--gain`` and ``--bandwidth`` is needed by the observers with a gain (ndob, momentum,
    higher_order); the Kalman observer takes its noise figures, the sliding-mode observer its rate bound.
    """
    parser.add_argument("--observer", choices=tuple(OBSERVERS), default="ndob", help="(default: %(default)s)")
    family = parser.add_argument_group("observer family")
    defaults = ObserverOptions()
    for name, (parameter, owners) in registry.parameters().items():
        if parameter.with_bandwidth:
            continue  # --bandwidth chooses a gain here, not the figures of the observers without one
        default = getattr(defaults, name)
        declared = None if parameter.required else parameter.default
        shown = f" (default: {declared if default is None else default})" if (default or declared) is not None else ""
        family.add_argument(
            "--" + name.replace("_", "-"),
            type=parameter.kind,
            default=default,
            help=f"{', '.join(owners)}: {parameter.description} [{parameter.unit}]{shown}",
        )
    gains = "; ".join(f"{spec.name} {spec.parameter('gain').unit}" for spec in OBSERVERS.values() if spec.needs_gain)
    choice = parser.add_mutually_exclusive_group()
    choice.add_argument("--gain", type=float, help=f"the gain itself: {gains} (N s/m on linear joints for ndob)")
    choice.add_argument(
        "--bandwidth",
        type=float,
        metavar="HZ",
        help="choose the gain for this cut-off: the NDOB's c by gain_for_bandwidth (slowest direction), K = 2 pi HZ",
    )


def gain_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with the gain options parsed by :func:`add_gain_arguments`, as a usage error, or ``None``."""
    if not hasattr(args, "observer") or not hasattr(args, "gain"):
        return None  # a command without these options
    given = args.gain is not None or args.bandwidth is not None
    if args.observer in GAINLESS and given:
        return _no_gain(args.observer)
    if args.observer not in GAINLESS and not given:
        return f"one of the arguments --gain --bandwidth is required with --observer {args.observer}"
    return None


def observer_options(args: argparse.Namespace) -> ObserverOptions:
    """The family's figures from the options of :func:`add_gain_arguments`."""
    given: dict[str, Any] = vars(args)
    return ObserverOptions(**{f.name: given[f.name] for f in dataclasses.fields(ObserverOptions) if f.name in given})


def chosen_gain(args: argparse.Namespace, robot: RobotModel, dt: float, show: bool = True) -> ObserverGain | None:
    """The gain of ``args.observer`` from ``args.gain`` or ``args.bandwidth``, printed with its unit when ``show``.

    ``None`` for the Kalman and sliding-mode observers, which have no gain (and refuse one).

    Args:
        args: Parsed options of :func:`add_gain_arguments`.
        robot: The robot the observer runs on.
        dt: The sample period (a log's :func:`nldob.estimation.nominal_step`), for the Euler bound.
        show: Print the gain's line (:class:`~nldob.bandwidth.ObserverGain`) on standard output.

    Raises:
        InvalidParameterError: A gain or bandwidth that is not positive, or one given to an observer without one.
    """
    if args.observer in GAINLESS:
        if args.gain is not None or args.bandwidth is not None:
            raise InvalidParameterError(_no_gain(args.observer))
        return None
    setting = observer_gain(robot, args.observer, args.bandwidth, dt, gain=args.gain)
    if show:
        print(setting)
    return setting


def _no_gain(observer: str) -> str:
    """The usage error of ``--gain``/``--bandwidth`` given to an observer without a gain: its figures instead."""
    figures = " and ".join("--" + p.name.replace("_", "-") for p in OBSERVERS[observer].parameters if p.required)
    return f"the {observer} observer has no gain: give {figures} instead of --gain/--bandwidth"
