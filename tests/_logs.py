"""Helpers for the log tests: small simulated logs and files written with csv, numpy and rosbags directly.

The files are written here with the standard library, numpy and rosbags, not
with nldob's own writers, so the readers are tested against independent files.
Imported by its bare name, like :mod:`_robots` (see there).
"""

from __future__ import annotations

import csv
import functools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from _robots import robot as robot  # re-exported: some tests still import it from here
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Ros2Writer
from rosbags.typesys import Stores, get_typestore

import nldob
from nldob.simulation import TorqueLaw
from nldob.typing import Vector

#: A JointState message for :func:`write_bag`: ``stamp`` [ns], ``name``, ``position``, ``velocity``, ``effort``.
Message = dict[str, Any]
#: The UR5's posture around which the simulated logs move [rad].
UR5_POSTURE = np.array([0.0, -1.2, 1.4, -1.8, -1.571, 0.0])


def _tracking(ur5: nldob.RobotModel, amplitude: float) -> TorqueLaw:
    """Gravity + inertia-scaled PD (3 Hz, critically damped) tracking 0.5 Hz sines of ``amplitude`` [rad]."""
    omega = 2 * math.pi * 3.0

    def controller(t: float, q: Vector, v: Vector) -> Vector:
        reference = UR5_POSTURE + amplitude * np.sin(2 * math.pi * 0.5 * t + np.arange(6))
        tau: Vector = ur5.gravity(q) + ur5.inertia(q) @ (omega**2 * (reference - q) - 2 * omega * v)
        return tau

    return controller


@functools.cache
def pushed_ur5(duration: float = 1.0, substeps: int = 4) -> nldob.Trajectory:
    """A UR5 tracking 0.2 rad sines (:func:`_tracking`), pushed by a known joint torque (a 0.5 Hz raised cosine)."""
    ur5 = robot("ur5")

    def external(t: float) -> Vector:
        size = np.array([0.5, 4.0, 3.0, 1.0, 0.2, 0.05], dtype=np.float64)
        return size * (0.5 - 0.5 * math.cos(2 * math.pi * 0.5 * t))

    return nldob.simulate(ur5, _tracking(ur5, 0.2), external, UR5_POSTURE, np.zeros(6), duration, substeps=substeps)


def write_csv(path: Path, header: Sequence[str], rows: np.ndarray) -> Path:
    """Write a CSV with the csv module (repr of floats, so values round-trip exactly)."""
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        for row in rows:
            writer.writerow([repr(float(x)) for x in row])
    return path


def joint_state_csv(
    path: Path,
    t: np.ndarray,
    names: Sequence[str],
    position: np.ndarray,
    velocity: np.ndarray | None,
    effort: np.ndarray,
    order: Sequence[int] | None = None,
) -> Path:
    """A JointState-style CSV; ``order`` permutes the columns (``None``: t first, then field by field)."""
    header, columns = ["t"], [t]
    fields = [("position", position), ("velocity", velocity), ("effort", effort)]
    for field, values in fields:
        if values is None:
            continue
        for j, name in enumerate(names):
            header.append(f"{field}.{name}")
            columns.append(values[:, j])
    table = np.column_stack(columns)
    if order is not None:
        header = [header[k] for k in order]
        table = table[:, list(order)]
    return write_csv(path, header, table)


def write_bag(
    path: Path, messages: Sequence[Message], version: int = 2, storage: str = "sqlite3", topic: str = "/joint_states"
) -> Path:
    """Write ``sensor_msgs/JointState`` messages with rosbags.

    Each message is a dict with ``stamp`` (ns), ``name`` and ``position``,
    ``velocity``, ``effort`` (lists, possibly empty); ``received`` (ns)
    defaults to the stamp. ``version`` 1 writes a ROS 1 ``.bag`` (Noetic
    types), 2 a ROS 2 bag directory (Humble types, ``storage`` ``"sqlite3"`` or ``"mcap"``).
    """
    store = get_typestore(Stores.ROS1_NOETIC if version == 1 else Stores.ROS2_HUMBLE)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    msgtype = "sensor_msgs/msg/JointState"

    def build(message: Message) -> object:
        stamp = Time(sec=message["stamp"] // 1_000_000_000, nanosec=message["stamp"] % 1_000_000_000)
        header = Header(seq=0, stamp=stamp, frame_id="") if version == 1 else Header(stamp=stamp, frame_id="")
        arrays = {f: np.asarray(message.get(f, []), dtype=np.float64) for f in ("position", "velocity", "effort")}
        return JointState(header=header, name=list(message["name"]), **arrays)

    if version == 1:
        with Ros1Writer(path) as ros1:
            connection = ros1.add_connection(topic, msgtype, typestore=store)
            for message in messages:
                ros1.write(
                    connection,
                    _received(message),
                    store.serialize_ros1(build(message), msgtype),
                )
    else:
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        with Ros2Writer(path, version=9, storage_plugin=plugin) as ros2:
            connection = ros2.add_connection(topic, msgtype, typestore=store)
            for message in messages:
                ros2.write(
                    connection,
                    _received(message),
                    store.serialize_cdr(build(message), msgtype),
                )
    return path


def _received(message: Message) -> int:
    """When the bag received ``message`` [ns]: its ``received`` entry, else its stamp."""
    return int(message["received"] if "received" in message else message["stamp"])


def messages_from(
    t: np.ndarray, names: Sequence[str], position: np.ndarray, velocity: np.ndarray, effort: np.ndarray, t0_ns: int
) -> list[Message]:
    """One full JointState message per sample, stamped ``t0_ns + t``."""
    return [
        {
            "stamp": t0_ns + round(t[k] * 1e9),
            "name": list(names),
            "position": position[k].tolist(),
            "velocity": velocity[k].tolist(),
            "effort": effort[k].tolist(),
        }
        for k in range(len(t))
    ]


def sines(n: int, joints: int, dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """t, q and q' of q_j = 0.5 sin(pi t + j): |q''| <= 4.9 rad/s^2, |q'''| <= 15.5 rad/s^3."""
    t = dt * np.arange(n)
    phase = np.pi * t[:, None] + np.arange(joints)
    return t, 0.5 * np.sin(phase), 0.5 * np.pi * np.cos(phase)


#: Friction of the simulated UR5 for identification: viscous [N m s/rad], Coulomb [N m], effort offset [N m].
UR5_VISCOUS = np.array([0.8, 0.8, 0.6, 0.3, 0.3, 0.2])
UR5_COULOMB = np.array([1.5, 1.5, 1.0, 0.5, 0.4, 0.3])
UR5_OFFSET = np.array([0.2, -0.3, 0.1, 0.0, -0.05, 0.02])


@functools.cache
def ur5_with_friction(duration: float = 4.0) -> tuple[nldob.Trajectory, np.ndarray]:
    """A contact-free UR5 log with known friction (sines of 0.4 rad at 0.5 Hz); logged effort = tau + offset."""
    ur5 = nldob.load_robot("ur5")  # its own instance: its friction is changed
    ur5.set_friction(viscous=UR5_VISCOUS, coulomb=UR5_COULOMB)
    zero = np.zeros(6)
    trajectory = nldob.simulate(ur5, _tracking(ur5, 0.4), lambda t: zero, UR5_POSTURE, zero, duration, substeps=4)
    return trajectory, trajectory.tau + UR5_OFFSET


def annotated_csv(
    path: Path, header: Sequence[str], rows: Sequence[Sequence[object]], between: dict[int, Sequence[str]] | None = None
) -> list[int]:
    """Write a CSV with the csv module, with lines ``between[k]`` (comments, blank lines) written before row k.

    Cells are written as ``str`` (so an ``int`` is an integer cell and a float its repr); a key
    ``len(rows)`` puts lines after the last row.

    Returns:
        The file's (physical, 1-based) line number of each row.
    """
    between = between or {}
    numbers, line = [], 1
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(header)
        for k in range(len(rows) + 1):
            for text in between.get(k, ()):
                handle.write(text + "\n")
                line += 1
            if k < len(rows):
                writer.writerow([repr(float(x)) if isinstance(x, float) else str(x) for x in rows[k]])
                line += 1
                numbers.append(line)
    return numbers


def pushed_slider_log(path: Path, duration: float) -> Path:
    """An NPZ log of the slider, unactuated, pushed by 0.1 sin(t) N, sampled at 1 kHz."""
    slider = nldob.load_robot("slider")
    run = nldob.simulate(
        slider,
        torque=lambda t, q, v: np.zeros(1),
        external=lambda t: np.array([0.1 * np.sin(t)]),
        q0=slider.neutral(),
        v0=np.zeros(1),
        duration=duration,
    )
    nldob.write_log(path, run.to_log(slider))
    return path


def read_estimate_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """The header and the rows (N, columns) of an estimate CSV, its leading ``# units:`` comment skipped."""
    lines = [line for line in Path(path).read_text().splitlines() if not line.startswith("#")]
    return lines[0].split(","), np.loadtxt(lines[1:], delimiter=",", ndmin=2)
