r"""Joint logs as NumPy ``.npz``, in either of two schemas, read a chunk of rows at a time.

**Named** (what :func:`nldob.write_log` writes): arrays ``t`` (N,),
``position``, ``velocity`` and ``effort`` (N, n) with one column per name of
``joint_names`` (n strings), mapped to the robot's joints by name.

**Arrays** (the ``log.npz`` of the README): ``q``, ``v`` and ``tau`` (N, n) in
the robot's joint order (``robot.dof_names``), with the sample times ``t``
(N,) or the sample period ``dt`` (a positive scalar: :math:`t_k = k\,\Delta t`).
``q`` holds one joint angle per joint, as :meth:`nldob.RobotModel.joint_angles`
gives them (for a robot without continuous joints that is its Pinocchio
configuration). An optional ``joint_names`` names the columns instead of the
robot's order.

In both, the velocity (``velocity`` or ``v``) may be left out: it is then
differentiated; with one joint, (N,) arrays are its column. A file that fits
neither schema is refused with the keys it has and the two it could have.
``joint_names`` must be a string array, not Python objects (nothing is unpickled).

An ``.npz`` is a zip of ``.npy`` files. :class:`NpzChunks` checks the arrays
from their ``.npy`` headers (names, dtypes, shapes) when it is opened, and
reads their rows a chunk at a time: an array stored uncompressed
(``numpy.savez``) is memory-mapped where it lies in the zip (the member's
local header gives the offset of the ``.npy`` inside it, whose header gives
the data's), a compressed one (``numpy.savez_compressed``) is decompressed as
a stream. A compressed array in Fortran order cannot be read by rows and is
loaded whole (a note says so). An array is named by its member's file name
without a folder (``sub/t.npy`` is ``t``, as an archive zipped from a folder
has it); a name given twice is refused, and so is a member that holds fewer
bytes than its ``.npy`` header promises (checked when opened: a stored one is
never mapped past its end) or whose compressed stream is corrupt. The checks, the time unit and the
differentiation are :mod:`nldob.io.chunks`'; :func:`read_npz` is the
concatenation of the chunks.
"""

from __future__ import annotations

import contextlib
import struct
import zipfile
import zlib
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import IO, Any, Literal

import numpy as np

from nldob.exceptions import InvalidParameterError, LogFileNotFoundError, LogFormatError
from nldob.io.artefacts import Clock
from nldob.io.chunks import CHUNK_ROWS, LogChunks, RawChunk
from nldob.io.log import FIELDS, ExtraJoints, JointLog, TimeScale, check_unique, select_joints
from nldob.io.writers import MOTION_UNITS, log_columns, log_units

#: The arrays the named schema needs (``velocity`` is optional).
REQUIRED: tuple[str, ...] = ("t", "position", "effort", "joint_names")
#: The log's fields by their name in each schema: named (``position``...) and arrays (``q``...).
NAMED_FIELDS: dict[str, str] = {"position": "position", "velocity": "velocity", "effort": "effort"}
ARRAY_FIELDS: dict[str, str] = {"position": "q", "velocity": "v", "effort": "tau"}
SCHEMAS = (
    "named: t, position, velocity (optional), effort, joint_names; "
    "or arrays in the robot's joint order: q, v (optional), tau with t or dt"
)


def read_npz(
    path: str | Path,
    joints: Sequence[str] | None = None,
    robot_name: str = "the robot",
    extra_joints: ExtraJoints = "error",
) -> JointLog:
    """Read an NPZ joint log of either schema (:meth:`NpzChunks.read`); see :func:`nldob.io.csv.read_csv`.

    Raises:
        LogFileNotFoundError: No such file.
        LogFormatError: Not an archive, neither schema, a missing or ill-shaped array, ``t`` and
            ``dt`` both or neither (arrays schema), an arrays log without the robot's joint names,
            NaN, time not increasing, joints that do not fit.
    """
    return NpzChunks(path, joints, robot_name, extra_joints).read()


def reads_by_chunks(path: str | Path) -> bool:
    """Whether :class:`NpzChunks` reads ``path`` by chunks: always (both schemas), kept for its callers."""
    return True


class _Member:
    """One ``.npy`` of the zip, read by rows: a memory map (stored) or a decompressing stream."""

    def __init__(self, path: Path, archive: zipfile.ZipFile, name: str) -> None:
        self.path, self.archive, self.name = path, archive, name
        info = archive.getinfo(name)
        with archive.open(info) as stream:
            self.shape, self.fortran, self.dtype, header_size = _npy_header(stream)
        self.stored = info.compress_type == zipfile.ZIP_STORED
        self._data_offset = _data_offset(path, info) + header_size if self.stored else -1
        self._whole: np.ndarray | None = None
        held = info.file_size - header_size
        if self.stored:  # the memory map reads the file itself: the member's bytes must be there
            held = min(held, info.compress_size - header_size, path.stat().st_size - self._data_offset)
        if held < self.nbytes:
            raise _truncated(path, name, self.shape, self.dtype, self.nbytes, held)

    @property
    def nbytes(self) -> int:
        """The bytes of data its header promises."""
        return int(self.dtype.itemsize * int(np.prod(self.shape, dtype=np.int64)))

    @property
    def loaded_whole(self) -> bool:
        """Whether reading it needs the whole array in memory (compressed, Fortran order)."""
        return not self.stored and self.fortran and len(self.shape) > 1

    @property
    def row_bytes(self) -> int:
        return int(self.dtype.itemsize * int(np.prod(self.shape[1:], dtype=np.int64)))

    def rows(self, start: int, stop: int) -> np.ndarray:
        """Rows ``start .. stop - 1`` (a 0-d array whole), from the memory map or the array loaded whole."""
        if self.stored:
            order: Literal["F", "C"] = "F" if self.fortran else "C"
            mapped: np.ndarray = np.memmap(self.path, self.dtype, "r", self._data_offset, self.shape, order=order)
            return np.array(mapped[start:stop] if self.shape else mapped)
        if self._whole is None:
            with self.archive.open(self.name) as stream:
                self._whole = np.load(stream, allow_pickle=False)
        return self._whole[start:stop] if self.shape else self._whole

    def stream(self, start: int, rows: int) -> Iterator[np.ndarray]:
        """Blocks of ``rows`` rows from row ``start`` to the end."""
        if self.stored or self.loaded_whole:
            for a in range(start, self.shape[0], rows):
                yield self.rows(a, min(a + rows, self.shape[0]))
            return
        with self.archive.open(self.name) as handle:
            _npy_header(handle)
            _discard(handle, start * self.row_bytes)
            for a in range(start, self.shape[0], rows):
                count = min(rows, self.shape[0] - a)
                try:
                    raw = handle.read(count * self.row_bytes)
                except (OSError, EOFError, zlib.error, zipfile.BadZipFile) as error:  # a corrupt stream, a bad CRC
                    raise LogFormatError(f"{self.path}: cannot decompress {self.name}: {error}") from error
                if len(raw) < count * self.row_bytes:
                    held = a * self.row_bytes + len(raw)
                    raise _truncated(self.path, self.name, self.shape, self.dtype, self.nbytes, held)
                yield np.frombuffer(raw, dtype=self.dtype).reshape((count, *self.shape[1:]))


class NpzChunks(LogChunks):
    """An NPZ joint log of either schema read by chunks; see :class:`nldob.io.csv.CsvChunks` for the arguments."""

    def __init__(
        self,
        path: str | Path,
        joints: Sequence[str] | None = None,
        robot_name: str = "the robot",
        extra_joints: ExtraJoints = "error",
        rows: int = CHUNK_ROWS,
        clock: Clock = "auto",
    ) -> None:
        """Check the arrays from their headers (see the module docstring)."""
        super().__init__(path, rows, clock)
        source = self.source
        if not self.path.exists():
            raise LogFileNotFoundError(f"log file not found: {self.path}")
        if not zipfile.is_zipfile(self.path):  # np.load would try it as a .npy or a pickle and say "pickled data"
            raise LogFormatError(
                f"{source} is not an .npz archive (not a zip file, or truncated); write it with numpy.savez"
            )
        try:
            with zipfile.ZipFile(self.path) as archive:
                members = _members(self.path, archive)
                small = {
                    key: np.load(archive.open(members[key].name), allow_pickle=False)
                    for key in ("joint_names", "dt", "units")
                    if key in members
                }
        except LogFormatError:
            raise
        except (OSError, ValueError, EOFError, zlib.error, zipfile.BadZipFile) as error:
            raise LogFormatError(
                f"cannot read {source} as .npz (string joint_names, no pickled objects): {error}"
            ) from error
        named = sorted(set(members) & {"position", "velocity", "effort"})
        unnamed = sorted(set(members) & {"q", "v", "tau", "dt"})
        if named and unnamed:
            raise LogFormatError(
                f"{source} mixes the two NPZ schemas ({', '.join(named)} and {', '.join(unnamed)}); "
                f"use one of them ({SCHEMAS})"
            )
        notes: list[str] = []
        self._dt: float | None = None
        if unnamed:
            keys = ARRAY_FIELDS
            absent = [key for key in ("q", "tau") if key not in members]
            if absent:
                raise LogFormatError(
                    f"{source} has no array {absent[0]!r}; it has {sorted(members)}; an NPZ log of joint arrays has "
                    "q, v (optional) and tau (N, n) in the robot's joint order, with t (N,) or dt"
                )
            length = members["q"].shape[0] if members["q"].shape else 0
            if "t" in members and "dt" in members:
                raise LogFormatError(f"{source} has both 't' and 'dt': give the sample times t or the sample period dt")
            if "t" in members:
                length = self._time_length(members["t"])
            elif "dt" in members:
                dt = _numeric(source, "dt", small["dt"])
                if dt.size != 1 or not np.isfinite(dt).all() or float(dt.reshape(())) <= 0.0:
                    raise LogFormatError(
                        f"{source}: dt must be one positive sample period in seconds, got {dt.tolist()}"
                    )
                self._dt = float(dt.reshape(()))
                self._fixed_scale = TimeScale()
                notes.append(f"t = k dt from dt = {self._dt:g} s (no t in the log)")
            else:
                raise LogFormatError(
                    f"{source} has q and tau but no time: add the sample times 't' (N,) or the sample period 'dt' [s]"
                )
            if "joint_names" in members:
                names = _joint_names(source, small["joint_names"])
            elif joints is None:
                raise LogFormatError(
                    f"{source}: q, v and tau without joint_names are in the robot's joint order; "
                    "read it with read_log(path, robot), or add joint_names"
                )
            else:
                names = list(joints)
                notes.append(f"columns of q, v, tau taken as {robot_name}'s joints in order")
        else:
            keys = NAMED_FIELDS
            if not named:
                raise LogFormatError(
                    f"{source} is not a joint log: it has {sorted(members)}; an NPZ log has ({SCHEMAS})"
                )
            absent = [key for key in REQUIRED if key not in members]
            if absent:
                raise LogFormatError(
                    f"{source} has no array {absent[0]!r}; it has {sorted(members)}, needs {list(REQUIRED)}"
                )
            names = _joint_names(source, small["joint_names"])
            length = self._time_length(members["t"])
            if "units" in small:
                _check_units(source, small["units"], names, [field for field in FIELDS if field in members])
        for key in keys.values():
            if key in members:
                self._check_shape(members[key], key, length, names, "joint_names" in members, robot_name)
        indices, selection_notes = select_joints(
            names, joints, source, robot_name, extra_joints, what="column in joint_names"
        )
        self.joint_names = tuple(names[i] for i in indices)
        self._indices, self._keys = indices, {field: key for field, key in keys.items() if key in members}
        self._members = {key: members[key].name for key in ("t", *self._keys.values()) if key in members}
        self.differentiated = () if "velocity" in self._keys else tuple(range(len(indices)))
        whole = [key for key in self._members if members[key].loaded_whole]
        if whole:
            selection_notes.append(f"{', '.join(whole)} compressed in Fortran order: loaded whole, not by chunks")
        self._opened_notes = (*notes, *selection_notes)
        self._length = length

    def _time_length(self, member: _Member) -> int:
        """Check the dtype and shape of ``t``; its length."""
        if member.dtype.kind not in "fiu":
            raise LogFormatError(f"{self.source}: t has dtype {member.dtype}, expected numbers")
        if len(member.shape) != 1:
            raise LogFormatError(f"{self.source}: t has shape {member.shape}, expected (N,)")
        return int(member.shape[0])

    def _check_shape(
        self, member: _Member, key: str, length: int, names: list[str], named: bool, robot_name: str
    ) -> None:
        """A field's array must be numbers of shape (N, n), or (N,) for one joint."""
        if member.dtype.kind not in "fiu":
            raise LogFormatError(f"{self.source}: {key} has dtype {member.dtype}, expected numbers")
        shape = member.shape
        if len(shape) == 1 and len(names) == 1:
            shape = (*shape, 1)  # one joint: (N,) is its column
        if shape != (length, len(names)):
            hint = (
                ""
                if len(shape) != 2 or shape[0] != length or key != "q"
                else "; q must hold one joint angle per joint: convert a Pinocchio configuration with "
                "(cos, sin) entries using RobotModel.joint_angles, or write the log with Trajectory.to_log(robot)"
            )
            what = "(len(t), len(joint_names))" if named else f"(len(t), {robot_name}'s joints)"
            raise LogFormatError(
                f"{self.source}: {key} has shape {shape}, expected ({length}, {len(names)}) {what}{hint}"
            )

    def _column_label(self, field: str, j: int) -> str:
        return f"{self._keys[field]}[:, {self._indices[j]}] (joint {self.joint_names[j]!r})"

    def _raw(self, start: int, stop: int | None) -> Iterator[RawChunk]:
        with zipfile.ZipFile(self.path) as archive:
            members = {key: _Member(self.path, archive, name) for key, name in self._members.items()}
            keys = list(members)
            streams = [members[key].stream(start, self.rows) for key in keys]
            if self._dt is not None:
                keys.insert(0, "t")
                streams.insert(0, _periods(self._dt, start, self._length, self.rows))
            offset = start
            for blocks in zip(*streams, strict=True):
                if stop is not None and offset >= stop:
                    return
                yield self._chunk(dict(zip(keys, blocks, strict=True)), offset)
                offset += len(blocks[0])

    def _chunk(self, blocks: Mapping[str, np.ndarray], offset: int) -> RawChunk:
        raw = blocks["t"]
        t = np.asarray(raw, dtype=np.int64 if raw.dtype.kind in "iu" else np.float64)
        fields = {}
        for field in ("position", "velocity", "effort"):
            key = self._keys.get(field, self._keys["position"])  # no velocity: any array, differentiated
            array = np.asarray(blocks[key], dtype=np.float64)
            array = array[:, np.newaxis] if array.ndim == 1 else array
            fields[field] = np.ascontiguousarray(array[:, self._indices])

        def row_label(k: int) -> str:
            return f"sample {offset + k}"

        return RawChunk(offset, t, fields["position"], fields["velocity"], fields["effort"], row_label)


def _members(path: Path, archive: zipfile.ZipFile) -> dict[str, _Member]:
    """The archive's ``.npy`` files by array name (a folder's entries skipped, a name given twice refused)."""
    members: dict[str, _Member] = {}
    for name in archive.namelist():
        if name.endswith("/"):
            continue  # a folder's own entry (zip -r), no array
        key = Path(name).stem
        if key in members:
            raise LogFormatError(
                f"{path} holds the array {key!r} twice ({members[key].name} and {name}); keep one of them"
            )
        members[key] = _Member(path, archive, name)
    return members


def _truncated(
    path: Path, name: str, shape: tuple[int, ...], dtype: np.dtype[Any], promised: int, held: int
) -> LogFormatError:
    return LogFormatError(
        f"{path}: {name} is truncated: its header promises {shape} {dtype} ({promised} bytes of data), "
        f"it holds {max(held, 0)}"
    )


def _periods(dt: float, start: int, length: int, rows: int) -> Iterator[np.ndarray]:
    """The times k dt for k from ``start`` to ``length - 1``, ``rows`` at a time."""
    for a in range(start, length, rows):
        yield dt * np.arange(a, min(a + rows, length), dtype=np.float64)


def _joint_names(source: str, names_array: np.ndarray) -> list[str]:
    if names_array.ndim != 1 or names_array.dtype.kind not in "US":
        raise LogFormatError(
            f"{source}: joint_names must be a 1-D string array, got {names_array.dtype} {names_array.shape}"
        )
    names = [str(name) for name in names_array.astype(str)]
    check_unique(source, names, "joint_names entry", lambda k: f"index {k}")
    return names


def _check_units(source: str, array: np.ndarray, names: Sequence[str], fields: Sequence[str]) -> None:
    """Check a named log's ``units`` (as :func:`nldob.write_log` writes it): ``name [unit]`` per column, in order.

    The names must be the log's columns (:func:`nldob.io.writers.log_columns`), ``t`` in s, and each joint's
    position and velocity in the units its effort's gives (:func:`nldob.io.writers.log_units`: N m turns in
    rad, N slides in m), so that the numbers are read in the units the file states.
    """
    if array.ndim != 1 or array.dtype.kind not in "US":
        raise LogFormatError(
            f"{source}: units must be a 1-D string array ('name [unit]' per column), got {array.dtype} {array.shape}"
        )
    items = [str(item) for item in array.astype(str)]
    columns = log_columns(names, fields)
    parsed = [item.rsplit(" [", 1) for item in items]
    if [p[0] for p in parsed] != columns or any(len(p) != 2 or not p[1].endswith("]") for p in parsed):
        raise LogFormatError(f"{source}: units must be 'name [unit]' for each column {columns}, got {items}")
    units = [p[1][:-1] for p in parsed]
    efforts = units[-len(names) :]
    try:
        expected = log_units(efforts, fields)
    except InvalidParameterError:
        bad = next(k for k, unit in enumerate(efforts) if unit not in MOTION_UNITS)
        raise LogFormatError(
            f"{source}: units gives effort.{names[bad]} in {efforts[bad]!r}, not one of {sorted(MOTION_UNITS)}"
        ) from None
    for column, unit, wanted in zip(columns, units, expected, strict=True):
        if unit != wanted:
            raise LogFormatError(
                f"{source}: units gives {column} in {unit!r}, not {wanted!r} (t in s; position and velocity "
                "in rad and rad/s with an effort in N m, in m and m/s with N)"
            )


def _numeric(source: str, key: str, array: np.ndarray) -> np.ndarray:
    if array.dtype.kind not in "fiu":
        raise LogFormatError(f"{source}: {key} has dtype {array.dtype}, expected numbers")
    return np.asarray(array, dtype=np.float64)


def _npy_header(stream: IO[bytes]) -> tuple[tuple[int, ...], bool, np.dtype[Any], int]:
    """Shape, Fortran order, dtype and header length of the ``.npy`` at the stream's start."""
    version = np.lib.format.read_magic(stream)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(stream)
    elif version == (2, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(stream)
    else:
        raise ValueError(f".npy format version {version} is not read by chunks")
    if dtype.hasobject:
        raise ValueError(f"dtype {dtype} holds Python objects")
    return shape, fortran, dtype, int(stream.tell())


def _data_offset(path: Path, info: zipfile.ZipInfo) -> int:
    """Where a stored member's bytes start in the zip: after its local header and name."""
    with path.open("rb") as handle:
        handle.seek(info.header_offset)
        local = handle.read(30)
    name_length, extra_length = struct.unpack("<HH", local[26:30])
    return int(info.header_offset) + 30 + int(name_length) + int(extra_length)


def _discard(handle: IO[bytes], count: int) -> None:
    with contextlib.suppress(EOFError):
        while count > 0:
            chunk = handle.read(min(count, 1 << 20))
            if not chunk:
                raise EOFError
            count -= len(chunk)
