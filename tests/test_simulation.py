"""The reference simulator against analytic solutions and conservation laws."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _strategies import FAST, any_robot, bad_positive, non_finite, not_numbers, robot_of, seeds, state
from hypothesis import given
from hypothesis import strategies as st

import nldob
from nldob.exceptions import DimensionError, InvalidParameterError, NldobError


@pytest.mark.slow
def test_slider_matches_the_analytic_first_order_response():
    """M v' + b v = F from rest: v(t) = F/b (1 − exp(−b t/m)), x = ∫ v; RK4 at 0.1 ms is exact to ~1e-12."""
    slider = nldob.load_robot("slider")
    slider.set_friction(coulomb=0.0)
    m, b, force = 0.416, 1.272, 2.0
    log = nldob.simulate(slider, lambda t, q, v: np.array([force]), lambda t: np.zeros(1), [0.0], [0.0], 1.0)
    tau = m / b
    v = force / b * (1 - np.exp(-log.t / tau))
    x = force / b * (log.t - tau * (1 - np.exp(-log.t / tau)))
    np.testing.assert_allclose(log.v[:, 0], v, atol=1e-11)
    np.testing.assert_allclose(log.q[:, 0], x, atol=1e-11)
    np.testing.assert_array_equal(log.tau[:, 0], force)


@pytest.mark.parametrize(
    ("source", "floating"), [("ur5", False), ("double_pendulum_continuous", False), ("solo12", True)]
)
def test_energy_is_conserved_without_torque_or_friction(source, floating):
    """With τ = 0, d = 0 and no friction, kinetic + potential energy stays constant (RK4 error ≪ 1e-6 relative)."""
    import pinocchio as pin

    robot = nldob.load_robot(source, floating_base=floating)
    robot.set_friction(viscous=0.0, coulomb=0.0)
    rng = np.random.default_rng(2)
    q0, v0 = robot.random_configuration(rng), rng.normal(size=robot.nv)
    zero = np.zeros(robot.nv)
    log = nldob.simulate(robot, lambda t, q, v: zero, lambda t: zero, q0, v0, 0.3)
    data = robot.model.createData()
    energy = [
        pin.computeKineticEnergy(robot.model, data, q, v) + pin.computePotentialEnergy(robot.model, data, q)
        for q, v in zip(log.q, log.v)
    ]
    scale = max(abs(energy[0]), pin.computeKineticEnergy(robot.model, data, q0, v0))
    assert np.ptp(energy) < 1e-6 * scale
    if floating:
        np.testing.assert_allclose(np.linalg.norm(log.q[:, 3:7], axis=1), 1.0, atol=1e-12)


def test_external_torque_is_recorded_and_held_torque_is_sampled():
    """The log records d(t_k) and τ_k = torque(t_k, q_k, v_k), one row per sample, round(T/dt) + 1 rows."""
    slider = nldob.load_robot("slider")
    log = nldob.simulate(slider, lambda t, q, v: np.array([t]), lambda t: np.array([math.cos(t)]), [0.0], [0.0], 0.05)
    assert log.q.shape == (51, 1)
    np.testing.assert_allclose(log.tau[:, 0], log.t)
    np.testing.assert_allclose(log.d[:, 0], np.cos(log.t))


def test_bad_callbacks_and_arguments():
    """Callbacks returning the wrong shape or NaN, and bad steps, raise the library's errors."""
    slider = nldob.load_robot("slider")
    zero = lambda t: np.zeros(1)  # noqa: E731
    with pytest.raises(DimensionError, match="torque"):
        nldob.simulate(slider, lambda t, q, v: np.zeros(2), zero, [0.0], [0.0], 0.01)
    with pytest.raises(ValueError, match="external"):
        nldob.simulate(slider, lambda t, q, v: np.zeros(1), lambda t: np.array([np.nan]), [0.0], [0.0], 0.01)
    with pytest.raises(InvalidParameterError, match="substeps"):
        nldob.simulate(slider, lambda t, q, v: np.zeros(1), zero, [0.0], [0.0], 0.01, substeps=0)
    with pytest.raises(InvalidParameterError, match="duration"):
        nldob.simulate(slider, lambda t, q, v: np.zeros(1), zero, [0.0], [0.0], -1.0)


def test_to_log_writes_a_log_that_reads_back(tmp_path):
    """Trajectory.to_log gives joint angles (atan2 of each continuous joint's (cos, sin)), v and tau.

    write_log and read_log give them back exactly (NPZ), and the estimate from the log is the run's.
    """
    pendulum = nldob.load_robot("double_pendulum_continuous")
    run = nldob.simulate(
        pendulum, lambda t, q, v: np.zeros(2), lambda t: np.array([0.3, -0.1]), [3.0, -2.5], [2.0, -1.0], 0.5
    )
    log = run.to_log(pendulum)
    assert log.joint_names == pendulum.dof_names
    angles = np.column_stack([np.arctan2(run.q[:, 1], run.q[:, 0]), np.arctan2(run.q[:, 3], run.q[:, 2])])
    np.testing.assert_allclose(log.position, angles, rtol=0, atol=4 * np.finfo(float).eps)  # (cos, sin) renormalized
    np.testing.assert_array_equal(log.effort, run.tau)
    back = nldob.read_log(nldob.write_log(tmp_path / "run.npz", log), pendulum)
    for key in ("t", "position", "velocity", "effort"):
        np.testing.assert_array_equal(getattr(back, key), getattr(log, key))
    from_run = nldob.NonlinearDisturbanceObserver(pendulum, gain=5.0, dt=1e-3).estimate(run.q, run.v, run.tau)
    from_log = nldob.estimate_log(back, pendulum, 5.0).external_effort
    np.testing.assert_allclose(from_log, from_run, rtol=0, atol=1e-12)


def test_to_log_refuses_floating_bases_and_other_robots():
    """A free-flyer run has no joint log; a run of another robot is named as such."""
    solo = nldob.load_robot("solo12", floating_base=True)
    zero = np.zeros(solo.nv)
    run = nldob.simulate(solo, lambda t, q, v: zero, lambda t: zero, solo.neutral(), zero, 0.002)
    with pytest.raises(DimensionError, match="multi-DoF joints"):
        run.to_log(solo)
    slider = nldob.load_robot("slider")
    with pytest.raises(DimensionError, match="not the robot simulated"):
        nldob.simulate(slider, lambda t, q, v: [0.0], lambda t: [0.0], [0.0], [0.0], 0.01).to_log(
            nldob.load_robot("ur5")
        )


def _hold(robot):
    return lambda t, q, v: np.zeros(robot.nv)


@FAST
@given(any_robot, st.sampled_from(("duration", "dt", "substeps")), st.one_of(bad_positive, st.just(1.5)))
def test_simulate_bad_parameters(robot, which, value):
    """Non-positive or non-finite duration/dt, non-integer substeps raise InvalidParameterError."""
    kwargs = {"duration": 0.003, "dt": 1e-3, "substeps": 2, which: value}
    if which != "substeps" and value == 1.5:
        return
    zero = lambda t: np.zeros(robot.nv)  # noqa: E731
    with pytest.raises(NldobError):
        nldob.simulate(robot, _hold(robot), zero, robot.neutral(), np.zeros(robot.nv), **kwargs)


@FAST
@given(any_robot, st.sampled_from(("torque", "external")), st.one_of(not_numbers, non_finite, st.just(np.zeros(31))))
def test_simulate_bad_law_output(robot, which, value):
    """A controller or external law returning a wrong shape, NaN or text raises the library's error."""
    laws = {"torque": _hold(robot), "external": lambda t: np.zeros(robot.nv)}
    laws[which] = (lambda t, q, v: value) if which == "torque" else (lambda t: value)
    if isinstance(value, float):
        laws[which] = (
            (lambda t, q, v: np.full(robot.nv, value)) if which == "torque" else (lambda t: np.full(robot.nv, value))
        )
    with pytest.raises(NldobError):
        nldob.simulate(robot, laws["torque"], laws["external"], robot.neutral(), np.zeros(robot.nv), 0.003)


@FAST
@given(any_robot, seeds)
def test_simulate_good_input(robot, seed):
    """``simulate`` returns round(duration/dt)+1 finite rows of the right widths."""
    q0, v0, _ = state(robot, seed)
    traj = nldob.simulate(robot, _hold(robot), lambda t: np.ones(robot.nv), q0, v0, 0.004, substeps=2)
    assert traj.q.shape == (5, robot.nq) and traj.v.shape == traj.tau.shape == traj.d.shape == (5, robot.nv)
    assert all(np.isfinite(x).all() for x in (traj.t, traj.q, traj.v, traj.tau, traj.d))


def test_simulate_objects_must_be_callable():
    """A controller that is not a function raises TypeError (object argument) before anything runs."""
    robot = robot_of(0)
    with pytest.raises(TypeError):
        nldob.simulate(robot, 3.0, lambda t: [0.0], [0.0], [0.0], 0.01)  # type: ignore[arg-type]


def test_simulate_absurd_duration():
    """A duration/dt asking for more samples than memory holds raises InvalidParameterError."""
    robot = robot_of(0)
    with pytest.raises(InvalidParameterError):
        nldob.simulate(robot, _hold(robot), lambda t: [0.0], [0.0], [0.0], 1e30)
