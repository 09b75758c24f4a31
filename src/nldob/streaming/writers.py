"""Estimates written a chunk at a time, as CSV, NPZ or Parquet (chosen by the file's extension).

The layouts are those of ``nldob estimate``'s outputs:

- CSV: the header ``t``, ``external_effort.J`` per joint and, with a frame,
  ``force.x|y|z``, ``torque.x|y|z``, ``observable.fx|fy|fz|mx|my|mz`` (1
  where the joints observe that axis of the wrench, :mod:`nldob.wrench`, else
  0), ``singular`` (1 where the wrench's
  damped least squares was active, else 0) and ``sigma_min`` (the smallest
  singular value of the frame's Jacobian); each row formatted ``%.10g`` by
  ``numpy.savetxt``, as the whole-log writer does (the same text);
- NPZ: the arrays ``t``, ``external_effort``, ``joint_names``, ``start_ns``
  and, with a frame, ``force``, ``torque``, ``frame``, ``observable`` (N, 6
  bool), ``singular`` (bool) and ``sigma_min``, stored uncompressed as
  ``numpy.savez`` stores them. A zip holds one member after the other, so each
  array is first streamed into its own temporary ``.npy`` (its header needs the
  number of samples, known before the estimation starts) and the members are
  copied into the zip at the end;
- Parquet (:mod:`nldob.streaming.parquet`, needs ``pyarrow``): the CSV's
  columns as float64 (``observable.*`` and ``singular`` as bool), one row group per chunk, and the run's notes in the
  file's key-value metadata.

A writer writes into the path it is given: callers pass the temporary path of
:func:`nldob.io.writers.atomic_path`, so that an interrupted run leaves no
partial file under the final name.
"""

from __future__ import annotations

import importlib
import os
import tempfile
import zipfile
from abc import ABC, abstractmethod
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from nldob.exceptions import InvalidParameterError, MissingExtraError, NonFiniteError
from nldob.io.writers import output_format, unit_line, unit_names
from nldob.typing import Matrix, Vector
from nldob.wrench import WrenchResult

#: Extensions the streamed writers understand.
STREAM_FORMATS: tuple[str, ...] = (".csv", ".npz", ".parquet")
#: The NPZ's boolean arrays.
FLAGS: tuple[str, ...] = ("observable", "singular")
#: The observability flags' columns, one per axis of the wrench.
OBSERVABLE_COLUMNS: tuple[str, ...] = tuple(f"observable.{axis}" for axis in ("fx", "fy", "fz", "mx", "my", "mz"))
#: The columns a frame adds: the wrench's axes, which of them are observable, then where it was damped and the
#: Jacobian's smallest singular value.
WRENCH_COLUMNS: tuple[str, ...] = (
    *(f"{kind}.{axis}" for kind in ("force", "torque") for axis in "xyz"),
    *OBSERVABLE_COLUMNS,
    "singular",
    "sigma_min",
)

#: The units of :data:`WRENCH_COLUMNS`: the flags are pure numbers (1 or 0), sigma_min maps N to N m.
WRENCH_UNITS: tuple[str, ...] = ("N", "N", "N", "N m", "N m", "N m", *("1",) * 6, "1", "m")

#: The NPZ's arrays in ``write_estimate``'s order (the last five with a frame only).
NPZ_ARRAYS: tuple[str, ...] = (
    "t",
    "external_effort",
    "joint_names",
    "start_ns",
    "force",
    "torque",
    "frame",
    "observable",
    "singular",
    "sigma_min",
    "units",
)


class EstimateWriter(ABC):
    """Writes the rows of an estimate as they come; :meth:`close` completes the file.

    Args:
        path: Where to write (a temporary path, renamed by the caller).
        joint_names: One per column of the external effort.
        frame: The wrench's frame, or ``None`` for no wrench.
        samples: Rows that will be written in all.
        metadata: Text about the run (kept where the format has room for it: Parquet).
        start_ns: The epoch of ``t = 0`` in integer nanoseconds (NPZ, Parquet), as :attr:`nldob.Estimate.start_ns`.
        effort_units: The unit of each joint's effort (``"N m"`` or ``"N"``, :func:`nldob.units.effort_units`);
            ``()``: not known, then no units are written.
    """

    def __init__(
        self,
        path: Path,
        joint_names: Sequence[str],
        frame: str | None,
        samples: int,
        metadata: dict[str, str] | None = None,
        start_ns: int = 0,
        effort_units: Sequence[str] = (),
    ) -> None:
        """Remember the layout; subclasses open the file."""
        self.path = path
        self.joint_names = tuple(joint_names)
        self.frame = frame
        self.samples = samples
        self.metadata = dict(metadata or {})
        self.start_ns = start_ns
        self.effort_units = tuple(effort_units)
        if self.effort_units and len(self.effort_units) != len(self.joint_names):
            raise InvalidParameterError(
                f"{len(self.effort_units)} effort units for {len(self.joint_names)} joints {self.joint_names}"
            )
        self.written = 0

    def columns(self) -> list[str]:
        """The column names of the CSV and Parquet layouts."""
        efforts = [f"external_effort.{joint}" for joint in self.joint_names]
        return ["t", *efforts, *(WRENCH_COLUMNS if self.frame else ())]

    def units(self) -> list[str]:
        """The unit of each of :meth:`columns` (empty when the effort's units are not known)."""
        if not self.effort_units:
            return []
        return ["s", *self.effort_units, *(WRENCH_UNITS if self.frame else ())]

    def unit_line(self) -> str:
        """The CSV's leading comment: ``# units: t [s], external_effort.J [N m], ...`` (empty without units)."""
        units = self.units()
        return unit_line(self.columns(), units) if units else ""

    def write(self, t: Vector, external_effort: Matrix, wrench: WrenchResult | None = None) -> None:
        """Append rows: times (m,), estimates (m, nv) and, with a frame, the wrenches (m, 6) and their flags (m,).

        Raises:
            InvalidParameterError: A wrench without a frame (or the reverse), more rows than announced.
            NonFiniteError: A NaN or infinity among the numbers (nothing of the rows is written).
        """
        if (wrench is None) != (self.frame is None):
            raise InvalidParameterError(f"a wrench is expected exactly when a frame is given (frame {self.frame!r})")
        if wrench is not None and wrench.observable is None:
            raise InvalidParameterError("a wrench is written with its observable axes (WrenchResult.observable)")
        if self.written + len(t) > self.samples:
            raise InvalidParameterError(f"{self.path.name}: more than the {self.samples} rows announced")
        columns = [("t", t), ("external_effort", external_effort)]
        if wrench is not None:
            columns += [("wrench", wrench.wrench), ("sigma_min", wrench.sigma_min)]
        for name, values in columns:
            array = np.asarray(values, dtype=np.float64)
            bad = np.argwhere(~np.isfinite(array))
            if bad.size:
                row = int(bad[0][0])
                when = "" if name == "t" else f" (t = {float(t[row]):.6g} s)"
                raise NonFiniteError(
                    f"not writing the estimate: {name} at row {self.written + row}{when} is "
                    f"{array[tuple(bad[0])]}; outputs must be finite"
                )
        self._write(t, external_effort, wrench)
        self.written += len(t)

    def close(self) -> None:
        """Complete the file; raise if fewer rows were written than announced."""
        if self.written != self.samples:
            self.abort()
            raise InvalidParameterError(f"{self.path.name}: {self.written} rows written, {self.samples} announced")
        self._close()

    def abort(self) -> None:  # noqa: B027 - optional hook
        """Give up: release what the incomplete file holds (the caller deletes the file)."""

    @abstractmethod
    def _write(self, t: Vector, external_effort: Matrix, wrench: WrenchResult | None) -> None: ...

    @abstractmethod
    def _close(self) -> None: ...


class CsvEstimateWriter(EstimateWriter):
    """The CSV layout; rows as ``numpy.savetxt(fmt="%.10g")`` writes them."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        """Write the header."""
        super().__init__(*args, **kwargs)
        self._handle: IO[str] = self.path.open("w", encoding="utf-8", newline="")
        units = self.unit_line()
        self._handle.write((units + "\n" if units else "") + ",".join(self.columns()) + "\n")

    def _write(self, t: Vector, external_effort: Matrix, wrench: WrenchResult | None) -> None:
        parts = [t[:, None], external_effort]
        if wrench is not None:
            flags = np.column_stack([np.asarray(wrench.observable, dtype=np.float64), wrench.singular])
            parts += [wrench.wrench, flags, np.asarray(wrench.sigma_min, dtype=np.float64)[:, None]]
        np.savetxt(self._handle, np.hstack(parts), delimiter=",", fmt="%.10g")

    def _close(self) -> None:
        self._handle.close()

    def abort(self) -> None:
        """Close the file."""
        self._handle.close()


class NpzEstimateWriter(EstimateWriter):
    """The NPZ layout; each array streamed into a temporary ``.npy``, zipped (stored) at the end."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        """Open one temporary ``.npy`` per growing array, header written."""
        super().__init__(*args, **kwargs)
        self._directory = tempfile.TemporaryDirectory(prefix=".nldob-npz-", dir=self.path.parent)
        nv = len(self.joint_names)
        shapes = {"t": (self.samples,), "external_effort": (self.samples, nv)}
        if self.frame is not None:
            shapes.update(
                force=(self.samples, 3),
                torque=(self.samples, 3),
                observable=(self.samples, 6),
                singular=(self.samples,),
                sigma_min=(self.samples,),
            )
        self._files: dict[str, IO[bytes]] = {}
        for name, shape in shapes.items():
            handle = Path(self._directory.name, f"{name}.npy").open("wb")
            header = {
                "descr": np.lib.format.dtype_to_descr(np.dtype(bool if name in FLAGS else np.float64)),
                "fortran_order": False,
                "shape": shape,
            }
            np.lib.format.write_array_header_1_0(handle, header)
            self._files[name] = handle

    def _write(self, t: Vector, external_effort: Matrix, wrench: WrenchResult | None) -> None:
        arrays = {"t": t, "external_effort": external_effort}
        if wrench is not None:
            arrays.update(force=wrench.wrench[:, :3], torque=wrench.wrench[:, 3:], sigma_min=wrench.sigma_min)
            self._files["singular"].write(np.ascontiguousarray(wrench.singular, dtype=bool).tobytes())
            self._files["observable"].write(np.ascontiguousarray(wrench.observable, dtype=bool).tobytes())
        for name, array in arrays.items():
            self._files[name].write(np.ascontiguousarray(array, dtype=np.float64).tobytes())

    def _close(self) -> None:
        small = {
            "joint_names": np.array(self.joint_names, dtype=str),
            "start_ns": np.array(self.start_ns, dtype=np.int64),
        }
        if self.effort_units:  # "name [unit]" per column of the CSV layout, as its comment line
            small["units"] = np.array(unit_names(self.columns(), self.units()), dtype=str)
        if self.frame is not None:
            small["frame"] = np.array(self.frame)
        for handle in self._files.values():
            handle.close()
        try:
            with zipfile.ZipFile(self.path, "w", zipfile.ZIP_STORED, allowZip64=True) as archive:
                for name in NPZ_ARRAYS:
                    if name in self._files:
                        archive.write(Path(self._directory.name, f"{name}.npy"), f"{name}.npy")
                    elif name in small:
                        with archive.open(f"{name}.npy", "w", force_zip64=True) as member:
                            np.lib.format.write_array(member, small[name], allow_pickle=False)
        finally:
            self._directory.cleanup()

    def abort(self) -> None:
        """Close the file."""
        for handle in self._files.values():
            handle.close()
        self._directory.cleanup()


def stream_format(path: str | os.PathLike[str]) -> str:
    """The format of ``path`` by extension (``".csv"``, ``".npz"`` or ``".parquet"``), or raise.

    Raises:
        InvalidParameterError: Another extension.
        MissingExtraError: A ``.parquet`` without ``pyarrow`` (before anything is estimated).
    """
    suffix = output_format(path, STREAM_FORMATS)
    if suffix == ".parquet":
        _parquet(path)
    return suffix


def _parquet(path: str | os.PathLike[str]) -> Any:
    """The Parquet writer's module, or a one-line error naming the extra that brings ``pyarrow``."""
    try:
        return importlib.import_module("nldob.streaming.parquet")
    except ImportError as error:
        raise MissingExtraError(
            f"cannot write {os.fspath(path)}: a .parquet output needs pyarrow, not installed here: "
            f'pip install "nldob[batch]" (or write .csv or .npz); {error}'
        ) from error


def open_writer(
    path: Path,
    suffix: str,
    joint_names: Sequence[str],
    frame: str | None,
    samples: int,
    metadata: dict[str, str] | None = None,
    start_ns: int = 0,
    effort_units: Sequence[str] = (),
) -> EstimateWriter:
    """The writer of ``suffix`` (:func:`stream_format`) writing into ``path`` (arguments of :class:`EstimateWriter`).

    The Parquet writer's module is imported only when asked for (it imports
    ``pyarrow``, an optional dependency: the ``batch`` extra).
    """
    if suffix == ".parquet":
        parquet = _parquet(path)
        writer: EstimateWriter = parquet.ParquetEstimateWriter(
            path, joint_names, frame, samples, metadata, start_ns, effort_units
        )
        return writer
    kind = CsvEstimateWriter if suffix == ".csv" else NpzEstimateWriter
    return kind(path, joint_names, frame, samples, metadata, start_ns, effort_units)
