"""The ``nldob`` command line: a thin layer over the library.

Each subcommand is one function ``cmd_<name>(args) -> int``; the parser is
built by :func:`build_parser`. Library errors become a one-line message on
standard error and exit code 2, never a traceback.

Imports are at the top of this module, except in :func:`cmd_paper`: the paper
reproduction loads ``scipy.signal`` and matplotlib, several times what
``nldob --help`` takes otherwise, so it is imported only when that command runs.
Everything else adds next to nothing once ``nldob`` itself is imported, which
importing this module does anyway; matplotlib is imported by the functions that
draw. The measurements are in ``docs/architecture.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import nldob
from nldob._version import UNKNOWN
from nldob.apps import batch as batch_command
from nldob.apps import bench, demo
from nldob.apps import compare as compare_command
from nldob.apps import events as events_command
from nldob.apps import identify as identify_commands
from nldob.apps import live as live_command
from nldob.apps.console import one_line_warnings
from nldob.apps.gain_options import add_gain_arguments, chosen_gain, gain_problem, observer_options
from nldob.apps.progress_bar import ProgressBar, StageBar, progress_rows
from nldob.apps.validation import report as validation_report
from nldob.apps.vocabulary import (
    LOG_HELP,
    ROBOT_HELP,
    add_discretization,
    add_friction,
    add_log_reading,
    add_out_dir,
    add_output,
    add_quiet,
    add_robot,
    add_robot_variant,
    add_velocity,
    add_wrench,
    extra_joints,
    missing_output,
    robot_for_logs,
    variant_of,
)
from nldob.bandwidth import observer_gain
from nldob.estimation import estimate_log, estimate_target, nominal_step, summary, write_estimate
from nldob.exceptions import InvalidParameterError, NldobError
from nldob.friction import identify_friction, save_friction
from nldob.io import JointLog, read_log
from nldob.io.writers import FORMATS as TABLE_FORMATS
from nldob.io.writers import atomic_path, check_output
from nldob.model import RobotModel
from nldob.observers.backends import BACKENDS
from nldob.observers.nonlinear import BANDWIDTH_DIRECTIONS
from nldob.observers.registry import OBSERVERS
from nldob.plots import plot_estimate, plot_format
from nldob.robots import BUILTIN_ROBOTS, example_robot_names, load_robot
from nldob.streaming import STREAM_FORMATS, scan_log, stream_estimate
from nldob.tare import TareInterval, parse_interval
from nldob.timing import VelocityScheme

#: What ``nldob paper --quick`` numbers are not good for; the report's first lines give the detail
#: (``nldob.apps.paper.report.markdown.quick_warning``, from the run's own resolution).
PAPER_QUICK_CAVEAT = (
    "quick mode: coarse grids, short runs and one repeat. The report's first lines list what to trust (the "
    "linearised limits, the closed-form checks, the torque alignment, the device-alone numbers) and what not to "
    "(the transparency bandwidths, the nonlinear limits, the friction sweep, the hand-grid counts, the estimation "
    "errors). Run without --quick for the numbers to quote."
)
#: What ``nldob bench --quick`` numbers are not good for, measured against the full run
#: (``nldob bench --quick --robots panda --no-dof-table``, three times, and the same without --quick).
BENCH_QUICK_CAVEAT = (
    "quick mode: short loops and 3 repeats. A disturbance on a shared machine is not voted out (single ratios "
    "off by 2 to 4 times in one quick run of three), the batch estimate costs carry more per-call overhead "
    "(10 to 15 % above the full run's on the Panda), and the estimate's memory per sample is not resolved "
    "(3 times the output row for the momentum observer, 1 time in the full run). Run without --quick for the "
    "numbers of docs/speed.md."
)


def cmd_demo(args: argparse.Namespace) -> int:
    """Run the slider demo: print the error table and save the plot."""
    result = demo.run(duration=args.duration)
    print(demo.table(result))
    path = demo.plot(result, Path(args.out))
    print(f"plot saved to {path.resolve()}")
    return 0


def cmd_robots(args: argparse.Namespace) -> int:
    """List the robot names ``load_robot`` accepts."""
    print("built-in: " + ", ".join(sorted(BUILTIN_ROBOTS)))
    names = example_robot_names()
    print("example-robot-data: " + (", ".join(names) if names else "(not installed)"))
    return 0


def cmd_gain(args: argparse.Namespace) -> int:
    """Print the observer gain for a wanted bandwidth on a robot, with its unit and what it gives."""
    robot = load_robot(args.robot_option or args.robot, floating_base=args.floating_base)
    setting = observer_gain(
        robot, args.observer, args.bandwidth, dt=args.dt, samples=args.samples, direction=args.bandwidth_direction
    )
    print(setting.report())
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    """Time the observers against one pinocchio.aba call and a straightforward implementation."""
    bar = ProgressBar("bench", unit="stages", quiet=args.quiet)
    try:
        text = bench.run(
            robots=args.robots,
            quick=args.quick,
            dof_table=not args.no_dof_table,
            progress=bar.stage,
            backend=args.backend,
        )
    finally:
        bar.close()
    print(text)
    if args.quick:
        print(BENCH_QUICK_CAVEAT)
    return 0


def _os_error(command: str, error: OSError) -> int:
    """Report a file-system error (missing output directory, permissions) in one line; library errors pass."""
    if isinstance(error, NldobError):
        raise error  # main() reports it
    print(f"nldob {command}: error: {error}", file=sys.stderr)
    return 2


def _read_log_for(args: argparse.Namespace) -> tuple[RobotModel, JointLog]:
    """Load ``--robot`` (as mounted) and read the log aligned to it; print the log's notes."""
    robot = robot_for_logs(args, [args.log])
    log = read_log(args.log, robot, topic=args.topic, extra_joints=extra_joints(args), clock=args.clock)
    for note in log.notes:
        print(f"note: {note}", file=sys.stderr)
    return robot, log


def _streamed(args: argparse.Namespace) -> bool:
    """Whether ``nldob estimate`` writes its table as the log is read (:func:`nldob.streaming.stream_estimate`).

    Both ways run the one pipeline (the same numbers): a ``.csv``, ``.npz`` or ``.parquet`` output is streamed
    in bounded memory unless ``--plot`` or ``--tare`` is given, which need the whole estimate in memory; ROS
    outputs are written from memory.

    Raises:
        InvalidParameterError: A ``.parquet`` output with ``--plot`` or ``--tare``.
    """
    suffix = Path(args.out).suffix.lower()
    if suffix not in STREAM_FORMATS:
        return False
    if args.plot is None and args.tare is None:
        return True
    if suffix not in TABLE_FORMATS:
        raise InvalidParameterError(
            f"cannot write {args.out} with --plot or --tare: a .parquet estimate is streamed in bounded memory, "
            "while these need the whole estimate; write .csv or .npz"
        )
    return False


def cmd_estimate(args: argparse.Namespace) -> int:
    """Estimate external joint torques (and the tool wrench) over a recorded log; write CSV, NPZ or ROS messages.

    Without ``--plot`` and ``--tare`` a table (``.csv``, ``.npz``, ``.parquet``) is estimated chunk by chunk
    (:func:`nldob.streaming.stream_estimate`, the same numbers in memory that does not grow with the log).
    """
    if _streamed(args):
        return _stream_estimate(args)
    target = estimate_target(args.out)  # bad names fail before the long part
    if args.plot:
        plot_format(args.plot)
    try:
        with one_line_warnings("estimate"), contextlib.ExitStack() as outputs:
            # temporary files next to the outputs, renamed only if everything succeeds, deleted on any error;
            # a ROS output is staged and moved into place by its writer, the last step
            inputs = (args.log, args.robot, args.friction)  # never written over (nldob.io.writers.check_output)
            out = outputs.enter_context(atomic_path(args.out, inputs)) if target == "table" else Path(args.out)
            plot = outputs.enter_context(atomic_path(args.plot, inputs)) if args.plot else None
            robot, log = _read_log_for(args)
            setting = chosen_gain(args, robot, nominal_step(log))
            gain = None if setting is None else setting.gain
            bar = ProgressBar("estimate", quiet=args.quiet)
            try:
                result = estimate_log(
                    log,
                    robot,
                    gain,
                    progress=bar,
                    tare=args.tare,
                    options=observer_options(args),
                    **_estimate_options(args),
                )
            finally:
                bar.close()
            if plot is not None:
                plot_estimate(result, plot, title=f"{robot.name}: {Path(args.log).name}")
            write_estimate(out, result, inputs=inputs)
    except OSError as error:
        return _os_error("estimate", error)
    print(summary(result))
    if args.tare is not None:
        print(result.notes[-1])  # the tare: its interval and what was subtracted
    print(f"estimate written to {args.out}" + (f", plot to {args.plot}" if args.plot else ""))
    return 0


def _stream_estimate(args: argparse.Namespace) -> int:
    """``nldob estimate`` in bounded memory: the log read chunk by chunk, the table written as it comes."""
    try:
        with one_line_warnings("estimate"):
            robot = robot_for_logs(args, [args.log])
            scanned = scan_log(args.log, robot, args.topic, extra_joints(args), clock=args.clock)
            rows = progress_rows(scanned.timeline.samples)  # the bar moves in steps however short the log
            if rows != scanned.rows:  # the same log, its timeline known: not read again
                scanned = scan_log(
                    args.log, robot, args.topic, extra_joints(args), rows, scanned.timeline, clock=args.clock
                )
            for note in scanned.notes:
                print(f"note: {note}", file=sys.stderr)
            setting = chosen_gain(args, robot, scanned.nominal_step)
            bar = ProgressBar("estimate", quiet=args.quiet)
            try:
                result = stream_estimate(
                    args.log,
                    args.out,
                    robot,
                    None if setting is None else setting.gain,
                    progress=bar,
                    scanned=scanned,
                    inputs=(args.log, args.robot, args.friction),
                    options=observer_options(args),
                    **_estimate_options(args),
                )
            finally:
                bar.close()
    except OSError as error:
        return _os_error("estimate", error)
    print(summary(result.peaks))
    print(f"estimate written to {args.out}")
    return 0


def _estimate_options(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments ``estimate_log`` and ``stream_estimate`` share, from ``nldob estimate``'s options."""
    velocity: VelocityScheme | None = None if args.velocity in (None, "auto") else args.velocity.replace("-", "_")
    return {
        "observer": args.observer,
        "discretization": args.discretization,
        "friction": args.friction,
        "frame": args.frame,
        "velocity": velocity,
        "wrench_mode": args.wrench,
    }


def _tare_interval(text: str) -> TareInterval:
    """``--tare``'s value, with the library's message as argparse's error."""
    try:
        return parse_interval(text)
    except InvalidParameterError as error:
        raise argparse.ArgumentTypeError(str(error)) from error


def cmd_identify_friction(args: argparse.Namespace) -> int:
    """Fit viscous, Coulomb and offset friction per joint on a contact-free log; write YAML."""
    bar = StageBar("identify-friction", 3, quiet=args.quiet)
    try:
        with one_line_warnings("identify-friction"):
            check_output(args.out, (args.log, args.robot))  # before the long part
            bar.begin(f"read {Path(args.log).name}")
            robot, log = _read_log_for(args)
            bar.begin("fit")
            friction = identify_friction(log, robot, cutoff_hz=args.cutoff, min_speed=args.min_speed)
            bar.begin("write")
            save_friction(args.out, friction, inputs=(args.log, args.robot))
            bar.finish()
    except OSError as error:
        return _os_error("identify-friction", error)
    finally:
        bar.close()
    print(friction.table())
    print(f"friction written to {args.out}")
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    """Cross-check against MuJoCo and run the noise, model-error and gain studies; write the report."""
    bar = ProgressBar("validate", unit="stages", quiet=args.quiet)
    try:
        path = validation_report.write_report(Path(args.out), quick=args.quick, progress=bar.stage)
    except OSError as error:
        return _os_error("validate", error)
    finally:
        bar.close()
    print(f"validation report written to {path.resolve()}")
    if args.quick:
        print(validation_report.quick_caveat())
    return 0


def cmd_validate_real(args: argparse.Namespace) -> int:
    """Run the real-data study (:mod:`nldob.apps.validation.real_data`) on ``--data``; write its report."""
    from nldob.apps.validation import real_data

    bar = ProgressBar("validate real", unit="robots", quiet=args.quiet)
    try:
        with one_line_warnings("validate real"):
            path = real_data.write_report(
                Path(args.data),
                Path(args.out or "."),
                args.bandwidth,
                args.pushes,
                args.force,
                progress=bar.stage,
                variant=variant_of(args),
                datasets=args.dataset,
            )
    except OSError as error:
        return _os_error("validate real", error)
    finally:
        bar.close()
    print(f"real-data report written to {path.resolve()}")
    return 0


def cmd_paper(args: argparse.Namespace) -> int:
    """Reproduce the paper's haptic experiments in simulation and write the report into ``--out-dir``."""
    import time

    from nldob.apps.paper import experiments, report
    from nldob.apps.paper.parameters import Parameters
    from nldob.apps.paper.resolution import FULL, QUICK

    start = time.perf_counter()
    bar = ProgressBar("paper", unit="stages", quiet=args.quiet)
    stages = iter(range(1 << 30))

    def progress(message: str) -> None:
        bar.stage(message, next(stages))  # the number of stages depends on the resolution: no total

    resolution = QUICK if args.quick else FULL
    try:
        results = experiments.run_all(Parameters(), resolution, progress)
        progress("writing the report and figures")
        command = "nldob paper --out-dir " + str(args.out) + (" --quick" if args.quick else "")
        written = report.write(results, Path(args.out), command, time.perf_counter() - start)
    except OSError as error:
        return _os_error("paper", error)
    finally:
        bar.close()
    human = sys.stderr if args.json else sys.stdout  # standard output is the JSON only when asked for
    seconds = time.perf_counter() - start
    print(
        f"paper report written to {Path(args.out, 'report.md').resolve()} ({len(written)} files, {seconds:.0f} s)",
        file=human,
    )
    if args.quick:
        print(f"nldob paper: {PAPER_QUICK_CAVEAT}", file=human)
    if args.json:
        print(Path(args.out, "report.json").read_text(), end="")
    return 0


def version_text() -> str:
    """What ``nldob --version`` prints: the installed version, or why there is none."""
    if nldob.__version__ == UNKNOWN:
        return f"nldob {UNKNOWN} (no package metadata: a source checkout that is not installed; pip install -e .)"
    return f"nldob {nldob.__version__}"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = argparse.ArgumentParser(prog="nldob", description="External joint torques without a force sensor.")
    parser.add_argument("--version", action="version", version=version_text())
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="simulate the paper's slider pushed by a known force and estimate it")
    add_output(demo, "where to save the PNG plot", required=False, default="nldob-demo.png")
    demo.add_argument("--duration", type=float, default=5.0, help="simulated seconds (default: %(default)s)")
    demo.set_defaults(func=cmd_demo)

    robots = sub.add_parser("robots", help="list the robot names load_robot accepts")
    robots.set_defaults(func=cmd_robots)

    gain = sub.add_parser("gain", help="observer gain for a wanted bandwidth, with its unit and range of cut-offs")
    robot = gain.add_mutually_exclusive_group(required=True)
    robot.add_argument("robot", nargs="?", metavar="ROBOT", help="the robot, positionally (the same as --robot)")
    robot.add_argument("--robot", dest="robot_option", metavar="SOURCE", help=ROBOT_HELP)
    gain.add_argument(
        "--bandwidth", type=float, required=True, metavar="HZ", help="wanted cut-off (the NDOB's: of its direction)"
    )
    gain.add_argument(
        "--bandwidth-direction",
        choices=BANDWIDTH_DIRECTIONS,
        default=BANDWIDTH_DIRECTIONS[0],
        help="the NDOB's direction whose cut-off --bandwidth sets (default: %(default)s)",
    )
    gain.add_argument(
        "--observer",
        choices=tuple(OBSERVERS),
        default="ndob",
        help="(default: %(default)s)",
    )
    gain.add_argument("--dt", type=float, default=1e-3, help="sample period [s] (default: %(default)s)")
    gain.add_argument("--samples", type=int, default=200, help="random configurations (default: %(default)s)")
    gain.add_argument("--floating-base", action="store_true", help="add a free-flyer root joint")
    gain.set_defaults(func=cmd_gain)

    estimate = sub.add_parser(
        "estimate",
        help="external joint torques (and tool wrench) from a recorded joint log",
        description="Estimate the external joint torques (and the tool wrench) over a recorded joint log. A "
        ".csv, .npz or .parquet output is estimated chunk by chunk, in memory that stays bounded however long "
        "the log, unless --plot or --tare is given (both need the whole estimate in memory; .parquet then is "
        "refused).",
    )
    _log_arguments(estimate)
    add_gain_arguments(estimate)
    add_discretization(estimate)
    add_friction(estimate)
    estimate.add_argument("--frame", default=None, help="also estimate the force/torque at this frame (e.g. tool0)")
    add_wrench(estimate)
    estimate.add_argument("--plot", default=None, help="save a PNG of the estimates against time")
    add_velocity(estimate)
    estimate.add_argument(
        "--tare",
        type=_tare_interval,
        default=None,
        metavar="auto|T0:T1",
        help="subtract the mean estimate over a still, untouched interval (auto: the first of 0.5 s); "
        "removes a constant bias, not a pose-dependent one (that needs 'nldob identify')",
    )
    add_output(
        estimate,
        "output .csv, .npz or .parquet (bounded memory unless --plot or --tare; .parquet needs pyarrow), "
        "or for ROS tools .mcap, .bag (ROS 1) or a new directory name (a ROS 2 bag)",
    )
    add_quiet(estimate)
    estimate.set_defaults(func=cmd_estimate)

    identify = sub.add_parser("identify-friction", help="fit joint friction on a contact-free log (YAML)")
    _log_arguments(identify)
    identify.add_argument("--cutoff", type=float, default=10.0, help="low-pass cut-off [Hz] (default: %(default)s)")
    identify.add_argument("--min-speed", type=float, default=0.05, help="slowest sample used (default: %(default)s)")
    add_output(identify, "output friction .yaml")
    add_quiet(identify)
    identify.set_defaults(func=cmd_identify_friction)
    identify_commands.add_parsers(sub)
    validate = sub.add_parser(
        "validate", help="MuJoCo cross-check and noise / model-error / gain studies: md + PNG + JSON"
    )
    add_out_dir(validate, "directory for validation.md, validation.json and the figures")
    validate.add_argument("--quick", action="store_true", help="shorter runs (a few minutes instead of many)")
    add_quiet(validate)
    validate.set_defaults(func=cmd_validate)
    studies = validate.add_subparsers(title="other studies", dest="study", metavar="{real}")
    real = studies.add_parser("real", help="accuracy on real recordings (examples/real_data converts them): md + JSON")
    real.add_argument("--data", required=True, help="directory holding lwr4/ and/or panda/ (the converters' output)")
    add_out_dir(real, "directory for real_data.md and real_data.json (default: the current one)", required=False)
    real.add_argument("--bandwidth", type=float, default=10.0, help="observer bandwidth [Hz] (default: %(default)s)")
    real.add_argument("--pushes", type=int, default=8, help="flange pushes per robot (default: %(default)s)")
    real.add_argument("--force", type=float, default=20.0, help="peak force of a push [N] (default: %(default)s)")
    real.add_argument(
        "--dataset",
        action="append",
        default=[],
        metavar="NAME",
        help="study only this dataset of --data, lwr4 or panda (repeatable; default: every one present)",
    )
    add_robot_variant(real, logs=False)  # applied to each dataset's models, e.g. --remove-subtree panda_hand
    add_quiet(real)
    real.set_defaults(func=cmd_validate_real, required_output=None)
    paper = sub.add_parser("paper", help="reproduce the paper's haptic experiments in simulation, with a report")
    add_out_dir(paper, "directory for report.md, report.json and the PNG figures")
    paper.add_argument(
        "--quick", action="store_true", help="shorter runs, coarser searches; the report says what not to trust"
    )
    paper.add_argument(
        "--json", action="store_true", help="print report.json on standard output (the human lines go to stderr)"
    )
    add_quiet(paper)
    paper.set_defaults(func=cmd_paper)

    bench = sub.add_parser("bench", help="time every observer per sample against one pinocchio.aba call")
    bench.add_argument("--quick", action="store_true", help="short loops, few repeats (noisier, seconds)")
    bench.add_argument(
        "--robots", nargs="+", metavar="NAME", help="robots of the main table (default: slider ur5 panda talos)"
    )
    bench.add_argument("--no-dof-table", action="store_true", help="skip the cost-versus-DoF table")
    bench.add_argument(
        "--backend",
        choices=BACKENDS,
        default="auto",
        help="the NDOB's and the momentum observer's kernels in the robot and DoF tables: auto (compiled when "
        "installed by `pip install ./kernels`), python or compiled; the contact detector's rows run auto's",
    )
    add_quiet(bench)
    bench.set_defaults(func=cmd_bench)
    batch_command.add_parser(sub)
    compare_command.add_parser(sub)
    events_command.add_parser(sub)
    live_command.add_parser(sub)
    for command in sub.choices.values():  # usage errors found after parsing are the command's (main)
        command.set_defaults(command_parser=command)
    return parser


def _log_arguments(parser: argparse.ArgumentParser) -> None:
    """The log to read, ``--robot`` and how the log is read."""
    parser.add_argument("log", help=LOG_HELP)
    add_robot(parser)
    add_log_reading(parser)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``nldob`` command; returns the exit code."""
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    problem = f"unrecognized arguments: {' '.join(unknown)}" if unknown else None
    problem = problem or missing_output(args) or gain_problem(args)
    if problem is not None:
        args.command_parser.error(problem)  # a usage error: "nldob COMMAND: error: ..." after its usage, exit 2
    try:
        return int(args.func(args))
    except NldobError as error:
        print(f"nldob {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
