"""What the detector reports: a contact event over a log, and the live state of a control loop.

Events are written as CSV (one row per event) or JSON (a list of objects) by
:func:`write_events`, chosen by the file's extension and written atomically.
CSV columns, in order: ``start``, ``end`` (s, log time), ``kind``
(``contact`` or ``collision``), ``link``, ``peak_time``, ``peak_force`` (N),
``force.x|y|z`` (N, world frame, at the peak), ``point.x|y|z`` (m, world
frame; empty where the contact cannot be localized), then ``detected`` (s,
when the event was declared), ``joints`` (the significant joints at the peak,
separated by ``;``), ``fit_residual`` (the localization's relative residual),
``localization`` (``surface``, ``line`` or ``none``), ``candidates`` (the
links whose fits explain the torques equally well, most proximal first,
separated by ``;``: ``link`` is the first, and more than one means the
torques cannot tell them apart), ``point_status`` (``fixed``: a point is
given; ``open``: the candidates' points are more than
:data:`nldob.contact.localization.POINT_SPREAD` apart, so none is; ``none``:
the torques fix no point) and ``point_spread`` (m, the largest distance
between the candidates' points; empty where a candidate has none).
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from nldob.exceptions import NonFiniteError
from nldob.io.writers import atomic_path, output_format
from nldob.typing import Vector

#: Extensions :func:`write_events` understands.
EVENT_FORMATS: tuple[str, ...] = (".csv", ".json")
#: CSV header of :func:`write_events`.
COLUMNS: tuple[str, ...] = (
    "start",
    "end",
    "kind",
    "link",
    "peak_time",
    "peak_force",
    "force.x",
    "force.y",
    "force.z",
    "point.x",
    "point.y",
    "point.z",
    "detected",
    "joints",
    "fit_residual",
    "localization",
    "candidates",
    "point_status",
    "point_spread",
)


@dataclass(frozen=True)
class ContactEvent:
    """One contact or collision found in a log.

    Attributes:
        start: Time the evidence began (a detecting joint's threshold first crossed), s.
        end: Last time a joint was still flagged, s.
        kind: ``"contact"`` or ``"collision"`` (the second threshold level was crossed).
        link: The URDF link the contact is isolated to.
        peak_time: Time of the largest residual in thresholds at rest (see ``ContactDetector.peak``), s.
        peak_force: Magnitude of the estimated contact force at the peak, N.
        force: Estimated contact force at the peak, world frame (3,), N.
        point: Estimated contact point at the peak, world frame (3,), m; ``None`` where not localized.
        detected: Time the event was declared (after the minimum duration), s.
        joints: Joints above their threshold at the peak.
        fit_residual: Relative residual of the point-force fit (0: the torques are explained exactly).
        localization: ``"surface"``, ``"line"`` (line of action, no geometry) or ``"none"``.
        candidates: The links the torques cannot tell apart, most proximal first (``link`` is the first).
        point_status: ``"fixed"``, ``"open"`` or ``"none"`` (see the module docstring).
        point_spread: Largest distance between the candidates' points (m), ``None`` where a candidate has none.
    """

    start: float
    end: float
    kind: str
    link: str
    peak_time: float
    peak_force: float
    force: Vector = field(repr=False)
    point: Vector | None
    detected: float
    joints: tuple[str, ...] = ()
    fit_residual: float | None = None
    localization: str = "none"
    candidates: tuple[str, ...] = ()
    point_status: str = "none"
    point_spread: float | None = None

    def row(self) -> dict[str, Any]:
        """The event as the CSV's columns (``None`` for an empty cell)."""
        point = [None, None, None] if self.point is None else [float(x) for x in self.point]
        values = [
            self.start,
            self.end,
            self.kind,
            self.link,
            self.peak_time,
            self.peak_force,
            *[float(x) for x in self.force],
            *point,
            self.detected,
            ";".join(self.joints),
            self.fit_residual,
            self.localization,
            ";".join(self.candidates),
            self.point_status,
            self.point_spread,
        ]
        return dict(zip(COLUMNS, values, strict=True))

    def as_dict(self) -> dict[str, Any]:
        """The event as a JSON object: ``force`` and ``point`` as lists (``point`` ``null`` if not localized)."""
        return {
            "start": self.start,
            "end": self.end,
            "kind": self.kind,
            "link": self.link,
            "peak_time": self.peak_time,
            "peak_force": self.peak_force,
            "force": [float(x) for x in self.force],
            "point": None if self.point is None else [float(x) for x in self.point],
            "detected": self.detected,
            "joints": list(self.joints),
            "fit_residual": self.fit_residual,
            "localization": self.localization,
            "candidates": list(self.candidates),
            "point_status": self.point_status,
            "point_spread": self.point_spread,
        }


@dataclass(frozen=True)
class ContactState:
    """The detector's state after one live sample.

    Attributes:
        active: Whether an event is on.
        kind: ``"contact"``, ``"collision"`` or ``None`` (no event).
        link: The link the contact is isolated to from the flagged joints (``None`` without an event).
        flags: Per joint, whether it is flagged (above its threshold, with hysteresis) (nv,).
        residual: The external-torque estimate r (nv,).
        threshold: The contact threshold of each joint at this sample (nv,).
    """

    active: bool
    kind: str | None
    link: str | None
    flags: np.ndarray = field(repr=False)
    residual: Vector = field(repr=False)
    threshold: Vector = field(repr=False)


def event_format(path: str | os.PathLike[str]) -> str:
    """``".csv"`` or ``".json"`` from the extension of ``path``, or raise before any work."""
    return output_format(path, EVENT_FORMATS, "events")


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.10g}"
    return str(value)


def write_events(path: str | os.PathLike[str], events: Sequence[ContactEvent]) -> Path:
    """Write events as CSV or JSON (see the module docstring); returns the path.

    Raises:
        InvalidParameterError: An extension other than ``.csv`` or ``.json``.
        NonFiniteError: A number of an event is NaN or infinite (nothing is written).
    """
    suffix = event_format(path)
    for number, event in enumerate(events, start=1):
        for column, value in event.row().items():
            if isinstance(value, float) and not math.isfinite(value):
                raise NonFiniteError(
                    f"not writing {os.fspath(path)}: event {number} ({event.kind} on {event.link} at "
                    f"{event.peak_time:.6g} s) has {column} = {value}; outputs must be finite"
                )
    with atomic_path(path) as temporary:
        if suffix == ".json":
            text = json.dumps([event.as_dict() for event in events], indent=1, allow_nan=False)
            temporary.write_text(text + "\n")
        else:
            with temporary.open("w", newline="") as handle:
                writer = csv.writer(handle)
                writer.writerow(COLUMNS)
                for event in events:
                    writer.writerow([_cell(value) for value in event.row().values()])
    return Path(path)
