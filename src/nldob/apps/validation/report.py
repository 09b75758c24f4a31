"""``nldob validate``: run the cross-check and the studies, write markdown, PNG figures and JSON.

Output in ``DIR``: ``validation.md`` (tables and figures), ``validation.json``
(every number), ``mujoco_ur5.png``, ``noise_tradeoff.png``, ``model_error.png``
and ``gain_choice.png``. The MuJoCo section is skipped, with a note, when the
optional ``validate`` extra is not installed. Figures use matplotlib's Agg
backend (no display needed).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from nldob.apps.progress_bar import Stages
from nldob.apps.validation import crosscheck, mujoco_robot, studies
from nldob.apps.validation.contact_report import contact_section, run_contact_study
from nldob.io.writers import write_text
from nldob.plots import new_figure, save_figure, tick_labels_everywhere

OBSERVER_LABELS = {"ndob": "NDOB", "momentum": "momentum"}
#: Simulated seconds of each MuJoCo cross-check run, quick and full.
MUJOCO_SECONDS = {True: 0.6, False: 1.2}
#: The stages of :func:`write_report`, in order (its progress).
VALIDATION_STAGES = (
    "MuJoCo cross-check",
    "observer family",
    "noise study",
    "model-error study",
    "gain study",
    "contact events",
    "report and figures",
)


def quick_caveat(quick: studies.StudyConfig | None = None) -> str:
    """What the numbers of a ``--quick`` run (study sizes ``quick``) are not good for (docs/validation.md)."""
    quick, full = quick or studies.StudyConfig.quick(), studies.StudyConfig.full()
    return (
        f"quick mode: MuJoCo runs of {MUJOCO_SECONDS[True]:g} s and a {quick.duration:g} s study run over "
        f"{len(quick.bandwidths_hz)} bandwidths (full: {MUJOCO_SECONDS[False]:g} s, {full.duration:g} s, "
        f"{len(full.bandwidths_hz)}). The agreement with the ideal responses and the biases at rest are the full "
        "run's to about 10 %; the errors against the truth, the sensor-noise errors and the best bandwidths "
        "are not (shorter runs, coarser grid). Run without --quick for the numbers to quote."
    )


def _percent(x: float | None) -> str:
    return "diverged" if x is None else f"{100 * x:.3g} %"


def _optional_percent(x: float | None) -> str:
    return "-" if x is None else _percent(x)


# ------------------------------------------------------------------ MuJoCo
def mujoco_section(data: dict[str, Any] | None, reason: str, out: Path) -> list[str]:
    """Markdown of the cross-validation (and its figure), or the reason it was skipped."""
    lines = ["## Against MuJoCo (an independent engine)", ""]
    if data is None:
        return [*lines, f"Skipped: {reason}", ""]
    lines += [
        f"Each robot tracks joint sinusoids under PD + MuJoCo's own bias force for {data['duration_s']:g} s "
        "(MuJoCo RK4 at 10 kHz, torque held over each 1 ms sample) while a smooth three-axis force pushes a "
        "distal body; the truth is J^T f from MuJoCo's `mj_jac`. Errors are RMS over the run relative to the "
        "RMS truth. *vs ideal* compares with the continuous-time observer response to the truth "
        "(`nldob.apps.validation.ideal`); *model* is the first-order prediction of that discrepancy from MuJoCo's "
        "own terms (`crosscheck.error_model`); the test tolerance is 1.25 x model + 0.1 %. *NDOB exact* is "
        "the NDOB's `exact` discretization (exact filter step, terms at the step's midpoint) on the same data.",
        "",
        "| robot | nv | observer | bandwidth | gain | vs truth | vs ideal | model | NDOB exact vs ideal "
        "| peak error / ISS bound (N m) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, entry in data["scenarios"].items():
        for run in entry["runs"]:
            lines.append(
                f"| {name}{' (free joint)' if entry['floating_base'] else ''} | {entry['nv']} | "
                f"{OBSERVER_LABELS[run['observer']]} ({run['discretization']}) | {run['bandwidth_hz']:g} Hz | "
                f"{run['gain']:.4g} | {_percent(run['vs_truth'])} | {_percent(run['vs_ideal'])} | "
                f"{_percent(run['error_model'])} | {_optional_percent(run['exact_vs_ideal'])} | "
                f"{run['peak_vs_truth_nm']:.3g} / {run['iss_bound_nm']:.3g} |"
            )
    ur5 = data["scenarios"].get("ur5", {}).get("samples")
    if ur5 is not None:
        _mujoco_figure(ur5, data["bandwidths_hz"][0], out / "mujoco_ur5.png")
        lines += ["", "![UR5 in MuJoCo](mujoco_ur5.png)"]
    return [*lines, ""]


def _mujoco_figure(ur5: dict[str, Any], bandwidth_hz: float, path: Path) -> None:
    """Truth, estimates and ideal responses of two UR5 joints (top), and each estimate minus its ideal (bottom).

    The estimates sit within 0.5 % of their ideals, so the ideals are drawn as markers on top of them and their
    difference gets panels of its own.
    """
    fig = new_figure(figsize=(11, 6.5), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    t = ur5["t"]
    every = max(1, len(t) // 25)
    for column, joint in enumerate((1, 2)):
        name = ur5["joint_names"][joint]
        top, bottom = axes[0, column], axes[1, column]
        top.plot(t, ur5["truth"][:, joint], color="k", lw=2.4, label="truth J^T f (MuJoCo)")
        for kind, color, marker in (("ndob", "tab:blue", "o"), ("momentum", "tab:orange", "s")):
            label = OBSERVER_LABELS[kind]
            top.plot(t, ur5[kind][:, joint], color=color, lw=1.2, label=f"{label} estimate")
            top.plot(
                t[::every],
                ur5[f"{kind}_ideal"][::every, joint],
                marker,
                color=color,
                fillstyle="none",
                linestyle="none",
                label=f"{label} ideal (continuous time)",
            )
            bottom.plot(t, ur5[kind][:, joint] - ur5[f"{kind}_ideal"][:, joint], color=color, lw=1.2)
        top.set_ylabel(f"{name}\nexternal torque [N m]")
        top.set_title(name, fontsize=10)
        bottom.set_ylabel(f"{name}\nestimate - ideal [N m]")
        for ax in (top, bottom):
            ax.set_xlabel("time [s]")
            ax.grid(alpha=0.3)
    tick_labels_everywhere(axes)
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="outside lower center", ncol=5, fontsize=8)
    fig.suptitle(f"UR5 in MuJoCo, {bandwidth_hz:g} Hz observers")
    save_figure(fig, path, dpi=110)


def _log_curves(axis: Any, x: Any, curves: dict[str, Any]) -> None:
    """Log-log curves with a marker each, the later ones smaller, so that curves that coincide stay visible."""
    markers = "osD^vP"
    for k, (label, values) in enumerate(curves.items()):
        points = [(b, e) for b, e in zip(x, values, strict=True) if e is not None]
        if points:
            size = 10 - 1.3 * k
            axis.loglog(
                *zip(*points, strict=True),
                marker=markers[k % len(markers)],
                markersize=size,
                fillstyle="none",
                lw=2.2 - 0.3 * k,
                label=label,
            )


def _shared_legend(fig: Any, axes: Any, ncol: int) -> None:
    """One legend below the panels (from the panel with the most entries), clear of the data."""
    handles, labels = max((ax.get_legend_handles_labels() for ax in np.ravel(axes)), key=lambda hl: len(hl[1]))
    fig.legend(handles, labels, loc="outside lower center", ncol=ncol, fontsize=8)


def run_cross_validation(quick: bool, names: tuple[str, ...] | None = None) -> tuple[dict[str, Any] | None, str]:
    """The cross-validation numbers (``names``: scenarios, default all), or ``None`` and why (MuJoCo missing)."""
    try:
        mujoco_robot.import_mujoco()
    except ImportError as error:
        return None, str(error)
    return crosscheck.cross_validate(duration=MUJOCO_SECONDS[quick], names=names), ""


def family_section(duration: float, names: tuple[str, ...] | None) -> tuple[dict[str, Any], list[str]]:
    """The observer family against its ideal responses in MuJoCo (smooth and ramp pushes): numbers and markdown."""
    from nldob.apps.validation import family

    data = family.family_crosscheck(duration=duration, names=names or family.NAMES)
    lines = [
        "## The observer family against MuJoCo (smooth and ramp pushes)",
        "",
        "Each observer's estimate against its ideal continuous-time response on MuJoCo's fine grid "
        "(`nldob.apps.validation.family`).",
        "",
        family.table(data),
    ]
    return data, lines


# ----------------------------------------------------------------- studies
def noise_section(data: dict[str, Any], out: Path) -> list[str]:
    """Markdown and figure of the sensor-noise study."""
    fig = new_figure(figsize=(11, 5), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    for axis, kind in zip(axes, studies.DISCRETIZATIONS, strict=True):
        _log_curves(axis, data["bandwidths_hz"], {case: rows[kind] for case, rows in data["errors"].items()})
        axis.set_title(OBSERVER_LABELS[kind])
        axis.set_xlabel("observer bandwidth [Hz]")
        axis.set_ylabel("RMS error / RMS truth")
        axis.grid(True, which="both", alpha=0.3)
    tick_labels_everywhere(axes)
    _shared_legend(fig, axes, ncol=3)
    save_figure(fig, out / "noise_tradeoff.png", dpi=110)
    bands = data["bandwidths_hz"]
    lines = [
        "## Sensor noise: the noise / bandwidth trade-off",
        "",
        f"UR5 with a 2 kg payload ({studies.__name__}, truth from `nldob.simulate`), pushed on every joint "
        f"(RMS truth {data['truth_rms_nm']:.3g} N m). Velocity from backward differences of the quantized angle; "
        f"torque noise white, sigma = {studies.TORQUE_NOISE_NM:g} N m. RMS error / RMS truth:",
        "",
        "| sensors | observer | " + " | ".join(f"{b:g} Hz" for b in bands) + " | best |",
        "|---|---|" + "---|" * (len(bands) + 1),
    ]
    for case, rows in data["errors"].items():
        for kind, row in rows.items():
            cells = " | ".join(_percent(x) for x in row)
            lines.append(
                f"| {case} | {OBSERVER_LABELS[kind]} | {cells} | {data['best_bandwidth_hz'][case][kind]:g} Hz |"
            )
    return [*lines, "", "![noise trade-off](noise_tradeoff.png)", ""]


def model_section(data: dict[str, Any], out: Path) -> list[str]:
    """Markdown and figure of the model-error study."""
    joints = data["joints"]
    labels = [label for label in data["cases"] if label != "exact model"]
    fig = new_figure(figsize=(12, 5), layout="constrained")
    axes = fig.subplots(1, 2)
    width = 0.8 / len(labels)
    for axis, key, title in zip(axes, ("rest_nm", "motion_rms_nm"), ("at rest", "in motion (RMS)"), strict=True):
        for i, label in enumerate(labels):
            values = np.abs(data["cases"][label]["ndob"][key])
            axis.bar(np.arange(len(joints)) + i * width, values, width, label=label)
        axis.set_xticks(np.arange(len(joints)) + 0.4 - width / 2, joints, rotation=30, ha="right", fontsize=8)
        axis.set_title(f"NDOB bias {title}")
        axis.set_ylabel("|bias| [N m]")
        axis.grid(True, axis="y", alpha=0.3)
    _shared_legend(fig, axes, ncol=4)
    save_figure(fig, out / "model_error.png", dpi=110)
    header = "| model given to the observer | observer | " + " | ".join(joints) + " |"
    rule = "|---|---|" + "---|" * len(joints)
    lines = [
        "## Model error: bias per joint",
        "",
        f"Plant: UR5 + {studies.PAYLOAD_KG:g} kg payload, viscous {studies.PLANT_VISCOUS.tolist()} N m s/rad and "
        f"Coulomb {studies.PLANT_COULOMB.tolist()} N m friction; observers at {data['bandwidth_hz']:g} Hz given a "
        "wrong model, no external force (so the estimate is all bias). At rest the observers converge to "
        "G_model(q) - G(q) (static friction taken as zero); in motion: RMS after the first fifth of the run.",
        "",
        "Bias at rest (N m):",
        "",
        header,
        rule,
    ]
    for label, case in data["cases"].items():
        for kind in studies.DISCRETIZATIONS:
            lines.append(
                f"| {label} | {OBSERVER_LABELS[kind]} | " + " | ".join(f"{x:.3g}" for x in case[kind]["rest_nm"]) + " |"
            )
    lines += ["", "Bias in motion, RMS (N m):", "", header, rule]
    for label, case in data["cases"].items():
        for kind in studies.DISCRETIZATIONS:
            cells = " | ".join(f"{x:.3g}" for x in case[kind]["motion_rms_nm"])
            lines.append(f"| {label} | {OBSERVER_LABELS[kind]} | {cells} |")
    return [*lines, "", "![model error](model_error.png)", ""]


def gain_section(data: dict[str, Any], out: Path) -> list[str]:
    """Markdown and figure of the gain study."""
    fig = new_figure(figsize=(11, 4.8), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    bands = data["bandwidths_hz"]
    for axis, kind in zip(axes, studies.DISCRETIZATIONS, strict=True):
        _log_curves(axis, bands, data["errors"][kind])
        axis.set_title(f"{OBSERVER_LABELS[kind]} (missing points: diverged)")
        axis.set_xlabel("observer bandwidth [Hz]")
        axis.set_ylabel("RMS error / RMS truth")
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=8, loc="lower left")
    tick_labels_everywhere(axes)
    save_figure(fig, out / "gain_choice.png", dpi=110)
    lines = [
        "## Gain choice: every discretization over the gain range",
        "",
        "Same UR5 run as the noise study, exact samples. NDOB gain c from `gain_for_bandwidth` (slowest "
        "direction), momentum K = 2 pi f. Forward Euler is run with `on_unstable='warn'` to show what the "
        f"refused gains would do (NDOB bound c < {data['euler_max_gain_ndob']:.3g}, momentum K < "
        f"{data['euler_max_gain_momentum']:.4g} rad/s); *diverged* = non-finite or above 1000x the truth.",
        "",
        "| observer | discretization | " + " | ".join(f"{b:g} Hz" for b in bands) + " |",
        "|---|---|" + "---|" * len(bands),
    ]
    for kind, rows in data["errors"].items():
        lines.append(
            f"| {OBSERVER_LABELS[kind]} | gain | " + " | ".join(f"{g:.4g}" for g in data["gains"][kind]) + " |"
        )
        for name, row in rows.items():
            lines.append(f"| {OBSERVER_LABELS[kind]} | {name} | " + " | ".join(_percent(x) for x in row) + " |")
    return [*lines, "", "![gain choice](gain_choice.png)", ""]


def _plain(value: Any) -> Any:
    """JSON-ready copy: arrays to lists, the figure samples dropped."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items() if k != "samples"}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.floating | np.integer | np.bool_):
        return value.item()
    return value


def write_report(
    out: Path,
    quick: bool = False,
    config: studies.StudyConfig | None = None,
    mujoco_names: tuple[str, ...] | None = None,
    contact: bool = True,
    progress: Stages | None = None,
) -> Path:
    """Run everything and write the report into ``out``; return the markdown's path.

    Args:
        out: Output directory (created if needed).
        quick: Shorter runs.
        config: Study sizes, overriding ``quick``'s.
        mujoco_names: Cross-validation scenarios (default: all of them).
        contact: Run the contact-events study (:mod:`nldob.apps.validation.contact_report`).
        progress: Told as each stage starts (:data:`VALIDATION_STAGES`), then once all are done.
    """

    def stage(done: int) -> None:
        if progress is not None:
            name = VALIDATION_STAGES[done] if done < len(VALIDATION_STAGES) else "done"
            progress(name, done, len(VALIDATION_STAGES))

    out.mkdir(parents=True, exist_ok=True)
    if config is None:
        config = studies.StudyConfig.quick() if quick else studies.StudyConfig.full()
    timings: dict[str, float] = {}
    start = time.perf_counter()
    stage(0)
    mujoco_data, reason = run_cross_validation(quick, mujoco_names)
    timings["mujoco_s"] = time.perf_counter() - start
    results: dict[str, Any] = {"quick": quick, "mujoco": mujoco_data, "mujoco_skipped": reason or None}
    family_lines: list[str] = []
    stage(1)
    if mujoco_data is not None:
        start = time.perf_counter()
        results["family"], family_lines = family_section(0.6 if quick else 1.2, mujoco_names)
        timings["family_s"] = time.perf_counter() - start
    for done, (name, study) in enumerate(
        (("noise", studies.noise_study), ("model_error", studies.model_error_study), ("gain", studies.gain_study)),
        start=2,
    ):
        stage(done)
        start = time.perf_counter()
        results[name] = study(config)
        timings[f"{name}_s"] = time.perf_counter() - start
    stage(5)
    start = time.perf_counter()  # contact events (nldob.apps.validation.contact_report)
    contact_data, contact_reason = run_contact_study(quick) if contact else (None, "not asked for")
    results["contact"], results["contact_skipped"] = contact_data, contact_reason or None
    timings["contact_s"] = time.perf_counter() - start
    results["timings"] = timings
    stage(6)
    lines = [
        "# nldob validation report",
        "",
        f"Generated by `nldob validate{' --quick' if quick else ''}` in {sum(timings.values()):.0f} s; every number is "
        "also in `validation.json`.",
        "",
        *([f"**{quick_caveat(config)}**", ""] if quick else []),
        *mujoco_section(mujoco_data, reason, out),
        *family_lines,
        *noise_section(results["noise"], out),
        *model_section(results["model_error"], out),
        *gain_section(results["gain"], out),
        *contact_section(contact_data, contact_reason, out),
    ]
    write_text(out / "validation.json", json.dumps(_plain(results), indent=1))
    path = out / "validation.md"
    write_text(path, "\n".join(lines) + "\n")
    stage(7)
    return path
