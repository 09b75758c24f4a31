"""Tests of nldob.apps.paper.parameters: one place for every value, unit and source."""

import dataclasses

import pytest

from nldob.apps.paper.parameters import NO_HAND, SOURCES, Parameters, fu_cavusoglu, table
from nldob.exceptions import InvalidParameterError


def _leaves(record, prefix=""):
    """Dotted names of every non-dataclass field below ``record``."""
    names: set[str] = set()
    for f in dataclasses.fields(record):
        value = getattr(record, f.name)
        names |= _leaves(value, f"{prefix}{f.name}.") if dataclasses.is_dataclass(value) else {prefix + f.name}
    return names


def test_every_field_has_a_unit_and_a_source():
    """Each leaf field of the parameters (hands included) appears in SOURCES, with a non-empty unit and source."""
    params = Parameters()
    names = _leaves(params)
    assert names == set(SOURCES)
    assert all(unit and source for unit, source in SOURCES.values())
    assert len(table(params)) == len(SOURCES)


def test_paper_values():
    """The device is the paper's identified slider at 1 kHz with a 4 N amplifier."""
    p = Parameters()
    assert (p.device.mass, p.device.viscous, p.device.coulomb) == (0.416, 1.272, 0.24)
    assert p.control.period == 1e-3 and p.sensors.saturation == 4.0
    assert p.passivity_bound == pytest.approx(2544.0)


def test_replace_changes_one_dotted_field_and_rejects_unknown_ones():
    """replace() returns a copy with the dotted field changed; an unknown name raises."""
    p = Parameters()
    q = p.replace(**{"device.viscous": 2.0})
    assert q.device.viscous == 2.0 and p.device.viscous == 1.272
    assert q.passivity_bound == pytest.approx(4000.0)
    with pytest.raises(InvalidParameterError, match=r"device\.nope"):
        p.replace(**{"device.nope": 1.0})
    deep = p.replace(**{"hands.arm.mass": 0.3})
    assert deep.hands.arm.mass == 0.3 and deep.hands.arm.damping == p.hands.arm.damping and p.hands.arm.mass == 0.554
    with pytest.raises(InvalidParameterError, match=r"hands\.arm\.mass\.x"):
        p.replace(**{"hands.arm.mass.x": 1.0})


def test_hands_are_the_sourced_ones_with_the_rigid_arm_as_the_limiting_case():
    """The hand set holds the literature's values as transcribed (ledger rows HAP-25 and HAP-26, van Beek Fig. 3).

    Kuchenbecker's joystick user: k = 40 N/m, b = 23 N s/m, 14 g; Fu & Cavusoglu's Table II per axis:
    (M, k1, k2, b1, b2); van Beek's arm behind Fu & Cavusoglu's X grip, and bolted on (rigid, the limit).
    """
    hands = Parameters().hands.named()
    assert list(hands) == [
        "none",
        "kuchenbecker_joystick",
        "fu_cavusoglu_x",
        "fu_cavusoglu_y",
        "fu_cavusoglu_z",
        "van_beek_arm_compliant",
        "arm",
    ]
    assert hands["none"] == NO_HAND
    joystick = hands["kuchenbecker_joystick"]
    assert (joystick.mass, joystick.damping, joystick.stiffness, joystick.compliant) == (0.014, 23.0, 40.0, False)
    table = {
        "x": (0.218, 379.5, 78.75, 1.839, 4.645),
        "y": (0.269, 552.4, 105.3, 3.609, 6.430),
        "z": (0.204, 769.9, 271.7, 0.776, 18.06),
    }
    for axis, (mass, k1, k2, b1, b2) in table.items():
        hand = hands[f"fu_cavusoglu_{axis}"]
        got = (hand.mass, hand.grip_stiffness, hand.stiffness, hand.grip_damping, hand.damping)
        assert got == (mass, k1, k2, b1, b2)
        assert hand.compliance == pytest.approx(1.0 / k1 + 1.0 / k2)
    arm, behind = hands["arm"], hands["van_beek_arm_compliant"]
    assert (arm.mass, arm.damping, arm.stiffness, arm.compliant) == (0.554, 6.45, 135.0, False)
    assert (behind.mass, behind.damping, behind.stiffness) == (0.554, 6.45, 135.0)
    assert (behind.grip_stiffness, behind.grip_damping) == (379.5, 1.839)
    with pytest.raises(InvalidParameterError, match="'w'"):
        fu_cavusoglu("w")


def test_every_hand_field_has_a_source():
    """SOURCES documents every field of every hand, and no hand's source says it is an assumption."""
    for name, hand in Parameters().hands.named().items():
        if name == "none":
            continue
        for f in dataclasses.fields(hand):
            _unit, source = SOURCES[f"hands.{name}.{f.name}"]
            assert "assumption" not in source


def test_velocity_noise_formula():
    """sigma_v = Delta / (T sqrt 6), about 12.8 mm/s for a 31.4 um encoder at 1 kHz."""
    assert Parameters().velocity_noise == pytest.approx(12.8e-3, rel=0.01)
