"""Arrays of samples and steps handed to an observer, checked once, and the message of a step that overflowed.

:func:`checked` turns ``Q``, ``V``, ``TAU`` (any array-like) into float arrays of the robot's
shapes, the configurations normalized (joint angles become Pinocchio configurations row by row,
as ``update`` converts them, so a batch rounds as the updates do); :func:`block_steps` and
:func:`time_steps` give the step length of every row, from a ``dt`` argument or from sample
times, and :func:`nominal` / :func:`nominal_steps` take a step within :data:`SAME_STEP` (relative)
of the observer's nominal ``dt`` as that step. :func:`overflow` names the largest input of a step
whose estimate is not finite. Every error names the offending entry (:mod:`nldob._checks`).
"""

from __future__ import annotations

import numpy as np

from nldob import _checks
from nldob.exceptions import DimensionError, InvalidParameterError
from nldob.model import RobotModel
from nldob.typing import ArrayLike, Matrix, Vector

#: Steps closer than this to the nominal step, relative to it, are the nominal step: 1 ns on a 1 ms step.
#: Float stamps of a uniform clock (``t = k * dt``) differ from ``dt`` in their last bits (a relative 1e-13
#: near t = 0, 1e-8 after a day), so without it such a log would miss the kernels' fast path at most of its
#: steps (the NDOB's folded ABA, the momentum observer's cached filter gain). The step it replaces is off by
#: at most 1 ns, far below any logger's stamp accuracy, and every path (``update``, ``update_block``,
#: ``estimate``) applies the same rule, so they stay equal bit for bit.
SAME_STEP = 1e-6


def nominal(dt: float, default: float) -> float:
    """``dt`` checked positive, or ``default`` when within :data:`SAME_STEP` of it."""
    step = _checks.positive("dt", dt)
    return default if abs(step - default) <= SAME_STEP * default else step


def nominal_steps(steps: Vector, default: float) -> Vector:
    """``steps`` with those within :data:`SAME_STEP` of ``default`` replaced by ``default`` exactly."""
    if steps.ndim == 0 or steps.strides == (0,):  # one step for all (a broadcast view)
        return (
            steps
            if steps.size == 0 or abs(float(steps.flat[0]) - default) > SAME_STEP * default
            else np.broadcast_to(default, steps.shape)
        )
    close = np.abs(steps - default) <= SAME_STEP * default
    return np.where(close, default, steps) if close.any() else steps


def checked(robot: RobotModel, Q: ArrayLike, V: ArrayLike, TAU: ArrayLike) -> tuple[Matrix, Matrix, Matrix]:
    """Samples as checked float arrays: normalized configurations (N, nq), V and TAU (N, nv)."""
    widths = (robot.nq, robot.nv) if robot.accepts_joint_angles else (robot.nq,)
    configs = _checks.samples("Q", Q, widths)
    n = configs.shape[0]
    velocities = _checks.samples("V", V, robot.nv, n)
    torques = _checks.samples("TAU", TAU, robot.nv, n)
    if configs.shape[1] != robot.nq:  # row by row: vectorised cos/sin may round differently from update's
        configs = np.array([robot.from_joint_angles(row) for row in configs]).reshape(n, robot.nq)
    else:
        configs = robot.normalized_rows(configs, "Q")
    return configs, velocities, torques


def block_steps(dt: ArrayLike | None, default: float, n: int, stepped_to: bool) -> Vector:
    """The steps (n,) of a block: ``dt`` (``None``: ``default``) broadcast and checked positive.

    Row 0's step is checked only when it is ``stepped_to`` (a sample was taken before the block).
    """
    if dt is None:
        return np.broadcast_to(default, (n,))
    if np.ndim(dt) == 0:
        return np.broadcast_to(_checks.positive("dt", dt), (n,))  # type: ignore[arg-type]
    steps = _checks.real_array("dt", dt)
    if steps.shape != (n,):
        raise DimensionError(f"dt has shape {steps.shape}, expected ({n},) (one step per row) or a number")
    used = steps if stepped_to else steps[1:]
    bad = np.flatnonzero(~(np.isfinite(used) & (used > 0)))
    if bad.size:
        k = int(bad[0]) + (n - used.size)
        raise InvalidParameterError(f"dt[{k}] = {float(steps[k])!r} must be a positive finite number (a step)")
    return steps


def time_steps(t: ArrayLike, n: int) -> Vector:
    """Steps dt_k = t_k - t_{k-1} (dt_0 unused), checking that ``t`` increases."""
    times = _checks.vector("t", t, n) if np.ndim(t) == 1 else None
    if times is None:
        raise DimensionError(f"t has shape {np.shape(t)}, expected ({n},)")
    steps = np.empty(n)
    if n == 0:
        return steps
    steps[0] = 1.0
    steps[1:] = np.diff(times)
    if n > 1 and (steps[1:] <= 0).any():
        k = int(np.flatnonzero(steps[1:] <= 0)[0]) + 1
        raise InvalidParameterError(
            f"t must increase strictly: t[{k}] = {times[k]!r} follows t[{k - 1}] = {times[k - 1]!r}"
        )
    return steps


def overflow(row: int | None, sample: tuple[Vector, Vector], previous: tuple[Vector, Vector, Vector]) -> str:
    """The message of a step whose estimate overflowed, naming the largest input of the step's two samples."""
    where = f"row {row}" if row is not None else "this sample"
    before = f"row {row - 1}" if row is not None else "the previous sample"
    inputs = [(f"{name}[{{}}] = {{:.6g}} at {where}", x) for name, x in zip(("q", "v"), sample, strict=True)]
    inputs += [(f"{name}[{{}}] = {{:.6g}} at {before}", x) for name, x in zip(("q", "v", "tau"), previous, strict=True)]
    text, values = max(((t, x) for t, x in inputs if x.size), key=lambda item: float(np.abs(item[1]).max()))
    j = int(np.argmax(np.abs(values)))
    return (
        f"the estimate at {where} is not finite: the dynamics overflow (largest input {text.format(j, values[j])}); "
        "the call is rejected and the observer left as before it"
    )
