"""``open_chunks``: any supported log opened for chunked reading, chosen by its extension as ``read_log`` does.

``.csv`` (:class:`nldob.io.csv.CsvChunks`), ``.npz`` of either schema
(:class:`nldob.io.npz.NpzChunks`), ``.bag`` / ``.db3`` / ``.mcap`` or a ROS 2
bag directory (:class:`nldob.io.bag.BagChunks`): the one reader of each
format, which ``read_log`` concatenates. The readers take the robot's joint
names (not the robot).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from nldob.exceptions import LogFileNotFoundError, LogFormatError
from nldob.io.artefacts import Clock
from nldob.io.bag import DEFAULT_TOPIC, BagChunks, is_bag
from nldob.io.chunks import CHUNK_ROWS, LogChunks
from nldob.io.csv import CsvChunks
from nldob.io.log import ExtraJoints
from nldob.io.npz import NpzChunks


def open_chunks(
    path: str | os.PathLike[str],
    joints: Sequence[str] | None = None,
    robot_name: str = "the robot",
    extra_joints: ExtraJoints | None = None,
    topic: str = DEFAULT_TOPIC,
    rows: int = CHUNK_ROWS,
    in_memory: bool = False,
    clock: Clock = "auto",
) -> LogChunks:
    """Open a joint log for reading ``rows`` samples at a time.

    Args:
        path: A ``.csv``, ``.npz``, ``.bag``, ``.db3`` or ``.mcap`` file, or a ROS 2 bag directory.
        joints: The robot's joint names, in its order (``None``: the log's).
        robot_name: For messages.
        extra_joints: ``"error"`` or ``"ignore"`` for joints the robot lacks
            (``None``: ``"ignore"`` for bags, ``"error"`` otherwise, as ``read_log``).
        topic: The JointState topic of a bag.
        rows: Samples per chunk.
        in_memory: The log will be read whole (:meth:`~nldob.io.chunks.LogChunks.read`): a bag's decoded
            messages are kept between its passes instead of being decoded again.
        clock: ``"auto"``: stamps jittered around a robot clock rebuilt on its ticks; ``"logged"``: the
            stamps as they are; ``"uniform"``: t0 + k * (median step) (:mod:`nldob.io.artefacts`).

    Raises:
        LogFileNotFoundError: No such file.
        LogFormatError: An unknown extension, or what the format's reader finds wrong.
    """
    file = Path(path)
    suffix = file.suffix.lower()
    if is_bag(file):
        return BagChunks(file, joints, robot_name, extra_joints or "ignore", topic, rows, in_memory, clock)
    if suffix == ".csv":
        return CsvChunks(file, joints, robot_name, extra_joints or "error", rows, clock)
    if suffix == ".npz":
        return NpzChunks(file, joints, robot_name, extra_joints or "error", rows, clock)
    if not file.exists():
        raise LogFileNotFoundError(f"log file not found: {file}")
    raise LogFormatError(
        f"{file.name}: unknown log format {suffix or '(no extension)'!r}; use .csv, .npz, .bag, .db3 or .mcap"
    )


def chunkable(path: str | os.PathLike[str]) -> bool:
    """Whether :func:`open_chunks` reads ``path`` by chunks: always (every format has one reader, by chunks).

    Kept for its callers; a file :func:`open_chunks` refuses (missing, unknown extension) counts as chunkable,
    so that its error is the one reported.
    """
    return True
