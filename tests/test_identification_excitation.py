"""Tests of nldob.identification.excitation: Fourier-series trajectories within the limits, well conditioned."""

from __future__ import annotations

import numpy as np
import pytest

import nldob
from nldob.exceptions import InvalidParameterError
from nldob.identification import regressor
from nldob.identification.excitation import SAMPLES_PER_PERIOD, optimize_excitation


@pytest.fixture(scope="module")
def ur5_trajectory():
    """A 20 s UR5 excitation from the best random draw (no local optimization: fast)."""
    return optimize_excitation(nldob.load_robot("ur5"), 20.0, iterations=0)


@pytest.mark.slow
def test_limits_rest_and_periodicity(ur5_trajectory):
    """Within the limits on a grid 10x finer than the one they were checked on; at rest at 0, T, 2T; periodic.

    Positions within the default 1 rad excursion (inside the UR5's limits), speeds within half the URDF
    limits, and the amplitudes actually used (above half the excursion).
    """
    ur5, trajectory = nldob.load_robot("ur5"), ur5_trajectory
    assert trajectory.period == pytest.approx(10.0) and trajectory.duration == pytest.approx(20.0)
    t = np.linspace(0.0, trajectory.duration, 40001)
    q, v, _ = trajectory.evaluate(t)
    middle = 0.5 * (np.array(ur5.model.lowerPositionLimit) + np.array(ur5.model.upperPositionLimit))
    assert (np.abs(q - middle) <= 1.0).all()  # the default excursion, inside the UR5's limits
    assert (np.abs(v) <= 0.5 * np.array(ur5.model.velocityLimit)).all()
    assert (np.abs(q - middle).max(axis=0) > 0.5).all()  # the amplitude is used, not shrunk to nothing
    start, one, end = trajectory.evaluate([0.0, trajectory.period, trajectory.duration])
    np.testing.assert_allclose(start[[0, 1, 2]], start[[1, 2, 0]], atol=1e-12)  # q(0) = q(T) = q(2T)
    np.testing.assert_allclose(one, 0.0, atol=1e-12)  # v = 0 at 0, T and 2T
    np.testing.assert_allclose(end, 0.0, atol=1e-9)  # a = 0 likewise


def test_derivatives_are_consistent(ur5_trajectory):
    """Velocity and acceleration are the derivatives of position and velocity (central differences, h = 1e-5 s)."""
    t, h = np.linspace(0.1, 9.9, 50), 1e-5
    _, v, a = ur5_trajectory.evaluate(t)
    qp, vp, _ = ur5_trajectory.evaluate(t + h)
    qm, vm, _ = ur5_trajectory.evaluate(t - h)
    np.testing.assert_allclose((qp - qm) / (2 * h), v, atol=1e-8)
    np.testing.assert_allclose((vp - vm) / (2 * h), a, atol=1e-7)


@pytest.mark.slow
def test_optimization_lowers_the_condition_number():
    """Local optimization improves the best random draw; the reported number is numpy's cond of the regressor.

    The reference recomputes the base regressor with friction columns at the same instants and takes
    numpy.linalg.cond of its column-scaled version (the library uses the Gram matrix's eigenvalues).
    """
    robot = nldob.load_robot("asr_twodof")  # two joints with position and velocity limits: fast
    drawn = optimize_excitation(robot, 10.0, harmonics=3, iterations=0)
    tuned = optimize_excitation(robot, 10.0, harmonics=3, iterations=20)
    assert tuned.condition_number < drawn.condition_number
    t = np.linspace(0.0, tuned.period, SAMPLES_PER_PERIOD, endpoint=False)
    q, v, a = tuned.evaluate(t)
    configurations = np.array([robot.from_joint_angles(row) for row in q])
    columns = 10 * (robot.model.njoints - 1)
    names = regressor.body_parameter_names(regressor.body_names(robot.model))
    stack = regressor.torque_regressor(robot.model, *regressor.random_states(robot, np.random.default_rng(0), columns))
    base = regressor.base_parameters(stack, names)
    rigid = regressor.torque_regressor(robot.model, configurations, v, a)[:, list(base.independent)]
    full = np.hstack([rigid, regressor.friction_regressor(v, np.sign(v))])
    assert tuned.condition_number == pytest.approx(np.linalg.cond(full / np.linalg.norm(full, axis=0)), rel=1e-6)


def test_csv(tmp_path, ur5_trajectory):
    """write_csv: t and position/velocity/acceleration per joint at the rate asked, over the whole duration."""
    path = ur5_trajectory.write_csv(tmp_path / "traj.csv", rate=100.0)
    header = path.read_text().splitlines()[0].split(",")
    assert header[:2] == ["t", "position.shoulder_pan_joint"] and header[-1] == "acceleration.wrist_3_joint"
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    assert table.shape == (2001, 19) and table[-1, 0] == pytest.approx(20.0)
    np.testing.assert_allclose(table[:, 1:7], ur5_trajectory.evaluate(table[:, 0])[0], atol=1e-12)


def test_bad_inputs():
    """Floating bases, a centre outside the limits, speeds above the limit and too few harmonics are refused."""
    ur5 = nldob.load_robot("ur5")
    with pytest.raises(InvalidParameterError, match="fixed-base"):
        optimize_excitation(nldob.load_robot("ur5", floating_base=True), 10.0)
    with pytest.raises(InvalidParameterError, match="center of elbow_joint is 4"):
        optimize_excitation(ur5, 10.0, center=[0, 0, 4.0, 0, 0, 0])
    with pytest.raises(InvalidParameterError, match="at most 1"):
        optimize_excitation(ur5, 10.0, speed=1.5)
    with pytest.raises(InvalidParameterError, match="harmonics"):
        optimize_excitation(ur5, 10.0, harmonics=1)
    with pytest.raises(InvalidParameterError, match="duration"):
        optimize_excitation(ur5, -1.0)


def test_sizes_are_bounded_in_one_line(tmp_path, ur5_trajectory):
    """A duration over a day, harmonics over 50, or a CSV over 50 million rows are refused stating the bound.

    ``--duration 1e12`` used to end in a MemoryError (10^12 s at 500 Hz); each refusal comes before any work.
    """
    ur5 = nldob.load_robot("ur5")
    with pytest.raises(InvalidParameterError, match=r"duration must be at most 86400 s \(a day\), got 1e\+12"):
        optimize_excitation(ur5, 1e12)
    with pytest.raises(InvalidParameterError, match="harmonics must be an integer from 2 to 50, got 1000"):
        optimize_excitation(ur5, 10.0, harmonics=1000)
    with pytest.raises(InvalidParameterError, match=r"is 2e\+10 rows, more than the 50000000 written at most"):
        ur5_trajectory.write_csv(tmp_path / "t.csv", rate=1e9)
    assert list(tmp_path.iterdir()) == []


def test_csv_written_in_blocks_equals_one_block(tmp_path, ur5_trajectory, monkeypatch):
    """The CSV written CSV_BLOCK rows at a time is byte for byte the CSV written in one block."""
    from nldob.identification import excitation

    one = ur5_trajectory.write_csv(tmp_path / "one.csv", rate=100.0).read_bytes()
    monkeypatch.setattr(excitation, "CSV_BLOCK", 7)  # 2001 rows: 286 blocks, the last one of 6
    blocks = ur5_trajectory.write_csv(tmp_path / "blocks.csv", rate=100.0).read_bytes()
    assert blocks == one and one.count(b"\n") == 2002
