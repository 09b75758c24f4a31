"""Tests of nldob.apps.paper.linear: the linearised loop against the sampled-data stability literature."""

import numpy as np
import pytest

from nldob.apps.paper import linear
from nldob.apps.paper.controllers import CONTROLLERS
from nldob.apps.paper.parameters import NO_HAND, Hand, Parameters
from nldob.exceptions import InvalidParameterError


def ideal() -> Parameters:
    return Parameters().replace(**{"sensors.amplifier_lag": 0.0})


def test_rigid_open_loop_limit_is_the_passivity_bound():
    """Device alone, no delay: the limit equals Colgate & Schenkel's 2b/T within 2 % (exactly: bT/m corrections)."""
    p = ideal()
    assert linear.stability_limit(p, "open_loop", None) == pytest.approx(2 * 1.272 / 1e-3, rel=0.02)


def test_one_sample_of_delay_follows_diolaiti():
    """With a one-sample position delay the limit follows b > K (T/2 + t_d), K = b / (1.5 T), within 2 %."""
    p = ideal()
    assert linear.stability_limit(p, "open_loop", None, position_delay=1) == pytest.approx(1.272 / 1.5e-3, rel=0.02)


def test_limit_scales_with_damping():
    """Doubling b doubles the open-loop limit (2b/T), the report's numbers follow the parameters."""
    p = ideal()
    base = linear.stability_limit(p, "open_loop", None)
    doubled = linear.stability_limit(p.replace(**{"device.viscous": 2 * 1.272}), "open_loop", None)
    assert doubled / base == pytest.approx(2.0, rel=0.01)


@pytest.mark.parametrize("kf", [1.0, 2.0])
def test_force_feedback_with_ideal_sensor_and_massless_grasp_renders_one_plus_kf_times_k(kf):
    """CL with an ideal sensor and a massless grasp renders (1 + Kf) K to the device.

    Its loop at K has the spectrum of the open loop at (1 + Kf) K, so its limit is 2b/((1 + Kf) T).
    """
    p = ideal().replace(**{"control.closed_loop_force_gain": kf})
    K = 600.0
    cl = np.sort_complex(np.linalg.eigvals(linear.loop_matrix(p, "closed_loop", K, None)))
    ol = np.sort_complex(np.linalg.eigvals(linear.loop_matrix(p, "open_loop", (1 + kf) * K, None)))
    np.testing.assert_allclose(cl, ol, atol=1e-9)
    limit = linear.stability_limit(p, "closed_loop", None)
    assert limit == pytest.approx(2 * 1.272 / ((1 + kf) * 1e-3), rel=0.02)


def test_hand_damping_adds_to_device_damping():
    """A massless, springless grasp with damping b_h raises the open-loop limit to about 2(b + b_h)/T."""
    p = ideal()
    limit = linear.stability_limit(p, "open_loop", Hand(0.0, 1.0, 0.0))
    assert limit == pytest.approx(2 * (1.272 + 1.0) / 1e-3, rel=0.02)


def test_amplifier_lag_lowers_every_limit():
    """A current-loop lag adds phase lag: all three limits fall when it grows from 0 to 0.1 ms."""
    hand = Parameters().hands.fu_cavusoglu_x
    for kind in CONTROLLERS:
        fast = linear.stability_limit(ideal(), kind, hand, 20.0)
        slow = linear.stability_limit(Parameters(), kind, hand, 20.0)
        assert slow < fast


def test_bad_arguments_raise():
    """Unknown controllers, unsupported delays and a DAC delay beyond a sample are rejected."""
    with pytest.raises(InvalidParameterError, match="bogus"):
        linear.loop_matrix(Parameters(), "bogus", 1000.0, None)  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError):
        linear.loop_matrix(Parameters().replace(**{"sensors.force_delay": 2}), "closed_loop", 1000.0, None)
    with pytest.raises(InvalidParameterError, match="dac_delay"):
        linear.loop_matrix(Parameters().replace(**{"sensors.dac_delay": 1e-3}), "open_loop", 1000.0, None)


@pytest.mark.parametrize("gain", [5.0, 15.0, 83.0, 500.0])
def test_consistent_observer_on_the_device_alone_renders_one_plus_kf_times_k(gain):
    """Fed the consistent torque, the observer estimates zero without a hand: its limit is 2b/((1 + Kf) T) at every c.

    Within 0.3 %, the size of the sampled loop's bT/m corrections (the open loop's exact limit is 2545 for
    2b/T = 2544); fed the last interval's torque alone the limit moves by more than 5 % once c >= 15 N s/m
    (at c = 5 the estimate, and with it the misalignment's effect, is small).
    """
    p = ideal()
    expected = 2 * 1.272 / ((1 + p.control.observer_force_gain) * 1e-3)
    assert linear.stability_limit(p, "observer", NO_HAND, gain) == pytest.approx(expected, rel=3e-3)
    early = linear.stability_limit(p.replace(**{"control.torque_timing": 1.0}), "observer", NO_HAND, gain)
    assert abs(early / expected - 1.0) > (0.05 if gain >= 15.0 else 0.002)


@pytest.mark.parametrize("delay", [0.25e-3, 0.5e-3, 0.9e-3])
def test_dac_delay_follows_diolaiti(delay):
    """A DAC updating d after the sample instant gives the open-loop limit b / (T/2 + d), within 1 %."""
    p = ideal().replace(**{"sensors.dac_delay": delay})
    assert linear.stability_limit(p, "open_loop", NO_HAND) == pytest.approx(1.272 / (0.5e-3 + delay), rel=0.01)


def test_force_feedback_is_unstable_at_every_k_beyond_m_over_kf_minus_one():
    """Force feedback with hand mass m_h outside the sensor is unstable at every K once m_h > m/(Kf - 1).

    With an ideal amplifier the sensed force carries -m_h/(m + m_h) times the last command, so the loop has the
    recursion u_k = -Kf m_h/(m + m_h) u_k-1: stable at low K just below the threshold, unstable just above it.
    """
    p = ideal()
    threshold = 0.416 / (p.control.closed_loop_force_gain - 1.0)
    assert linear.stability_limit(p, "closed_loop", Hand(0.95 * threshold, 0.0, 0.0)) > 100.0
    assert linear.stability_limit(p, "closed_loop", Hand(1.05 * threshold, 0.0, 0.0)) == 0.0


@pytest.mark.parametrize("kind", CONTROLLERS)
def test_a_stiff_well_damped_grip_tends_to_the_rigid_hand(kind):
    """As k1 grows (critically damped grip mode, b1 = 2 sqrt(k1 mu)) the compliant hand's limit tends to the rigid one.

    At k1 = 1e8 N/m (a 3 kHz grip mode, aliased far above the loop's dynamics) within 0.1 %; the rigid arm's force
    loop is unstable at every K and so is its stiff-grip version.
    """
    p = Parameters()
    arm = p.hands.arm
    mu = p.device.mass * arm.mass / (p.device.mass + arm.mass)
    grip = arm.with_grip(1e8, 2.0 * np.sqrt(1e8 * mu))
    rigid = linear.stability_limit(p, kind, arm, 14.9)
    stiff = linear.stability_limit(p, kind, grip, 14.9)
    assert stiff == pytest.approx(rigid, rel=1e-3)


def test_compliant_grip_is_a_fourth_order_hand_with_the_two_body_modes():
    """Device and compliant hand, no lag: the plant's eigenvalues are the 2-body chain's.

    The chain's first-order form is built independently from its mass, damping and stiffness matrices.
    """
    p = ideal()
    hand = p.hands.fu_cavusoglu_y
    plant = linear.continuous_plant(p, hand)
    m, b = p.device.mass, p.device.viscous
    M = np.diag([m, hand.mass])
    C = np.array([[b + hand.grip_damping, -hand.grip_damping], [-hand.grip_damping, hand.grip_damping + hand.damping]])
    k1, k2 = hand.grip_stiffness, hand.stiffness
    K = np.array([[k1, -k1], [-k1, k1 + k2]])
    inv = np.linalg.inv(M)
    first = np.block([[np.zeros((2, 2)), np.eye(2)], [-inv @ K, -inv @ C]])
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(plant.A)), np.sort_complex(np.linalg.eigvals(first)), rtol=1e-10
    )
    assert plant.force_input == 0.0


def test_fu_cavusoglu_hands_reproduce_the_independent_review():
    """Fu & Cavusoglu's three grasps at c = 14.9 give the limits an independent re-derivation found, within 0.1 %.

    Issue 24's review: OL/CL/DO = 6047/3890/2380 (X), 9255/6817/4058 (Y), 5653/2525/1738 N/m (Z), with the
    observer fed at w = 1/2 as the code then did.
    """
    p = Parameters().replace(**{"control.torque_timing": 0.5})
    expected = {"x": (6047, 3890, 2380), "y": (9255, 6817, 4058), "z": (5653, 2525, 1738)}
    for axis, values in expected.items():
        hand = p.hands.named()[f"fu_cavusoglu_{axis}"]
        got = [linear.stability_limit(p, kind, hand, 14.9) for kind in CONTROLLERS]
        np.testing.assert_allclose(got, values, rtol=1e-3)


def test_amplifier_consistent_timing_keeps_the_observer_limit_independent_of_c():
    """With the 0.1 ms current loop, w = 1/2 - tau/T makes the no-hand DO limit the OL limit over (1 + Kf) at every c.

    The observer then estimates nothing without a hand, so DO renders (1 + Kf) K: its limit is the lagged open
    loop's 2121/2 = 1061 N/m, within 0.5 % for c from 5 to 500; held at w = 1/2 (ideal amplifier's timing), the
    misaligned estimate moves the limit with c by more than 10 % (the review's 1059 -> 911 N/m).
    """
    p = Parameters()
    assert p.torque_timing == pytest.approx(0.5 - 1e-4 / 1e-3)
    expected = linear.stability_limit(p, "open_loop", NO_HAND) / (1.0 + p.control.observer_force_gain)
    limits = [linear.stability_limit(p, "observer", NO_HAND, c) for c in (5.0, 15.0, 83.0, 500.0)]
    np.testing.assert_allclose(limits, expected, rtol=5e-3)
    half = p.replace(**{"control.torque_timing": 0.5})
    fixed = [linear.stability_limit(half, "observer", NO_HAND, c) for c in (5.0, 500.0)]
    assert fixed[0] / fixed[1] > 1.1
