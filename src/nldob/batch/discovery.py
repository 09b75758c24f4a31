"""Which logs a batch reads, and the name of each one's output.

An input is a log file, a directory or a glob pattern:

- a file (``.csv``, ``.npz``, ``.bag``, ``.db3``, ``.mcap``) or a ROS 2 bag
  directory (one with ``metadata.yaml``) is one log, named by its file name;
- a directory is searched recursively for such files and bag directories (a
  bag directory's storage files are its own, not logs of their own; hidden
  entries and the batch's output directory are passed over), each named by
  its path relative to the directory;
- a pattern (``*``, ``?``, ``[``; ``**`` for any depth, as :func:`glob.glob`
  matches them)
  is expanded, and each match is taken as a file or a directory is, named
  relative to the pattern's directory part before its first wildcard (a
  match through a symbolic link back up the tree is passed over).

The output name is that relative path with ``/`` replaced by ``__``, extension
kept: ``site1/robotA/run3.csv`` under ``logs/`` is ``site1__robotA__run3.csv``
(``estimates/site1__robotA__run3.csv.parquet``). A log reached twice is taken
once, and a folder reached again (a symbolic link back up the tree, or two links
to one folder) is searched once, by the first path that reaches it; two logs
with the same name, or an input that yields no log, are errors.
"""

from __future__ import annotations

import fnmatch
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from nldob.exceptions import InvalidParameterError
from nldob.io.bag import is_bag

#: File extensions of logs (ROS 2 bag directories are recognised by their metadata.yaml).
LOG_SUFFIXES: tuple[str, ...] = (".csv", ".npz", ".bag", ".db3", ".mcap")
_MAGIC = set("*?[")


@dataclass(frozen=True)
class LogInput:
    """One log of a batch.

    Attributes:
        path: The log, as reached from the input (a file or a ROS 2 bag directory).
        name: Its output name (see the module docstring).
    """

    path: Path
    name: str


def discover(inputs: Sequence[str | os.PathLike[str]], exclude: Path | None = None) -> list[LogInput]:
    """The logs of ``inputs``, in input order and sorted within a directory or pattern.

    Args:
        inputs: Files, directories or glob patterns.
        exclude: A directory never searched (the batch's output directory).

    Raises:
        InvalidParameterError: An input that does not exist, matches nothing or
            holds no log; a file of another type; two logs with the same output name.
    """
    found: list[LogInput] = []
    seen: set[Path] = set()
    names: dict[str, tuple[Path, int]] = {}
    skip = None if exclude is None else Path(exclude).resolve()
    for number, given in enumerate(inputs):
        text = os.fspath(given)
        logs = list(_expand(text, skip))
        if not logs:
            raise InvalidParameterError(
                f"no log in {text} (looked for {', '.join(LOG_SUFFIXES)} and ROS 2 bag folders)"
            )
        for log in logs:
            resolved = log.path.resolve()
            if resolved in seen:
                continue
            if log.name in names:
                other, source = names[log.name]
                advice = (
                    "rename one of them: an output is named by the log's path below the input, its folders "
                    "joined by '__'"
                    if source == number
                    else "give their common parent directory as the input, so that their names differ"
                )
                raise InvalidParameterError(f"{other} and {log.path} would both be written as {log.name}; {advice}")
            seen.add(resolved)
            names[log.name] = (log.path, number)
            found.append(log)
    return found


def output_name(relative: Path) -> str:
    """``site1/robotA/run3.csv`` -> ``site1__robotA__run3.csv``."""
    return "__".join(relative.parts)


def _expand(text: str, skip: Path | None) -> Iterator[LogInput]:
    if any(character in _MAGIC for character in text):
        root = _pattern_root(text)
        parts = Path(text).parts[len(root.parts) if root != Path(".") else 0 :]
        for match in sorted(_glob(root, parts, frozenset({root.resolve()}))):
            yield from _entry(match, root, skip, explicit=False)
        return
    path = Path(text)
    if not path.exists():
        raise InvalidParameterError(f"no such log, directory or pattern: {text}")
    yield from _entry(path, path.parent if (path.is_file() or is_bag(path)) else path, skip, explicit=True)


def _entry(path: Path, root: Path, skip: Path | None, explicit: bool) -> Iterator[LogInput]:
    """A file, bag directory or directory to search, named relative to ``root``."""
    if is_bag(path) and (path.is_dir() or path.suffix.lower() in LOG_SUFFIXES):
        yield LogInput(path, output_name(path.relative_to(root)))
    elif path.is_file():
        if path.suffix.lower() in LOG_SUFFIXES:
            yield LogInput(path, output_name(path.relative_to(root)))
        elif explicit:
            raise InvalidParameterError(
                f"{path} is not a log: the extension must be one of {', '.join(LOG_SUFFIXES)} (or a ROS 2 bag folder)"
            )
    elif path.is_dir():
        yield from _search(path, root, skip, set())


def _search(directory: Path, root: Path, skip: Path | None, visited: set[Path]) -> Iterator[LogInput]:
    """The logs below ``directory``; a folder reached again (a symlink loop, or two links to one) is searched once."""
    real = directory.resolve()
    if (skip is not None and real == skip) or real in visited:
        return
    visited.add(real)
    for entry in sorted(directory.iterdir()):
        if entry.name.startswith("."):
            continue
        if entry.is_dir() and not is_bag(entry):
            yield from _search(entry, root, skip, visited)
        else:
            yield from _entry(entry, root, skip, explicit=False)


def _glob(directory: Path, parts: Sequence[str], above: frozenset[Path]) -> Iterator[Path]:
    """The paths below ``directory`` matching ``parts`` as :func:`glob.glob` matches them, never around a loop.

    ``glob.glob`` follows a symbolic link back up the tree at every level (``**`` through two such links
    takes time exponential in the depth); here a folder already ``above`` the current one is not entered.
    """
    if not parts:
        yield directory
        return
    part, rest = parts[0], parts[1:]
    if part == "**":
        yield from _glob(directory, rest, above)
    if not any(character in _MAGIC for character in part):
        if (directory / part).exists() or (directory / part).is_symlink():
            yield from _glob(directory / part, rest, above)
        return
    try:
        entries = sorted(directory.iterdir())
    except OSError:  # not a folder, unreadable
        return
    for entry in entries:
        if entry.name.startswith(".") and not part.startswith("."):
            continue  # as glob: hidden names only for a pattern that starts with a dot
        if part == "**":
            real = entry.resolve()
            if entry.is_dir() and real not in above:
                yield from _glob(entry, parts, above | {real})
        elif fnmatch.fnmatchcase(entry.name, part):
            real = entry.resolve()
            if not rest or (entry.is_dir() and real not in above):
                yield from _glob(entry, rest, above | {real})


def _pattern_root(pattern: str) -> Path:
    """The directories of ``pattern`` before its first component with a wildcard."""
    parts = Path(pattern).parts
    fixed = []
    for part in parts:
        if any(character in _MAGIC for character in part):
            break
        fixed.append(part)
    return Path(*fixed) if fixed else Path(".")
