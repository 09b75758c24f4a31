"""What ``nldob bench`` times: the robots, the observers, and the whole run as text.

For each robot, in one process and at the same states, per sample: the
**floor** (one ``pinocchio.aba`` call, the model's forward dynamics), ``update``
for every discretization of the NDOB and the momentum observer, ``estimate`` over a log divided by
its length, ``update_block`` over the same log with a step per sample (all equal
to ``dt``, and jittered stamps: ``dt`` +- :data:`~nldob.apps.bench.timing.JITTER`,
uniform), and the straightforward implementation of the default observer
(:mod:`nldob.apps.bench.baseline`). ``backend`` chooses the NDOB's kernels and the momentum
observer's (every discretization of both): ``"auto"``, ``"python"`` or ``"compiled"``
(``pip install ./kernels``). No BLAS-heavy numpy call is timed (the matrices are at most
38 x 38), so BLAS threading settings do not matter.
"""

from __future__ import annotations

import os
import platform
from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin

from nldob.apps.bench import contact
from nldob.apps.bench.baseline import Straightforward
from nldob.apps.bench.memory import MOMENTUM_GAIN, NDOB_GAIN, memory_report
from nldob.apps.bench.tables import RobotBench, format_dof_table, format_robot_table
from nldob.apps.bench.timing import jittered_steps, per_sample, sample_log
from nldob.apps.progress_bar import Stages
from nldob.exceptions import UnknownRobotError
from nldob.model import RobotModel
from nldob.observers import (
    MomentumObserver,
    NonlinearDisturbanceObserver,
    Observer,
    backends,
    momentum_steps,
    nonlinear,
)
from nldob.robots import load_robot
from nldob.typing import Backend

#: The robots of the main table: (label, load_robot name, floating_base).
ROBOTS: tuple[tuple[str, str, bool], ...] = (
    ("slider", "slider", False),
    ("ur5", "ur5", False),
    ("panda", "panda", False),
    ("talos", "talos", False),
)
#: Robots for the cost-versus-DoF table, from 1 to 38 velocity coordinates.
DOF_ROBOTS: tuple[tuple[str, str, bool], ...] = (
    ("slider", "slider", False),
    ("double_pendulum", "double_pendulum", False),
    ("ur5", "ur5", False),
    ("kinova", "kinova", False),
    ("panda", "panda", False),
    ("solo12", "solo12", False),
    ("solo12 floating", "solo12", True),
    ("talos_legs", "talos_legs", False),
    ("talos", "talos", False),
    ("talos floating", "talos", True),
)
EULER_GAIN = 1e-3  # forward Euler must stay below 2 lambda_min / dt on every robot (Talos' fingers are light)


def observers(robot: RobotModel, dt: float, backend: Backend = "auto") -> dict[str, Observer]:
    """Every observer and discretization, by the name the tables show; the NDOB's and momentum's from ``backend``."""
    out: dict[str, Observer] = {}
    for name in nonlinear.DISCRETIZATIONS:
        gain = EULER_GAIN if name == "euler" else NDOB_GAIN
        out[f"ndob {name}"] = NonlinearDisturbanceObserver(
            robot, dt, gain=gain, discretization=name, on_unstable="warn", backend=backend
        )
    for name in momentum_steps.DISCRETIZATIONS:
        out[f"momentum {name}"] = MomentumObserver(robot, dt, gain=MOMENTUM_GAIN, discretization=name, backend=backend)
    return out


def bench_robot(
    label: str, robot: RobotModel, samples: int = 500, repeat: int = 7, dt: float = 1e-3, backend: Backend = "auto"
) -> RobotBench:
    """Time the floor, the straightforward observer, every ``update`` and ``estimate`` on one robot.

    Args:
        label: Name shown in the table.
        robot: The robot.
        samples: Length of the log the loops run over (the same states for every timing).
        repeat: Round-robin repeats of every loop; the median and minimum are kept.
        dt: Sample period.
        backend: The NDOB's kernels (:func:`observers`).
    """
    Q, V, TAU = sample_log(robot, samples, dt=dt)
    rows = list(zip(Q, V, TAU, strict=True))
    uniform, jittered = np.full(samples, dt), jittered_steps(samples, dt)
    model, data = robot.model, robot.model.createData()
    aba = pin.aba
    naive, lean = Straightforward(robot, NDOB_GAIN, dt), Straightforward(robot, NDOB_GAIN, dt, lean=True)

    def floor() -> None:
        for q, v, tau in rows:
            aba(model, data, q, v, tau)

    def straightforward() -> None:
        for q, v, tau in rows:
            naive.update(q, v, tau)

    def straightforward_lean() -> None:
        for q, v, tau in rows:
            lean.update(q, v, tau)

    runs: list[tuple[str, Callable[[], object]]] = [
        ("floor", floor),
        ("straightforward", straightforward),
        ("straightforward, lean", straightforward_lean),
    ]
    for name, obs in observers(robot, dt, backend).items():

        def updates(obs: Observer = obs) -> None:
            obs.reset()
            for q, v, tau in rows:
                obs.update(q, v, tau)

        def batch(obs: Observer = obs) -> None:
            obs.estimate(Q, V, TAU)

        def block(obs: Observer = obs) -> None:
            obs.reset()
            obs.update_block(Q, V, TAU, uniform)

        def block_jittered(obs: Observer = obs) -> None:
            obs.reset()
            obs.update_block(Q, V, TAU, jittered)

        runs += [(f"{name} update", updates), (f"{name} estimate", batch)]
        runs += [(f"{name} update_block, dt per sample", block), (f"{name} update_block, jittered", block_jittered)]
    floor_timing, straightforward_timing, lean_timing, *timings = per_sample(runs, samples, repeat)
    return RobotBench(label, robot.nv, floor_timing, straightforward_timing, lean_timing, timings)


def machine() -> str:
    """Python, Pinocchio and numpy versions and the processor count."""
    return (
        f"python {platform.python_version()}, pinocchio {pin.__version__}, numpy {np.__version__}, "
        f"{os.cpu_count()} cores, {platform.machine()} {platform.system()}"
    )


def run(
    robots: Sequence[str] | None = None,
    quick: bool = False,
    dof_table: bool = True,
    progress: Stages | None = None,
    backend: Backend = "auto",
) -> str:
    """The whole benchmark as text: per-robot tables, the DoF table and the memory checks.

    Args:
        robots: Labels from :data:`ROBOTS` (default: all of them).
        quick: Short loops and few repeats (seconds instead of minutes); noisier.
        dof_table: Also time the robots of :data:`DOF_ROBOTS`.
        progress: Told as each stage starts (a robot's table, the DoF table, the contact detector, memory).
        backend: The NDOB's and the momentum observer's kernels in the robot and DoF tables (:func:`observers`),
            shown in the title.
    """
    tell = progress or (lambda name, done, total: None)
    samples, repeat = (100, 3) if quick else (500, 9)
    chosen = [entry for entry in ROBOTS if robots is None or entry[0] in robots]
    unknown = set(robots or ()) - {label for label, _, _ in ROBOTS} - {label for label, _, _ in DOF_ROBOTS}
    if unknown:
        raise UnknownRobotError(f"unknown benchmark robot(s) {sorted(unknown)}; choose from {[r[0] for r in ROBOTS]}")
    loaded = {label: load_robot(name, floating_base=floating) for label, name, floating in chosen}
    total = len(loaded) + 3
    results: list[RobotBench] = []
    for finished, (label, robot) in enumerate(loaded.items()):
        tell(label, finished, total)
        results.append(bench_robot(label, robot, samples, repeat, backend=backend))
    kernels = "compiled" if backends.resolve(backend) is not None else "python"
    title = f"nldob bench ({'quick' if quick else 'full'}, kernels {kernels}): {machine()}"
    parts = [title, "", format_robot_table(results)]
    tell("cost against DoF", len(loaded), total)
    if dof_table:
        dof_results = []
        for label, name, floating in DOF_ROBOTS:
            if quick and label not in ("slider", "panda", "talos"):
                continue
            done = next((res for res in results if res.label == label), None)
            robot = loaded.get(label) or load_robot(name, floating_base=floating)
            dof_results.append(done or bench_robot(label, robot, samples, repeat, backend=backend))
        parts += ["cost per sample against DoF (us; x = ratio to aba)", format_dof_table(dof_results), ""]
    tell("contact detector", len(loaded) + 1, total)
    parts.append("contact detector, per sample (nldob.ContactDetector.update; x = ratio to aba in the same run)")
    for name in [name for label, name, floating in chosen if not floating and label in ("ur5", "panda")]:
        parts += [contact.table(name, contact.bench(name, *((300, 3) if quick else (2000, 9)))), ""]
    tell("memory", len(loaded) + 2, total)
    parts.append("memory (tracemalloc)")
    for label, robot in loaded.items():
        lengths = (1500, 3000) if quick else (3000, 6000)  # beyond one 1024-sample block of estimate
        parts += [str(report) for report in memory_report(label, robot, lengths=lengths)]
    tell("done", total, total)
    return "\n".join(parts)
