r"""The accuracy study on real recordings (``nldob validate real --data DIR``): KUKA LWR4+ and Franka Panda.

The recordings are not in nldob (their licences ask for the source to come with them): the converters in
``examples/real_data`` write them from a clone of their repository, ``DIR/lwr4`` (FloBaRoID's three
contact-free excitation runs of a KUKA LWR4+, 200 Hz, LGPL-3.0, ``convert_flobaroid.py``) and ``DIR/panda``
(the excitation run of Gaz et al. 2019 on a Franka Panda, 1 kHz, GPL-3.0, ``convert_gaz_panda.py``). Each
dataset present is studied; every figure is measured here:

1. **Observer error on contact-free data.** Nothing touches the robot, so the estimate *is* the error
   (model error plus noise). The NDOB at ``bandwidth`` (its slowest direction) runs on held-out data with
   the nominal model and with the model :func:`nldob.identify_dynamics` fits (inertias, viscous and Coulomb
   friction, torque offsets, removed with ``friction=``). LWR: the URDF the runs were recorded for
   (FloBaRoID's ``kuka_lwr4.urdf``, with its friction tags and without them), identified on run 1; run 2
   repeats run 1's trajectory, run 3 is another, the honest hold-out. Panda: example-robot-data's
   ``panda`` with its finger joints locked (:func:`pinocchio.buildReducedModel`; its hand, 0.73 kg on link 7,
   stays in the model although the arm may have been logged without it), identified on the first
   :data:`PANDA_FIT_FRACTION` of the run, evaluated on the rest (the trajectory is not periodic, so the rest
   is other motion). RMS per joint after :data:`START_UP` (the observer's start-up).
2. **Friction** fitted by nldob against published values where a file gives them (LWR: FloBaRoID's
   identified URDF, ``damping`` viscous and ``friction`` Coulomb).
3. **Noise at one bandwidth:** the NDOB for each ``bandwidth_direction`` and the momentum observer at the same
   ``bandwidth`` on the held-out data with the identified model: the RMS of the estimate and of its part above
   :data:`NOISE_CUTOFF_HZ` (the estimate minus its zero-phase low-pass: the noise without the slow model error).
4. **Semi-synthetic flange contacts.** Known forces :math:`f` at the flange are added in software to the
   held-out data, :math:`\tau' = \tau - J^\top f`, so the truth is known on top of the real noise and model
   error. The detector is calibrated on the contact-free fitting data with the identified model; per push:
   detected or not, the link it is put on (right if it moves with the flange), the force error at the peak;
   and the events away from every push.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin
from scipy import signal

from nldob.bandwidth import observer_gain
from nldob.contact import ContactDetector
from nldob.estimation import estimate_log
from nldob.exceptions import InvalidParameterError
from nldob.fit_samples import log_samples
from nldob.friction import DEFAULT_CUTOFF_HZ, FrictionModel
from nldob.identification.identify import identify_dynamics
from nldob.io import JointLog, read_log
from nldob.io.writers import write_text
from nldob.model import RobotModel
from nldob.observers.nonlinear import BANDWIDTH_DIRECTIONS
from nldob.robots import load_robot
from nldob.typing import Matrix, ObserverName, Vector
from nldob.wrench import frame_jacobian

#: The observers' start-up left out of the RMS (s).
START_UP = 1.0
#: The noise is the estimate's part above this frequency (Hz).
NOISE_CUTOFF_HZ = 2.0
#: Duration of one push (s), a half-sine of force.
PUSH_DURATION = 0.5
#: The part of the Panda run the model is identified on (the rest is held out).
PANDA_FIT_FRACTION = 2.0 / 3.0
#: Told as each dataset's study starts: (stage name, stages done, stages in all).
Stages = Callable[[str, int, int], None]


@dataclass
class Dataset:
    """One robot's recordings as the study uses them.

    Attributes:
        name: The directory's name under ``--data`` (``lwr4``, ``panda``).
        title: A heading for the report.
        models: The nominal models compared (label, robot).
        fit: The contact-free logs: the model is identified on the first, the detector calibrated on all.
        fit_label: What the first of ``fit`` is, for the report.
        held_out: The logs the error is measured on (label, log); the last is the contacts' and the noise's.
        flange: The frame the semi-synthetic pushes act at.
        published: Published viscous and Coulomb friction per joint and their source, if any.
    """

    name: str
    title: str
    models: list[tuple[str, RobotModel]]
    fit: list[JointLog]
    fit_label: str
    held_out: list[tuple[str, JointLog]]
    flange: str
    published: tuple[Vector, Vector, str] | None = None


def rms(values: Matrix, t: Vector) -> Vector:
    """RMS per column over the samples after :data:`START_UP`."""
    kept = values[t >= t[0] + START_UP]
    return np.asarray(np.sqrt(np.mean(kept**2, axis=0)))


def above(values: Matrix, dt: float) -> Matrix:
    """The part of each column above :data:`NOISE_CUTOFF_HZ` (minus a zero-phase 4th-order Butterworth low-pass)."""
    sos = signal.butter(4, NOISE_CUTOFF_HZ, fs=1.0 / dt, output="sos")
    return np.asarray(values - signal.sosfiltfilt(sos, values, axis=0))


def prediction_error(robot: RobotModel, log: JointLog, friction: FrictionModel | None) -> Vector:
    r"""RMS per joint of the torque a model predicts from the motion, :math:`\tau - \hat\tau(q, \dot q, \ddot q)`.

    On the samples :func:`nldob.identify_dynamics` fits (:func:`~nldob.fit_samples.log_samples`:
    zero-phase low-passed at :data:`~nldob.friction.DEFAULT_CUTOFF_HZ`, the acceleration differentiated), so the
    figure is the identification's own criterion, without the observer's filter or start-up: inverse dynamics
    plus the robot's viscous and Coulomb friction (``friction``'s, with its offsets, where given).
    """
    samples = log_samples(robot, log, DEFAULT_CUTOFF_HZ)
    if friction is None:
        viscous, coulomb, offset = robot.viscous, robot.coulomb, np.zeros(robot.nv)
    else:
        viscous, coulomb, offset = friction.viscous, friction.coulomb, friction.offsets(robot)
    model, data = robot.model, robot.model.createData()
    rigid = [pin.rnea(model, data, robot.configuration(q), v, a) for q, v, a in zip(samples.q, samples.v, samples.a)]
    predicted = np.array(rigid)  # the rigid body's torque, without the model's friction (added next)
    predicted += samples.v * viscous + samples.sign * coulomb + offset
    return np.asarray(np.sqrt(np.mean((samples.tau - predicted) ** 2, axis=0)))


def published_friction(path: Path, joints: tuple[str, ...]) -> tuple[Vector, Vector]:
    """Viscous (``damping``) and Coulomb (``friction``) per joint from a URDF's ``<dynamics>`` tags (NaN: none)."""
    root = ElementTree.parse(path).getroot()
    tags = {joint.get("name"): joint.find("dynamics") for joint in root.iter("joint")}

    def value(name: str, key: str) -> float:
        tag = tags.get(name)
        return float(tag.get(key, "nan")) if tag is not None else math.nan

    return np.array([value(n, "damping") for n in joints]), np.array([value(n, "friction") for n in joints])


def segment(log: JointLog, start: int, stop: int, label: str) -> JointLog:
    """Samples ``start:stop`` of ``log``, its time from 0."""
    return JointLog(
        log.t[start:stop] - log.t[start],
        log.position[start:stop],
        log.velocity[start:stop],
        log.effort[start:stop],
        log.joint_names,
        source=f"{log.source} ({label})",
    )


def lwr4(folder: Path) -> Dataset:
    """FloBaRoID's KUKA LWR4+ runs as ``convert_flobaroid.py`` wrote them."""
    nominal = load_robot(folder / "kuka_lwr4.urdf")
    bare = load_robot(folder / "kuka_lwr4.urdf")
    bare.set_friction(viscous=0.0, coulomb=0.0)
    runs = {k: read_log(folder / f"run_{k}.npz", nominal) for k in (1, 2, 3)}
    viscous, coulomb = published_friction(folder / "kuka_lwr4_identified.urdf", nominal.dof_names)
    return Dataset(
        name="lwr4",
        title="KUKA LWR4+ (FloBaRoID, 200 Hz)",
        models=[("nominal URDF", nominal), ("nominal URDF without its friction tags", bare)],
        fit=[runs[1], runs[2]],
        fit_label="run 1",
        held_out=[("run 2 (run 1's trajectory)", runs[2]), ("run 3 (another trajectory)", runs[3])],
        flange="lwr_7_link",
        published=(viscous, coulomb, "FloBaRoID's kuka_lwr4_identified.urdf"),
    )


def panda_arm() -> RobotModel:
    """example-robot-data's ``panda`` with its finger joints locked at the neutral position (the hand kept)."""
    full = load_robot("panda")
    fingers = [full.model.getJointId(name) for name in full.joint_names if "finger" in name]
    reduced = pin.buildReducedModel(full.model, fingers, pin.neutral(full.model))
    return RobotModel(reduced, full.source, name="panda (fingers locked)")


def panda(folder: Path) -> Dataset:
    """The Panda run of Gaz et al. 2019 as ``convert_gaz_panda.py`` wrote it, split into fit and held-out parts."""
    robot = panda_arm()
    log = read_log(folder / "excitation.npz", robot)
    cut = int(np.searchsorted(log.t, log.t[-1] * PANDA_FIT_FRACTION))
    fit = segment(log, 0, cut, f"first {PANDA_FIT_FRACTION:.0%}")
    held = segment(log, cut, len(log.t), "the rest")
    return Dataset(
        name="panda",
        title="Franka Panda (Gaz et al. 2019, 1 kHz)",
        models=[("example-robot-data panda, fingers locked (hand kept)", robot)],
        fit=[fit],
        fit_label=f"the first {PANDA_FIT_FRACTION:.0%}",
        held_out=[(f"held-out last {1 - PANDA_FIT_FRACTION:.0%} ({held.t[-1]:.1f} s)", held)],
        flange="panda_link8",
    )


#: The datasets the study knows: directory name, loader.
DATASETS: dict[str, Callable[[Path], Dataset]] = {"lwr4": lwr4, "panda": panda}


def pushes(log: JointLog, count: int, force: float, seed: int) -> list[tuple[float, Vector]]:
    """Up to ``count`` pushes (start time, force direction times ``force``) over the log after 2 s, seeded.

    The pushes start at least ``2 * PUSH_DURATION`` apart (a push, then as long without), so a short log
    gets fewer than ``count``; the report says how many were made.
    """
    rng = np.random.default_rng(seed)
    first, last = log.t[0] + 2.0, log.t[-1] - 1.0 - PUSH_DURATION
    if last < first:
        raise InvalidParameterError(f"{log.source} lasts {log.t[-1] - log.t[0]:.3g} s: too short for a push")
    fitting = min(int(count), 1 + int((last - first) // (2.0 * PUSH_DURATION)))
    starts = np.linspace(first, last, fitting)
    directions = rng.normal(size=(fitting, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return [(float(start), force * direction) for start, direction in zip(starts, directions, strict=True)]


def with_pushes(
    robot: RobotModel, log: JointLog, plan: list[tuple[float, Vector]], frame: str
) -> tuple[JointLog, Matrix]:
    r"""The log with the pushes at ``frame``'s origin taken off the effort, :math:`\tau - J^\top f`, and the forces.

    Returns:
        The pushed log and the force (world frame, N) at each sample, (N, 3).
    """
    forces = np.zeros((len(log.t), 3))
    for start, force in plan:
        inside = (log.t >= start) & (log.t <= start + PUSH_DURATION)
        forces[inside] = np.outer(np.sin(math.pi * (log.t[inside] - start) / PUSH_DURATION), force)
    effort = log.effort.copy()
    for k in np.flatnonzero(np.linalg.norm(forces, axis=1) > 0):
        effort[k] -= frame_jacobian(robot, log.position[k], frame)[:3].T @ forces[k]
    pushed = JointLog(log.t, log.position, log.velocity, effort, log.joint_names, source=log.source + " with pushes")
    return pushed, forces


def contact_study(robot: RobotModel, data: Dataset, bandwidth: float, count: int, force: float) -> dict[str, Any]:
    """Calibrate on the fitting logs, push the last held-out log at the flange, and score the events."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        detector = ContactDetector.calibrate(robot, data.fit, bandwidth=bandwidth, geometry=False)
    held = data.held_out[-1][1]
    plan = pushes(held, count, force, seed=1)
    pushed, forces = with_pushes(robot, held, plan, data.flange)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        events = detector.events(pushed)
    model = robot.model
    flange_joint = model.frames[model.getFrameId(data.flange)].parentJoint
    rows: list[dict[str, Any]] = []
    matched: set[int] = set()
    for start, _ in plan:
        found = [
            i for i, e in enumerate(events) if e.start <= start + PUSH_DURATION and e.end >= start and i not in matched
        ]
        if not found:
            rows.append({"start": start, "detected": False})
            continue
        event = events[found[0]]
        matched.add(found[0])
        k = int(np.argmin(np.abs(held.t - event.peak_time)))
        rows.append(
            {
                "start": start,
                "detected": True,
                "delay_s": event.detected - start,
                "link": event.link,
                "right_link": bool(model.frames[model.getFrameId(event.link)].parentJoint == flange_joint),
                "peak_force_n": event.peak_force,
                "true_force_n": float(np.linalg.norm(forces[k])),
                "force_error_n": float(np.linalg.norm(np.asarray(event.force) - forces[k])),
            }
        )
    scale = detector.calibration.scale if detector.calibration else math.nan
    false_alarms = len(events) - len(matched)
    return {"force_n": force, "asked": count, "pushes": rows, "false_alarms": false_alarms, "threshold_scale": scale}


def study(data: Dataset, bandwidth: float, count: int, force: float) -> dict[str, Any]:
    """Sections 1-4 of the module docstring on one dataset, as numbers."""
    names = data.models[0][1].dof_names
    dt = float(np.median(np.diff(data.held_out[-1][1].t)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        identified = identify_dynamics(data.models[0][1], data.fit[0])
    robot, friction = identified.robot, identified.friction
    errors: dict[str, dict[str, list[float]]] = {}
    predictions: dict[str, dict[str, list[float]]] = {}
    identified_label = f"identified on {data.fit_label}"
    for label, log in data.held_out:
        rows: dict[str, list[float]] = {}
        predicted: dict[str, list[float]] = {}
        for model_label, model in data.models:
            gain = observer_gain(model, "ndob", bandwidth, dt).gain
            rows[model_label] = rms(estimate_log(log, model, gain).external_effort, log.t).tolist()
            predicted[model_label] = prediction_error(model, log, None).tolist()
        gain = observer_gain(robot, "ndob", bandwidth, dt).gain
        estimate = estimate_log(log, robot, gain, friction=friction).external_effort
        rows[identified_label] = rms(estimate, log.t).tolist()
        predicted[identified_label] = prediction_error(robot, log, friction).tolist()
        errors[label], predictions[label] = rows, predicted
    held = data.held_out[-1][1]
    noise: dict[str, dict[str, Any]] = {}
    settings: list[tuple[ObserverName, str]] = [("momentum", "slowest")]
    settings += [("ndob", direction) for direction in BANDWIDTH_DIRECTIONS]
    for observer, direction in settings:
        choice = observer_gain(robot, observer, bandwidth, dt, direction=direction)  # type: ignore[arg-type]
        estimate = estimate_log(held, robot, choice.gain, observer=observer, friction=friction).external_effort
        label = "momentum" if observer == "momentum" else f"ndob, {direction}"
        noise[label] = {
            "range_hz": list(choice.range_hz),
            "error": rms(estimate, held.t).tolist(),
            "above_cutoff": rms(above(estimate, dt), held.t).tolist(),
        }
    result: dict[str, Any] = {
        "title": data.title,
        "joints": list(names),
        "bandwidth_hz": bandwidth,
        "errors": errors,
        "prediction": predictions,
        "friction": _friction(friction, data.published),
        "noise": noise,
        "contacts": contact_study(robot, data, bandwidth, count, force),
        "flange": data.flange,
    }
    return result


def _friction(friction: FrictionModel, published: tuple[Vector, Vector, str] | None) -> dict[str, Any]:
    """The friction nldob fitted, and the published values beside it where there are some."""
    out: dict[str, Any] = {
        "viscous": friction.viscous.tolist(),
        "coulomb": friction.coulomb.tolist(),
        "offset": friction.offset.tolist(),
    }
    if published is not None:
        out["published"] = {"viscous": published[0].tolist(), "coulomb": published[1].tolist(), "source": published[2]}
    return out


def _row(name: str, values: list[float], digits: int = 3) -> str:
    """A Markdown row: the name, each value, and their mean."""
    cells = [f"{value:.{digits}g}" for value in values]
    return f"| {name} | " + " | ".join(cells) + f" | {np.mean(values):.{digits}g} |"


def _header(first: str, names: list[str]) -> str:
    """A Markdown header with one column per joint and the mean."""
    columns = [first, *(name.removesuffix("_joint") for name in names), "mean"]
    return "| " + " | ".join(columns) + " |\n|" + "---|" * len(columns)


def markdown(result: dict[str, Any]) -> list[str]:
    """One dataset's tables."""
    names, f = result["joints"], result["bandwidth_hz"]
    lines = [f"## {result['title']}", "", f"### Observer error on contact-free data (NDOB {f:g} Hz; RMS, N m)", ""]
    lines.append(_header("model, data", names))
    for data_label, rows in result["errors"].items():
        lines += [_row(f"{model}, {data_label}", values) for model, values in rows.items()]
    lines += ["", f"### Torque predicted from the motion (low-passed at {DEFAULT_CUTOFF_HZ:g} Hz; RMS, N m)", ""]
    lines.append(_header("model, data", names))
    for data_label, rows in result["prediction"].items():
        lines += [_row(f"{model}, {data_label}", values) for model, values in rows.items()]
    fit = result["friction"]
    lines += ["", "### Friction fitted by nldob identify", "", _header("coefficient", names)]
    lines += [_row("viscous, nldob (N m s/rad)", fit["viscous"]), _row("Coulomb, nldob (N m)", fit["coulomb"])]
    if "published" in fit:
        source = fit["published"]["source"]
        lines += [_row(f"viscous, {source}", fit["published"]["viscous"])]
        lines += [_row(f"Coulomb, {source}", fit["published"]["coulomb"])]
    lines += [_row("offset, nldob (N m)", fit["offset"])]
    lines += ["", f"### Noise at one bandwidth ({f:g} Hz), held-out data, identified model (RMS, N m)", ""]
    lines.append(_header("observer", names))
    for label, values in result["noise"].items():
        slow, fast = values["range_hz"]
        lines.append(_row(f"{label}: error ({slow:.3g}-{fast:.3g} Hz)", values["error"]))
        lines.append(_row(f"{label}: above {NOISE_CUTOFF_HZ:g} Hz", values["above_cutoff"]))
    contacts = result["contacts"]
    lines += ["", f"### Semi-synthetic flange pushes (at {result['flange']}; NDOB {f:g} Hz, identified model)", ""]
    lines += ["| push | start (s) | detected after (s) | link | peak force (N) | true force at peak (N) | error (N) |"]
    lines += ["|---|---|---|---|---|---|---|"]
    for number, push in enumerate(contacts["pushes"], 1):
        if not push["detected"]:
            lines.append(f"| {number} | {push['start']:.2f} | not detected | | | | |")
            continue
        lines.append(
            f"| {number} | {push['start']:.2f} | {push['delay_s']:.3f} | {push['link']} | {push['peak_force_n']:.1f} "
            f"| {push['true_force_n']:.1f} | {push['force_error_n']:.1f} |"
        )
    found = [push for push in contacts["pushes"] if push["detected"]]
    median = f"{np.median([p['force_error_n'] for p in found]):.1f} N" if found else "n/a"
    lines += [
        "",
        f"{len(found)} of {len(contacts['pushes'])} pushes of {contacts['force_n']:g} N detected"
        + (
            f" ({contacts['asked']} asked, {len(contacts['pushes'])} fit {2 * PUSH_DURATION:g} s apart)"
            if len(contacts["pushes"]) < contacts["asked"]
            else ""
        )
        + ", "
        f"{sum(p['right_link'] for p in found)} put on a link moving with {result['flange']}; median force error "
        f"at the peak {median}; {contacts['false_alarms']} events away from every push "
        f"(threshold scale {contacts['threshold_scale']:.3g}).",
        "",
    ]
    return lines


def write_report(
    data_dir: Path,
    out: Path,
    bandwidth: float = 10.0,
    count: int = 8,
    force: float = 20.0,
    progress: Stages | None = None,
) -> Path:
    """Study every dataset under ``data_dir``; write ``real_data.md`` and ``real_data.json`` into ``out``.

    Raises:
        InvalidParameterError: ``data_dir`` holds none of the datasets (:data:`DATASETS`).
    """
    present = [name for name in DATASETS if (data_dir / name).is_dir()]
    if not present:
        raise InvalidParameterError(
            f"{data_dir} holds none of {', '.join(f'{name}/' for name in DATASETS)}: write them with "
            "examples/real_data/convert_flobaroid.py and convert_gaz_panda.py"
        )
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, Any] = {}
    lines = ["# nldob on real recordings", "", "", ""]
    for done, name in enumerate(present):
        if progress is not None:
            progress(name, done, len(present))
        start = time.perf_counter()
        results[name] = study(DATASETS[name](data_dir / name), bandwidth, count, force)
        results[name]["seconds"] = time.perf_counter() - start
        lines += markdown(results[name])
    if progress is not None:
        progress("done", len(present), len(present))
    command = f"nldob validate real --data DIR --bandwidth {bandwidth:g} --pushes {count} --force {force:g}"
    lines[2] = f"Generated by `{command}`; every number is also in `real_data.json`."
    write_text(out / "real_data.json", json.dumps(results, indent=1))
    path = out / "real_data.md"
    write_text(path, "\n".join(lines))
    return path
