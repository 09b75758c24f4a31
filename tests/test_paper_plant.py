"""Tests of nldob.apps.paper.plant against closed-form motions."""

import math

import numpy as np
import pytest

from nldob.apps.paper.parameters import Device, Hand
from nldob.apps.paper.plant import Arm, Plant
from nldob.exceptions import InvalidParameterError

FREE = Arm(hand=Hand(0.0, 0.0, 0.0), attached=False)


def test_mass_damper_under_constant_force_matches_the_exponential_solution():
    """Sliding one way, m v' = F - f_c - b v has v(t) = (F - f_c)/b (1 - exp(-b t/m))."""
    dev = Device()
    plant = Plant(dev, amplifier_lag=0.0, period=1e-3, substeps=10)
    for _ in range(500):
        plant.step(1.0, FREE)
    t, drive = 0.5, 1.0 - dev.coulomb
    expected_v = drive / dev.viscous * (1 - math.exp(-dev.viscous * t / dev.mass))
    expected_x = drive / dev.viscous * (t - dev.mass / dev.viscous * (1 - math.exp(-dev.viscous * t / dev.mass)))
    # RK4 at 10 kHz: error far below 1e-6 relative; the first substep's breakaway adds < 1e-6
    assert plant.v == pytest.approx(expected_v, rel=1e-5)
    assert plant.x == pytest.approx(expected_x, rel=1e-4)


def test_force_below_coulomb_friction_does_not_move_the_handle():
    """Karnopp stiction: from rest, a force below f_c leaves the handle exactly at rest (no tanh creep)."""
    plant = Plant(Device(), amplifier_lag=1e-4, period=1e-3, substeps=10)
    for _ in range(1000):
        plant.step(0.9 * Device().coulomb, FREE)
    assert plant.x == 0.0 and plant.v == 0.0


def test_amplifier_lag_is_first_order():
    """The actuator force follows a step command as 1 - exp(-t/tau)."""
    plant = Plant(Device(coulomb=10.0), amplifier_lag=2e-4, period=1e-3, substeps=10)
    plant.step(1.0, FREE)
    assert plant.force == pytest.approx(1.0 - math.exp(-1e-3 / 2e-4), rel=1e-12)


def test_attached_hand_spring_oscillates_at_its_natural_frequency():
    """Device + hand mass on the hand spring (no friction) oscillate at sqrt(k_h/(m + m_h))."""
    hand = Hand(mass=0.1, damping=0.0, stiffness=100.0)
    dev = Device(viscous=0.0, coulomb=0.0)
    plant = Plant(dev, 0.0, 1e-3, 10, x0=0.01)
    arm = Arm(hand=hand)
    xs = []
    for _ in range(4000):
        plant.step(0.0, arm)
        xs.append(plant.x)
    crossings = np.flatnonzero(np.diff(np.sign(xs)) != 0)
    period = 2 * np.mean(np.diff(crossings)) * 1e-3
    expected = 2 * math.pi * math.sqrt((dev.mass + hand.mass) / hand.stiffness)
    assert period == pytest.approx(expected, rel=2e-3)  # zero-crossing timing to one sample over ~9 periods


def test_two_mass_cable_mode_frequency():
    """Released from a stretched cable, motor and handle oscillate at sqrt(k_c/mu), mu the reduced mass."""
    dev = Device(two_mass=True, viscous=0.0, coulomb=0.0, cable_damping_ratio=0.0)
    plant = Plant(dev, 0.0, 1e-3, 20)
    plant.xm = 1e-5
    gap = []
    for _ in range(200):
        plant.step(0.0, FREE)
        gap.append(plant.xm - plant.x)
    crossings = np.flatnonzero(np.diff(np.sign(gap)) != 0)
    f = 1.0 / (2 * np.mean(np.diff(crossings)) * 1e-3)
    # 1 kHz sampling of a ~180 Hz mode: crossing-count estimate within 3 %
    assert f == pytest.approx(dev.cable_resonance_hz, rel=0.03)


def test_ten_and_twenty_khz_integration_agree():
    """Halving the RK4 step changes a contact transient by less than 1e-6 m (the integration has converged)."""
    hand = Hand(0.02, 0.2, 50.0)
    ends = []
    for substeps in (10, 20):
        plant = Plant(Device(), 1e-4, 1e-3, substeps, x0=-1e-3)
        arm = Arm(hand=hand, target=0.02)
        for _ in range(300):
            plant.step(-2000.0 * plant.x if plant.x > 0 else 0.0, arm)
        ends.append(plant.x)
    assert abs(ends[0] - ends[1]) < 1e-6


def test_dac_delay_holds_the_previous_command_for_its_length():
    """A pure mass from rest with the DAC delayed by d: x(T) = (T - d)^2 / (2m) for a unit command."""
    dev = Device(viscous=0.0, coulomb=0.0)
    T, delay = 1e-3, 0.4e-3
    plant = Plant(dev, 0.0, T, 10, dac_delay=delay)
    plant.step(1.0, FREE)
    assert plant.x == pytest.approx((T - delay) ** 2 / (2 * dev.mass), rel=1e-9)
    plant.step(0.0, FREE)  # the unit command is held for d into the next sample
    assert plant.v == pytest.approx(T / dev.mass, rel=1e-9)
    with pytest.raises(InvalidParameterError, match="dac_delay"):
        Plant(dev, 0.0, T, 10, dac_delay=T)


def test_dahl_friction_is_elastic_below_breakaway_and_coulomb_beyond():
    """Dahl friction, dF/dx = (f_c/z_p)(1 - F sgn(v)/f_c).

    A constant force F < f_c, approached without reversal (an overdamped device: Dahl's hysteresis makes the end
    point of an oscillating approach history-dependent), settles at x = -z_p ln(1 - F/f_c), the integral of
    dF/dx from rest; a force F > f_c slides at the steady velocity (F - f_c)/b.
    """
    dev = Device(friction="dahl", presliding=1e-5)
    plant = Plant(Device(friction="dahl", presliding=1e-5, viscous=400.0), 0.0, 1e-3, 10)
    force = 0.5 * dev.coulomb
    for _ in range(3000):
        plant.step(force, FREE)
    assert plant.x == pytest.approx(-dev.presliding * math.log(1.0 - force / dev.coulomb), rel=1e-6)
    sliding = Plant(dev, 0.0, 1e-3, 10)
    for _ in range(3000):  # 3 s, nine time constants m/b
        sliding.step(1.0, FREE)
    assert sliding.v == pytest.approx((1.0 - dev.coulomb) / dev.viscous, rel=1e-3)
    with pytest.raises(InvalidParameterError, match="Dahl"):
        Plant(Device(friction="dahl", two_mass=True), 0.0, 1e-3, 10)


def test_compliant_grip_exchanges_momentum_at_the_two_body_frequency():
    """Handle m and hand mass M on a grip spring k1 alone (no arm, no friction) oscillate at sqrt(k1 (m+M)/(m M)).

    Momentum m v + M v_h is conserved (no external force): to RK4 round-off over 2 s, 1e-12 of its swing.
    """
    hand = Hand(mass=0.2, damping=0.0, stiffness=0.0, grip_stiffness=400.0, grip_damping=0.0)
    dev = Device(viscous=0.0, coulomb=0.0)
    plant = Plant(dev, 0.0, 1e-3, 10)
    plant.xh = 1e-3  # the hand mass starts 1 mm ahead of the handle
    arm = Arm(hand=hand)
    xs, momenta = [], []
    for _ in range(2000):
        plant.step(0.0, arm)
        xs.append(plant.x - plant.xh)
        momenta.append(dev.mass * plant.v + hand.mass * plant.vh)
    crossings = np.flatnonzero(np.diff(np.sign(xs)) != 0)
    period = 2 * np.mean(np.diff(crossings)) * 1e-3
    expected = 2 * math.pi / math.sqrt(400.0 * (dev.mass + hand.mass) / (dev.mass * hand.mass))
    assert period == pytest.approx(expected, rel=5e-3)  # one sample of crossing timing over ~50 half periods
    assert np.ptp(momenta) < 1e-12


def test_compliant_grip_sensor_reads_the_grip_force_and_settles_on_the_series_spring():
    """Pushed through the grip against a held actuator force F, the handle settles on the series spring.

    There k2 k1/(k1 + k2) (x_i - x) = F, and the sensor reads F (the grip force balances the actuator).
    """
    hand = Hand(mass=0.2, damping=5.0, stiffness=100.0, grip_stiffness=500.0, grip_damping=2.0)
    dev = Device(coulomb=0.0)
    plant = Plant(dev, 1e-4, 1e-3, 10)
    arm = Arm(hand=hand, target=0.02)
    for _ in range(20000):
        plant.step(-1.0, arm)
    assert plant.hand_force(arm) == pytest.approx(1.0, rel=1e-6)
    assert 0.02 - plant.x == pytest.approx(1.0 * hand.compliance, rel=1e-6)


def test_compliant_grip_needs_a_hand_mass_and_the_rigid_slider():
    """A massless compliant hand, or one on the two-mass model, is refused with the offending value."""
    grip = Hand(mass=0.0, damping=1.0, stiffness=100.0, grip_stiffness=500.0)
    with pytest.raises(InvalidParameterError, match=r"0\.0"):
        Plant(Device(), 0.0, 1e-3, 10).step(0.0, Arm(hand=grip))
    heavy = Hand(mass=0.2, damping=1.0, stiffness=100.0, grip_stiffness=500.0)
    with pytest.raises(InvalidParameterError, match="two_mass"):
        Plant(Device(two_mass=True), 0.0, 1e-3, 10).step(0.0, Arm(hand=heavy))


@pytest.mark.parametrize("friction", ["karnopp", "dahl"])
def test_a_stiff_grip_moves_the_handle_as_the_rigid_hand_does(friction):
    """With k1 = 1e6 N/m, critically damped, the handle follows the rigid-grip hand's motion to within 1 % of it.

    The grip then stretches by F/k1 ~ 1 um against millimetres of motion; both friction models (Karnopp's stick-slip
    and Dahl's pre-sliding) act on the handle in either hand model.
    """
    rigid = Hand(mass=0.2, damping=2.0, stiffness=100.0)
    mu = 0.416 * 0.2 / 0.616
    stiff = rigid.with_grip(1e6, 2.0 * math.sqrt(1e6 * mu))
    dev = Device(friction=friction)
    paths = []
    for hand in (rigid, stiff):
        plant = Plant(dev, 1e-4, 1e-3, 10)
        arm = Arm(hand=hand, target=0.01)
        xs = []
        for k in range(1500):
            plant.step(0.5 * math.sin(2 * math.pi * 3.0 * k * 1e-3), arm)
            xs.append(plant.x)
        paths.append(np.array(xs))
    assert np.max(np.abs(paths[1] - paths[0])) < 0.01 * np.max(np.abs(paths[0]))
