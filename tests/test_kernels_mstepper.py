"""The compiled per-sample momentum ``update`` (``nldob_kernels.MomentumStepper``): the compiled backend's bits.

``kernels/src/momentum.cpp``'s MomentumStepper takes a sample of the momentum observer in one C++ call on
the observer's own state (``kernels/src/stepper.hpp``, shared with the NDOB's stepper) and declines,
changing nothing, whenever the Python path has more to do. Its step is ``Momentum::advance``, the very
function the compiled backend's block run and its Python-path ``update`` call, so the reference here is
the *compiled* backend with the stepper switched off (``_stepper = None``): every comparison is exact
(``assert_array_equal``), returned values, errors, warnings and the state left behind alike. (Against the
Python backend the compiled terms differ in the last bits: ``tests/test_kernels_momentum.py`` bounds that.)
Each test also counts the samples the Python path took (``Observer.update`` runs only when the stepper
declines), so that a stepper declining everything cannot pass for an equal one.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest
import test_kernels_update
from _backends import needs_compiled
from test_kernels import DT, _log
from test_kernels_update import (
    _assert_friction_changes_alike,
    _assert_plays_alike,
    _assert_same,
    _outcome,
    _rejected,
    _script,
)

import nldob
from nldob.observers.momentum import MomentumObserver
from nldob.observers.momentum_steps import DISCRETIZATIONS
from nldob.typing import Discretization

pytestmark = needs_compiled

#: test_kernels_update's fixtures: its robots (``variants``) and its counter of Python-path samples.
variants, python_updates = test_kernels_update.variants, test_kernels_update.python_updates

#: The robots of the bit-for-bit tests (``variants``): URDF friction; a locked joint and friction; a payload.
KEYS = ["slider", "ur5", "panda"]


def _pair(robot: nldob.RobotModel, discretization: Discretization, **options: Any) -> tuple[Any, Any]:
    """(reference, stepped): two compiled observers, the first with its stepper off (the Python path).

    Gains from 20 to 300 rad/s: K dt < 2 for forward Euler even at 1.5 ms steps.
    """
    gain = np.linspace(20.0, 300.0, robot.nv)
    made = [
        MomentumObserver(robot, DT, gain=gain, discretization=discretization, backend="compiled", **options)
        for _ in range(2)
    ]
    assert made[1]._stepper is not None
    made[0]._stepper = None
    return made[0], made[1]


def _state(observer: MomentumObserver) -> list[object]:
    """Everything the observer carries from sample to sample (copies), the filter gain's cache included."""
    previous = observer._previous
    return [
        observer._state.copy(),
        observer._initial.copy(),
        None if previous is None else [x.copy() for x in previous],
        observer._pending,
        observer._momentum.copy(),
        observer._balance.copy(),
        np.array(observer._filter_dt),  # NaN: no gain cached (assert_array_equal: NaN where NaN)
        observer._filter.copy(),
        observer._keep.copy(),
    ]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy's, of the overflowing calls the Python path rejects
@pytest.mark.parametrize("jitter", [False, True])
@pytest.mark.parametrize("discretization", DISCRETIZATIONS)
@pytest.mark.parametrize("key", KEYS)
def test_interleaved_calls_are_the_python_path_bit_for_bit(variants, key, discretization, jitter, python_updates):
    """Every call of a random interleaving returns, raises and leaves what the Python path does, bit for bit.

    updates (default, nominal and jittered steps: new filter gains), update + apply, blocks, value, reset
    with d0, gain and dt reassigned, and rejected calls (NaN, overflow, bad dt, pending apply) leaving the
    state as before; and most samples went through C++ (the Python path's samples counted: the declined ones).
    """
    robot = variants[key]
    script = _script(robot, 160, jitter, seed=12)
    reference, stepped = _pair(robot, discretization)
    reference.limit = np.full(robot.nv, 0.8 * np.abs(reference.estimate(*_log(robot, 160, jitter, 12)[:3])).max())
    reference.reset()
    stepped.limit = reference.limit.copy()
    _assert_plays_alike(reference, stepped, script, python_updates, _state)


@pytest.mark.parametrize("jitter", [False, True])
@pytest.mark.parametrize("discretization", DISCRETIZATIONS)
@pytest.mark.parametrize("key", KEYS)
def test_updates_in_cpp_equal_estimate_and_blocks(variants, key, discretization, jitter, python_updates):
    """C++ updates of a whole log (the steps of its times) are estimate's rows and update_block's, bit for bit.

    No sample takes the Python path: jittered steps get their gains through ``_filter_for`` from C++.
    """
    robot = variants[key]
    Q, V, TAU, t = _log(robot, 120, jitter, seed=5)
    steps = np.diff(t, prepend=t[0] - DT)
    _, stepped = _pair(robot, discretization)
    batch = stepped.estimate(Q, V, TAU, t if jitter else None)
    stepped.reset()
    updates = [stepped.update(q, v, tau, float(dt)) for q, v, tau, dt in zip(Q, V, TAU, steps, strict=True)]
    assert python_updates[0] == 0
    np.testing.assert_array_equal(np.array(updates), batch)
    after_updates = _state(stepped)
    stepped.reset()
    rows = [slice(a, a + 7) for a in range(0, 120, 7)]
    blocks = [stepped.update_block(Q[r], V[r], TAU[r], steps[r]) for r in rows]
    np.testing.assert_array_equal(np.concatenate(blocks), batch)
    _assert_same(_state(stepped), after_updates)


@pytest.mark.parametrize("discretization", DISCRETIZATIONS)
@pytest.mark.parametrize("key", KEYS)
def test_a_control_loop_runs_in_cpp(variants, key, discretization, python_updates):
    """update(q, v) then apply(tau), every sample, with a limit: the Python path's estimates, no Python path."""
    robot = variants[key]
    Q, V, TAU, _ = _log(robot, 120, False, seed=3)
    out: dict[str, list[np.ndarray]] = {}
    states = {}
    for name, observer in zip(("reference", "stepped"), _pair(robot, discretization), strict=True):
        observer.limit = np.full(robot.nv, 2.0)
        python_updates[0] = 0
        out[name] = []
        for q, v, tau in zip(Q, V, TAU, strict=True):
            out[name].append(observer.update(q, v))
            observer.apply(np.clip(tau, -5.0, 5.0))
        assert python_updates[0] == (2 * len(Q) if name == "reference" else 0)  # Python: update(q, v) recurses
        states[name] = _state(observer)
    np.testing.assert_array_equal(np.array(out["stepped"]), np.array(out["reference"]))
    _assert_same(states["stepped"], states["reference"])


@pytest.mark.parametrize(
    ("viscous", "coulomb"), [(0.0, 0.0), (0.3, 0.0), (0.0, 0.2), (0.3, 0.2)], ids=["none", "viscous", "coulomb", "both"]
)
@pytest.mark.parametrize("discretization", DISCRETIZATIONS)
def test_friction_changed_between_updates_and_zero_velocities(viscous, coulomb, discretization, python_updates):
    """Friction set after construction is the one used, every kind of it; sgn(0) = 0 at resting coordinates."""
    _assert_friction_changes_alike(lambda robot: _pair(robot, discretization), viscous, coulomb)
    assert python_updates[0] == 2 * 90  # the reference observers' samples only


@pytest.mark.parametrize("on_unstable", ["raise", "warn"])
def test_forward_euler_bound_is_decided_in_python(variants, on_unstable, python_updates):
    """Steps on both sides of K dt = 2: the errors, the one warning, the estimates and the state of the Python path.

    The largest gain is 2 / DT, and the steps jitter by up to 2 % around DT, so that about half the new
    step lengths are past the bound: those the stepper hands to ``filter_gain`` (StabilityError, or a
    StabilityWarning once per step length), the others it takes in C++.
    """
    robot = variants["panda"]
    Q, V, TAU, _ = _log(robot, 120, False, seed=9)
    rng = np.random.default_rng(9)
    steps = DT * (1.0 + rng.uniform(-0.02, 0.02, len(Q)))
    gain = np.linspace(20.0, 2.0 / DT, robot.nv)
    seen = {}
    for name in ("reference", "stepped"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the check of the default step at construction (K dt = 2)
            observer = MomentumObserver(
                robot, DT, gain=gain, discretization="euler", backend="compiled", on_unstable="warn"
            )
        if name == "reference":
            observer._stepper = None
        observer.on_unstable = on_unstable
        python_updates[0] = 0
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            outcomes = [
                _outcome(lambda a=(q, v, tau, float(dt)), o=observer: o.update(*a))
                for q, v, tau, dt in zip(Q, V, TAU, steps, strict=True)
            ]
        seen[name] = (outcomes, [str(w.message) for w in caught], _state(observer), python_updates[0])
    _assert_same(list(seen["stepped"][:3]), list(seen["reference"][:3]))
    outcomes, messages = seen["reference"][:2]
    unstable = int((gain.max() * steps[1:] >= 2.0).sum())
    assert 20 < unstable < len(Q) - 20
    if on_unstable == "raise":
        assert sum(isinstance(x, tuple) and x[0] is nldob.StabilityError for x in outcomes) == unstable
    else:
        assert len(messages) == unstable and all("unstable" in m for m in messages)
    assert seen["reference"][3] == len(Q) and seen["stepped"][3] == unstable


def test_the_python_path_runs_where_the_stepper_does_not_apply(robots, python_updates):
    """No stepper for derived velocities, unit blocks, a subclass's own filter or Python; the same results.

    The higher-order observer (a ResidualObserver, not a MomentumObserver) has none and keeps its results.
    """
    panda = robots["panda"]

    def make(robot, backend, **options) -> MomentumObserver:
        return MomentumObserver(robot, DT, gain=50.0, backend=backend, **options)

    assert make(panda, "compiled")._stepper is not None
    assert make(panda, "python")._stepper is None
    assert make(panda, "compiled", velocity="backward_difference")._stepper is None
    pendulum = robots["double_pendulum_continuous"]
    assert make(pendulum, "compiled")._stepper is None

    class Doubled(MomentumObserver):
        """An observer whose filter a subclass changes: the compiled update would skip it."""

        def _filtered(self, dt, steps):
            return 2.0 * super()._filtered(dt, steps)

    assert Doubled(panda, DT, gain=50.0, backend="compiled")._stepper is None
    Q, V, TAU, _ = _log(pendulum, 50, True, seed=2)
    loops = [
        [observer.update(q, v, tau) for q, v, tau in zip(Q, V, TAU, strict=True)]
        for observer in (make(pendulum, "compiled"), make(pendulum, "compiled"))
    ]
    np.testing.assert_array_equal(np.array(loops[1]), np.array(loops[0]))
    assert python_updates[0] == 2 * 50
    higher = nldob.HigherOrderDisturbanceObserver(panda, DT, gain=50.0, order=2)
    Q, V, TAU, _ = _log(panda, 40, False, seed=6)
    python_updates[0] = 0
    updates = np.array([higher.update(q, v, tau) for q, v, tau in zip(Q, V, TAU, strict=True)])
    assert python_updates[0] == 40 and np.abs(updates).max() > 0.0
    np.testing.assert_array_equal(updates, higher.estimate(Q, V, TAU))


def test_rejected_calls_raise_the_python_messages(variants):
    """Bad inputs reach the Python checks: the same error and message with and without the stepper, nothing changed."""
    robot = variants["panda"]
    Q, V, TAU, _ = _log(robot, 3, False, seed=1)
    bad = [
        *_rejected(robot, Q[1], V[1], TAU[1]),
        (Q[1], np.full(robot.nv, 1e300), TAU[1], None),  # overflowing terms
        (Q[1], V[1], TAU[1].astype(np.int64), None),  # integers: converted by the Python checks
    ]
    expected: list[object] = []
    for k, observer in enumerate(_pair(robot, "exact")):
        with pytest.raises(nldob.InvalidParameterError) as raised:
            observer.apply(TAU[0])  # before any sample
        assert "needs a sample first" in str(raised.value)
        first = _outcome(lambda o=observer: o.update(Q[0], np.full(robot.nv, 1e300), TAU[0]))  # sample 0 refused
        observer.update(Q[0], V[0], TAU[0])
        before = _state(observer)
        outcomes = [first] + [_outcome(lambda a=arguments, o=observer: o.update(*a)) for arguments in bad[:-1]]
        _assert_same(_state(observer), before)
        outcomes.append(_outcome(lambda o=observer: o.update(*bad[-1])))
        if k == 0:
            expected = outcomes
        else:
            _assert_same(outcomes, expected)
    assert all(isinstance(x, tuple) for x in expected[:-1]) and isinstance(expected[-1], np.ndarray)
    assert expected[0][0] is nldob.NonFiniteError and expected[-2][0] is nldob.NonFiniteError  # type: ignore[index]
