"""Writing an :class:`~nldob.estimation.pipeline.Estimate`: a CSV or NPZ table, or ROS messages, by the target's name.

**Tables** (``.csv``, ``.npz``). CSV columns: ``t``, ``external_effort.J``
per joint and, when a frame was given, ``force.x|y|z`` and ``torque.x|y|z``
(the wrench at the frame, world-aligned axes), ``observable.fx|fy|fz|mx|my|mz``
(1 where the joints observe that axis: :mod:`nldob.wrench`), ``singular`` (1 where the
wrench's damped least squares was active, a damped value rather than a
measurement, else 0) and ``sigma_min`` (the smallest singular value of the
frame's Jacobian). The NPZ has the arrays ``t``, ``external_effort``,
``joint_names``, ``start_ns`` (the epoch of ``t = 0`` in integer
nanoseconds) and, with a frame, ``force``, ``torque``, ``observable`` (N x 6
bool), ``singular`` (bool),
``sigma_min`` and ``frame``. Written by the writers that stream an estimate
(:func:`nldob.streaming.writers.open_writer`): one writer per format, whether the rows
come at once or a chunk at a time.

**ROS** (``.mcap``, a ROS 1 ``.bag``, or a name without extension for a ROS 2
bag directory): ``/external_effort`` (``sensor_msgs/msg/JointState``) and,
with a frame, ``/external_wrench`` (``geometry_msgs/msg/WrenchStamped``) and
``/external_wrench_singular`` (``std_msgs/msg/Bool``), the wrench in the
axes of its frame (:attr:`~nldob.estimation.pipeline.Estimate.frame_rotation`;
the tables are world-aligned), stamped
``start_ns + round(1e9 t)`` so that they line up with the original bag;
written by :func:`nldob.io.ros_output.write_ros_estimate`. The values are the
estimate's float64 numbers, the same as the NPZ's.

Either way nothing is left behind on error. :func:`summary` is the text a
command prints about an estimate.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

import numpy as np

from nldob.estimation.peaks import Peaks, describe
from nldob.estimation.pipeline import Estimate
from nldob.exceptions import InvalidParameterError
from nldob.io.ros_output import Storage, check_ros_target, ros_format, write_ros_estimate
from nldob.io.writers import FORMATS, Inputs, atomic_path, check_finite_output, output_format
from nldob.streaming.writers import open_writer
from nldob.wrench import WrenchResult

#: What an estimate is written as: a CSV / NPZ table or ROS messages.
EstimateTarget = Literal["table", "ros"]


def estimate_target(path: str | os.PathLike[str]) -> EstimateTarget:
    """Whether ``path`` names a table or a ROS output, or raise before any work is done.

    Raises:
        InvalidParameterError: An extension that is neither, or an existing ROS 2 bag directory.
    """
    suffix = Path(path).suffix.lower()
    if suffix in FORMATS:
        return "table"
    if ros_format(path) is None:
        raise InvalidParameterError(
            f"cannot write {os.fspath(path)}: the extension must be .csv or .npz (a table), .mcap or .bag "
            f"(ROS 2 MCAP, ROS 1 bag), or none (a ROS 2 bag directory), got {suffix!r}"
        )
    check_ros_target(path)
    return "ros"


def write_estimate(
    path: str | os.PathLike[str], estimate: Estimate, storage: Storage = "sqlite3", inputs: Inputs = ()
) -> Path:
    """Write ``estimate`` as CSV, NPZ or ROS messages by the name of ``path`` (see the module docstring).

    Args:
        path: ``.csv``, ``.npz``, ``.mcap``, ``.bag`` or a new directory name (a ROS 2 bag).
        estimate: The estimate.
        storage: The storage of a ROS 2 bag directory (``"sqlite3"`` or ``"mcap"``).
        inputs: More files the output must never replace (:func:`nldob.io.writers.check_output`), besides
            the estimate's own :attr:`~nldob.estimation.pipeline.Estimate.sources` (its log, URDF and friction
            YAML), which are always protected.

    Returns:
        ``path``.

    Raises:
        InvalidParameterError: A target that is neither (see :func:`estimate_target`).
        OutputFileError: ``path`` is one of the estimate's sources or of ``inputs``.
    """
    inputs = (*estimate.sources, *inputs)
    if estimate_target(path) == "ros":
        return write_ros_estimate(
            path,
            estimate.t,
            estimate.joint_names,
            estimate.external_effort,
            frame=estimate.frame if estimate.wrench is not None else None,
            wrench=estimate.wrench,
            rotation=_rotation(path, estimate),
            singular=estimate.singular if estimate.wrench is not None else None,
            start_ns=estimate.start_ns,
            storage=storage,
            inputs=inputs,
        )
    suffix = output_format(path)
    frame = estimate.frame if estimate.wrench is not None else None
    wrench = None
    check_finite_output(os.fspath(path), "external_effort", estimate.external_effort)
    if estimate.wrench is not None:
        check_finite_output(os.fspath(path), "wrench", estimate.wrench)
        if estimate.singular is None or estimate.sigma_min is None or estimate.observable is None:
            raise InvalidParameterError(
                f"cannot write {os.fspath(path)}: an estimate with a wrench needs its singular, sigma_min and "
                "observable (as estimate_log gives them: nldob.wrench.contact_wrench_result)"
            )
        wrench = WrenchResult(estimate.wrench, estimate.singular, estimate.sigma_min, observable=estimate.observable)
    with atomic_path(path, inputs) as temporary:
        writer = open_writer(
            temporary,
            suffix,
            estimate.joint_names,
            frame,
            len(estimate.t),
            None,
            estimate.start_ns,
            estimate.effort_units,
        )
        try:
            writer.write(estimate.t, estimate.external_effort, wrench)
        except BaseException:
            writer.abort()
            raise
        writer.close()
    return Path(path)


def _rotation(path: str | os.PathLike[str], estimate: Estimate) -> np.ndarray | None:
    """The frame's orientation per sample that a ROS wrench needs, or raise if the estimate lacks it."""
    if estimate.wrench is None:
        return None
    if estimate.frame_rotation is None:
        raise InvalidParameterError(
            f"cannot write {os.fspath(path)}: a WrenchStamped is in the axes of its frame, and this estimate has "
            "no frame_rotation (as estimate_log gives it: nldob.wrench.contact_wrench_result)"
        )
    return estimate.frame_rotation


def estimate_peaks(estimate: Estimate) -> Peaks:
    """The peaks of a whole estimate (its rows taken as one piece)."""
    peaks = Peaks(estimate.joint_names, estimate.effort_units, estimate.frame if estimate.wrench is not None else None)
    flags = (estimate.singular, estimate.sigma_min, estimate.observable)
    peaks.add(estimate.t, estimate.external_effort, estimate.wrench, *flags)
    return peaks


def summary(estimate: Estimate | Peaks) -> str:
    """Lines for a command's output about an estimate, or the peaks of one gathered chunk by chunk.

    The peak external effort per joint and, with a frame, the peak force and where it was damped: see
    :func:`nldob.estimation.peaks.describe` (:attr:`nldob.streaming.StreamedEstimate.peaks` is such a
    :class:`~nldob.estimation.peaks.Peaks`).
    """
    return describe(estimate if isinstance(estimate, Peaks) else estimate_peaks(estimate))
