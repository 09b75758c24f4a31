"""The observers' outputs pinned against a straightforward, independent reference.

The reference below is what the module docstrings of
:mod:`nldob.observers.nonlinear` and :mod:`nldob.observers.momentum` write
down, evaluated the plain way: per step one ``crba`` (symmetrized),
``nonLinearEffects`` / ``computeCoriolisMatrix`` / ``computeGeneralizedGravity``
and a dense ``numpy.linalg.solve`` or ``eigh``. The library is free to compute
the same numbers any cheaper way (shifted-armature ABA, RNEA identities,
batched Pinocchio calls, vectorised filters); these tests check it still
returns them.

Tolerance: both sides evaluate the same formulas in floating point with a
different order of operations. Each step's solve with ``D + alpha I`` (or
``D`` for forward Euler) loses at most ``cond * eps``; over the random
states used here ``cond(D) < 1e5`` (the Panda's fingers against its base,
Solo's base against its feet), so the per-step discrepancy is below
``1e5 * 2.2e-16 ~ 2e-11`` of the estimate's scale, and the filters contract,
so it does not accumulate. ``1e-9`` relative to the largest entry of the
reference log leaves a margin of 50 while still catching any real change in
the formulas (a dropped term moves results by far more than 1e-9).
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
import pytest
from _backends import BACKENDS
from conftest import ROBOTS  # the suite's robots: slider, ur5, panda, continuous joints, floating base

import nldob
from nldob.apps import bench
from nldob.observers import base, momentum_steps, nonlinear

RELATIVE_TOLERANCE = 1e-9  # see the module docstring
#: Every (observer, discretization) pair the library offers.
EVERY_STEP = [("ndob", d) for d in nonlinear.DISCRETIZATIONS] + [
    ("momentum", d) for d in momentum_steps.DISCRETIZATIONS
]
SAMPLES = 40
DT = 1e-3


@functools.cache
def _robot(key: str) -> nldob.RobotModel:
    """One model per robot, with non-zero viscous and Coulomb friction on every coordinate.

    Friction is set so that every term of the formulas is exercised; loaded
    privately so the friction override does not leak into other tests.
    """
    source, floating = ROBOTS[key]
    robot = nldob.load_robot(source, floating_base=floating)
    rng = np.random.default_rng(7)
    robot.set_friction(viscous=rng.uniform(0.01, 0.2, robot.nv), coulomb=rng.uniform(0.0, 0.1, robot.nv))
    return robot


def _log(robot: nldob.RobotModel, seed: int, samples: int = SAMPLES) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The benchmark's smooth random log (q integrated from a random-walk v), torques x 2, one velocity zero."""
    Q, V, TAU = bench.sample_log(robot, samples, seed=seed, dt=DT)
    V[samples // 2, 0] = 0.0  # sign(0) = 0 in the Coulomb term
    return Q, V, 2.0 * TAU


# --------------------------------------------------------------- reference
def _inertia(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    D = pin.crba(model, data, q)
    symmetric: np.ndarray = np.triu(D) + np.triu(D, 1).T
    return symmetric


def _friction(robot: nldob.RobotModel, v: np.ndarray) -> np.ndarray:
    friction: np.ndarray = robot.viscous * v + robot.coulomb * np.sign(v)
    return friction


def reference_ndob(robot, gain, discretization, Q, V, TAU, steps):
    """Chen's observer stepped as the module docstring states, with dense linear algebra (gain: scalar or per step).

    The stable steps take D, C v + G and F at the step's midpoint (pinocchio.interpolate, mean velocity);
    forward Euler, the paper's step, at the previous sample.
    """
    model = robot.model
    data = model.createData()
    out = np.zeros((len(Q), robot.nv))
    d_hat = np.zeros(robot.nv)
    for k in range(1, len(Q)):
        dt = steps[k]
        if discretization == "euler":
            q, v = Q[k - 1], V[k - 1]
        else:
            q, v = pin.interpolate(model, Q[k - 1], Q[k], 0.5), 0.5 * (V[k - 1] + V[k])
        tau = TAU[k - 1]
        D = _inertia(model, data, q)
        nle = np.array(pin.nonLinearEffects(model, data, q, v))
        residual = D @ (V[k] - V[k - 1]) / dt + nle + _friction(robot, v) - tau
        alpha = np.broadcast_to(gain, (len(Q),))[k] * dt  # a gain per step may be given
        if discretization == "backward_euler":
            d_hat = d_hat + np.linalg.solve(D + alpha * np.eye(robot.nv), alpha * (residual - d_hat))
        elif discretization == "exact":
            lam, U = np.linalg.eigh(D)
            d_hat = d_hat + U @ ((1.0 - np.exp(-alpha / lam)) * (U.T @ (residual - d_hat)))
        else:
            d_hat = d_hat + alpha * np.linalg.solve(D, residual - d_hat)
        out[k] = d_hat
    return out


def reference_momentum(robot, gain, discretization, Q, V, TAU, steps):
    """The momentum observer stepped as the module docstring states: p = D v, beta = C^T v - G - F."""
    model = robot.model
    data = model.createData()
    gain = np.broadcast_to(np.asarray(gain, dtype=float), (robot.nv,))

    def terms(q, v):
        C = np.array(pin.computeCoriolisMatrix(model, data, q, v))
        G = np.array(pin.computeGeneralizedGravity(model, data, q))
        return _inertia(model, data, q) @ v, C.T @ v - G - _friction(robot, v)

    out = np.zeros((len(Q), robot.nv))
    r = np.zeros(robot.nv)
    p_prev, beta_prev = terms(Q[0], V[0])
    for k in range(1, len(Q)):
        dt = steps[k]
        p, beta = terms(Q[k], V[k])
        residual = (p - p_prev) / dt - TAU[k - 1] - 0.5 * (beta_prev + beta)
        kdt = gain * dt
        g = {"exact": 1.0 - np.exp(-kdt), "backward_euler": kdt / (1.0 + kdt), "euler": kdt}[discretization]
        r = r + g * (residual - r)
        out[k] = r
        p_prev, beta_prev = p, beta
    return out


def _ndob_gain(robot: nldob.RobotModel, discretization: str, Q: np.ndarray) -> float:
    """A gain of moderate alpha / lambda; for forward Euler, half its stability bound over the log."""
    data = robot.model.createData()
    smallest = min(float(np.linalg.eigvalsh(_inertia(robot.model, data, q))[0]) for q in Q)
    if discretization == "euler":
        neutral = float(np.linalg.eigvalsh(_inertia(robot.model, data, robot.neutral()))[0])
        return 0.5 * min(smallest, neutral) / DT
    return 3.0 * smallest / DT  # alpha / lambda_min = 3: neither the small- nor the large-gain limit


def _assert_same(actual: np.ndarray, expected: np.ndarray) -> None:
    scale = float(np.abs(expected).max())
    np.testing.assert_allclose(actual, expected, rtol=RELATIVE_TOLERANCE, atol=RELATIVE_TOLERANCE * scale)


# ------------------------------------------------------------------- tests
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("key", list(ROBOTS))
@pytest.mark.parametrize("discretization", nonlinear.DISCRETIZATIONS)
def test_ndob_matches_dense_reference(key, discretization, backend):
    """Every NDOB discretization, by update and by estimate, equals the dense per-step reference (either backend)."""
    robot = _robot(key)
    Q, V, TAU = _log(robot, seed=1)
    gain = _ndob_gain(robot, discretization, Q)
    expected = reference_ndob(robot, gain, discretization, Q, V, TAU, np.full(len(Q), DT))
    obs = nldob.NonlinearDisturbanceObserver(robot, gain=gain, dt=DT, discretization=discretization, backend=backend)
    _assert_same(obs.estimate(Q, V, TAU), expected)
    obs.reset()
    _assert_same(np.array([obs.update(q, v, tau) for q, v, tau in zip(Q, V, TAU, strict=True)]), expected)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("key", list(ROBOTS))
@pytest.mark.parametrize("discretization", momentum_steps.DISCRETIZATIONS)
def test_momentum_matches_dense_reference(key, discretization, backend):
    """Every momentum-observer discretization, by update and by estimate, equals the dense reference (both backends)."""
    robot = _robot(key)
    Q, V, TAU = _log(robot, seed=2)
    gain = np.linspace(20.0, 200.0, robot.nv)  # per-coordinate, K dt < 2 for forward Euler
    expected = reference_momentum(robot, gain, discretization, Q, V, TAU, np.full(len(Q), DT))
    obs = nldob.MomentumObserver(robot, gain=gain, dt=DT, discretization=discretization, backend=backend)
    _assert_same(obs.estimate(Q, V, TAU), expected)
    obs.reset()
    _assert_same(np.array([obs.update(q, v, tau) for q, v, tau in zip(Q, V, TAU, strict=True)]), expected)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("key", ["panda", "solo12_floating"])
@pytest.mark.parametrize(("kind", "discretization"), EVERY_STEP)
def test_irregular_steps(key, kind, discretization, backend):
    """With sample times t: estimate(t) is the update(dt=...) loop bit for bit, and both equal the reference.

    Regularly spaced times (whose differences round to either side of dt) give the
    estimates without t, to round-off. Either backend.
    """
    robot = _robot(key)
    Q, V, TAU = _log(robot, seed=3)
    rng = np.random.default_rng(4)
    steps = DT * rng.uniform(0.5, 1.5, len(Q))
    t = np.cumsum(steps)

    gain = _ndob_gain(robot, discretization, Q) / 1.5 if kind == "ndob" else 50.0  # euler: the longest step stable

    def make() -> nldob.Observer:
        if kind == "ndob":
            return nldob.NonlinearDisturbanceObserver(
                robot, gain=gain, dt=DT, discretization=discretization, backend=backend
            )
        return nldob.MomentumObserver(robot, gain=gain, dt=DT, discretization=discretization, backend=backend)

    obs = make()
    if kind == "ndob":
        expected = reference_ndob(robot, gain, discretization, Q, V, TAU, steps)
    else:
        expected = reference_momentum(robot, gain, discretization, Q, V, TAU, steps)
    batch = obs.estimate(Q, V, TAU, t=t)
    _assert_same(batch, expected)
    obs.reset()
    logged = np.diff(t, prepend=t[0] - DT)  # the steps as estimate takes them from t
    loop = np.array([obs.update(q, v, tau, dt=s) for q, v, tau, s in zip(Q, V, TAU, logged, strict=True)])
    np.testing.assert_array_equal(batch, loop)
    regular = make().estimate(Q, V, TAU)
    uniform = make().estimate(Q, V, TAU, t=DT * np.arange(len(Q)))
    np.testing.assert_allclose(uniform, regular, rtol=0, atol=1e-12 * np.abs(regular).max())


@pytest.mark.parametrize("kind", ["ndob", "momentum"])
def test_joint_angles_limit_and_initial_estimate(kind):
    """Joint-angle logs, output saturation and d0 give the reference's values (clipped, offset)."""
    robot = _robot("double_pendulum_continuous")
    Q, V, TAU = _log(robot, seed=5)
    angles = np.array([robot.joint_angles(q) for q in Q])
    steps = np.full(len(Q), DT)
    if kind == "ndob":
        expected = reference_ndob(robot, 2.0, "backward_euler", Q, V, TAU, steps)
        obs: nldob.Observer = nldob.NonlinearDisturbanceObserver(robot, gain=2.0, dt=DT, limit=0.5)
    else:
        expected = reference_momentum(robot, 30.0, "exact", Q, V, TAU, steps)
        obs = nldob.MomentumObserver(robot, gain=30.0, dt=DT, limit=0.5)
    _assert_same(obs.estimate(angles, V, TAU), np.clip(expected, -0.5, 0.5))
    obs.reset()
    _assert_same(
        np.array([obs.update(a, v, tau) for a, v, tau in zip(angles, V, TAU, strict=True)]),
        np.clip(expected, -0.5, 0.5),
    )


def test_friction_changed_after_construction_is_used():
    """set_friction on the robot after building the observer changes the next steps like the reference."""
    robot = nldob.load_robot("ur5")
    Q, V, TAU = _log(robot, seed=9)
    obs = nldob.NonlinearDisturbanceObserver(robot, gain=5.0, dt=DT)
    mo = nldob.MomentumObserver(robot, gain=50.0, dt=DT)
    robot.set_friction(viscous=0.1, coulomb=0.05)
    steps = np.full(len(Q), DT)
    _assert_same(obs.estimate(Q, V, TAU), reference_ndob(robot, 5.0, "backward_euler", Q, V, TAU, steps))
    _assert_same(mo.estimate(Q, V, TAU), reference_momentum(robot, 50.0, "exact", Q, V, TAU, steps))


@pytest.mark.parametrize("key", ["panda", "solo12_floating"])
@pytest.mark.parametrize(("kind", "discretization"), EVERY_STEP)
def test_update_continues_after_estimate(key, kind, discretization):
    """After estimate over N samples, update with sample N gives row N of the estimate over N + 1 samples."""
    robot = _robot(key)
    Q, V, TAU = _log(robot, seed=10)
    if kind == "ndob":
        obs: nldob.Observer = nldob.NonlinearDisturbanceObserver(
            robot, gain=_ndob_gain(robot, discretization, Q), dt=DT, discretization=discretization
        )
    else:
        obs = nldob.MomentumObserver(robot, gain=50.0, dt=DT, discretization=discretization)
    expected = obs.estimate(Q, V, TAU)
    obs.estimate(Q[:-1], V[:-1], TAU[:-1])
    _assert_same(obs.update(Q[-1], V[-1], TAU[-1]), expected[-1])


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("kind", [*nonlinear.DISCRETIZATIONS, "momentum"])
def test_estimate_in_small_blocks_matches_reference(kind, monkeypatch, backend):
    """Batches in blocks of 7 samples equal the reference, and the update loop bit for bit.

    Several block boundaries and a partial last block are crossed. Either backend.
    """
    monkeypatch.setattr(base, "BLOCK", 7)  # the blocks of Observer._block, which every batch runs in
    robot = _robot("solo12_floating")
    Q, V, TAU = _log(robot, seed=17)
    steps = np.full(len(Q), DT)
    if kind == "momentum":
        gain = np.linspace(20.0, 200.0, robot.nv)
        expected = reference_momentum(robot, gain, "exact", Q, V, TAU, steps)
        obs: nldob.Observer = nldob.MomentumObserver(robot, gain=gain, dt=DT, backend=backend)
    else:
        c = _ndob_gain(robot, kind, Q)
        expected = reference_ndob(robot, c, kind, Q, V, TAU, steps)
        obs = nldob.NonlinearDisturbanceObserver(robot, gain=c, dt=DT, discretization=kind, backend=backend)
    for n in (len(Q), 15, 8, 2):  # 40 = 5 * 7 + 5; 15 = 2 * 7 + 1; 8 = 7 + 1; 2
        _assert_same(obs.estimate(Q[:n], V[:n], TAU[:n]), expected[:n])
    obs.reset()
    loop = np.array([obs.update(q, v, tau) for q, v, tau in zip(Q, V, TAU, strict=True)])
    np.testing.assert_array_equal(obs.estimate(Q, V, TAU), loop)  # the batch does the update's arithmetic


@pytest.mark.filterwarnings("ignore::nldob.StabilityWarning")
def test_forward_euler_bound_is_checked_in_estimate_like_in_update():
    """Forward Euler's bound is checked by estimate as by update.

    A log reaching a configuration where c dt / lambda_min >= 2 raises StabilityError in both; with
    on_unstable="warn" both warn once, with the same message, and return the same estimates.
    """
    robot = _robot("panda")  # lambda_min: 0.0052 at neutral, down to 0.0045 elsewhere
    Q, V, TAU = _log(robot, seed=18)
    data = robot.model.createData()
    rng = np.random.default_rng(19)
    candidates = [robot.random_configuration(rng) for _ in range(100)]
    lowest = min(candidates, key=lambda q: np.linalg.eigvalsh(_inertia(robot.model, data, q))[0])
    Q[20] = lowest  # the log passes through it
    smallest = np.linalg.eigvalsh(_inertia(robot.model, data, lowest))[0]
    neutral = np.linalg.eigvalsh(_inertia(robot.model, data, robot.neutral()))[0]
    assert smallest < neutral
    gain = (smallest + neutral) / DT  # 2 lambda / dt for a lambda between the two: fine at neutral, not at Q[20]
    obs = nldob.NonlinearDisturbanceObserver(robot, gain=gain, dt=DT, discretization="euler")
    with pytest.raises(nldob.StabilityError):
        obs.estimate(Q, V, TAU)
    obs.reset()
    with pytest.raises(nldob.StabilityError):
        for q, v, tau in zip(Q, V, TAU, strict=True):
            obs.update(q, v, tau)
    warned = nldob.NonlinearDisturbanceObserver(robot, gain=gain, dt=DT, discretization="euler", on_unstable="warn")
    with pytest.warns(nldob.StabilityWarning) as batch:
        got = warned.estimate(Q, V, TAU)
    warned.reset()
    with pytest.warns(nldob.StabilityWarning) as loop:
        expected = np.array([warned.update(q, v, tau) for q, v, tau in zip(Q, V, TAU, strict=True)])
    assert len(batch) == len(loop) == 1 and str(batch[0].message) == str(loop[0].message)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("discretization", nonlinear.DISCRETIZATIONS)
def test_default_and_other_steps_mixed(discretization):
    """Updates alternating the default dt and another dt (folded and unfolded steps) equal the reference."""
    robot = _robot("panda")
    Q, V, TAU = _log(robot, seed=20)
    steps = np.where(np.arange(len(Q)) % 3 == 1, 2 * DT, DT)
    gain = _ndob_gain(robot, discretization, Q) / 2  # forward Euler: the double step stays stable
    expected = reference_ndob(robot, gain, discretization, Q, V, TAU, steps)
    obs = nldob.NonlinearDisturbanceObserver(robot, gain=gain, dt=DT, discretization=discretization)
    got = [obs.update(q, v, tau, dt=None if s == DT else s) for q, v, tau, s in zip(Q, V, TAU, steps, strict=True)]
    _assert_same(np.array(got), expected)


def test_armature_is_honoured_by_every_shortcut():
    """With rotor armature in the model (set before building the observers), every observer matches the reference.

    The folded ABA, the shifted ABA and the RNEA for p = D v all take the armature from the model, as CRBA does.
    """
    robot = nldob.load_robot("panda")
    robot.model.armature = np.linspace(0.05, 0.4, robot.nv)
    Q, V, TAU = _log(robot, seed=21)
    steps = np.full(len(Q), DT)
    for name in nonlinear.DISCRETIZATIONS:
        gain = _ndob_gain(robot, name, Q)
        obs = nldob.NonlinearDisturbanceObserver(robot, gain=gain, dt=DT, discretization=name)
        _assert_same(obs.estimate(Q, V, TAU), reference_ndob(robot, gain, name, Q, V, TAU, steps))
    for name in momentum_steps.DISCRETIZATIONS:
        mo = nldob.MomentumObserver(robot, gain=50.0, dt=DT, discretization=name)
        _assert_same(mo.estimate(Q, V, TAU), reference_momentum(robot, 50.0, name, Q, V, TAU, steps))


@pytest.mark.parametrize("discretization", nonlinear.DISCRETIZATIONS)
def test_gain_and_dt_may_be_reassigned(discretization):
    """Assigning obs.gain and obs.dt between updates takes effect at the next step.

    The NDOB then matches the reference with a gain and a step per sample; the momentum observer's gain
    likewise (its cached filter gains are re-derived).
    """
    robot = _robot("ur5")
    Q, V, TAU = _log(robot, seed=22)
    base = _ndob_gain(robot, discretization, Q) / 2
    gains = np.where(np.arange(len(Q)) < 20, base, 1.5 * base)
    steps = np.where(np.arange(len(Q)) < 20, DT, 0.8 * DT)
    obs = nldob.NonlinearDisturbanceObserver(robot, gain=base, dt=DT, discretization=discretization)
    got = []
    for k, (q, v, tau) in enumerate(zip(Q, V, TAU, strict=True)):
        if k == 20:
            obs.gain, obs.dt = 1.5 * base, 0.8 * DT
        got.append(obs.update(q, v, tau))
    _assert_same(np.array(got), reference_ndob(robot, gains, discretization, Q, V, TAU, steps))
    mo = nldob.MomentumObserver(robot, gain=50.0, dt=DT)
    expected = reference_momentum(robot, 80.0, "exact", Q, V, TAU, np.full(len(Q), DT))
    mo.update(Q[0], V[0], TAU[0])
    mo.gain = 80.0
    got = [np.zeros(robot.nv)] + [mo.update(q, v, tau) for q, v, tau in zip(Q[1:], V[1:], TAU[1:], strict=True)]
    _assert_same(np.array(got), expected)
    with pytest.raises(nldob.InvalidParameterError):
        obs.gain = -1.0
    with pytest.raises(nldob.InvalidParameterError):
        obs.dt = 0.0
