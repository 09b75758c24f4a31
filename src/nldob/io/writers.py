"""Writing tables as CSV or NPZ (chosen by the file's extension), atomically; joint logs in that form.

Every writer writes to a temporary file in the target's directory and
renames it over the target (``os.replace``) only once the whole file is
written, so an error never leaves a partial file behind
(:func:`atomic_path`). Before that, :func:`check_output` refuses an output
that is one of the command's inputs (the same file by ``os.stat`` device and
inode, so through symlinks and hard links too), a read-only file or a
missing folder. A new file gets the mode ``0o666`` less the umask, as
``open`` would give it; a replaced file keeps its mode. :func:`write_table` writes either form of one table:
a CSV with a header line and ``%.10g`` numbers, or an NPZ of named arrays.

A joint log (:func:`write_log`) is written in the form the readers take:
CSV columns ``t``, ``position.J``, ``velocity.J``, ``effort.J``; NPZ arrays
``t``, ``position``, ``velocity``, ``effort`` and ``joint_names``. Given the
joints' effort units, the CSV starts with the comment line that the estimates
have (:func:`unit_line`: ``# units: t [s], position.J [rad], ...``), which
nldob's reader and ``pandas.read_csv(comment="#")`` skip, and the NPZ the
same items as its string array ``units``, which nldob's reader checks against
the log's columns; a joint whose effort is in N m turns (rad, rad/s), one in N
slides (m, m/s).
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

try:
    import resource
except ImportError:  # pragma: no cover - Windows has no resource module
    resource = None  # type: ignore[assignment]

from nldob.exceptions import InvalidParameterError, NonFiniteError, OutputFileError
from nldob.io.log import FIELDS, JointLog
from nldob.typing import Matrix

#: Extensions the writers understand.
FORMATS: tuple[str, ...] = (".csv", ".npz")


#: What a writer may be told to protect: paths of the inputs (``None`` entries are skipped).
Inputs = Iterable[str | os.PathLike[str] | None]


def check_output(path: str | os.PathLike[str], inputs: Inputs = ()) -> Path:
    """Refuse to write ``path`` if that would lose data or fail half-way; returns it as a ``Path``.

    Args:
        path: The output file (or directory) about to be written.
        inputs: The files the command reads (log, URDF, friction YAML, ...);
            ``None`` and paths that do not exist are skipped.

    Raises:
        OutputFileError: ``path`` is one of ``inputs`` (same device and inode,
            so a symlink or hard link to it too), an existing read-only file,
            or its folder does not exist.
    """
    target = Path(path)
    folder = target.parent
    if not folder.is_dir():
        raise OutputFileError(f"cannot write {os.fspath(path)}: the folder {os.fspath(folder)} does not exist")
    try:
        status = target.stat()
    except FileNotFoundError:
        return target  # a new file (or a dangling symlink, which is replaced, not followed): nothing to lose
    for source in inputs:
        if source is None:
            continue
        try:
            other = os.stat(source)
        except (OSError, ValueError):
            continue  # not a file (a robot's name): nothing to protect
        if (other.st_dev, other.st_ino) == (status.st_dev, status.st_ino):
            raise OutputFileError(
                f"refusing to write {os.fspath(path)}: it is the input {os.fspath(source)} "
                "(the output would replace it); choose another output name"
            )
    if not stat.S_ISDIR(status.st_mode) and not status.st_mode & (stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH):
        raise OutputFileError(f"refusing to replace {os.fspath(path)}: it is read-only (make it writable or remove it)")
    return target


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], inputs: Inputs = ()) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it to ``path``, on error delete it.

    ``path`` is checked first (:func:`check_output`, with the ``inputs`` to protect).
    The file renamed into place has the mode of the file it replaces, or ``0o666`` less the umask.
    """
    target = check_output(path, inputs)
    try:
        mode = stat.S_IMODE(target.stat().st_mode)
    except FileNotFoundError:
        mode = 0o666 & ~_umask()
    handle, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix, dir=target.parent)
    os.close(handle)
    temporary = Path(name)
    try:
        try:
            yield temporary
        except OSError as error:
            if isinstance(error, OutputFileError):
                if os.fspath(temporary) not in str(error):
                    raise
                # a writer that writes atomically itself (a plot) names this temporary: name the output instead
                raise OutputFileError(str(error).replace(os.fspath(temporary), os.fspath(target))) from error
            full = _full(target, temporary, error)
            if full is None:
                raise
            raise full from error
        if temporary.is_file():
            os.chmod(temporary, mode)
        os.replace(temporary, target)
    finally:
        with contextlib.suppress(FileNotFoundError):
            temporary.unlink()


def _full(target: Path, temporary: Path, error: OSError) -> OutputFileError | None:
    """Why a write stopped short, if the file met the size limit or the disk filled; ``None`` otherwise.

    numpy's own short-write error ("16384 requested and 14848 written") has no errno: the cause is found
    from the partial file's size, the process's file-size limit (``ulimit -f``) and the disk's free space.
    """
    short = error.errno is None and "requested and" in str(error)
    if error.errno not in (errno.EFBIG, errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC)) and not short:
        return None
    try:
        size = temporary.stat().st_size
    except OSError:
        size = 0
    limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0] if resource is not None else -1
    where = f"cannot write {os.fspath(target)}"
    after = f" after {size} bytes" if size else ""
    if error.errno == errno.EFBIG or (short and limit != getattr(resource, "RLIM_INFINITY", -1) and size >= limit):
        return OutputFileError(
            f"{where}: the file reached the file-size limit of {limit} bytes (ulimit -f){after}; "
            "nothing was written (raise the limit or write a smaller output)"
        )
    try:
        free = os.statvfs(target.parent).f_bavail * os.statvfs(target.parent).f_frsize
    except (OSError, AttributeError):
        free = -1
    reason = "the disk quota is exceeded" if error.errno == getattr(errno, "EDQUOT", None) else "the disk is full"
    return OutputFileError(
        f"{where}: {reason} ({free} bytes free in {os.fspath(target.parent)}){after}; "
        "nothing was written (free some space or write elsewhere)"
    )


def _umask() -> int:
    """The process's umask (read by setting and restoring it: the only portable way)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def output_format(path: str | os.PathLike[str], formats: Sequence[str] = FORMATS, what: str = "") -> str:
    """The format of ``path`` by its extension, one of ``formats``, or raise before any work is done.

    Every writer names its format this way (tables here, streamed estimates, events), so the refusal reads
    alike everywhere: ``cannot write [what to ]PATH: the extension must be .csv or .npz, got '.txt'``.

    Raises:
        InvalidParameterError: Another extension, or none.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in formats:
        allowed = ", ".join(formats[:-1]) + f" or {formats[-1]}" if len(formats) > 1 else formats[0]
        target = f"{what} to {os.fspath(path)}" if what else os.fspath(path)
        raise InvalidParameterError(f"cannot write {target}: the extension must be {allowed}, got {suffix or 'none'!r}")
    return suffix


def write_table(
    path: str | os.PathLike[str],
    header: Sequence[str],
    table: Matrix,
    arrays: Mapping[str, npt.NDArray[np.generic]],
    inputs: Inputs = (),
    comment: str = "",
) -> Path:
    """Write ``table`` (N, len(header)) as CSV, or ``arrays`` as NPZ, by the extension of ``path``; atomically.

    Args:
        path: A ``.csv`` or ``.npz`` file.
        header: The CSV's column names.
        table: The CSV's rows.
        arrays: The NPZ's arrays by name (the same data, as the reader of that form expects it).
        inputs: Files that must not be overwritten (:func:`check_output`).
        comment: A line written before the CSV's header (e.g. :func:`unit_line`'s); none when empty.

    Returns:
        The path written.

    Raises:
        InvalidParameterError: Another extension (before anything is written).
        OutputFileError: ``path`` is an input, read-only, or in a missing folder.
        NonFiniteError: The table or an array holds NaN or infinity (nothing is written).
    """
    suffix = output_format(path)
    for name, array in arrays.items():
        if array.dtype.kind in "fc":
            check_finite_output(os.fspath(path), name, array)
    with atomic_path(path, inputs) as temporary:
        if suffix == ".npz":
            with temporary.open("wb") as handle:  # a handle, so numpy does not append ".npz" to the temporary name
                np.savez(handle, **arrays)  # type: ignore[arg-type]
        else:
            lines = ([comment] if comment else []) + [",".join(header)]
            np.savetxt(temporary, table, delimiter=",", header="\n".join(lines), comments="", fmt="%.10g")
    return Path(path)


#: The position and velocity units of a joint by the unit of its effort.
MOTION_UNITS = {"N m": ("rad", "rad/s"), "N": ("m", "m/s")}


def unit_names(columns: Sequence[str], units: Sequence[str]) -> list[str]:
    """Each column with its unit, ``name [unit]``: the items of the CSV's comment line and of the NPZ's ``units``."""
    if len(columns) != len(units):
        raise InvalidParameterError(f"{len(units)} units for {len(columns)} columns")
    return [f"{name} [{unit}]" for name, unit in zip(columns, units, strict=True)]


def unit_line(columns: Sequence[str], units: Sequence[str]) -> str:
    """A CSV's leading comment, ``# units: t [s], external_effort.J [N m], ...``, one unit per column."""
    return "# units: " + ", ".join(unit_names(columns, units))


def log_columns(joint_names: Sequence[str], fields: Sequence[str] = FIELDS) -> list[str]:
    """A joint log's columns in the CSV layout: ``t``, then ``FIELD.J`` for each field and joint."""
    return ["t"] + [f"{field}.{joint}" for field in fields for joint in joint_names]


def log_units(effort_units: Sequence[str], fields: Sequence[str] = FIELDS) -> list[str]:
    """The unit of each of :func:`log_columns`, from each joint's effort unit (:data:`MOTION_UNITS`).

    Raises:
        InvalidParameterError: An effort unit that is not one of :data:`MOTION_UNITS`.
    """
    unknown = [unit for unit in effort_units if unit not in MOTION_UNITS]
    if unknown:
        raise InvalidParameterError(f"effort unit {unknown[0]!r} is not one of {sorted(MOTION_UNITS)}")
    by_field = {
        "position": [MOTION_UNITS[unit][0] for unit in effort_units],
        "velocity": [MOTION_UNITS[unit][1] for unit in effort_units],
        "effort": list(effort_units),
    }
    return ["s", *(unit for field in fields for unit in by_field[field])]


def write_log(
    path: str | os.PathLike[str], log: JointLog, inputs: Inputs = (), effort_units: Sequence[str] = ()
) -> Path:
    """Write ``log`` as CSV (``t``, ``position.J``, ``velocity.J``, ``effort.J``) or NPZ; returns the path.

    Args:
        path: A ``.csv`` or ``.npz`` file.
        log: The log.
        inputs: Files that must not be overwritten (:func:`check_output`).
        effort_units: Each joint's effort unit, ``"N m"`` or ``"N"`` (:func:`nldob.units.effort_units`
            of the robot): the CSV then starts with its ``# units:`` line, the NPZ holds ``units``
            (``name [unit]`` per column of the CSV layout, as the estimates'); neither when empty.

    Raises:
        InvalidParameterError: Another extension, or effort units that are not one per joint of those.
    """
    header = log_columns(log.joint_names)
    arrays = {name: getattr(log, name) for name in ("t", *FIELDS)}
    arrays["joint_names"] = np.array(log.joint_names, dtype=str)
    comment = ""
    if effort_units:
        units = tuple(effort_units)
        if len(units) != len(log.joint_names) or not set(units) <= set(MOTION_UNITS):
            raise InvalidParameterError(
                f"effort_units must be one of {sorted(MOTION_UNITS)} per joint of {log.joint_names}, got {units}"
            )
        named = unit_names(header, log_units(units))
        comment = "# units: " + ", ".join(named)
        arrays["units"] = np.array(named, dtype=str)
    table = np.column_stack([log.t, log.position, log.velocity, log.effort])
    return write_table(path, header, table, arrays, inputs, comment=comment)


def write_text(path: str | os.PathLike[str], text: str, inputs: Inputs = ()) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically, never over one of ``inputs``; returns the path."""
    with atomic_path(path, inputs) as temporary:
        temporary.write_text(text, encoding="utf-8")
    return Path(path)


def check_finite_output(target: str, name: str, array: npt.NDArray[np.generic]) -> None:
    """Raise :class:`~nldob.exceptions.NonFiniteError` naming the first row of ``array`` with NaN or infinity."""
    bad = np.argwhere(~np.isfinite(array))
    if bad.size:
        where = ", ".join(str(int(i)) for i in bad[0])
        raise NonFiniteError(
            f"not writing {target}: {name}[{where}] is {array[tuple(bad[0])]} "
            f"({int(np.count_nonzero(~np.isfinite(array)))} non-finite values); outputs must be finite"
        )
