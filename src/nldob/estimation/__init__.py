"""External joint torques over a recorded log, and the files they are written to.

- :mod:`nldob.estimation.pipeline`: :func:`estimate_log` runs an observer over a
  :class:`~nldob.io.log.JointLog` (real time step per sample, gaps, friction model,
  wrench at a frame) and returns an :class:`Estimate`;
- :mod:`nldob.estimation.output`: :func:`write_estimate` writes it as CSV, NPZ or ROS messages;
  :func:`summary` describes it;
- :mod:`nldob.estimation.peaks`: the peaks :func:`summary` reports, gathered from the whole estimate or
  chunk by chunk (:func:`nldob.streaming.stream_estimate`).
"""

from nldob.estimation.output import estimate_target, summary, write_estimate
from nldob.estimation.pipeline import (
    GAINLESS,
    OBSERVERS,
    Estimate,
    ObserverOptions,
    Progress,
    Settings,
    estimate_log,
    make_observer,
)
from nldob.estimation.source import GAP_FACTOR, nominal_step

__all__ = [
    "GAINLESS",
    "GAP_FACTOR",
    "OBSERVERS",
    "Estimate",
    "ObserverOptions",
    "Progress",
    "Settings",
    "estimate_log",
    "estimate_target",
    "make_observer",
    "nominal_step",
    "summary",
    "write_estimate",
]
