"""Input checks shared by the public functions.

Each check either returns a float64 array of the expected shape (or the
number) or raises the library's error naming the argument, its shape and what
was expected. The annotations say what a caller should pass; at run time any
object is checked. They never use ``assert`` (which vanishes under ``python -O``).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from nldob.exceptions import DimensionError, InvalidParameterError, NonFiniteError
from nldob.typing import ArrayLike, Matrix, Vector


def real_array(name: str, value: ArrayLike) -> npt.NDArray[np.float64]:
    """Return ``value`` as a float64 array of any shape, or raise :class:`DimensionError` if it is not real numbers."""
    try:
        complex_values = np.iscomplexobj(value)
        array = None if complex_values else np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as error:
        raise DimensionError(f"{name} must be numeric, got {value!r:.80}") from error
    if array is None:
        raise DimensionError(f"{name} must be real numbers, got complex values {value!r:.80}")
    return array


def scalar(name: str, value: ArrayLike) -> float:
    """Return ``value`` as one float (NaN and infinity pass; the caller checks the domain)."""
    array = real_array(name, value)
    if array.ndim != 0:
        raise DimensionError(f"{name} has shape {array.shape}, expected a single number")
    return float(array)


def count(name: str, value: object, minimum: int = 0, maximum: int | None = None) -> int:
    """Return ``value`` as an int >= ``minimum`` (and <= ``maximum`` if given; bools and floats refused)."""
    number = None if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer) else int(value)
    if number is None or number < minimum or (maximum is not None and number > maximum):
        bound = f">= {minimum}" if maximum is None else f"from {minimum} to {maximum}"
        raise InvalidParameterError(f"{name} must be an integer {bound}, got {value!r:.40}")
    return number


def vector(name: str, value: ArrayLike, size: int) -> Vector:
    """Return ``value`` as a finite float vector of length ``size``."""
    array = real_array(name, value)
    if array.shape != (size,):
        raise DimensionError(f"{name} has shape {array.shape}, expected ({size},)")
    if not np.isfinite(array).all():
        bad = int(np.flatnonzero(~np.isfinite(array))[0])
        raise NonFiniteError(f"{name}[{bad}] is {array[bad]}, expected a finite number")
    return array


def samples(name: str, value: ArrayLike, width: int | tuple[int, ...], length: int | None = None) -> Matrix:
    """Return ``value`` as a finite ``(N, width)`` array; ``width`` may list the accepted widths."""
    widths = (width,) if isinstance(width, int) else width
    array = real_array(name, value)
    expected = " or ".join(f"(N, {w})" for w in widths)
    if array.ndim != 2 or array.shape[1] not in widths:
        raise DimensionError(f"{name} has shape {array.shape}, expected {expected}")
    if length is not None and array.shape[0] != length:
        raise DimensionError(f"{name} has {array.shape[0]} rows, expected {length} (one per sample)")
    if not np.isfinite(array).all():
        row, column = (int(i) for i in np.argwhere(~np.isfinite(array))[0])
        raise NonFiniteError(f"{name}[{row}, {column}] is {array[row, column]}, expected a finite number")
    return array


def positive(name: str, value: float) -> float:
    """Return ``value`` as a finite float > 0 (anything ``float()`` takes is tried)."""
    try:
        number = float(value)
    except (TypeError, ValueError) as error:
        raise InvalidParameterError(f"{name} must be a positive number, got {value!r}") from error
    if not math.isfinite(number) or number <= 0.0:
        raise InvalidParameterError(f"{name} must be a positive finite number, got {value!r}")
    return number


def positive_vector(name: str, value: ArrayLike, size: int) -> Vector:
    """Return a scalar or per-coordinate ``value`` as a vector of ``size`` finite numbers > 0."""
    array = real_array(name, value)
    if array.ndim == 0:
        array = np.full(size, float(array))
    if array.shape != (size,):
        raise DimensionError(f"{name} has shape {array.shape}, expected a scalar or ({size},)")
    if not np.isfinite(array).all() or (array <= 0.0).any():
        raise InvalidParameterError(f"{name} must be positive and finite, got {array}")
    return array


def choice(name: str, value: object, allowed: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``allowed``, else raise :class:`InvalidParameterError` listing them."""
    if not isinstance(value, str) or value not in allowed:
        raise InvalidParameterError(f"{name} {value!r} is not one of {allowed}")
    return value
