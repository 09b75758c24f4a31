"""What a batch has done, so that a rerun into the same directory skips it: ``DIR/manifest.jsonl``.

One JSON line per log estimated, appended (and flushed to disk) as soon as its
output has been renamed into place: the log's output name, the run's
parameters, the fingerprint of the input and of the output, and the log's
summary row. A line cut by an interruption is ignored when the manifest is
read; the last line of a log wins.

A log is skipped when its last record has the same parameters and both files
are unchanged. The parameters name every file by its content (the URDF's and
the friction YAML's SHA-256, not their paths), and a file is unchanged when its
SHA-256 is the recorded one: a URDF edited in place, or a different log with
the same name, size and modification time (``cp -p``, ``rsync``, ``tar``),
reruns; a moved, copied or touched one does not. (The size is compared first,
only to reject quickly.) A ROS 2 bag directory's fingerprint covers every file
in it (names and contents; the size is their sum, the time the latest).

The manifest is opened for appending without following a symlink, after
:func:`nldob.io.writers.check_output` has compared it with every input; a line
that is not UTF-8 or not a record (a cut line, a line not nldob's) is ignored.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from nldob.exceptions import OutputFileError
from nldob.io.writers import Inputs, check_output

#: File name of the manifest in the output directory.
MANIFEST = "manifest.jsonl"
_BLOCK = 1 << 20


@dataclass(frozen=True)
class Fingerprint:
    """Size, modification time and content hash of a file (or a bag directory).

    Attributes:
        size: Bytes.
        mtime_ns: Modification time in nanoseconds (the latest file's, for a directory).
        sha256: Hex digest of the contents (for a directory: of each file's relative name and contents).
    """

    size: int
    mtime_ns: int
    sha256: str

    @classmethod
    def of(cls, path: Path) -> Fingerprint:
        """The fingerprint of ``path`` (reads it whole, a block at a time)."""
        files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
        digest = hashlib.sha256()
        size = mtime = 0
        for file in files:
            if path.is_dir():
                digest.update(file.relative_to(path).as_posix().encode() + b"\0")
            stat = file.stat()
            size, mtime = size + stat.st_size, max(mtime, stat.st_mtime_ns)
            with file.open("rb") as handle:
                while block := handle.read(_BLOCK):
                    digest.update(block)
        return cls(size, mtime, digest.hexdigest())

    def matches(self, path: Path) -> bool:
        """Whether ``path`` is unchanged since this fingerprint (see the module docstring)."""
        if not path.exists():
            return False
        size, _ = _size_and_time(path)
        return size == self.size and Fingerprint.of(path).sha256 == self.sha256


@dataclass(frozen=True)
class Record:
    """One log done: what it was made from and with, and its summary row.

    Attributes:
        name: The log's output name.
        parameters: The run's parameters (robot, gain, observer, ...), as JSON values.
        source: The input's fingerprint.
        output: The output's fingerprint.
        row: The log's summary row (:class:`nldob.batch.summary.LogSummary` as a dict).
    """

    name: str
    parameters: dict[str, Any]
    source: Fingerprint
    output: Fingerprint
    row: dict[str, Any]


class Manifest:
    """The records of an output directory, read once, appended to as logs complete.

    Args:
        directory: The batch's output directory.
        inputs: The batch's input files, which the manifest must not be.
    """

    def __init__(self, directory: Path, inputs: Inputs = ()) -> None:
        """Read the existing records (a cut last line is ignored)."""
        self.path = directory / MANIFEST
        self.inputs = tuple(inputs)
        self.records: dict[str, Record] = {}
        for record in self._read():
            self.records[record.name] = record

    def done(self, name: str, parameters: dict[str, Any], source: Path, output: Path) -> Record | None:
        """The record of ``name`` if it can be skipped: same parameters, input and output unchanged."""
        record = self.records.get(name)
        if record is None or record.parameters != parameters:
            return None
        if not (record.output.matches(output) and record.source.matches(source)):
            return None
        return record

    def add(self, record: Record) -> None:
        """Append a record and flush it to disk."""
        line = json.dumps(asdict(record), sort_keys=True, allow_nan=False)
        check_output(self.path, self.inputs)
        flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
        try:
            descriptor = os.open(self.path, flags, 0o666)
        except OSError as error:
            raise OutputFileError(
                f"cannot append to {self.path}: {error.strerror} (a symlink is never followed)"
            ) from error
        with os.fdopen(descriptor, "a", encoding="utf-8") as handle:
            handle.write(line + "\n")
            handle.flush()
            os.fsync(handle.fileno())
        self.records[record.name] = record

    def _read(self) -> Iterator[Record]:
        if not self.path.exists():
            return
        for raw in self.path.read_bytes().splitlines():
            try:
                line = raw.decode("utf-8")
                data = json.loads(line)
                yield Record(
                    data["name"],
                    data["parameters"],
                    Fingerprint(**data["source"]),
                    Fingerprint(**data["output"]),
                    data["row"],
                )
            except (ValueError, KeyError, TypeError, RecursionError):  # RecursionError: [[[[... nested
                continue  # a line cut by an interruption, or not ours


def _size_and_time(path: Path) -> tuple[int, int]:
    if not path.is_dir():
        stat = path.stat()
        return stat.st_size, stat.st_mtime_ns
    stats = [p.stat() for p in path.rglob("*") if p.is_file()]
    return sum(s.st_size for s in stats), max((s.st_mtime_ns for s in stats), default=0)
