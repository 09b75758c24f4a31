"""Tests of a batch's folder: nldob removes only what it made, its lock, outputs never over inputs, content resumes."""

from __future__ import annotations

import csv
import math
import os
import shutil
import warnings

import numpy as np
import pytest
from _batch import dask_client_fixture, distributed  # noqa: F401 - a fixture
from _logs import joint_state_csv, pushed_ur5, robot
from hypothesis import given, settings
from hypothesis import strategies as st

import nldob
from nldob.batch import estimate_many
from nldob.batch.outdir import LOCK, LOCK_MARKER, RUN_MARKER, OutputDirectory
from nldob.estimation.peaks import Peaks, accumulate_squares, combine_squares, root_mean_square
from nldob.exceptions import InvalidParameterError, OutputFileError


def _log(path, n=200, effort_scale=1.0):
    trajectory = pushed_ur5()
    ur5 = robot("ur5")
    t, q, v, tau = trajectory.t[:n], trajectory.q[:n], trajectory.v[:n], trajectory.tau[:n] * effort_scale
    return joint_state_csv(path, t, ur5.dof_names, q, v, tau)


def _user_entries(estimates):
    """A user's hidden entries beside the estimates: a .git folder, a notes file, a log named .mylog.csv."""
    (estimates / ".git" / "objects").mkdir(parents=True)
    (estimates / ".git" / "HEAD").write_text("ref: refs/heads/main\n")
    (estimates / ".notes.txt").write_text("do not lose me\n")
    (estimates / ".mylog.csv").write_text("t,position.a\n0,0\n")
    (estimates / ".nldob-run-0123456789abcdef").mkdir()  # our name, no marker: not provably ours
    (estimates / ".nldob-run-0123456789abcdef" / "x.parquet").write_text("a user's")
    return {p: p.read_bytes() for p in estimates.rglob("*") if p.is_file()}


def test_a_users_hidden_entries_survive(tmp_path):
    """Entering and leaving the directory keeps every hidden entry of estimates/ that nldob did not make."""
    estimates = tmp_path / "out" / "estimates"
    estimates.mkdir(parents=True)
    kept = _user_entries(estimates)
    with OutputDirectory(tmp_path / "out"):
        pass
    assert {p: p.read_bytes() for p in estimates.rglob("*") if p.is_file()} == kept


@settings(max_examples=25, deadline=None)
@given(st.sets(st.from_regex(r"\.[a-z0-9_-][a-z0-9._-]{0,12}", fullmatch=True), min_size=1, max_size=5))
def test_no_hidden_name_is_deleted(tmp_path_factory, names):
    """Whatever their names (``.nldob-run-*`` included), files nldob did not make are never deleted."""
    root = tmp_path_factory.mktemp("out")
    (root / "estimates").mkdir()
    for name in names:
        (root / "estimates" / name).write_text(name)
    with OutputDirectory(root):
        pass
    assert {p.name: p.read_text() for p in (root / "estimates").iterdir()} == {name: name for name in names}


def test_a_runs_own_staging_folder_is_removed_and_a_foreign_file_in_it_kept(tmp_path):
    """A killed run's staging folder (name and marker agree) is deleted; a file not nldob's in one is kept."""
    estimates = tmp_path / "estimates"
    estimates.mkdir()
    ours = estimates / ".nldob-run-00000000000000aa"
    ours.mkdir()
    (ours / RUN_MARKER).write_text("00000000000000aa\n")
    (ours / ".run.csv.parquet.x1y2.parquet").write_bytes(b"PAR1 cut")
    mixed = estimates / ".nldob-run-00000000000000bb"
    mixed.mkdir()
    (mixed / RUN_MARKER).write_text("00000000000000bb\n")
    (mixed / "notes.txt").write_text("mine")
    link = estimates / ".nldob-run-00000000000000cc"
    target = tmp_path / "elsewhere"
    target.mkdir()
    (target / RUN_MARKER).write_text("00000000000000cc\n")
    (target / "data.parquet").write_text("keep")
    link.symlink_to(target)
    with OutputDirectory(tmp_path) as directory:
        assert directory.staging.is_dir()
    assert not ours.exists()
    assert (mixed / "notes.txt").read_text() == "mine"
    assert (target / "data.parquet").read_text() == "keep"
    assert sorted(p.name for p in estimates.iterdir()) == [mixed.name, link.name]  # this run's own folder is gone


def test_the_lock_never_follows_a_symlink_or_truncates(tmp_path):
    """A symlink, a hard link or a foreign file at the lock's name is refused in one line and left intact."""
    log = tmp_path / "log.csv"
    log.write_text("t,position.a\n0,0\n")
    text = log.read_bytes()
    for kind in ("symlink", "hardlink", "foreign"):
        root = tmp_path / kind
        root.mkdir()
        lock = root / LOCK
        if kind == "symlink":
            lock.symlink_to(log)
        elif kind == "hardlink":
            os.link(log, lock)
        else:
            lock.write_text("my own notes\n")
        with pytest.raises(InvalidParameterError, match=r"refusing to use .* as the batch's lock") as caught:
            OutputDirectory(root).__enter__()
        assert "\n" not in str(caught.value)
        assert log.read_bytes() == text
    assert (tmp_path / "foreign" / LOCK).read_text() == "my own notes\n"


def test_the_lock_is_created_marked_and_reused(tmp_path):
    """A new lock holds the marker; an existing nldob lock (a killed run's) is reused and not refused."""
    with OutputDirectory(tmp_path):
        assert (tmp_path / LOCK).read_bytes() == LOCK_MARKER
    with OutputDirectory(tmp_path):
        pass
    (tmp_path / LOCK).write_bytes(b"")  # a run killed between creating and marking it
    with OutputDirectory(tmp_path):
        pass


def test_write_estimate_never_replaces_its_log(tmp_path):
    """nldob.write_estimate(path, result) refuses the log the result came from, by name or through a symlink."""
    path = _log(tmp_path / "run.csv")
    text = path.read_bytes()
    ur5 = robot("ur5")
    result = nldob.estimate_log(nldob.read_log(path, ur5), ur5, 300.0)
    assert str(path) in result.sources
    (tmp_path / "alias.csv").symlink_to(path)
    for target in (path, tmp_path / "alias.csv"):
        with pytest.raises(OutputFileError, match="it is the input"):
            nldob.write_estimate(target, result)
    assert path.read_bytes() == text


@pytest.mark.slow
def test_the_summary_is_never_written_over_an_input(tmp_path, dask_client):
    """A log named summary.csv inside the output folder is refused before anything is written."""
    out = tmp_path / "out"
    out.mkdir()
    for name in ("summary.csv",):
        log = _log(out / name)
        text = log.read_bytes()
        with pytest.raises(OutputFileError, match="it is the input"):
            estimate_many([log], "ur5", 300.0, out=out, client=dask_client)
        assert log.read_bytes() == text
        assert not (out / "estimates").exists() and not (out / LOCK).exists()
        log.unlink()


@pytest.mark.slow
def test_a_refused_batch_creates_nothing(tmp_path, dask_client):
    """No log found: the refusal leaves no output folder, estimates/ or lock behind."""
    with pytest.raises(InvalidParameterError):
        estimate_many([tmp_path / "nothing*.csv"], "ur5", 300.0, out=tmp_path / "out", client=dask_client)
    assert not (tmp_path / "out").exists()


def _doubled_masses(source, target):
    text = source.read_text()
    out, rest = [], text
    marker = '<mass value="'
    while marker in rest:
        head, rest = rest.split(marker, 1)
        value, rest = rest.split('"', 1)
        out.append(f'{head}{marker}{2 * float(value)!r}"')
    target.write_text("".join(out) + rest)


@pytest.mark.slow
def test_resumes_notice_every_change_and_nothing_else(tmp_path, dask_client):
    """A URDF edited in place, and a different log of equal name, size and mtime, rerun.

    A copy of the URDF (same text, another path) and a touched log are skipped.
    """
    urdf = tmp_path / "ur5.urdf"
    shutil.copy(robot("ur5").source, urdf)
    (tmp_path / "logs").mkdir()
    log = _log(tmp_path / "logs" / "a.csv")
    out = tmp_path / "out"
    first = estimate_many([log], urdf, 300.0, out=out, client=dask_client)
    assert first.count("ok") == 1
    _doubled_masses(robot("ur5").source, urdf)  # masses x2, in place
    assert estimate_many([log], urdf, 300.0, out=out, client=dask_client).count("ok") == 1
    copy = tmp_path / "copy.urdf"
    shutil.copy2(urdf, copy)
    assert estimate_many([log], copy, 300.0, out=out, client=dask_client).count("skipped") == 1
    stat = log.stat()
    text = log.read_bytes().split(b"\n")
    digits = text[5].split(b",")
    digits[1] = digits[1][:-1] + (b"1" if digits[1][-1:] != b"1" else b"2")  # one digit of one position
    text[5] = b",".join(digits)
    log.write_bytes(b"\n".join(text))
    os.utime(log, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    assert (log.stat().st_size, log.stat().st_mtime_ns) == (stat.st_size, stat.st_mtime_ns)
    assert estimate_many([log], copy, 300.0, out=out, client=dask_client).count("ok") == 1
    os.utime(log, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))
    assert estimate_many([log], copy, 300.0, out=out, client=dask_client).count("skipped") == 1


@settings(max_examples=40, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.floats(-300, 300),
    st.lists(st.integers(1, 40), min_size=1, max_size=6),
)
def test_rms_is_the_plain_rms_and_never_overflows(seed, exponent, cuts):
    """Chunked RMS equals sqrt(mean(x^2)) (computed exactly with Python floats scaled), finite for 1e300 values."""
    rng = np.random.default_rng(seed)
    values = rng.normal(size=(sum(cuts), 3)) * 10.0**exponent
    peak, scaled = np.zeros(3), np.zeros(3)
    parts = []
    start = 0
    for cut in cuts:
        chunk = values[start : start + cut]
        peak, scaled = accumulate_squares(peak, scaled, chunk)
        parts.append(accumulate_squares(np.zeros(3), np.zeros(3), chunk))
        start += cut
    rms = root_mean_square(peak, scaled, len(values))
    joined = root_mean_square(
        *combine_squares(np.array([p for p, _ in parts]), np.array([s for _, s in parts])), len(values)
    )
    top = np.abs(values).max(axis=0)
    expected = [
        t * math.sqrt(math.fsum((x / t) ** 2 for x in column) / len(values)) if t else 0.0
        for t, column in zip(top, values.T, strict=True)
    ]
    assert np.isfinite(rms).all()
    np.testing.assert_allclose(rms, expected, rtol=1e-12)  # each term <= 1, N <= 240 of them: rounding only
    np.testing.assert_allclose(joined, expected, rtol=1e-12)


@pytest.mark.slow
def test_a_huge_finite_estimate_gives_a_finite_summary(tmp_path, dask_client):
    """A log whose estimate reaches 1e200 (finite) gives finite rms in summary.csv, and no numpy warning leaks."""
    log = _log(tmp_path / "huge.csv", effort_scale=1e200)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        summary = estimate_many([log], "ur5", 300.0, out=tmp_path / "out", client=dask_client)
        peaks = Peaks(("a",))
        peaks.add(np.arange(3.0), np.full((3, 1), 1e300))
        np.testing.assert_allclose(peaks.rms, [1e300], rtol=1e-15)
    assert summary.count("ok") == 1
    with (tmp_path / "out" / "summary.csv").open(newline="") as handle:
        row = next(csv.DictReader(handle))
    figures = [float(value) for key, value in row.items() if key.startswith(("peak.", "rms.", "duration"))]
    assert all(math.isfinite(x) for x in figures) and max(figures) > 1e150


@pytest.mark.parametrize(
    ("option", "value", "bound"),
    [("segments", 1000, "from 1 to 256"), ("workers", 100000, "from 1 to"), ("segments", 0, "from 1 to 256")],
)
def test_sizes_are_bounded_in_one_line(tmp_path, option, value, bound):
    """--segments 1000 and --workers 100000 are refused before any cluster starts, stating the bound."""
    log = _log(tmp_path / "a.csv")
    with pytest.raises(InvalidParameterError, match=f"{option} must be an integer {bound}") as caught:
        estimate_many([log], "ur5", 300.0, out=tmp_path / "out", **{option: value})
    assert "\n" not in str(caught.value)
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_a_scheduler_that_never_answers_times_out(tmp_path, monkeypatch):
    """A --scheduler address that accepts and never answers is refused after the stated timeout, in one line."""
    import socket
    import time

    from nldob.batch import runner

    monkeypatch.setattr(runner, "SCHEDULER_TIMEOUT", 2.0)
    log = _log(tmp_path / "a.csv")
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(8)
        port = server.getsockname()[1]
        start = time.monotonic()
        with pytest.raises(
            InvalidParameterError, match=r"cannot connect to the Dask scheduler .* within 2 s"
        ) as caught:
            estimate_many([log], "ur5", 300.0, out=tmp_path / "out", scheduler=f"tcp://127.0.0.1:{port}")
        assert time.monotonic() - start < 30.0
    assert "\n" not in str(caught.value)


def test_a_run_stopped_before_writing_leaves_nothing_it_made(tmp_path):
    """An error inside a fresh folder's run removes the folders and the lock it made; what was written stays.

    A folder that existed before is kept, and so is a file written into estimates/ (with the folders that
    hold it): only what this run made and is still empty goes.
    """
    root = tmp_path / "new" / "out"
    with pytest.raises(RuntimeError), OutputDirectory(root):
        raise RuntimeError("refused")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(RuntimeError), OutputDirectory(root) as directory:
        directory.output("a.csv").write_text("an estimate")
        raise RuntimeError("stopped")
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*")) == [
        "new",
        "new/out",
        "new/out/estimates",
        "new/out/estimates/a.csv.parquet",
    ]
    (tmp_path / "new" / "out" / "estimates" / "a.csv.parquet").unlink()
    with pytest.raises(RuntimeError), OutputDirectory(root):
        raise RuntimeError("refused")
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*")) == [
        "new",
        "new/out",
        "new/out/estimates",
    ]
