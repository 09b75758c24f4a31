"""Tests of nldob.streaming: a log estimated chunk by chunk is estimate_log's result bit for bit, in bounded memory."""

from __future__ import annotations

import importlib.util
import tracemalloc
import warnings

import numpy as np
import pytest
from _logs import UR5_COULOMB, UR5_OFFSET, UR5_VISCOUS, joint_state_csv, messages_from, pushed_ur5, robot, write_bag

import nldob
from nldob.exceptions import InvalidParameterError, LogFormatError, LogWarning, NonFiniteError, SingularityWarning
from nldob.friction import FrictionModel
from nldob.io import timeline as timeline_module
from nldob.io.chunked import chunkable
from nldob.streaming import stream_estimate


def _parquet():
    return pytest.importorskip("pyarrow.parquet", reason="Parquet output needs the batch extra (pyarrow)")


def _log(n=400, seed=1):
    """The pushed UR5 on jittered times with a gap (a step of 12 median steps), so dt varies and is not nominal."""
    trajectory = pushed_ur5()
    rng = np.random.default_rng(seed)
    steps = rng.uniform(0.8e-3, 1.2e-3, n)
    steps[n // 2] = 12e-3
    return np.cumsum(steps), trajectory.q[:n], trajectory.v[:n], trajectory.tau[:n]


def _whole(path, **options):
    """estimate_log of read_log, the reference."""
    ur5 = robot("ur5")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        return nldob.estimate_log(nldob.read_log(path, ur5), ur5, 300.0, **options)


def _read(path):
    """t, external effort and wrench (or None) of an output file of any format."""
    if path.suffix == ".npz":
        with np.load(path) as archive:
            wrench = np.hstack([archive["force"], archive["torque"]]) if "force" in archive.files else None
            return archive["t"], archive["external_effort"], wrench
    if path.suffix == ".parquet":
        table = _parquet().read_table(path)
        columns = {name: table.column(name).to_numpy() for name in table.column_names}
        effort = np.column_stack([columns[f"external_effort.{j}"] for j in robot("ur5").dof_names])
        axes = [f"{kind}.{axis}" for kind in ("force", "torque") for axis in "xyz"]
        wrench = np.column_stack([columns[a] for a in axes]) if "force.x" in columns else None
        return columns["t"], effort, wrench
    raise AssertionError(path)


CASES = [
    ("ndob", None, True),
    ("ndob", "exact", False),
    ("ndob", "euler", True),
    ("momentum", None, False),
    ("momentum", "backward_euler", True),
]


@pytest.mark.parametrize("observer, discretization, velocity", CASES)
@pytest.mark.parametrize("suffix", [".npz", ".parquet"])
def test_streamed_estimate_equals_estimate_log(tmp_path, observer, discretization, velocity, suffix):
    """Chunks of 37 rows, irregular steps and a gap, logged or differentiated velocities: estimate_log bit for bit."""
    t, q, v, tau = _log()
    path = joint_state_csv(tmp_path / "log.csv", t, robot("ur5").dof_names, q, v if velocity else None, tau)
    options = {"observer": observer, "discretization": discretization}
    gain = 2.0 if discretization == "euler" else 300.0 if observer == "ndob" else 60.0  # euler: the 12 ms gap
    if suffix == ".parquet":
        _parquet()
    out = tmp_path / f"est{suffix}"
    with pytest.warns(LogWarning, match="gap"):
        result = stream_estimate(path, out, robot("ur5"), gain, rows=37, **options)
    ur5 = robot("ur5")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        reference = nldob.estimate_log(nldob.read_log(path, ur5), ur5, gain, **options)
    got_t, got, wrench = _read(out)
    np.testing.assert_array_equal(got_t, reference.t)
    np.testing.assert_array_equal(got, reference.external_effort)
    assert wrench is None
    assert result.notes == reference.notes
    np.testing.assert_array_equal(result.peak, abs(reference.external_effort).max(axis=0))
    np.testing.assert_allclose(result.rms, np.sqrt(np.mean(reference.external_effort**2, axis=0)), rtol=1e-12)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["log.csv", out.name])  # no temporary left


def test_csv_output_is_the_same_text_with_frame_and_friction(tmp_path):
    """CSV out with a frame and a friction model (offsets removed): the text write_estimate writes, byte for byte."""
    t, q, v, tau = _log(300)
    path = joint_state_csv(tmp_path / "log.csv", t, robot("ur5").dof_names, q, v, tau + UR5_OFFSET)
    nan = np.full(6, np.nan)
    friction = FrictionModel(robot("ur5").dof_names, UR5_VISCOUS, UR5_COULOMB, UR5_OFFSET, nan, nan, (0,) * 6, "ur5")
    out, reference_out = tmp_path / "est.csv", tmp_path / "ref.csv"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        result = stream_estimate(path, out, robot("ur5"), 300.0, friction=friction, frame="tool0", rows=50)
    nldob.write_estimate(reference_out, _whole(path, friction=friction, frame="tool0"))
    assert out.read_text() == reference_out.read_text()
    assert result.frame == "tool0" and result.peak_force is not None
    assert robot("ur5").viscous.tolist() == [0.0] * 6  # the robot's friction is restored


@pytest.mark.parametrize("suffix", [".npz", ".parquet"])
def test_frame_columns_equal_write_estimate(tmp_path, suffix):
    """With a frame through a singular stretch: wrench, flags (bool) and sigma_min are write_estimate's, bit for bit.

    The arm is bent to its elbow singularity (q3 = 0) for a third of the log, so
    that some chunks of 50 rows are damped and some not; the NPZ must hold the
    same arrays (names, dtypes, values) as write_estimate's, and the Parquet the
    same columns; the streamed peaks are the whole estimate's, and so is the summary text.
    """
    t, q, v, tau = _log(300)
    q = q.copy()
    q[100:200, 2] = 0.0
    path = joint_state_csv(tmp_path / "log.csv", t, robot("ur5").dof_names, q, v, tau)
    if suffix == ".parquet":
        _parquet()
    out = tmp_path / f"est{suffix}"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        with pytest.warns(SingularityWarning, match="chunks have samples near a singularity"):
            result = stream_estimate(path, out, robot("ur5"), 300.0, frame="tool0", rows=50)
        with pytest.warns(SingularityWarning):
            reference = _whole(path, frame="tool0")
    assert reference.singular is not None and 0 < reference.singular.sum() < len(reference.t)
    if suffix == ".npz":
        nldob.write_estimate(tmp_path / "ref.npz", reference)
        with np.load(out) as got, np.load(tmp_path / "ref.npz") as expected:
            assert got.files == expected.files
            for name in expected.files:
                assert got[name].dtype == expected[name].dtype, name
                np.testing.assert_array_equal(got[name], expected[name], err_msg=name)
    else:
        table = _parquet().read_table(out)
        assert table.schema.field("singular").type == "bool"
        np.testing.assert_array_equal(table.column("singular").to_numpy(), reference.singular)
        np.testing.assert_array_equal(table.column("sigma_min").to_numpy(), reference.sigma_min)
        _, _, wrench = _read(out)
        np.testing.assert_array_equal(wrench, reference.wrench)
    seen = reference.observable[:, :3].all(axis=1)  # the peak force is over the samples whose force is observable
    assert 0 < seen.sum() < len(seen)
    assert result.peak_force == float(np.abs(reference.wrench[seen, :3]).max())
    assert nldob.estimation.summary(result.peaks) == nldob.estimation.summary(reference)
    assert "damped near a singularity" in nldob.estimation.summary(reference)


def test_bag_streamed_equals_estimate_log(tmp_path):
    """A ROS 2 bag without velocities, streamed in chunks of 16, gives estimate_log's numbers and start_ns."""
    t, q, v, tau = _log(150)
    messages = messages_from(t, robot("ur5").dof_names, q, v, tau, 10**18)
    for message in messages:
        message["velocity"] = []
    bag = write_bag(tmp_path / "bag", messages)
    out = tmp_path / "est.npz"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        stream_estimate(bag, out, robot("ur5"), 300.0, rows=16)
    _, got, _ = _read(out)
    whole = _whole(bag)
    np.testing.assert_array_equal(got, whole.external_effort)
    with np.load(out) as archive:
        assert int(archive["start_ns"]) == whole.start_ns > 10**18  # the epoch of t = 0, the bag's first stamp


def test_streamed_parquet_keeps_the_bags_epoch(tmp_path):
    """The Parquet of a streamed bag carries nldob.start_ns, the bag's first stamp (as the NPZ's start_ns)."""
    pq = _parquet()
    t, q, v, tau = _log(100)
    bag = write_bag(tmp_path / "bag", messages_from(t, robot("ur5").dof_names, q, v, tau, 10**18 + 123))
    out = tmp_path / "est.parquet"
    with pytest.warns(LogWarning, match="gap"):  # _log's gap
        stream_estimate(bag, out, robot("ur5"), 300.0, rows=16)
    assert int(pq.read_schema(out).metadata[b"nldob.start_ns"]) == _whole(bag).start_ns > 10**18  # its first stamp


def test_an_error_mid_log_leaves_no_file(tmp_path):
    """A NaN in a late chunk stops the run with read_log's message; no output and no temporary file remain."""
    t, q, v, tau = _log(300)
    q = q.copy()
    q[250, 1] = np.nan
    path = joint_state_csv(tmp_path / "log.csv", t, robot("ur5").dof_names, q, v, tau)
    for suffix in (".csv", ".npz", ".parquet"):
        if suffix == ".parquet" and importlib.util.find_spec("pyarrow") is None:
            continue
        with pytest.raises(LogFormatError, match="line 252"):
            stream_estimate(path, tmp_path / f"est{suffix}", robot("ur5"), 300.0, rows=40)
    assert [p.name for p in tmp_path.iterdir()] == ["log.csv"]


def test_bad_output_extension_fails_first(tmp_path):
    """An unknown output extension is refused before the log is read (the log need not exist)."""
    with pytest.raises(InvalidParameterError, match=r"\.csv, \.npz or \.parquet"):
        stream_estimate(tmp_path / "missing.csv", tmp_path / "out.txt", robot("ur5"), 300.0)


def _peak_memory(path, out, rows):
    tracemalloc.start()
    try:
        stream_estimate(path, out, robot("ur5"), 300.0, rows=rows)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.slow
def test_peak_memory_does_not_grow_with_the_log(tmp_path, monkeypatch):
    """Peak traced memory for a 6x longer log is the same within 10 %, while the log itself grows 6x.

    Both logs are many chunks long (8 and 48 chunks of 500 rows, the timeline's
    blocks set to 500 samples too), so both runs reach the steady state of two
    chunks held. tracemalloc counts the Python heap deterministically up to
    allocator caches (repeated runs differ by a few kB); a whole-log read
    would grow with the log's arrays alone by 3 x 6 x 8 bytes a sample,
    2.3 MB for 20,000 more samples, against a 500-row chunk's 0.07 MB.
    """
    monkeypatch.setattr(timeline_module, "BLOCK", 500)
    ur5 = robot("ur5")
    trajectory = pushed_ur5()
    paths = {}
    for n in (4000, 24000):
        k = np.arange(n) % len(trajectory.t)
        t = 1e-3 * np.arange(1, n + 1)
        paths[n] = joint_state_csv(tmp_path / f"log{n}.csv", t, ur5.dof_names, trajectory.q[k], None, trajectory.tau[k])
    _peak_memory(paths[4000], tmp_path / "warm.npz", 500)  # first-call caches (imports, the folded model)
    short, long = (_peak_memory(paths[n], tmp_path / f"out{n}.npz", 500) for n in (4000, 24000))
    assert long < 1.1 * short, (short, long)


def test_an_arrays_schema_npz_is_streamed(tmp_path):
    """The README's NPZ (q, v, tau, dt) is read by chunks too: its streamed estimate is the whole log's, bit for bit."""
    _, q, v, tau = _log(50)
    path = tmp_path / "log.npz"
    np.savez(path, q=q, v=v, tau=tau, dt=1e-3)
    assert chunkable(path) and chunkable(tmp_path / "other.csv")
    out = tmp_path / "est.npz"
    stream_estimate(path, out, robot("ur5"), 300.0, rows=16)
    _, got, _ = _read(out)
    np.testing.assert_array_equal(got, _whole(path).external_effort)


FAMILY = [
    ("higher_order", 2 * np.pi * 20.0, {"order": 2}),
    ("kalman", None, {"velocity_noise": 1e-3, "disturbance_rate": 50.0}),
    ("sliding_mode", None, {"rate_bound": 200.0}),
]


@pytest.mark.parametrize("observer, gain, figures", FAMILY)
def test_the_family_streams_as_estimate_log_runs_it(tmp_path, observer, gain, figures):
    """Every observer of the family runs on the streamed entry too, bit for bit estimate_log's numbers.

    One pipeline: the streaming path takes the family's figures (ObserverOptions) as estimate_log does
    (before, stream_estimate(..., observer="kalman") failed asking for velocity_noise it could not be given).
    """
    t, q, v, tau = _log(300)
    ur5 = robot("ur5")
    path = joint_state_csv(tmp_path / "log.csv", t, ur5.dof_names, q, v, tau)
    options = nldob.ObserverOptions(**figures)
    out = tmp_path / "est.npz"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        result = stream_estimate(path, out, ur5, gain, observer=observer, rows=41, options=options)
        reference = nldob.estimate_log(nldob.read_log(path, ur5), ur5, gain, observer=observer, options=options)
    got_t, got, _ = _read(out)
    np.testing.assert_array_equal(got_t, reference.t)
    np.testing.assert_array_equal(got, reference.external_effort)
    assert result.notes == reference.notes
    assert np.abs(got).max() > 0.0  # the push is seen: not an all-zero run that would equal anything


@pytest.mark.parametrize("suffix", [".csv", ".npz", ".parquet"])
@pytest.mark.parametrize("field", ["t", "external_effort", "wrench", "sigma_min"])
def test_a_writer_refuses_non_finite_rows(tmp_path, suffix, field):
    """Every streamed writer (CSV, NPZ, Parquet: also the batch's) refuses a NaN or infinity, naming the global row.

    Nothing of the refused rows is written: the rows before them are, and the caller discards the file.
    """
    from nldob.streaming.writers import open_writer
    from nldob.wrench import WrenchResult

    if suffix == ".parquet":
        pytest.importorskip("pyarrow")
    writer = open_writer(tmp_path / f"e{suffix}", suffix, ["a", "b"], "tool0", 6)
    t = np.arange(6, dtype=np.float64) * 1e-3
    arrays = {
        "t": t,
        "external_effort": np.ones((6, 2)),
        "wrench": np.ones((6, 6)),
        "sigma_min": np.full(6, 0.5),
    }
    writer.write(
        t[:2],
        arrays["external_effort"][:2],
        WrenchResult(
            arrays["wrench"][:2], np.zeros(2, bool), arrays["sigma_min"][:2], observable=np.ones((2, 6), bool)
        ),
    )
    arrays[field] = arrays[field].copy()
    arrays[field][3] = np.nan if field != "sigma_min" else np.inf
    rest = WrenchResult(
        arrays["wrench"][2:], np.zeros(4, bool), arrays["sigma_min"][2:], observable=np.ones((4, 6), bool)
    )
    when = "" if field == "t" else r" \(t = 0\.003 s\)"
    with pytest.raises(NonFiniteError, match=rf"not writing the estimate: {field} at row 3{when} is"):
        writer.write(arrays["t"][2:], arrays["external_effort"][2:], rest)
    assert writer.written == 2
    writer.abort()
