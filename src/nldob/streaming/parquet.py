"""Estimates as Parquet, a row group per chunk (``pyarrow``, the ``batch`` extra).

Columns: ``t``, ``external_effort.J`` per joint and, with a frame,
``force.x|y|z``, ``torque.x|y|z``, ``observable.fx|fy|fz|mx|my|mz``,
``singular`` and ``sigma_min``, all float64 (the numbers themselves, not a
decimal rendering) but ``observable.*`` and ``singular``, bools as in the NPZ.
The file's key-value metadata holds the run's description under ``nldob.*`` keys (observer, gain, notes, version) and
``nldob.start_ns``, the epoch of ``t = 0`` in integer nanoseconds (a bag's
first stamp, 0 for CSV and NPZ logs), as the NPZ's ``start_ns``: read it
with ``pyarrow.parquet.read_schema(path).metadata``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from nldob.exceptions import InvalidParameterError
from nldob.streaming.writers import OBSERVABLE_COLUMNS, EstimateWriter
from nldob.typing import Matrix, Vector
from nldob.wrench import WrenchResult


class ParquetEstimateWriter(EstimateWriter):
    """The Parquet layout (see the module docstring)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        """Open the file with its schema and metadata."""
        super().__init__(*args, **kwargs)
        names = self.columns()
        if len(set(names)) != len(names):
            raise InvalidParameterError(f"duplicate column names {names}")
        metadata = {f"nldob.{key}": value for key, value in {**self.metadata, "start_ns": str(self.start_ns)}.items()}
        units: list[str | None] = [*self.units()] or [None] * len(names)  # each field's unit: metadata b"unit"
        self.schema = pa.schema(
            [
                pa.field(
                    name,
                    pa.bool_() if name == "singular" or name in OBSERVABLE_COLUMNS else pa.float64(),
                    metadata=None if unit is None else {"unit": unit},
                )
                for name, unit in zip(names, units, strict=True)
            ],
            metadata=metadata,
        )
        self._writer = pq.ParquetWriter(self.path, self.schema)

    def _write(self, t: Vector, external_effort: Matrix, wrench: WrenchResult | None) -> None:
        columns = [t, *external_effort.T]
        if wrench is not None:
            observable = np.asarray(wrench.observable, dtype=bool)
            columns += [*wrench.wrench.T, *observable.T, np.asarray(wrench.singular, dtype=bool), wrench.sigma_min]
        self._writer.write_batch(pa.record_batch([pa.array(column) for column in columns], schema=self.schema))

    def _close(self) -> None:
        self._writer.close()

    def abort(self) -> None:
        """Close the file."""
        self._writer.close()
