"""Choosing the observer gain from a bandwidth."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _strategies import FAST, any_robot, bad_positive
from hypothesis import given
from hypothesis import strategies as st

import nldob
from nldob.bandwidth import observer_gain
from nldob.exceptions import InvalidParameterError


def test_slider_gain_is_bandwidth_times_mass(robots):
    """In 1-DOF the cut-off is c/m, so c = 2π f m and the bandwidth range collapses to f."""
    choice = nldob.gain_for_bandwidth(robots["slider"], 30.0)
    assert choice.gain == pytest.approx(2 * math.pi * 30.0 * 0.416)
    assert choice.fastest_hz == pytest.approx(30.0)
    assert choice.euler_max_gain == pytest.approx(2 * 0.416 / 1e-3)


def test_gain_reaches_the_bandwidth_in_the_heaviest_direction(robots):
    """At the configuration where D is heaviest, the slowest error mode decays at exactly 2π f; others faster."""
    ur5 = robots["ur5"]
    choice = nldob.gain_for_bandwidth(ur5, 5.0, samples=50, seed=3)
    rng = np.random.default_rng(3)
    configurations = [ur5.neutral()] + [ur5.random_configuration(rng) for _ in range(50)]
    rates = [choice.gain / np.linalg.eigvalsh(ur5.inertia(q)) for q in configurations]
    slowest = min(r.min() for r in rates)
    assert slowest == pytest.approx(2 * math.pi * 5.0, rel=1e-12)
    assert max(r.max() for r in rates) == pytest.approx(2 * math.pi * choice.fastest_hz, rel=1e-12)
    assert choice.lambda_min < choice.lambda_max
    assert "forward Euler" in str(choice)


def test_bad_arguments(robots):
    """Non-positive bandwidths and steps are rejected with the library's error."""
    with pytest.raises(InvalidParameterError, match="bandwidth_hz"):
        nldob.gain_for_bandwidth(robots["slider"], 0.0)
    with pytest.raises(InvalidParameterError, match="dt"):
        nldob.gain_for_bandwidth(robots["slider"], 1.0, dt=0.0)
    with pytest.raises(InvalidParameterError, match="samples"):
        nldob.inertia_eigenvalue_range(robots["slider"], samples=-1)


@pytest.mark.parametrize("observer", ["ndob", "momentum"])
def test_observer_gain_gives_a_first_order_response_at_the_bandwidth(observer):
    """On the frictionless slider both observers are first-order low-passes at the chosen f = 10 Hz.

    To a 1 N step of external force the estimate is 1 - exp(-2 pi f t): RK4 is exact for a constant force on a
    mass (quadratic motion), the residual is then exactly 1 N and the exact discretizations filter it exactly,
    so only rounding remains (measured 4e-15 N).
    """
    slider = nldob.load_robot("slider")
    slider.set_friction(viscous=0.0, coulomb=0.0)
    dt, f = 1e-4, 10.0
    setting = observer_gain(slider, observer, f, dt)
    run = nldob.simulate(slider, lambda t, q, v: [0.0], lambda t: [1.0], [0.0], [0.0], 0.1, dt=dt, substeps=2)
    kind = nldob.NonlinearDisturbanceObserver if observer == "ndob" else nldob.MomentumObserver
    estimate = kind(slider, gain=setting.gain, dt=dt, discretization="exact").estimate(run.q, run.v, run.tau)
    np.testing.assert_allclose(estimate[:, 0], 1.0 - np.exp(-2 * math.pi * f * run.t), rtol=0, atol=1e-12)
    assert setting.range_hz == pytest.approx((f, f))


def test_observer_gain_values_and_units():
    """The NDOB's c is gain_for_bandwidth's (N m s/rad on a UR5, N s/m on the slider), the momentum K = 2 pi f.

    K is in 1/s; a gain given as such is kept, with the cut-offs c / lambda / 2 pi over the same configurations.
    """
    ur5, slider = nldob.load_robot("ur5"), nldob.load_robot("slider")
    ndob = observer_gain(ur5, "ndob", 10.0)
    assert ndob.gain == nldob.gain_for_bandwidth(ur5, 10.0).gain and ndob.unit == "N m s/rad"
    assert ndob.report() == str(ndob.choice)
    assert "ndob gain c = 295.154 N m s/rad; for 10 Hz" in str(ndob)
    assert observer_gain(slider, "ndob", 10.0).unit == "N s/m"
    momentum = observer_gain(ur5, "momentum", 10.0)
    assert momentum.gain == 2 * math.pi * 10.0 and momentum.unit == "1/s" and momentum.choice is None
    assert "gain K = 62.83 1/s" in momentum.report() and "K < 2000 1/s" in momentum.report()
    given = observer_gain(ur5, "ndob", gain=300.0)
    smallest, largest = nldob.inertia_eigenvalue_range(ur5)
    assert given.gain == 300.0 and given.bandwidth_hz is None
    assert given.range_hz == pytest.approx((300 / largest / (2 * math.pi), 300 / smallest / (2 * math.pi)))
    assert "; given, cut-off" in str(given)
    assert observer_gain(ur5, "momentum", gain=20.0).range_hz == pytest.approx((20 / (2 * math.pi),) * 2)


def test_observer_gain_refuses_bad_choices():
    """Neither or both of bandwidth and gain, non-positive values and unknown observers are named."""
    ur5 = nldob.load_robot("ur5")
    with pytest.raises(InvalidParameterError, match="either a bandwidth"):
        observer_gain(ur5, "ndob")
    with pytest.raises(InvalidParameterError, match="either a bandwidth"):
        observer_gain(ur5, "momentum", 5.0, gain=3.0)
    with pytest.raises(InvalidParameterError, match="gain"):
        observer_gain(ur5, "momentum", gain=-1.0)
    with pytest.raises(InvalidParameterError, match="bandwidth_hz"):
        observer_gain(ur5, "momentum", 0.0)
    with pytest.raises(InvalidParameterError, match="observer 'luenberger' is not one of"):
        observer_gain(ur5, "luenberger", 5.0)  # type: ignore[arg-type]


@FAST
@given(
    any_robot,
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
@given(any_robot, st.floats(0.1, 200.0), st.integers(0, 5))
def test_gain_for_bandwidth_good_input(robot, bandwidth, samples):
    """The gain is finite, positive, and the eigenvalue range ordered."""
    choice = nldob.gain_for_bandwidth(robot, bandwidth, samples=samples)
    assert 0 < choice.lambda_min <= choice.lambda_max and math.isfinite(choice.gain) and choice.gain > 0


#: A horizontal X-Y stage: the x carriage (3 kg) carries the y carriage (1 kg), so D = diag(4, 1) everywhere.
XY_STAGE = """<robot name="xy_stage">
  <link name="base"/>
  <link name="x_carriage"><inertial><mass value="3.0"/>
    <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial></link>
  <link name="y_carriage"><inertial><mass value="1.0"/>
    <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial></link>
  <joint name="x" type="prismatic"><parent link="base"/><child link="x_carriage"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="100" velocity="10"/></joint>
  <joint name="y" type="prismatic"><parent link="x_carriage"/><child link="y_carriage"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="100" velocity="10"/></joint>
</robot>
"""


@pytest.mark.parametrize(("direction", "joint"), [("slowest", 0), ("fastest", 1), ("neutral", 0)])
def test_bandwidth_sets_the_cutoff_of_the_stated_direction(tmp_path, direction, joint):
    """On D = diag(4, 1) kg the stated direction's step response is 1 - exp(-2 pi f t), the other's c/lambda.

    Independent reference: the analytic pole of the error dynamics e' = -(c / lambda) e along each eigenvector
    (here the joints). The slowest and the neutral direction are the heavy x joint (4 kg), the fastest the light y
    joint (1 kg). RK4 is exact for constant forces on masses, and the exact discretization filters the exact
    residual exactly, so only rounding remains (tolerance 1e-12 N on a 1 N step).
    """
    path = tmp_path / "xy_stage.urdf"
    path.write_text(XY_STAGE)
    stage = nldob.load_robot(path)
    stage.set_friction(viscous=0.0, coulomb=0.0)
    dt, f = 1e-4, 10.0
    setting = observer_gain(stage, "ndob", f, dt, direction=direction)
    masses = np.array([4.0, 1.0])
    assert setting.gain == pytest.approx(2 * math.pi * f * masses[joint], rel=1e-12)
    run = nldob.simulate(stage, lambda t, q, v: [0.0, 0.0], lambda t: [1.0, 1.0], [0.0, 0.0], [0.0, 0.0], 0.1, dt=dt)
    observer = nldob.NonlinearDisturbanceObserver(
        stage, dt=dt, bandwidth_hz=f, bandwidth_direction=direction, discretization="exact"
    )
    estimate = observer.estimate(run.q, run.v, run.tau)
    np.testing.assert_allclose(estimate[:, joint], 1.0 - np.exp(-2 * math.pi * f * run.t), rtol=0, atol=1e-12)
    rates = setting.gain / masses
    np.testing.assert_allclose(estimate, 1.0 - np.exp(-np.outer(run.t, rates)), rtol=0, atol=1e-12)
    assert setting.range_hz == pytest.approx(tuple(rates / (2 * math.pi)))
    assert setting.choice is not None and setting.choice.direction == direction


def test_fastest_and_neutral_directions_on_a_ur5():
    """On a UR5, "fastest" puts the fastest mode over the configurations at f and "neutral" the neutral pose's slowest.

    Reference: the eigenvalues of D(q) by numpy at the same configurations the choice draws (neutral + 50, seed 3).
    """
    ur5 = nldob.load_robot("ur5")
    f = 5.0
    fastest = nldob.gain_for_bandwidth(ur5, f, samples=50, seed=3, direction="fastest")
    rng = np.random.default_rng(3)
    configurations = [ur5.neutral()] + [ur5.random_configuration(rng) for _ in range(50)]
    top = max((fastest.gain / np.linalg.eigvalsh(ur5.inertia(q))).max() for q in configurations)
    assert top == pytest.approx(2 * math.pi * f, rel=1e-12) and fastest.fastest_hz == pytest.approx(f)
    assert fastest.slowest_hz < f and "fastest direction" in str(fastest)
    neutral = nldob.gain_for_bandwidth(ur5, f, direction="neutral")
    heaviest = np.linalg.eigvalsh(ur5.inertia(ur5.neutral()))[-1]
    assert neutral.gain / heaviest == pytest.approx(2 * math.pi * f, rel=1e-12)
    slowest = nldob.gain_for_bandwidth(ur5, f)
    assert fastest.gain < neutral.gain <= slowest.gain


def test_bandwidth_direction_refusals():
    """An unknown direction, or a direction with a gain given as such, is refused in one line naming it."""
    ur5 = nldob.load_robot("ur5")
    with pytest.raises(InvalidParameterError, match="'middle' is not one of slowest, fastest, neutral"):
        nldob.gain_for_bandwidth(ur5, 5.0, direction="middle")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="bandwidth_direction='fastest' only with bandwidth_hz"):
        nldob.NonlinearDisturbanceObserver(ur5, gain=10.0, bandwidth_direction="fastest")
    with pytest.raises(InvalidParameterError, match="'middle' is not one of"):
        nldob.NonlinearDisturbanceObserver(ur5, bandwidth_hz=5.0, bandwidth_direction="middle")  # type: ignore[arg-type]


@pytest.mark.slow
def test_bandwidth_direction_on_the_command_line(capsys):
    """`nldob gain --bandwidth-direction fastest` prints that gain; estimate refuses it with --gain or momentum."""
    from nldob.apps.cli import main

    assert main(["gain", "ur5", "--bandwidth", "10", "--bandwidth-direction", "fastest"]) == 0
    expected = nldob.gain_for_bandwidth(nldob.load_robot("ur5"), 10.0, direction="fastest").gain
    assert f"gain c = {expected:.4g} N m s/rad for 10 Hz in the fastest direction" in capsys.readouterr().out
    for options in (["--gain", "5"], ["--observer", "momentum", "--bandwidth", "5"]):
        with pytest.raises(SystemExit):
            main(["estimate", "--robot", "ur5", "log.npz", *options, "--bandwidth-direction", "fastest"])
        error = capsys.readouterr().err
        assert "--bandwidth-direction" in error and "Traceback" not in error
