"""How long each simulated run lasts and how finely each search looks: ``FULL`` for the report, ``QUICK`` for a look."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

#: Receives one line of progress per step of a long run.
Progress = Callable[[str], None]


@dataclass(frozen=True)
class Resolution:
    """Durations and search resolution.

    Attributes:
        name: Label shown in the report.
        estimation_s: Length of each estimation log [s].
        transparency_s: Length of each transparency log [s].
        stability_s: Length of each exciting-operator run [s].
        alignment_s: Length of the torque-alignment run [s].
        stability_points: Points of the nonlinear log grid over the search range.
        bisections: Bisection steps after the grid.
        gains: Number of observer gains in the noise/bandwidth trade-off.
        sweep_points: Points of the observer-gain, timing and amplifier-lag sweeps.
        stability_range: Nonlinear search range [N/m].
        repeats: Independent random intents per excitation level of the transparency test.
        excitations: RMS of the random force of the transparency test, one level per entry [N].
        coulomb_levels: Coulomb friction levels of the friction sweep [N].
        hand_grid: Masses, dampings and stiffnesses of the hand-model grid (counts).
        grid_gains: Observer gains at which the hand grid's ordering is counted [N s/m].
        protocol_points: Stiffnesses of the vibration protocol, log-spaced over the search range.
        protocol_pushes: Push forces of the vibration protocol [N].
        protocol_taps: Tap sizes of the vibration protocol [N].
        protocol_seeds: Seeds (force-sensor noise) of the vibration protocol, offsets to the parameters' seed.
    """

    name: str = "full"
    estimation_s: float = 20.0
    transparency_s: float = 60.0
    stability_s: float = 5.0
    alignment_s: float = 5.0
    stability_points: int = 21
    bisections: int = 4
    gains: int = 15
    sweep_points: int = 11
    stability_range: tuple[float, float] = (500.0, 50000.0)
    repeats: int = 2
    excitations: tuple[float, ...] = (0.25, 0.35, 0.5)
    coulomb_levels: tuple[float, ...] = (0.0, 0.003, 0.01, 0.03, 0.1, 0.24)
    hand_grid: tuple[int, int, int] = (7, 6, 3)
    grid_gains: tuple[float, ...] = (5.0, 15.0, 50.0, 83.0, 150.0, 500.0)
    protocol_points: int = 13
    protocol_pushes: tuple[float, ...] = (0.5, 1.0, 2.0)
    protocol_taps: tuple[float, ...] = (0.5, 1.0, 2.0)
    protocol_seeds: tuple[int, ...] = (0, 1)


FULL = Resolution()
#: A look in well under a minute: one run where the full report repeats (one intent, one push of the protocol, one
#: more observer gain, the identified friction level and Dahl's), coarser grids and shorter runs. The full run's
#: settings are ``FULL``'s alone.
QUICK = Resolution(
    name="quick",
    estimation_s=8.0,
    transparency_s=20.0,
    excitations=(0.35,),
    stability_s=2.0,
    alignment_s=2.0,
    stability_points=5,
    bisections=2,
    gains=9,
    sweep_points=5,
    repeats=1,
    coulomb_levels=(0.24,),
    hand_grid=(3, 3, 2),
    grid_gains=(83.0,),
    protocol_points=5,
    protocol_pushes=(2.0,),
    protocol_taps=(1.0,),
    protocol_seeds=(0,),
)
