"""Robustness of the core's public functions (property-based, with hypothesis).

Properties checked for ``load_robot``, every ``RobotModel`` method, both observers'
``update``/``estimate``/``reset``, ``gain_for_bandwidth``, ``simulate`` and ``nldob.metrics``:

- good input of any valid form gives finite output of the documented shape;
- bad input (wrong shapes, NaN/inf, wrong types, non-positive gains or steps, bad names)
  raises an ``nldob.exceptions`` error, never a crash, a NaN or a wrong shape. The one
  exception by design: an argument that must be an *object* (the robot, a controller
  function) raises ``TypeError``, as Python does for a wrong argument type;
- a failed ``update`` leaves the observer's state untouched;
- a long run (10^6 updates) stays finite and bounded, with no drift, when nothing pushes;
- results are bit-for-bit deterministic; observers on one model share no state.

Hypothesis runs derandomized (fixed examples, reproducible in CI) with few examples per
property, so the file runs in about half a minute, most of it the 10^6-update run.
"""

from __future__ import annotations

import math
import warnings
from functools import cache

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import nldob
from nldob import metrics
from nldob.exceptions import DimensionError, InvalidParameterError, NldobError, NonFiniteError, UnknownRobotError

ROBOTS = (("slider", False), ("ur5", False), ("double_pendulum_continuous", False), ("solo12", True))
FAST = settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


@cache
def robot_of(index: int) -> nldob.RobotModel:
    name, floating = ROBOTS[index]
    return nldob.load_robot(name, floating_base=floating)


robots = st.integers(0, len(ROBOTS) - 1).map(robot_of)
seeds = st.integers(0, 2**32 - 1)
bounded = st.floats(-100.0, 100.0, allow_nan=False)
non_finite = st.sampled_from([math.nan, math.inf, -math.inf])
#: Values that are not an array of real numbers.
not_numbers = st.one_of(
    st.text(min_size=1, max_size=5),
    st.just(None),
    st.just({"a": 1}),
    st.just(object()),
    st.just([1.0, "x"]),
    st.just([[1.0], [1.0, 2.0]]),
    st.just(np.array([1j, 2.0])),
)


def state(robot: nldob.RobotModel, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return robot.random_configuration(rng), rng.uniform(-3, 3, robot.nv), rng.uniform(-50, 50, robot.nv)


def wrong_shape(draw: st.DrawFn, good: tuple[int, ...]) -> tuple[int, ...]:
    shape = draw(st.lists(st.integers(0, 8), min_size=0, max_size=3).map(tuple))
    return shape if shape != good else (*good, 1)


METHODS_Q = ("inertia", "gravity", "joint_angles")
METHODS_QV = ("nonlinear_effects", "coriolis", "coriolis_matrix")
METHODS_V = ("friction", "velocity")


def call(robot: nldob.RobotModel, method: str, q, v, tau):
    if method in METHODS_Q:
        return getattr(robot, method)(q)
    if method in METHODS_QV:
        return getattr(robot, method)(q, v)
    if method in METHODS_V:
        return getattr(robot, method)(v)
    if method == "forward_dynamics":
        return robot.forward_dynamics(q, v, tau, d=tau)
    if method == "inverse_dynamics":
        return robot.inverse_dynamics(q, v, tau)
    if method == "configuration":
        return robot.configuration(q)
    raise AssertionError(method)


ALL_METHODS = (*METHODS_Q, *METHODS_QV, *METHODS_V, "forward_dynamics", "inverse_dynamics", "configuration")
#: The arguments each method reads.
USES = {
    **dict.fromkeys((*METHODS_Q, "configuration"), ("q",)),
    **dict.fromkeys(METHODS_QV, ("q", "v")),
    **dict.fromkeys(METHODS_V, ("v",)),
    "forward_dynamics": ("q", "v", "tau"),
    "inverse_dynamics": ("q", "v", "tau"),
}


# ------------------------------------------------------------------ load_robot
@FAST
@given(st.text(max_size=20))
def test_load_robot_bad_names(name):
    """An unknown name or missing path raises UnknownRobotError or RobotFileError, nothing else."""
    if name in ("slider", *nldob.example_robot_names()):
        return
    with pytest.raises((UnknownRobotError, nldob.RobotFileError)):
        nldob.load_robot(name)


@FAST
@given(st.one_of(st.integers(), st.floats(), st.none(), st.lists(st.text(), max_size=2)))
def test_load_robot_wrong_types(source):
    """A source that is neither a string nor a path raises UnknownRobotError."""
    with pytest.raises(UnknownRobotError):
        nldob.load_robot(source)


@pytest.mark.parametrize("flag", ["yes", 1, None, 0.0])
def test_load_robot_floating_base_must_be_bool(flag):
    """floating_base accepts only True or False."""
    with pytest.raises(InvalidParameterError):
        nldob.load_robot("slider", floating_base=flag)


def test_load_robot_bad_files(tmp_path):
    """A malformed or movable-joint-free URDF raises RobotFileError."""
    garbage = tmp_path / "garbage.urdf"
    garbage.write_text("this is not xml")
    fixed = tmp_path / "fixed.urdf"
    fixed.write_text(
        '<robot name="r"><link name="a"/><link name="b"/>'
        '<joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint></robot>'
    )
    for path in (garbage, fixed):
        with pytest.raises(nldob.RobotFileError):
            nldob.load_robot(path)


# -------------------------------------------------------------- RobotModel
@FAST
@given(robots, seeds)
def test_model_methods_good_input(robot, seed):
    """Every method returns finite values of the documented shape; D is symmetric positive definite."""
    q, v, tau = state(robot, seed)
    for method in ALL_METHODS:
        if method == "joint_angles" and not robot.accepts_joint_angles:
            continue
        out = call(robot, method, q, v, tau)
        expected = {
            "inertia": (robot.nv, robot.nv),
            "coriolis_matrix": (robot.nv, robot.nv),
            "configuration": (robot.nq,),
        }
        assert out.shape == expected.get(method, (robot.nv,)), method
        assert np.isfinite(out).all(), method
    D = robot.inertia(q)
    np.testing.assert_array_equal(D, D.T)
    assert np.linalg.eigvalsh(D)[0] > 0


@FAST
@given(st.data(), robots, st.sampled_from(ALL_METHODS), st.sampled_from(("q", "v", "tau")))
def test_model_methods_wrong_shapes(data, robot, method, argument):
    """A q, v or tau of the wrong shape raises DimensionError."""
    q, v, tau = state(robot, 0)
    good = {"q": q, "v": v, "tau": tau}
    if argument not in USES[method]:
        return
    accepted = {(robot.nq,)} | ({(robot.nv,)} if argument == "q" and robot.accepts_joint_angles else set())
    shape = data.draw(st.lists(st.integers(0, 8), max_size=3).map(tuple).filter(lambda s: s not in accepted))
    good[argument] = np.zeros(shape) if argument == "q" else np.ones(shape)
    if argument != "q" and shape == (robot.nv,):
        return
    with pytest.raises(DimensionError):
        call(robot, method, good["q"], good["v"], good["tau"])


@FAST
@given(robots, st.sampled_from(ALL_METHODS), st.sampled_from(("q", "v", "tau")), non_finite, st.integers(0, 100))
def test_model_methods_non_finite(robot, method, argument, bad, position):
    """NaN or infinity anywhere in q, v or tau raises NonFiniteError."""
    q, v, tau = state(robot, 1)
    good = {"q": q.copy(), "v": v.copy(), "tau": tau.copy()}
    if argument not in USES[method]:
        return
    good[argument][position % good[argument].size] = bad
    with pytest.raises(NonFiniteError):
        call(robot, method, good["q"], good["v"], good["tau"])


@FAST
@given(robots, st.sampled_from(ALL_METHODS), st.sampled_from(("q", "v", "tau")), not_numbers)
def test_model_methods_wrong_types(robot, method, argument, value):
    """Text, None, mappings, objects, ragged or complex arrays in q, v or tau raise DimensionError."""
    if argument not in USES[method]:
        return
    q, v, tau = state(robot, 2)
    arguments = {"q": q, "v": v, "tau": tau, argument: value}
    with pytest.raises(DimensionError):
        call(robot, method, arguments["q"], arguments["v"], arguments["tau"])


@FAST
@given(robots, st.one_of(st.floats(max_value=-1e-9), non_finite, st.text(min_size=1, max_size=3), st.just([1.0] * 7)))
def test_set_friction_bad_values(robot, value):
    """Negative, non-finite, non-numeric or wrongly sized friction raises the library's error; old values kept."""
    before = robot.viscous
    with pytest.raises(NldobError):
        robot.set_friction(viscous=value)
    np.testing.assert_array_equal(robot.viscous, before)


def test_set_friction_bad_joint_and_value():
    """A joint the robot does not have raises UnknownRobotError; a non-numeric mapped value DimensionError."""
    robot = nldob.load_robot("ur5")
    with pytest.raises(UnknownRobotError):
        robot.set_friction(coulomb={"no_such_joint": 1.0})
    with pytest.raises(DimensionError):
        robot.set_friction(coulomb={"elbow_joint": "high"})


@FAST
@given(robots, seeds)
def test_joint_angles_round_trip(robot, seed):
    """from_joint_angles(joint_angles(q)) is q for one-DoF robots; multi-DoF robots refuse both with DimensionError."""
    q = robot.random_configuration(np.random.default_rng(seed))
    if not robot.accepts_joint_angles:
        with pytest.raises(DimensionError):
            robot.joint_angles(q)
        with pytest.raises(DimensionError):
            robot.from_joint_angles(np.zeros(robot.nv))
        return
    np.testing.assert_allclose(robot.from_joint_angles(robot.joint_angles(q)), q, atol=1e-12)
    for bad in (np.zeros(robot.nv + 1), [math.nan] * robot.nv, "angles"):
        with pytest.raises(NldobError):
            robot.from_joint_angles(bad)


@pytest.mark.parametrize("rng", [0, None, "seed", np.random.RandomState(0)])
def test_random_configuration_needs_a_generator(rng):
    """random_configuration refuses anything but a numpy Generator."""
    with pytest.raises(InvalidParameterError):
        robot_of(1).random_configuration(rng)


def test_random_configuration_of_a_free_flyer_warns_nothing():
    """A free flyer's +-float-max position limits give no overflow warning and a finite configuration."""
    robot = nldob.load_robot("solo12", floating_base=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q = robot.random_configuration(np.random.default_rng(0))
    assert np.isfinite(q).all() and abs(np.linalg.norm(q[3:7]) - 1.0) < 1e-12


def test_quaternion_far_from_unit_is_refused():
    """A configuration whose quaternion has norm far from 1 raises DimensionError (it would be silently wrong)."""
    robot = robot_of(3)
    q = robot.neutral()
    q[3:7] = [0.0, 0.0, 0.0, 2.0]
    with pytest.raises(DimensionError):
        robot.inertia(q)


# ----------------------------------------------------------------- observers
observer_classes = st.sampled_from((nldob.NonlinearDisturbanceObserver, nldob.MomentumObserver))
bad_positive = st.one_of(st.floats(max_value=0.0), non_finite, st.text(min_size=1, max_size=3), st.none())


@FAST
@given(robots, observer_classes, bad_positive, st.sampled_from(("gain", "dt")))
def test_observer_bad_gain_or_dt(robot, cls, value, which):
    """A gain or dt that is not a positive finite number raises the library's error."""
    kwargs = {"gain": 10.0, "dt": 1e-3, which: value}
    with pytest.raises(NldobError):
        cls(robot, **kwargs)


@FAST
@given(robots, observer_classes, st.text(max_size=12))
def test_observer_bad_discretization(robot, cls, name):
    """An unknown discretization name raises InvalidParameterError."""
    if name in ("backward_euler", "exact", "euler"):
        return
    with pytest.raises(InvalidParameterError):
        cls(robot, 10.0, discretization=name)


@pytest.mark.parametrize("cls", [nldob.NonlinearDisturbanceObserver, nldob.MomentumObserver])
def test_observer_robot_must_be_a_model(cls):
    """The robot argument must be a RobotModel (TypeError by design, it is an object argument)."""
    with pytest.raises(TypeError):
        cls("ur5", 10.0)


@FAST
@given(st.data(), robots, observer_classes, seeds)
def test_update_bad_input_keeps_state(data, robot, cls, seed):
    """A rejected update raises the library's error and leaves the state as if it never happened."""
    q, v, tau = state(robot, seed)
    reference, probe = cls(robot, 20.0), cls(robot, 20.0)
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
@given(robots, observer_classes, seeds, st.integers(1, 30))
def test_estimate_good_input_shape_and_finite(robot, cls, seed, n):
    """``estimate`` returns (N, nv) finite values for any finite log; update returns (nv,)."""
    rng = np.random.default_rng(seed)
    Q = np.array([robot.random_configuration(rng) for _ in range(n)])
    V, TAU = rng.uniform(-3, 3, (n, robot.nv)), rng.uniform(-50, 50, (n, robot.nv))
    obs = cls(robot, 50.0)
    out = obs.estimate(Q, V, TAU)
    assert out.shape == (n, robot.nv) and np.isfinite(out).all()
    assert obs.update(Q[0], V[0], TAU[0]).shape == (robot.nv,)


@FAST
@given(st.data(), robots, observer_classes)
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
        cls(robot, 10.0).estimate(Q, V, TAU, t=t)


@FAST
@given(robots, observer_classes, st.one_of(not_numbers, st.just(np.zeros(7)), st.just([math.nan])))
def test_reset_bad_input(robot, cls, value):
    """``reset`` refuses a d0, q or v that does not fit the robot (None means "not given")."""
    if value is None:
        return
    obs = cls(robot, 10.0)
    for key in ("d0", "q", "v"):
        with pytest.raises(NldobError):
            obs.reset(**{key: value})


# ----------------------------------------------------- gain_for_bandwidth
@FAST
@given(
    robots,
    st.sampled_from(("bandwidth_hz", "dt", "samples", "seed")),
    st.one_of(bad_positive, st.just(-3), st.just(2.5)),
)
def test_gain_for_bandwidth_bad_input(robot, which, value):
    """Non-positive or non-finite bandwidth/dt, non-integer or negative samples/seed raise InvalidParameterError."""
    kwargs = {"bandwidth_hz": 10.0, "dt": 1e-3, "samples": 3, "seed": 0, which: value}
    if which in ("bandwidth_hz", "dt") and isinstance(value, float) and value == 2.5:
        return
    with pytest.raises(InvalidParameterError):
        nldob.gain_for_bandwidth(robot, **kwargs)


@FAST
@given(robots, st.floats(0.1, 200.0), st.integers(0, 5))
def test_gain_for_bandwidth_good_input(robot, bandwidth, samples):
    """The gain is finite, positive, and the eigenvalue range ordered."""
    choice = nldob.gain_for_bandwidth(robot, bandwidth, samples=samples)
    assert 0 < choice.lambda_min <= choice.lambda_max and math.isfinite(choice.gain) and choice.gain > 0


# ----------------------------------------------------------------- simulate
def _hold(robot):
    return lambda t, q, v: np.zeros(robot.nv)


@FAST
@given(robots, st.sampled_from(("duration", "dt", "substeps")), st.one_of(bad_positive, st.just(1.5)))
def test_simulate_bad_parameters(robot, which, value):
    """Non-positive or non-finite duration/dt, non-integer substeps raise InvalidParameterError."""
    kwargs = {"duration": 0.003, "dt": 1e-3, "substeps": 2, which: value}
    if which != "substeps" and value == 1.5:
        return
    zero = lambda t: np.zeros(robot.nv)  # noqa: E731
    with pytest.raises(NldobError):
        nldob.simulate(robot, _hold(robot), zero, robot.neutral(), np.zeros(robot.nv), **kwargs)


@FAST
@given(robots, st.sampled_from(("torque", "external")), st.one_of(not_numbers, non_finite, st.just(np.zeros(31))))
def test_simulate_bad_law_output(robot, which, value):
    """A controller or external law returning a wrong shape, NaN or text raises the library's error."""
    laws = {"torque": _hold(robot), "external": lambda t: np.zeros(robot.nv)}
    laws[which] = (lambda t, q, v: value) if which == "torque" else (lambda t: value)
    if isinstance(value, float):
        laws[which] = (
            (lambda t, q, v: np.full(robot.nv, value)) if which == "torque" else (lambda t: np.full(robot.nv, value))
        )
    with pytest.raises(NldobError):
        nldob.simulate(robot, laws["torque"], laws["external"], robot.neutral(), np.zeros(robot.nv), 0.003)


@FAST
@given(robots, seeds)
def test_simulate_good_input(robot, seed):
    """``simulate`` returns round(duration/dt)+1 finite rows of the right widths."""
    q0, v0, _ = state(robot, seed)
    traj = nldob.simulate(robot, _hold(robot), lambda t: np.ones(robot.nv), q0, v0, 0.004, substeps=2)
    assert traj.q.shape == (5, robot.nq) and traj.v.shape == traj.tau.shape == traj.d.shape == (5, robot.nv)
    assert all(np.isfinite(x).all() for x in (traj.t, traj.q, traj.v, traj.tau, traj.d))


def test_simulate_objects_must_be_callable():
    """A controller that is not a function raises TypeError (object argument) before anything runs."""
    robot = robot_of(0)
    with pytest.raises(TypeError):
        nldob.simulate(robot, 3.0, lambda t: [0.0], [0.0], [0.0], 0.01)


def test_simulate_absurd_duration():
    """A duration/dt asking for more samples than memory holds raises InvalidParameterError."""
    robot = robot_of(0)
    with pytest.raises(InvalidParameterError):
        nldob.simulate(robot, _hold(robot), lambda t: [0.0], [0.0], [0.0], 1e30)


# ------------------------------------------------------------------ metrics
@FAST
@given(st.lists(bounded, min_size=1, max_size=50), st.floats(1e-4, 1e-1))
def test_summarize_good_input(values, dt):
    """``summarize`` gives finite numbers, zero error for estimate == truth."""
    x = np.array(values)
    summary = metrics.summarize(x, x, dt)
    assert summary.rms == 0.0 and summary.peak == 0.0 and math.isfinite(summary.lag_s)


@FAST
@given(
    st.one_of(not_numbers, st.just([]), st.just(np.zeros((3, 2))), st.just([1.0, math.nan]), st.just([1.0, 2.0, 3.0]))
)
def test_summarize_and_lag_bad_input(value):
    """Empty, 2-D, non-finite, non-numeric or mismatched input raises the library's error."""
    with pytest.raises(NldobError):
        metrics.summarize(value, [1.0, 2.0], 1e-3)
    with pytest.raises(NldobError):
        metrics.lag(value, [1.0, 2.0], 1e-3)


@pytest.mark.parametrize("max_lag", [-1.0, 0.0, math.nan, "x"])
def test_lag_bad_window(max_lag):
    """A window that is not a positive number raises InvalidParameterError."""
    with pytest.raises(InvalidParameterError):
        metrics.lag(np.arange(10.0), np.arange(10.0), 1e-3, max_lag_s=max_lag)


# ----------------------------------------------------------- long-run, state
def _slider_at_work(n: int, dt: float = 1e-3):
    """The slider oscillating (2 Hz, 1 cm) with the exact model torque: nothing pushes, d = 0.

    The phase keeps the velocity's zero crossings off the samples, where the sign of a
    rounded cos(ωt) ≈ 0 (and with it the logged Coulomb torque) would differ from period
    to period.
    """
    robot = nldob.load_robot("slider")
    t = dt * np.arange(n)
    omega, amplitude, phase = 2.0 * math.pi * 2.0, 0.01, 0.3
    x, v, a = (
        amplitude * np.sin(omega * t + phase),
        amplitude * omega * np.cos(omega * t + phase),
        -amplitude * omega**2 * np.sin(omega * t + phase),
    )
    mass = robot.inertia([0.0])[0, 0]
    tau = mass * a + robot.viscous[0] * v + robot.coulomb[0] * np.sign(v)
    return robot, x[:, None], v[:, None], tau[:, None], mass


def test_long_run_no_drift():
    """10^6 NDOB updates with nothing pushing stay finite, bounded and drift-free.

    Bound: the estimate filters the one-step residual, whose error is at most the Coulomb jump
    2 f_c = 0.48 N at a velocity reversal (first order elsewhere, ~1e-3 N here); measured peak 4e-3 N.
    Drift: the motion is periodic with 500 samples a period, so the mean over 200 whole periods
    after the transient (samples 1e5..2e5) and at the end must agree to round-off (1e-9 N).
    """
    n = 10**6
    robot, Q, V, TAU, mass = _slider_at_work(n)
    estimate = nldob.NonlinearDisturbanceObserver(robot, gain=2 * math.pi * 30 * mass).estimate(Q, V, TAU)
    assert estimate.shape == (n, 1) and np.isfinite(estimate).all()
    assert np.abs(estimate).max() < 2 * robot.coulomb[0]
    assert abs(estimate[100_000:200_000].mean() - estimate[-100_000:].mean()) < 1e-9


def test_long_run_momentum_observer():
    """10^5 momentum-observer updates on the same data: finite, bounded by 2 f_c, no drift (1e-9 N)."""
    n = 10**5
    robot, Q, V, TAU, _ = _slider_at_work(n)
    estimate = nldob.MomentumObserver(robot, gain=2 * math.pi * 30).estimate(Q, V, TAU)
    assert np.isfinite(estimate).all() and np.abs(estimate).max() < 2 * robot.coulomb[0]
    assert abs(estimate[10_000:50_000].mean() - estimate[-40_000:].mean()) < 1e-9


def _ur5_log():
    robot = nldob.load_robot("ur5")
    q0 = np.array([0.0, -1.2, 1.5, -1.0, -1.57, 0.0])
    traj = nldob.simulate(
        robot, lambda t, q, v: robot.gravity(q) - 5.0 * v, lambda t: np.full(6, math.sin(5 * t)), q0, np.zeros(6), 0.3
    )
    return robot, traj


@pytest.mark.parametrize("cls", [nldob.NonlinearDisturbanceObserver, nldob.MomentumObserver])
def test_deterministic_bit_for_bit(cls):
    """Two runs (fresh observers, fresh simulation) give identical bits; estimate equals the update loop."""
    runs = []
    for _ in range(2):
        robot, traj = _ur5_log()
        runs.append((robot, traj, cls(robot, 100.0).estimate(traj.q, traj.v, traj.tau)))
    (robot, traj_a, est_a), (_, traj_b, est_b) = runs
    np.testing.assert_array_equal(traj_a.q, traj_b.q)
    np.testing.assert_array_equal(est_a, est_b)
    obs = cls(robot, 100.0)
    loop = np.array([obs.update(q, v, tau) for q, v, tau in zip(traj_a.q, traj_a.v, traj_a.tau, strict=True)])
    np.testing.assert_array_equal(loop, est_a)


def test_observers_share_no_state():
    """Interleaved observers on one model (and calls to the model in between) match each run alone."""
    robot, traj = _ur5_log()
    kinds = (
        lambda: nldob.NonlinearDisturbanceObserver(robot, 100.0),
        lambda: nldob.NonlinearDisturbanceObserver(robot, 300.0, discretization="exact"),
        lambda: nldob.MomentumObserver(robot, 50.0),
    )
    alone = [make().estimate(traj.q, traj.v, traj.tau) for make in kinds]
    observers = [make() for make in kinds]
    reversed_rows = slice(None, None, -1)
    other = nldob.NonlinearDisturbanceObserver(robot, 100.0)  # fed different data in between
    together = [np.empty_like(a) for a in alone]
    for k in range(len(traj.t)):
        for out, obs in zip(together, observers, strict=True):
            out[k] = obs.update(traj.q[k], traj.v[k], traj.tau[k])
            robot.inertia(traj.q[reversed_rows][k])
            other.update(traj.q[reversed_rows][k], traj.v[reversed_rows][k], traj.tau[k])
    for a, b in zip(alone, together, strict=True):
        np.testing.assert_array_equal(a, b)
