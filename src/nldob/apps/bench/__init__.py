"""``nldob bench``: the observers' cost per sample against one ``pinocchio.aba`` call, and their memory.

- :mod:`~nldob.apps.bench.timing`: the timers and the log they run over;
- :mod:`~nldob.apps.bench.baseline`: the straightforward observer a user would write;
- :mod:`~nldob.apps.bench.memory`: tracemalloc checks of ``update`` and ``estimate``;
- :mod:`~nldob.apps.bench.tables`: the tables;
- :mod:`~nldob.apps.bench.suite`: the robots and observers timed, and :func:`run`.

Results and the command are recorded in ``docs/speed.md``.
"""

from nldob.apps.bench.baseline import Straightforward
from nldob.apps.bench.memory import (
    MOMENTUM_GAIN,
    NDOB_GAIN,
    MemoryReport,
    estimate_peak,
    memory_report,
    update_growth,
)
from nldob.apps.bench.suite import DOF_ROBOTS, ROBOTS, bench_robot, machine, observers, run
from nldob.apps.bench.tables import RobotBench, format_dof_table, format_robot_table
from nldob.apps.bench.timing import JITTER, Timing, jittered_steps, per_sample, sample_log

__all__ = [
    "DOF_ROBOTS",
    "JITTER",
    "MOMENTUM_GAIN",
    "NDOB_GAIN",
    "ROBOTS",
    "MemoryReport",
    "RobotBench",
    "Straightforward",
    "Timing",
    "bench_robot",
    "estimate_peak",
    "format_dof_table",
    "format_robot_table",
    "jittered_steps",
    "machine",
    "memory_report",
    "observers",
    "per_sample",
    "run",
    "sample_log",
    "update_growth",
]
