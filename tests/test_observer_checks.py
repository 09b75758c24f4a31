"""The observers' input checks (nldob.observers.base), for every observer and discretization.

Every bad parameter or sample raises the library's error naming it, and a rejected
sample changes nothing; property-based (hypothesis) for any robot and value.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _observers import OBSERVERS, make, simulated_logs
from _strategies import FAST, any_robot, bad_positive, non_finite, not_numbers, seeds, state
from hypothesis import assume, given
from hypothesis import strategies as st

import nldob
from nldob.exceptions import DimensionError, InvalidParameterError, NldobError, NonFiniteError, StabilityError


@pytest.fixture(scope="module")
def logs(robots):
    """A short log per robot (tests/_observers.py)."""
    return simulated_logs(robots)


# ------------------------------------------------------------------ errors
def test_parameter_errors(robots):
    """Gains and steps must be positive and finite; names must be known; unknown keywords are TypeErrors."""
    slider = robots["slider"]
    for bad in (0.0, -1.0, math.nan, math.inf, "x"):
        with pytest.raises(InvalidParameterError, match="gain"):
            nldob.NonlinearDisturbanceObserver(slider, gain=bad)  # type: ignore[arg-type]
        with pytest.raises(InvalidParameterError, match="dt"):
            nldob.NonlinearDisturbanceObserver(slider, gain=1.0, dt=bad)  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="gain"):
        nldob.MomentumObserver(slider, gain=[-1.0])
    with pytest.raises(DimensionError, match=r"gain has shape \(2,\)"):
        nldob.MomentumObserver(slider, gain=[1.0, 2.0])
    with pytest.raises(InvalidParameterError, match="'rk4' is not one of"):
        nldob.NonlinearDisturbanceObserver(slider, gain=1.0, discretization="rk4")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="limit"):
        nldob.NonlinearDisturbanceObserver(slider, gain=1.0, limit=0.0)
    with pytest.raises(TypeError):
        nldob.NonlinearDisturbanceObserver(slider, gain=1.0, damping=2.0)  # type: ignore[call-arg]
    with pytest.raises(TypeError, match="RobotModel"):
        nldob.NonlinearDisturbanceObserver("slider", gain=1.0)  # type: ignore[arg-type]
    with pytest.raises(StabilityError, match="gain \\* dt = 3"):
        nldob.MomentumObserver(slider, gain=3000.0, discretization="euler")


def test_input_errors_name_the_argument(robots):
    """Wrong shapes and NaN in update/estimate raise with the argument, its shape and the position."""
    ur5 = robots["ur5"]
    observer = nldob.NonlinearDisturbanceObserver(ur5, gain=10.0)
    q, v = np.zeros(6), np.zeros(6)
    with pytest.raises(DimensionError, match=r"tau has shape \(7,\), expected \(6,\)"):
        observer.update(q, v, np.zeros(7))
    with pytest.raises(NonFiniteError, match=r"v\[3\] is nan"):
        observer.update(q, [0, 0, 0, np.nan, 0, 0], np.zeros(6))
    with pytest.raises(DimensionError, match=r"Q has shape \(10, 7\), expected \(N, 6\)"):
        observer.estimate(np.zeros((10, 7)), np.zeros((10, 6)), np.zeros((10, 6)))
    with pytest.raises(DimensionError, match="TAU has 9 rows, expected 10"):
        observer.estimate(np.zeros((10, 6)), np.zeros((10, 6)), np.zeros((9, 6)))
    with pytest.raises(NonFiniteError, match=r"TAU\[4, 2\] is inf"):
        tau = np.zeros((10, 6))
        tau[4, 2] = np.inf
        observer.estimate(np.zeros((10, 6)), np.zeros((10, 6)), tau)
    with pytest.raises(InvalidParameterError, match="dt"):
        observer.update(q, v, v, dt=-1e-3)


def test_apply_errors(robots):
    """A missing apply, an apply before any sample, and a wrong torque raise the library's errors."""
    slider = robots["slider"]
    observer = nldob.NonlinearDisturbanceObserver(slider, gain=80.0)
    with pytest.raises(InvalidParameterError, match="needs a sample first"):
        observer.apply([0.0])
    observer.update([0.0], [0.0])
    with pytest.raises(DimensionError, match=r"tau has shape \(2,\)"):
        observer.apply([0.0, 1.0])
    with pytest.raises(InvalidParameterError, match="call apply"):
        observer.update([0.0], [0.0])
    observer.apply([0.5])
    observer.update([0.0], [0.0], [0.0])
    observer.reset()
    observer.update(np.zeros(1), np.zeros(1))
    observer.reset()  # a reset forgets the pending torque
    observer.update(np.zeros(1), np.zeros(1), np.zeros(1))


# ------------------------------------------------------- checks stay in place
@pytest.mark.slow
@pytest.mark.parametrize("name", ["panda", "solo12_floating"])
@pytest.mark.parametrize("argument", [0, 1, 2])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input_raises_and_changes_nothing(robots, logs, name, argument, bad):
    """A NaN or infinity in q, v or tau raises NonFiniteError at any sample and leaves the state as it was."""
    robot, log = robots[name], logs[name]
    for kind, discretization in OBSERVERS:
        obs = make(kind, discretization, robot)
        expected = obs.estimate(log.q[:4], log.v[:4], log.tau[:4])
        obs.reset()
        for k in range(4):
            sample = [log.q[k].copy(), log.v[k].copy(), log.tau[k].copy()]
            sample[argument][-1] = bad  # the last entry: a coordinate, not a quaternion's
            with pytest.raises(nldob.NonFiniteError):
                obs.update(*sample)
            np.testing.assert_array_equal(obs.update(log.q[k], log.v[k], log.tau[k]), expected[k])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["panda", "solo12_floating"])
def test_bad_shapes_types_and_quaternions(robots, logs, name):
    """Wrong shapes raise DimensionError; lists, ints and float32 are accepted; a non-unit quaternion is refused."""
    robot, log = robots[name], logs[name]
    Q, V, TAU = log.q[:3], log.v[:3], log.tau[:3]
    for kind, discretization in OBSERVERS:
        obs = make(kind, discretization, robot)
        expected = obs.estimate(Q, V, TAU)
        obs.reset()
        obs.update(Q[0], V[0], TAU[0])
        for sample in (
            (Q[1][:-1], V[1], TAU[1]),
            (Q[1], V[1][:-1], TAU[1]),
            (Q[1], V[1], np.append(TAU[1], 0.0)),
            (Q[1], V[1].reshape(1, -1), TAU[1]),
            (Q[1], V[1], "tau"),
        ):
            with pytest.raises(nldob.DimensionError):
                obs.update(*sample)
        if robot.floating_base:
            off = Q[1].copy()
            off[3:7] *= 1.1
            with pytest.raises(nldob.DimensionError):
                obs.update(off, V[1], TAU[1])
        np.testing.assert_array_equal(obs.update(list(Q[1]), list(V[1]), list(TAU[1])), expected[1])
        got = obs.update(Q[2].astype(np.float32), V[2].astype(np.float32), TAU[2].astype(np.float32))
        assert got.dtype == np.float64 and got.shape == (robot.nv,)


@pytest.mark.filterwarnings("ignore:overflow encountered in dot:RuntimeWarning")  # the squares overflow, as said
def test_huge_finite_inputs_are_not_mistaken_for_non_finite(robots, logs):
    """Values whose sum or squares overflow (1e200, 1e308) are finite: the cheap test defers to the full check."""
    robot, log = robots["ur5"], logs["ur5"]
    for kind, discretization in OBSERVERS:
        obs = make(kind, discretization, robot)
        obs.update(log.q[0], log.v[0], log.tau[0])
        obs.update(log.q[1], log.v[1], np.full(robot.nv, 1e200))  # no error
        obs.update(log.q[2], log.v[2], np.full(robot.nv, 1e308))  # no error


def test_estimate_checks_its_log(robots, logs):
    """A NaN anywhere in the log raises NonFiniteError naming the row; a bad quaternion names the row too."""
    robot, log = robots["solo12_floating"], logs["solo12_floating"]
    Q, V, TAU = log.q[:5], log.v[:5], log.tau[:5]
    for kind, discretization in OBSERVERS:
        obs = make(kind, discretization, robot)
        bad = V.copy()
        bad[3, 2] = np.nan
        with pytest.raises(nldob.NonFiniteError, match=r"V\[3, 2\]"):
            obs.estimate(Q, bad, TAU)
        off = Q.copy()
        off[2, 3:7] *= 1.1
        with pytest.raises(nldob.DimensionError, match=r"Q\[2\]"):
            obs.estimate(off, V, TAU)


# ------------------------------------------------- any input (hypothesis)
observer_classes = st.sampled_from((nldob.NonlinearDisturbanceObserver, nldob.MomentumObserver))


@FAST
@given(any_robot, observer_classes, bad_positive, st.sampled_from(("gain", "dt")))
def test_observer_bad_gain_or_dt(robot, cls, value, which):
    """A gain or dt that is not a positive finite number raises the library's error."""
    kwargs = {"gain": 10.0, "dt": 1e-3, which: value}
    with pytest.raises(NldobError):
        cls(robot, **kwargs)


@FAST
@given(any_robot, observer_classes, st.text(max_size=12))
def test_observer_bad_discretization(robot, cls, name):
    """An unknown discretization name raises InvalidParameterError."""
    if name in ("backward_euler", "exact", "euler"):
        return
    with pytest.raises(InvalidParameterError):
        cls(robot, gain=10.0, discretization=name)


@pytest.mark.parametrize("cls", [nldob.NonlinearDisturbanceObserver, nldob.MomentumObserver])
def test_observer_robot_must_be_a_model(cls):
    """The robot argument must be a RobotModel (TypeError by design, it is an object argument)."""
    with pytest.raises(TypeError, match="RobotModel"):
        cls("ur5", gain=10.0)


@FAST
@given(st.data(), any_robot, observer_classes, seeds)
def test_update_bad_input_keeps_state(data, robot, cls, seed):
    """A rejected update raises the library's error and leaves the state as if it never happened."""
    q, v, tau = state(robot, seed)
    reference, probe = cls(robot, gain=20.0), cls(robot, gain=20.0)
    for obs in (reference, probe):
        obs.update(q, v, tau)
    argument = data.draw(st.sampled_from(("q", "v", "tau", "dt")))
    bad = data.draw(st.one_of(not_numbers, non_finite, st.just(np.zeros(robot.nq + 3)), st.just(-1e-3)))
    assume(not (bad is None and argument in ("tau", "dt")))  # no tau (apply() follows) and no dt are valid
    arguments = {"q": q, "v": v, "tau": tau, "dt": None, argument: bad}
    with pytest.raises(NldobError):
        probe.update(arguments["q"], arguments["v"], arguments["tau"], dt=arguments["dt"])
    q2, v2, tau2 = state(robot, seed + 1)
    np.testing.assert_array_equal(probe.update(q2, v2, tau2), reference.update(q2, v2, tau2))


@FAST
@given(any_robot, observer_classes, seeds, st.integers(1, 30))
def test_estimate_good_input_shape_and_finite(robot, cls, seed, n):
    """``estimate`` returns (N, nv) finite values for any finite log; update returns (nv,)."""
    rng = np.random.default_rng(seed)
    Q = np.array([robot.random_configuration(rng) for _ in range(n)])
    V, TAU = rng.uniform(-3, 3, (n, robot.nv)), rng.uniform(-50, 50, (n, robot.nv))
    obs = cls(robot, gain=50.0)
    out = obs.estimate(Q, V, TAU)
    assert out.shape == (n, robot.nv) and np.isfinite(out).all()
    assert obs.update(Q[0], V[0], TAU[0]).shape == (robot.nv,)


@FAST
@given(st.data(), any_robot, observer_classes)
def test_estimate_bad_logs(data, robot, cls):
    """Mismatched row counts, wrong widths, NaN rows or non-increasing times raise the library's error."""
    n = 5
    Q = np.array([robot.neutral()] * n)
    V, TAU = np.zeros((n, robot.nv)), np.zeros((n, robot.nv))
    case = data.draw(st.sampled_from(("rows", "width", "nan", "time", "time_shape", "type")))
    t = None
    if case == "rows":
        V = np.zeros((n + 1, robot.nv))
    elif case == "width":
        TAU = np.zeros((n, robot.nv + 1))
    elif case == "nan":
        V[data.draw(st.integers(0, n - 1)), 0] = data.draw(non_finite)
    elif case == "time":
        t = np.array([0.0, 1e-3, 1e-3, 2e-3, 3e-3])
    elif case == "time_shape":
        t = np.zeros((n, 1))
    else:
        Q = data.draw(not_numbers)
    with pytest.raises(NldobError):
        cls(robot, gain=10.0).estimate(Q, V, TAU, t=t)


@FAST
@given(any_robot, observer_classes, st.one_of(not_numbers, st.just(np.zeros(7)), st.just([math.nan])))
def test_reset_bad_input(robot, cls, value):
    """``reset`` refuses a d0, q or v that does not fit the robot (None means "not given")."""
    if value is None:
        return
    obs = cls(robot, gain=10.0)
    for key in ("d0", "q", "v"):
        with pytest.raises(NldobError):
            obs.reset(**{key: value})


def test_times_must_increase(robots, logs):
    """estimate(..., t=t) refuses sample times that do not increase strictly, naming the sample."""
    robot, log = robots["ur5"], logs["ur5"]
    for kind, discretization in OBSERVERS:
        with pytest.raises(InvalidParameterError, match=r"t must increase strictly: t\[2\]"):
            make(kind, discretization, robot).estimate(log.q[:3], log.v[:3], log.tau[:3], t=[0.0, 0.001, 0.001])
