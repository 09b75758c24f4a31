"""Tests of nldob.apps.paper.loop: the nonlinear sampled loop against the linearised one."""

import numpy as np
import pytest

from nldob.apps.paper import linear, loop
from nldob.apps.paper.controllers import make_controller
from nldob.apps.paper.operators import Operator
from nldob.apps.paper.parameters import Hand, Parameters

#: Test hands (rigid grips): a light one and a heavier one, stated here, not claimed as measured.
LIGHT = Hand(mass=0.02, damping=0.2, stiffness=50.0)
HEAVY = Hand(mass=0.2, damping=2.0, stiffness=100.0)


def frictionless_ideal() -> Parameters:
    changes = {
        "device.coulomb": 0.0,
        "sensors.encoder_resolution": 0.0,
        "sensors.force_noise": 0.0,
        "sensors.force_resolution": 0.0,
        "sensors.saturation": 1e9,
    }
    return Parameters().replace(**changes)


@pytest.mark.parametrize(
    ("kind", "K", "delay", "hand", "offset"),
    [
        ("open_loop", 2000.0, 0.0, LIGHT, 3e-4),
        ("closed_loop", 1400.0, 0.0, LIGHT, 3e-4),
        ("observer", 1000.0, 0.0, LIGHT, 3e-4),
        ("open_loop", 1500.0, 0.5e-3, LIGHT, 3e-4),
        ("observer", 1500.0, 0.0, HEAVY, 3e-4),
        ("open_loop", 6800.0, 0.0, "fu_cavusoglu_x", 1e-5),
        ("closed_loop", 4300.0, 0.0, "fu_cavusoglu_x", 1e-5),
        ("observer", 2750.0, 0.0, "fu_cavusoglu_x", 1e-5),
        ("observer", 1300.0, 0.3e-3, "fu_cavusoglu_z", 1e-5),
        ("open_loop", 5000.0, 0.0, "fu_cavusoglu_x", 2e-5),
    ],
)
def test_growth_rate_matches_the_spectral_radius(kind, K, delay, hand, offset):
    """Without friction, quantization and saturation, contact oscillations grow at ln(rho)/T.

    rho is the linearised loop's spectral radius, an independent construction (matrix exponential vs RK4 and the
    library observer), here also with a DAC delay (fractional-delay hold vs held commands in the integrator) and
    a heavier hand, and behind a compliant grip (the hand mass a body of its own, RK4 vs the linear plant's
    extra states; the hand starts at rest against the handle, and the offset is small enough for the oscillation
    to stay inside the stiffer wall), growing or (the last) decaying. The rate is the slope of a line through the
    logarithms of every peak after 0.5 s (one dominant mode by then; a sampled peak is within cos(pi f T) of
    the true one, 6e-4 at 11 Hz). Tolerance 0.01 /s (measured agreement <= 0.003 /s); a linear model of the
    observer that takes its friction at the start of the step instead of the step's mean velocity, as the
    library does, is off by 0.019 /s at 1000 N/m.
    """
    p = frictionless_ideal().replace(**{"sensors.dac_delay": delay})
    h = p.hands.named()[hand] if isinstance(hand, str) else hand
    gain = 83.0
    n = 3001
    hold = 1.0 / K
    operator = Operator(h, np.full(n, hold + h.compliance), 1e-3, start=hold + offset)
    ctl = make_controller(kind, K, p, gain)
    log = loop.run(p, ctl, operator, np.random.default_rng(0))
    e = np.abs(log.x - hold)
    peaks = np.flatnonzero((e[1:-1] > e[:-2]) & (e[1:-1] >= e[2:])) + 1
    peaks = peaks[log.t[peaks] >= 0.5]
    rate = np.polyfit(log.t[peaks], np.log(e[peaks]), 1)[0]  # the envelope's slope, from every peak after 0.5 s
    rho = linear.spectral_radius(linear.loop_matrix(p, kind, K, h, gain))
    assert rate == pytest.approx(np.log(rho) / 1e-3, abs=0.01)


def test_log_rows_and_saturation():
    """The log has one row per operator sample and the applied command never exceeds the amplifier limit."""
    p = Parameters()
    operator = Operator(LIGHT, np.full(500, 0.05), 1e-3, start=-1e-3)
    log = loop.run(p, make_controller("closed_loop", 3000.0, p, 20.0), operator, np.random.default_rng(0))
    assert log.t.size == 500
    assert np.abs(log.command).max() <= p.sensors.saturation
