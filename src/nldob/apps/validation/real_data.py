r"""The accuracy study on real recordings (``nldob validate real --data DIR``): KUKA LWR4+ and Franka Panda.

The recordings are not in nldob (their licences ask for the source to come with them): the converters in
``examples/real_data`` write them from a clone of their repository, ``DIR/lwr4`` (FloBaRoID's three
contact-free excitation runs of a KUKA LWR4+, 200 Hz, LGPL-3.0, ``convert_flobaroid.py``) and ``DIR/panda``
(the excitation run of Gaz et al. 2019 on a Franka Panda, 1 kHz, GPL-3.0, ``convert_gaz_panda.py``). Each
dataset present is studied; every figure is measured here:

1. **Observer error on contact-free data.** Nothing touches the robot, so the estimate *is* the error
   (model error plus noise). The NDOB at ``bandwidth`` (its slowest direction) runs on held-out data with
   the nominal models and with the model :func:`nldob.identify_dynamics` fits (inertias, viscous and Coulomb
   friction, torque offsets, removed with ``friction=``). LWR: the URDF the runs were recorded for
   (FloBaRoID's ``kuka_lwr4.urdf``, with its friction tags and without them) and the published models
   (FloBaRoID's identified URDF with its negative ``friction`` tags removed, and Gaz et al.'s parameters;
   both with ``--repair-inertia``, whose changes are tabled), identified on run 1; run 2 repeats run 1's
   trajectory, run 3 is another, the honest hold-out. Panda: nldob's ``panda`` (the 7-joint arm, fingers
   locked, its 0.73 kg hand kept unless the variant removes it, ``--remove-subtree panda_hand``),
   identified on the first :data:`PANDA_FIT_FRACTION` of the run, evaluated on the rest (the trajectory
   is not periodic, so the rest is other motion). RMS per joint after :data:`START_UP` (the observer's
   start-up). The robot variant options (``--lock-joint``, ``--remove-subtree``, ``--repair-inertia``)
   apply to every model of the datasets studied (``--dataset``).
2. **Friction** fitted by nldob against published values where a file gives them (LWR: FloBaRoID's
   identified URDF, ``damping`` viscous and ``friction`` Coulomb).
3. **Noise at one bandwidth:** the NDOB for each ``bandwidth_direction`` and the momentum observer at the same
   ``bandwidth`` on the held-out data with the identified model: the RMS of the estimate and of its part above
   :data:`NOISE_CUTOFF_HZ` (the estimate minus its zero-phase low-pass: the noise without the slow model error).
4. **Semi-synthetic flange contacts.** Known forces :math:`f` at the flange are added in software to the
   held-out data, :math:`\tau' = \tau - J^\top f`, so the truth is known on top of the real noise and model
   error. The detector is calibrated on the contact-free fitting data with the identified model; per push:
   detected or not, the link it is put on (right if it moves with the flange) and its candidates (confidently
   wrong where none moves with the flange), the contact point's status, the force error at the event's peak;
   the force at the flange (the frame known) from the estimate at the push's peak, as the 6-D wrench and as
   a force alone, with the force axes the joints observe; the smallest singular value of the flange
   Jacobian along the run (6-D and its force rows); the flange force where nothing pushes; and the events
   away from every push.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tempfile
import time
import warnings
from collections.abc import Callable, Sequence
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
from nldob.robot_variants import RobotVariant
from nldob.robots import load_variant
from nldob.typing import Matrix, ObserverName, Vector
from nldob.wrench import contact_wrench_result, frame_jacobian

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
        repairs: Per published model compared, the bodies ``--repair-inertia`` changed (link, before, after).
    """

    name: str
    title: str
    models: list[tuple[str, RobotModel]]
    fit: list[JointLog]
    fit_label: str
    held_out: list[tuple[str, JointLog]]
    flange: str
    published: tuple[Vector, Vector, str] | None = None
    repairs: dict[str, list[dict[str, Any]]] = dataclasses.field(default_factory=dict)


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


def without_friction_tags(path: Path, folder: Path) -> Path:
    """A copy of the URDF ``path`` in ``folder`` with every ``<dynamics>``'s ``friction`` attribute removed."""
    root = ElementTree.parse(path).getroot()
    for dynamics in root.iter("dynamics"):
        dynamics.attrib.pop("friction", None)
    copy = folder / f"{path.stem}_no_friction_tags.urdf"
    ElementTree.ElementTree(root).write(copy, encoding="unicode")
    return copy


def inertia_changes(path: Path, repaired: RobotModel) -> list[dict[str, Any]]:
    """The bodies whose inertia ``--repair-inertia`` changed: the URDF as Pinocchio reads it against ``repaired``.

    Per body (named by its joint's child link): mass, centre of mass and principal moments about it, before and
    after (the repair's own table, :attr:`~nldob.RobotModel.notes`, rounds them to 4 digits).
    """
    raw = pin.buildModelFromUrdf(str(path))
    rows = []
    for joint in range(1, raw.njoints):
        before, after = raw.inertias[joint], repaired.model.inertias[repaired.model.getJointId(raw.names[joint])]
        if np.allclose(before.toDynamicParameters(), after.toDynamicParameters(), rtol=0.0, atol=1e-12):
            continue
        link = next(f.name for f in raw.frames if f.parentJoint == joint and f.type == pin.FrameType.BODY)
        rows.append(
            {
                "link": link,
                "mass_kg": [float(before.mass), float(after.mass)],
                "com_shift_m": float(np.linalg.norm(after.lever - before.lever)),
                "moments_before": np.linalg.eigvalsh(before.inertia).tolist(),
                "moments_after": np.linalg.eigvalsh(after.inertia).tolist(),
            }
        )
    return rows


def lwr4(folder: Path, variant: RobotVariant, scratch: Path) -> Dataset:
    """FloBaRoID's KUKA LWR4+ runs as ``convert_flobaroid.py`` wrote them, and the published models beside them.

    The published models, both with ``--repair-inertia`` (bodies of each break the triangle inequality):
    FloBaRoID's identified URDF with its ``friction`` tags removed (four are negative, which nldob refuses;
    its ``damping`` is kept) and the URDF with Gaz et al.'s parameters; ``variant`` applies to every model.
    """
    nominal = load_variant(folder / "kuka_lwr4.urdf", variant)
    bare = load_variant(folder / "kuka_lwr4.urdf", variant)
    bare.set_friction(viscous=0.0, coulomb=0.0)
    repaired = dataclasses.replace(variant, repair_inertia=True)
    untagged = without_friction_tags(folder / "kuka_lwr4_identified.urdf", scratch)
    identified = load_variant(untagged, repaired)
    gaz = load_variant(folder / "kuka_lwr4_gaz.urdf", repaired)
    published = {
        "published: FloBaRoID's identified URDF, friction tags removed, --repair-inertia": (untagged, identified),
        "published: Gaz et al. URDF, --repair-inertia": (folder / "kuka_lwr4_gaz.urdf", gaz),
    }
    runs = {k: read_log(folder / f"run_{k}.npz", nominal) for k in (1, 2, 3)}
    viscous, coulomb = published_friction(folder / "kuka_lwr4_identified.urdf", nominal.dof_names)
    return Dataset(
        name="lwr4",
        title="KUKA LWR4+ (FloBaRoID, 200 Hz)",
        models=[
            ("nominal URDF", nominal),
            ("nominal URDF without its friction tags", bare),
            *((label, robot) for label, (_, robot) in published.items()),
        ],
        fit=[runs[1], runs[2]],
        fit_label="run 1",
        held_out=[("run 2 (run 1's trajectory)", runs[2]), ("run 3 (another trajectory)", runs[3])],
        flange="lwr_7_link",
        published=(viscous, coulomb, "FloBaRoID's kuka_lwr4_identified.urdf"),
        repairs={label: inertia_changes(path, robot) for label, (path, robot) in published.items()},
    )


def panda(folder: Path, variant: RobotVariant, scratch: Path) -> Dataset:
    """The Panda run of Gaz et al. 2019 as ``convert_gaz_panda.py`` wrote it, split into fit and held-out parts.

    The model is nldob's ``panda`` (the 7-joint arm, fingers locked, its hand kept) as ``variant``
    (e.g. ``--remove-subtree panda_hand`` for a bare arm).
    """
    del scratch  # the published Panda model is not a file nldob reads
    robot = load_variant("panda", variant)
    log = read_log(folder / "excitation.npz", robot)
    cut = int(np.searchsorted(log.t, log.t[-1] * PANDA_FIT_FRACTION))
    fit = segment(log, 0, cut, f"first {PANDA_FIT_FRACTION:.0%}")
    held = segment(log, cut, len(log.t), "the rest")
    options = " ".join(variant.options())
    return Dataset(
        name="panda",
        title="Franka Panda (Gaz et al. 2019, 1 kHz)",
        models=[(f"panda {options}" if options else "panda (hand kept)", robot)],
        fit=[fit],
        fit_label=f"the first {PANDA_FIT_FRACTION:.0%}",
        held_out=[(f"held-out last {1 - PANDA_FIT_FRACTION:.0%} ({held.t[-1]:.1f} s)", held)],
        flange="panda_link8",
    )


#: The datasets the study knows: directory name, loader.
DATASETS: dict[str, Callable[[Path, RobotVariant, Path], Dataset]] = {"lwr4": lwr4, "panda": panda}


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


def contact_study(
    robot: RobotModel, friction: FrictionModel, data: Dataset, bandwidth: float, count: int, force: float
) -> dict[str, Any]:
    """Calibrate on the fitting logs, push the last held-out log at the flange, and score the events.

    Per push: the event's link, its candidates and point status (:class:`~nldob.contact.ContactEvent`), its
    force error at its peak; and the flange force from the estimate at the push's true peak, as the 6-D
    wrench (``--wrench full``) and as a force alone (``--wrench force``), with the force axes the joints
    observe there and the smallest singular values of the flange Jacobian (6-D, and its 3 force rows).
    Along the whole log: those singular values, and the flange force read where nothing pushes.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        detector = ContactDetector.calibrate(robot, data.fit, bandwidth=bandwidth, geometry=False)
    held = data.held_out[-1][1]
    plan = pushes(held, count, force, seed=1)
    pushed, forces = with_pushes(robot, held, plan, data.flange)
    dt = float(np.median(np.diff(held.t)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        events = detector.events(pushed)
        gain = observer_gain(robot, "ndob", bandwidth, dt).gain
        external = estimate_log(pushed, robot, gain, friction=friction).external_effort
        wrench = {
            mode: contact_wrench_result(robot, pushed.position, external, data.flange, mode=mode)
            for mode in ("full", "force")
        }
    model = robot.model
    flange_joint = model.frames[model.getFrameId(data.flange)].parentJoint

    def moves_with_flange(link: str) -> bool:
        return bool(model.frames[model.getFrameId(link)].parentJoint == flange_joint)

    rows: list[dict[str, Any]] = []
    matched: set[int] = set()
    for start, _ in plan:
        k = int(np.argmin(np.abs(held.t - (start + 0.5 * PUSH_DURATION))))  # the push's true peak
        row: dict[str, Any] = {
            "start": start,
            "sigma_min_6d": float(wrench["full"].sigma_min[k]),
            "sigma_min_force": float(wrench["force"].sigma_min[k]),
            "observable_force_axes": int(np.count_nonzero(np.asarray(wrench["full"].observable)[k, :3])),
            **{
                f"flange_error_{mode}_n": float(np.linalg.norm(np.asarray(result.wrench)[k, :3] - forces[k]))
                for mode, result in wrench.items()
            },
        }
        found = [
            i for i, e in enumerate(events) if e.start <= start + PUSH_DURATION and e.end >= start and i not in matched
        ]
        if not found:
            rows.append({**row, "detected": False})
            continue
        event = events[found[0]]
        matched.add(found[0])
        at = int(np.argmin(np.abs(held.t - event.peak_time)))
        candidates = list(event.candidates or (event.link,))
        row |= {
            "detected": True,
            "delay_s": event.detected - start,
            "link": event.link,
            "candidates": candidates,
            "right_link": moves_with_flange(event.link),
            "among_candidates": any(moves_with_flange(link) for link in candidates),
            "point_status": event.point_status,
            "point_spread_m": event.point_spread,
            "peak_force_n": event.peak_force,
            "true_force_n": float(np.linalg.norm(forces[at])),
            "force_error_n": float(np.linalg.norm(np.asarray(event.force) - forces[at])),
        }
        rows.append(row)
    scale = detector.calibration.scale if detector.calibration else math.nan
    free = (np.linalg.norm(forces, axis=1) == 0) & (held.t >= held.t[0] + START_UP)
    along = {
        name: np.percentile(np.asarray(wrench[mode].sigma_min), [0, 5, 50]).tolist()
        for name, mode in (("sigma_min_6d", "full"), ("sigma_min_force", "force"))
    }
    free_force = {
        mode: float(np.sqrt(np.mean(np.sum(np.asarray(result.wrench)[free, :3] ** 2, axis=1))))
        for mode, result in wrench.items()
    }
    return {
        "force_n": force,
        "asked": count,
        "pushes": rows,
        "false_alarms": len(events) - len(matched),
        "threshold_scale": scale,
        "along": along,
        "contact_free_force_rms_n": free_force,
    }


def repair_lines(repairs: dict[str, list[dict[str, Any]]]) -> list[str]:
    """The tables of what ``--repair-inertia`` changed in the published models."""
    lines: list[str] = []
    for label, rows in repairs.items():
        lines += ["", f"### What --repair-inertia changed ({label.removeprefix('published: ')})", ""]
        if not rows:
            lines.append("Nothing: every body is consistent.")
            continue
        lines += ["| link | mass (kg) | centre of mass moved (m) | principal moments before (kg m²) | after (kg m²) |"]
        lines += ["|---|---|---|---|---|"]
        for row in rows:
            before, after = (", ".join(f"{x:.6g}" for x in row[key]) for key in ("moments_before", "moments_after"))
            mass = " -> ".join(f"{m:.6g}" for m in row["mass_kg"])
            lines.append(f"| {row['link']} | {mass} | {row['com_shift_m']:.3g} | {before} | {after} |")
    return lines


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
        "contacts": contact_study(robot, friction, data, bandwidth, count, force),
        "repairs": data.repairs,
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
    notes = [f"Note: {note}." for note in dict.fromkeys(result.get("notes", [])) if not note.startswith("repaired")]
    lines = [f"## {result['title']}", "", *notes, *([""] if notes else [])]
    lines += [f"### Observer error on contact-free data (NDOB {f:g} Hz; RMS, N m)", ""]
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
    flange = result["flange"]
    lines += repair_lines(result.get("repairs", {}))
    lines += ["", f"### Semi-synthetic flange pushes (at {flange}; NDOB {f:g} Hz, identified model)", ""]
    lines += [
        "| push | start (s) | detected after (s) | link | candidates | point | event's force error (N) "
        f"| {flange} force error, full / force (N) | observable force axes | σ_min 6-D / force |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for number, push in enumerate(contacts["pushes"], 1):
        flange_cells = (
            f"{push['flange_error_full_n']:.1f} / {push['flange_error_force_n']:.1f} | {push['observable_force_axes']} "
            f"| {push['sigma_min_6d']:.3g} / {push['sigma_min_force']:.3g} |"
        )
        if not push["detected"]:
            lines.append(f"| {number} | {push['start']:.2f} | not detected | | | | | " + flange_cells)
            continue
        spread = "" if push["point_spread_m"] is None else f" ({push['point_spread_m']:.2g} m)"
        lines.append(
            f"| {number} | {push['start']:.2f} | {push['delay_s']:.3f} | {push['link']} "
            f"| {', '.join(push['candidates'])} | {push['point_status']}{spread} | {push['force_error_n']:.1f} | "
            + flange_cells
        )
    found = [push for push in contacts["pushes"] if push["detected"]]
    every = contacts["pushes"]

    def median(key: str, rows: list[dict[str, Any]]) -> str:
        return f"{np.median([p[key] for p in rows]):.1f} N" if rows else "n/a"

    statuses = {status: sum(p["point_status"] == status for p in found) for status in ("fixed", "open", "none")}
    along, free = contacts["along"], contacts["contact_free_force_rms_n"]
    lines += [
        "",
        f"{len(found)} of {len(every)} pushes of {contacts['force_n']:g} N detected"
        + (
            f" ({contacts['asked']} asked, {len(every)} fit {2 * PUSH_DURATION:g} s apart)"
            if len(every) < contacts["asked"]
            else ""
        )
        + f"; {sum(p['right_link'] for p in found)} put on a link moving with {flange}, "
        f"{sum(p['among_candidates'] for p in found)} with such a link among the candidates, "
        f"{sum(not p['among_candidates'] for p in found)} confidently wrong (no candidate moves with it); "
        f"contact point {statuses['fixed']} fixed, {statuses['open']} open, {statuses['none']} none; "
        f"median force error of the events at their peak {median('force_error_n', found)}; "
        f"{contacts['false_alarms']} events away from every push (threshold scale {contacts['threshold_scale']:.3g}).",
        "",
        f"The force at {flange} from the estimate at each push's peak (the frame known): median error "
        f"{median('flange_error_full_n', every)} as the 6-D wrench (--wrench full), "
        f"{median('flange_error_force_n', every)} as a force alone (--wrench force). Along the held-out log the "
        f"smallest singular value of {flange}'s Jacobian is {along['sigma_min_6d'][2]:.3g} (median; 5th "
        f"percentile {along['sigma_min_6d'][1]:.3g}, least {along['sigma_min_6d'][0]:.3g}) for the 6-D wrench and "
        f"{along['sigma_min_force'][2]:.3g} (median; 5th percentile {along['sigma_min_force'][1]:.3g}, least "
        f"{along['sigma_min_force'][0]:.3g}) for its force rows; where nothing pushes, the flange force reads "
        f"{free['full']:.3g} N RMS (full) and {free['force']:.3g} N RMS (force).",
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
    variant: RobotVariant | None = None,
    datasets: Sequence[str] = (),
) -> Path:
    """Study every dataset under ``data_dir``; write ``real_data.md`` and ``real_data.json`` into ``out``.

    Args:
        data_dir: The folder holding ``lwr4/`` and/or ``panda/`` (the converters' output).
        out: The folder the report is written to (created).
        bandwidth: The observers' bandwidth (Hz).
        count: Flange pushes per robot.
        force: Peak force of a push (N).
        progress: Told as each dataset's study starts.
        variant: The robot as mounted, applied to each dataset's models (e.g. ``panda_hand`` removed).
        datasets: Only these of :data:`DATASETS` (empty: every one present).

    Raises:
        InvalidParameterError: ``data_dir`` holds none of the datasets (:data:`DATASETS`), or not one asked for.
    """
    unknown = [name for name in datasets if name not in DATASETS]
    if unknown:
        raise InvalidParameterError(f"dataset {unknown[0]!r} is not one of {', '.join(DATASETS)}")
    missing = [name for name in datasets if not (data_dir / name).is_dir()]
    if missing:
        raise InvalidParameterError(f"{data_dir} has no {missing[0]}/: write it with examples/real_data's converter")
    present = [name for name in DATASETS if (data_dir / name).is_dir() and (not datasets or name in datasets)]
    if not present:
        raise InvalidParameterError(
            f"{data_dir} holds none of {', '.join(f'{name}/' for name in DATASETS)}: write them with "
            "examples/real_data/convert_flobaroid.py and convert_gaz_panda.py"
        )
    variant = variant or RobotVariant()
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, Any] = {}
    lines = ["# nldob on real recordings", "", "", ""]
    for done, name in enumerate(present):
        if progress is not None:
            progress(name, done, len(present))
        start = time.perf_counter()
        with tempfile.TemporaryDirectory() as scratch:
            data = DATASETS[name](data_dir / name, variant, Path(scratch))
        results[name] = study(data, bandwidth, count, force)
        results[name]["notes"] = [note for _, model in data.models for note in model.notes]
        results[name]["seconds"] = time.perf_counter() - start
        lines += markdown(results[name])
    if progress is not None:
        progress("done", len(present), len(present))
    chosen = "".join(f" --dataset {name}" for name in datasets)
    options = "".join(f" {option}" for option in variant.options())
    figures = f"--bandwidth {bandwidth:g} --pushes {count} --force {force:g}"
    command = f"nldob validate real --data DIR{chosen}{options} {figures}"
    lines[2] = f"Generated by `{command}`; every number is also in `real_data.json`."
    write_text(out / "real_data.json", json.dumps(results, indent=1))
    path = out / "real_data.md"
    write_text(path, "\n".join(lines))
    return path
