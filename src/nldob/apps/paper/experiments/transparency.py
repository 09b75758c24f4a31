r"""Experiment 3, transparency bandwidth at the paper's wall (its Fig. 4).

A hand presses the handle into the wall with a preload and a random force
(0.5-20 Hz); the Welch estimate of :math:`T = Z_{cl}/Z_d`
(:mod:`nldob.apps.paper.transparency`) is taken from the encoder velocity and
the force sensor. Each controller runs with several independent intents and
the median bandwidth is reported (the first exit from ±3 dB is sensitive
where :math:`|T|` runs close to the band's edge).

The hand. Force feedback at :math:`K_f` is unstable at every stiffness once
the hand mass outside the sensor exceeds :math:`m/(K_f - 1)`, so the paper's
stable run at :math:`K_f = 2` implies a light or compliant hand; and a run is
a linear transparency measurement only if the amplifier never clips. The
force loop's command is :math:`u = F_d + K_f (F_d + F_s)`: statically the
preload (:data:`PRELOAD`, 2 N rendered by the wall), dynamically :math:`1 +
K_f = 3` times the force error, so a random force of 0.25-0.5 N RMS (which
must dominate the 0.24 N of Coulomb friction) reaches the 2 N left of the
±4 N amplifier within a run unless the hand damps the handle's motion. The
hand is chosen among the hands sourced whole (:data:`CANDIDATES`: arm and
grip both from the literature, the headline grasp first) as the one with
the most closed-loop runs that never saturate at the paper's :math:`K_f`
(the first on ties); the bandwidths are medians over the runs that never
saturate (:attr:`~nldob.apps.paper.results.TransparencyRun.valid`), NaN
where none is valid. The saturated-run counts of every candidate are
reported, so the choice can be checked.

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
from nldob.exceptions import InvalidParameterError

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
#: The transparency hands to choose from: those whose grip and arm both come from the literature, the headline
#: grasp first (van Beek's arm behind a grip borrows the grip; the rigid arm is a limiting case).
CANDIDATES = ("fu_cavusoglu_x", "fu_cavusoglu_y", "fu_cavusoglu_z", "kuchenbecker_joystick")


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


Run = tuple[transparency.Transparency, loop.Log, np.ndarray]


def saturated_samples(params: Parameters, run: Run) -> int:
    """Samples of a run's kept part at which the amplifier clipped the command."""
    _, log, keep = run
    return int(np.count_nonzero(np.abs(log.command[keep]) >= params.sensors.saturation))


def valid_spread(params: Parameters, runs: list[Run]) -> Spread:
    """Median, lowest and highest bandwidth over the runs that never saturate (NaN if none)."""
    bandwidths = [run[0].bandwidth_hz for run in runs if saturated_samples(params, run) == 0]
    if not bandwidths:
        return Spread(median=math.nan, low=math.nan, high=math.nan)
    return Spread(median=float(np.median(bandwidths)), low=min(bandwidths), high=max(bandwidths))


def _runs(
    params: Parameters,
    kind: ControllerKind,
    hand: Hand,
    gain: float,
    duration: float,
    repeats: int,
    excitations: tuple[float, ...],
    force_gain: float | None = None,
) -> list[Run]:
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

    The same intents at every gain, so the spread is that of the runs and the change with c is the observer's;
    runs that saturate are left out (NaN if every run does).
    """
    hand = params.hands.named()[hand_name]
    return {c: valid_spread(params, _runs(params, "observer", hand, c, duration, repeats, excitations)) for c in gains}


def choose_hand(
    params: Parameters, gain: float, duration: float, repeats: int, excitations: tuple[float, ...]
) -> tuple[str, float, float, list[Run], dict[str, int]]:
    """The transparency hand: of :data:`CANDIDATES`, the one with the most closed-loop runs that never saturate.

    Returns:
        ``(hand, largest stable Kf, Kf used, its closed-loop runs, saturated closed-loop runs per candidate)``.
    """
    K = params.control.wall_stiffness
    best: tuple[int, str, float, float, list[Run]] | None = None
    saturated: dict[str, int] = {}
    for name in CANDIDATES:
        largest, kf_cl = closed_loop_gain_for(params, params.hands.named()[name], K, gain)
        runs = _runs(params, "closed_loop", params.hands.named()[name], gain, duration, repeats, excitations, kf_cl)
        saturated[name] = sum(saturated_samples(params, run) > 0 for run in runs)
        if best is None or len(runs) - saturated[name] > best[0]:
            best = (len(runs) - saturated[name], name, largest, kf_cl, runs)
    if best is None:
        raise InvalidParameterError("no transparency hand to choose from")
    _, name, largest, kf_cl, runs = best
    return name, largest, kf_cl, runs, saturated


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
    progress(f"transparency: choosing the hand, closed loop with {len(CANDIDATES)} hands")
    hand_name, largest, kf_cl, closed, saturated_by_hand = choose_hand(params, gain, duration, repeats, excitations)
    hand = params.hands.named()[hand_name]
    runs = {}
    for kind in CONTROLLERS:
        progress(f"transparency: {kind} ({len(excitations)} excitations x {repeats} intents)")
        results = closed if kind == "closed_loop" else _runs(params, kind, hand, gain, duration, repeats, excitations)
        bandwidths = [estimate.bandwidth_hz for estimate, _, _ in results]
        counts = tuple(saturated_samples(params, run) for run in results)
        median = valid_spread(params, results).median
        shown = [i for i, count in enumerate(counts) if count == 0] or list(range(len(results)))
        # the run shown: the valid run nearest the median (the median run itself for an odd count)
        pick = min(shown, key=lambda i: (abs(bandwidths[i] - median) if math.isfinite(median) else 0.0, i))
        estimate, log, keep = results[pick]
        below = (estimate.frequency <= estimate.bandwidth_hz) & (estimate.frequency >= F_MIN)
        at = int(np.argmin(np.abs(estimate.frequency - estimate.bandwidth_hz)))
        runs[kind] = TransparencyRun(
            bandwidth_hz=median,
            bandwidths_hz=tuple(bandwidths),
            saturated_samples=counts,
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
    chosen = runs["observer"]
    valid = chosen.valid_bandwidths_hz
    spread = Spread(median=chosen.bandwidth_hz, low=min(valid, default=math.nan), high=max(valid, default=math.nan))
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
        saturated_runs_by_hand=saturated_by_hand,
    )
