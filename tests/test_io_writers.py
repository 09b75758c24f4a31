"""Tests of nldob.io.writers: logs round-trip through the readers, formats by extension, no partial file."""

from __future__ import annotations

import errno
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _logs import sines
from _robots import robot

import nldob
from nldob.exceptions import InvalidParameterError, NonFiniteError, OutputFileError
from nldob.io.writers import atomic_path, check_output, write_log, write_table


def test_log_round_trips_through_the_readers(tmp_path):
    """write_log output (CSV and NPZ) reads back to the same log."""
    t, q, v = sines(20, 6)
    log = nldob.JointLog(t, q, v, -q, robot("ur5").dof_names)
    for name in ("l.csv", "l.npz"):
        back = nldob.read_log(write_log(tmp_path / name, log), robot("ur5"))
        for key in ("t", "position", "velocity", "effort"):
            np.testing.assert_allclose(getattr(back, key), getattr(log, key), rtol=1e-9)  # 10 digits in CSV


def test_no_partial_file_on_error(tmp_path):
    """An error while writing leaves neither the target nor the temporary file; the old target is kept."""
    (tmp_path / "keep.csv").write_text("old")
    with pytest.raises(RuntimeError), atomic_path(tmp_path / "keep.csv") as temporary:
        temporary.write_text("half")
        raise RuntimeError("disk full")
    assert [p.name for p in tmp_path.iterdir()] == ["keep.csv"] and (tmp_path / "keep.csv").read_text() == "old"


def test_bad_extension(tmp_path):
    """A log to an extension other than .csv or .npz is refused before anything is written."""
    t, q, v = sines(3, 6)
    with pytest.raises(InvalidParameterError, match=r"cannot write .*l\.txt: the extension must be \.csv or \.npz"):
        write_log(tmp_path / "l.txt", nldob.JointLog(t, q, v, q, robot("ur5").dof_names))
    assert list(tmp_path.iterdir()) == []


def _log(rows: int = 5) -> nldob.JointLog:
    t, q, v = sines(rows, 6)
    return nldob.JointLog(t, q, v, -q, robot("ur5").dof_names)


@pytest.mark.parametrize("alias", ["same", "relative", "symlink", "hardlink"])
def test_an_input_is_never_written_over(tmp_path, monkeypatch, alias):
    """An output that is an input, by path, by another spelling, a symlink or a hard link (same st_ino), is refused."""
    source = write_log(tmp_path / "in.csv", _log())
    before = source.read_bytes()
    target = {"same": source, "relative": tmp_path / "sub" / ".." / "in.csv"}.get(alias, tmp_path / "alias.csv")
    (tmp_path / "sub").mkdir()
    if alias == "symlink":
        target.symlink_to(source)
    elif alias == "hardlink":
        os.link(source, target)
    monkeypatch.chdir(tmp_path)
    for writer in (lambda: write_log(target, _log(7), inputs=["in.csv"]), lambda: check_output(target, [source])):
        with pytest.raises(OutputFileError, match="it is the input"):
            writer()
    assert source.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted({"in.csv", "sub", target.name})


def test_inputs_that_are_not_files_are_skipped(tmp_path):
    """Inputs that name no file (a robot's name, None, a missing path) protect nothing and raise nothing."""
    assert check_output(tmp_path / "o.csv", [None, "ur5", tmp_path / "missing.urdf"]) == tmp_path / "o.csv"


def test_read_only_output_is_refused(tmp_path):
    """An existing read-only output is refused (by its mode bits, so also for root), and left as it was."""
    target = tmp_path / "o.csv"
    target.write_text("keep")
    target.chmod(0o444)
    with pytest.raises(OutputFileError, match="read-only"):
        write_log(target, _log())
    assert target.read_text() == "keep" and [p.name for p in tmp_path.iterdir()] == ["o.csv"]


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_new_outputs_honour_the_umask_and_replaced_ones_keep_their_mode(tmp_path, mask):
    """A new file gets 0o666 & ~umask (as open() gives it, not mkstemp's 0600); a replaced file keeps its mode."""
    old = os.umask(mask)
    try:
        created = write_log(tmp_path / "new.npz", _log())
        (tmp_path / "old.csv").write_text("x")
        (tmp_path / "old.csv").chmod(0o640)
        replaced = write_log(tmp_path / "old.csv", _log())
    finally:
        os.umask(old)
    assert stat.S_IMODE(created.stat().st_mode) == 0o666 & ~mask
    assert stat.S_IMODE(replaced.stat().st_mode) == 0o640


def test_missing_folder_is_named_not_a_temporary(tmp_path):
    """A missing output folder is named in the error, not the hidden temporary file the writer would make."""
    with pytest.raises(OutputFileError, match=r"the folder .*nowhere does not exist") as caught:
        write_log(tmp_path / "nowhere" / "o.csv", _log())
    assert "/." not in str(caught.value)


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_tables_are_not_written(tmp_path, value):
    """A table holding NaN or infinity is refused naming the entry, and no file is left."""
    arrays = {"t": np.arange(3.0), "x": np.array([[1.0], [value], [2.0]])}
    for name in ("o.csv", "o.npz"):
        with pytest.raises(NonFiniteError, match=r"x\[1, 0\] is"):
            write_table(tmp_path / name, ["t", "x"], np.column_stack([arrays["t"], arrays["x"]]), arrays)
    assert list(tmp_path.iterdir()) == []


_LIMITED = """
import resource, sys
import numpy as np
resource.setrlimit(resource.RLIMIT_FSIZE, (40960, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
from nldob.io.writers import write_table
try:
    x = np.arange(100_000, dtype=float)
    write_table(sys.argv[1], ["x"], x[:, None], {"x": x})
except Exception as error:
    print(type(error).__name__, error)
"""


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_the_file_size_limit_is_named(tmp_path, suffix):
    """Under ``ulimit -f`` (40960 bytes) a write stopped short names the output, the limit, and leaves nothing.

    Before, the message was ``[Errno 27] File too large`` (or numpy's "16384 requested and 14848 written"),
    naming neither the file nor the limit.
    """
    out = tmp_path / f"big{suffix}"
    env = {**os.environ, "PYTHONPATH": str(Path(nldob.__file__).parents[1])}
    done = subprocess.run([sys.executable, "-c", _LIMITED, str(out)], capture_output=True, text=True, env=env)
    assert done.stdout.startswith(
        f"OutputFileError cannot write {out}: the file reached the file-size limit of 40960 bytes (ulimit -f)"
    ), (done.stdout, done.stderr)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("error", "expected"),
    [
        (OSError(errno.ENOSPC, "No space left on device"), "the disk is full"),
        (OSError("16384 requested and 14848 written"), "the disk is full"),  # numpy's short write, no errno
    ],
)
def test_a_full_disk_is_named(tmp_path, error, expected):
    """A write that fails for lack of space names the output, the free space and the bytes written; nothing left."""
    out = tmp_path / "e.csv"
    with pytest.raises(
        OutputFileError, match=rf"cannot write .*e\.csv: {expected} \(\d+ bytes free in .*\) after 5 bytes"
    ):
        with atomic_path(out) as temporary:
            temporary.write_bytes(b"12345")
            raise error
    assert list(tmp_path.iterdir()) == []


def test_other_os_errors_pass_unchanged(tmp_path):
    """An OSError that is not a size or space failure (EIO) is raised as it was."""
    with pytest.raises(OSError, match="Input/output error") as info, atomic_path(tmp_path / "e.csv"):
        raise OSError(errno.EIO, "Input/output error")
    assert not isinstance(info.value, OutputFileError)
