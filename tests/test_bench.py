"""The benchmark code runs (tiny sizes) and the memory properties it reports hold; no wall-clock assertion."""

from __future__ import annotations

import numpy as np
import pytest

import nldob
from nldob.apps import bench, cli


def test_straightforward_baseline_computes_the_same_estimates():
    """The baseline being timed is the same observer: its estimates equal the library's (dense vs ABA, 1e-9)."""
    robot = nldob.load_robot("ur5")
    Q, V, TAU = bench.sample_log(robot, 30)
    robot.set_friction(viscous=0.1, coulomb=0.05)
    got = nldob.NonlinearDisturbanceObserver(robot, gain=bench.NDOB_GAIN).estimate(Q, V, TAU)
    for lean in (False, True):
        naive = bench.Straightforward(robot, bench.NDOB_GAIN, 1e-3, lean=lean)
        expected = np.array([naive.update(q, v, tau) for q, v, tau in zip(Q, V, TAU, strict=True)])
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def test_bench_robot_reports_every_operation():
    """One robot at tiny sizes: a positive time for the floor, the baseline and each update, estimate and block."""
    result = bench.bench_robot("slider", nldob.load_robot("slider"), samples=5, repeat=1)
    names = {timing.name for timing in result.timings}
    assert len(names) == 24 and "ndob backward_euler update" in names and "momentum euler estimate" in names
    assert {"ndob backward_euler update_block, jittered", "momentum exact update_block, dt per sample"} <= names
    assert result.floor.median > 0 and result.straightforward.median > 0 and result.lean.median > 0
    assert all(timing.median >= timing.minimum > 0 for timing in result.timings)
    assert "x floor" in bench.format_robot_table([result])
    assert "slider" in bench.format_dof_table([result])


@pytest.mark.slow
def test_updates_do_not_grow_memory():
    """Traced memory after 3000 more updates differs by less than a few arrays (no per-sample growth)."""
    robot = nldob.load_robot("panda")
    Q, V, TAU = bench.sample_log(robot, 50)
    rows = list(zip(Q, V, TAU, strict=True))
    for obs in (nldob.NonlinearDisturbanceObserver(robot, gain=5.0), nldob.MomentumObserver(robot, gain=50.0)):
        assert abs(bench.update_growth(obs, rows, 3000)) < 4096  # a handful of state arrays, not 3000 samples


@pytest.mark.slow
def test_estimate_memory_is_linear_in_the_log_length():
    """The traced peak of estimate grows per sample by about the output row: nothing larger is kept per sample.

    Between 3000 and 6000 samples (beyond a 1024-sample block) the traced peak grows by 0.9 to 1.25 output
    rows per sample (measured: 1.00 to 1.02; the margin absorbs allocator bookkeeping), so nothing larger
    than the output is kept per sample.
    """
    for name in ("slider", "panda"):
        robot = nldob.load_robot(name)
        Q, V, TAU = bench.sample_log(robot, 6000)
        row = 8 * robot.nv
        for obs in (nldob.NonlinearDisturbanceObserver(robot, gain=5.0), nldob.MomentumObserver(robot, gain=50.0)):
            small, large = (bench.estimate_peak(obs, Q[:n], V[:n], TAU[:n]) for n in (3000, 6000))
            assert 0.9 * 3000 * row <= large - small <= 1.25 * 3000 * row


@pytest.mark.slow
def test_cli_bench_quick(capsys):
    """`nldob bench --quick --robots slider --no-dof-table` prints the table and the memory lines."""
    assert cli.main(["bench", "--quick", "--robots", "slider", "--no-dof-table"]) == 0
    out = capsys.readouterr().out
    assert "pinocchio.aba" in out and "ndob backward_euler update" in out and "memory (tracemalloc)" in out


def test_cli_bench_unknown_robot(capsys):
    """An unknown benchmark robot is a library error: one line, exit code 2."""
    assert cli.main(["bench", "--quick", "--robots", "nosuchrobot"]) == 2
    assert "nosuchrobot" in capsys.readouterr().err
