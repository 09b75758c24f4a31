"""The momentum observer's kernel (nldob.observers.momentum_steps): its terms, residual and filter gains.

The terms are checked against computations that do not use the identities the
kernel relies on: D v from CRBA, and C^T v from D-dot v - C v (Christoffel form,
D-dot = C + C^T) with D-dot by central differences of CRBA along v.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from _backends import BACKENDS

import nldob
from nldob.observers import backends
from nldob.observers.momentum_steps import DISCRETIZATIONS, MomentumTerms, filter_gain, filtered, residual


def _batched_rnea(model, Q, V, A):
    """pinocchio.rneaInParallel over the rows, as the observer calls it."""
    return pin.rneaInParallel(1, pin.ModelPool(model, 1), Q.T, V.T, A.T).T.reshape(V.shape)


@pytest.mark.parametrize("backend", BACKENDS)
def test_terms_are_the_momentum_and_the_balance(robot, rng, backend):
    """at(q, v) is (D v, C^T v - G - F): D v from CRBA to 1e-12, C^T v = D-dot v - C v to finite-difference error.

    h = 1e-6 central differences of D have error ~1e-10 relative, so 1e-6 of the
    scale of D-dot v leaves a wide margin while a wrong term would be O(1) off.
    Either backend (the compiled kernel's one-pass terms, ``kernels/src/momentum.cpp``).
    """
    robot = nldob.RobotModel(robot.model, robot.source, floating_base=robot.floating_base)  # friction of its own
    robot.set_friction(viscous=0.1, coulomb=0.05)
    terms = MomentumTerms(robot, backends.resolve(backend))
    for _ in range(3):
        q, v = robot.random_configuration(rng), rng.normal(size=robot.nv)
        D = robot.inertia(q)
        p, beta = terms.at(q, v)
        np.testing.assert_allclose(p, D @ v, rtol=0, atol=1e-12 * max(1.0, np.abs(D @ v).max()))
        h = 1e-6
        D_dot = (
            robot.inertia(pin.integrate(robot.model, q, h * v)) - robot.inertia(pin.integrate(robot.model, q, -h * v))
        ) / (2 * h)
        expected = D_dot @ v - robot.coriolis(q, v) - robot.gravity(q) - robot.friction(v)
        np.testing.assert_allclose(beta, expected, rtol=0, atol=1e-6 * (np.abs(D_dot @ v).max() + 1.0))


def test_rows_are_the_terms_of_each_sample(robots):
    """rows(Q, V) (batched RNEA, per-row Coriolis and gravity) equals at(q, v) row by row, bit for bit."""
    robot = robots["solo12_floating"]
    rng = np.random.default_rng(4)
    Q = np.array([robot.random_configuration(rng) for _ in range(7)])
    V = rng.normal(size=(7, robot.nv))
    terms = MomentumTerms(robot)
    momentum, balance = terms.rows(Q, V, _batched_rnea)
    for q, v, p, beta in zip(Q, V, momentum, balance, strict=True):
        p1, beta1 = terms.at(q, v)
        np.testing.assert_array_equal(p, p1)
        np.testing.assert_array_equal(beta, beta1)


def test_residual_and_filter_step():
    """The residual is (p_k - p_{k-1})/dt - tau_{k-1} - (beta_{k-1} + beta_k)/2, for rows as for one step."""
    rng = np.random.default_rng(5)
    P, B, TAU = rng.normal(size=(3, 6, 4))
    dt, half = np.full(4, 1e-3), np.full(4, 0.5)
    rows = residual(P[:-1], P[1:], B[:-1], B[1:], TAU[:-1], dt, half)
    for k in range(1, 6):
        one = residual(P[k - 1], P[k], B[k - 1], B[k], TAU[k - 1], dt, half)
        np.testing.assert_array_equal(rows[k - 1], one)
        np.testing.assert_allclose(one, (P[k] - P[k - 1]) / 1e-3 - TAU[k - 1] - 0.5 * (B[k - 1] + B[k]), rtol=1e-15)
    r, gain, target = rng.normal(size=(3, 4))
    expected = (1 - gain) * r + gain * target
    np.testing.assert_allclose(filtered(r, ((gain * target, 1 - gain, None),)), expected, rtol=1e-13)


@pytest.mark.parametrize("discretization", DISCRETIZATIONS)
def test_filter_gains(discretization):
    """The gain is 1 - exp(-K dt) (exact), K dt / (1 + K dt) (backward Euler), K dt (forward Euler, refused from 2)."""
    K = np.array([1.0, 50.0, 1900.0])
    g = filter_gain(discretization, K, 1e-3, "raise")
    kdt = K * 1e-3
    expected = {"exact": np.array([1 - math.exp(-x) for x in kdt]), "backward_euler": kdt / (1 + kdt), "euler": kdt}
    np.testing.assert_allclose(g, expected[discretization], rtol=1e-12)  # 1 - exp(-x) loses eps / x
    assert ((0 < g) & (g < 2)).all()
    if discretization == "euler":
        with pytest.raises(nldob.StabilityError, match=r"gain \* dt = 2.1 >= 2"):
            filter_gain(discretization, np.array([2100.0]), 1e-3, "raise")
        with pytest.warns(nldob.StabilityWarning):
            filter_gain(discretization, np.array([2100.0]), 1e-3, "warn")
    else:  # stable and consistent for any K dt
        big = filter_gain(discretization, np.array([1e9]), 1e-3, "raise")
        assert 0.999 < big[0] <= 1.0
