"""The sample bag of examples/make_sample_bag.py reads back with nldob.read_log as the simulated samples."""

from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np
import pytest

import nldob

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.slow
def test_sample_bag_reads_back(tmp_path, monkeypatch):
    """read_log gives the simulated q, v, tau bit for bit, in the UR5's joint order, the gripper joint ignored."""
    monkeypatch.syspath_prepend(str(EXAMPLES))
    sample = importlib.import_module("make_sample_bag")
    pushed = importlib.import_module("ur5_pushed_at_tool")
    path = sample.make(tmp_path / "ur5_pushed.mcap", duration=0.3)
    ur5 = nldob.load_robot("ur5")
    log = nldob.read_log(path, ur5)
    trajectory, forces = pushed.simulate(ur5, 0.3)  # the same deterministic simulation, run again
    assert log.joint_names == tuple(ur5.dof_names) and len(log) == len(trajectory.t) == 301
    np.testing.assert_allclose(log.t, trajectory.t, rtol=0, atol=0.5e-9)  # stamps are whole nanoseconds
    for read, simulated in ((log.position, trajectory.q), (log.velocity, trajectory.v), (log.effort, trajectory.tau)):
        np.testing.assert_array_equal(read, simulated)
    assert any("robotiq_finger_joint" in note for note in log.notes)
    assert any(f"0 at {sample.START_NS * 1e-9:.9f} s" in note for note in log.notes)
    truth = np.load(tmp_path / "ur5_pushed_truth.npz")
    np.testing.assert_array_equal(truth["external_effort"], trajectory.d)
    np.testing.assert_array_equal(truth["force"], forces)
