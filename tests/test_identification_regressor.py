"""Tests of nldob.identification.regressor: the joint-torque regressor, base parameters, condition number."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import nldob
from nldob import inertial
from nldob.identification import regressor


@pytest.mark.parametrize("name", ["ur5", "panda", "double_pendulum_continuous"])
def test_regressor_times_parameters_is_rnea(name, rng):
    """Y(q, v, a) pi equals pinocchio.rnea at random states (the regressor is linear in the URDF's parameters)."""
    robot = nldob.load_robot(name)
    Q, V, A = regressor.random_states(robot, rng, 10)
    pi = np.concatenate([inertial.parameters(robot.model.inertias[j]) for j in range(1, robot.model.njoints)])
    Y = regressor.torque_regressor(robot.model, Q, V, A)
    data = robot.model.createData()
    expected = np.concatenate([pin.rnea(robot.model, data, Q[k], V[k], A[k]) for k in range(len(Q))])
    np.testing.assert_allclose(Y @ pi, expected, atol=1e-10 * max(1.0, np.abs(expected).max()))


@pytest.mark.parametrize("name", ["ur5", "panda", "double_pendulum"])
def test_base_parameters_explain_every_state(name, rng):
    """Y pi = Y_I (T pi) at states not in the stack, for random parameters; the rank is the stack's SVD rank."""
    robot = nldob.load_robot(name)
    columns = 10 * (robot.model.njoints - 1)
    names = regressor.body_parameter_names(regressor.body_names(robot.model))
    stack = regressor.torque_regressor(robot.model, *regressor.random_states(robot, np.random.default_rng(0), columns))
    base = regressor.base_parameters(stack, names)
    singular = np.linalg.svd(stack / np.linalg.norm(stack, axis=0).clip(1e-300), compute_uv=False)
    assert base.rank == int(np.sum(singular > 1e-8 * singular[0]))
    Y = regressor.torque_regressor(robot.model, *regressor.random_states(robot, rng, 5))
    pi = rng.normal(size=columns)  # any parameters, physical or not: the identity is linear algebra
    np.testing.assert_allclose(
        Y[:, list(base.independent)] @ (base.matrix @ pi), Y @ pi, atol=1e-9 * np.abs(Y @ pi).max()
    )
    assert base.describe(0).startswith(names[base.independent[0]])


def test_condition_number_and_friction_columns(rng):
    """condition_number is numpy's cond of the column-scaled matrix; friction rows touch their own joint."""
    A = rng.normal(size=(40, 6)) * np.array([1e-3, 1, 10, 1e3, 1, 1])
    scaled = A / np.linalg.norm(A, axis=0)
    assert regressor.condition_number(A) == pytest.approx(np.linalg.cond(scaled), rel=1e-8)
    assert regressor.condition_number(np.column_stack([A, A[:, 0]])) > 1e7  # dependent columns
    v, s = rng.normal(size=(3, 2)), rng.normal(size=(3, 2))
    F = regressor.friction_regressor(v, s)
    assert F.shape == (6, 6)
    np.testing.assert_array_equal(F[3], [0.0, v[1, 1], 0.0, s[1, 1], 0.0, 1.0])  # sample 1, joint 1
