"""Tests of nldob.apps.paper.experiments.friction: the describing-function amplitude and what friction does."""

import math

import pytest

from nldob.apps.paper.experiments import friction, stability
from nldob.apps.paper.parameters import Hand, Parameters

#: A light test hand (rigid grip), stated here, not claimed as measured.
LIGHT = Hand(mass=0.02, damping=0.2, stiffness=50.0)


def test_needed_amplitude_is_the_describing_function_balance():
    """A* = 4 f_c / (π ω (K t_d - b - b_h)) with ω = √((K + k_h)/(m + m_h)), and none without net wall energy.

    27.7 mm for a light hand at 3200 N/m with an ideal amplifier (t_d = T/2); infinite where the hand's
    damping exceeds the wall's K t_d.
    """
    p = Parameters()
    hand = LIGHT
    omega = math.sqrt((3200.0 + 50.0) / (0.416 + 0.02))
    expected = 4 * 0.24 / (math.pi * omega * (3200.0 * 0.5e-3 - 1.272 - 0.2))
    assert friction.needed_amplitude(p, hand, 3200.0, ideal_amplifier=True) == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(0.0277, abs=1e-4)
    assert friction.needed_amplitude(p, Hand(0.5, 5.0, 100.0), 3200.0) == math.inf


def test_coulomb_friction_stops_a_vibration_the_frictionless_loop_keeps():
    """Above the frictionless limit the open loop vibrates without Coulomb friction and not with 0.24 N of it.

    At 4000 N/m, above the linearised limit with the light hand (2455 N/m); with the identified 0.24 N, A* there
    exceeds the 1 mm penetration F_max/K.
    """
    p = Parameters()
    hand = LIGHT
    assert friction.needed_amplitude(p, hand, 4000.0) > p.sensors.saturation / 4000.0
    frictionless = p.replace(**{"device.coulomb": 0.0})
    assert stability.sustained(frictionless, stability.exciting_run(frictionless, "open_loop", 4000.0, 15.0, 2.0, hand))
    assert not stability.sustained(p, stability.exciting_run(p, "open_loop", 4000.0, 15.0, 2.0, hand))
