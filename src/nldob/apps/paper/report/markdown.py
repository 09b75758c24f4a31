"""``report.md``: the paper's numbers beside ours, and what the numbers support.

Every number comes from :class:`nldob.apps.paper.results.Results`; the
paper's values are quoted from :data:`nldob.apps.paper.report.summary.PAPER`.
The sections on stability, friction and timing are in
:mod:`nldob.apps.paper.report.stability_text`.
"""

from __future__ import annotations

import math

from nldob.apps.paper import parameters
from nldob.apps.paper.controllers import CONTROLLERS
from nldob.apps.paper.experiments.transparency import F_MIN, PRELOAD
from nldob.apps.paper.parameters import CONSISTENT_TIMING
from nldob.apps.paper.report import stability_text
from nldob.apps.paper.report.summary import PAPER
from nldob.apps.paper.report.text import HAND_LABELS, LABELS, interval, limit, linear_limit, number, row
from nldob.apps.paper.results import Results


def quick_warning(results: Results) -> list[str]:
    """What a coarse run cannot be trusted for (nothing for the full resolution)."""
    res = results.resolution
    if res.name == "full":
        return []
    low, high = res.stability_range
    step = 100.0 * ((high / low) ** (1.0 / max(res.stability_points - 1, 1)) - 1.0)
    return [
        f"> **This is a `{res.name}` run.** Trust its linearised limits, closed-form checks, torque-alignment "
        "figure and device-alone numbers: they do not depend on run length. Do not trust: the transparency "
        f"bandwidths ({len(res.excitations)} excitation level × {res.repeats} intent of {res.transparency_s:g} s; "
        "the ±3 dB exit moves by more than the controllers differ across excitation levels), the nonlinear "
        f"limits ({res.stability_points}-point grid, {res.bisections} bisections, {res.stability_s:g} s runs: "
        f"steps of {step:.0f} % "
        f"before bisection), the friction sweep ({len(res.coulomb_levels)} level(s)), the hand-grid counts "
        f"({math.prod(res.hand_grid)} hand models), and the estimation errors and gain ({res.estimation_s:g} s "
        f"logs, {res.gains} gains). Run `nldob paper` without `--quick` for those.",
        "",
    ]


def summary_section(results: Results) -> list[str]:
    """The headline table (one hand), every hand's limits, the bounds and the robust protocol."""
    stab, trans, est, align = results.stability, results.transparency, results.estimation, results.alignment
    low, high = results.resolution.stability_range
    headline, hand = stab.headline, stab.vibration.hand
    vib, checks = stab.vibration, stab.checks
    lines = [
        "## Summary",
        "",
        f"Stability limits are the smallest wall stiffness with a sustained vibration, for one hand at a time, "
        f"never mixed: the headline is the {HAND_LABELS[hand]}. On the paper's grid (800, 1600, 2400, 3200 N/m) a "
        "limit reads as the interval of tested stiffnesses holding it. The passivity bound is the stiffness below "
        "which the loop is stable with any passive hand (0: no stiffness is); the robust protocol is the lowest "
        f"stiffness at which any of {vib.runs} exciting runs (pushes "
        f"{', '.join(f'{v:g}' for v in vib.pushes)} N, taps {', '.join(f'{v:g}' for v in vib.taps)} N, "
        f"{len(vib.seeds)} seed(s)) vibrates with the {HAND_LABELS[hand]}.",
        "",
        row(
            "quantity",
            "paper",
            f"ours, nonlinear ({HAND_LABELS[hand]})",
            "ours, linearised",
            "robust protocol, first vibration",
            "passivity bound",
        ),
        "|---|---:|---:|---:|---:|---:|",
    ]
    for kind in CONTROLLERS:
        paper = PAPER["stability_n_per_m"][kind]
        ours = headline[kind]
        lines.append(
            row(
                f"stability limit, {LABELS[kind]} [N/m]",
                f"{paper:,.0f}, i.e. {interval(paper)}",
                f"{limit(ours, low, high)}, {interval(ours)}",
                f"{linear_limit(stab.headline_linear[kind])}",
                limit(vib.first[kind], low, high),
                linear_limit(stab.passivity[kind]) if stab.passivity[kind] > 0 else "0 (passive at no K)",
            )
        )
    lines += [
        "",
        f"Quantization bound 2 f_c/Δ (Abbott & Okamura 2005), beside the observer-based limit: "
        f"{checks.quantization_bound:,.0f} N/m against DO {limit(headline.observer, low, high)} "
        f"(nonlinear, {HAND_LABELS[hand]}).",
        "",
        "Every hand (nonlinear limit; linearised in brackets):",
        "",
        row("hand", *(LABELS[k] for k in CONTROLLERS)),
        "|---|---:|---:|---:|",
    ]
    for name, searches in stab.nonlinear.items():
        cells = [f"{limit(searches[k].limit, low, high)} ({linear_limit(stab.linear[name][k])})" for k in CONTROLLERS]
        lines.append(row(HAND_LABELS[name], *cells))
    lines += [
        "",
        "van Beek's arm behind a grip of stiffness k1 (no source gives it; Fu & Cavusoglu's 95 % range, linearised):",
        "",
        row("k1 [N/m]", *(f"{k1:,.0f}" for k1 in stab.grip_sweep)),
        "|---|" + "---:|" * len(stab.grip_sweep),
        *(row(LABELS[k], *(linear_limit(v[k]) for v in stab.grip_sweep.values())) for k in CONTROLLERS),
        "",
        "Fraction of the protocol's runs that vibrate:",
        "",
        row("K [N/m]", *(f"{K:,.0f}" for K in vib.stiffnesses)),
        "|---|" + "---:|" * len(vib.stiffnesses),
        *(row(LABELS[k], *(f"{f:.2f}" for f in vib.fraction[k])) for k in CONTROLLERS),
        "",
        row("quantity", "paper", "ours", "", ""),
        "|---|---:|---:|---:|---:|",
    ]
    for kind in CONTROLLERS:
        bandwidths = trans.runs[kind].valid_bandwidths_hz
        spread = f" (runs {min(bandwidths):.2f}-{max(bandwidths):.2f})" if len(bandwidths) > 1 else ""
        spread += f", {len(bandwidths)} of {len(trans.runs[kind].bandwidths_hz)} runs unsaturated"
        paper_bw = PAPER["transparency_hz"][kind]
        lines.append(
            row(
                f"transparency bandwidth, {LABELS[kind]} [Hz]",
                paper_bw,
                f"{number(trans.runs[kind].bandwidth_hz, 2)}{spread}",
                "",
                "",
            )
        )
    for c, by_gain in trans.observer_by_gain.items():
        lines.append(
            row(
                f"transparency bandwidth, {LABELS['observer']} at c = {c:.3g} N s/m [Hz]",
                "",
                f"{number(by_gain.median, 2)} (runs {number(by_gain.low, 2)}-{number(by_gain.high, 2)})",
                "",
                "",
            )
        )
    consistent = align.rms_by_timing[CONSISTENT_TIMING]
    lines += [
        row(
            "estimation RMS error, free space / wall [N]",
            "(not given)",
            f"{est.free.rms_n:.3f} / {est.wall.rms_n:.3f}",
            "",
            "",
        ),
        row("estimation lag, free space [ms]", '"slight"', f"{est.free.lag_ms:.1f}", "", ""),
        row(
            "observer estimate, random torque, no external force [N RMS]",
            "",
            f"{consistent:.2g} (consistent timing); {align.rms_by_timing[1.0]:.3f} with u_k-1 alone",
            "",
            "",
        ),
        row(
            "Colgate & Schenkel 2b/T, ideal amplifier [N/m]",
            "(2544 from its m, b, T)",
            f"{checks.passivity_bound:,.0f}",
            "",
            "",
        ),
        "",
        f"Observer gain c = {results.observer_gain:.3g} N s/m (noise/bandwidth trade-off, never fitted to the "
        f"paper), fed the amplifier-consistent torque timing w = {results.params.torque_timing:.2f}; transparency "
        f"with the {HAND_LABELS[trans.hand]} at Kf = {trans.closed_loop_force_gain:g}. `report.json` holds the "
        "headline numbers (`stability_n_per_m`: the nonlinear limits above, `null` = none in the searched range, "
        "`0` = a vibration already at its lowest stiffness).",
    ]
    return lines


def transparency_section(results: Results) -> list[str]:
    """Fig. 4: the table and why the bandwidths differ."""
    trans, p = results.transparency, results.params
    m, K = p.device.mass, p.control.wall_stiffness
    hand = p.hands.named()[trans.hand]
    kf_cl, kf_do = trans.closed_loop_force_gain, p.control.observer_force_gain
    ideal_cl = trans.analytic_hz * math.sqrt(1 + kf_cl)
    ideal_do = trans.analytic_hz * math.sqrt(1 + kf_do)
    res = results.resolution
    candidates = ", ".join(
        f"{HAND_LABELS[name]} {count} of {len(trans.runs.closed_loop.bandwidths_hz)}"
        for name, count in trans.saturated_runs_by_hand.items()
    )
    lines = [
        "## Transparency bandwidth (Fig. 4)",
        "",
        f"K = {K:g} N/m; the {HAND_LABELS[trans.hand]} ({hand.mass:g} kg, {hand.damping:g} N s/m, "
        f"{hand.stiffness:g} N/m) presses with {PRELOAD:g} N plus a random force (0.5-20 Hz) of "
        f"{', '.join(f'{level:g}' for level in res.excitations)} N RMS, {res.repeats} intent(s) of "
        f"{res.transparency_s:g} s each. Z_cl = Φ_VF/Φ_VV (Welch, Hann, 4096 samples, 50 % overlap) from the "
        f"encoder velocity and the force sensor, T = Z_cl/Z_d with Z_d = K/(jω); the bandwidth is the first exit "
        f"of |T| from ±3 dB above {F_MIN:g} Hz, the median over the runs that never saturate the amplifier.",
        "",
        row(
            "controller",
            "paper [Hz]",
            "ours [Hz]",
            "each run [Hz] (excitation [N])",
            "coherence there",
            "contact",
            "saturated samples, each run",
        ),
        "|---|---:|---:|---|---:|---:|---:|",
    ]
    for kind in CONTROLLERS:
        run = trans.runs[kind]
        each = ", ".join(f"{b:.2f} ({e:g})" for b, e in zip(run.bandwidths_hz, run.excitations_n, strict=True))
        lines.append(
            row(
                LABELS[kind],
                f"{PAPER['transparency_hz'][kind]:g}",
                number(run.bandwidth_hz, 2),
                each,
                f"{run.coherence_at_bandwidth:.2f}",
                f"{100 * run.contact_fraction:.1f} %",
                ", ".join(str(count) for count in run.saturated_samples),
            )
        )
    runs = trans.runs
    spread = max(max(r.bandwidths_hz) - min(r.bandwidths_hz) for _, r in runs.items())  # every run, for the spread
    ol = runs.open_loop
    if len(ol.bandwidths_hz) > 1:
        moves = (
            f"Across excitation levels and intents a controller's bandwidth moves by up to {spread:.1f} Hz (open "
            f"loop: median {number(ol.bandwidth_hz, 2)} Hz against the rigid device's {trans.analytic_hz:.2f}, single "
            f"runs {min(ol.bandwidths_hz):.2f}-{max(ol.bandwidths_hz):.2f} Hz): "
        )
    else:
        moves = "This run has one intent at one excitation, so its spread is unknown (the full run shows it): "
    lines += [
        "",
        f"References: the rigid open-loop device √((1 − 1/√2) K/m)/2π = {trans.analytic_hz:.2f} Hz "
        f"(with b: {trans.analytic_damped_hz:.2f} Hz), the paper's 3.8 Hz; ideal force feedback (apparent mass "
        f"m/(1 + Kf)) {ideal_cl:.2f} Hz at Kf = {kf_cl:g}; an ideal observer at Kf = {kf_do:g} {ideal_do:.2f} Hz, "
        f"the observer as its low-pass c/(ms + c) {number(trans.observer_model_hz, 2)} Hz (its cut-off "
        f"c/(2πm) = {results.observer_gain / (2 * math.pi * m):.1f} Hz lies in the band).",
        "",
        f"**The hand.** Force feedback at Kf is unstable at every stiffness once the hand mass outside the sensor "
        f"exceeds m/(Kf − 1) = {results.stability.checks.hand_mass_limit:.3f} kg at Kf = "
        f"{p.control.closed_loop_force_gain:g} (the sensed force then carries −Kf m_h/(m + m_h) times the last "
        f"command: a recursion at the sampling frequency), and a run measures a linear transparency only if the "
        f"amplifier never clips: the force loop's command is the {PRELOAD:g} N preload plus 1 + Kf times the force "
        f"error, within ±{p.sensors.saturation:g} N. Of the hands sourced whole, the one with the most closed-loop "
        f"runs that never saturate is used (closed-loop runs that saturated, per hand: {candidates}); the "
        f"{HAND_LABELS[trans.hand]} keeps Kf = {kf_cl:g} stable (linearised: up to Kf = "
        f"{trans.closed_loop_largest_stable_gain:.2f}). Each bandwidth is the median over the runs that never "
        "saturate; a controller with none has no bandwidth (-).",
        "",
        f"**What the bandwidths support.** {moves}Coulomb friction (describing-function damping 4f_c/(πV), "
        "amplitude-dependent), the amplifier's saturation under force feedback and the observer's friction "
        "term, switched by a noisy velocity sign, bend |T| near the ±3 dB edges. Only the medians are "
        "comparable with the paper's single numbers, and whether the feedback controllers beat the open loop "
        "depends on the excitation: the ordering of the paper's bandwidths (CL > DO > OL) is not a robust "
        "prediction of this model.",
    ]
    return lines


def estimation_section(results: Results) -> list[str]:
    """Figs. 2-3 and the choice of the observer gain."""
    est, rows, p = results.estimation, results.tradeoff.rows, results.params
    lines = [
        "## Force estimation (Figs. 2-3)",
        "",
        f"The arm moves the handle freely and against a {p.control.wall_stiffness:g} N/m open-loop wall, "
        f"{results.resolution.estimation_s:g} s each; observer c = {results.observer_gain:.3g} N s/m, output "
        f"limited to ±{p.control.observer_limit:g} N, fed the encoder, its backward-difference velocity and the "
        "applied commands with consistent timing.",
        "",
        row("case", "RMS error vs sensor [N]", "peak [N]", "lag [ms]", "sensed RMS [N]", "RMS error vs true force [N]"),
        "|---|---:|---:|---:|---:|---:|",
    ]
    for label, case in (("free space", est.free), ("virtual wall", est.wall)):
        lines.append(
            row(
                label,
                f"{case.rms_n:.3f}",
                f"{case.peak_n:.2f}",
                f"{case.lag_ms:.1f}",
                f"{case.sensed_rms_n:.2f}",
                f"{case.rms_vs_true_n:.3f}",
            )
        )
    larger = "larger" if est.wall.rms_n > est.free.rms_n else "not larger"
    lines += [
        "",
        f"The paper gives no numbers for Figs. 2-3. The estimate lags the sensor and misses most at the peaks, as "
        f"in the paper; against the wall its error is {larger} than in free space. Our observer is fed the "
        "saturated command, so saturation causes no model error here; the paper's used the commanded current.",
        "",
        f"**The gain.** Backward-difference velocity of a Δ = {1e6 * p.sensors.encoder_resolution:.1f} µm encoder "
        f"has σ_v ≈ Δ/(T√6) = {1e3 * p.velocity_noise:.1f} mm/s, which the observer passes with its "
        "high-frequency gain c (the measured noise also holds the friction term's sign flips); a higher c "
        "follows the force faster. The gain minimizing the total RMS error against the true "
        "hand force over both logs is used:",
        "",
        row("c [N s/m]", "cut-off [Hz]", "noise [N]", "c σ_v [N]", "tracking [N]", "total [N]"),
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows[:: max(1, len(rows) // 10)]:
        lines.append(
            row(
                f"{r.gain:.3g}",
                f"{r.cutoff_hz:.1f}",
                f"{r.noise_rms_n:.3f}",
                f"{r.predicted_noise_n:.3f}",
                f"{r.tracking_rms_n:.3f}",
                f"{r.total_rms_n:.3f}",
            )
        )
    return lines


def tail(results: Results, command: str) -> list[str]:
    """Parameters, figures and run time."""
    p = results.params
    lines = [
        "## Parameters",
        "",
        f"Cable mode of the two-mass variant: {p.device.cable_resonance_hz:.0f} Hz, damping "
        f"{p.device.cable_damping:.2f} N s/m. Sources and derivations: docs/paper-reproduction.md.",
        "",
        row("parameter", "value", "unit", "source"),
        "|---|---:|---|---|",
    ]
    for name, value, unit, source in parameters.table(p):
        lines.append(row(name, f"{value:.4g}" if isinstance(value, float) else value, unit, source))
    lines += [
        "",
        "## Figures",
        "",
        "- `fig2_free_space.png`, `fig3_wall.png`: estimated and measured force (Figs. 2, 3).",
        "- `fig4_transparency.png`: |T| with the ±3 dB band, and the coherence (Fig. 4).",
        "- `stability.png`: every limit per controller and hand, the paper's grid interval shaded.",
        "- `friction.png`, `timing.png`: the limits against Coulomb friction and against the torque's timing.",
        "- `observer_gain_tradeoff.png`, `sensitivity.png`: the gain choice; the limits against c and the lag.",
        "",
        "## Run time",
        "",
        f"`{command}`:",
        "",
        row("part", "seconds"),
        "|---|---:|",
    ]
    lines += [row(name, f"{seconds:.1f}") for name, seconds in results.timings.items()]
    return lines


def markdown(results: Results, command: str, elapsed_s: float) -> str:
    """The text of ``report.md``."""
    lines = [
        "# Gupta & O'Malley (2011), reproduced in simulation",
        "",
        f"Produced by `{command}` in {elapsed_s:.0f} s. Every number below is computed by the simulation; the "
        "paper's values are quoted from its Sec. 4.",
        "",
        *quick_warning(results),
        *summary_section(results),
        "",
        *stability_text.findings(results),
        "",
        *stability_text.timing_section(results),
        "",
        *stability_text.stability_section(results),
        "",
        *stability_text.friction_section(results),
        "",
        *transparency_section(results),
        "",
        *estimation_section(results),
        "",
        *stability_text.sensitivity_section(results),
        "",
        *tail(results, command),
    ]
    return "\n".join(lines) + "\n"
