"""Which kernels run an observer's steps: nldob's Python ones, or the compiled ones of ``nldob_kernels``.

The compiled kernels are a separate package of this repository (``kernels/``, installed with
``pip install ./kernels``): the loops of the NDOB's backward- and forward-Euler block runs in C++,
one ``pinocchio::aba`` of the observer's own ``pin.Model`` per step and the elementwise operations in
the order numpy does them, so that their results are the Python kernels' bit for bit
(``tests/test_kernels.py``); the whole per-sample ``update`` of those two discretizations
(``NdobStepper``: checks, step and state in one call on the observer's own attributes, the Python path
wherever it has more to do; ``tests/test_kernels_update.py``); the NDOB's ``"exact"`` step (CRBA,
``nonLinearEffects`` and Eigen's symmetric eigensolver instead of LAPACK's), the Python kernel's to
round-off (``tests/test_kernels_exact.py``), and its per-sample ``update`` in one call too (``ExactStepper``,
on the same machinery and step: update, block and estimate the same bits; ``tests/test_kernels_exactstep.py``);
and the momentum observer's step for every discretization,
whose terms come from one O(n) pass instead of Python's three Pinocchio calls, equal to Python's to
rounding (``tests/test_kernels_momentum.py``), and its whole per-sample ``update`` (``MomentumStepper``, on the
NDOB stepper's machinery; ``tests/test_kernels_mstepper.py``); and the Kalman, higher-order and sliding-mode
observers' steps on those terms, equal to Python's to rounding (``tests/test_kernels_family.py``).
They take the ``pin.Model`` object itself (through boost.python), which ties them to the ``pin`` they
were built against: they are used only when the module imports and the Pinocchio version compiled into
it is the installed one's, and a model handed over reads back in C++.

``backend="auto"`` (the default) takes them when usable, Python otherwise (with one
:class:`~nldob.exceptions.BackendWarning` per process if they are installed but unusable);
``"python"`` always runs Python; ``"compiled"`` raises
:class:`~nldob.exceptions.MissingExtraError` naming ``pip install ./kernels`` when they are not usable.
"""

from __future__ import annotations

import functools
import importlib
import warnings
from types import ModuleType

import pinocchio as pin

from nldob.exceptions import BackendWarning, InvalidParameterError, MissingExtraError
from nldob.observers.spec import Parameter
from nldob.typing import Backend

#: The choices of ``backend=`` (the first is the default).
BACKENDS: tuple[Backend, ...] = ("auto", "python", "compiled")
#: ``backend`` in the registry spec of each observer that has compiled kernels (one meaning for all).
PARAMETER = Parameter(
    "backend",
    "1",
    "the kernels that run the steps: auto (compiled when installed by `pip install ./kernels`, else python), "
    "python or compiled; the NDOB's backward and forward Euler the same bits either way, its exact and the "
    "momentum family to round-off",
    default="auto",
    kind=str,
)
#: The compiled kernels' module.
MODULE = "nldob_kernels"
_INSTALL = "install them with `pip install ./kernels` from nldob's repository"


@functools.cache
def _probe() -> tuple[ModuleType | None, str]:
    """The compiled kernels' module if usable, else ``None``; and why not ("" when usable or not installed)."""
    try:
        module = importlib.import_module(MODULE)
    except ModuleNotFoundError as error:
        if error.name != MODULE:
            return None, f"{MODULE} does not import ({error})"
        return None, ""
    except ImportError as error:  # e.g. a library of another pin build missing
        return None, f"{MODULE} does not import ({error})"
    built = str(getattr(module, "PINOCCHIO_VERSION", "?"))
    if built != pin.__version__:
        return None, f"{MODULE} was built for pin {built}, the installed pin is {pin.__version__}"
    try:
        model = pin.buildSampleModelManipulator()
        handed = module.nv(model)
    except (TypeError, ValueError, RuntimeError) as error:
        return None, f"{MODULE} cannot read this pin's models ({error})"
    if handed != model.nv:
        return None, f"{MODULE} reads a pin.Model wrongly (nv {handed}, not {model.nv}): rebuild it for this pin"
    return module, ""


def compiled_kernels() -> ModuleType | None:
    """The compiled kernels' module when installed and built for the installed ``pin``, else ``None``."""
    return _probe()[0]


def unavailable_reason() -> str:
    """Why the compiled kernels cannot be used, one line ("" when they can)."""
    module, reason = _probe()
    if module is not None:
        return ""
    return reason or f"{MODULE} is not installed"


def resolve(backend: Backend, compiled: bool = True) -> ModuleType | None:
    """The compiled kernels' module for ``backend``, or ``None`` for Python.

    Args:
        backend: ``"auto"``, ``"python"`` or ``"compiled"``.
        compiled: Whether the caller has a compiled kernel at all.

    Raises:
        InvalidParameterError: ``backend`` is none of :data:`BACKENDS`, or ``"compiled"`` where there is no
            compiled kernel.
        MissingExtraError: ``"compiled"`` and the kernels are not usable (naming ``pip install ./kernels``).
    """
    if backend not in BACKENDS:
        raise InvalidParameterError(f"backend {backend!r} is not one of {', '.join(BACKENDS)}")
    if backend == "python" or (backend == "auto" and not compiled):
        return None
    if not compiled:
        raise InvalidParameterError("backend='compiled': this observer and discretization have no compiled kernel")
    module, reason = _probe()
    if module is not None:
        return module
    if backend == "compiled":
        raise MissingExtraError(f"backend='compiled': {unavailable_reason()}; {_INSTALL}")
    if reason:
        _note(reason)
    return None


@functools.cache
def _note(reason: str) -> None:
    """One warning per process and reason: the kernels are installed but Python runs."""
    warnings.warn(f"{reason}: using the Python kernels (rebuild: `pip install ./kernels`)", BackendWarning, 3)


__all__ = ["BACKENDS", "PARAMETER", "compiled_kernels", "resolve", "unavailable_reason"]
