"""RobotModel: the dynamics terms against independent computations, its input checks, and the observers' interface.

Finite differences are central with step 1e-6: truncation ~1e-12 times the
third derivative, round-off ~1e-16 / 1e-6 = 1e-10 times the magnitude, so a
relative tolerance of 1e-6 leaves a wide margin while still catching any
wrong term (which would be off by O(1)).
"""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np
import pinocchio as pin
import pytest
from _strategies import FAST, any_robot, non_finite, not_numbers, robot_of, seeds, state
from hypothesis import given
from hypothesis import strategies as st

import nldob
from nldob.exceptions import DimensionError, InvalidParameterError, NldobError, NonFiniteError, UnknownRobotError

EPS = 1e-6


def random_state(robot: nldob.RobotModel, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    return robot.random_configuration(rng), rng.normal(size=robot.nv)


def scale(x: np.ndarray) -> float:
    return max(1.0, float(np.abs(x).max()))


# ------------------------------------------------------------ configuration
@FAST
@given(any_robot, seeds)
def test_joint_angles_round_trip(robot, seed):
    """Joint angles and configurations convert both ways for one-DoF robots; multi-DoF robots refuse both.

    A continuous joint's angle a is stored as (cos a, sin a) (checked against the
    joint's indices in the Pinocchio model), every dynamics term accepts the angles
    for the configuration they stand for, and bad angles raise the library's error.
    """
    q = robot.random_configuration(np.random.default_rng(seed))
    if not robot.accepts_joint_angles:
        with pytest.raises(DimensionError):
            robot.joint_angles(q)
        with pytest.raises(DimensionError):
            robot.from_joint_angles(np.zeros(robot.nv))
        return
    angles = robot.joint_angles(q)
    assert angles.shape == (robot.nv,)
    config = robot.from_joint_angles(angles)
    np.testing.assert_allclose(config, q, atol=1e-12)
    np.testing.assert_allclose(robot.joint_angles(config), angles, atol=1e-15)
    for joint in list(robot.model.joints)[1:]:
        if joint.nq == 2:  # continuous: an angle in (-pi, pi], stored as (cos, sin)
            angle = angles[joint.idx_v]
            assert -math.pi < angle <= math.pi
            pair = config[joint.idx_q : joint.idx_q + 2]
            np.testing.assert_allclose(pair, [math.cos(angle), math.sin(angle)], atol=1e-15)
    D = robot.inertia(config)
    np.testing.assert_allclose(robot.inertia(angles), D, rtol=0, atol=1e-12 * scale(D))
    for bad in (np.zeros(robot.nv + 1), [math.nan] * robot.nv, "angles"):
        with pytest.raises(NldobError):
            robot.from_joint_angles(bad)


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


METHODS_Q = ("inertia", "gravity", "joint_angles")
METHODS_QV = ("nonlinear_effects", "coriolis", "coriolis_matrix")
METHODS_V = ("friction", "velocity")
ALL_METHODS = (*METHODS_Q, *METHODS_QV, *METHODS_V, "forward_dynamics", "inverse_dynamics", "configuration")
#: The arguments each method reads.
USES = {
    **dict.fromkeys((*METHODS_Q, "configuration"), ("q",)),
    **dict.fromkeys(METHODS_QV, ("q", "v")),
    **dict.fromkeys(METHODS_V, ("v",)),
    "forward_dynamics": ("q", "v", "tau"),
    "inverse_dynamics": ("q", "v", "tau"),
}


def call(robot: nldob.RobotModel, method: str, q, v, tau):
    if method in METHODS_Q:
        return getattr(robot, method)(q)
    if method in METHODS_QV:
        return getattr(robot, method)(q, v)
    if method in METHODS_V:
        return getattr(robot, method)(v)
    if method == "forward_dynamics":
        return robot.forward_dynamics(q, v, tau, d=tau)
    if method == "inverse_dynamics":
        return robot.inverse_dynamics(q, v, tau)
    if method == "configuration":
        return robot.configuration(q)
    raise AssertionError(method)


@FAST
@given(any_robot, seeds)
def test_model_methods_good_input(robot, seed):
    """Every method returns finite values of the documented shape; D is symmetric positive definite."""
    q, v, tau = state(robot, seed)
    for method in ALL_METHODS:
        if method == "joint_angles" and not robot.accepts_joint_angles:
            continue
        out = call(robot, method, q, v, tau)
        expected = {
            "inertia": (robot.nv, robot.nv),
            "coriolis_matrix": (robot.nv, robot.nv),
            "configuration": (robot.nq,),
        }
        assert out.shape == expected.get(method, (robot.nv,)), method
        assert np.isfinite(out).all(), method
    D = robot.inertia(q)
    np.testing.assert_array_equal(D, D.T)
    assert np.linalg.eigvalsh(D)[0] > 0


@FAST
@given(st.data(), any_robot, st.sampled_from(ALL_METHODS), st.sampled_from(("q", "v", "tau")))
def test_model_methods_wrong_shapes(data, robot, method, argument):
    """A q, v or tau of the wrong shape raises DimensionError."""
    q, v, tau = state(robot, 0)
    good = {"q": q, "v": v, "tau": tau}
    if argument not in USES[method]:
        return
    accepted = {(robot.nq,)} | ({(robot.nv,)} if argument == "q" and robot.accepts_joint_angles else set())
    shape = data.draw(st.lists(st.integers(0, 8), max_size=3).map(tuple).filter(lambda s: s not in accepted))
    good[argument] = np.zeros(shape) if argument == "q" else np.ones(shape)
    if argument != "q" and shape == (robot.nv,):
        return
    with pytest.raises(DimensionError):
        call(robot, method, good["q"], good["v"], good["tau"])


@FAST
@given(any_robot, st.sampled_from(ALL_METHODS), st.sampled_from(("q", "v", "tau")), non_finite, st.integers(0, 100))
def test_model_methods_non_finite(robot, method, argument, bad, position):
    """NaN or infinity anywhere in q, v or tau raises NonFiniteError."""
    q, v, tau = state(robot, 1)
    good = {"q": q.copy(), "v": v.copy(), "tau": tau.copy()}
    if argument not in USES[method]:
        return
    good[argument][position % good[argument].size] = bad
    with pytest.raises(NonFiniteError):
        call(robot, method, good["q"], good["v"], good["tau"])


@FAST
@given(any_robot, st.sampled_from(ALL_METHODS), st.sampled_from(("q", "v", "tau")), not_numbers)
def test_model_methods_wrong_types(robot, method, argument, value):
    """Text, None, mappings, objects, ragged or complex arrays in q, v or tau raise DimensionError."""
    if argument not in USES[method]:
        return
    q, v, tau = state(robot, 2)
    arguments = {"q": q, "v": v, "tau": tau, argument: value}
    with pytest.raises(DimensionError):
        call(robot, method, arguments["q"], arguments["v"], arguments["tau"])


@FAST
@given(
    any_robot, st.one_of(st.floats(max_value=-1e-9), non_finite, st.text(min_size=1, max_size=3), st.just([1.0] * 7))
)
def test_set_friction_bad_values(robot, value):
    """Negative, non-finite, non-numeric or wrongly sized friction raises the library's error; old values kept."""
    before = robot.viscous
    with pytest.raises(NldobError):
        robot.set_friction(viscous=value)
    np.testing.assert_array_equal(robot.viscous, before)


def test_set_friction_bad_joint_and_value():
    """A joint the robot does not have raises UnknownRobotError; a non-numeric mapped value DimensionError."""
    robot = nldob.load_robot("ur5")
    with pytest.raises(UnknownRobotError):
        robot.set_friction(coulomb={"no_such_joint": 1.0})
    with pytest.raises(DimensionError):
        robot.set_friction(coulomb={"elbow_joint": "high"})  # type: ignore[dict-item]


@pytest.mark.parametrize("rng", [0, None, "seed", np.random.RandomState(0)])
def test_random_configuration_needs_a_generator(rng):
    """random_configuration refuses anything but a numpy Generator."""
    with pytest.raises(InvalidParameterError):
        robot_of(1).random_configuration(rng)


def test_random_configuration_of_a_free_flyer_warns_nothing():
    """A free flyer's +-float-max position limits give no overflow warning and a finite configuration."""
    robot = nldob.load_robot("solo12", floating_base=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q = robot.random_configuration(np.random.default_rng(0))
    assert np.isfinite(q).all() and abs(np.linalg.norm(q[3:7]) - 1.0) < 1e-12


# ------------------------------------------- the observers' interface
def test_unit_blocks_and_normalization(robots):
    """unit_blocks lists the (cos, sin) pairs and the free flyer's quaternion; normalized divides each by its norm.

    A log normalized at once (normalized_rows) and sample by sample (normalized) agrees
    bit for bit; a block far from norm 1 is refused, naming it (and the row).
    """
    assert robots["ur5"].unit_blocks == () and robots["slider"].unit_blocks == ()
    assert robots["double_pendulum_continuous"].unit_blocks == ((0, 2), (2, 2))
    assert robots["solo12_floating"].unit_blocks == ((3, 4),)
    rng = np.random.default_rng(3)
    for key in ("double_pendulum_continuous", "solo12_floating"):
        robot = robots[key]
        Q = np.array([robot.random_configuration(rng) for _ in range(20)])
        for start, size in robot.unit_blocks:
            Q[:, start : start + size] *= rng.uniform(0.9995, 1.0005, (20, 1))  # float32-like logs
        rows = robot.normalized_rows(Q)
        np.testing.assert_array_equal(rows, [robot.normalized(q) for q in Q])
        for start, size in robot.unit_blocks:
            np.testing.assert_allclose(np.linalg.norm(rows[:, start : start + size], axis=1), 1.0, rtol=1e-15)
            np.testing.assert_allclose(rows[:, start : start + size], Q[:, start : start + size], atol=1e-3)
        bad = Q.copy()
        start, size = robot.unit_blocks[-1]
        bad[7, start : start + size] = 1.1 * robot.normalized(bad[7])[start : start + size]
        with pytest.raises(DimensionError, match=rf"q\[{start}:{start + size}\] has norm 1.1"):
            robot.normalized(bad[7])
        with pytest.raises(DimensionError, match=r"Q\[7\]"):
            robot.normalized_rows(bad)
    ur5_log = np.zeros((3, 6))
    assert robots["ur5"].normalized_rows(ur5_log) is ur5_log  # nothing to normalize: no copy


@pytest.mark.parametrize("key", ["ur5", "double_pendulum_continuous", "solo12_floating"])
def test_midpoint_halves_the_step(robots, key):
    """The midpoint m of q0 and q1 splits the step into equal halves: m ⊖ q0 = q1 ⊖ m = ½ (q1 ⊖ q0).

    pinocchio.difference (the log map, not interpolate) is the reference; for a plain
    vector q the midpoint is exactly the mean. midpoints of consecutive rows equal the
    pairwise midpoints bit for bit.
    """
    robot = robots[key]
    rng = np.random.default_rng(5)
    Q = np.array([robot.random_configuration(rng)])
    for _ in range(9):  # steps of up to 0.3 rad in every direction
        Q = np.vstack([Q, pin.integrate(robot.model, Q[-1], rng.uniform(-0.3, 0.3, robot.nv))])
    for q0, q1 in itertools.pairwise(Q):
        m = robot.midpoint(q0, q1)
        half = 0.5 * pin.difference(robot.model, q0, q1)
        np.testing.assert_allclose(pin.difference(robot.model, q0, m), half, atol=1e-12)
        np.testing.assert_allclose(pin.difference(robot.model, m, q1), half, atol=1e-12)
        if robot.nq == robot.nv:
            np.testing.assert_array_equal(m, 0.5 * (q0 + q1))
    np.testing.assert_array_equal(robot.midpoints(Q), [robot.midpoint(q0, q1) for q0, q1 in itertools.pairwise(Q)])


def test_friction_and_inertia_unchecked(rng):
    """friction_unchecked is friction(v) for rows or one sample (None when there is none); inertia_unchecked is D(q)."""
    robot = nldob.load_robot("panda")  # viscous friction from its URDF
    V = rng.normal(size=(5, robot.nv))
    V[2, 3] = 0.0
    for viscous, coulomb in ((0.0, 0.0), (0.3, 0.0), (0.0, 0.2), (0.3, 0.2)):
        robot.set_friction(viscous=viscous, coulomb=coulomb)
        rows = robot.friction_unchecked(V)
        if viscous == coulomb == 0.0:
            assert rows is None and robot.friction_unchecked(V[0]) is None
            continue
        np.testing.assert_array_equal(rows, [robot.friction(v) for v in V])
        np.testing.assert_array_equal(robot.friction_unchecked(V[2]), robot.friction(V[2]))
    data = robot.model.createData()
    for _ in range(3):
        q = robot.random_configuration(rng)
        D = robot.inertia_unchecked(data, q)
        np.testing.assert_array_equal(D, D.T)
        np.testing.assert_allclose(D, robot.inertia(q), rtol=0, atol=1e-15 * scale(D))
