"""Errors and warnings raised by nldob.

Every error subclasses :class:`NldobError` *and* the built-in exception a
caller would expect, so ``except ValueError`` keeps working. Messages carry
the offending value ("tau has shape (6,), expected (7,)").
"""

from __future__ import annotations


class NldobError(Exception):
    """Base class of every error raised by nldob."""


class DimensionError(NldobError, ValueError):
    """An array has the wrong shape for the robot or the call."""


class NonFiniteError(NldobError, ValueError):
    """An input contains NaN or infinity."""


class InvalidParameterError(NldobError, ValueError):
    """A parameter is out of its domain (a gain or time step that is not positive, ...)."""


class UnknownRobotError(NldobError, LookupError):
    """A robot name is neither a URDF path, ``"slider"`` nor an example-robot-data name."""


class RobotFileError(NldobError, ValueError):
    """A robot description file is missing, unreadable or malformed."""


class RobotFileNotFoundError(RobotFileError, FileNotFoundError):
    """A robot description file does not exist."""


class LogFormatError(NldobError, ValueError):
    """A joint log (or a file read with it, such as a friction YAML) is malformed or does not fit the robot."""


class LogFileNotFoundError(LogFormatError, FileNotFoundError):
    """A log or friction file does not exist."""


class OutputFileError(NldobError, OSError):
    """An output cannot be written without losing data: it is an input, read-only, or its folder is missing."""


class MissingExtraError(NldobError, ImportError):
    """An optional dependency is not installed: the message names the extra to install (``nldob[batch]``)."""


class StabilityError(NldobError, RuntimeError):
    """A discretization is used outside its stability bound."""


class BackendWarning(UserWarning):
    """The compiled kernels are installed but cannot be used (built for another ``pin``): Python runs instead."""


class StabilityWarning(UserWarning):
    """Issued instead of :class:`StabilityError` when the caller asked for warnings."""


class SingularityWarning(UserWarning):
    """A Jacobian is close to singular, so a Cartesian estimate is ill-conditioned."""


class LogWarning(UserWarning):
    """A joint log is usable but suspect: a gap in time, positions outside the limits, a joint too still to fit."""


class RobotWarning(UserWarning):
    """A URDF loaded with something it says not honoured (a ``<mimic>`` joint loaded as independent)."""
