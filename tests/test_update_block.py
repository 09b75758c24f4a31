"""Observer.update_block: a block of samples is the updates it stands for, bit for bit.

For every observer, discretization and velocity scheme, on two robots (the UR5, and the
double pendulum with continuous joints, whose (cos, sin) configurations take the
geodesic midpoint), with friction on every joint so that each term counts: a log cut into
random blocks (hypothesis), each taken by ``update_block`` or by single ``update`` calls,
at the default step, with one step for all, or with jittered stamps, returns what the
per-sample updates return (``np.array_equal``) and leaves the same state (every attribute
of ``HISTORY``, the kernel's carry included, and the next update). A rejected block
(a NaN, an overflow, a bad step, a pending ``apply``) raises and leaves the observer as it
was. ``estimate(..., t=...)`` equals the updates with the stamps' steps.
"""

from __future__ import annotations

import functools
import itertools

import numpy as np
import pytest
from _family import DT, robot
from _observers import OBSERVERS
from hypothesis import given, settings
from hypothesis import strategies as st

import nldob
from nldob.apps import bench
from nldob.exceptions import DimensionError, InvalidParameterError, NonFiniteError
from nldob.observers import base, super_twisting_gains
from nldob.timing import VELOCITY_SCHEMES

#: Every observer and discretization (the family has one each).
KINDS: list[tuple[str, str | None]] = [*OBSERVERS, ("higher_order", None), ("kalman", None), ("sliding_mode", None)]
ROBOTS = ["ur5", "double_pendulum_continuous"]
SAMPLES = 30
#: Jitter of the stamps: 1 ms +- 20 us, and one long gap (a dropped sample).
JITTER = 2e-5
BLOCKS = settings(max_examples=8, deadline=None, derandomize=True)


def make(kind: str, discretization: str | None, model: nldob.RobotModel, **kwargs: object) -> nldob.Observer:
    """An observer with parameters stable at every step of the tests (forward Euler within its bound)."""
    if kind == "ndob":
        lam_min = _smallest_eigenvalue(model)
        gain = (0.4 if discretization == "euler" else 3.0) * lam_min / (2.0 * DT)  # steps up to 2 dt
        return nldob.NonlinearDisturbanceObserver(model, DT, gain=gain, discretization=discretization, **kwargs)  # type: ignore[arg-type]
    if kind == "momentum":
        gains = np.linspace(20.0, 300.0, model.nv)
        return nldob.MomentumObserver(model, DT, gain=gains, discretization=discretization, **kwargs)  # type: ignore[arg-type]
    if kind == "higher_order":
        return nldob.HigherOrderDisturbanceObserver(model, DT, bandwidth_hz=8.0, order=3, **kwargs)  # type: ignore[arg-type]
    if kind == "kalman":
        return nldob.KalmanDisturbanceObserver(
            model,
            DT,
            torque_noise=0.1,
            velocity_noise=1e-3,
            disturbance_rate=50.0,
            **kwargs,  # type: ignore[arg-type]
        )
    k1, k2 = super_twisting_gains(300.0)
    return nldob.SlidingModeObserver(model, DT, k1=k1, k2=k2, **kwargs)  # type: ignore[arg-type]


@functools.cache
def _smallest_eigenvalue(model: nldob.RobotModel) -> float:
    """lambda_min(D) over the test log, with a margin for the states in between."""
    Q, _, _ = _log(model)
    return 0.8 * min(float(np.linalg.eigvalsh(model.inertia(q))[0]) for q in Q)


@functools.cache
def _log(model: nldob.RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The benchmark's smooth random log: q integrated from a random-walk v, random torques."""
    Q, V, TAU = bench.sample_log(model, SAMPLES, seed=5, dt=DT)
    return Q, V, 5.0 * TAU


def _steps(kind: str, seed: int) -> np.ndarray | float | None:
    """The steps of a run: the default (None), one for all, or jittered stamps with a gap."""
    if kind == "default":
        return None
    if kind == "one":
        return 1.5 * DT
    rng = np.random.default_rng(seed)
    steps = DT + rng.uniform(-JITTER, JITTER, SAMPLES)
    steps[rng.integers(1, SAMPLES)] = 2.0 * DT
    if kind == "mixed":  # stretches of the default step between jittered ones
        steps[rng.random(SAMPLES) < 0.6] = DT
    return steps


def _updates(obs: nldob.Observer, Q, V, TAU, steps) -> np.ndarray:
    """The per-sample reference: update after update, from the observer's state."""
    out = []
    for k in range(len(Q)):
        dt = steps if steps is None or np.ndim(steps) == 0 else float(steps[k])
        out.append(obs.update(Q[k], V[k], TAU[k], dt))
    return np.array(out).reshape(len(Q), obs.robot.nv)


def _state(obs: nldob.Observer) -> list[object]:
    """What the observer has seen, flattened to comparable leaves (arrays, numbers, None)."""
    leaves: list[object] = []

    def walk(item: object) -> None:
        if isinstance(item, tuple | list):
            for part in item:
                walk(part)
        else:
            leaves.append(item)

    walk(obs._history())
    return leaves


def _assert_same_state(a: nldob.Observer, b: nldob.Observer) -> None:
    """Every leaf of the two observers' states equal (arrays bit for bit), and their next updates too."""
    left, right = _state(a), _state(b)
    assert len(left) == len(right)
    for x, y in zip(left, right, strict=True):
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            np.testing.assert_array_equal(x, y)
        else:
            assert x == y
    Q, V, TAU = _log(a.robot)
    np.testing.assert_array_equal(a.update(Q[3], V[3], TAU[3]), b.update(Q[3], V[3], TAU[3]))


@pytest.mark.parametrize("key", ROBOTS)
@pytest.mark.parametrize("velocity", VELOCITY_SCHEMES)
@pytest.mark.parametrize(("kind", "discretization"), KINDS)
@BLOCKS
@given(
    cuts=st.lists(st.integers(1, SAMPLES - 1), max_size=6, unique=True),
    singles=st.integers(0, 2**SAMPLES - 1),
    steps_kind=st.sampled_from(["default", "one", "jittered", "mixed"]),
    seed=st.integers(0, 2**16),
)
def test_blocks_are_the_updates(key, velocity, kind, discretization, cuts, singles, steps_kind, seed):
    """update_block over random splits (some blocks taken by single updates instead) equals the updates.

    Bit for bit, for every step kind, and the state left equals (blocks and updates may follow
    each other, the matched torque of derived velocities crossing their boundaries).
    """
    model = robot(key)
    Q, V, TAU = _log(model)
    steps = _steps(steps_kind, seed)
    limit = 0.5 * np.abs(TAU).max()  # saturation bites on some rows
    blocked, stepped = (make(kind, discretization, model, velocity=velocity, limit=limit) for _ in range(2))
    expected = _updates(stepped, Q, V, TAU, steps)
    got = []
    edges = [0, *sorted(cuts), SAMPLES]
    for i, (a, b) in enumerate(itertools.pairwise(edges)):
        dt = steps if steps is None or np.ndim(steps) == 0 else np.asarray(steps)[a:b]
        if singles >> i & 1:
            got.append(_updates(blocked, Q[a:b], V[a:b], TAU[a:b], dt))
        else:
            got.append(blocked.update_block(Q[a:b], V[a:b], TAU[a:b], dt))
    np.testing.assert_array_equal(np.concatenate(got), expected)
    _assert_same_state(blocked, stepped)


@pytest.mark.parametrize("key", ROBOTS)
@pytest.mark.parametrize(("kind", "discretization"), KINDS)
def test_estimate_with_jittered_stamps_is_the_updates(key, kind, discretization):
    """estimate(..., t=jittered) equals the updates with the stamps' steps, bit for bit, and leaves their state."""
    model = robot(key)
    Q, V, TAU = _log(model)
    steps = _steps("jittered", 3)
    t = 12.5 + np.cumsum(np.asarray(steps))
    batch, loop = make(kind, discretization, model), make(kind, discretization, model)
    got = batch.estimate(Q, V, TAU, t=t)
    expected = _updates(loop, Q, V, TAU, np.concatenate(([DT], np.diff(t))))
    np.testing.assert_array_equal(got, expected)
    _assert_same_state(batch, loop)


@pytest.mark.parametrize("velocity", VELOCITY_SCHEMES)
@pytest.mark.parametrize(("kind", "discretization"), KINDS)
def test_estimate_in_blocks_crosses_their_boundaries(monkeypatch, velocity, kind, discretization):
    """With blocks of 7 rows inside update_block and estimate, both still equal the updates bit for bit."""
    monkeypatch.setattr(base, "BLOCK", 7)
    model = robot("ur5")
    Q, V, TAU = _log(model)
    steps = _steps("mixed", 11)  # stretches of the default step and jittered ones
    assert isinstance(steps, np.ndarray)
    t = np.cumsum(steps)
    for dt, run in ((steps, "update_block"), (np.concatenate(([DT], np.diff(t))), "estimate")):
        expected = _updates(make(kind, discretization, model, velocity=velocity), Q, V, TAU, dt)
        obs = make(kind, discretization, model, velocity=velocity)
        got = obs.update_block(Q, V, TAU, dt) if run == "update_block" else obs.estimate(Q, V, TAU, t=t)
        np.testing.assert_array_equal(got, expected)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy's overflow warnings on the huge row
@pytest.mark.parametrize(("kind", "discretization"), KINDS)
def test_rejected_block_leaves_the_observer_as_before(kind, discretization):
    """A NaN, an overflowing row, a bad step or a pending apply raise and change nothing.

    The error names the row (NaN: the entry; overflow: ``row k`` of the block), and the
    observer continues exactly as one that never saw the rejected block.
    """
    model = robot("ur5")
    Q, V, TAU = _log(model)
    obs, twin = make(kind, discretization, model), make(kind, discretization, model)
    obs.update_block(Q[:5], V[:5], TAU[:5])
    _updates(twin, Q[:5], V[:5], TAU[:5], None)
    block = (Q[5:12].copy(), V[5:12].copy(), TAU[5:12].copy())
    nan = tuple(x.copy() for x in block)
    nan[1][3, 2] = np.nan
    with pytest.raises(NonFiniteError, match=r"V\[3, 2\]"):
        obs.update_block(*nan)
    huge = tuple(x.copy() for x in block)
    huge[1][4] = 1e200  # finite, but the dynamics overflow
    with pytest.raises(NonFiniteError, match=r"row [34]"):
        obs.update_block(*huge)
    with pytest.raises(InvalidParameterError, match=r"dt\[2\]"):
        obs.update_block(*block, dt=np.array([DT, DT, -DT, DT, DT, DT, DT]))
    with pytest.raises(DimensionError, match="dt has shape"):
        obs.update_block(*block, dt=np.full(3, DT))
    _assert_same_state(obs, twin)  # both took Q[3] next: continue from there
    obs.update(Q[4], V[4])  # no tau: apply() must come first
    with pytest.raises(InvalidParameterError, match="apply"):
        obs.update_block(*block)
    with pytest.raises(InvalidParameterError, match="apply"):
        obs.update(Q[5], V[5], TAU[5])
    obs.apply(TAU[4])
    twin.update(Q[4], V[4], TAU[4])
    np.testing.assert_array_equal(obs.update_block(*block), _updates(twin, *block, None))
    _assert_same_state(obs, twin)


def test_first_step_is_unused_after_reset_only():
    """dt[0] is not checked right after a reset (there is no step into row 0); it is once a sample was taken."""
    model = robot("ur5")
    Q, V, TAU = _log(model)
    steps = np.full(4, DT)
    steps[0] = np.nan
    obs, twin = make("ndob", "backward_euler", model), make("ndob", "backward_euler", model)
    np.testing.assert_array_equal(obs.update_block(Q[:4], V[:4], TAU[:4], steps), _updates(twin, *_rows(4), None))
    with pytest.raises(InvalidParameterError, match=r"dt\[0\] = nan"):
        obs.update_block(Q[4:8], V[4:8], TAU[4:8], steps)
    assert obs.update_block(Q[:0], V[:0], TAU[:0]).shape == (0, model.nv)  # an empty block changes nothing
    _assert_same_state(obs, twin)


def _rows(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first n rows of the UR5's test log."""
    Q, V, TAU = _log(robot("ur5"))
    return Q[:n], V[:n], TAU[:n]


@pytest.mark.parametrize(("kind", "discretization"), KINDS)
def test_float_stamps_of_a_uniform_clock_take_the_nominal_step(kind, discretization, monkeypatch):
    """Stamps t = 1000 + k dt in float seconds: their steps differ from dt in the last bits, and are dt.

    So such a log runs the kernels' fast path (the NDOB's folded ABA, the momentum observer's cached gain)
    and equals the run at the nominal step bit for bit, in a block and update by update. Against the steps
    taken as they are (the rule switched off), the estimate moves by less than 1e-9 of its size: the rule
    replaces a step by one at most 1 ns away (SAME_STEP), far below any stamp's accuracy.
    """
    from nldob.observers import samples

    model = robot("ur5")
    Q, V, TAU = _log(model)
    t = 1000.0 + DT * np.arange(SAMPLES)
    steps = np.concatenate(([DT], np.diff(t)))
    assert not (steps[1:] == DT).all()  # the stamps' steps are not all dt to the bit
    nominal, stamped, stepped = (make(kind, discretization, model) for _ in range(3))
    expected = nominal.update_block(Q, V, TAU)
    np.testing.assert_array_equal(stamped.update_block(Q, V, TAU, steps), expected)
    np.testing.assert_array_equal(_updates(stepped, Q, V, TAU, steps), expected)
    monkeypatch.setattr(samples, "SAME_STEP", 0.0)
    exact = make(kind, discretization, model).update_block(Q, V, TAU, steps)
    np.testing.assert_allclose(expected, exact, rtol=0, atol=1e-9 * float(np.abs(exact).max()))


def test_a_step_beyond_the_tolerance_is_its_own():
    """A step 2e-6 away from dt (2 ns on 1 ms) is taken as it is: the result differs from the nominal run."""
    model = robot("ur5")
    Q, V, TAU = _log(model)
    steps = np.full(SAMPLES, DT * (1 + 2e-6))
    nominal, off = (make("ndob", "backward_euler", model) for _ in range(2))
    assert not np.array_equal(nominal.update_block(Q, V, TAU), off.update_block(Q, V, TAU, steps))
