"""Tests of nldob.estimate_many on a Dask cluster: outputs, summary, resumability, failures, atomic writes."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from _batch import corpus, dask_client_fixture, distributed, pq, read_estimate, reference  # noqa: F401 - a fixture
from _logs import joint_state_csv, pushed_ur5, robot

import nldob
from nldob.batch import estimate_many
from nldob.batch.outdir import OutputDirectory
from nldob.batch.runner import local_cluster
from nldob.exceptions import InvalidParameterError


def _threads_cluster():
    """One worker thread in this process (so monkeypatches apply), served on loopback TCP."""
    return local_cluster(1, processes=False)


def _summary(path):
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.mark.slow
def test_outputs_are_nldob_estimate_bit_for_bit(tmp_path, dask_client):
    """Each log's Parquet is estimate_log's, bit for bit: CSV, differentiated CSV, NPZ, ROS 2 bag, with a wrench."""
    logs = corpus(tmp_path / "logs")
    summary = estimate_many([tmp_path / "logs"], "ur5", 300.0, out=tmp_path / "out", frame="tool0", client=dask_client)
    assert summary.exit_code == 0 and summary.count("ok") == 4
    assert sorted(p.name for p in (tmp_path / "out" / "estimates").iterdir()) == sorted(f"{n}.parquet" for n in logs)
    for name, path in logs.items():
        t, effort, wrench = read_estimate(tmp_path / "out" / "estimates" / f"{name}.parquet")
        expected = reference(path, frame="tool0")
        np.testing.assert_array_equal(t, expected.t)
        np.testing.assert_array_equal(effort, expected.external_effort)
        np.testing.assert_array_equal(wrench, expected.wrench)
    assert dask_client.status == "running"  # a client passed in is left open


@pytest.mark.slow
def test_summary_columns_and_values(tmp_path, dask_client):
    """summary.csv: log, status, samples, duration, error, peak.J and rms.J per joint, a row per log, exact numbers."""
    logs = corpus(tmp_path / "logs")
    estimate_many([tmp_path / "logs"], "ur5", 300.0, out=tmp_path / "out", client=dask_client)
    rows = _summary(tmp_path / "out" / "summary.csv")
    names = robot("ur5").dof_names
    assert list(rows[0]) == ["log", "status", "samples", "duration", "error"] + [f"peak.{j}" for j in names] + [
        f"rms.{j}" for j in names
    ]
    by_log = {row["log"]: row for row in rows}
    for path in logs.values():
        row = by_log[str(path)]
        expected = reference(path)
        assert (row["status"], int(row["samples"]), row["error"]) == ("ok", len(expected.t), "")
        assert float(row["duration"]) == expected.t[-1] - expected.t[0]
        peaks = [float(row[f"peak.{j}"]) for j in names]
        np.testing.assert_array_equal(peaks, abs(expected.external_effort).max(axis=0))
        rms = [float(row[f"rms.{j}"]) for j in names]  # summed per chunk: the same to rounding
        np.testing.assert_allclose(rms, np.sqrt(np.mean(expected.external_effort**2, axis=0)), rtol=1e-12)


@pytest.mark.slow
def test_rerun_skips_what_is_done_and_redoes_what_changed(tmp_path, dask_client):
    """A rerun skips what is done and unchanged, and redoes what changed.

    Unchanged: also after a touch (the hash decides). Redone: a changed input,
    a lost output, and every log when a parameter changes.
    """
    logs = corpus(tmp_path / "logs")
    out = tmp_path / "out"
    first = estimate_many([tmp_path / "logs"], "ur5", 300.0, out=out, client=dask_client)
    assert first.count("ok") == 4
    again = estimate_many([tmp_path / "logs"], "ur5", 300.0, out=out, client=dask_client)
    assert again.count("skipped") == 4
    assert [row.peak for row in again.rows] == [row.peak for row in first.rows]  # the rows come from the manifest
    touched = logs["site1__robotA__run1.csv"]
    os.utime(touched, ns=(time.time_ns(), time.time_ns() + 10**9))  # a new time, the same bytes
    changed = logs["site2__run3.npz"]
    with np.load(changed) as archive:
        arrays = dict(archive)
    arrays["effort"] = arrays["effort"] + 1.0
    np.savez(changed, **arrays)
    (out / "estimates" / "site2__run4.parquet").unlink()
    third = estimate_many([tmp_path / "logs"], "ur5", 300.0, out=out, client=dask_client)
    status = {row.log: row.status for row in third.rows}
    assert status == {
        str(logs["site1__robotA__run1.csv"]): "skipped",
        str(logs["site1__robotA__run2.csv"]): "skipped",
        str(changed): "ok",
        str(logs["site2__run4"]): "ok",
    }
    _, effort, _ = read_estimate(out / "estimates" / "site2__run3.npz.parquet")
    np.testing.assert_array_equal(effort, reference(changed).external_effort)
    other_gain = estimate_many([tmp_path / "logs"], "ur5", 200.0, out=out, client=dask_client)
    assert other_gain.count("ok") == 4


@pytest.mark.slow
def test_a_bad_log_fails_alone(tmp_path, dask_client):
    """A log of another robot and an unreadable one fail with their one-line reasons; the others are done."""
    corpus(tmp_path / "logs")
    (tmp_path / "logs" / "other.csv").write_text("t,position.x,velocity.x,effort.x\n0,0,0,0\n0.001,0,0,0\n")
    (tmp_path / "logs" / "broken.npz").write_bytes(b"not a zip")
    summary = estimate_many([tmp_path / "logs"], "ur5", 300.0, out=tmp_path / "out", client=dask_client)
    assert summary.exit_code == 1
    failed = {row.log: row.error for row in summary.failed}
    assert "is not a log of ur5" in failed[str(tmp_path / "logs" / "other.csv")]
    assert "broken.npz is not an .npz archive" in failed[str(tmp_path / "logs" / "broken.npz")]
    assert summary.count("ok") == 4
    rows = _summary(tmp_path / "out" / "summary.csv")
    assert {row["status"] for row in rows} == {"ok", "failed"}
    assert all(row["samples"] == "" and "\n" not in row["error"] for row in rows if row["status"] == "failed")
    again = estimate_many([tmp_path / "logs"], "ur5", 300.0, out=tmp_path / "out", client=dask_client)
    assert (again.count("skipped"), again.count("failed")) == (4, 2)  # failures are tried again


@pytest.mark.slow
def test_an_error_while_writing_leaves_no_file(tmp_path, monkeypatch):
    """A writer raising after its first chunk leaves no output, no temporary, and a failed row.

    The workers are threads of this process, so the patch applies; the next
    run, unpatched, writes the complete file.
    """
    from nldob.streaming import parquet

    calls = {"n": 0}
    original = parquet.ParquetEstimateWriter._write

    def failing(self, *args):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError("disk full (simulated)")
        original(self, *args)

    trajectory = pushed_ur5()
    ur5 = robot("ur5")
    (tmp_path / "logs").mkdir()
    path = joint_state_csv(
        tmp_path / "logs" / "a.csv", trajectory.t, ur5.dof_names, trajectory.q, trajectory.v, trajectory.tau
    )
    monkeypatch.setattr(parquet.ParquetEstimateWriter, "_write", failing)
    with _threads_cluster() as cluster, distributed.Client(cluster) as client:
        summary = estimate_many([path], "ur5", 300.0, out=tmp_path / "out", client=client, rows=100)
    assert summary.failed[0].error == "OSError: disk full (simulated)"
    assert list((tmp_path / "out" / "estimates").iterdir()) == []
    monkeypatch.undo()
    with _threads_cluster() as cluster, distributed.Client(cluster) as client:
        assert estimate_many([path], "ur5", 300.0, out=tmp_path / "out", client=client, rows=100).exit_code == 0
    _, effort, _ = read_estimate(tmp_path / "out" / "estimates" / "a.csv.parquet")
    np.testing.assert_array_equal(effort, reference(path).external_effort)


@pytest.mark.slow
def test_a_killed_run_leaves_no_half_file(tmp_path):
    """SIGKILL of a running ``nldob batch`` leaves no file under an output's name.

    The whole process group is killed, workers included; the cut temporary is in
    the run's staging folder, which the rerun deletes before writing the complete output.
    """
    trajectory = pushed_ur5()
    ur5 = robot("ur5")
    k = np.arange(30000) % len(trajectory.t)
    (tmp_path / "logs").mkdir()
    path = joint_state_csv(
        tmp_path / "logs" / "long.csv",
        1e-3 * np.arange(1, len(k) + 1),
        ur5.dof_names,
        trajectory.q[k],
        trajectory.v[k],
        trajectory.tau[k],
    )
    out = tmp_path / "out"
    command = [sys.executable, "-m", "nldob.apps.cli", "batch", str(path), "--robot", "ur5", "--gain", "300"]
    command += ["--out", str(out), "--workers", "1", "--chunk-rows", "500"]
    process = subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not any((out / "estimates").glob(".nldob-run-*/.long.csv.parquet.*")):
            time.sleep(0.02)
        time.sleep(0.3)  # a few chunks into the file
    finally:
        os.killpg(process.pid, 9)
        process.wait()
    estimates = out / "estimates"
    assert not (estimates / "long.csv.parquet").exists()
    assert any(p.name.startswith(".long.csv.parquet.") for p in estimates.glob(".nldob-run-*/*"))  # the cut temporary
    rerun = subprocess.run(command, capture_output=True, text=True, check=False)
    assert rerun.returncode == 0, rerun.stderr
    assert [p.name for p in estimates.iterdir()] == ["long.csv.parquet"]
    _, effort, _ = read_estimate(estimates / "long.csv.parquet")
    np.testing.assert_array_equal(effort, reference(path).external_effort)


@pytest.mark.slow
def test_an_existing_scheduler_is_used_and_left_running(tmp_path):
    """With scheduler=ADDRESS the batch runs on that cluster and leaves it running (a client can still use it)."""
    corpus(tmp_path / "logs")
    with _threads_cluster() as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        summary = estimate_many([tmp_path / "logs"], "ur5", 300.0, out=tmp_path / "out", scheduler=address)
        assert summary.count("ok") == 4
        with distributed.Client(address) as client:
            assert client.submit(sum, [1, 2]).result() == 3
            assert len(client.scheduler_info()["workers"]) == 1


def test_bad_arguments(tmp_path, dask_client):
    """Gain and bandwidth both or neither, segments < 1, a locked output directory: clear errors before any work."""
    corpus(tmp_path / "logs")
    with pytest.raises(InvalidParameterError, match="either a bandwidth"):
        estimate_many([tmp_path / "logs"], "ur5", 300.0, bandwidth=10.0, out=tmp_path / "out", client=dask_client)
    with pytest.raises(InvalidParameterError, match="either a bandwidth"):
        estimate_many([tmp_path / "logs"], "ur5", out=tmp_path / "out", client=dask_client)
    with pytest.raises(InvalidParameterError, match="segments"):
        estimate_many([tmp_path / "logs"], "ur5", 300.0, out=tmp_path / "out", segments=0, client=dask_client)
    with OutputDirectory(tmp_path / "out"), pytest.raises(InvalidParameterError, match="another nldob batch"):
        estimate_many([tmp_path / "logs"], "ur5", 300.0, out=tmp_path / "out", client=dask_client)


@pytest.mark.slow
def test_bandwidth_chooses_the_gain(tmp_path, dask_client):
    """--bandwidth F gives gain_for_bandwidth's gain (NDOB) or K = 2 pi F (momentum), recorded in the metadata."""
    logs = corpus(tmp_path / "logs")
    path = logs["site1__robotA__run1.csv"]
    estimate_many([path], "ur5", bandwidth=10.0, out=tmp_path / "out", client=dask_client)
    gain = nldob.gain_for_bandwidth(robot("ur5"), 10.0).gain
    _, effort, _ = read_estimate(tmp_path / "out" / "estimates" / "run1.csv.parquet")
    np.testing.assert_array_equal(effort, reference(path, gain=gain).external_effort)
    metadata = pq.read_schema(tmp_path / "out" / "estimates" / "run1.csv.parquet").metadata
    assert f'"gain": {gain!r}' in metadata[b"nldob.parameters"].decode()
    estimate_many([path], "ur5", bandwidth=10.0, observer="momentum", out=tmp_path / "out2", client=dask_client)
    _, effort, _ = read_estimate(tmp_path / "out2" / "estimates" / "run1.csv.parquet")
    np.testing.assert_array_equal(effort, reference(path, gain=2 * np.pi * 10.0, observer="momentum").external_effort)


@pytest.mark.slow
def test_import_nldob_does_not_import_dask_or_pyarrow():
    """Importing nldob (and the CLI) stays light; nldob.estimate_many is nldob.batch.estimate_many, loaded on use."""
    code = (
        "import sys, nldob, nldob.apps.cli; "
        "heavy = [m for m in ('dask', 'distributed', 'pyarrow') if m in sys.modules]; "
        "assert not heavy, heavy; "
        "import nldob.batch; assert nldob.estimate_many is nldob.batch.estimate_many"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
