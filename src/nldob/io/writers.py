"""Writing logs and estimates as CSV or NPZ (chosen by the file's extension), atomically.

Every writer writes to a temporary file in the target's directory and
renames it over the target (``os.replace``) only once the whole file is
written, so an error never leaves a partial file behind.

Estimate CSV columns: ``t``, ``external_effort.J`` per joint and, when a
frame was given, ``force.x|y|z`` and ``torque.x|y|z`` (the wrench at the
frame, world-aligned axes). The NPZ has the arrays ``t``,
``external_effort``, ``joint_names`` and, with a frame, ``force``,
``torque`` and ``frame``.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from nldob.exceptions import InvalidParameterError
from nldob.io.log import FIELDS, JointLog
from nldob.typing import Matrix

if TYPE_CHECKING:
    from nldob.estimation import Estimate

#: Extensions the writers understand.
FORMATS: tuple[str, ...] = (".csv", ".npz")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it to ``path``, on error delete it."""
    target = Path(path)
    handle, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix, dir=target.parent)
    os.close(handle)
    temporary = Path(name)
    try:
        yield temporary
        os.replace(temporary, target)
    finally:
        with contextlib.suppress(FileNotFoundError):
            temporary.unlink()


def output_format(path: str | Path) -> str:
    """The format of ``path`` by extension (``".csv"`` or ``".npz"``), or raise."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise InvalidParameterError(
            f"cannot write {path}: the extension must be .csv or .npz, got {suffix or 'none'!r}"
        )
    return suffix


def write_log(path: str | Path, log: JointLog) -> Path:
    """Write ``log`` as CSV (``t``, ``position.J``, ``velocity.J``, ``effort.J``) or NPZ; returns the path."""
    suffix = output_format(path)
    with atomic_path(path) as temporary:
        if suffix == ".npz":
            _write_npz(
                temporary,
                t=log.t,
                position=log.position,
                velocity=log.velocity,
                effort=log.effort,
                joint_names=np.array(log.joint_names, dtype=str),
            )
        else:
            header = ["t"] + [f"{field}.{joint}" for field in FIELDS for joint in log.joint_names]
            table = np.column_stack([log.t, log.position, log.velocity, log.effort])
            _write_csv(temporary, header, table)
    return Path(path)


def write_estimate(path: str | Path, estimate: Estimate) -> Path:
    """Write an :class:`~nldob.estimation.Estimate` as CSV or NPZ (see the module docstring); returns the path."""
    suffix = output_format(path)
    with atomic_path(path) as temporary:
        if suffix == ".npz":
            arrays: dict[str, np.ndarray] = {
                "t": estimate.t,
                "external_effort": estimate.external_effort,
                "joint_names": np.array(estimate.joint_names, dtype=str),
            }
            if estimate.wrench is not None:
                arrays.update(
                    force=estimate.wrench[:, :3], torque=estimate.wrench[:, 3:], frame=np.array(estimate.frame)
                )
            _write_npz(temporary, **arrays)
        else:
            header = ["t"] + [f"external_effort.{joint}" for joint in estimate.joint_names]
            columns = [estimate.t[:, None], estimate.external_effort]
            if estimate.wrench is not None:
                header += [f"{kind}.{axis}" for kind in ("force", "torque") for axis in "xyz"]
                columns.append(estimate.wrench)
            _write_csv(temporary, header, np.hstack(columns))
    return Path(path)


def _write_csv(path: Path, header: list[str], table: Matrix) -> None:
    np.savetxt(path, table, delimiter=",", header=",".join(header), comments="", fmt="%.10g")


def _write_npz(path: Path, **arrays: np.ndarray) -> None:
    with path.open("wb") as handle:  # a handle, so numpy does not append ".npz" to the temporary name
        np.savez(handle, **arrays)  # type: ignore[arg-type]
