"""Tests of nldob.apps.paper.passivity: the port's passivity bound against Colgate & Schenkel and the hands."""

import math

import numpy as np
import pytest

from nldob.apps.paper import linear, passivity
from nldob.apps.paper.controllers import CONTROLLERS
from nldob.apps.paper.parameters import NO_HAND, Hand, Parameters
from nldob.exceptions import InvalidParameterError


def ideal() -> Parameters:
    return Parameters().replace(**{"sensors.amplifier_lag": 0.0})


@pytest.mark.slow
def test_ideal_virtual_wall_bound_is_colgate_and_schenkel():
    """Ideal amplifier, position feedback: the port is passive up to b > KT/2, i.e. 2b/T = 2544 N/m, within 0.05 %."""
    assert passivity.passivity_bound(ideal(), "open_loop", 15.0) == pytest.approx(2 * 1.272 / 1e-3, rel=5e-4)


@pytest.mark.slow
def test_a_dac_delay_lowers_the_bound_below_the_delayed_stability_limit():
    """A DAC delay d lowers the bound, and below Diolaiti's b/(T/2 + d), the device alone's stability limit.

    Passivity with a delay is stricter than stability: the wall's phase lag K sin(w d) makes the worst frequency
    move off w -> 0, where Colgate & Schenkel's margin b - KT/2 sits.
    """
    bounds = [
        passivity.passivity_bound(ideal().replace(**{"sensors.dac_delay": d}), "open_loop", 15.0)
        for d in (0.0, 0.25e-3, 0.5e-3)
    ]
    assert bounds[0] > bounds[1] > bounds[2]
    assert bounds[1] < 1.272 / 0.75e-3 and bounds[2] < 1.272 / 1e-3


@pytest.mark.slow
def test_a_negligible_observer_renders_one_plus_kf_times_k():
    """With c -> 0 the observer's estimate vanishes and DO is the open loop at (1 + Kf) K: 2b/((1 + Kf) T), 1 %."""
    assert passivity.passivity_bound(ideal(), "observer", 0.01) == pytest.approx(1272.0, rel=0.01)


def test_force_feedback_of_the_held_reading_is_passive_at_no_stiffness():
    """CL feeds back the hand's force held a sample: its port's real part is negative near Nyquist at any K.

    Re[(1 + Kf e^{-j w T/2}) / (j w m + b)] = (b (1 + Kf cos) - w m Kf sin) / |.|^2 < 0 at w T = pi for Kf = 2,
    so the bound is 0, as the rigid arm (unstable at every K) requires.
    """
    assert passivity.passivity_bound(Parameters(), "closed_loop", 15.0) == 0.0
    assert passivity.passivity_bound(ideal(), "closed_loop", 15.0) == 0.0


def test_the_lifted_port_is_the_device_alone_when_the_hand_pushes_nothing():
    """With zero hand force the lifted port's state map has the linearised no-hand loop's spectral radius."""
    p = Parameters()
    for kind in CONTROLLERS:
        A, _, _, _ = passivity.lifted_port(p, kind, 900.0, 15.0)
        M = linear.loop_matrix(p, kind, 900.0, NO_HAND, 15.0)
        assert linear.spectral_radius(A) == pytest.approx(linear.spectral_radius(M), rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("kind", CONTROLLERS)
def test_no_hand_has_a_limit_below_the_bound(kind):
    """Every hand of the set, and random passive hands, have linearised limits at or above the bound (headline).

    The bound is sufficient for stability with any passive hand (passivity theorem), so a hand below it would be
    a contradiction between the two independent models (lifted port vs closed loop with the hand).
    """
    p = Parameters()
    bound = passivity.passivity_bound(p, kind, 14.9)
    rng = np.random.default_rng(24)
    hands = list(p.hands.named().values())
    for _ in range(6):
        mass, damping, stiffness = rng.uniform(0.0, 0.6), rng.uniform(0.0, 20.0), rng.uniform(0.0, 800.0)
        hands.append(Hand(mass, damping, stiffness))
        hands.append(Hand(max(mass, 0.01), damping, stiffness, rng.uniform(100.0, 2000.0), rng.uniform(0.0, 5.0)))
    for hand in hands:
        assert linear.stability_limit(p, kind, hand, 14.9) >= bound * (1 - 1e-4), hand
    if kind == "open_loop":
        assert 0.0 < bound < linear.stability_limit(p, kind, NO_HAND, 14.9)


@pytest.mark.slow
def test_more_subintervals_barely_move_the_bound():
    """Holding the hand's force over 100 instead of 50 sub-intervals changes the open-loop bound by < 0.1 %."""
    p = Parameters()
    fine = passivity.SUBINTERVALS * 2

    def bound(n: int) -> float:
        low, high = 2000.0, 2150.0  # brackets the headline bound, 2.07e3 N/m
        while high / low - 1.0 > 2e-4:
            mid = math.sqrt(low * high)
            A, B, C, D = passivity.lifted_port(p, "open_loop", mid, 15.0, n)
            low, high = (mid, high) if passivity.port_margin(A, B, C, D) >= -1e-9 * np.abs(D).max() else (low, mid)
        return low

    assert bound(fine) == pytest.approx(bound(passivity.SUBINTERVALS), rel=1e-3)


def test_bad_arguments_raise():
    """An unknown controller or an unsupported force-sensor delay is refused, naming the value."""
    with pytest.raises(InvalidParameterError, match="bogus"):
        passivity.lifted_port(Parameters(), "bogus", 1000.0, 15.0)  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="2"):
        passivity.lifted_port(Parameters().replace(**{"sensors.force_delay": 2}), "closed_loop", 1000.0, 15.0)


def frictionless_unquantized() -> Parameters:
    """The device without Coulomb friction or encoder quantization: the observer's allowance is the sampling's."""
    return Parameters().replace(**{"device.coulomb": 0.0, "sensors.encoder_resolution": 0.0})


def test_passivity_observer_of_a_spring_returns_to_zero_over_a_closed_cycle():
    """A spring port f = k x driven round x = A sin(wt): E_obs(n) follows the stored energy k x(n)^2 / 2.

    Over whole cycles sampled uniformly the sum of sin(wt) cos(wt) vanishes, so E_obs is 0 to round-off there;
    between, E_obs differs from k x^2 / 2 by the sampled sum's error, within ``sampling_error``.
    """
    T, k, A, w = 1e-3, 800.0, 2e-3, 2 * math.pi * 5.0
    t = T * np.arange(3 * 200)  # three cycles of 200 samples
    x, v = A * np.sin(w * t), A * w * np.cos(w * t)
    E = passivity.passivity_observer(k * x, v, T)
    stored = 0.5 * k * x**2
    assert abs(T * np.sum(k * x * v)) < 1e-15
    assert np.max(np.abs(E - stored)) <= passivity.sampling_error(k * x, v, T)
    assert passivity.sampling_error(k * x, v, T) < 0.02 * 0.5 * k * A**2  # and the allowance is small
    allowance = passivity.observer_allowance(frictionless_unquantized(), "open_loop", k, k * x, v)
    assert E.min() >= -allowance


def test_a_wall_with_negative_damping_is_active():
    """A wall f = k x + B v with B < 0 puts out |B| A^2 w pi per cycle: E_obs falls below minus its allowance.

    The closed form over three cycles, -3 pi |B| A^2 w, is matched within the sampled sum's error.
    """
    T, k, B, A, w = 1e-3, 800.0, -0.5, 2e-3, 2 * math.pi * 5.0
    t = T * np.arange(3 * 200)
    x, v = A * np.sin(w * t), A * w * np.cos(w * t)
    force = k * x + B * v
    E = passivity.passivity_observer(force, v, T)
    assert E[-1] == pytest.approx(3 * math.pi * B * A**2 * w, abs=passivity.sampling_error(force, v, T))
    allowance = passivity.observer_allowance(frictionless_unquantized(), "open_loop", k, force, v)
    assert E.min() < -10 * allowance


def test_observer_allowance_grows_with_what_the_run_adds_to_the_linear_port():
    """Per metre travelled: (1 + Kf) K Delta / 2 of quantization, Kf (q/2 + 3 sigma) of the reading, Kf c Delta/T.

    The last two for the closed loop and the observer-based controller; the run has no power, so no sampling term.
    """
    p = Parameters().replace(**{"device.coulomb": 0.0})
    T, K, n = 1e-3, 1000.0, 1000
    force, velocity = np.zeros(n), np.full(n, 0.01)  # no power: the sampling term is 0; 1 cm travelled
    d, kf_cl, kf_do = p.sensors.encoder_resolution, p.control.closed_loop_force_gain, p.control.observer_force_gain
    assert passivity.observer_allowance(p, "open_loop", K, force, velocity) == pytest.approx(K * d / 2 * 0.01)
    reading = kf_cl * (p.sensors.force_resolution / 2 + 3 * p.sensors.force_noise)
    expected = ((1 + kf_cl) * K * d / 2 + reading) * 0.01
    assert passivity.observer_allowance(p, "closed_loop", K, force, velocity) == pytest.approx(expected)
    expected = ((1 + kf_do) * K * d / 2 + kf_do * 15.0 * d / T) * 0.01
    assert passivity.observer_allowance(p, "observer", K, force, velocity, 15.0) == pytest.approx(expected)


def test_passivity_observer_refuses_mismatched_or_non_finite_records():
    """Unequal shapes, a zero period and a NaN sample are refused with one-line errors."""
    with pytest.raises(InvalidParameterError, match="equal 1-D"):
        passivity.passivity_observer(np.zeros(3), np.zeros(4), 1e-3)
    with pytest.raises(InvalidParameterError, match="period"):
        passivity.passivity_observer(np.zeros(3), np.zeros(3), 0.0)
    with pytest.raises(InvalidParameterError, match="sample 1"):
        passivity.passivity_observer(np.array([0.0, math.nan, 1.0]), np.zeros(3), 1e-3)
