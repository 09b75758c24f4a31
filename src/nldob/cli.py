"""The ``nldob`` command line: a thin layer over the library.

Each subcommand is one function ``cmd_<name>(args) -> int``; the parser is
built by :func:`build_parser`. Library errors become a one-line message on
standard error and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from nldob.exceptions import NldobError


def cmd_demo(args: argparse.Namespace) -> int:
    """Run the slider demo: print the error table and save the plot."""
    from nldob import demo

    result = demo.run(duration=args.duration)
    print(demo.table(result))
    path = demo.plot(result, Path(args.out))
    print(f"plot saved to {path.resolve()}")
    return 0


def cmd_robots(args: argparse.Namespace) -> int:
    """List the robot names ``load_robot`` accepts."""
    from nldob.model import BUILTIN_ROBOTS, example_robot_names

    print("built-in: " + ", ".join(sorted(BUILTIN_ROBOTS)))
    names = example_robot_names()
    print("example-robot-data: " + (", ".join(names) if names else "(not installed)"))
    return 0


def cmd_gain(args: argparse.Namespace) -> int:
    """Print the observer gain for a wanted bandwidth on a robot."""
    from nldob.bandwidth import gain_for_bandwidth
    from nldob.model import load_robot

    robot = load_robot(args.robot, floating_base=args.floating_base)
    print(gain_for_bandwidth(robot, args.bandwidth, dt=args.dt, samples=args.samples))
    return 0


def cmd_paper(args: argparse.Namespace) -> int:
    """Reproduce the paper's haptic experiments in simulation and write the report into ``--out``."""
    import time

    from nldob.haptics import experiments, report
    from nldob.haptics.parameters import Parameters

    start = time.perf_counter()

    def progress(message: str) -> None:
        print(f"[{time.perf_counter() - start:6.1f} s] {message}", file=sys.stderr, flush=True)

    resolution = experiments.QUICK if args.quick else experiments.FULL
    results = experiments.run_all(Parameters(), resolution, progress)
    progress("writing the report and figures")
    command = "nldob paper --out " + str(args.out) + (" --quick" if args.quick else "")
    written = report.write(results, Path(args.out), command, time.perf_counter() - start)
    progress(f"done: {len(written)} files in {Path(args.out).resolve()}")
    print(Path(args.out, "report.json").read_text(), end="")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = argparse.ArgumentParser(prog="nldob", description="External joint torques without a force sensor.")
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="simulate the paper's slider pushed by a known force and estimate it")
    demo.add_argument("--out", default="nldob-demo.png", help="where to save the PNG plot (default: %(default)s)")
    demo.add_argument("--duration", type=float, default=5.0, help="simulated seconds (default: %(default)s)")
    demo.set_defaults(func=cmd_demo)

    robots = sub.add_parser("robots", help="list the robot names load_robot accepts")
    robots.set_defaults(func=cmd_robots)

    gain = sub.add_parser("gain", help="observer gain for a wanted bandwidth, with its range over the workspace")
    gain.add_argument("robot", help="URDF path, 'slider' or an example-robot-data name")
    gain.add_argument("--bandwidth", type=float, required=True, help="wanted cut-off of the slowest direction [Hz]")
    gain.add_argument("--dt", type=float, default=1e-3, help="sample period [s] (default: %(default)s)")
    gain.add_argument("--samples", type=int, default=200, help="random configurations (default: %(default)s)")
    gain.add_argument("--floating-base", action="store_true", help="add a free-flyer root joint")
    gain.set_defaults(func=cmd_gain)

    paper = sub.add_parser("paper", help="reproduce the paper's haptic experiments in simulation, with a report")
    paper.add_argument("--out", required=True, help="directory for report.md, report.json and the PNG figures")
    paper.add_argument(
        "--quick", action="store_true", help="shorter runs and coarser searches (about a third the time)"
    )
    paper.set_defaults(func=cmd_paper)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``nldob`` command; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except NldobError as error:
        print(f"nldob {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
