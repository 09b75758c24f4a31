"""Tests of ``nldob estimate``'s bounded-memory path: the same file and summary as the whole-log path."""

from __future__ import annotations

import importlib.util
import sys

import numpy as np
import pytest
from _logs import joint_state_csv, pushed_ur5
from _robots import robot

from nldob.apps import cli
from nldob.apps.cli import main


def _log(tmp_path, velocity=True):
    """The pushed UR5 on jittered times, bent to its elbow singularity (q3 = 0) for a third of the run."""
    trajectory = pushed_ur5()
    n = 300
    q = trajectory.q[:n].copy()
    q[100:200, 2] = 0.0
    t = np.cumsum(np.random.default_rng(3).uniform(0.8e-3, 1.2e-3, n))
    v = trajectory.v[:n] if velocity else None
    return joint_state_csv(tmp_path / "log.csv", t, robot("ur5").dof_names, q, v, trajectory.tau[:n])


def _run(log, out, *options):
    """``nldob estimate LOG --robot ur5 --gain 300 --frame tool0 [options] -o OUT``; the exit code."""
    argv = ["estimate", str(log), "--robot", "ur5", "--gain", "300", "--frame", "tool0", *options, "-o", str(out)]
    return main(argv)


def _no_whole_estimate(*args, **kwargs):
    raise AssertionError("the bounded-memory path must not build the whole estimate")


@pytest.mark.slow
@pytest.mark.parametrize("velocity", [None, "backward-difference"])
def test_streamed_output_and_summary_equal_the_whole_logs(tmp_path, capsys, monkeypatch, velocity):
    """Without --plot, the CSV is byte for byte, the NPZ array for array, the one --plot's in-memory path writes.

    The summary lines (peak effort per joint, peak force with its sigma_min and
    the damped count) are the same text; --velocity reaches the streamed path
    (a log without velocities: backward-difference gives other numbers than the
    default central difference, and the same on both paths). The unplotted run
    is checked not to call estimate_log.
    """
    log = _log(tmp_path, velocity=False)
    options = [] if velocity is None else ["--velocity", velocity]
    lines = {}
    for suffix in (".csv", ".npz"):
        with monkeypatch.context() as patch:
            patch.setattr(cli, "estimate_log", _no_whole_estimate)
            assert _run(log, tmp_path / f"streamed{suffix}", *options) == 0
        lines["streamed"] = capsys.readouterr().out.splitlines()
        assert _run(log, tmp_path / f"whole{suffix}", *options, "--plot", str(tmp_path / "plot.png")) == 0
        lines["whole"] = capsys.readouterr().out.splitlines()
        assert lines["streamed"][:-1] == lines["whole"][:-1]
        assert any("damped near a singularity" in line for line in lines["whole"])
    assert (tmp_path / "streamed.csv").read_bytes() == (tmp_path / "whole.csv").read_bytes()
    with np.load(tmp_path / "streamed.npz") as streamed, np.load(tmp_path / "whole.npz") as whole:
        assert streamed.files == whole.files
        for name in whole.files:
            assert streamed[name].dtype == whole[name].dtype
            np.testing.assert_array_equal(streamed[name], whole[name], err_msg=name)
    if velocity is not None:
        assert _run(log, tmp_path / "default.csv") == 0
        assert (tmp_path / "default.csv").read_bytes() != (tmp_path / "streamed.csv").read_bytes()


def test_parquet_output_and_what_needs_the_whole_estimate(tmp_path, capsys):
    """A .parquet output holds the NPZ's numbers; with --plot or --tare it is refused before any work."""
    log = _log(tmp_path)
    for option in (["--plot", str(tmp_path / "p.png")], ["--tare", "auto"]):
        assert _run(log, tmp_path / "refused.parquet", *option) == 2
        assert "need the whole estimate" in capsys.readouterr().err
    assert not (tmp_path / "refused.parquet").exists()
    if importlib.util.find_spec("pyarrow") is None:
        pytest.skip("Parquet output needs the batch extra (pyarrow)")
    import pyarrow.parquet as pq

    assert _run(log, tmp_path / "est.parquet") == 0
    assert _run(log, tmp_path / "est.npz") == 0
    table = pq.read_table(tmp_path / "est.parquet")
    with np.load(tmp_path / "est.npz") as npz:
        np.testing.assert_array_equal(table.column("t").to_numpy(), npz["t"])
        np.testing.assert_array_equal(table.column("force.z").to_numpy(), npz["force"][:, 2])
        np.testing.assert_array_equal(table.column("singular").to_numpy(), npz["singular"])
        np.testing.assert_array_equal(table.column("sigma_min").to_numpy(), npz["sigma_min"])


def test_parquet_without_pyarrow_names_the_extra(tmp_path, capsys, monkeypatch):
    """``-o X.parquet`` where pyarrow cannot be imported: exit 2, one line naming ``pip install "nldob[batch]"``.

    Refused before the log is estimated (no output, no temporary file); .csv still works without pyarrow.
    """
    log = _log(tmp_path)
    for name in [name for name in sys.modules if name == "pyarrow" or name.startswith("pyarrow.")]:
        monkeypatch.delitem(sys.modules, name)
    for name in ("pyarrow", "pyarrow.parquet"):
        monkeypatch.setitem(sys.modules, name, None)  # import pyarrow raises ModuleNotFoundError
    monkeypatch.delitem(sys.modules, "nldob.streaming.parquet", raising=False)
    monkeypatch.setattr(cli, "estimate_log", _no_whole_estimate)
    out = tmp_path / "out"
    out.mkdir()
    assert _run(log, out / "e.parquet") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert 'needs pyarrow, not installed here: pip install "nldob[batch]"' in err
    assert list(out.iterdir()) == []
    assert _run(log, out / "e.csv") == 0
