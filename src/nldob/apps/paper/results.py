"""The results of the reproduction as typed, immutable records.

The experiments (:mod:`nldob.apps.paper.experiments`) build these; the report
(:mod:`nldob.apps.paper.report`) only reads them. Stability limits are wall
stiffnesses in N/m: ``inf`` means no instability up to the searched maximum,
``0`` an instability at every stiffness.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Generic, TypeVar

import numpy as np

from nldob.apps.paper.controllers import CONTROLLERS, ControllerKind
from nldob.apps.paper.parameters import Parameters
from nldob.apps.paper.resolution import Resolution
from nldob.typing import Vector

T = TypeVar("T")
U = TypeVar("U")


@dataclass(frozen=True)
class PerController(Generic[T]):
    """One value for each of the three controllers."""

    open_loop: T
    closed_loop: T
    observer: T

    @classmethod
    def build(cls, make: Callable[[ControllerKind], T]) -> PerController[T]:
        """``make(kind)`` for each controller."""
        return cls(make("open_loop"), make("closed_loop"), make("observer"))

    def __getitem__(self, kind: ControllerKind) -> T:
        """The value of controller ``kind``."""
        if kind == "open_loop":
            return self.open_loop
        if kind == "closed_loop":
            return self.closed_loop
        return self.observer

    def items(self) -> list[tuple[ControllerKind, T]]:
        """``(kind, value)`` pairs in report order."""
        return [(kind, self[kind]) for kind in CONTROLLERS]

    def map(self, function: Callable[[T], U]) -> PerController[U]:
        """``function`` applied to each value."""
        return PerController(function(self.open_loop), function(self.closed_loop), function(self.observer))


def is_ordered(limits: PerController[float]) -> bool:
    """The paper's ordering of the stability limits, CL < OL < DO (strict)."""
    return limits.closed_loop < limits.open_loop < limits.observer


# ------------------------------------------------------------------ experiment 1
@dataclass(frozen=True)
class GainRow:
    """Errors of the estimate at one observer gain (against the true hand force, both logs pooled).

    Attributes:
        gain: Observer constant c [N s/m].
        cutoff_hz: Cut-off c/(2πm) [Hz].
        noise_rms_n: RMS of measured-minus-ideal-encoder estimate (quantization noise) [N].
        predicted_noise_n: c σ_v, the noise predicted from the velocity noise [N].
        tracking_rms_n: RMS error with an ideal encoder [N].
        total_rms_n: RMS error with the quantized encoder [N].
    """

    gain: float
    cutoff_hz: float
    noise_rms_n: float
    predicted_noise_n: float
    tracking_rms_n: float
    total_rms_n: float


@dataclass(frozen=True)
class GainTradeoff:
    """The observer-gain sweep and the gain chosen from it (``rows`` empty if the gain was given)."""

    rows: tuple[GainRow, ...]
    chosen: float


@dataclass(frozen=True)
class EstimationCase:
    """Estimate against the sensor in one log.

    Attributes:
        rms_n: RMS error against the force sensor [N].
        peak_n: Peak error against the force sensor [N].
        lag_ms: Lag of the estimate behind the sensor [ms].
        sensed_rms_n: RMS of the sensed force [N].
        rms_vs_true_n: RMS error against the true hand force [N].
        saturated_fraction: Fraction of samples with a saturated command.
        t: Sample times [s].
        sensed: Force-sensor reading [N].
        estimate: Observer estimate (limited) [N].
    """

    rms_n: float
    peak_n: float
    lag_ms: float
    sensed_rms_n: float
    rms_vs_true_n: float
    saturated_fraction: float
    t: Vector
    sensed: Vector
    estimate: Vector


@dataclass(frozen=True)
class Estimation:
    """Figs. 2-3: free space and the virtual wall."""

    free: EstimationCase
    wall: EstimationCase


# ------------------------------------------------------------------ experiment 2
@dataclass(frozen=True)
class PortEnergy:
    """The time-domain passivity observer on one simulated run (:func:`nldob.apps.paper.passivity.passivity_observer`).

    Attributes:
        stiffness: Wall stiffness of the run [N/m].
        vibrated: Whether the run ended in a sustained vibration.
        lowest_j: The most negative observed energy E_obs over the run (0 if it never falls below zero) [J].
        allowance_j: What quantization and the sampled sum can account for, at most (``observer_allowance``) [J].
    """

    stiffness: float
    vibrated: bool
    lowest_j: float
    allowance_j: float

    @property
    def active(self) -> bool:
        """Whether the port was active: E_obs fell below minus the allowance at some sample."""
        return self.lowest_j < -self.allowance_j


@dataclass(frozen=True)
class ObserverTally:
    """The passivity observer over a set of runs, and its consistency with a passivity bound.

    Attributes:
        runs: Number of runs.
        active: Runs whose port was active (E_obs below minus its allowance at some sample).
        negative: Runs whose E_obs fell below zero at some sample (Hannaford & Ryu's threshold of zero).
        lowest_j: The most negative E_obs over the runs (0 if none fell below zero) [J].
        below_bound: Runs at a stiffness below the passivity bound.
        below_bound_active: Of those, the runs that were active (0 if the bound holds).
        below_bound_margin_j: Over those, the smallest E_obs + allowance (>= 0 if the bound holds; NaN if none) [J].
    """

    runs: int
    active: int
    negative: int
    lowest_j: float
    below_bound: int
    below_bound_active: int
    below_bound_margin_j: float

    @classmethod
    def of(cls, energies: tuple[PortEnergy, ...], bound: float) -> ObserverTally:
        """Tally ``energies`` against the passivity ``bound`` [N/m]."""
        below = [e for e in energies if e.stiffness < bound]
        return cls(
            runs=len(energies),
            active=sum(e.active for e in energies),
            negative=sum(e.lowest_j < 0.0 for e in energies),
            lowest_j=min((e.lowest_j for e in energies), default=0.0),
            below_bound=len(below),
            below_bound_active=sum(e.active for e in below),
            below_bound_margin_j=min((e.lowest_j + e.allowance_j for e in below), default=math.nan),
        )


@dataclass(frozen=True)
class NonlinearSearch:
    """A search for the smallest stiffness with a sustained vibration in the nonlinear loop.

    Attributes:
        limit: The limit [N/m]: ``inf`` if none in the searched range, 0 if the loop vibrates already at the
            lowest stiffness searched.
        tried: ``(stiffness, whether it vibrated)`` of every run, by stiffness.
        energies: The passivity observer on every run, by stiffness.
    """

    limit: float
    tried: tuple[tuple[float, bool], ...]
    energies: tuple[PortEnergy, ...] = ()

    @property
    def quiet_above(self) -> float:
        """The highest stiffness tried above the limit that did not vibrate (NaN if none): the on/off range's top.

        The vibration flips on and off with K, so a limit found by grid and bisection can land anywhere between
        the limit and this value.
        """
        above = [K for K, found in self.tried if not found and K > self.limit]
        return max(above) if above else math.nan


@dataclass(frozen=True)
class Checks:
    """Closed forms of the sampled-data loop and the linearised loop's values for them (device alone).

    Attributes:
        passivity_bound: 2b/T [N/m].
        linear_open_loop: Linearised open loop, ideal amplifier [N/m].
        delay_bound: b/(T/2 + T), one sample of position delay [N/m].
        linear_one_sample_delay: Linearised open loop with it [N/m].
        force_feedback_bound: 2b/((1 + Kf) T) at the closed loop's Kf [N/m].
        observer_bound: 2b/((1 + Kf) T) at the observer-based controller's Kf [N/m].
        hand_mass_limit: m/(Kf - 1): force feedback is unstable at every K with more hand mass [kg].
        quantization_bound: 2 f_c/Δ [N/m].
    """

    passivity_bound: float
    linear_open_loop: float
    delay_bound: float
    linear_one_sample_delay: float
    force_feedback_bound: float
    observer_bound: float
    hand_mass_limit: float
    quantization_bound: float


@dataclass(frozen=True)
class VibrationMap:
    """The robust nonlinear protocol: the fraction of exciting runs that vibrate, against the wall stiffness.

    Attributes:
        hand: Name of the hand of every run.
        stiffnesses: Wall stiffnesses [N/m].
        pushes: Push forces [N].
        taps: Tap sizes [N].
        seeds: Seeds of the force-sensor noise.
        fraction: Per controller, the fraction of the pushes x taps x seeds runs that vibrate, per stiffness.
        first: Per controller, the lowest stiffness at which any run vibrates (``inf``: none) [N/m].
    """

    hand: str
    stiffnesses: tuple[float, ...]
    pushes: tuple[float, ...]
    taps: tuple[float, ...]
    seeds: tuple[int, ...]
    fraction: PerController[tuple[float, ...]]
    first: PerController[float]

    @property
    def runs(self) -> int:
        """Runs per stiffness and controller."""
        return len(self.pushes) * len(self.taps) * len(self.seeds)


@dataclass(frozen=True)
class Stability:
    """Stability limits per hand, their lowest, and the closed-form checks.

    Attributes:
        nonlinear: Nonlinear-loop searches by hand name.
        linear: Linearised limits by hand name.
        linear_device_alone: Linearised limits of the device alone with an ideal amplifier, the paper's Kf.
        observer_device_alone_by_gain: The same for the observer-based controller, by observer gain.
        checks: The closed forms.
        passivity: The passivity bound of each controller at the headline conditions, a stiffness below which
            the loop is stable with any passive hand (:mod:`nldob.apps.paper.passivity`) [N/m].
        vibration: The robust protocol's vibration fractions with the headline hand.
        grip_sweep: Linearised limits of van Beek's arm behind a grip of stiffness k1, by k1 [N/m].
    """

    nonlinear: dict[str, PerController[NonlinearSearch]]
    linear: dict[str, PerController[float]]
    linear_device_alone: PerController[float]
    observer_device_alone_by_gain: dict[float, float]
    checks: Checks
    passivity: PerController[float]
    vibration: VibrationMap
    grip_sweep: dict[float, PerController[float]] = field(default_factory=dict)

    @property
    def headline(self) -> PerController[float]:
        """The nonlinear limits of the headline hand (one hand for all three controllers, never mixed)."""
        return self.nonlinear[self.vibration.hand].map(lambda search: search.limit)

    @property
    def headline_linear(self) -> PerController[float]:
        """The linearised limits of the headline hand."""
        return self.linear[self.vibration.hand]

    @property
    def observer(self) -> PerController[dict[str, ObserverTally]]:
        """The passivity observer on every nonlinear search's runs, per controller and hand."""
        return PerController.build(
            lambda kind: {
                hand: ObserverTally.of(searches[kind].energies, self.passivity[kind])
                for hand, searches in self.nonlinear.items()
            }
        )

    @property
    def lowest(self) -> PerController[float]:
        """The lowest nonlinear limit across hands: what a person trying to provoke vibration finds."""
        return lowest({hand: searches.map(lambda search: search.limit) for hand, searches in self.nonlinear.items()})

    @property
    def lowest_linear(self) -> PerController[float]:
        """The lowest linearised limit across hands."""
        return lowest(self.linear)


def lowest(by_hand: dict[str, PerController[float]], stable_somewhere: bool = False) -> PerController[float]:
    """Per controller, the minimum over hands; with ``stable_somewhere``, over the hands whose limit is not 0.

    The second form keeps a sensitivity readable when one hand (the arm under force feedback) is unstable at
    every stiffness whatever the change; it is 0 only if every hand is.
    """

    def low(kind: ControllerKind) -> float:
        values = [limits[kind] for limits in by_hand.values()]
        positive = [v for v in values if v > 0.0]
        return min(positive) if stable_somewhere and positive else min(values)

    return PerController.build(low)


def series_by_hand(rows: list[dict[str, PerController[float]]]) -> dict[str, PerController[tuple[float, ...]]]:
    """Per-hand limits at each point of a sweep, regrouped as each hand's series per controller."""

    def series(hand: str) -> PerController[tuple[float, ...]]:
        return PerController.build(lambda kind: tuple(row[hand][kind] for row in rows))

    return {hand: series(hand) for hand in (rows[0] if rows else {})}


def lowest_hand(by_hand: dict[str, PerController[float]]) -> PerController[str]:
    """Per controller, the hand giving the minimum (the first such hand)."""
    return PerController.build(lambda kind: min(by_hand, key=lambda hand: by_hand[hand][kind]))


# ------------------------------------------------------------------ timing and friction
@dataclass(frozen=True)
class TorqueAlignment:
    """The observer's estimate with a random applied torque and no external force.

    Attributes:
        rms_by_timing: RMS of the estimate [N] by torque timing w.
        bound_n: bT/(12m) RMS(Δu), the residual's size at w = 1/2 from viscous friction [N].
        torque_rms_n: RMS of the applied torque [N].
    """

    rms_by_timing: dict[float, float]
    bound_n: float
    torque_rms_n: float


@dataclass(frozen=True)
class TimingSweep:
    """Linearised limits against the torque's timing.

    Attributes:
        timings: Torque timings w of the observer.
        observer_by_timing: Observer-based limit per hand at each timing [N/m].
        observer_alone_by_timing: The same for the device alone, ideal amplifier [N/m].
        dac_delays_ms: DAC delays [ms].
        by_dac_delay: Each hand's limit per controller at each delay [N/m].
    """

    timings: tuple[float, ...]
    observer_by_timing: dict[str, tuple[float, ...]]
    observer_alone_by_timing: tuple[float, ...]
    dac_delays_ms: tuple[float, ...]
    by_dac_delay: dict[str, PerController[tuple[float, ...]]]


@dataclass(frozen=True)
class FrictionStudy:
    """Nonlinear limits against friction at micro-motion.

    Attributes:
        coulomb_n: Coulomb friction levels f_c [N].
        by_coulomb: Each controller's nonlinear limit, lowest across hands, per level [N/m].
        hands_by_coulomb: The hand giving each of them.
        quiet_above_by_coulomb: The highest stiffness above each limit whose run did not vibrate (NaN: none),
            the top of the range in which the vibration flips on and off [N/m].
        presliding_m: Pre-sliding distance of the Dahl variant [m].
        dahl: Nonlinear limits with Dahl friction (the identified f_c), lowest across hands [N/m].
        dahl_hands: The hand giving each of them.
        needed_amplitude_m: A* = 4 f_c/(π ω (KT/2 - b - b_h)) by hand at the paper's highest stiffness,
            open loop [m] (``inf`` where the sampled wall adds no net energy).
        largest_penetration_m: F_max/K at that stiffness [m].
        stiffness: The stiffness of ``needed_amplitude_m`` [N/m].
    """

    coulomb_n: tuple[float, ...]
    by_coulomb: PerController[tuple[float, ...]]
    hands_by_coulomb: PerController[tuple[str, ...]]
    quiet_above_by_coulomb: PerController[tuple[float, ...]]
    presliding_m: float
    dahl: PerController[float]
    dahl_hands: PerController[str]
    needed_amplitude_m: dict[str, float]
    largest_penetration_m: float
    stiffness: float


# ------------------------------------------------------------------ experiment 3
@dataclass(frozen=True)
class TransparencyRun:
    """The transparency of one controller.

    Attributes:
        bandwidth_hz: Median bandwidth over the excitation levels and independent intents whose runs never
            saturate the amplifier (NaN if every run does) [Hz].
        bandwidths_hz: Bandwidth of each run [Hz].
        saturated_samples: Samples of each run (after settling) at which the amplifier clipped the command.
        excitations_n: RMS of each run's random force [N].
        frequency: Frequencies of the curve shown [Hz].
        ratio: T(jω) of the valid run nearest the median (complex).
        coherence: Its coherence.
        coherence_at_bandwidth: Coherence at the bandwidth.
        min_coherence_below: Lowest coherence between the search's start and the bandwidth.
        contact_fraction: Fraction of samples inside the wall.
        saturated_fraction: Fraction of samples with a saturated command.
    """

    bandwidth_hz: float
    bandwidths_hz: tuple[float, ...]
    saturated_samples: tuple[int, ...]
    excitations_n: tuple[float, ...]
    frequency: Vector
    ratio: np.ndarray
    coherence: Vector
    coherence_at_bandwidth: float
    min_coherence_below: float
    contact_fraction: float
    saturated_fraction: float

    @property
    def valid(self) -> tuple[bool, ...]:
        """Whether each run is a linear measurement: the amplifier never clipped."""
        return tuple(count == 0 for count in self.saturated_samples)

    @property
    def valid_bandwidths_hz(self) -> tuple[float, ...]:
        """The bandwidths of the runs that never saturate [Hz]."""
        return tuple(b for b, ok in zip(self.bandwidths_hz, self.valid, strict=True) if ok)


@dataclass(frozen=True)
class Spread:
    """A median and the range over runs.

    Attributes:
        median: Median over the runs.
        low: Lowest run.
        high: Highest run.
    """

    median: float
    low: float
    high: float


@dataclass(frozen=True)
class Transparency:
    """Fig. 4 and its references.

    Attributes:
        runs: Each controller's transparency.
        hand: Name of the hand used: of the candidates, the one with the most closed-loop runs that never saturate
            (:func:`nldob.apps.paper.experiments.transparency.choose_hand`).
        closed_loop_force_gain: Kf used by the force-sensor controller (the paper's, if stable with the hand).
        closed_loop_largest_stable_gain: Largest Kf keeping the linearised loop with this hand stable.
        observer_model_hz: Bandwidth of the continuous-time low-pass observer model [Hz].
        analytic_hz: √((1 − 1/√2) K/m)/2π [Hz].
        analytic_damped_hz: The same with the device's damping [Hz].
        observer_by_gain: The observer-based bandwidth's median and range over the runs, by observer gain [Hz].
        saturated_runs_by_hand: Closed-loop runs that saturated with each candidate hand.
    """

    runs: PerController[TransparencyRun]
    hand: str
    closed_loop_force_gain: float
    closed_loop_largest_stable_gain: float
    observer_model_hz: float
    analytic_hz: float
    analytic_damped_hz: float
    observer_by_gain: dict[float, Spread] = field(default_factory=dict)
    saturated_runs_by_hand: dict[str, int] = field(default_factory=dict)


# ------------------------------------------------------------------ experiment 4
@dataclass(frozen=True)
class GainSweep:
    """The observer gain treated as unknown: the observer-based limit per hand against c.

    Attributes:
        gains: Observer gains [N s/m].
        by_hand: Linearised observer-based limit per hand name, one per gain [N/m].
    """

    gains: tuple[float, ...]
    by_hand: dict[str, tuple[float, ...]]


@dataclass(frozen=True)
class HandGrid:
    """Where the paper's ordering CL < OL < DO holds over a grid of hand models.

    Attributes:
        masses: Hand masses [kg].
        dampings: Hand dampings [N s/m].
        stiffnesses: Hand stiffnesses [N/m].
        gains: Observer gains [N s/m].
        ordered: Number of hand models with the ordering, per gain.
    """

    masses: tuple[float, ...]
    dampings: tuple[float, ...]
    stiffnesses: tuple[float, ...]
    gains: tuple[float, ...]
    ordered: tuple[int, ...]

    @property
    def size(self) -> int:
        """Number of hand models."""
        return len(self.masses) * len(self.dampings) * len(self.stiffnesses)


@dataclass(frozen=True)
class Sensitivity:
    """What the linearised limits depend on.

    Attributes:
        gain_sweep: The observer gain.
        hand_grid: The ordering over hand models.
        lags_ms: Amplifier lags [ms].
        by_lag: Each hand's limit per controller, per lag [N/m].
        single: Each hand's limits under single changes, by label, then hand [N/m].
    """

    gain_sweep: GainSweep
    hand_grid: HandGrid
    lags_ms: tuple[float, ...]
    by_lag: dict[str, PerController[tuple[float, ...]]]
    single: dict[str, dict[str, PerController[float]]]


# ------------------------------------------------------------------ everything
@dataclass(frozen=True)
class Results:
    """Everything the report shows.

    Attributes:
        params: The parameters used.
        resolution: Durations and search resolution used.
        observer_gain: The observer constant c used [N s/m].
        tradeoff: The gain sweep.
        estimation: Figs. 2-3.
        alignment: The torque-timing test.
        stability: The stability limits.
        timing: Limits against the torque's timing.
        friction: Limits against friction at micro-motion.
        transparency: Fig. 4.
        sensitivity: The sensitivity study.
        timings: Wall-clock seconds by experiment.
    """

    params: Parameters
    resolution: Resolution
    observer_gain: float
    tradeoff: GainTradeoff
    estimation: Estimation
    alignment: TorqueAlignment
    stability: Stability
    timing: TimingSweep
    friction: FrictionStudy
    transparency: Transparency
    sensitivity: Sensitivity
    timings: dict[str, float] = field(default_factory=dict)
