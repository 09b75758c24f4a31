"""The estimation pipeline's cost per sample, as a ratio to one ``pinocchio.aba`` call in the same run.

    PYTHONPATH=src python benchmarks/bench_pipeline.py [--samples 1000000] [--robot panda] [--repeat 3]
        [--backend auto|python|compiled]

One smooth random log of ``--samples`` states of the robot on a uniform 1 kHz clock
(:func:`nldob.apps.bench.timing.sample_log`), and the same log with its stamps jittered
by up to +-20 us. In this one process, each figure the minimum over ``--repeat`` runs
(the least disturbed on a shared machine; the runs taken in turn, round-robin) divided by the
number of samples:

- the floor: one ``pinocchio.aba`` per sample at the log's states;
- the block kernels alone: ``update_block`` over the whole log (default NDOB, momentum);
- ``estimate_log`` on the log in memory (default NDOB), uniform and jittered, and with the momentum observer;
- the streamed estimate, an NPZ log on disk to Parquet (``stream_estimate``);
- ``nldob batch`` with one worker process (``estimate_many(..., workers=1)``): the run, and
  the cluster's start-up apart.

``--backend`` chooses the NDOB's and the momentum observer's kernels in every entry
(``ObserverOptions(backend=...)``; the compiled ones of ``pip install ./kernels``, or Python).
Ratios within the run are the meaningful numbers; the load average is printed before and after.
Nothing here is a test: a shared machine's times are not asserted anywhere.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

import nldob
from nldob.apps.bench.timing import sample_log
from nldob.exceptions import LogWarning
from nldob.io.log import JointLog
from nldob.observers import backends
from nldob.streaming import stream_estimate

NDOB_BANDWIDTH_HZ = 10.0
MOMENTUM_GAIN = 2 * np.pi * 10.0
JITTER = 20e-6


def round_robin(runs: dict[str, Callable[[], object]], repeat: int) -> dict[str, float]:
    """The shortest of ``repeat`` runs of each, in seconds; the runs taken in turn, so drifting load hits all alike."""
    times: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(repeat):
        for name, run in runs.items():
            start = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - start)
    return {name: min(spent) for name, spent in times.items()}


def main() -> None:
    """Time the pipeline's entries on one log; print seconds per sample and ratios to the ABA floor."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1_000_000)
    parser.add_argument("--robot", default="panda")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-batch", action="store_true", help="skip nldob batch (it starts a Dask cluster)")
    parser.add_argument(
        "--backend", choices=backends.BACKENDS, default="auto", help="the NDOB's and the momentum observer's kernels"
    )
    args = parser.parse_args()
    options = nldob.ObserverOptions(backend=args.backend)
    warnings.simplefilter("ignore", LogWarning)
    robot = nldob.load_robot(args.robot)
    n = args.samples
    print(f"load average before: {os.getloadavg()}")
    Q, V, TAU = sample_log(robot, n)
    if robot.nq != robot.nv:
        parser.error(f"{args.robot} has nq = {robot.nq} != nv = {robot.nv}: choose a robot whose q are joint angles")
    angles = Q
    t = 1e-3 * np.arange(n)
    rng = np.random.default_rng(1)
    jittered = t + rng.uniform(-JITTER, JITTER, n)
    log = JointLog(t, angles, V, TAU, tuple(robot.dof_names), "bench")
    jittered_log = JointLog(jittered, angles, V, TAU, tuple(robot.dof_names), "bench-jittered")
    gain = nldob.gain_for_bandwidth(robot, NDOB_BANDWIDTH_HZ).gain
    model, data = robot.model, robot.model.createData()

    def floor() -> None:
        aba = pin.aba
        for k in range(n):
            aba(model, data, Q[k], V[k], TAU[k])

    ndob = nldob.NonlinearDisturbanceObserver(robot, gain=gain, dt=1e-3, backend=args.backend)
    momentum = nldob.MomentumObserver(robot, gain=MOMENTUM_GAIN, dt=1e-3, backend=args.backend)

    def block(observer: nldob.Observer, steps: np.ndarray | None = None) -> Callable[[], object]:
        def run() -> object:
            observer.reset()
            return observer.update_block(Q, V, TAU, steps)

        return run

    steps = np.diff(jittered, prepend=jittered[0] - 1e-3)
    runs: dict[str, Callable[[], object]] = {"pinocchio.aba (floor)": floor}
    if hasattr(ndob, "update_block"):  # absent before the block kernels served the pipeline
        runs["NDOB update_block, uniform"] = block(ndob)
        runs["NDOB update_block, jittered"] = block(ndob, steps)
        runs["momentum update_block, uniform"] = block(momentum)
        runs["momentum update_block, jittered"] = block(momentum, steps)
    else:
        runs["NDOB estimate (batch), uniform"] = lambda: ndob.estimate(Q, V, TAU)
        runs["momentum estimate (batch), uniform"] = lambda: momentum.estimate(Q, V, TAU)
    runs["estimate_log, uniform"] = lambda: nldob.estimate_log(log, robot, gain, options=options)
    runs["estimate_log, jittered"] = lambda: nldob.estimate_log(jittered_log, robot, gain, options=options)
    runs["estimate_log momentum, uniform"] = lambda: nldob.estimate_log(
        log, robot, MOMENTUM_GAIN, "momentum", options=options
    )
    with contextlib.ExitStack() as stack:
        folder = stack.enter_context(tempfile.TemporaryDirectory(prefix="nldob-bench-pipeline-"))
        source = Path(folder, "log.npz")
        nldob.write_log(source, log)
        out = Path(folder, "estimate.parquet")

        def streamed() -> None:
            out.unlink(missing_ok=True)
            stream_estimate(source, out, robot, gain, options=options)

        runs["stream_estimate NPZ -> Parquet"] = streamed
        started = 0.0
        if not args.no_batch:
            from distributed import Client, LocalCluster

            start = time.perf_counter()
            cluster = stack.enter_context(LocalCluster(n_workers=1, threads_per_worker=1, processes=True))
            client = stack.enter_context(Client(cluster))
            started = time.perf_counter() - start
            counter = iter(range(10**6))

            def batch() -> None:
                nldob.estimate_many(
                    [source],
                    args.robot,
                    gain,
                    out=Path(folder, f"batch{next(counter)}"),
                    client=client,
                    options=options,
                )

            runs["nldob batch, 1 worker (cluster running)"] = batch
        figures = round_robin(runs, args.repeat)
        if not args.no_batch:
            figures["nldob batch, 1 worker, with cluster start-up"] = (
                figures["nldob batch, 1 worker (cluster running)"] + started
            )
    floor_time = figures["pinocchio.aba (floor)"]
    print(
        f"{args.robot}, {n} samples at 1 kHz, NDOB c = {gain:.4g} ({NDOB_BANDWIDTH_HZ:g} Hz), K = {MOMENTUM_GAIN:.4g}, "
        f"NDOB backend {ndob.backend}, momentum backend {momentum.backend}"
    )
    print(f"{'what':48s} {'us/sample':>10s} {'x aba':>7s}")
    for name, seconds in figures.items():
        print(f"{name:48s} {1e6 * seconds / n:10.3f} {seconds / floor_time:7.2f}")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
