"""The ``nldob identify`` and ``nldob excitation`` subcommands.

:func:`add_parsers` adds both to the ``nldob`` parser; each runs one
function (:func:`run_identify`, :func:`run_excitation`) that returns the exit
code. Library errors propagate to :func:`nldob.apps.cli.main`, which prints
them in one line; a file-system error on an output is reported here.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from typing import TYPE_CHECKING

from nldob.apps.console import one_line_warnings
from nldob.apps.progress_bar import ProgressBar, StageBar
from nldob.apps.vocabulary import (
    add_log_reading,
    add_output,
    add_quiet,
    add_robot,
    add_robot_variant,
    add_velocity,
    extra_joints,
    robot_for_logs,
    robot_of,
)

if TYPE_CHECKING:
    from nldob.io.log import ExtraJoints, JointLog
    from nldob.timing import VelocityScheme


def add_parsers(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``identify`` and ``excitation`` to the ``nldob`` subcommands."""
    identify = sub.add_parser(
        "identify", help="identify link inertias (or a payload) and joint friction from contact-free logs: a URDF"
    )
    identify.add_argument("logs", nargs="+", metavar="LOG", help="contact-free joint logs (.csv, .npz, bags)")
    add_robot(identify, "the nominal URDF, 'slider' or an example-robot-data name")
    identify.add_argument("--payload-frame", default=None, help="identify a rigid payload attached at this frame")
    identify.add_argument("--only-payload", action="store_true", help="keep the URDF's links; identify the payload")
    identify.add_argument("--cutoff", type=float, default=10.0, help="zero-phase low-pass [Hz] (default: %(default)s)")
    add_velocity(identify)
    identify.add_argument(
        "--prior-uncertainty", type=float, default=0.3, help="relative uncertainty of the URDF's inertias (0.3)"
    )
    identify.add_argument("--friction-out", default=None, help="also write friction and offsets as friction.yaml")
    add_log_reading(identify)
    add_output(identify, "the identified .urdf")
    add_quiet(identify)
    identify.set_defaults(func=run_identify)

    excitation = sub.add_parser(
        "excitation", help="a Fourier-series excitation trajectory within the limits, for identification: CSV"
    )
    add_robot(excitation)
    add_robot_variant(excitation, logs=False)
    excitation.add_argument("--duration", type=float, required=True, help="length [s], whole periods")
    excitation.add_argument("--harmonics", type=int, default=5, help="harmonics per joint (default: %(default)s)")
    excitation.add_argument("--period", type=float, default=None, help="period [s] (default: <= 10 s)")
    excitation.add_argument("--center", default=None, help="central joint angles, comma-separated (default: mid-range)")
    excitation.add_argument("--excursion", type=float, default=1.0, help="largest distance from the centre (1 rad)")
    excitation.add_argument("--speed", type=float, default=0.5, help="fraction of the URDF velocity limits (0.5)")
    excitation.add_argument("--iterations", type=int, default=60, help="optimizer iterations (default: %(default)s)")
    excitation.add_argument("--seed", type=int, default=0, help="seed of the random start (default: %(default)s)")
    excitation.add_argument("--rate", type=float, default=500.0, help="samples per second written (default: 500)")
    add_output(excitation, "output .csv: t, position.J, velocity.J, acceleration.J")
    add_quiet(excitation)
    excitation.set_defaults(func=run_excitation)


def run_identify(args: argparse.Namespace) -> int:
    """Read the logs, identify, print the fit and write the URDF (and the friction YAML)."""
    from nldob.exceptions import OutputFileError
    from nldob.friction import friction_yaml
    from nldob.identification.identify import identify_dynamics
    from nldob.io import read_log
    from nldob.io.writers import check_output, write_text

    robot = robot_for_logs(args, args.logs)
    bar = StageBar("identify", len(args.logs) + 1, quiet=args.quiet)
    with one_line_warnings("identify"), contextlib.closing(bar):
        extra: ExtraJoints | None = extra_joints(args)
        logs = []
        for path in args.logs:
            bar.begin(f"read {os.path.basename(path)}")
            logs.append(read_log(path, robot, topic=args.topic, extra_joints=extra, clock=args.clock))
        scheme = velocity_scheme(args.velocity, logs)
        bar.begin("fit")
        result = identify_dynamics(
            robot,
            logs,
            payload_frame=args.payload_frame,
            only_payload=args.only_payload,
            cutoff_hz=args.cutoff,
            velocity=scheme,
            prior_uncertainty=args.prior_uncertainty,
        )
        bar.finish()
    for log in logs:
        for note in log.notes:
            print(f"note: {note}", file=sys.stderr)
    for note in result.notes:
        print(f"note: {note}", file=sys.stderr)
    print(f"velocity scheme: {scheme}")
    print(result.report())
    inputs = (*args.logs, args.robot)  # never written over (nldob.io.writers.check_output)
    try:
        # Every output is checked (and the friction text made) before either is written,
        # so a refused --friction-out leaves no URDF behind.
        check_output(args.out, inputs)
        friction_text = None
        if args.friction_out:
            if os.path.abspath(args.friction_out) == os.path.abspath(args.out):
                raise OutputFileError(f"refusing to write {args.friction_out}: -o and --friction-out are the same file")
            check_output(args.friction_out, (*inputs, args.out))
            friction_text = friction_yaml(result.friction, args.friction_out)
        path = result.write_urdf(args.out, inputs)
        if friction_text is not None:
            write_text(args.friction_out, friction_text, (*inputs, args.out))
    except OSError as error:
        print(f"nldob identify: error: {error}", file=sys.stderr)
        return 2
    print(f"identified URDF written to {path}" + (f", friction to {args.friction_out}" if args.friction_out else ""))
    return 0


def velocity_scheme(choice: str, logs: list[JointLog]) -> VelocityScheme:
    """The scheme named on the command line, or for ``auto`` the one the logs' velocities follow.

    ``auto`` is central differences when every log's velocities are
    ``numpy.gradient`` of its positions (what the readers compute for a log
    without velocities), sampled when none is.
    """
    from nldob.exceptions import InvalidParameterError
    from nldob.io.log import differentiate

    if choice != "auto":
        return choice.replace("-", "_")  # type: ignore[return-value]
    derived = []
    for log in logs:
        gradient = differentiate(log.t, log.position)
        tolerance = 1e-9 * (1.0 + abs(log.velocity).max())
        derived.append(bool(abs(gradient - log.velocity).max() <= tolerance))
    if all(derived):
        return "central_difference"
    if any(derived):
        raise InvalidParameterError(
            "some logs have velocities differentiated from positions and some measured ones: give --velocity"
        )
    return "sampled"


def run_excitation(args: argparse.Namespace) -> int:
    """Optimize an excitation trajectory, print its condition number and ranges, write the CSV."""
    import numpy as np

    from nldob.exceptions import InvalidParameterError
    from nldob.identification.excitation import optimize_excitation

    robot = robot_of(args)  # as mounted: the excitation moves only the joints left free
    center = None
    if args.center is not None:
        try:
            center = [float(x) for x in args.center.split(",")]
        except ValueError as error:
            raise InvalidParameterError(f"--center must be comma-separated numbers, got {args.center!r}") from error
    bar = ProgressBar("excitation", unit="iterations", quiet=args.quiet)
    with contextlib.closing(bar):
        trajectory = optimize_excitation(
            robot,
            args.duration,
            harmonics=args.harmonics,
            period=args.period,
            center=center,
            excursion=args.excursion,
            speed=args.speed,
            seed=args.seed,
            iterations=args.iterations,
            progress=bar,
        )
    times = np.linspace(0.0, trajectory.period, 4001)
    q, v, _ = trajectory.evaluate(times)
    periods = trajectory.duration / trajectory.period
    print(
        f"{trajectory.duration:g} s ({periods:g} period(s) of {trajectory.period:g} s); "
        f"condition number of the base regressor: {trajectory.condition_number:.4g}"
    )
    width = max(len(name) for name in robot.dof_names)
    print(f"{'joint':<{width}}  {'min q':>8}  {'max q':>8}  {'max |v|':>8}  {'v limit':>8}")
    for j, name in enumerate(robot.dof_names):
        limit = float(robot.model.velocityLimit[j])
        print(
            f"{name:<{width}}  {q[:, j].min():>8.4f}  {q[:, j].max():>8.4f}  {abs(v[:, j]).max():>8.4f}  {limit:>8.4g}"
        )
    try:
        path = trajectory.write_csv(args.out, rate=args.rate)
    except OSError as error:
        print(f"nldob excitation: error: {error}", file=sys.stderr)
        return 2
    print(f"trajectory written to {path}")
    return 0
