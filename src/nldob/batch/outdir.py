"""A batch's output directory: ``estimates/NAME.parquet``, ``summary.csv``, ``manifest.jsonl``, and a lock.

Only one batch writes into a directory at a time: it holds an exclusive
``fcntl.flock`` on ``DIR/.nldob-batch.lock`` while it runs (the operating
system releases it if the process dies, so a killed run never leaves the
directory locked). The lock file is created exclusively (``O_CREAT | O_EXCL``)
and never through a symlink (``O_NOFOLLOW``); an existing one is reused only
when it is a regular file with one link whose text is nldob's (empty, or
starting with :data:`LOCK_MARKER`), and it is never truncated otherwise.

nldob removes only what it made and can prove it made. Every run writes its
unfinished files (streamed estimates, segment parts, their temporaries) in a
staging folder of its own, ``estimates/.nldob-run-TOKEN`` (created with
``mkdir``, so never one that existed), holding the marker file
``.nldob-run`` whose text names that token; finished outputs are renamed from
there over their final, visible names. The next run (holding the lock)
deletes a staging folder only when its name and its marker agree, and in it
only regular files ending in ``.parquet`` and the marker; anything else in
it is left, and so is every other entry of ``estimates/`` (a user's
``.git``, ``.notes.txt``, a log named ``.mylog.csv``).
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import stat
from pathlib import Path
from types import TracebackType

from nldob.exceptions import InvalidParameterError

try:  # POSIX; elsewhere the directory is not locked
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

ESTIMATES = "estimates"
LOCK = ".nldob-batch.lock"
#: The first line of every lock file nldob writes.
LOCK_MARKER = b"nldob batch lock\n"
#: The marker file inside a run's staging folder, and the prefix of that folder's name.
RUN_MARKER = ".nldob-run"
_STAGING = re.compile(r"\.nldob-run-([0-9a-f]{16})")
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)


class OutputDirectory:
    """The output directory of one run (a context manager holding the lock).

    Args:
        root: The directory (created if absent, on entering).
    """

    def __init__(self, root: str | os.PathLike[str]) -> None:
        """Name the paths; nothing is created before entering."""
        self.root = Path(root)
        self.estimates = self.root / ESTIMATES
        self.token = secrets.token_hex(8)
        self.staging = self.estimates / f"{RUN_MARKER}-{self.token}"
        self._lock: int | None = None
        self._made: list[Path] = []

    def output(self, name: str) -> Path:
        """The estimate of the log named ``name``."""
        return self.estimates / f"{name}.parquet"

    def __enter__(self) -> OutputDirectory:
        """Take the lock, create ``estimates/``, delete the staging folders of earlier runs, make this one's.

        A refusal here (a lock that is not nldob's, another batch writing) leaves nothing this run made.
        """
        self._made = []
        try:
            self._make(self.root)
            self._lock = open_lock(self.root / LOCK)
            self._made.append(self.root / LOCK)
            self._make(self.estimates)
            for entry in self.estimates.iterdir():
                remove_staging(entry)
            self.staging.mkdir()
            (self.staging / RUN_MARKER).write_text(f"{self.token}\n", encoding="utf-8")
        except BaseException:
            self._undo()
            raise
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None
    ) -> None:
        """Delete this run's staging folder and release the lock; after a refusal, also what this run made."""
        if kind is not None:
            self._undo()
            return
        try:
            remove_staging(self.staging)
        finally:
            self._release()

    def _make(self, folder: Path) -> None:
        """Create ``folder`` and its missing parents, noting each one this run made (for :meth:`_undo`)."""
        try:
            for path in reversed([path for path in (folder, *folder.parents) if not path.exists()]):
                with contextlib.suppress(FileExistsError):  # made meanwhile by someone else: not ours
                    path.mkdir()
                    self._made.append(path)
        except OSError as error:
            raise InvalidParameterError(f"cannot create the output directory {self.root}: {error}") from error

    def _undo(self) -> None:
        """Remove this run's staging folder, then what this run made, newest first, while it is empty."""
        try:
            remove_staging(self.staging)
            for path in reversed(self._made):
                with contextlib.suppress(OSError):  # not empty: something was written after all, it stays
                    if path == self.root / LOCK:
                        path.unlink()  # still held by this run: no other batch has it
                    else:
                        path.rmdir()
        finally:
            self._release()
            self._made = []

    def _release(self) -> None:
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None


def open_lock(path: Path) -> int:
    """Open and ``flock`` the lock file at ``path`` (see the module docstring); its descriptor.

    Raises:
        InvalidParameterError: ``path`` is a symlink, a directory, a file with other links, a file
            that is not nldob's lock, or another batch holds the lock.
    """
    flags = os.O_RDWR | _NOFOLLOW | _CLOEXEC
    try:
        descriptor = os.open(path, flags | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        descriptor = _reuse_lock(path, flags)
    else:
        os.write(descriptor, LOCK_MARKER)
    if fcntl is not None:
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as error:
            os.close(descriptor)
            raise InvalidParameterError(f"another nldob batch is writing into {path.parent}") from error
    return descriptor


def _reuse_lock(path: Path, flags: int) -> int:
    """The existing lock file, opened without truncating or following it, if it is nldob's."""
    refusal = f"refusing to use {path} as the batch's lock"
    try:
        descriptor = os.open(path, flags)
    except OSError as error:  # ELOOP: a symlink; EISDIR: a directory
        kind = "a symlink" if path.is_symlink() else error.strerror
        raise InvalidParameterError(f"{refusal}: it is {kind}, not a file nldob made; remove it") from error
    info = os.fstat(descriptor)
    head = os.read(descriptor, len(LOCK_MARKER)) if stat.S_ISREG(info.st_mode) else b""
    if not stat.S_ISREG(info.st_mode) or info.st_nlink != 1 or not (info.st_size == 0 or head == LOCK_MARKER):
        os.close(descriptor)
        why = "it has other hard links" if info.st_nlink != 1 else "it is not a lock nldob wrote"
        raise InvalidParameterError(f"{refusal}: {why}; move it away")
    return descriptor


def remove_staging(entry: Path) -> bool:
    """Delete ``entry`` if it is a run's staging folder (its name and marker agree); whether it is gone.

    Only regular files ending in ``.parquet`` and the marker are deleted; the folder itself only once empty.
    """
    match = _STAGING.fullmatch(entry.name)
    if match is None:
        return False
    try:
        if not stat.S_ISDIR(entry.lstat().st_mode):
            return False
        marker = entry / RUN_MARKER
        if not stat.S_ISREG(marker.lstat().st_mode) or marker.read_text(encoding="utf-8") != f"{match[1]}\n":
            return False
    except (OSError, UnicodeDecodeError):
        return False
    for file in entry.iterdir():
        with contextlib.suppress(OSError):
            if file.name.endswith(".parquet") and stat.S_ISREG(file.lstat().st_mode):
                file.unlink()
    with contextlib.suppress(OSError):
        if [file.name for file in entry.iterdir()] == [RUN_MARKER]:  # else something not nldob's is in it: kept
            marker.unlink()
            entry.rmdir()
    return not entry.exists()
