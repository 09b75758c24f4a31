"""Tests of nldob.apps.paper.operators."""

import numpy as np
import pytest
from scipy import signal

from nldob.apps.paper.operators import ExcitingOperator, RandomIntentOperator
from nldob.apps.paper.parameters import NO_HAND, Parameters
from nldob.exceptions import InvalidParameterError


def test_random_intent_has_the_requested_rms_and_band():
    """After the ramp the intent is offset + noise of the given RMS with its power inside the band."""
    op = RandomIntentOperator(Parameters().hands.arm, 60.0, 1e-3, (0.5, 20.0), 0.003, 0.01, np.random.default_rng(0))
    part = op.target[1000:] - 0.01
    assert np.std(part) == pytest.approx(0.003, rel=0.05)
    f, psd = signal.welch(part, fs=1000.0, nperseg=8192)
    inside = psd[(f >= 0.5) & (f <= 20.0)].sum() / psd.sum()
    assert inside > 0.9


def test_exciting_script_pushes_taps_and_lets_go():
    """A pen grasp pushes (target behind the wall by push (1/k2 + 1/k1)), taps three times, releases once, is quiet."""
    hand = Parameters().hands.fu_cavusoglu_x
    op = ExcitingOperator(hand, 5.0, 1e-3)
    assert op.target[-1] == pytest.approx(1.0 / hand.stiffness + 1.0 / hand.grip_stiffness) and op.start < 0.0
    taps = np.flatnonzero(np.diff((op.tap > 0).astype(int)) == 1)
    assert len(taps) == 3
    assert (~op.attached).sum() == 30
    quiet = np.arange(len(op)) * 1e-3 >= op.quiet_from
    assert not op.tap[quiet].any() and op.attached[quiet].all()
    with pytest.raises(InvalidParameterError):
        ExcitingOperator(Parameters().hands.fu_cavusoglu_x, 1.0, 1e-3)


def test_without_a_hand_the_script_pushes_with_a_force():
    """With no hand (no stiffness) the push is a force ramped to `push`, plus the taps, and stops while let go."""
    op = ExcitingOperator(NO_HAND, 5.0, 1e-3, push=1.0, tap=0.5)
    quiet = np.arange(len(op)) * 1e-3 >= op.quiet_from
    assert np.allclose(op.tap[quiet], 1.0) and np.allclose(op.target, op.start)
    assert op.tap.max() == pytest.approx(1.5)


def test_random_force_intent_has_the_requested_rms_whatever_the_hand():
    """With random_force the random part (N RMS) goes to the hand's force and the intended position holds still."""
    hand = Parameters().hands.kuchenbecker_joystick
    op = RandomIntentOperator(hand, 30.0, 1e-3, (0.5, 20.0), 0.35, 0.02, np.random.default_rng(1), random_force=True)
    after = slice(1000, None)
    assert np.std(op.tap[after]) == pytest.approx(0.35, rel=0.05)
    assert np.allclose(op.target[after], 0.02)
