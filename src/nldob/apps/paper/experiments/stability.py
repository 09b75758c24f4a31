r"""Experiment 2, stability against a virtual wall (the paper's Sec. 4), for every hand.

Nonlinear: the smallest wall stiffness at which the exciting operator leaves
a sustained vibration, searched on a log grid and refined by bisection in
:math:`\ln K`, for each hand; the lowest across hands is what a person
trying to provoke vibration finds. Linearised: the smallest stiffness at
which the sampled-data loop's spectral radius reaches 1
(:mod:`nldob.apps.paper.linear`), per hand and for the device alone, and the
passivity bound below which every passive hand is stable
(:mod:`nldob.apps.paper.passivity`), checked
against the closed forms of the device alone: :math:`2b/T` (Colgate &
Schenkel 1997), :math:`b/(T/2 + t_d)` with one sample of delay (Diolaiti et
al. 2006), :math:`2b/((1+K_f)T)` for force feedback, the hand-mass limit
:math:`m/(K_f - 1)` and the quantization bound :math:`2f_c/\Delta` (Abbott &
Okamura 2005).

The paper tested four stiffnesses; a limit :math:`K^*` reads on that grid as
the interval :math:`(K_{i-1}, K_i]` with :math:`K_i` the first tested
stiffness at or above :math:`K^*` (:func:`grid_interval`).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from scipy import signal

from nldob.apps.paper import linear, loop, passivity
from nldob.apps.paper.controllers import ControllerKind, make_controller
from nldob.apps.paper.operators import ExcitingOperator
from nldob.apps.paper.parameters import FU_CAVUSOGLU_GRIP_RANGE, NO_HAND, Hand, Parameters
from nldob.apps.paper.resolution import Progress, Resolution
from nldob.apps.paper.results import Checks, NonlinearSearch, PerController, PortEnergy, Stability, VibrationMap

#: A vibration is sustained if, in the operator's final quiet second, the part of the handle's motion or of the
#: command above this corner [Hz] keeps, over the last half second, this fraction of its RMS over the half
#: before: a decay slower than 0.1 /s. (A mode decaying at r is flagged once K t_d > b + b_h - 2 (m + m_h) r,
#: so the detected limit sits about 2 (m + m_h) 0.1 / t_d below the true one: 150 N/m for the light grasp.)
VIBRATION_CORNER_HZ = 5.0
SUSTAINED_RATIO = 0.95
#: ... and the motion exceeds this many encoder counts RMS, or the command this RMS [N]: a quarter of the
#: amplifier's range, above the dither K Δ / 2 that one count of quantization causes anywhere in the searched
#: range. The command catches the force loop's buzz at the sampling frequency, far below one count of motion.
SUSTAINED_COUNTS = 2.0
SUSTAINED_COMMAND_N = 1.0
#: The hand of the headline: Fu & Cavusoglu's pen grasp along X (left-right), a grasp of a small handle moved in the
#: frontal plane, as on the paper's slider. Every hand's numbers are reported beside it, never mixed into it.
HEADLINE_HAND = "fu_cavusoglu_x"
#: The stiffnesses the paper tested [N/m].
PAPER_GRID: tuple[float, ...] = (800.0, 1600.0, 2400.0, 3200.0)


def grid_interval(limit: float, grid: tuple[float, ...] = PAPER_GRID) -> tuple[float, float | None]:
    """The interval (low, high] of tested stiffnesses that contains ``limit``; high ``None`` above the grid.

    ``limit`` 0 (unstable at every stiffness) reads as (0, first]; ``inf`` (none found) as (last, None).
    """
    if not math.isnan(limit):
        for i, stiffness in enumerate(grid):
            if limit <= stiffness:
                return (grid[i - 1] if i else 0.0, stiffness)
    return (grid[-1], None)


def _halves(signal_: np.ndarray, t: np.ndarray) -> tuple[float, float]:
    """RMS over the half second before the last, and over the last half second."""
    end = t[-1]
    last = t >= end - 0.5
    early = float(np.sqrt(np.mean(signal_[(t >= end - 1.0) & ~last] ** 2)))
    return early, float(np.sqrt(np.mean(signal_[last] ** 2)))


def exciting_run(
    params: Parameters,
    kind: ControllerKind,
    stiffness: float,
    gain: float,
    duration: float,
    hand: Hand,
    push: float = 1.0,
    tap: float = 1.0,
    seed: int = 0,
) -> loop.Log:
    """One exciting-operator run with ``hand`` (``push``, ``tap`` [N]); ``seed`` is added to the parameters' seed."""
    T = params.control.period
    operator = ExcitingOperator(hand, duration, T, push=push, tap=tap)
    controller = make_controller(kind, stiffness, params, gain)
    return loop.run(params, controller, operator, np.random.default_rng(params.seed + seed))


def sustained(params: Parameters, log: loop.Log) -> bool:
    """Whether an exciting run's log ends in a sustained vibration.

    The parts of the handle position and of the command above :data:`VIBRATION_CORNER_HZ` (2nd-order
    Butterworth high-pass, ``sosfiltfilt``) are compared over the two halves of the operator's final quiet
    second; a vibration is sustained if the motion exceeds :data:`SUSTAINED_COUNTS` encoder counts RMS or the
    command :data:`SUSTAINED_COMMAND_N` RMS, and keeps at least :data:`SUSTAINED_RATIO` of its first half's RMS.
    """
    sos = signal.butter(2, VIBRATION_CORNER_HZ, btype="highpass", fs=1.0 / params.control.period, output="sos")
    thresholds = (SUSTAINED_COUNTS * params.sensors.encoder_resolution, SUSTAINED_COMMAND_N)
    for record, threshold in zip((log.x, log.command), thresholds, strict=True):
        early, late = _halves(signal.sosfiltfilt(sos, record), log.t)
        if late > threshold and late >= SUSTAINED_RATIO * early:
            return True
    return False


def port_energy(
    params: Parameters, kind: ControllerKind, stiffness: float, gain: float, log: loop.Log, vibrated: bool
) -> PortEnergy:
    """The passivity observer on a run's port (the hand's force on the handle, the handle's velocity)."""
    energy = passivity.passivity_observer(log.force, log.v, params.control.period)
    allowance = passivity.observer_allowance(params, kind, stiffness, log.force, log.v, gain)
    return PortEnergy(stiffness, vibrated, min(0.0, float(energy.min())), allowance)


def nonlinear_limit(
    params: Parameters,
    kind: ControllerKind,
    gain: float,
    resolution: Resolution,
    hand: Hand,
    below: float = math.inf,
) -> NonlinearSearch:
    """Smallest stiffness with a sustained vibration: log grid over the search range, then bisection in ln K.

    The limit is 0 if the loop vibrates already at the lowest stiffness searched. With ``below`` the grid stops
    there (a limit above it is reported as ``inf``), for a search that only needs the lowest of several.
    """
    low, high = resolution.stability_range
    tried: list[tuple[float, bool]] = []
    energies: list[PortEnergy] = []

    def unstable(K: float) -> bool:
        log = exciting_run(params, kind, K, gain, resolution.stability_s, hand)
        found = sustained(params, log)
        tried.append((K, found))
        energies.append(port_energy(params, kind, K, gain, log, found))
        return found

    previous: float | None = None
    limit = math.inf
    grid = [float(K) for K in np.geomspace(low, high, resolution.stability_points) if K < below]
    if low < below <= high:
        grid.append(below)  # a limit between the last grid point and ``below`` is not missed
    for K in grid:
        if unstable(K):
            limit = 0.0
            if previous is not None:
                lo, hi = previous, K
                for _ in range(resolution.bisections):
                    mid = math.sqrt(lo * hi)
                    lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
                limit = hi
            break
        previous = K
    ordered = tuple(sorted(energies, key=lambda e: e.stiffness))
    return NonlinearSearch(limit=limit, tried=tuple(sorted(tried)), energies=ordered)


def nonlinear_by_hand(
    params: Parameters, gain: float, resolution: Resolution, progress: Progress, label: str = ""
) -> dict[str, PerController[NonlinearSearch]]:
    """The nonlinear searches of the three controllers for every hand of ``params``."""

    def searches(hand: Hand) -> PerController[NonlinearSearch]:
        return PerController.build(lambda kind: nonlinear_limit(params, kind, gain, resolution, hand))

    out = {}
    for name, hand in params.hands.named().items():
        progress(f"stability{label}: nonlinear searches, hand {name}")
        out[name] = searches(hand)
    return out


def lowest_search(
    params: Parameters, kind: ControllerKind, gain: float, resolution: Resolution
) -> tuple[NonlinearSearch, str]:
    """The search giving the lowest nonlinear limit across the hands of ``params``, and the hand giving it.

    Hands are searched in the order of their linearised limits, each only below the lowest limit found so far.
    """
    hands = params.hands.named()
    order = sorted(hands, key=lambda name: linear.stability_limit(params, kind, hands[name], gain))
    best, who = NonlinearSearch(limit=math.inf, tried=()), order[0]
    for name in order:
        search = nonlinear_limit(params, kind, gain, resolution, hands[name], below=best.limit)
        if search.limit < best.limit:
            best, who = search, name
    return best, who


def linear_by_hand(params: Parameters, gain: float) -> dict[str, PerController[float]]:
    """The linearised limits of the three controllers for every hand of ``params``."""

    def limits(hand: Hand) -> PerController[float]:
        return PerController.build(lambda kind: linear.stability_limit(params, kind, hand, gain))

    return {name: limits(hand) for name, hand in params.hands.named().items()}


def vibration_map(params: Parameters, gain: float, resolution: Resolution, hand: str = HEADLINE_HAND) -> VibrationMap:
    """Every controller at each protocol stiffness, with every push force, tap size and seed: which vibrate.

    Instead of one bisected number, which the on/off pattern of the vibration against K lets land anywhere in
    the range where it flips, the fraction of runs that vibrate and the lowest stiffness at which any does.
    """
    stiffnesses = tuple(float(K) for K in np.geomspace(*resolution.stability_range, resolution.protocol_points))
    cases = list(itertools.product(resolution.protocol_pushes, resolution.protocol_taps, resolution.protocol_seeds))
    chosen = params.hands.named()[hand]
    duration = resolution.stability_s

    def fractions(kind: ControllerKind) -> tuple[float, ...]:
        counts = [
            sum(sustained(params, exciting_run(params, kind, K, gain, duration, chosen, p, t, s)) for p, t, s in cases)
            for K in stiffnesses
        ]
        return tuple(count / len(cases) for count in counts)

    fraction = PerController.build(fractions)
    return VibrationMap(
        hand=hand,
        stiffnesses=stiffnesses,
        pushes=resolution.protocol_pushes,
        taps=resolution.protocol_taps,
        seeds=resolution.protocol_seeds,
        fraction=fraction,
        first=fraction.map(lambda row: next((K for K, f in zip(stiffnesses, row, strict=True) if f > 0), math.inf)),
    )


def grip_sweep(params: Parameters, gain: float, points: int = 7) -> dict[float, PerController[float]]:
    """The linearised limits of van Beek's arm behind grips of stiffness k1 over Fu & Cavusoglu's 95 % range.

    No source gives the grip of that arm, so it is reported as a sweep (``points`` log-spaced stiffnesses,
    the grip damping kept at the hand's own).
    """
    arm = params.hands.van_beek_arm_compliant

    def limits(k1: float) -> PerController[float]:
        hand = arm.with_grip(k1, arm.grip_damping)
        return PerController.build(lambda kind: linear.stability_limit(params, kind, hand, gain))

    return {float(k1): limits(float(k1)) for k1 in np.geomspace(*FU_CAVUSOGLU_GRIP_RANGE, points)}


def device_alone(params: Parameters) -> Parameters:
    """``params`` with an ideal amplifier, for the closed forms of the device alone."""
    return params.replace(**{"sensors.amplifier_lag": 0.0})


def checks(params: Parameters, gain: float) -> Checks:
    """The closed forms and the linearised loop's values for them."""
    alone = device_alone(params)
    b, T, m = params.device.viscous, params.control.period, params.device.mass
    kf_cl, kf_do = params.control.closed_loop_force_gain, params.control.observer_force_gain
    return Checks(
        passivity_bound=params.passivity_bound,
        linear_open_loop=linear.stability_limit(alone, "open_loop", NO_HAND),
        delay_bound=b / (1.5 * T),
        linear_one_sample_delay=linear.stability_limit(alone, "open_loop", NO_HAND, position_delay=1),
        force_feedback_bound=2.0 * b / ((1.0 + kf_cl) * T),
        observer_bound=2.0 * b / ((1.0 + kf_do) * T),
        hand_mass_limit=m / (kf_cl - 1.0) if kf_cl > 1.0 else math.inf,
        quantization_bound=2.0 * params.device.coulomb / params.sensors.encoder_resolution,
    )


def stability(
    params: Parameters, gain: float, resolution: Resolution, progress: Progress, gains: tuple[float, ...]
) -> Stability:
    """Nonlinear and linearised limits for every hand, the device alone (also at each of ``gains``), the checks."""
    nonlinear = nonlinear_by_hand(params, gain, resolution, progress)
    alone = device_alone(params)
    return Stability(
        nonlinear=nonlinear,
        linear=linear_by_hand(params, gain),
        linear_device_alone=PerController.build(lambda kind: linear.stability_limit(alone, kind, NO_HAND, gain)),
        observer_device_alone_by_gain={c: linear.stability_limit(alone, "observer", NO_HAND, c) for c in gains},
        checks=checks(params, gain),
        passivity=PerController.build(lambda kind: passivity.passivity_bound(params, kind, gain)),
        vibration=vibration_map(params, gain, resolution),
        grip_sweep=grip_sweep(params, gain),
    )
