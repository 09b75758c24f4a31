"""Tests of nldob.apps.paper.experiments.timing: the observer fed the consistent torque sees no external force."""

import itertools

import numpy as np
import pytest
from scipy import signal

from nldob.apps.paper import linear
from nldob.apps.paper.experiments import timing
from nldob.apps.paper.parameters import Parameters
from nldob.apps.paper.sensors import saturate


@pytest.mark.parametrize("gain", [15.0, 83.0, 500.0])
def test_consistent_torque_gives_no_estimate_without_external_force(gain):
    """Random applied torque, no external force, backward-difference velocity: the estimate is ~0 at w = 1/2.

    For a pure mass under a zero-order hold m(v_k+1 - v_k)/T equals (u_k + u_k-1)/2 exactly; viscous friction
    leaves bT(u_k - u_k-1)/(12m), the difference of two trapezoid-rule errors, which the observer's first-order
    filter g/(1 - (1 - g) z^-1), g = cT/(m + cT), smooths. Tolerances: the RMS stays below bT RMS(Δu)/(12m) (the
    filter's gain is at most 1) and equals that filtered residual within 2 % (measured: 0.1 %; the neglected
    terms are O(bT/m) = 0.3 % of it). Fed the last interval's torque alone (w = 1), or the one before (w = 0),
    the residual is ±(u_k-1 - u_k)/2 and the estimate over a thousand times larger.
    """
    p = Parameters()
    result = timing.alignment(p, gain, 3.0)
    consistent = result.rms_by_timing[0.5]
    assert consistent < result.bound_n
    # the same random torque, its predicted residual filtered by the observer
    T, m, b = p.control.period, p.device.mass, p.device.viscous
    torque = np.array(
        [saturate(u, 4.0) for u in timing.TORQUE_STD * np.random.default_rng(p.seed).standard_normal(3000)]
    )
    residual = np.zeros(torque.size)
    residual[2:] = b * T / (12 * m) * (torque[1:-1] - torque[:-2])
    g = gain * T / (m + gain * T)
    predicted = signal.lfilter([g], [1.0, -(1.0 - g)], residual)[2:]
    assert consistent == pytest.approx(np.sqrt(np.mean(predicted**2)), rel=0.02)
    assert min(result.rms_by_timing[1.0], result.rms_by_timing[0.0]) > 1000 * consistent


@pytest.mark.slow
def test_timing_sweep_is_consistent_with_the_closed_form_at_one_half():
    """At w = 1/2 the device alone (ideal amplifier) gives 2b/((1 + Kf) T); the DAC-delay rows are per hand.

    Each starts at no delay with the hand's own limit, not the lowest across hands.
    """
    p = Parameters()
    sweep = timing.timing_sweep(p, 15.0, 5)
    assert sweep.timings == (0.0, 0.25, 0.5, 0.75, 1.0)
    assert sweep.observer_alone_by_timing[2] == pytest.approx(2 * 1.272 / (2 * 1e-3), rel=3e-3)
    assert sweep.dac_delays_ms[0] == 0.0
    assert set(sweep.by_dac_delay) == set(p.hands.named()) == set(sweep.observer_by_timing)
    for kind in ("open_loop", "observer"):
        values = sweep.by_dac_delay["none"][kind]
        assert all(later < earlier for earlier, later in itertools.pairwise(values))  # every delay lowers it
    # each hand's own row: the lagged no-hand open loop at no delay is its linearised limit
    assert sweep.by_dac_delay["none"].open_loop[0] == pytest.approx(linear.stability_limit(p, "open_loop", None))
