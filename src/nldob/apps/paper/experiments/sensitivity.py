"""Experiment 4, what the linearised stability limits depend on that the paper does not give.

- The observer gain, treated as unknown: the observer-based limit of every
  hand (and of the device alone) over a log sweep of c.
- The hand: over a grid of hand models (mass × damping × stiffness), how many
  show the paper's ordering CL < OL < DO, at each of several gains.
- The amplifier lag, and single changes (ideal amplifier, two-mass cable,
  force sensor one sample late), for each hand (the lowest across hands would
  always be the hand without a force loop and hide every force-loop effect).
"""

from __future__ import annotations

import itertools

import numpy as np

from nldob.apps.paper import linear
from nldob.apps.paper.experiments.stability import device_alone, linear_by_hand
from nldob.apps.paper.parameters import NO_HAND, Hand, Parameters
from nldob.apps.paper.resolution import Progress, Resolution
from nldob.apps.paper.results import GainSweep, HandGrid, PerController, Sensitivity, is_ordered, series_by_hand

#: Range of the observer-gain sweep [N s/m].
GAIN_RANGE = (5.0, 2000.0)
#: Ranges of the hand-model grid: mass [kg] (from none to beyond the arm), damping [N s/m], stiffness [N/m].
MASS_RANGE = (0.0, 0.6)
DAMPING_RANGE = (0.0, 7.0)
STIFFNESS_RANGE = (50.0, 300.0)
#: Range of the amplifier-lag sweep [ms].
LAG_RANGE_MS = (0.0, 0.3)


def gain_sweep(params: Parameters, points: int) -> GainSweep:
    """The observer-based limit of each hand and of the device alone (ideal amplifier) over ``points`` gains."""
    gains = tuple(float(c) for c in np.geomspace(*GAIN_RANGE, points))
    by_hand = {
        name: tuple(linear.stability_limit(params, "observer", hand, c) for c in gains)
        for name, hand in params.hands.named().items()
    }
    alone = device_alone(params)
    by_hand["device alone, ideal amplifier"] = tuple(
        linear.stability_limit(alone, "observer", NO_HAND, c) for c in gains
    )
    return GainSweep(gains=gains, by_hand=by_hand)


def hand_grid(params: Parameters, counts: tuple[int, int, int], gains: tuple[float, ...]) -> HandGrid:
    """How many hand models of the grid show the paper's ordering, at each of ``gains``."""
    masses = tuple(float(v) for v in np.linspace(*MASS_RANGE, counts[0]))
    dampings = tuple(float(v) for v in np.linspace(*DAMPING_RANGE, counts[1]))
    stiffnesses = tuple(float(v) for v in np.geomspace(*STIFFNESS_RANGE, counts[2]))
    ordered = [0] * len(gains)
    for mass, damping, stiffness in itertools.product(masses, dampings, stiffnesses):
        hand = Hand(mass, damping, stiffness)
        ol = linear.stability_limit(params, "open_loop", hand)
        cl = linear.stability_limit(params, "closed_loop", hand)
        for i, c in enumerate(gains):
            do = linear.stability_limit(params, "observer", hand, c)
            ordered[i] += is_ordered(PerController(open_loop=ol, closed_loop=cl, observer=do))
    return HandGrid(masses=masses, dampings=dampings, stiffnesses=stiffnesses, gains=gains, ordered=tuple(ordered))


def sensitivity(params: Parameters, gain: float, resolution: Resolution, progress: Progress) -> Sensitivity:
    """The gain sweep, the hand grid, the amplifier-lag sweep and the single changes."""
    progress("sensitivity: observer gain")
    gains = gain_sweep(params, resolution.sweep_points)
    progress("sensitivity: hand-model grid")
    grid = hand_grid(params, resolution.hand_grid, resolution.grid_gains)
    progress("sensitivity: amplifier lag and single changes")
    lags = tuple(float(v) for v in np.linspace(*LAG_RANGE_MS, resolution.sweep_points))
    rows = [linear_by_hand(params.replace(**{"sensors.amplifier_lag": 1e-3 * lag}), gain) for lag in lags]
    changes = {
        "baseline": params,
        "ideal amplifier (no lag)": params.replace(**{"sensors.amplifier_lag": 0.0}),
        "two-mass cable model": params.replace(**{"device.two_mass": True}),
        "force sensor one sample late": params.replace(**{"sensors.force_delay": 1}),
    }
    return Sensitivity(
        gain_sweep=gains,
        hand_grid=grid,
        lags_ms=lags,
        by_lag=series_by_hand(rows),
        single={label: linear_by_hand(p, gain) for label, p in changes.items()},
    )
