"""The compiled per-sample NDOB ``update`` (``nldob_kernels.NdobStepper``): the Python backend's bits.

``kernels/src/update.cpp`` takes a backward-Euler sample in one C++ call on the observer's own state
(it reads and replaces the observer's, kernel's and robot's attributes) and declines, changing
nothing, whenever the Python path has more to do; nldob then runs that path. Its step is the Python
kernel's compiled branch: the same ABA (``libpinocchio_default``'s, on the kernel's own folded or
unfolded ``pin.Model``) and the elementwise operations in numpy's order without FMA contraction, so
every comparison here is exact (``assert_array_equal``), returned values, errors and the state left
behind alike. Each test also counts the samples the Python path took (``Observer.update`` runs only
when the stepper declines), so that a stepper declining everything cannot pass for an equal one.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest
from _backends import needs_compiled
from test_kernels import DT, _log, _observer, _variants

import nldob
from nldob.observers import base
from nldob.typing import Backend

pytestmark = needs_compiled

#: One call of a script: the method's name and its arguments.
Call = tuple[str, tuple[Any, ...]]
#: The discretizations with a compiled update.
DISCRETIZATIONS = ["backward_euler", "euler"]
#: The robots of the bit-for-bit tests: URDF friction; a locked joint and friction; a payload.
KEYS = ["slider", "ur5", "panda"]


@pytest.fixture(scope="module")
def variants() -> dict[str, nldob.RobotModel]:
    """test_kernels's robots (slider; ur5 with a locked joint and friction; panda with a payload), loaded once."""
    return _variants()


@pytest.fixture
def python_updates(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """A counter of the samples the Python path takes (calls of ``Observer.update``), in a one-entry list."""
    count = [0]
    python_update = base.Observer.update

    def counted(self, q, v, tau=None, dt=None):
        count[0] += 1
        return python_update(self, q, v, tau, dt)

    monkeypatch.setattr(base.Observer, "update", counted)
    return count


def _outcome(call):
    """What ``call()`` returns (a copy of an array), or the type and message of what it raises."""
    try:
        result = call()
    except (nldob.NldobError, ValueError, TypeError) as error:
        return (type(error), str(error))
    return np.copy(result) if isinstance(result, np.ndarray) else result


def _state(observer: nldob.NonlinearDisturbanceObserver) -> list[object]:
    """Everything the observer carries from sample to sample (copies; ``None`` where nothing)."""
    kernel: Any = observer._kernel  # BackwardEuler (carry, last_effort) or ForwardEuler (warned)
    previous = observer._previous
    return [
        observer._state.copy(),
        observer._initial.copy(),
        None if previous is None else [x.copy() for x in previous],
        observer._pending,
        [kernel.carry.copy(), kernel.last_effort.copy()] if getattr(kernel, "carry", None) is not None else None,
        getattr(kernel, "warned", None),  # forward Euler's
    ]  # E_{k-1} (last_effort) is used only with a carry: a reset leaves it stale, and the next step ignores it


def _assert_same(got: object, expected: object) -> None:
    """Equal to the last bit: arrays elementwise (NaN where NaN), lists item by item, the rest by ``==``."""
    if isinstance(expected, np.ndarray):
        np.testing.assert_array_equal(got, expected)
    elif isinstance(expected, list):
        assert isinstance(got, list) and len(got) == len(expected)
        for a, b in zip(got, expected, strict=True):
            _assert_same(a, b)
    else:
        assert got == expected


def _script(robot: nldob.RobotModel, samples: int, jitter: bool, seed: int) -> list[Call]:
    """A random interleaving of everything an observer is called with, over one log.

    Updates with and without ``dt`` (the default step, a step within ``SAME_STEP`` of it, jittered
    ones), ``update(q, v)`` + ``apply(tau)``, blocks of 1 to 6 rows, reads of ``value``, a reset with
    ``d0``, gain and ``dt`` reassigned, and rejected calls: a NaN, an overflow (huge finite
    velocities, the largest float), a bad ``dt``, a second ``update`` before ``apply``, inputs of other types (lists,
    float32, a non-contiguous view, a numpy-float ``dt``: the Python path, the same values).
    """
    Q, V, TAU, t = _log(robot, samples, jitter, seed)
    steps = np.diff(t, prepend=t[0] - DT)
    rng = np.random.default_rng(seed)
    script: list[Call] = []
    k = 0
    while k < samples:
        q, v, tau, dt = Q[k], V[k], TAU[k], float(steps[k])
        choice = rng.integers(14)
        if choice == 0:
            m = min(int(rng.integers(1, 7)), samples - k)
            script.append(("update_block", (Q[k : k + m], V[k : k + m], TAU[k : k + m], steps[k : k + m])))
            k += m
            continue
        if choice == 1:
            script += [("update", (q, v, None, dt)), ("apply", (tau,))]
        elif choice == 2:
            script += [("update", (q, v)), ("update", (q, v, tau)), ("apply", (tau.tolist(),))]
        elif choice == 3:
            script += [("update", (q, np.full_like(v, np.nan), tau)), ("update", (q, v, tau, dt))]
        elif choice == 4:
            script += [("update", (q, np.full_like(v, np.finfo(float).max), tau)), ("update", (q, v, tau, dt))]
        elif choice == 5:
            script += [("update", (q, v, tau, -dt)), ("update", (q.tolist(), v.tolist(), tau.tolist(), dt))]
        elif choice == 6:
            script += [("update", (q.astype(np.float32).astype(np.float64), v, tau, np.float64(dt)))]
        elif choice == 7:
            wide = np.repeat(v, 2)
            script += [("value", ()), ("update", (q, wide[::2], tau, DT * (1 + 1e-9)))]
        elif choice == 8 and k > 0 and rng.random() < 0.3:
            script += [("reset", (None, None, rng.normal(size=robot.nv))), ("update", (q, v, tau))]
        elif choice == 9 and rng.random() < 0.3:
            script += [("gain", (float(rng.uniform(0.9, 1.1)),)), ("update", (q, v, tau, dt))]
        elif choice == 10 and rng.random() < 0.3:
            script += [("dt", (DT * float(rng.choice([1.0, 1.5])),)), ("update", (q, v, tau))]
        else:
            script.append(("update", (q, v, tau) if choice % 2 else (q, v, tau, dt)))
        k += 1
    return script


def _play(observer: Any, script: list[Call], state: Any = None) -> list[object]:
    """The outcome of every call of ``script`` (``None`` for an assignment) and the observer's state after it.

    ``state(observer)``: what it carries (default: the NDOB's, :func:`_state`).
    """
    state = _state if state is None else state
    gain = observer.gain
    seen: list[object] = []
    for name, arguments in script:
        if name == "value":
            outcome = _outcome(lambda: observer.value)
        elif name == "gain":
            outcome = observer.gain = gain * arguments[0]
        elif name == "dt":
            outcome = observer.dt = arguments[0]
        else:
            outcome = _outcome(lambda name=name, arguments=arguments: getattr(observer, name)(*arguments))
        seen.append([outcome, state(observer)])
    return seen


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy's, of the overflowing calls the Python path rejects
@pytest.mark.parametrize("jitter", [False, True])
@pytest.mark.parametrize("discretization", DISCRETIZATIONS)
@pytest.mark.parametrize("key", KEYS)
def test_interleaved_calls_are_python_bit_for_bit(variants, key, discretization, jitter, python_updates):
    """Every call of a random interleaving returns, raises and leaves what the Python backend does, bit for bit.

    updates (default, nominal and jittered steps), update + apply, blocks, value, reset with d0, gain and dt
    reassigned, and rejected calls (NaN, overflow, bad dt, pending apply) leaving the state as before; and
    most samples went through C++ (the Python path's samples counted: the declined ones alone).
    """
    robot = variants[key]
    script = _script(robot, 160, jitter, seed=11)
    python, compiled = _observer(robot, discretization, "python"), _observer(robot, discretization, "compiled")
    python.limit = np.full(robot.nv, 0.8 * np.abs(python.estimate(*_log(robot, 160, jitter, 11)[:3])).max())
    python.reset()
    compiled.limit = python.limit.copy()
    assert compiled._stepper is not None and python._stepper is None
    _assert_plays_alike(python, compiled, script, python_updates)


def _assert_plays_alike(reference: Any, stepped: Any, script: list[Call], counts: list[int], state: Any = None) -> None:
    """Each call of ``script`` on ``stepped`` is ``reference``'s (outcome and state), and most ran in C++.

    ``reference`` runs the Python path on every sample; of ``stepped``'s samples fewer than half may
    (``counts``: the ``python_updates`` fixture), and the script must have been rejected somewhere.
    """
    before = counts[0]
    expected = _play(reference, script, state)
    taken_by_python = counts[0] - before
    got = _play(stepped, script, state)
    assert len(got) == len(expected)
    for k, (a, b) in enumerate(zip(got, expected, strict=True)):
        try:
            _assert_same(a, b)
        except AssertionError as error:
            raise AssertionError(f"call {k} of the script ({script[k][0]}) differs: {error}") from None
    by_python = counts[0] - before - taken_by_python  # the stepped observer's samples the Python path took
    updates = sum(name == "update" for name, _ in script)
    assert taken_by_python >= updates and by_python < 0.5 * updates
    assert any(isinstance(x[0], tuple) and x[0][0] is nldob.NonFiniteError for x in expected)  # type: ignore[index]


@pytest.mark.parametrize("discretization", DISCRETIZATIONS)
@pytest.mark.parametrize("key", KEYS)
def test_a_control_loop_runs_in_cpp(variants, key, discretization, python_updates):
    """update(q, v) then apply(tau), every sample, with a limit: the Python backend's estimates, no Python path."""
    robot = variants[key]
    Q, V, TAU, _ = _log(robot, 120, False, seed=3)
    observers = {b: _observer(robot, discretization, b) for b in ("python", "compiled")}
    out: dict[str, list[np.ndarray]] = {}
    for backend, observer in observers.items():
        observer.limit = np.full(robot.nv, 2.0)
        python_updates[0] = 0
        out[backend] = []
        for q, v, tau in zip(Q, V, TAU, strict=True):
            out[backend].append(observer.update(q, v))
            observer.apply(np.clip(tau, -5.0, 5.0))
        assert python_updates[0] == (2 * len(Q) if backend == "python" else 0)  # Python: update(q, v) recurses
    np.testing.assert_array_equal(np.array(out["compiled"]), np.array(out["python"]))
    _assert_same(_state(observers["compiled"]), _state(observers["python"]))


@pytest.mark.parametrize(
    ("viscous", "coulomb"), [(0.0, 0.0), (0.3, 0.0), (0.0, 0.2), (0.3, 0.2)], ids=["none", "viscous", "coulomb", "both"]
)
@pytest.mark.parametrize("discretization", DISCRETIZATIONS)
def test_friction_changed_between_updates_and_zero_velocities(viscous, coulomb, discretization, python_updates):
    """Friction set after construction is the one used, every kind of it; sgn(0) = 0 at resting coordinates.

    The slider and ur5 rest (v = 0, and -0.0) on a third of the samples, so that the Coulomb term's
    ``np.sign`` of a zero velocity enters.
    """
    _assert_friction_changes_alike(
        lambda robot: (_observer(robot, discretization, "python"), _observer(robot, discretization, "compiled")),
        viscous,
        coulomb,
    )
    assert python_updates[0] == 2 * 90  # the Python observers' samples only


def _assert_friction_changes_alike(pair: Any, viscous: float, coulomb: float) -> None:
    """The observers ``pair(robot)`` (reference, stepped) agree on the slider and ur5 whose friction changes.

    90 samples, friction set at sample 30; the robots rest (v = 0, and -0.0) on a third of them.
    """
    for source in ("slider", "ur5"):
        robot = nldob.load_robot(source)
        Q, V, TAU, _ = _log(robot, 90, False, seed=4)
        V[::3] = 0.0
        V[1::9] = -0.0
        observers = pair(robot)
        out: list[list[np.ndarray]] = [[], []]
        for k, (q, v, tau) in enumerate(zip(Q, V, TAU, strict=True)):
            if k == 30:
                robot.set_friction(viscous=viscous, coulomb=coulomb)
            for seen, observer in zip(out, observers, strict=True):
                seen.append(observer.update(q, v, tau))
        np.testing.assert_array_equal(np.array(out[1]), np.array(out[0]))
        assert np.abs(np.array(out[0])).max() > 0.0


def test_the_python_path_runs_where_the_stepper_does_not_apply(robots, python_updates):
    """No stepper for derived velocities, unit blocks, a subclass's own step or Python; the same results.

    The continuous-joint pendulum's (cos, sin) pairs (normalized q, ``pin.interpolate`` midpoints) and the
    derived velocities' matched torques stay in Python, compiled ABA loop or not; their updates still
    equal the Python backend's.
    """
    panda = robots["panda"]
    smallest = nldob.inertia_eigenvalue_range(panda, samples=20)[0]

    def make(robot, backend: Backend, **options) -> nldob.NonlinearDisturbanceObserver:
        return nldob.NonlinearDisturbanceObserver(robot, DT, gain=0.5 * smallest / DT, backend=backend, **options)

    assert make(panda, "compiled")._stepper is not None
    assert make(panda, "python")._stepper is None
    assert make(panda, "compiled", discretization="euler")._stepper is not None
    assert make(panda, "auto", discretization="exact")._stepper is not None  # ExactStepper: test_kernels_exactstep
    assert make(panda, "compiled", velocity="backward_difference")._stepper is None
    pendulum = robots["double_pendulum_continuous"]
    assert make(pendulum, "compiled")._stepper is None

    class Logged(nldob.NonlinearDisturbanceObserver):
        """An observer whose step a subclass changes: the compiled update would skip it."""

        def _step(self, previous, q, v, dt):
            return 2.0 * super()._step(previous, q, v, dt)

    assert Logged(panda, DT, gain=0.5 * smallest / DT, backend="compiled")._stepper is None
    Q, V, TAU, _ = _log(pendulum, 50, True, seed=2)
    python, compiled = make(pendulum, "python"), make(pendulum, "compiled")
    loops = [
        [observer.update(q, v, tau) for q, v, tau in zip(Q, V, TAU, strict=True)] for observer in (python, compiled)
    ]
    np.testing.assert_array_equal(np.array(loops[1]), np.array(loops[0]))
    assert python_updates[0] == 2 * 50


def _rejected(robot: nldob.RobotModel, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> list[tuple[Any, ...]]:
    """Arguments of ``update`` that the Python checks refuse, each with its own error."""
    return [
        (q[:-1], v, tau, None),  # wrong shape
        (q, v, np.full(robot.nv, np.inf), None),  # an infinite torque
        (q, v, tau, 0.0),  # a zero step
        (q, v, tau, "soon"),  # not a number
        (q, None, tau, None),  # no velocity
    ]


def test_rejected_calls_raise_the_python_messages(variants):
    """Bad inputs reach the Python checks: the same error and message on both backends, nothing changed."""
    robot = variants["panda"]
    Q, V, TAU, _ = _log(robot, 3, False, seed=1)
    bad = [*_rejected(robot, Q[1], V[1], TAU[1]), (Q[1], V[1], TAU[1].astype(np.int64), None)]  # ints: converted
    for backend in ("python", "compiled"):
        observer = _observer(robot, "backward_euler", backend)
        with pytest.raises(nldob.InvalidParameterError) as raised:
            observer.apply(TAU[0])  # before any sample
        assert "needs a sample first" in str(raised.value)
        observer.update(Q[0], V[0], TAU[0])
        before = _state(observer)
        outcomes = [_outcome(lambda a=arguments, o=observer: o.update(*a)) for arguments in bad[:-1]]
        _assert_same(_state(observer), before)
        outcomes.append(_outcome(lambda o=observer: o.update(*bad[-1])))
        if backend == "python":
            expected = outcomes
        else:
            _assert_same(outcomes, expected)
    assert all(isinstance(x, tuple) for x in expected[:-1]) and isinstance(expected[-1], np.ndarray)


@pytest.mark.parametrize("on_unstable", ["raise", "warn"])
def test_forward_euler_bound_is_decided_as_in_python(variants, on_unstable, python_updates):
    """Past, near and within the bound: the errors, the one warning and the estimates of the Python backend.

    The gain puts alpha / lambda_min(D) at 2 (the bound) at the log's median sample, so that its samples fall
    on both sides of it and many within 0.1 % of it. C++ takes a step only when a Cholesky of
    D - (alpha/2 + delta) I proves it stable; the others go to ForwardEuler.check (LAPACK's eigenvalues),
    so the decision is Python's on every sample, and most stable samples still run in C++.
    """
    robot = variants["panda"]
    Q, V, TAU, _ = _log(robot, 200, False, seed=8)
    smallest = np.array([np.linalg.eigvalsh(robot.inertia(q))[0] for q in Q])
    gain = 2.0 * float(np.median(smallest)) / DT
    ratios = gain * DT / smallest
    assert (ratios >= 2.0).sum() > 10 and (ratios < 2.0).sum() > 10 and (np.abs(ratios - 2.0) < 1e-3).sum() > 10
    seen = {}
    for backend in ("python", "compiled"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the check at the neutral configuration, at construction
            observer = nldob.NonlinearDisturbanceObserver(
                robot, DT, gain=gain, discretization="euler", backend=backend, on_unstable="warn"
            )
        observer.on_unstable = on_unstable
        python_updates[0] = 0
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            outcomes = [_outcome(lambda a=(q, v, tau), o=observer: o.update(*a)) for q, v, tau in zip(Q, V, TAU)]
        seen[backend] = (outcomes, [str(w.message) for w in caught], _state(observer), python_updates[0])
    _assert_same(list(seen["compiled"][:3]), list(seen["python"][:3]))
    outcomes, messages = seen["python"][:2]
    if on_unstable == "raise":
        assert sum(isinstance(x, tuple) and x[0] is nldob.StabilityError for x in outcomes) > 10
    else:  # the steps go on: C++ takes every stable one (the closest 1e-6 from the bound), Python the others
        assert len(messages) == 1 and "unstable" in messages[0]
        assert seen["compiled"][3] == (ratios[:-1] >= 2.0).sum()
    assert seen["python"][3] == len(Q) and seen["compiled"][3] < len(Q)
