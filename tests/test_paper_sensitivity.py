"""Tests of nldob.apps.paper.experiments.sensitivity: the gain sweep and the hand grid."""

import pytest

from nldob.apps.paper import linear
from nldob.apps.paper.experiments import sensitivity
from nldob.apps.paper.parameters import Hand, Parameters
from nldob.apps.paper.results import PerController, is_ordered


@pytest.mark.slow
def test_hand_grid_counts_the_hand_models_with_the_papers_ordering():
    """The count per gain is the number of grid hands whose three linearised limits satisfy CL < OL < DO."""
    p = Parameters()
    grid = sensitivity.hand_grid(p, (2, 2, 1), (15.0, 83.0))
    assert grid.size == 4
    for c, count in zip(grid.gains, grid.ordered, strict=True):
        expected = 0
        for mass in grid.masses:
            for damping in grid.dampings:
                hand = Hand(mass, damping, grid.stiffnesses[0])
                ol, cl, do = (
                    linear.stability_limit(p, kind, hand, c) for kind in ("open_loop", "closed_loop", "observer")
                )
                expected += is_ordered(PerController(ol, cl, do))
        assert count == expected


def test_gain_sweep_covers_every_hand_and_the_device_alone():
    """One observer-based limit per gain for every hand and for the device alone, which stays at 2b/((1+Kf)T)."""
    sweep = sensitivity.gain_sweep(Parameters(), 3)
    assert set(sweep.by_hand) == {*Parameters().hands.named(), "device alone, ideal amplifier"}
    assert all(len(values) == 3 for values in sweep.by_hand.values())
    assert all(abs(v / 1272.0 - 1.0) < 3e-3 for v in sweep.by_hand["device alone, ideal amplifier"])
