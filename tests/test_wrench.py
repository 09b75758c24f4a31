"""Tests of nldob.wrench: the wrench that explains a joint estimate."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest
from _logs import robot

from nldob.exceptions import InvalidParameterError, NonFiniteError, SingularityWarning
from nldob.wrench import MAX_DAMPING, SINGULAR_THRESHOLD, contact_wrench, contact_wrench_result, frame_jacobian


def _jacobian_by_finite_differences(r, q, frame, h=1e-6):
    """J (6 x nv, world-aligned) from the frame's placement at q +- h e_j: an independent reference."""
    model, data = r.model, r.model.createData()
    fid = model.getFrameId(frame)

    def placement(config):
        pin.framesForwardKinematics(model, data, config)
        return data.oMf[fid].copy()

    J = np.empty((6, r.nv))
    for j in range(r.nv):
        step = np.zeros(r.nv)
        step[j] = h
        plus, minus = placement(pin.integrate(model, q, step)), placement(pin.integrate(model, q, -step))
        J[:3, j] = (plus.translation - minus.translation) / (2 * h)
        J[3:, j] = pin.log3(plus.rotation @ minus.rotation.T) / (2 * h)
    return J


def _nonsingular(r, frame, rng):
    while True:
        q = r.random_configuration(rng)
        if np.linalg.svd(frame_jacobian(r, q, frame), compute_uv=False)[-1] > 5 * SINGULAR_THRESHOLD:
            return q


@pytest.mark.parametrize(("name", "frame"), [("ur5", "tool0"), ("panda", "panda_hand_tcp")])
def test_recovers_a_known_wrench(name, frame):
    """A wrench w at the frame, turned into d = J^T w by virtual work, is recovered away from singularities."""
    r = robot(name)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = _nonsingular(r, frame, rng)
        w = rng.normal(size=6) * [20, 20, 20, 2, 2, 2]
        d = _jacobian_by_finite_differences(r, q, frame).T @ w
        with warnings.catch_warnings():
            warnings.simplefilter("error", SingularityWarning)  # no warning away from singularities
            estimate = contact_wrench(r, q, d, frame)
        # central differences with h = 1e-6 have error ~1e-9 relative, amplified by 1/sigma_min < 20: 1e-6 of |w|
        np.testing.assert_allclose(estimate, w, atol=1e-5 * np.abs(w).max())


def test_batch_equals_rows():
    """(N, nv) estimates give the same wrenches as one call per sample."""
    r = robot("ur5")
    rng = np.random.default_rng(2)
    Q = np.array([_nonsingular(r, "tool0", rng) for _ in range(4)])
    D = rng.normal(size=(4, 6))
    batch = contact_wrench(r, Q, D, "tool0")
    np.testing.assert_allclose(batch, [contact_wrench(r, q, d, "tool0") for q, d in zip(Q, D, strict=True)], rtol=1e-12)


def test_singularity_warns_and_stays_bounded():
    """At the neutral UR5 (wrist singular) a warning is issued and the damped wrench stays bounded."""
    r = robot("ur5")
    q = r.neutral()
    sigma = np.linalg.svd(frame_jacobian(r, q, "tool0"), compute_uv=False)
    assert sigma[-1] < 1e-12  # exactly singular
    d = np.ones(6)
    with pytest.warns(SingularityWarning, match="near a singularity"):
        w = contact_wrench(r, q, d, "tool0")
    # at sigma_min = 0 the damping is MAX_DAMPING on every direction, so each gain sigma / (sigma^2 + lambda^2)
    # is at most 1 / (2 lambda) = 50 and |w| <= 50 |d| (orthonormal U, V)
    assert np.all(np.isfinite(w)) and np.linalg.norm(w) <= 1 / (2 * MAX_DAMPING) * np.linalg.norm(d)


def test_fewer_joints_than_six_gives_the_minimum_norm_wrench():
    """With 2 joints, J^T w_hat reproduces d, and w_hat has no component that no joint feels."""
    r = robot("double_pendulum_continuous")
    q = np.array([0.4, 0.7])  # joint angles of the continuous joints
    d = np.array([1.5, -0.5])
    w = contact_wrench(r, q, d, "link2")
    J = frame_jacobian(r, q, "link2")
    np.testing.assert_allclose(J.T @ w, d, atol=1e-12)
    np.testing.assert_allclose(w, np.linalg.pinv(J.T) @ d, atol=1e-12)  # minimum norm, by another algorithm


def test_bad_arguments():
    """Unknown frames and mismatched shapes are named."""
    r = robot("ur5")
    with pytest.raises(InvalidParameterError, match="ur5 has no frame 'tool'"):
        contact_wrench(r, r.neutral(), np.zeros(6), "tool")
    with pytest.raises(ValueError, match="one row per row of d_hat"):
        contact_wrench(r, np.zeros((3, 6)), np.zeros((4, 6)), "tool0")


def test_result_flags_the_damped_samples():
    """contact_wrench_result gives contact_wrench's wrench, flagged where the damping is active.

    The flags are where sigma_min of the Jacobian, taken by finite differences of the frame placement, is below
    the threshold (samples within 1e-6 of it left out: the central differences are accurate to ~1e-9).
    """
    r = robot("ur5")
    rng = np.random.default_rng(5)
    Q = np.tile([0.0, -1.2, 1.4, -1.8, 0.0, 0.0], (21, 1))
    Q[:, 4] = np.linspace(-0.2, 0.2, 21)  # wrist_2 through its singularity at 0
    D = rng.normal(size=(21, 6))
    with pytest.warns(SingularityWarning):
        result = contact_wrench_result(r, Q, D, "tool0")
        plain = contact_wrench(r, Q, D, "tool0")
    np.testing.assert_array_equal(result.wrench, plain)
    sigma = np.array([np.linalg.svd(_jacobian_by_finite_differences(r, q, "tool0"), compute_uv=False)[-1] for q in Q])
    np.testing.assert_allclose(result.sigma_min, sigma, atol=1e-6)
    clear = np.abs(sigma - SINGULAR_THRESHOLD) > 1e-6
    assert result.singular.dtype == bool and result.singular.shape == (21,)
    np.testing.assert_array_equal(result.singular[clear], (sigma < SINGULAR_THRESHOLD)[clear])
    assert 0 < result.singular.sum() < 21  # the sweep crosses the threshold both ways
    single = contact_wrench_result(r, Q[0], D[0], "tool0")
    assert single.wrench.shape == (6,) and single.singular.shape == () and not bool(single.singular)


@pytest.mark.parametrize("frame", ["handle", "slider", "base"])
def test_one_dof_robot_has_a_wrench_at_its_frames(frame):
    """On the 1-DOF slider (Pinocchio gives its 6 x 1 Jacobian as a vector) J^T w = d per sample, no LinAlgError.

    The slider's handle moves along one axis, so the minimum-norm wrench is the force d along it (J's column is a
    unit axis for 'handle'); the base does not move (J = 0), so its wrench is zero.
    """
    slider = robot("slider")
    q, d = np.array([[0.01], [-0.02]]), np.array([[0.5], [-1.5]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SingularityWarning)  # the base's J = 0: singular, as it should say
        wrench = contact_wrench(slider, q, d, frame)
    J = frame_jacobian(slider, q[0], frame)
    assert J.shape == (6, 1) and wrench.shape == (2, 6)
    if np.abs(J).max() == 0.0:
        np.testing.assert_array_equal(wrench, 0.0)
    else:
        np.testing.assert_allclose(wrench @ J, d, atol=1e-12)  # J^T w = d row by row
        np.testing.assert_allclose(contact_wrench(slider, q[0], d[0], frame), wrench[0], atol=1e-15)


def test_an_overflowing_wrench_is_an_error_not_inf():
    """A finite d_hat of 1e308 whose wrench overflows raises NonFiniteError naming the sample, never inf or NaN.

    The error is the one line: numpy's overflow RuntimeWarning does not leak before it.
    """
    import warnings

    ur5 = robot("ur5")
    q = np.repeat(ur5.random_configuration(np.random.default_rng(0))[None], 3, axis=0)  # away from singularities
    d = np.ones((3, 6))
    d[2] = 1e308
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(NonFiniteError, match="wrench of sample 2 is not finite"):
            contact_wrench(ur5, q, d, "tool0")
        with pytest.raises(NonFiniteError, match="wrench of sample 0 is not finite"):
            contact_wrench(ur5, q[0], d[2], "tool0")
    assert np.isfinite(contact_wrench(ur5, q[:2], d[:2], "tool0")).all()
