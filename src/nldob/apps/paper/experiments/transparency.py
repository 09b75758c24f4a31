r"""Experiment 3, transparency bandwidth at the paper's wall (its Fig. 4).

A hand presses the handle into the wall with a preload and a random force
(0.5-20 Hz); the Welch estimate of :math:`T = Z_{cl}/Z_d`
(:mod:`nldob.apps.paper.transparency`) is taken from the encoder velocity and
the force sensor. Each controller runs with several independent intents and
the median bandwidth is reported (the first exit from ±3 dB is sensitive
where :math:`|T|` runs close to the band's edge).

The hand. Force feedback at :math:`K_f` is unstable at every stiffness once
the hand mass outside the sensor exceeds :math:`m/(K_f - 1)` (the sensed
force then carries :math:`-K_f m_h/(m + m_h)` times the last command, a
recursion at the Nyquist frequency), so the paper's stable run at
:math:`K_f = 2` implies a lighter hand. The hand used is the heaviest of the
set whose linearised force-feedback loop at the paper's :math:`K_f` and this
wall is stable (:func:`transparency_hand`); should none be, the gain falls
back to the paper's procedure, the highest of 0.5, 1.0, ... that is stable.

References: the rigid open-loop device, :math:`f_{-3\,dB} =
\sqrt{(1 - 1/\sqrt2) K/m}/2\pi`, and the observer as a first-order low-pass
:math:`L = c/(ms + c)` (:func:`nldob.apps.paper.transparency.observer_based`).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from nldob.apps.paper import linear, loop, transparency
from nldob.apps.paper.controllers import CONTROLLERS, ControllerKind, make_controller
from nldob.apps.paper.operators import RandomIntentOperator
from nldob.apps.paper.parameters import Hand, Parameters
from nldob.apps.paper.resolution import Progress
from nldob.apps.paper.results import PerController, Spread, Transparency, TransparencyRun

#: The preload [N]. The random force of the intent has an RMS of a few tenths of a newton: above the Coulomb
#: friction (0.24 N) it must dominate, below a quarter of the preload so that contact does not break; the
#: excitation levels of a run are in :attr:`nldob.apps.paper.resolution.Resolution.excitations`.
PRELOAD = 2.0
#: Pass band of the intent [Hz].
INTENT_BAND = (0.5, 20.0)
#: Lowest frequency of the bandwidth search [Hz]: twice the intent's lower band edge, where its power is full.
F_MIN = 1.0
#: Settling time dropped from each log [s].
SETTLE_S = 1.0


def closed_loop_gain_for(params: Parameters, hand: Hand, stiffness: float, gain: float) -> tuple[float, float]:
    """(largest stable Kf by bisection to 1e-3, the highest of 0.5, 1.0, ... up to the paper's Kf below it).

    The paper's Kf itself is returned when it is stable.
    """

    def stable(kf: float) -> bool:
        changed = params.replace(**{"control.closed_loop_force_gain": kf})
        return linear.spectral_radius(linear.loop_matrix(changed, "closed_loop", stiffness, hand, gain)) < 1.0

    lo, hi = 0.0, 20.0
    if stable(hi):
        largest = hi
    else:
        while hi - lo > 1e-3:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if stable(mid) else (lo, mid)
        largest = lo
    paper = params.control.closed_loop_force_gain
    usable = [0.5 * i for i in range(1, round(paper / 0.5) + 1) if 0.5 * i < largest]
    return largest, (usable[-1] if usable else 0.0)


def transparency_hand(params: Parameters, stiffness: float, gain: float) -> str:
    """Name of the heaviest hand (with stiffness, so it can hold a preload) stable under the paper's Kf."""
    kf = params.control.closed_loop_force_gain
    candidates = sorted(
        ((hand.mass, name) for name, hand in params.hands.named().items() if hand.stiffness > 0.0), reverse=True
    )
    for _, name in candidates:
        largest, _ = closed_loop_gain_for(params, params.hands.named()[name], stiffness, gain)
        if largest > kf:
            return name
    return candidates[-1][1]


def _runs(
    params: Parameters,
    kind: ControllerKind,
    hand: Hand,
    gain: float,
    duration: float,
    repeats: int,
    excitations: tuple[float, ...],
    force_gain: float | None = None,
) -> list[tuple[transparency.Transparency, loop.Log, np.ndarray]]:
    """The Welch estimates of ``kind`` with ``hand`` over every excitation level and independent intent."""
    T, K = params.control.period, params.control.wall_stiffness
    results = []
    for level, r in itertools.product(excitations, range(repeats)):
        seed = params.seed + 10 * (r + 1)
        offset = PRELOAD * (1.0 / K + hand.compliance)
        rng = np.random.default_rng(seed)
        operator = RandomIntentOperator(hand, duration, T, INTENT_BAND, level, offset, rng, random_force=True)
        controller = make_controller(kind, K, params, gain, force_gain=force_gain)
        log = loop.run(params, controller, operator, np.random.default_rng(seed + 1))
        keep = log.t >= SETTLE_S
        estimate = transparency.estimate(log.v_meas[keep], log.sensed[keep], K, 1.0 / T, f_min=F_MIN)
        results.append((estimate, log, keep))
    return results


def by_observer_gain(
    params: Parameters,
    hand_name: str,
    gains: tuple[float, ...],
    duration: float,
    repeats: int = 3,
    excitations: tuple[float, ...] = (0.35,),
) -> dict[float, Spread]:
    """The observer-based controller's bandwidth at each of ``gains``: median, lowest and highest over the runs.

    The same intents at every gain, so the spread is that of the runs and the change with c is the observer's.
    """
    hand = params.hands.named()[hand_name]
    out = {}
    for c in gains:
        bandwidths = [e.bandwidth_hz for e, _, _ in _runs(params, "observer", hand, c, duration, repeats, excitations)]
        out[c] = Spread(median=float(np.median(bandwidths)), low=min(bandwidths), high=max(bandwidths))
    return out


def transparency_runs(
    params: Parameters,
    gain: float,
    duration: float,
    progress: Progress,
    repeats: int = 3,
    excitations: tuple[float, ...] = (0.35,),
    gains: tuple[float, ...] = (),
) -> Transparency:
    """Welch transparency of the three controllers at the wall stiffness, ``repeats`` intents per excitation.

    The bandwidth is the median over every excitation level [N RMS] and intent; the curve shown is the run
    giving it.
    """
    K = params.control.wall_stiffness
    hand_name = transparency_hand(params, K, gain)
    hand = params.hands.named()[hand_name]
    largest, kf_cl = closed_loop_gain_for(params, hand, K, gain)
    runs = {}
    for kind in CONTROLLERS:
        progress(f"transparency: {kind} ({len(excitations)} excitations x {repeats} intents)")
        force_gain = kf_cl if kind == "closed_loop" else None
        results = _runs(params, kind, hand, gain, duration, repeats, excitations, force_gain)
        bandwidths = [estimate.bandwidth_hz for estimate, _, _ in results]
        estimate, log, keep = results[int(np.argsort(bandwidths)[len(results) // 2])]  # the run giving the median
        below = (estimate.frequency <= estimate.bandwidth_hz) & (estimate.frequency >= F_MIN)
        at = int(np.argmin(np.abs(estimate.frequency - estimate.bandwidth_hz)))
        runs[kind] = TransparencyRun(
            bandwidth_hz=float(np.median(bandwidths)),
            bandwidths_hz=tuple(bandwidths),
            excitations_n=tuple(level for level, _ in itertools.product(excitations, range(repeats))),
            frequency=estimate.frequency,
            ratio=estimate.ratio,
            coherence=estimate.coherence,
            coherence_at_bandwidth=float(estimate.coherence[at]),
            min_coherence_below=float(estimate.coherence[below].min()) if below.any() else math.nan,
            contact_fraction=float(np.mean(log.x[keep] > 0)),
            saturated_fraction=float(np.mean(np.abs(log.command[keep]) >= params.sensors.saturation)),
        )
    others = tuple(c for c in gains if c != gain)
    if others:
        progress(f"transparency: observer at {len(others)} more gains")
    chosen = runs["observer"].bandwidths_hz
    spread = Spread(median=float(np.median(chosen)), low=min(chosen), high=max(chosen))
    by_gain = {gain: spread, **by_observer_gain(params, hand_name, others, duration, repeats, excitations)}
    m, b = params.device.mass, params.device.viscous
    grid = np.linspace(0.05, 50.0, 20000)
    model = transparency.observer_based(grid, m, b, K, params.control.observer_force_gain, gain)
    return Transparency(
        runs=PerController.build(runs.__getitem__),
        hand=hand_name,
        closed_loop_force_gain=kf_cl,
        closed_loop_largest_stable_gain=largest,
        observer_model_hz=transparency.first_exit(grid, 20 * np.log10(np.abs(model)), F_MIN),
        analytic_hz=transparency.analytic_bandwidth(m, K),
        analytic_damped_hz=transparency.analytic_bandwidth(m, K, b),
        observer_by_gain=dict(sorted(by_gain.items())),
    )
