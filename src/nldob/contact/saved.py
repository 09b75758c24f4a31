"""A calibrated contact detector saved to a file and loaded back: calibrate offline, detect live.

The file is JSON, one object (``format`` and ``version`` first; version 1):

- ``format``: ``"nldob contact calibration"``; ``version``: 1;
- ``robot``: the robot's name; ``joints``: its ``dof_names``, in order (a load checks them);
- ``observer``, ``gain``, ``discretization`` (``null``: the observer's default): the detector's observer;
- ``dt``: the sample period it was calibrated at [s]; ``feature_cutoff_hz``: the motion features' cut-off;
- ``min_duration``, ``release``, ``release_time`` [s], ``collision_factor`` (``null``: never a collision by
  level), ``collision_force`` [N] (``null``: none): the event rules;
- ``thresholds``: per joint ``{"offset", "speed", "acceleration"}``, the scale included;
- ``calibration``: how the scale was chosen (:class:`~nldob.contact.calibration.RateFit`'s fields), or ``null``.

Times are rounded to whole samples when the detector is built, so a detector loaded at the same ``dt``
has the same rules; :func:`load_calibration` takes another ``dt`` (a live stream's) if asked.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from nldob.contact.calibration import RateFit
from nldob.contact.detector import ContactDetector
from nldob.contact.thresholds import Thresholds
from nldob.exceptions import InvalidParameterError, LogFileNotFoundError, LogFormatError
from nldob.io.writers import Inputs, atomic_path
from nldob.model import RobotModel

FORMAT = "nldob contact calibration"
VERSION = 1


def calibration_dict(detector: ContactDetector) -> dict[str, Any]:
    """The file's object for ``detector`` (see the module docstring)."""
    rules = detector.rules
    return {
        "format": FORMAT,
        "version": VERSION,
        "robot": detector.robot.name,
        "joints": list(detector.robot.dof_names),
        "observer": detector.observer,
        "gain": detector.gain,
        "discretization": detector.discretization,
        "dt": detector.dt,
        "feature_cutoff_hz": detector.feature_cutoff_hz,
        "min_duration": detector.min_duration,
        "release": rules.release,
        "release_time": rules.release_samples * detector.dt,
        "collision_factor": None if math.isinf(rules.collision_factor) else rules.collision_factor,
        "collision_force": detector.collision_force,
        "thresholds": detector.thresholds.as_dict(),
        "calibration": None if detector.calibration is None else dataclasses.asdict(detector.calibration),
    }


def save_calibration(path: str | os.PathLike[str], detector: ContactDetector, inputs: Inputs = ()) -> Path:
    """Write ``detector``'s calibration to ``path`` (JSON, atomically; ``inputs`` are never overwritten)."""
    text = json.dumps(calibration_dict(detector), indent=2) + "\n"
    with atomic_path(path, inputs) as temporary:
        temporary.write_text(text, encoding="utf-8")
    return Path(path)


def _field(source: str, data: dict[str, Any], key: str, kinds: tuple[type, ...], optional: bool = False) -> Any:
    if key not in data:
        raise LogFormatError(f"{source}: no {key!r} in the calibration")
    value = data[key]
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, kinds):
        raise LogFormatError(f"{source}: {key} is {value!r}, expected {' or '.join(k.__name__ for k in kinds)}")
    return value


def load_calibration(
    path: str | os.PathLike[str], robot: RobotModel, dt: float | None = None, geometry: bool = False
) -> ContactDetector:
    """The detector saved in ``path``, for ``robot`` (its joints must be the file's).

    Args:
        path: The file of :func:`save_calibration` (or ``nldob events --save-calibration``).
        robot: The robot.
        dt: The sample period to run at (``None``: the calibration's).
        geometry: Localize on the collision geometry (a live detector does not localize: ``False``).

    Raises:
        LogFileNotFoundError: No such file.
        LogFormatError: Not JSON, another format or version, a missing or mistyped field, other joints.
    """
    source = os.fspath(path)
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise LogFileNotFoundError(f"calibration not found: {source}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise LogFormatError(f"{source}: not a JSON calibration ({error})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise LogFormatError(f'{source}: not an {FORMAT} (no "format": "{FORMAT}")')
    if data.get("version") != VERSION:
        raise LogFormatError(f"{source}: calibration version {data.get('version')!r}; this nldob reads {VERSION}")
    number = (int, float)
    joints = _field(source, data, "joints", (list,))
    if [str(name) for name in joints] != list(robot.dof_names):
        raise LogFormatError(f"{source}: calibrated for joints {joints}, not {robot.name}'s {list(robot.dof_names)}")
    table = _field(source, data, "thresholds", (dict,))
    try:
        columns = [[float(table[name][key]) for name in joints] for key in ("offset", "speed", "acceleration")]
    except (KeyError, TypeError, ValueError) as error:
        raise LogFormatError(f"{source}: thresholds need offset, speed and acceleration per joint ({error})") from None
    fit = _field(source, data, "calibration", (dict,), optional=True)
    try:
        calibration = None if fit is None else RateFit(**fit)
    except TypeError as error:
        raise LogFormatError(f"{source}: calibration: {error}") from None
    factor = _field(source, data, "collision_factor", number, optional=True)
    try:
        return ContactDetector(
            robot,
            Thresholds(tuple(robot.dof_names), *(np.array(column) for column in columns)),
            float(_field(source, data, "gain", number)),
            float(_field(source, data, "dt", number)) if dt is None else dt,
            _field(source, data, "observer", (str,)),
            _field(source, data, "discretization", (str,), optional=True),
            float(_field(source, data, "feature_cutoff_hz", number)),
            float(_field(source, data, "min_duration", number)),
            float(_field(source, data, "release", number)),
            float(_field(source, data, "release_time", number)),
            math.inf if factor is None else float(factor),
            _field(source, data, "collision_force", number, optional=True),
            geometry,
            calibration,
        )
    except InvalidParameterError as error:
        raise LogFormatError(f"{source}: {error}") from None
