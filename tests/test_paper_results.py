"""Tests of nldob.apps.paper.results: the per-controller record."""

import math

import pytest

from nldob.apps.paper.controllers import CONTROLLERS
from nldob.apps.paper.results import (
    NonlinearSearch,
    ObserverTally,
    PerController,
    PortEnergy,
    is_ordered,
    lowest,
    lowest_hand,
    series_by_hand,
)


def test_per_controller_indexes_maps_and_keeps_the_report_order():
    """build() calls the maker per controller; [kind], items() and map() see the same values in CONTROLLERS order."""
    limits = PerController.build(lambda kind: float(len(kind)))
    assert [kind for kind, _ in limits.items()] == list(CONTROLLERS)
    assert [limits[kind] for kind in CONTROLLERS] == [9.0, 11.0, 8.0]
    assert limits.map(lambda value: 2 * value) == PerController(18.0, 22.0, 16.0)


def test_ordering_is_the_papers():
    """The paper's ordering is CL < OL < DO, strictly."""
    assert is_ordered(PerController(open_loop=2400.0, closed_loop=800.0, observer=3200.0))
    assert not is_ordered(PerController(open_loop=2400.0, closed_loop=800.0, observer=2400.0))


def test_lowest_across_hands_and_the_hand_giving_it():
    """lowest() takes the minimum per controller; stable_somewhere skips hands unstable at every K (0)."""
    by_hand = {
        "none": PerController(2000.0, 700.0, 1000.0),
        "arm": PerController(12000.0, 0.0, 19000.0),
    }
    assert lowest(by_hand) == PerController(2000.0, 0.0, 1000.0)
    assert lowest(by_hand, stable_somewhere=True) == PerController(2000.0, 700.0, 1000.0)
    assert lowest_hand(by_hand) == PerController("none", "arm", "none")


def test_quiet_above_is_the_top_of_the_on_off_range():
    """A search that vibrated at 2000 but not at 2500 (the map flips back off) has its on/off range up to 2500."""
    search = NonlinearSearch(limit=2000.0, tried=((1000.0, False), (2000.0, True), (2500.0, False), (3000.0, True)))
    assert search.quiet_above == 2500.0
    assert math.isnan(NonlinearSearch(limit=2000.0, tried=((1000.0, False), (2000.0, True))).quiet_above)


def test_series_by_hand_regroups_a_sweep_per_hand():
    """Rows of per-hand limits along a sweep become, per hand, one series per controller in sweep order."""
    first = {"a": PerController(1.0, 2.0, 3.0), "b": PerController(4.0, 5.0, 6.0)}
    rows = [first, {"a": PerController(7.0, 8.0, 9.0), "b": PerController(0.0, 0.0, 0.0)}]
    series = series_by_hand(rows)
    assert series["a"] == PerController((1.0, 7.0), (2.0, 8.0), (3.0, 9.0))
    assert series["b"].observer == (6.0, 0.0)


def test_observer_tally_counts_active_runs_and_checks_the_runs_below_the_bound():
    """Active means below minus the allowance; only runs below the bound enter the margin; none: margin NaN."""
    energies = (
        PortEnergy(stiffness=1000.0, vibrated=False, lowest_j=-1e-4, allowance_j=3e-4),  # negative, not active
        PortEnergy(stiffness=1500.0, vibrated=False, lowest_j=0.0, allowance_j=2e-4),
        PortEnergy(stiffness=5000.0, vibrated=True, lowest_j=-2e-2, allowance_j=1e-3),  # active, above the bound
    )
    tally = ObserverTally.of(energies, bound=2000.0)
    assert (tally.runs, tally.active, tally.negative, tally.lowest_j) == (3, 1, 2, -2e-2)
    assert (tally.below_bound, tally.below_bound_active) == (2, 0)
    assert tally.below_bound_margin_j == pytest.approx(2e-4)
    none_below = ObserverTally.of(energies, bound=0.0)
    assert none_below.below_bound == 0 and math.isnan(none_below.below_bound_margin_j)
    assert ObserverTally.of((), bound=2000.0).lowest_j == 0.0
