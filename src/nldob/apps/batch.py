"""``nldob batch``: many logs (or one long log in time-parallel segments) estimated on Dask, Parquet out.

The command is registered by :mod:`nldob.apps.cli` (:func:`add_parser`) and
runs :func:`nldob.batch.estimate_many`. This module imports only argparse at
load time: ``nldob.batch`` (Dask, pyarrow: the ``batch`` extra) is imported
when the command runs, so that the other commands start fast and work
without the extra. Exit codes: 0 when every log is ok or skipped, 1 when any
failed (each printed with its reason; the others are still done), 2 on bad
arguments (argparse's, or the library's one-line error).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Any

from nldob.apps.gain_options import add_gain_arguments, bandwidth_direction, observer_options, parameter_line
from nldob.apps.progress_bar import ProgressBar
from nldob.apps.vocabulary import (
    add_discretization,
    add_friction,
    add_log_reading,
    add_out_dir,
    add_quiet,
    add_robot,
    add_wrench,
    extra_joints,
    robot_of,
)
from nldob.io.chunks import CHUNK_ROWS


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``batch`` subcommand to ``subparsers`` (the result of ``add_subparsers``)."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "batch", help="estimate many logs (or one long log in segments) on Dask; Parquet out, resumable"
    )
    parser.add_argument(
        "inputs", nargs="+", metavar="INPUT", help="log files, directories (searched recursively) or glob patterns"
    )
    add_robot(parser)
    add_gain_arguments(parser)
    add_out_dir(parser, "output directory (estimates/, summary.csv)")
    add_discretization(parser)
    add_friction(parser)
    parser.add_argument("--frame", default=None, help="also estimate the force/torque at this frame (e.g. tool0)")
    add_wrench(parser)
    add_log_reading(parser)
    parser.add_argument("--workers", type=int, default=None, help="local worker processes (default: the cores)")
    parser.add_argument(
        "--scheduler", default=None, metavar="ADDRESS", help="an existing Dask scheduler, tcp://HOST:PORT"
    )
    parser.add_argument(
        "--segments", type=int, default=1, metavar="N", help="estimate each log in N time-parallel segments"
    )
    parser.add_argument(
        "--tolerance",
        type=float,
        default=1e-6,
        help="segments: the warm-up makes the initial error decay below this fraction (default: %(default)s)",
    )
    parser.add_argument(
        "--chunk-rows",
        type=int,
        default=CHUNK_ROWS,
        metavar="ROWS",
        help="samples read at a time (default: %(default)s)",
    )
    add_quiet(parser)
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Run the batch; print failures, warnings and the counts; return the exit code."""
    try:
        batch = importlib.import_module("nldob.batch")
    except ImportError as error:
        print(f'nldob batch: error: needs the batch extra (pip install "nldob[batch]"): {error}', file=sys.stderr)
        return 2
    options = observer_options(args)  # the observer's figures, as nldob estimate builds them
    line = parameter_line(args.observer, options)
    if line is not None:
        print(line)
    bar = ProgressBar("batch", unit="logs", quiet=args.quiet)

    def report(outcome: Any) -> None:
        lines = [f"warning: {line}" for line in outcome.warnings]
        if outcome.row.status == "failed":
            lines.append(f"failed: {outcome.row.log}: {outcome.row.error}")
        if lines:  # end the bar's line first (close() does nothing when no bar is drawn)
            bar.close()
        for line in lines:
            print(f"nldob batch: {line}", file=sys.stderr)

    try:
        summary = batch.estimate_many(
            args.inputs,
            robot_of(args),
            args.gain,
            out=args.out,
            bandwidth=args.bandwidth,
            observer=args.observer,
            discretization=args.discretization,
            options=options,
            friction=args.friction,
            frame=args.frame,
            wrench_mode=args.wrench,
            bandwidth_direction=bandwidth_direction(args),
            topic=args.topic,
            extra_joints=extra_joints(args),
            clock=args.clock,
            lock_missing=args.lock_missing,
            scheduler=args.scheduler,
            workers=args.workers,
            segments=args.segments,
            tolerance=args.tolerance,
            rows=args.chunk_rows,
            progress=bar,
            report=report,
            note=lambda line: print(f"note: {line}", file=sys.stderr),
        )
    except OSError as error:
        print(f"nldob batch: error: {error}", file=sys.stderr)
        return 2
    finally:
        bar.close()
    print(f"{summary}; summary written to {summary.path}")
    return int(summary.exit_code)
