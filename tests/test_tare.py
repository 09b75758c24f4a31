"""Tests of nldob.tare: the mean estimate over a still interval, subtracted; what it removes and what it cannot."""

from __future__ import annotations

import functools
import math

import numpy as np
import pinocchio as pin
import pytest

import nldob
from nldob.exceptions import DimensionError, InvalidParameterError, LogFormatError
from nldob.tare import MIN_STILL_SECONDS, parse_interval, still_interval, tare

DT = 1e-3
POSE_A = np.array([0.0, -1.2, 1.5, -1.0, -1.57, 0.0])
POSE_B = np.array([0.6, -0.7, 0.9, -1.6, -1.2, 0.4])
STILL_A, MOVE, STILL_B = 1.0, 0.6, 1.0  # seconds of each phase


def _with_mass_at_flange(robot: nldob.RobotModel, mass: float) -> nldob.RobotModel:
    """A copy with ``mass`` kg added 8 cm along the last joint's axis (built with Pinocchio directly)."""
    model = robot.model.copy()
    model.inertias[6] = model.inertias[6] + pin.Inertia(mass, np.array([0.0, 0.0, 0.08]), 1e-3 * np.eye(3))
    return nldob.RobotModel(model, robot.source, name=f"{robot.name}+{mass:g}kg")


@functools.cache
def _two_poses() -> tuple[nldob.RobotModel, nldob.Trajectory]:
    """A UR5 carrying 2 kg: still in pose A, a smooth move, still in pose B; PD + its own gravity, no contact."""
    plant = _with_mass_at_flange(nldob.load_robot("ur5"), 2.0)
    stiffness = np.diag(plant.inertia(POSE_A)) * (2 * math.pi * 5.0) ** 2
    damping = 2.0 * np.sqrt(stiffness * np.diag(plant.inertia(POSE_A)))

    def reference(t: float) -> np.ndarray:
        s = min(max((t - STILL_A) / MOVE, 0.0), 1.0)
        return np.asarray(POSE_A + (POSE_B - POSE_A) * (10 * s**3 - 15 * s**4 + 6 * s**5))

    def torque(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.asarray(plant.gravity(q) + stiffness * (reference(t) - q) - damping * v)

    zero = np.zeros(6)
    return plant, nldob.simulate(plant, torque, lambda t: zero, POSE_A, zero, STILL_A + MOVE + STILL_B, substeps=4)


@pytest.mark.slow
def test_tare_removes_a_constant_bias_not_a_pose_dependent_one():
    """A model without the 2 kg payload: the tare zeroes pose A; in pose B the gravity error's change remains.

    At rest the momentum observer converges to G_model(q) - G(q) (nothing else is left once v = 0), so
    after the tare at A the estimate in B is [G_model - G](B) - [G_model - G](A), computed here by
    Pinocchio's gravity directly. In B, tolerance 1e-4 N m: at the end of each still phase the PD's
    settling (5 Hz, about critically damped, > 0.5 s) and the observer's (10 Hz) are below e^-15 of the errors
    of ~10 N m. The tare skips 10 observer time constants (residue e^-10); its interval ends once the
    move has begun (averaged speed 0.01 rad/s, ~0.1 s in), when the pose has changed by ~1e-3 rad and
    the gravity error by ~1e-2 N m over a tenth of the interval: 3e-3 N m on the offset.
    """
    plant, run = _two_poses()
    nominal = nldob.load_robot("ur5")
    observer = nldob.MomentumObserver(nominal, gain=2 * math.pi * 10.0, dt=DT)
    estimate = observer.estimate(run.q, run.v, run.tau)
    settle = 10.0 / (2 * math.pi * 10.0)
    result = tare(run.t, estimate, run.v, "auto", settle=settle)
    assert result.automatic and result.start == pytest.approx(settle, abs=2 * DT)
    assert result.stop == pytest.approx(STILL_A, abs=0.05)  # the move starts: the joints speed up
    bias_a = nominal.gravity(POSE_A) - plant.gravity(POSE_A)
    np.testing.assert_allclose(result.offset, bias_a, atol=3e-3)
    tared = estimate - bias_a  # what an exact tare at A leaves
    np.testing.assert_allclose(result.apply(estimate), tared + (bias_a - result.offset), atol=1e-12)
    end_b = run.t > run.t[-1] - 0.1
    expected_b = (nominal.gravity(POSE_B) - plant.gravity(POSE_B)) - bias_a
    np.testing.assert_allclose(tared[end_b].mean(axis=0), expected_b, atol=1e-4)
    assert np.abs(expected_b).max() > 1.0  # the pose-dependent part a tare cannot remove
    assert "subtracted shoulder_pan_joint" in result.describe(nominal.dof_names)


@pytest.mark.slow
def test_tare_removes_a_torque_sensor_offset_everywhere():
    """An offset added to the logged effort (a sensor bias): tared over pose A, the estimate is right in B too.

    The model is exact (the plant itself), so without the offset the estimate is the observer's
    discretization floor; the bound 1e-3 N m is far below the 0.2-1.5 N m offsets and above that floor
    (~1e-5 N m at the end of a still phase).
    """
    plant, run = _two_poses()
    offset = np.array([0.5, -1.5, 0.8, 0.2, -0.3, 0.1])
    observer = nldob.MomentumObserver(plant, gain=2 * math.pi * 10.0, dt=DT)
    estimate = observer.estimate(run.q, run.v, run.tau + offset)  # d_hat converges to -offset
    tared = tare(run.t, estimate, run.v, (0.2, 0.9)).apply(estimate)
    end_b = run.t > run.t[-1] - 0.1
    np.testing.assert_allclose(tared[end_b], 0.0, atol=1e-3)
    assert np.abs(estimate[end_b]).max() > 0.1


def test_auto_finds_the_first_long_still_run_despite_encoder_flicker(rng):
    """Stillness is decided on the averaged speed: one-count flicker of a differenced encoder passes.

    Moving 0.3 s, still 0.2 s (too short), moving 0.3 s, still 0.8 s: the interval is the 0.8 s one.
    The flicker is +-1 count of a 2^19 counts/rev encoder differenced at 1 kHz (+-0.012 rad/s per
    sample), above the 0.01 rad/s threshold sample by sample but zero on average.
    """
    t = DT * np.arange(1600)
    v = np.zeros((1600, 2))
    v[:300] = v[500:800] = 0.3
    count = 2 * math.pi / 2**19
    flicker = np.diff(rng.integers(0, 2, 1601) * count) / DT
    v[:, 1] += flicker
    first, last = still_interval(t, v)
    assert t[first] == pytest.approx(0.8, abs=0.03) and t[last] == pytest.approx(t[-1])
    with pytest.raises(LogFormatError, match=r"the longest lasts 0\.7"):
        still_interval(t, v, min_duration=1.0)
    with pytest.raises(LogFormatError, match="there is none"):
        still_interval(t, np.full((1600, 1), 1.0))
    assert MIN_STILL_SECONDS == 0.5


def test_parse_and_bad_inputs():
    """Command-line intervals parse; empty intervals, reversed ones and wrong shapes raise clear errors."""
    assert parse_interval("auto") == "auto"
    assert parse_interval("0.2:0.7") == (0.2, 0.7)
    for text in ("0.7:0.2", "a:b", "1", "nan:1"):
        with pytest.raises(InvalidParameterError, match="T0:T1"):
            parse_interval(text)
    t = DT * np.arange(100)
    values, v = np.zeros((100, 2)), np.zeros((100, 2))
    with pytest.raises(LogFormatError, match="holds no sample"):
        tare(t, values, v, (5.0, 6.0))
    with pytest.raises(InvalidParameterError, match="t0 < t1"):
        tare(t, values, v, (0.5, 0.1))
    with pytest.raises(InvalidParameterError, match="'auto' or"):
        tare(t, values, v, "first")
    with pytest.raises(DimensionError, match="one row per sample"):
        tare(t, values[:50], v, "auto")
    with pytest.raises(InvalidParameterError, match="increase strictly"):
        tare(t[::-1], values, v, (0.0, 0.05))
    with pytest.raises(InvalidParameterError, match="settle"):
        tare(t, values, v, "auto", settle=-1.0)


def test_messages_carry_units():
    """The tare's line gives the offsets in their units and the peak speed in rad/s; the refusal its speed limit."""
    t = np.arange(2000) * DT
    result = tare(t, np.ones((2000, 2)), np.zeros((2000, 2)), (0.1, 0.9))
    line = result.describe(["shoulder", "slide"], ["N m", "N"])
    assert "subtracted shoulder 1 N m, slide 1 N" in line and "rad/s (m/s on linear joints)" in line
    moving = np.column_stack([np.ones(2000), np.ones(2000)])
    with pytest.raises(LogFormatError, match=r"slower than 0\.01 rad/s \(m/s on linear joints\)"):
        tare(t, np.ones((2000, 2)), moving, "auto")
