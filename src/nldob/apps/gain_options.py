"""The command-line options of an observer's gain, shared by every command that runs an observer.

:func:`add_gain_arguments` adds ``--observer`` and exactly one of ``--gain``
(the gain itself: the NDOB's c in N m s/rad, N s/m on linear joints; the
momentum observer's K in 1/s) and ``--bandwidth HZ`` (the NDOB's c from
:func:`nldob.gain_for_bandwidth` for the direction ``--bandwidth-direction``, slowest by
default; the momentum observer's K = 2π·HZ);
:func:`chosen_gain` turns them into the gain with
:func:`nldob.bandwidth.observer_gain`, the one place that computes it, and
prints it with its unit.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Sequence
from typing import Any

from nldob.bandwidth import ObserverGain, observer_gain
from nldob.exceptions import InvalidParameterError
from nldob.model import RobotModel
from nldob.observers import registry
from nldob.observers.nonlinear import BANDWIDTH_DIRECTIONS
from nldob.observers.registry import GAINLESS, OBSERVERS, ObserverOptions
from nldob.observers.spec import Parameter
from nldob.typing import BandwidthDirection


def add_gain_arguments(
    parser: argparse.ArgumentParser, observers: Sequence[str] | None = None, direction: bool = True
) -> None:
    """Add ``--observer``, ``--gain | --bandwidth`` and the observers' own parameters to ``parser``.

    The choices, the parameters' options and their help come from :data:`nldob.observers.registry.OBSERVERS`.
    One of ``--gain`` and ``--bandwidth`` is needed by the observers with a gain (ndob, momentum,
    higher_order); the Kalman observer takes its noise figures, the sliding-mode observer its rate bound.
    The parameters' options default to ``None`` (:class:`~nldob.observers.registry.ObserverOptions`'
    defaults then apply), so that :func:`gain_problem` can tell one given to an observer that does not take it.

    Args:
        parser: The command's parser.
        observers: The ``--observer`` choices (default: every observer); only their parameters are added.
        direction: Offer ``--bandwidth-direction`` (the NDOB's direction whose cut-off ``--bandwidth`` sets);
            only commands whose gain comes from :func:`chosen_gain` honour it.
    """
    names = tuple(OBSERVERS) if observers is None else tuple(observers)
    parser.add_argument("--observer", choices=names, default="ndob", help="(default: %(default)s)")
    family = parser.add_argument_group("observer family")
    defaults = ObserverOptions()
    for name, (parameter, owners) in _parameters(names).items():
        default = getattr(defaults, name)
        declared = None if parameter.required else parameter.default
        shown = f" (default: {declared if default is None else default})" if (default or declared) is not None else ""
        family.add_argument(
            _flag(name),
            type=parameter.kind,
            default=None,
            help=f"{', '.join(owners)}: {parameter.description} [{parameter.unit}]{shown}",
        )
    with_gain = [OBSERVERS[name] for name in names if OBSERVERS[name].needs_gain]
    gains = "; ".join(f"{spec.name} {spec.parameter('gain').unit}" for spec in with_gain)
    choice = parser.add_mutually_exclusive_group()
    choice.add_argument("--gain", type=float, help=f"the gain itself: {gains} (N s/m on linear joints for ndob)")
    choice.add_argument(
        "--bandwidth",
        type=float,
        metavar="HZ",
        help="choose the gain for this cut-off: the NDOB's c by gain_for_bandwidth (of --bandwidth-direction), "
        "K = 2 pi HZ",
    )
    if not direction:
        return
    parser.add_argument(
        "--bandwidth-direction",
        choices=BANDWIDTH_DIRECTIONS,
        default=None,
        help="ndob, with --bandwidth: the direction of D(q) whose cut-off it sets: slowest (default: the heaviest "
        "over the workspace, all others faster), fastest (the lightest: none faster) or neutral (the heaviest at "
        "the neutral configuration)",
    )


def gain_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with the options parsed by :func:`add_gain_arguments`, as one line, or ``None``.

    A gain given to an observer without one, none given to one with a gain, or a parameter of another
    observer (``--rate-bound`` with ``--observer ndob``): each is refused, naming the observer.
    """
    if not hasattr(args, "observer") or not hasattr(args, "gain"):
        return None  # a command without these options
    given = args.gain is not None or args.bandwidth is not None
    if args.observer in GAINLESS and given:
        return _no_gain(args.observer)
    for name, (_, owners) in registry.parameters().items():
        if args.observer not in owners and getattr(args, name, None) is not None:
            return f"{_flag(name)} is a parameter of {' and '.join(owners)}, not of --observer {args.observer}"
    if args.observer not in GAINLESS and not given:
        return f"one of the arguments --gain --bandwidth is required with --observer {args.observer}"
    if getattr(args, "bandwidth_direction", None) is not None and args.bandwidth is None:
        return f"--bandwidth-direction {args.bandwidth_direction} needs --bandwidth (a gain given as such has none)"
    return None


def observer_options(args: argparse.Namespace) -> ObserverOptions:
    """The family's figures from the options of :func:`add_gain_arguments` (those not given: the defaults).

    Those taken only with a bandwidth (``--bandwidth-direction``) are left out: :func:`chosen_gain`
    has already turned the bandwidth into the gain the observer is given.
    """
    given: dict[str, Any] = vars(args)
    mapped = {name for name, (parameter, _) in registry.parameters().items() if parameter.with_bandwidth}
    return ObserverOptions(
        **{
            f.name: given[f.name]
            for f in dataclasses.fields(ObserverOptions)
            if given.get(f.name) is not None and f.name not in mapped
        }
    )


def parameter_line(observer: str, options: ObserverOptions) -> str | None:
    """The observer's own figures with their units, one line (``None`` for an observer without any)."""
    spec = OBSERVERS[observer]
    figures = [
        f"{name.replace('_', ' ')} {value:g} {spec.parameter(name).unit}".rstrip()
        if isinstance(value, float)
        else f"{name.replace('_', ' ')} {value}"
        for name, value in options.for_observer(observer).items()
    ]
    return f"{observer} observer: " + ", ".join(figures) if figures else None


def _parameters(observers: Sequence[str]) -> dict[str, tuple[Parameter, tuple[str, ...]]]:
    """The parameters of :func:`registry.parameters` that one of ``observers`` takes (not the bandwidth's)."""
    return {
        name: (parameter, owners)
        for name, (parameter, owners) in registry.parameters().items()
        if not parameter.with_bandwidth and set(owners) & set(observers)
    }


def _flag(name: str) -> str:
    """The command-line option of the parameter ``name``."""
    return "--" + name.replace("_", "-")


def chosen_gain(args: argparse.Namespace, robot: RobotModel, dt: float, show: bool = True) -> ObserverGain | None:
    """The gain of ``args.observer`` from ``args.gain`` or ``args.bandwidth``, printed with its unit when ``show``.

    ``None`` for the Kalman and sliding-mode observers, which have no gain (and refuse one).

    Args:
        args: Parsed options of :func:`add_gain_arguments`.
        robot: The robot the observer runs on.
        dt: The sample period (a log's :func:`nldob.estimation.nominal_step`), for the Euler bound.
        show: Print the gain's line (:class:`~nldob.bandwidth.ObserverGain`) and the observer's own figures
            (:func:`parameter_line`) on standard output.

    Raises:
        InvalidParameterError: A gain or bandwidth that is not positive, or one given to an observer without one.
    """
    line = parameter_line(args.observer, observer_options(args))
    if args.observer in GAINLESS:
        if args.gain is not None or args.bandwidth is not None:
            raise InvalidParameterError(_no_gain(args.observer))
        if show and line is not None:
            print(line)
        return None
    setting = observer_gain(
        robot, args.observer, args.bandwidth, dt, gain=args.gain, direction=bandwidth_direction(args)
    )
    if show:
        print(setting)
        if line is not None:
            print(line)
    return setting


def bandwidth_direction(args: argparse.Namespace) -> BandwidthDirection:
    """``--bandwidth-direction``, or the default direction (the first of ``BANDWIDTH_DIRECTIONS``) when not given."""
    given: BandwidthDirection | None = getattr(args, "bandwidth_direction", None)
    return given if given is not None else BANDWIDTH_DIRECTIONS[0]


def _no_gain(observer: str) -> str:
    """The usage error of ``--gain``/``--bandwidth`` given to an observer without a gain: its figures instead."""
    figures = " and ".join(_flag(p.name) for p in OBSERVERS[observer].parameters if p.required)
    return f"the {observer} observer has no gain: give {figures} instead of --gain/--bandwidth"
