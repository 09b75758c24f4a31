"""The compiled per-sample ``update`` of the exact NDOB (``nldob_kernels.ExactStepper``): the compiled backend's bits.

``kernels/src/exact.cpp``'s ExactStepper takes a sample of an NDOB with ``discretization="exact"`` in one C++
call on the observer's own state (``kernels/src/stepper.hpp``, the machinery the other steppers share) and
declines, changing nothing, whenever the Python path has more to do. Its step is ``ExactKernel::step`` of
the very object the observer's kernel holds (``Exact.kernel``), the function the compiled backend's block
run and its Python-path ``update`` call, so the reference here is the *compiled* backend with the stepper
switched off (``_stepper = None``): every comparison is exact (``assert_array_equal``), returned values,
errors and the state left behind alike. (Against the Python backend the compiled step differs in the last
bits, Eigen's eigensolver not being LAPACK's: ``tests/test_kernels_exact.py`` bounds that.) Each test also
counts the samples the Python path took (``Observer.update`` runs only when the stepper declines), so that
a stepper declining everything cannot pass for an equal one.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest
import test_kernels_update
from _backends import needs_compiled
from test_kernels import DT, _log, _observer
from test_kernels_update import (
    _assert_friction_changes_alike,
    _assert_plays_alike,
    _assert_same,
    _outcome,
    _rejected,
    _script,
    _state,
)

import nldob

pytestmark = needs_compiled

#: test_kernels_update's fixtures: its robots (``variants``) and its counter of Python-path samples.
variants, python_updates = test_kernels_update.variants, test_kernels_update.python_updates

#: The robots of the bit-for-bit tests (``variants``): URDF friction; a locked joint and friction; a payload.
KEYS = ["slider", "ur5", "panda"]


def _pair(robot: nldob.RobotModel) -> tuple[Any, Any]:
    """(reference, stepped): two compiled exact NDOBs (alpha / lambda_min 0.5), the first with its stepper off."""
    made = [_observer(robot, "exact", "compiled") for _ in range(2)]
    assert made[1]._stepper is not None and type(made[1]._stepper).__name__ == "ExactStepper"
    made[0]._stepper = None
    return made[0], made[1]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy's, of the overflowing calls the Python path rejects
@pytest.mark.parametrize("jitter", [False, True])
@pytest.mark.parametrize("key", KEYS)
def test_interleaved_calls_are_the_python_path_bit_for_bit(variants, key, jitter, python_updates):
    """Every call of a random interleaving returns, raises and leaves what the Python path does, bit for bit.

    updates (default, nominal and jittered steps), update + apply, blocks, value, reset with d0, gain and
    dt reassigned, and rejected calls (NaN, overflow, bad dt, pending apply, other input types) leaving the
    state as before; and most samples went through C++ (the Python path's samples counted: the declined ones).
    """
    robot = variants[key]
    script = _script(robot, 160, jitter, seed=13)
    reference, stepped = _pair(robot)
    reference.limit = np.full(robot.nv, 0.8 * np.abs(reference.estimate(*_log(robot, 160, jitter, 13)[:3])).max())
    reference.reset()
    stepped.limit = reference.limit.copy()
    _assert_plays_alike(reference, stepped, script, python_updates)


@pytest.mark.parametrize("jitter", [False, True])
@pytest.mark.parametrize("key", KEYS)
def test_updates_in_cpp_equal_estimate_and_blocks(variants, key, jitter, python_updates):
    """C++ updates of a whole log (the steps of its times) are estimate's rows and update_block's, bit for bit.

    No sample takes the Python path; the estimates move (not a stepper returning its initial state).
    """
    robot = variants[key]
    Q, V, TAU, t = _log(robot, 120, jitter, seed=5)
    steps = np.diff(t, prepend=t[0] - DT)
    _, stepped = _pair(robot)
    batch = stepped.estimate(Q, V, TAU, t if jitter else None)
    stepped.reset()
    updates = [stepped.update(q, v, tau, float(dt)) for q, v, tau, dt in zip(Q, V, TAU, steps, strict=True)]
    assert python_updates[0] == 0
    np.testing.assert_array_equal(np.array(updates), batch)
    assert np.abs(np.diff(batch, axis=0)).max() > 0.0
    after_updates = _state(stepped)
    stepped.reset()
    rows = [slice(a, a + 7) for a in range(0, 120, 7)]
    blocks = [stepped.update_block(Q[r], V[r], TAU[r], steps[r]) for r in rows]
    np.testing.assert_array_equal(np.concatenate(blocks), batch)
    _assert_same(_state(stepped), after_updates)


@pytest.mark.parametrize("key", KEYS)
def test_a_control_loop_runs_in_cpp(variants, key, python_updates):
    """update(q, v) then apply(tau), every sample, with a limit: the Python path's estimates, no Python path."""
    robot = variants[key]
    Q, V, TAU, _ = _log(robot, 120, False, seed=3)
    out: dict[str, list[np.ndarray]] = {}
    states = {}
    for name, observer in zip(("reference", "stepped"), _pair(robot), strict=True):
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
def test_friction_changed_between_updates_and_zero_velocities(viscous, coulomb, python_updates):
    """Friction set mid-stream is the one used, every kind of it; sgn(0) = 0 at resting coordinates."""
    _assert_friction_changes_alike(_pair, viscous, coulomb)
    assert python_updates[0] == 2 * 90  # the reference observers' samples only


def test_the_python_path_runs_where_the_stepper_does_not_apply(robots, python_updates):
    """No exact stepper for derived velocities, unit blocks, a subclass's own step or Python; the same results."""
    panda = robots["panda"]

    def make(robot, backend, **options) -> nldob.NonlinearDisturbanceObserver:
        return nldob.NonlinearDisturbanceObserver(
            robot, DT, gain=5.0, discretization="exact", backend=backend, **options
        )

    assert make(panda, "compiled")._stepper is not None
    assert make(panda, "python")._stepper is None
    assert make(panda, "compiled", velocity="backward_difference")._stepper is None
    pendulum = robots["double_pendulum_continuous"]
    assert make(pendulum, "compiled")._stepper is None

    class Doubled(nldob.NonlinearDisturbanceObserver):
        """An observer whose step a subclass changes: the compiled update would skip it."""

        def _step(self, previous, q, v, dt):
            return 2.0 * super()._step(previous, q, v, dt)

    assert Doubled(panda, DT, gain=5.0, discretization="exact", backend="compiled")._stepper is None
    Q, V, TAU, _ = _log(pendulum, 50, True, seed=2)
    loops = [
        [observer.update(q, v, tau) for q, v, tau in zip(Q, V, TAU, strict=True)]
        for observer in (make(pendulum, "compiled"), make(pendulum, "compiled"))
    ]
    np.testing.assert_array_equal(np.array(loops[1]), np.array(loops[0]))
    assert python_updates[0] == 2 * 50


def test_the_stepper_takes_only_an_exact_kernel_with_its_compiled_step(variants):
    """ExactStepper refuses a kernel without a compiled Exact, and a robot with unit blocks, with one-line errors."""
    from nldob.observers import backends

    compiled = backends.resolve("compiled")
    assert compiled is not None
    robot = variants["panda"]
    python = nldob.NonlinearDisturbanceObserver(robot, DT, gain=5.0, discretization="exact", backend="python")
    with pytest.raises(TypeError, match=r"kernel\.kernel is not an nldob_kernels\.Exact"):
        compiled.ExactStepper(python._kernel, robot, python._kernel.model, 1e-9)
    pendulum = nldob.load_robot("double_pendulum_continuous")
    observer = nldob.NonlinearDisturbanceObserver(pendulum, DT, gain=5.0, discretization="exact", backend="compiled")
    with pytest.raises(ValueError, match="unit blocks"):
        compiled.ExactStepper(observer._kernel, pendulum, observer._kernel.model, 1e-9)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy's, of the overflowing calls the Python path rejects
def test_rejected_calls_raise_the_python_messages(variants):
    """Bad inputs reach the Python checks: the same error and message with and without the stepper, nothing changed.

    Besides the checks' refusals: a sample 0 and a step whose terms overflow (NonFiniteError naming the
    inputs) and integer torques, which the Python checks convert (a result, the same one).
    """
    robot = variants["panda"]
    Q, V, TAU, _ = _log(robot, 3, False, seed=1)
    bad = [
        *_rejected(robot, Q[1], V[1], TAU[1]),
        (Q[1], np.full(robot.nv, 1e300), TAU[1], None),  # overflowing terms
        (Q[1], V[1], TAU[1].astype(np.int64), None),  # integers: converted by the Python checks
    ]
    expected: list[object] = []
    for k, observer in enumerate(_pair(robot)):
        with pytest.raises(nldob.InvalidParameterError) as raised:
            observer.apply(TAU[0])  # before any sample
        assert "needs a sample first" in str(raised.value)
        observer.update(Q[0], V[0], TAU[0])
        before = _state(observer)
        outcomes = [_outcome(lambda a=arguments, o=observer: o.update(*a)) for arguments in bad[:-1]]
        _assert_same(_state(observer), before)
        outcomes.append(_outcome(lambda o=observer: o.update(*bad[-1])))
        if k == 0:
            expected = outcomes
        else:
            _assert_same(outcomes, expected)
    assert all(isinstance(x, tuple) for x in expected[:-1]) and isinstance(expected[-1], np.ndarray)
    assert expected[-2][0] is nldob.NonFiniteError  # type: ignore[index]


def _near_bound(robot: nldob.RobotModel, samples: int, seed: int, tightest: float = 1e-12) -> tuple[Any, ...]:
    """A log, a gain and steps putting the ratio alpha / lambda_min(D) of each row's step at 2 (1 + eps).

    ``row_steps[k]``: the step of a check at row k (lambda_min by LAPACK's eigvalsh of D(q_k)); ``steps``:
    the observer's (the step into row k + 1 is checked at row k). |eps| is log-uniform from ``tightest`` to
    1e-2, negative (stable) on 80 % of the rows: many rows within any tolerance of the bound, on both sides.
    """
    Q, V, TAU, _ = _log(robot, samples, False, seed)
    rng = np.random.default_rng(seed)
    smallest = np.array([np.linalg.eigvalsh(robot.inertia(q))[0] for q in Q])
    gain = 2.0 * float(np.median(smallest)) / DT
    eps = 10.0 ** rng.uniform(np.log10(tightest), -2.0, samples) * np.where(rng.random(samples) < 0.8, -1.0, 1.0)
    row_steps = 2.0 * smallest * (1.0 + eps) / gain
    steps = np.concatenate(([DT], row_steps[:-1]))
    return Q, V, TAU, steps, row_steps, gain, smallest


@pytest.mark.parametrize("key", KEYS)
def test_forward_unproven_leaves_exactly_the_rows_near_or_past_the_bound(variants, key):
    """forward_unproven: every row LAPACK puts at a ratio of 2 or more, and otherwise only rows within 1e-9 of 2.

    The first half is the proof's soundness (a Cholesky of D - (alpha/2 + delta) I that succeeds means
    eigvalsh's ratio is below 2: no row C++ passes would have raised); the second that its margin delta
    = 64 (nv + 1) eps tr(D) is small (a ratio 1e-9 from 2 is far more than the margin on these robots).
    """
    from nldob.observers import backends

    compiled = backends.resolve("compiled")
    assert compiled is not None
    robot = variants[key]
    Q, _, _, _, steps, gain, smallest = _near_bound(robot, 200, seed=8)
    ratios = gain * steps / smallest
    assert (ratios >= 2.0).sum() > 10 and (ratios < 2.0).sum() > 10 and (np.abs(ratios - 2.0) < 1e-9).sum() > 10
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the check at the neutral configuration, at construction
        observer = nldob.NonlinearDisturbanceObserver(
            robot, DT, gain=gain, discretization="euler", backend="compiled", on_unstable="warn"
        )
    kernel: Any = observer._kernel
    rows = compiled.forward_unproven(kernel.model, kernel.data, Q, gain * steps)
    assert rows == sorted(rows)
    assert set(np.flatnonzero(ratios >= 2.0).tolist()) <= set(rows)
    assert (ratios[rows] > 2.0 - 1e-9).all()
    with pytest.raises(ValueError, match="alpha must hold"):
        compiled.forward_unproven(kernel.model, kernel.data, Q, gain * steps[:-1])
    with pytest.raises(ValueError, match="Q must hold"):
        compiled.forward_unproven(kernel.model, kernel.data, Q[:, :-1], gain * steps)


@pytest.mark.parametrize("on_unstable", ["raise", "warn"])
@pytest.mark.parametrize("key", KEYS)
def test_forward_euler_block_bound_is_decided_as_in_python(variants, key, on_unstable, monkeypatch):
    """Blocks near the bound (estimate, update_block): Python's errors, warnings (and where), results and state.

    Bit for bit against the Python backend (forward Euler's compiled block loop is its bits). C++ proves the
    rows it can and LAPACK's eigvalsh sees only the others: the rows handed to it are counted, all of a block
    whose Cholesky fails in Python, the few near or past the bound with the kernels. (Steps within SAME_STEP
    of DT would be DT: ratios of the slider exactly 2, so the relative margins here start above it.)
    """
    from nldob.observers import ndob_steps

    robot = variants[key]
    Q, V, TAU, steps, _, gain, _ = _near_bound(robot, 200, seed=8, tightest=1e-5)  # above SAME_STEP: not DT
    first_unstable = ndob_steps.ForwardEuler._first_unstable
    examined = [0]

    def counted(self, Q, steps, D):
        examined[0] += len(Q)
        return first_unstable(self, Q, steps, D)

    monkeypatch.setattr(ndob_steps.ForwardEuler, "_first_unstable", counted)
    seen = {}
    for backend in ("python", "compiled"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the check at the neutral configuration, at construction
            observer = nldob.NonlinearDisturbanceObserver(
                robot, DT, gain=gain, discretization="euler", backend=backend, on_unstable="warn"
            )
        observer.on_unstable = on_unstable
        examined[0] = 0
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            outcomes = [_outcome(lambda o=observer: o.estimate(Q, V, TAU, np.cumsum(steps)))]
            observer.reset()
            outcomes += [
                _outcome(lambda r=slice(a, a + 9), o=observer: o.update_block(Q[r], V[r], TAU[r], steps[r]))
                for a in range(0, 200, 9)
            ]
        seen[backend] = (
            outcomes,
            [(str(w.message), w.filename, w.lineno) for w in caught],
            _state(observer),
            examined[0],
        )
    _assert_same(list(seen["compiled"][:3]), list(seen["python"][:3]))
    outcomes, messages = seen["python"][:2]
    if on_unstable == "raise":
        assert outcomes[0][0] is nldob.StabilityError
        assert sum(isinstance(x, tuple) and x[0] is nldob.StabilityError for x in outcomes[1:]) > 5
    else:
        assert len(messages) == 2 and all("unstable" in m[0] for m in messages)  # estimate's, and the blocks' one
        assert isinstance(outcomes[0], np.ndarray)
    assert seen["compiled"][3] < 0.5 * seen["python"][3]
