"""The contact detector's cost per sample: ``ContactDetector.update`` against one ``pinocchio.aba``.

At the same states (random configurations and velocities) this times per sample the floor (one
``pinocchio.aba``), the detector's own observer ``update`` (the NDOB, default discretization) and
``ContactDetector.update`` quiet (no joint above its threshold), in contact (every joint above: each
sample isolates the link) and in contact with ``collision_force`` set (each sample also computes the
damped least-squares wrench at the isolated link; thresholds set so the collision is never declared,
the worst case). Minima and medians over round-robin repeats; ratios to the floor of the same run.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin

import nldob
from nldob.contact import ContactDetector, Thresholds

GAIN = 300.0  # N m s/rad; the cost does not depend on it


def _detector(robot: nldob.RobotModel, offset: float, collision_force: float | None = None) -> ContactDetector:
    names = tuple(robot.dof_names)
    zeros = np.zeros(robot.nv)
    thresholds = Thresholds(names, np.full(robot.nv, offset), zeros, zeros)
    return ContactDetector(
        robot, thresholds, GAIN, 1e-3, feature_cutoff_hz=10.0, collision_force=collision_force, geometry=False
    )


def _time(loop: Callable[[], None], samples: int) -> float:
    """Seconds per sample of one run of ``loop`` (which runs ``samples`` samples)."""
    start = time.perf_counter()
    loop()
    return (time.perf_counter() - start) / samples


def bench(name: str, samples: int, repeats: int) -> list[tuple[str, float, float]]:
    """Per-sample (label, minimum, median) of every timed operation on robot ``name``."""
    robot = nldob.load_robot(name)
    rng = np.random.default_rng(0)
    Q = np.array([robot.random_configuration(rng) for _ in range(samples)])
    V = rng.normal(scale=0.5, size=(samples, robot.nv))
    TAU = rng.normal(scale=1.0, size=(samples, robot.nv))
    model, data = robot.model, robot.model.createData()

    def floor() -> None:
        for k in range(samples):
            pin.aba(model, data, Q[k], V[k], TAU[k])

    observer = nldob.NonlinearDisturbanceObserver(robot, 1e-3, gain=GAIN)

    def observe() -> None:
        observer.reset()
        for k in range(samples):
            observer.update(Q[k], V[k], TAU[k])

    def detect(detector: ContactDetector) -> Callable[[], None]:
        detector.reset()  # once: later loops continue the stream, past the observer's settling samples

        def loop() -> None:
            for k in range(samples):
                detector.update(Q[k], V[k], TAU[k])

        return loop

    cases: list[tuple[str, Callable[[], None]]] = [
        ("pinocchio.aba (floor)", floor),
        ("observer update (NDOB)", observe),
        ("ContactDetector.update, quiet", detect(_detector(robot, 1e9))),
        ("ContactDetector.update, in contact", detect(_detector(robot, 1e-9))),
        ("... collision by force (wrench)", detect(_detector(robot, 1e-9, collision_force=1e12))),
    ]
    results: dict[str, list[float]] = {label: [] for label, _ in cases}
    for _ in range(repeats):  # round robin, so that a disturbance hits every case alike
        for label, loop in cases:
            results[label].append(_time(loop, samples))
    return [(label, min(values), statistics.median(values)) for label, values in results.items()]


def table(name: str, rows: Sequence[tuple[str, float, float]]) -> str:
    """The rows of one robot as text: microseconds per sample and the ratio to the floor."""
    floor = rows[0][1]
    lines = [f"{name}: {'':<36} {'min [us]':>9} {'median [us]':>12} {'x aba':>7}"]
    for label, minimum, median in rows:
        lines.append(f"  {label:<40} {1e6 * minimum:>9.2f} {1e6 * median:>12.2f} {minimum / floor:>7.2f}")
    return "\n".join(lines)
