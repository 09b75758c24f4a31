"""The report's stability sections: the findings, the torque timing, the limits per hand, friction, sensitivity."""

from __future__ import annotations

import math

from nldob.apps.paper.controllers import CONTROLLERS, ControllerKind
from nldob.apps.paper.parameters import CONSISTENT_TIMING
from nldob.apps.paper.report.summary import PAPER
from nldob.apps.paper.report.text import HAND_LABELS, LABELS, interval, limit, linear_limit, percent, row
from nldob.apps.paper.results import PerController, Results, is_ordered


def _hands(names: list[str]) -> str:
    return ", ".join(HAND_LABELS[name] for name in names) if names else "none of them"


def _matches(ours: dict[ControllerKind, float], low: float, high: float) -> tuple[list[str], list[str]]:
    """Controllers whose limit falls in the paper's grid interval, and those whose does not (as text)."""
    same: list[str] = []
    different: list[str] = []
    for kind in CONTROLLERS:
        paper = PAPER["stability_n_per_m"][kind]
        text = f"{LABELS[kind]} {limit(ours[kind], low, high)} {interval(ours[kind])}"
        (same if interval(ours[kind]) == interval(paper) else different).append(text)
    return same, different


def findings(results: Results) -> list[str]:
    """What the numbers support, each sentence conditioned on the numbers it states."""
    stab, friction, align, p = results.stability, results.friction, results.alignment, results.params
    checks, grid, sweep = stab.checks, results.sensitivity.hand_grid, results.sensitivity.gain_sweep
    low, high = results.resolution.stability_range
    gains_alone = list(stab.observer_device_alone_by_gain.values())
    flat = max(abs(v / checks.observer_bound - 1.0) for v in gains_alone) < 0.01
    ordered = [hand for hand, limits in stab.linear.items() if is_ordered(limits)]
    counts = ", ".join(f"{n} at c = {c:g}" for c, n in zip(grid.gains, grid.ordered, strict=True))
    arm_cl = stab.nonlinear["arm"].closed_loop.limit
    tried = ", ".join(f"{c:.3g}" for c in stab.observer_device_alone_by_gain)
    by_gain = "; ".join(
        f"{HAND_LABELS[hand]} {linear_limit(min(v))} to {linear_limit(max(v))}"
        for hand, v in sweep.by_hand.items()
        if hand in HAND_LABELS
    )
    lines = [
        "## What the numbers support",
        "",
        f"- **Torque timing.** With backward-difference velocity the observer must be fed the mean of the last "
        f"two applied torques: under a random torque and no external force its estimate is then "
        f"{align.rms_by_timing[CONSISTENT_TIMING]:.2g} N RMS (below the viscous-friction bound "
        f"bT RMS(Δu)/(12m) = {align.bound_n:.2g} N), against {align.rms_by_timing[1.0]:.3f} N fed the last "
        f"interval's torque alone and {align.rms_by_timing[0.0]:.3f} N fed the one before.",
        f"- **Device alone.** With no hand and an ideal amplifier the linearised limits are the closed forms: "
        f"open loop {linear_limit(stab.linear_device_alone.open_loop)} N/m (2b/T = {checks.passivity_bound:,.0f}), "
        f"closed loop {linear_limit(stab.linear_device_alone.closed_loop)} (2b/((1+Kf)T) = "
        f"{checks.force_feedback_bound:,.0f}), observer-based {linear_limit(stab.linear_device_alone.observer)} "
        f"(2b/((1+Kf)T) = {checks.observer_bound:,.0f})"
        + (
            f", within 1 % at every observer gain tried ({tried} N s/m): a consistent observer estimates zero "
            "when no hand pushes, and the device renders (1 + Kf) K."
            if flat
            else f"; {min(gains_alone):,.0f}-{max(gains_alone):,.0f} across observer gains."
        ),
        f"- **The ordering is hand-dependent.** The paper's CL < OL < DO holds in the linearised loop for "
        f"{len(ordered)} of our {len(stab.linear)} hands ({_hands(ordered)}), and for {counts} of {grid.size} hand "
        f"models (mass {grid.masses[0]:g}-{grid.masses[-1]:g} kg, damping {grid.dampings[0]:g}-"
        f"{grid.dampings[-1]:g} N s/m, stiffness {grid.stiffnesses[0]:g}-{grid.stiffnesses[-1]:g} N/m). A hand's "
        f"observer-based limit moves with the unknown observer gain: {by_gain} N/m over "
        f"c = {sweep.gains[0]:g}-{sweep.gains[-1]:g} N s/m.",
        f"- **Force feedback and the hand's mass.** At Kf = {p.control.closed_loop_force_gain:g} force feedback "
        f"is unstable at every stiffness once more than m/(Kf − 1) = {checks.hand_mass_limit:.3f} kg of hand lies "
        f"outside the sensor; with the arm ({p.hands.arm.mass:g} kg) the linearised loop is "
        f"{linear_limit(stab.linear['arm'].closed_loop)} and the nonlinear loop's command buzzes at the sampling "
        f"frequency (limit {limit(arm_cl, low, high)} N/m, on the paper's grid {interval(arm_cl)}; the paper: "
        f"{interval(PAPER['stability_n_per_m']['closed_loop'])}).",
    ]
    per_level = []
    for i, level in enumerate(friction.coulomb_n):
        same, _ = _matches({kind: friction.by_coulomb[kind][i] for kind in CONTROLLERS}, low, high)
        per_level.append((level, len(same)))
    every = [level for level, n in per_level if n == len(CONTROLLERS)]
    head = (
        f"Coulomb friction of {', '.join(f'{v:g}' for v in every)} N reproduces all three of the paper's intervals"
        if every
        else "No Coulomb friction level reproduces all three of the paper's intervals"
    )
    lines.append(
        f"- **{head}.** Controllers whose nonlinear limit (lowest across hands) falls in the paper's interval, "
        f"per level: {', '.join(f'{level:g} N: {n}' for level, n in per_level)} of {len(CONTROLLERS)} (table in the "
        "friction section)."
    )
    zero = [i for i, level in enumerate(friction.coulomb_n) if level == 0.0]
    if zero:
        frictionless = {kind: friction.by_coulomb[kind][zero[0]] for kind in CONTROLLERS}
        same, different = _matches(frictionless, low, high)
        lines.append(
            "- **Without Coulomb friction** the nonlinear limits (lowest across hands) fall in the paper's grid "
            f"interval for {'; '.join(same) if same else 'no controller'}"
            + (f", and not for {'; '.join(different)}" if different else "")
            + " (paper: "
            + ", ".join(f"{PAPER['stability_n_per_m'][k]:,.0f}" for k in CONTROLLERS)
            + " N/m)."
        )
    needed = {h: a for h, a in friction.needed_amplitude_m.items() if math.isfinite(a)}
    if needed:
        worst = min(needed, key=lambda h: needed[h])
        beyond = needed[worst] > friction.largest_penetration_m
        identified = stab.lowest
        lines.append(
            f"- **With the identified {p.device.coulomb:g} N of ideal Coulomb friction** an open-loop wall "
            f"oscillation at {friction.stiffness:,.0f} N/m can only grow from amplitudes above "
            f"A* = 4f_c/(πω(K t_d − b − b_h)) = {1e3 * needed[worst]:.1f} mm for the least damped hand "
            f"({HAND_LABELS[worst]}), against a largest penetration F_max/K = "
            f"{1e3 * friction.largest_penetration_m:.2f} mm"
            + (
                ": no hand can start one from inside the wall, however hard it strikes, and the nonlinear "
                f"open-loop and observer-based limits lie at {limit(identified.open_loop, low, high)} and "
                f"{limit(identified.observer, low, high)} N/m, set by the friction model, not by the operator. "
                "Where the paper saw vibrations at 2400 and 3200 N/m its slider's friction at micro-motion must "
                "have been far below its sliding value (the friction sweep shows where the limits return)."
                if beyond
                else "."
            )
        )
    return lines


def timing_section(results: Results) -> list[str]:
    """The alignment test and the timing sweeps."""
    align, timing = results.alignment, results.timing
    lines = [
        "## Torque timing",
        "",
        "The observer's step to sample k+1 uses the backward-difference velocities v_k+1 and v_k, so "
        "m(v_k+1 − v_k)/T is the force averaged over a triangle centred on t_k, which under a zero-order hold is "
        "(u_k + u_k-1)/2 for a pure mass. The controllers and the linearised loop feed the observer "
        "w u_k + (1 − w) u_k-1 with w = 1/2 for an ideal amplifier, and w = 1/2 − τ_a/T (here "
        f"{results.params.torque_timing:.2f}) with the current loop's lag τ_a, which delivers the command about τ_a "
        "late. Test: the device with viscous friction only, an ideal encoder and "
        f"amplifier, a random torque ({align.torque_rms_n:.2f} N RMS, held per sample), no external force, "
        f"c = {results.observer_gain:.3g} N s/m:",
        "",
        row("torque fed", "estimate [N RMS]"),
        "|---|---:|",
        row("u_k-1 alone (w = 1, half a sample early)", f"{align.rms_by_timing[1.0]:.4f}"),
        row("(u_k-1 + u_k-2)/2 (w = 1/2)", f"{align.rms_by_timing[CONSISTENT_TIMING]:.2g}"),
        row("u_k-2 alone (w = 0, half a sample late)", f"{align.rms_by_timing[0.0]:.4f}"),
        row("bound bT RMS(Δu)/(12m) at w = 1/2 (viscous friction's trapezoid error)", f"{align.bound_n:.2g}"),
        "",
        "The real DAC timing is unknown, so the linearised limits are also computed against the timing w the "
        "observer assumes, and against a DAC that updates δ after the sample instant, each hand on its own:",
        "",
        row("DO at w =", *(f"{w:.2g}" for w in timing.timings)),
        "|---|" + "---:|" * len(timing.timings),
        *(
            row(f"{HAND_LABELS[hand]} [N/m]", *(linear_limit(v) for v in values))
            for hand, values in timing.observer_by_timing.items()
        ),
        row("device alone, ideal amplifier [N/m]", *(linear_limit(v) for v in timing.observer_alone_by_timing)),
        "",
        *per_hand_table("DAC delay δ [ms]", [f"{d:g}" for d in timing.dac_delays_ms], timing.by_dac_delay),
    ]
    ol = timing.by_dac_delay["none"].open_loop
    lines += [
        "",
        f"A DAC delay adds to Diolaiti et al.'s t_d: the open loop falls as b/(T/2 + τ_a + δ) ({linear_limit(ol[0])} "
        f"to {linear_limit(ol[-1])} N/m), the force loops in proportion.",
    ]
    return lines


def stability_section(results: Results) -> list[str]:
    """Limits per hand with their grid intervals, and the closed-form checks."""
    stab, p = results.stability, results.params
    low, high = results.resolution.stability_range
    checks = stab.checks
    lines = [
        "## Stability per hand",
        "",
        f"Nonlinear: the full simulation (Karnopp friction, quantization, sensor noise, amplifier lag and "
        f"saturation) with an operator who pushes, taps three times, lets go and grasps again; a vibration is "
        f"sustained if the motion (above 2 encoder counts) or the command (above 1 N) does not decay in the "
        f"final second; searched over {low:,.0f}-{high:,.0f} N/m. Linearised: spectral radius of the sampled "
        "loop with the hand attached, no Coulomb friction or quantization. Each limit in N/m, with its interval "
        "on the paper's grid.",
        "",
        row(
            "hand (m_h, b_h, k_h)",
            *(f"{LABELS[k]}, nonlinear" for k in CONTROLLERS),
            *(f"{LABELS[k]}, linearised" for k in CONTROLLERS),
        ),
        "|---|" + "---:|" * 6,
    ]
    for hand, h in p.hands.named().items():
        nl = stab.nonlinear[hand]
        lin = stab.linear[hand]
        lines.append(
            row(
                f"{HAND_LABELS[hand]} ({h.mass:g} kg, {h.damping:g} N s/m, {h.stiffness:g} N/m)",
                *(f"{limit(nl[k].limit, low, high)} {interval(nl[k].limit)}" for k in CONTROLLERS),
                *(f"{linear_limit(lin[k])} {interval(lin[k])}" for k in CONTROLLERS),
            )
        )
    lines.append(
        row(
            "paper",
            *(f"{PAPER['stability_n_per_m'][k]:,.0f} {interval(PAPER['stability_n_per_m'][k])}" for k in CONTROLLERS),
            "",
            "",
            "",
        )
    )
    lines += [
        "",
        "Closed forms (device alone, ideal amplifier) against the linearised loop:",
        "",
        row("check", "closed form", "linearised loop"),
        "|---|---:|---:|",
        row("Colgate & Schenkel 2b/T, open loop", f"{checks.passivity_bound:,.0f}", f"{checks.linear_open_loop:,.0f}"),
        row(
            "Diolaiti et al. b/(T/2 + T), one sample of delay",
            f"{checks.delay_bound:,.0f}",
            f"{checks.linear_one_sample_delay:,.0f}",
        ),
        row(
            "force feedback 2b/((1+Kf)T)",
            f"{checks.force_feedback_bound:,.0f}",
            linear_limit(stab.linear_device_alone.closed_loop),
        ),
        row(
            "consistent observer 2b/((1+Kf)T)",
            f"{checks.observer_bound:,.0f}",
            linear_limit(stab.linear_device_alone.observer),
        ),
        row("Abbott & Okamura 2f_c/Δ (quantization with Coulomb friction)", f"{checks.quantization_bound:,.0f}", "-"),
        "",
        "Observer-based limit of the device alone at each observer gain: "
        + ", ".join(f"c = {c:.3g}: {linear_limit(v)}" for c, v in stab.observer_device_alone_by_gain.items())
        + " N/m.",
    ]
    return lines


def friction_section(results: Results) -> list[str]:
    """The A* argument, the Coulomb sweep and the Dahl variant."""
    friction, p = results.friction, results.params
    low, high = results.resolution.stability_range
    T = p.control.period
    t_d = 0.5 * T + p.sensors.amplifier_lag + p.sensors.dac_delay
    lines = [
        "## Friction at micro-motion",
        "",
        f"A contact oscillation of amplitude A and frequency ω gains π ω (K t_d − b − b_h) A² per cycle from the "
        f"sampled wall (t_d = T/2 + amplifier lag + DAC delay = {1e3 * t_d:.2f} ms) and loses 4 f_c A to Coulomb "
        "friction, so it can grow only from amplitudes above A* = 4 f_c / (π ω (K t_d − b − b_h)), "
        "ω = √((K + k_h)/(m + m_h)). At the paper's highest stiffness, "
        f"K = {friction.stiffness:,.0f} N/m, with f_c = {p.device.coulomb:g} N:",
        "",
        row("hand", "A* [mm]", "largest penetration F_max/K [mm]"),
        "|---|---:|---:|",
    ]
    for hand, amplitude in friction.needed_amplitude_m.items():
        shown = f"{1e3 * amplitude:.1f}" if math.isfinite(amplitude) else "no net energy from the wall"
        lines.append(row(HAND_LABELS[hand], shown, f"{1e3 * friction.largest_penetration_m:.2f}"))
    lines += [
        "",
        "An oscillation larger than the penetration leaves the unilateral wall, so where A* exceeds it the "
        "nonlinear loop cannot vibrate: the limits below are set by the friction model, not by the operator. "
        "Nonlinear limits, lowest across hands, against the Coulomb friction (hand giving it):",
        "",
        row("f_c [N]", *(LABELS[k] for k in CONTROLLERS)),
        "|---:|---:|---:|---:|",
    ]
    for i, level in enumerate(friction.coulomb_n):
        lines.append(
            row(
                f"{level:g}",
                *(
                    limit(friction.by_coulomb[k][i], low, high)
                    + (
                        f" ({HAND_LABELS[friction.hands_by_coulomb[k][i]]})"
                        if math.isfinite(friction.by_coulomb[k][i])
                        else ""
                    )
                    for k in CONTROLLERS
                ),
            )
        )
    lines += [
        "",
        f"Pre-sliding (Dahl, z_p = f_c/σ = {1e6 * friction.presliding_m:g} µm, f_c = {p.device.coulomb:g} N): "
        "micro-motion is elastic instead of stuck, but its loops still dissipate, and below one encoder count the "
        "controller sees no motion to amplify; lowest nonlinear limits "
        + ", ".join(
            f"{LABELS[k]} {limit(friction.dahl[k], low, high)} ({HAND_LABELS[friction.dahl_hands[k]]})"
            for k in CONTROLLERS
        )
        + " N/m.",
    ]
    return lines


def sensitivity_section(results: Results) -> list[str]:
    """The observer gain as an unknown, the hand grid, the amplifier lag and single changes."""
    sens = results.sensitivity
    sweep = sens.gain_sweep
    lines = [
        "## The observer gain, the hand and the amplifier",
        "",
        "The observer gain of the paper is unknown; the observer-based limit (linearised) against it, per hand:",
        "",
        row("c [N s/m]", *(f"{c:.3g}" for c in sweep.gains)),
        "|---|" + "---:|" * len(sweep.gains),
    ]
    lines += [
        row(HAND_LABELS.get(hand, hand), *(linear_limit(v) for v in values)) for hand, values in sweep.by_hand.items()
    ]
    grid = sens.hand_grid
    lines += [
        "",
        f"Hand models showing the paper's ordering CL < OL < DO (linearised), of {grid.size}: "
        + ", ".join(f"{n} at c = {c:g}" for c, n in zip(grid.gains, grid.ordered, strict=True))
        + ".",
        "",
        *per_hand_table("amplifier lag [ms]", [f"{lag:g}" for lag in sens.lags_ms], sens.by_lag),
    ]
    base = sens.single["baseline"]
    lines += [
        "",
        "Single changes (linearised), each hand on its own:",
        "",
        row("change", "hand", *(LABELS[k] for k in CONTROLLERS)),
        "|---|---|---:|---:|---:|",
    ]
    for label, by_hand in sens.single.items():
        for hand, limits in by_hand.items():
            cells = []
            for k in CONTROLLERS:
                before = base[hand][k]
                change = percent(limits[k], before) if label != "baseline" and limits[k] != before else "-"
                cells.append(linear_limit(limits[k]) + ("" if change == "-" else f" ({change})"))
            lines.append(row(label, HAND_LABELS[hand], *cells))
    return lines


def per_hand_table(heading: str, columns: list[str], series: dict[str, PerController[tuple[float, ...]]]) -> list[str]:
    """A table of each hand's limits per controller (rows) along a sweep (columns)."""
    lines = [row(heading, "controller", *columns), "|---|---|" + "---:|" * len(columns)]
    for hand, per in series.items():
        lines += [row(HAND_LABELS[hand], LABELS[k], *(linear_limit(v) for v in per[k])) for k in CONTROLLERS]
    return lines
