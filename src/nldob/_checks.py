"""Input checks shared by the public functions.

Each check either returns a float64 array of the expected shape or raises the
library's error naming the argument, its shape and what was expected. They
never use ``assert`` (which vanishes under ``python -O``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from nldob.exceptions import DimensionError, InvalidParameterError, NonFiniteError
from nldob.typing import Matrix, Vector


def as_array(name: str, value: Any) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise DimensionError(f"{name} must be numeric, got {value!r:.80}") from error
    return array


def vector(name: str, value: Any, size: int) -> Vector:
    """Return ``value`` as a finite float vector of length ``size``."""
    array = as_array(name, value)
    if array.shape != (size,):
        raise DimensionError(f"{name} has shape {array.shape}, expected ({size},)")
    if not np.isfinite(array).all():
        bad = int(np.flatnonzero(~np.isfinite(array))[0])
        raise NonFiniteError(f"{name}[{bad}] is {array[bad]}, expected a finite number")
    return array


def samples(name: str, value: Any, width: int | tuple[int, ...], length: int | None = None) -> Matrix:
    """Return ``value`` as a finite ``(N, width)`` array; ``width`` may list the accepted widths."""
    widths = (width,) if isinstance(width, int) else width
    array = as_array(name, value)
    expected = " or ".join(f"(N, {w})" for w in widths)
    if array.ndim != 2 or array.shape[1] not in widths:
        raise DimensionError(f"{name} has shape {array.shape}, expected {expected}")
    if length is not None and array.shape[0] != length:
        raise DimensionError(f"{name} has {array.shape[0]} rows, expected {length} (one per sample)")
    if not np.isfinite(array).all():
        row, column = (int(i) for i in np.argwhere(~np.isfinite(array))[0])
        raise NonFiniteError(f"{name}[{row}, {column}] is {array[row, column]}, expected a finite number")
    return array


def positive(name: str, value: Any) -> float:
    """Return ``value`` as a finite float > 0."""
    try:
        number = float(value)
    except (TypeError, ValueError) as error:
        raise InvalidParameterError(f"{name} must be a positive number, got {value!r}") from error
    if not math.isfinite(number) or number <= 0.0:
        raise InvalidParameterError(f"{name} must be a positive finite number, got {value!r}")
    return number


def positive_vector(name: str, value: Any, size: int) -> Vector:
    """Return a scalar or per-coordinate ``value`` as a vector of ``size`` finite numbers > 0."""
    array = as_array(name, value)
    if array.ndim == 0:
        array = np.full(size, float(array))
    if array.shape != (size,):
        raise DimensionError(f"{name} has shape {array.shape}, expected a scalar or ({size},)")
    if not np.isfinite(array).all() or (array <= 0.0).any():
        raise InvalidParameterError(f"{name} must be positive and finite, got {array}")
    return array
