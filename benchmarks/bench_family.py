"""Benchmark the family's observers on both backends: per sample, x one ``pinocchio.aba`` in the same run.

The Kalman, higher-order and sliding-mode observers (and the momentum observer for reference), ``update`` over a log,
``estimate`` and a jittered ``update_block``, the Python and compiled backends taken in turn, the best of
``--repeat`` rounds per row; the load average is printed (the machine may be shared). Run from a checkout::

    PYTHONPATH=src python benchmarks/bench_family.py [--robot panda] [--samples 1000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

import nldob
from nldob.apps import bench
from nldob.observers.registry import make_observer

#: The observers and their figures (a filter of some 10 Hz to 100 Hz on the Panda).
OBSERVERS: dict[str, tuple[str, dict[str, Any]]] = {
    "kalman": ("kalman", {"velocity_noise": 1e-3, "disturbance_rate": 10.0, "torque_noise": 0.1, "initial_std": 1.0}),
    "higher_order 2": ("higher_order", {"gain": 50.0, "order": 2}),
    "higher_order 3": ("higher_order", {"gain": 50.0, "order": 3}),
    "sliding_mode": ("sliding_mode", {"bandwidth_hz": 10.0, "amplitude": 1.0}),
    "momentum": ("momentum", {"gain": 50.0}),
}


def _best(run: Callable[[], object], repeat: int) -> float:
    """The fastest of ``repeat`` runs, in seconds."""
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    """Print a table: observer, backend, update / estimate / jittered block x one aba."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="panda")
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    robot = nldob.load_robot(args.robot)
    Q, V, TAU = bench.sample_log(robot, args.samples, seed=0, dt=1e-3)
    steps = 1e-3 + np.random.default_rng(0).uniform(-2e-5, 2e-5, args.samples)
    data = robot.model.createData()
    n = float(args.samples)
    rows: dict[tuple[str, str], list[float]] = {}
    for _ in range(args.repeat):
        for label, (name, figures) in OBSERVERS.items():
            for backend in ("python", "compiled"):
                obs = make_observer(robot, name, 1e-3, backend=backend, **figures)
                aba = _best(lambda: [pin.aba(robot.model, data, q, v, t) for q, v, t in zip(Q, V, TAU)], 1) / n

                def updates(obs: Any = obs) -> None:
                    obs.reset()
                    for q, v, t in zip(Q, V, TAU, strict=True):
                        obs.update(q, v, t)

                def block(obs: Any = obs) -> None:
                    obs.reset()
                    obs.update_block(Q, V, TAU, dt=steps)

                times = [_best(run, 1) / n / aba for run in (updates, lambda obs=obs: obs.estimate(Q, V, TAU), block)]
                best = rows.setdefault((label, backend), times)
                rows[(label, backend)] = [min(a, b) for a, b in zip(best, times, strict=True)]
    print(f"{args.robot}, {args.samples} samples, best of {args.repeat}; load average {os.getloadavg()}")
    print(f"| {args.robot} | backend | update | estimate | block, jittered dt |")
    print("| --- | --- | --- | --- | --- |")
    for (label, backend), (update, estimate, jittered) in rows.items():
        print(f"| {label} | {backend} | {update:.2f} | {estimate:.2f} | {jittered:.2f} |")


if __name__ == "__main__":
    main()
