"""``report.json``: the headline numbers of the reproduction, and the paper's own values quoted beside them.

Every number comes from :class:`nldob.apps.paper.results.Results`; the only
constants written here are the paper's results (:data:`PAPER`), for
comparison. Non-finite values become ``null``: a stability limit of ``null``
means no sustained vibration up to the searched maximum, ``0`` a vibration
already at the lowest stiffness searched.

Keys: ``stability_n_per_m`` (nonlinear loop, the headline hand
``stability_headline_hand``, the same for all three controllers),
``stability_by_hand_n_per_m``, ``paper_grid_interval_n_per_m`` (the headline
on the paper's grid of tested stiffnesses, ``[low, high]``, ``high`` null
above it), ``linear_device_alone_n_per_m`` (no hand, ideal amplifier, the
paper's Kf), ``linear_device_alone_observer_by_gain_n_per_m``,
``friction_sweep`` (nonlinear, lowest across hands, per Coulomb level),
``torque_alignment_rms_n``, ``transparency_hz``,
``transparency_closed_loop_kf``, ``estimation``, ``passivity_bound_n_per_m``
(per controller, at the headline conditions: below it every passive hand is
stable; 0 where the port is passive at no stiffness),
``linear_stability_by_hand_n_per_m`` (the same hands linearised at the
headline conditions), ``vibration_fraction_by_stiffness`` ({controller: {K:
fraction of the protocol's runs that vibrate}}), ``vibration_first_n_per_m``
(the lowest K at which any does), ``vibration_protocol_hand``, ``van_beek_grip_sweep_n_per_m`` ({k1:
{controller: linearised limit}} of van Beek's arm behind a grip k1), ``transparency_by_observer_gain_hz`` ({c:
{median, low, high}} of the observer-based bandwidth over the runs),
``analytic_open_loop_transparency_hz``, ``transparency_saturation`` ({controller: {saturated_samples_by_run,
valid_runs, runs}}: ``transparency_hz`` is the median over the valid runs, those that never saturate the
amplifier, and null if there are none), ``transparency_hand`` ({name, closed_loop_saturated_runs: {candidate
hand: runs that saturated}}), ``passivity_observer`` ({controller: {hand: {runs, active_runs,
active_fraction, negative_runs, lowest_energy_j, below_bound_runs, below_bound_active_runs,
below_bound_margin_j}}}: Hannaford & Ryu's observer on every run of the nonlinear searches; ``active`` beyond
the quantization and sampling allowance, ``negative`` below zero at all; the margin, E_obs + allowance at its
lowest over the runs below ``passivity_bound_n_per_m``, is >= 0 where the bound holds, null without such runs).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from nldob.apps.paper.controllers import CONTROLLERS
from nldob.apps.paper.experiments.stability import grid_interval
from nldob.apps.paper.parameters import CONSISTENT_TIMING
from nldob.apps.paper.results import ObserverTally, PerController, Results
from nldob.io.writers import write_text

#: The paper's results (Gupta & O'Malley 2011, Sec. 4), quoted for comparison only.
PAPER: dict[str, dict[str, float]] = {
    "stability_n_per_m": {"open_loop": 2400.0, "closed_loop": 800.0, "observer": 3200.0},
    "transparency_hz": {"open_loop": 3.8, "closed_loop": 5.5, "observer": 5.1},
}


def finite(value: float) -> float | None:
    """``value`` as a float, or ``None`` if it is not finite (JSON null)."""
    return float(value) if math.isfinite(value) else None


def per_controller(values: PerController[float]) -> dict[str, float | None]:
    """``{controller: value}`` with non-finite values as ``None``."""
    return {kind: finite(value) for kind, value in values.items()}


def gain_key(gain: float) -> str:
    """A JSON key for an observer gain: four significant digits."""
    return f"{gain:.4g}"


def summary(results: Results) -> dict[str, Any]:
    """The content of ``report.json``."""
    stab, trans, est, friction = results.stability, results.transparency, results.estimation, results.friction
    nonlinear = {hand: per.map(lambda search: search.limit) for hand, per in stab.nonlinear.items()}
    headline = stab.headline
    return {
        "stability_n_per_m": per_controller(headline),
        "stability_headline_hand": stab.vibration.hand,
        "stability_by_hand_n_per_m": {hand: per_controller(limits) for hand, limits in nonlinear.items()},
        "paper_grid_interval_n_per_m": {kind: list(grid_interval(headline[kind])) for kind in CONTROLLERS},
        "linear_device_alone_n_per_m": per_controller(stab.linear_device_alone),
        "linear_device_alone_observer_by_gain_n_per_m": {
            gain_key(c): finite(limit) for c, limit in stab.observer_device_alone_by_gain.items()
        },
        "friction_sweep": {
            "coulomb_n": list(friction.coulomb_n),
            **{f"{kind}_n_per_m": [finite(v) for v in friction.by_coulomb[kind]] for kind in CONTROLLERS},
        },
        "torque_alignment_rms_n": results.alignment.rms_by_timing[CONSISTENT_TIMING],
        "transparency_hz": {kind: finite(trans.runs[kind].bandwidth_hz) for kind in CONTROLLERS},
        "transparency_closed_loop_kf": trans.closed_loop_force_gain,
        "estimation": {
            "free_space_rms_n": est.free.rms_n,
            "wall_rms_n": est.wall.rms_n,
            "lag_ms": est.free.lag_ms,
        },
        "passivity_bound_n_per_m": per_controller(stab.passivity),
        "linear_stability_by_hand_n_per_m": {hand: per_controller(limits) for hand, limits in stab.linear.items()},
        "vibration_fraction_by_stiffness": {
            kind: {f"{K:.0f}": f for K, f in zip(stab.vibration.stiffnesses, fractions, strict=True)}
            for kind, fractions in stab.vibration.fraction.items()
        },
        "vibration_first_n_per_m": per_controller(stab.vibration.first),
        "transparency_by_observer_gain_hz": {
            gain_key(c): {"median": finite(s.median), "low": finite(s.low), "high": finite(s.high)}
            for c, s in trans.observer_by_gain.items()
        },
        "vibration_protocol_hand": stab.vibration.hand,
        "van_beek_grip_sweep_n_per_m": {f"{k1:.0f}": per_controller(v) for k1, v in stab.grip_sweep.items()},
        "analytic_open_loop_transparency_hz": trans.analytic_hz,
        "transparency_saturation": {
            kind: {
                "saturated_samples_by_run": list(trans.runs[kind].saturated_samples),
                "valid_runs": len(trans.runs[kind].valid_bandwidths_hz),
                "runs": len(trans.runs[kind].bandwidths_hz),
            }
            for kind in CONTROLLERS
        },
        "transparency_hand": {"name": trans.hand, "closed_loop_saturated_runs": dict(trans.saturated_runs_by_hand)},
        "passivity_observer": {
            kind: {hand: observer_entry(tally) for hand, tally in tallies.items()}
            for kind, tallies in stab.observer.items()
        },
    }


def observer_entry(tally: ObserverTally) -> dict[str, float | int | None]:
    """One ``passivity_observer`` entry of ``report.json``."""
    return {
        "runs": tally.runs,
        "active_runs": tally.active,
        "active_fraction": tally.active / tally.runs if tally.runs else None,
        "negative_runs": tally.negative,
        "lowest_energy_j": tally.lowest_j,
        "below_bound_runs": tally.below_bound,
        "below_bound_active_runs": tally.below_bound_active,
        "below_bound_margin_j": finite(tally.below_bound_margin_j),
    }


def write(results: Results, path: Path) -> Path:
    """Write :func:`summary` as indented JSON to ``path``."""
    write_text(path, json.dumps(summary(results), indent=2, allow_nan=False) + "\n")
    return path
