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
