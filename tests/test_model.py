"""Robot loading and the dynamics terms, checked against independent computations.

Finite differences are central with step 1e-6: truncation ~1e-12 times the
third derivative, round-off ~1e-16 / 1e-6 = 1e-10 times the magnitude, so a
relative tolerance of 1e-6 leaves a wide margin while still catching any
wrong term (which would be off by O(1)).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import nldob
from nldob.exceptions import (
    DimensionError,
    InvalidParameterError,
    NonFiniteError,
    RobotFileError,
    RobotFileNotFoundError,
    UnknownRobotError,
)

EPS = 1e-6


def random_state(robot: nldob.RobotModel, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    return robot.random_configuration(rng), rng.normal(size=robot.nv)


def scale(x: np.ndarray) -> float:
    return max(1.0, float(np.abs(x).max()))


# ------------------------------------------------------------------ loading
def test_slider_is_the_papers_device(robots):
    """The built-in slider has the identified parameters of Sec. 3.2 and the 4 N, ±0.075 m limits."""
    slider = robots["slider"]
    assert (slider.nq, slider.nv, slider.joint_names) == (1, 1, ("slider",))
    assert slider.inertia([0.0])[0, 0] == pytest.approx(0.416)
    assert slider.viscous[0] == pytest.approx(1.272)
    assert slider.coulomb[0] == pytest.approx(0.24)
    assert slider.model.effortLimit[0] == pytest.approx(4.0)
    assert slider.model.lowerPositionLimit[0] == pytest.approx(-0.075)
    assert slider.gravity([0.03])[0] == 0.0


def test_slider_file_is_the_top_level_robots_file():
    """The packaged slider URDF is byte-identical to robots/slider_1dof.urdf when run from a checkout."""
    checkout = Path(__file__).resolve().parents[1] / "robots" / "slider_1dof.urdf"
    loaded = nldob.load_robot("slider").source
    assert loaded.read_bytes() == checkout.read_bytes()


def test_load_from_path_and_floating_base(tmp_path):
    """A URDF path loads; floating_base adds a free flyer (nq = nv + 1, 6 more dofs)."""
    source = nldob.load_robot("ur5").source
    copy = tmp_path / "my_ur5.urdf"
    copy.write_bytes(source.read_bytes())
    fixed = nldob.load_robot(copy)
    floating = nldob.load_robot(str(copy), floating_base=True)
    assert (fixed.nq, fixed.nv) == (6, 6)
    assert (floating.nq, floating.nv) == (13, 12)
    assert floating.joint_names[0] == "root_joint"
    assert floating.dof_names[:2] == ("root_joint.0", "root_joint.1")
    assert "floating_base=True" in repr(floating)


def test_floating_slider_is_rejected_as_degenerate():
    """The slider's base link is massless, so a free flyer under it duplicates the slide: D is singular."""
    with pytest.raises(RobotFileError, match="not positive definite"):
        nldob.load_robot("slider", floating_base=True)


def test_unknown_name_lists_where_names_come_from():
    """An unknown robot name raises UnknownRobotError listing the built-in and example-robot-data names."""
    with pytest.raises(UnknownRobotError, match=r"'ur55'.*slider.*example-robot-data.*ur5"):
        nldob.load_robot("ur55")


def test_missing_and_malformed_urdf(tmp_path):
    """A missing file raises RobotFileNotFoundError; a malformed or massless one RobotFileError."""
    with pytest.raises(RobotFileNotFoundError, match="not found"):
        nldob.load_robot(tmp_path / "absent.urdf")
    with pytest.raises(FileNotFoundError):
        nldob.load_robot(str(tmp_path / "absent.urdf"))
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'></robot")
    with pytest.raises(RobotFileError, match="cannot read URDF"):
        nldob.load_robot(broken)
    fixed_only = tmp_path / "fixed.urdf"
    fixed_only.write_text("<robot name='x'><link name='a'/></robot>")
    with pytest.raises(RobotFileError, match="no movable joint"):
        nldob.load_robot(fixed_only)
    massless = tmp_path / "massless.urdf"
    massless.write_text(
        "<robot name='m'><link name='a'/><link name='b'/>"
        "<joint name='j' type='revolute'><parent link='a'/><child link='b'/><axis xyz='0 0 1'/>"
        "<limit lower='-1' upper='1' effort='1' velocity='1'/></joint></robot>"
    )
    with pytest.raises(RobotFileError, match="not positive definite"):
        nldob.load_robot(massless)


def test_unknown_keyword_is_a_type_error():
    """A misspelt keyword is a TypeError, not silently ignored."""
    with pytest.raises(TypeError):
        nldob.load_robot("slider", floatingbase=True)  # type: ignore[call-arg]


# ------------------------------------------------------------ configuration
def test_joint_angles_round_trip(robots, rng):
    """Continuous joints accept nv angles; from_joint_angles and joint_angles are inverse."""
    robot = robots["double_pendulum_continuous"]
    assert (robot.nq, robot.nv, robot.accepts_joint_angles) == (4, 2, True)
    angles = rng.uniform(-np.pi, np.pi, size=2)
    q = robot.from_joint_angles(angles)
    np.testing.assert_allclose(q, [np.cos(angles[0]), np.sin(angles[0]), np.cos(angles[1]), np.sin(angles[1])])
    np.testing.assert_allclose(robot.joint_angles(q), angles, atol=1e-15)
    np.testing.assert_allclose(robot.inertia(angles), robot.inertia(q), atol=0)


def test_configuration_errors(robots):
    """Wrong lengths, NaN and non-unit quaternions raise the library's errors with the offending values."""
    ur5 = robots["ur5"]
    with pytest.raises(DimensionError, match=r"q has shape \(5,\), expected \(6,\)"):
        ur5.inertia(np.zeros(5))
    with pytest.raises(NonFiniteError, match=r"q\[2\] is nan"):
        ur5.gravity([0, 0, np.nan, 0, 0, 0])
    with pytest.raises(DimensionError, match="numeric"):
        ur5.gravity(["a"] * 6)
    solo = robots["solo12_floating"]
    with pytest.raises(DimensionError, match=r"expected \(19,\)$"):
        solo.inertia(np.zeros(18))
    q = solo.neutral()
    q[6] = 2.0  # quaternion (0, 0, 0, 2)
    with pytest.raises(DimensionError, match="norm 2"):
        solo.inertia(q)
    with pytest.raises(DimensionError, match=r"v has shape \(5,\)"):
        ur5.coriolis(np.zeros(6), np.zeros(5))


def test_nearly_unit_quaternion_is_normalized(robots, rng):
    """A quaternion logged in float32 (norm off by ~1e-7) is accepted and normalized."""
    solo = robots["solo12_floating"]
    q = solo.random_configuration(rng)
    noisy = q.astype(np.float32).astype(np.float64)
    np.testing.assert_allclose(solo.inertia(noisy), solo.inertia(q), atol=1e-5)


# --------------------------------------------------------------- dynamics
def test_inertia_symmetric_positive_definite(robot, rng):
    """D(q) is symmetric and positive definite at random configurations."""
    for _ in range(5):
        D = robot.inertia(robot.random_configuration(rng))
        np.testing.assert_array_equal(D, D.T)
        assert np.linalg.eigvalsh(D)[0] > 0


def test_inertia_matches_rnea_with_unit_accelerations(robot, rng):
    """Column i of D(q) is RNEA(q, 0, e_i) - G(q): RNEA, an algorithm independent of CRBA."""
    model, data = robot.model, robot.model.createData()
    for _ in range(3):
        q = robot.random_configuration(rng)
        g = pin.rnea(model, data, q, np.zeros(robot.nv), np.zeros(robot.nv))
        columns = [pin.rnea(model, data, q, np.zeros(robot.nv), e) - g for e in np.eye(robot.nv)]
        D = np.array(columns).T + np.diag(model.armature)
        np.testing.assert_allclose(robot.inertia(q), D, rtol=1e-10, atol=1e-12 * scale(D))


def test_kinetic_energy_is_half_vt_d_v(robot, rng):
    """½ vᵀ D(q) v equals Pinocchio's kinetic energy, computed from body velocities (no CRBA)."""
    for _ in range(3):
        q, v = random_state(robot, rng)
        energy = pin.computeKineticEnergy(robot.model, robot.model.createData(), q, v)
        assert 0.5 * v @ robot.inertia(q) @ v == pytest.approx(energy, rel=1e-10)


def test_gravity_is_gradient_of_potential_energy(robot, rng):
    """G(q) is the finite-difference gradient of the potential energy along each tangent direction."""
    data = robot.model.createData()
    for _ in range(3):
        q = robot.random_configuration(rng)
        gradient = np.empty(robot.nv)
        for i, e in enumerate(np.eye(robot.nv)):
            plus = pin.computePotentialEnergy(robot.model, data, pin.integrate(robot.model, q, EPS * e))
            minus = pin.computePotentialEnergy(robot.model, data, pin.integrate(robot.model, q, -EPS * e))
            gradient[i] = (plus - minus) / (2 * EPS)
        G = robot.gravity(q)
        np.testing.assert_allclose(G, gradient, rtol=1e-6, atol=1e-6 * scale(G))


def test_d_dot_minus_2c_is_skew_symmetric(robot, rng):
    """Ḋ − 2C is skew-symmetric, with Ḋ by central differences of D along q(t) = q ⊕ t v."""
    for _ in range(3):
        q, v = random_state(robot, rng)
        D_dot = (
            robot.inertia(pin.integrate(robot.model, q, EPS * v))
            - robot.inertia(pin.integrate(robot.model, q, -EPS * v))
        ) / (2 * EPS)
        N = D_dot - 2.0 * robot.coriolis_matrix(q, v)
        np.testing.assert_allclose(N, -N.T, atol=1e-6 * scale(D_dot))
        np.testing.assert_allclose(
            D_dot, robot.coriolis_matrix(q, v) + robot.coriolis_matrix(q, v).T, atol=1e-6 * scale(D_dot)
        )


def test_coriolis_matches_lagrangian_finite_differences(fixed_robot, rng):
    """C(q, v) v = Ḋ v − ∂(½ vᵀ D v)/∂q (Lagrange's equations), all by finite differences of D."""
    robot = fixed_robot
    for _ in range(3):
        q, v = random_state(robot, rng)
        D_dot_v = (
            (
                robot.inertia(pin.integrate(robot.model, q, EPS * v))
                - robot.inertia(pin.integrate(robot.model, q, -EPS * v))
            )
            @ v
            / (2 * EPS)
        )
        grad = np.empty(robot.nv)
        for i, e in enumerate(np.eye(robot.nv)):
            plus = v @ robot.inertia(pin.integrate(robot.model, q, EPS * e)) @ v
            minus = v @ robot.inertia(pin.integrate(robot.model, q, -EPS * e)) @ v
            grad[i] = 0.5 * (plus - minus) / (2 * EPS)
        expected = D_dot_v - grad
        np.testing.assert_allclose(robot.coriolis(q, v), expected, atol=1e-6 * scale(expected))
        np.testing.assert_allclose(robot.coriolis_matrix(q, v) @ v, expected, atol=1e-6 * scale(expected))


def test_nonlinear_effects_is_coriolis_plus_gravity(robot, rng):
    """nonlinear_effects(q, v) = C(q, v) v + G(q), with C v from the Coriolis matrix (a different algorithm)."""
    q, v = random_state(robot, rng)
    expected = robot.coriolis_matrix(q, v) @ v + robot.gravity(q)
    np.testing.assert_allclose(robot.nonlinear_effects(q, v), expected, atol=1e-10 * scale(expected))


def test_forward_and_inverse_dynamics_are_inverse(robot, rng):
    """inverse_dynamics(q, v, forward_dynamics(q, v, tau, d)) = tau + d, friction included."""
    q, v = random_state(robot, rng)
    tau, d = rng.normal(size=robot.nv), rng.normal(size=robot.nv)
    a = robot.forward_dynamics(q, v, tau, d)
    np.testing.assert_allclose(robot.inverse_dynamics(q, v, a), tau + d, atol=1e-9 * scale(tau + d))
    expected = np.linalg.solve(robot.inertia(q), tau + d - robot.nonlinear_effects(q, v) - robot.friction(v))
    np.testing.assert_allclose(a, expected, rtol=1e-8, atol=1e-8 * scale(expected))


# ---------------------------------------------------------------- friction
def test_friction_from_urdf_and_override(robots):
    """F(v) = b v + f_c sgn(v) from the URDF tags; set_friction overrides by scalar, array or joint name."""
    slider = nldob.load_robot("slider")
    assert slider.friction([0.5])[0] == pytest.approx(1.272 * 0.5 + 0.24)
    assert slider.friction([-0.5])[0] == pytest.approx(-1.272 * 0.5 - 0.24)
    assert slider.friction([0.0])[0] == 0.0
    slider.set_friction(viscous=2.0, coulomb={"slider": 0.1})
    assert slider.friction([1.0])[0] == pytest.approx(2.1)
    panda = robots["panda"]
    np.testing.assert_allclose(panda.viscous, panda.model.damping)
    with pytest.raises(UnknownRobotError, match="'elbow'"):
        slider.set_friction(coulomb={"elbow": 1.0})
    with pytest.raises(InvalidParameterError, match=">= 0"):
        slider.set_friction(viscous=-1.0)
    with pytest.raises(DimensionError):
        slider.set_friction(viscous=[1.0, 2.0])


def test_robot_names_list_is_not_empty():
    """example-robot-data is a dependency, so its URDF robots are listed."""
    names = nldob.example_robot_names()
    assert {"ur5", "panda", "solo12", "talos"} <= set(names)
    assert os.fspath(nldob.load_robot("ur5").source).endswith(".urdf")
