"""A log whose time is integer ms, integer ns or whole-number ms floats is estimated as the same log in seconds.

By every entry: ``estimate_log`` of ``read_log``, the streamed estimate to NPZ, Parquet and CSV,
``nldob estimate`` and ``nldob batch``. Before the one reader per format, the streamed paths
announced "converted to seconds" and then estimated on the raw values (every step 1 s or 1e9 s).

Tolerances: the seconds log holds ``t = k / 1000`` as the nearest double, while the converted
times are ``(t_k - t_0) * 1e-3`` computed in double; the two differ by an ulp or so (1e-19 s on a
1 ms step, a relative 1e-16), which moves a 10 Hz observer's estimate by far less than 1e-12 N m.
The CSV output holds 10 significant digits, so there the written precision is the tolerance.
"""

from __future__ import annotations

import csv
import warnings
from pathlib import Path

import numpy as np
import pytest
from _logs import pushed_ur5, read_estimate_csv, robot

import nldob
from nldob.apps.cli import main
from nldob.exceptions import LogWarning
from nldob.streaming import stream_estimate

N = 600
GAIN = 300.0
EPOCH_NS = 1_700_000_000_123_456_789  # an epoch stamp: integers beyond float64's exact range

#: Time encodings: name -> (times as written in the file, from the sample index k).
ENCODINGS = {
    "seconds": lambda k: k * 1e-3,
    "integer_ms": lambda k: k.astype(np.int64),
    "integer_ns_from_zero": lambda k: k.astype(np.int64) * 1_000_000,
    "integer_ns_epoch": lambda k: EPOCH_NS + k.astype(np.int64) * 1_000_000,
    "whole_ms_floats": lambda k: k.astype(np.float64) + 5000.0,
}


def _write(path: Path, t_written: np.ndarray) -> Path:
    """The pushed UR5 as a JointState CSV or named-schema NPZ, time column as given (integers stay integers)."""
    trajectory = pushed_ur5()
    names = robot("ur5").dof_names
    q, v, tau = trajectory.q[:N], trajectory.v[:N], trajectory.tau[:N]
    if path.suffix == ".npz":
        np.savez(path, t=t_written, position=q, velocity=v, effort=tau, joint_names=np.array(names))
        return path
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["t", *(f"{f}.{j}" for f in ("position", "velocity", "effort") for j in names)])
        for k in range(N):
            stamp = str(int(t_written[k])) if t_written.dtype.kind in "iu" else repr(float(t_written[k]))
            writer.writerow([stamp, *(repr(float(x)) for x in (*q[k], *v[k], *tau[k]))])
    return path


def _reference(tmp_path: Path, suffix: str) -> nldob.Estimate:
    path = _write(tmp_path / f"seconds{suffix}", ENCODINGS["seconds"](np.arange(N)))
    ur5 = robot("ur5")
    return nldob.estimate_log(nldob.read_log(path, ur5), ur5, GAIN)


@pytest.mark.parametrize("encoding", [name for name in ENCODINGS if name != "seconds"])
@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_every_entry_estimates_converted_time_as_seconds(tmp_path, encoding, suffix):
    """In memory, streamed to NPZ / Parquet / CSV: the estimate of the seconds log, with the unit noted."""
    pq = pytest.importorskip("pyarrow.parquet", reason="Parquet output needs the batch extra (pyarrow)")
    ur5 = robot("ur5")
    reference = _reference(tmp_path, suffix)
    path = _write(tmp_path / f"{encoding}{suffix}", ENCODINGS[encoding](np.arange(N)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        log = nldob.read_log(path, ur5)
        in_memory = nldob.estimate_log(log, ur5, GAIN)
        streamed = {out: stream_estimate(path, tmp_path / f"est{out}", ur5, GAIN, rows=97) for out in (".npz", ".csv")}
        stream_estimate(path, tmp_path / "est.parquet", ur5, GAIN, rows=97)
    assert any("converted to seconds" in note for note in log.notes)
    assert streamed[".npz"].notes == in_memory.notes
    np.testing.assert_allclose(log.t, reference.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(in_memory.external_effort, reference.external_effort, rtol=0, atol=1e-12)
    with np.load(tmp_path / "est.npz") as archive:
        np.testing.assert_allclose(archive["t"], reference.t, rtol=0, atol=1e-12)
        np.testing.assert_allclose(archive["external_effort"], reference.external_effort, rtol=0, atol=1e-12)
    table = pq.read_table(tmp_path / "est.parquet")
    np.testing.assert_allclose(table.column("t").to_numpy(), reference.t, rtol=0, atol=1e-12)
    for j, name in enumerate(ur5.dof_names):
        column = table.column(f"external_effort.{name}").to_numpy()
        np.testing.assert_allclose(column, reference.external_effort[:, j], rtol=0, atol=1e-12)
    written = read_estimate_csv(tmp_path / "est.csv")[1]
    np.testing.assert_allclose(written[:, 0], reference.t, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(written[:, 1:], reference.external_effort, rtol=1e-9, atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("encoding", ["integer_ms", "integer_ns_epoch"])
def test_the_commands_estimate_converted_time_as_seconds(tmp_path, encoding, capsys):
    """``nldob estimate`` (streamed to NPZ) and ``nldob batch`` (Parquet): the seconds log's estimate."""
    pq = pytest.importorskip("pyarrow.parquet", reason="nldob batch needs the batch extra")
    pytest.importorskip("distributed", reason="nldob batch needs the batch extra")
    reference = _reference(tmp_path, ".csv")
    folder = tmp_path / "logs"
    folder.mkdir()
    path = _write(folder / f"{encoding}.csv", ENCODINGS[encoding](np.arange(N)))
    assert main(["estimate", str(path), "--robot", "ur5", "--gain", str(GAIN), "-o", str(tmp_path / "e.npz")]) == 0
    with np.load(tmp_path / "e.npz") as archive:
        np.testing.assert_allclose(archive["t"], reference.t, rtol=0, atol=1e-12)
        np.testing.assert_allclose(archive["external_effort"], reference.external_effort, rtol=0, atol=1e-12)
    arguments = ["batch", str(folder), "--robot", "ur5", "--gain", str(GAIN), "--out", str(tmp_path / "b")]
    assert main([*arguments, "--workers", "1"]) == 0
    table = pq.read_table(tmp_path / "b" / "estimates" / f"{encoding}.csv.parquet")
    np.testing.assert_allclose(table.column("t").to_numpy(), reference.t, rtol=0, atol=1e-12)
    with (tmp_path / "b" / "summary.csv").open() as handle:
        row = next(r for r in csv.DictReader(line for line in handle if not line.startswith("#")))
    assert float(row["duration"]) == pytest.approx(reference.t[-1] - reference.t[0], rel=1e-9)  # seconds, not 599
    capsys.readouterr()


def test_a_seconds_log_starting_with_a_long_step_is_not_taken_for_milliseconds(tmp_path):
    """T = 0, 1.000, 1.001, ...: whole numbers at the head only; the whole column decides, so no unit note."""
    ur5 = robot("ur5")
    t = np.concatenate([[0.0], 1.0 + 1e-3 * np.arange(N - 1)])
    path = _write(tmp_path / "seconds.csv", t)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        log = nldob.read_log(path, ur5)
        scanned = nldob.streaming.scan_log(path, ur5)
    assert not any("milliseconds" in note for note in (*log.notes, *scanned.notes))
    np.testing.assert_array_equal(log.t, t)
