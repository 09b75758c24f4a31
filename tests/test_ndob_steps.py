"""The NDOB's kernels (nldob.observers.ndob_steps): each step is its formula, and a block run is the step loop.

The references are the formulas of the module's docstrings evaluated densely
(CRBA, nonLinearEffects, numpy solve / eigh), independent of ABA and of the
folded and unfolded models. Tolerance: 1e-9 of the largest entry, as in
test_observer_equivalence.py (cond(D) * eps per solve, with a wide margin).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from _backends import BACKENDS

import nldob
from nldob.exceptions import InvalidParameterError
from nldob.observers import backends
from nldob.observers.ndob_steps import BackwardEuler, Exact, ForwardEuler, fold

DT = 1e-3
STEPS = (DT, DT, 1.7 * DT, DT, 0.6 * DT, DT, DT)  # default steps (folded model) and others (unfolded)


def _robot(robot: nldob.RobotModel) -> nldob.RobotModel:
    """A copy of ``robot`` with armature and every friction term, so that each term of the formulas counts."""
    model = robot.model.copy()
    model.armature = np.linspace(0.01, 0.05, robot.nv)
    copy = nldob.RobotModel(model, robot.source, floating_base=robot.floating_base)
    copy.set_friction(viscous=np.linspace(0.05, 0.2, robot.nv), coulomb=np.linspace(0.0, 0.1, robot.nv))
    return copy


def _samples(robot: nldob.RobotModel, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    Q = [robot.random_configuration(rng)]
    for _ in range(n - 1):
        Q.append(pin.integrate(robot.model, Q[-1], rng.uniform(-0.01, 0.01, robot.nv)))
    return np.array(Q), rng.normal(size=(n, robot.nv)), 3.0 * rng.normal(size=(n, robot.nv))


def _dense_step(robot, discretization, gain, q0, q1, v0, v1, tau0, dt, d0):
    """One step of the filter as nonlinear.py states it, with D, C v + G and F at the evaluation point."""
    model, data = robot.model, robot.model.createData()
    if discretization == "euler":
        q, v = q0, v0
    else:
        q, v = pin.interpolate(model, q0, q1, 0.5), 0.5 * (v0 + v1)
    D = robot.inertia(q)
    residual = D @ (v1 - v0) / dt + np.array(pin.nonLinearEffects(model, data, q, v)) + robot.friction(v) - tau0
    alpha = gain * dt
    if discretization == "backward_euler":
        return d0 + np.linalg.solve(D + alpha * np.eye(robot.nv), alpha * (residual - d0))
    if discretization == "exact":
        lam, U = np.linalg.eigh(D)
        return d0 + U @ ((1.0 - np.exp(-alpha / lam)) * (U.T @ (residual - d0)))
    return d0 + alpha * np.linalg.solve(D, residual - d0)


def _kernel(discretization, robot, gain):
    if discretization == "backward_euler":
        return BackwardEuler(robot, gain, DT)
    if discretization == "exact":
        return Exact(robot, gain, DT)
    return ForwardEuler(robot, gain, DT, "raise")


@pytest.mark.parametrize("discretization", ["backward_euler", "exact", "euler"])
def test_each_step_is_its_formula(robot, discretization):
    """Steps of default and other lengths, from a fresh start and carried, equal the dense one-step formula."""
    robot = _robot(robot)
    Q, V, TAU = _samples(robot, len(STEPS) + 1, seed=1)
    smallest = min(np.linalg.eigvalsh(robot.inertia(q))[0] for q in Q)
    gain = (0.5 if discretization == "euler" else 3.0) * smallest / max(STEPS)  # euler: within its bound
    kernel = _kernel(discretization, robot, gain)
    kernel.start()
    d = np.random.default_rng(2).normal(size=robot.nv)  # an initial estimate d0
    for k, dt in enumerate(STEPS, start=1):
        expected = _dense_step(robot, discretization, gain, Q[k - 1], Q[k], V[k - 1], V[k], TAU[k - 1], dt, d)
        d = kernel.step(Q[k - 1], Q[k], V[k - 1], V[k], TAU[k - 1], dt, d)
        np.testing.assert_allclose(d, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("kernel_class", [BackwardEuler, ForwardEuler])
@pytest.mark.parametrize("jitter", [False, True])
def test_block_run_is_the_step_loop(robot, kernel_class, jitter, backend):
    """run() over blocks of any length is the loop of step() bit for bit, and leaves the same carry.

    Blocks [1, 4), [4, 5), [5, 11), [11, 20): boundaries inside the log, a one-step block, a last block.
    Steps: all the default (folded), or the default mixed with others (stretches of folded and
    unfolded steps, a lone one, steps changing at a block boundary). With either backend.
    """
    compiled = backends.resolve(backend)
    robot = _robot(robot)
    Q, V, TAU = _samples(robot, 20, seed=3)
    smallest = min(np.linalg.eigvalsh(robot.inertia(q))[0] for q in Q)
    steps = np.full(len(Q), DT)
    if jitter:
        steps[[2, 3, 4, 7, 11, 12, 19]] = DT * np.array([1.02, 0.97, 1.5, 0.99, 1.01, 1.3, 0.98])

    def make() -> BackwardEuler | ForwardEuler:
        if kernel_class is BackwardEuler:
            return BackwardEuler(robot, 3.0 * smallest / DT, DT, compiled)
        return ForwardEuler(robot, 0.3 * smallest / DT, DT, "raise", compiled)

    stepped, batched = make(), make()
    stepped.start()
    loop = np.zeros((len(Q), robot.nv))
    for k in range(1, len(Q)):
        loop[k] = stepped.step(Q[k - 1], Q[k], V[k - 1], V[k], TAU[k - 1], float(steps[k]), loop[k - 1])
    batched.start()
    out = np.empty_like(V)
    out[0] = 0.0
    for a, b in ((1, 4), (4, 5), (5, 11), (11, 20)):  # steps into rows a .. b - 1, from rows a - 1 .. b - 2
        batched.run(Q[a - 1 : b], V[a - 1 : b], TAU[a - 1 : b - 1], steps[a:b], out[a - 1], out[a:b])
    np.testing.assert_array_equal(out, loop)
    if isinstance(stepped, BackwardEuler) and isinstance(batched, BackwardEuler):
        np.testing.assert_array_equal(batched.carry, stepped.carry)
        np.testing.assert_array_equal(batched.last_effort, stepped.last_effort)


def test_forward_euler_refuses_past_its_bound(robots):
    """check() raises past alpha / lambda_min = 2 (or warns once); check_rows() finds it among many configurations."""
    robot = robots["panda"]
    rng = np.random.default_rng(19)
    Q = np.array([robot.random_configuration(rng) for _ in range(50)])
    smallest = np.array([np.linalg.eigvalsh(robot.inertia(q))[0] for q in Q])
    worst = int(np.argmin(smallest))
    gain = (smallest[worst] + np.partition(smallest, 1)[1]) / DT  # past the bound at Q[worst] only
    kernel = ForwardEuler(robot, gain, DT, "raise")
    kernel.check(Q[(worst + 1) % len(Q)], DT, where="here")
    with pytest.raises(nldob.StabilityError, match="gain \\* dt / lambda_min"):
        kernel.check(Q[worst], DT, where="here")
    steps = np.full(len(Q), DT)
    with pytest.raises(nldob.StabilityError):
        kernel.check_rows(Q, steps)
    safe, safe_smallest = np.delete(Q, worst, axis=0), np.delete(smallest, worst)
    kernel.check_rows(safe, steps[1:])
    longer = steps[1:].copy()
    longer[5] = 2.5 * DT * safe_smallest[5] / (gain * DT)  # gain * dt / lambda_min = 2.5 at row 5 only
    with pytest.raises(nldob.StabilityError, match=f"{gain:g} \\* {longer[5]:g} /"):
        kernel.check_rows(safe, longer)
    warning = ForwardEuler(robot, gain, DT, "warn")
    with pytest.warns(nldob.StabilityWarning):
        warning.check_rows(Q, steps)
    warning.check(Q[worst], DT, where="here")  # warned once per run: silent now


@pytest.mark.parametrize("shift", [1.0, 0.0, 2.5])
def test_folded_model_solves_with_d_plus_shifted_alpha(robot, rng, shift):
    """ABA of the model folded for alpha, at velocity sqrt(alpha) v, is alpha (D + s alpha I)^-1 (u - C v - G).

    D (CRBA), C v + G (nonLinearEffects) and the solve (numpy) are dense and
    independent of ABA; armature is set so that it must be folded too. The
    tolerance is the solve's cond(D) * eps with a margin (cond < 1e5 here).
    """
    model = robot.model.copy()
    model.armature = np.linspace(0.01, 0.1, robot.nv)
    robot = nldob.RobotModel(model, robot.source, floating_base=robot.floating_base)
    for alpha in (1e-3, 0.37, 40.0):
        folded = fold(robot.model, alpha, shift)
        data = folded.createData()
        q, v, u = robot.random_configuration(rng), rng.normal(size=robot.nv), rng.normal(size=robot.nv)
        D = robot.inertia(q)
        expected = alpha * np.linalg.solve(D + shift * alpha * np.eye(robot.nv), u - robot.nonlinear_effects(q, v))
        got = pin.aba(folded, data, q, math.sqrt(alpha) * v, u)
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
    np.testing.assert_array_equal(robot.model.armature, model.armature)  # the robot's own model is untouched
    for bad in ((0.0, 1.0), (-1.0, 1.0), (math.nan, 1.0), (1.0, -1.0), (1.0, math.inf)):
        with pytest.raises(InvalidParameterError):
            fold(robot.model, *bad)
