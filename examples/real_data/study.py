r"""The accuracy study on real recordings: FloBaRoID's KUKA LWR4+ excitation runs.

Run ``convert_flobaroid.py`` first (it explains where the data come from and their licence), then::

    python examples/real_data/study.py lwr4/ [--bandwidth 10] [--pushes 8] [--force 20]

It prints Markdown (the tables of docs/validation.md, "Real recordings"). Every figure is measured here:

1. **Observer error on contact-free data.** Nothing touches the robot, so the estimate *is* the error
   (model error plus noise). The NDOB at ``--bandwidth`` (its slowest direction) runs on the held-out runs
   with the nominal URDF the runs were recorded for (FloBaRoID's ``kuka_lwr4.urdf``, with its friction
   tags of 10 N m Coulomb and 1 N m s/rad viscous per joint, and without them) and with the model
   ``nldob.identify_dynamics`` fits on run 1 alone (inertias, viscous and Coulomb friction, and the torque
   offsets, removed with ``friction=``). Run 2 repeats run 1's trajectory; run 3
   is another trajectory, the honest hold-out. RMS per joint after the first second (start-up).
2. **Friction** fitted by nldob against FloBaRoID's identified URDF (``kuka_lwr4_identified.urdf``:
   ``damping`` viscous, ``friction`` Coulomb), the published values for this robot and these data.
3. **Noise at one bandwidth:** the NDOB for each ``bandwidth_direction`` and the momentum observer at the
   same ``--bandwidth`` on run 3 with the identified model: the RMS of the estimate (the error) and of its
   part above ``NOISE_CUTOFF_HZ`` (the estimate minus its zero-phase low-pass: the noise, without the slow
   model error).
4. **Semi-synthetic flange contacts.** Known forces :math:`f` at the flange (the origin of the last link)
   are added in software to run 3, :math:`\tau' = \tau - J^\top f` (the motor torque the same motion
   would have needed with the push), so the truth is known on top of the real noise and model error. The
   detector (:class:`nldob.ContactDetector`) is calibrated on runs 1 and 2 (contact-free) with the
   identified model; per push: detected or not, the link it is put on, the force error at the peak; and
   the false alarms (events away from every push).
"""

from __future__ import annotations

import argparse
import math
import warnings
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
from scipy import signal

import nldob
from nldob.bandwidth import observer_gain
from nldob.typing import BandwidthDirection, ObserverName
from nldob.wrench import frame_jacobian

#: The observers' start-up left out of the RMS (s).
START_UP = 1.0
#: The noise is the estimate's part above this frequency (Hz).
NOISE_CUTOFF_HZ = 2.0
#: The link a flange push acts on, and the frame at its origin.
FLANGE = "lwr_7_link"
#: Duration of one push (s), a half-sine of force.
PUSH_DURATION = 0.5


def rms(values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """RMS per column over the samples after the start-up."""
    kept = values[t >= t[0] + START_UP]
    return np.asarray(np.sqrt(np.mean(kept**2, axis=0)))


def above(values: np.ndarray, dt: float) -> np.ndarray:
    """The part of each column above :data:`NOISE_CUTOFF_HZ` (minus a zero-phase 4th-order Butterworth low-pass)."""
    sos = signal.butter(4, NOISE_CUTOFF_HZ, fs=1.0 / dt, output="sos")
    return np.asarray(values - signal.sosfiltfilt(sos, values, axis=0))


def row(name: str, values: np.ndarray, digits: int = 3) -> str:
    """A Markdown row: the name, each value, and their mean."""
    cells = [f"{value:.{digits}g}" for value in values]
    return f"| {name} | " + " | ".join(cells) + f" | {np.mean(values):.{digits}g} |"


def header(first: str, names: tuple[str, ...], last: str = "mean") -> str:
    """A Markdown header with one column per joint."""
    columns = [first, *(name.removesuffix("_joint") for name in names), last]
    return "| " + " | ".join(columns) + " |\n|" + "---|" * len(columns)


def published_friction(path: Path, joints: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Viscous (``damping``) and Coulomb (``friction``) per joint from a URDF's ``<dynamics>`` tags."""
    root = ElementTree.parse(path).getroot()
    tags = {joint.get("name"): joint.find("dynamics") for joint in root.iter("joint") if joint.get("type")}
    viscous = np.array([float(tags[name].get("damping", "nan")) for name in joints])  # type: ignore[union-attr]
    coulomb = np.array([float(tags[name].get("friction", "nan")) for name in joints])  # type: ignore[union-attr]
    return viscous, coulomb


def pushes(log: nldob.JointLog, count: int, force: float, seed: int) -> list[tuple[float, np.ndarray]]:
    """``count`` pushes (start time, force direction times ``force``) spread over the log after 2 s, seeded."""
    rng = np.random.default_rng(seed)
    starts = np.linspace(log.t[0] + 2.0, log.t[-1] - 1.0 - PUSH_DURATION, count)
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return [(float(start), force * direction) for start, direction in zip(starts, directions, strict=True)]


def with_pushes(
    robot: nldob.RobotModel, log: nldob.JointLog, plan: list[tuple[float, np.ndarray]], frame: str = FLANGE
) -> tuple[nldob.JointLog, np.ndarray]:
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
        linear = frame_jacobian(robot, log.position[k], frame)[:3]
        effort[k] -= linear.T @ forces[k]
    pushed = nldob.JointLog(
        log.t, log.position, log.velocity, effort, log.joint_names, source=log.source + " with flange pushes"
    )
    return pushed, forces


def contact_table(
    robot: nldob.RobotModel,
    free: list[nldob.JointLog],
    held_out: nldob.JointLog,
    bandwidth: float,
    count: int,
    force: float,
) -> list[str]:
    """Calibrate on ``free``, push ``held_out`` at the flange, and score the events (Markdown lines)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        detector = nldob.ContactDetector.calibrate(robot, free, bandwidth=bandwidth, geometry=False)
    plan = pushes(held_out, count, force, seed=1)
    pushed, forces = with_pushes(robot, held_out, plan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        events = detector.events(pushed)
    lines = [
        "| push | start (s) | detected after (s) | link | peak force (N) | true force at peak (N) | force error (N) |",
        "|---|---|---|---|---|---|---|",
    ]
    matched: set[int] = set()
    hits = right_link = 0
    errors = []
    for number, (start, _) in enumerate(plan, 1):
        found = [
            (i, event)
            for i, event in enumerate(events)
            if event.start <= start + PUSH_DURATION and event.end >= start and i not in matched
        ]
        if not found:
            lines.append(f"| {number} | {start:.2f} | not detected | | | | |")
            continue
        index, event = found[0]
        matched.add(index)
        hits += 1
        right_link += event.link == FLANGE
        k = int(np.argmin(np.abs(held_out.t - event.peak_time)))
        error = float(np.linalg.norm(np.asarray(event.force) - forces[k]))
        errors.append(error)
        lines.append(
            f"| {number} | {start:.2f} | {event.detected - start:.3f} | {event.link} | {event.peak_force:.1f} "
            f"| {np.linalg.norm(forces[k]):.1f} | {error:.1f} |"
        )
    false_alarms = len(events) - len(matched)
    median = f"{np.median(errors):.1f} N" if errors else "n/a"
    lines += [
        "",
        f"{hits} of {count} pushes of {force:g} N detected, {right_link} put on {FLANGE} (the flange link); "
        f"median force error at the peak {median}; {false_alarms} events away from every push "
        f"(threshold scale {detector.calibration.scale if detector.calibration else float('nan'):.3g}, "
        f"calibrated on {len(free)} contact-free runs).",
    ]
    return lines


def main(argv: list[str] | None = None) -> int:
    """Run the study and print its Markdown."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path, help="the directory convert_flobaroid.py wrote")
    parser.add_argument("--bandwidth", type=float, default=10.0, help="observer bandwidth [Hz] (default: 10)")
    parser.add_argument("--pushes", type=int, default=8, help="flange pushes added to run 3 (default: 8)")
    parser.add_argument("--force", type=float, default=20.0, help="peak force of a push [N] (default: 20)")
    args = parser.parse_args(argv)
    data: Path = args.data
    nominal = nldob.load_robot(data / "kuka_lwr4.urdf")
    runs = {k: nldob.read_log(data / f"run_{k}.npz", nominal) for k in (1, 2, 3)}
    names = nominal.dof_names
    dt = float(np.median(np.diff(runs[3].t)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        identified = nldob.identify_dynamics(nominal, runs[1])
    robot = identified.robot
    bare = nldob.load_robot(data / "kuka_lwr4.urdf")
    bare.set_friction(viscous=0.0, coulomb=0.0)
    gain_nominal = observer_gain(nominal, "ndob", args.bandwidth, dt).gain
    gain = observer_gain(robot, "ndob", args.bandwidth, dt).gain

    print(f"### Observer error on contact-free runs (NDOB, {args.bandwidth:g} Hz slowest direction; RMS, N m)\n")
    print(header("model, run", names))
    for k in (2, 3):
        before = nldob.estimate_log(runs[k], nominal, gain_nominal).external_effort
        without = nldob.estimate_log(runs[k], bare, gain_nominal).external_effort
        after = nldob.estimate_log(runs[k], robot, gain, friction=identified.friction).external_effort
        print(row(f"nominal URDF, run {k}", rms(before, runs[k].t)))
        print(row(f"nominal URDF without its friction tags, run {k}", rms(without, runs[k].t)))
        print(row(f"identified on run 1, run {k}", rms(after, runs[k].t)))

    viscous, coulomb = published_friction(data / "kuka_lwr4_identified.urdf", names)
    print("\n### Friction: nldob identify (run 1) against FloBaRoID's identified URDF\n")
    print(header("coefficient", names))
    print(row("viscous, nldob (N m s/rad)", identified.friction.viscous))
    print(row("viscous, FloBaRoID", viscous))
    print(row("Coulomb, nldob (N m)", identified.friction.coulomb))
    print(row("Coulomb, FloBaRoID", coulomb))
    print(row("offset, nldob (N m)", identified.friction.offset))

    print(f"\n### Noise at one bandwidth ({args.bandwidth:g} Hz), run 3, identified model (RMS, N m)\n")
    print(header("observer", names))
    settings: list[tuple[ObserverName, str, BandwidthDirection]] = [
        ("momentum", "momentum", "slowest"),
        ("ndob", "ndob, slowest", "slowest"),
        ("ndob", "ndob, neutral", "neutral"),
        ("ndob", "ndob, fastest", "fastest"),
    ]
    for observer, label, direction in settings:
        choice = observer_gain(robot, observer, args.bandwidth, dt, direction=direction)
        estimate = nldob.estimate_log(
            runs[3], robot, choice.gain, observer=observer, friction=identified.friction
        ).external_effort
        slow, fast = choice.range_hz
        print(row(f"{label}: error ({slow:.3g}-{fast:.3g} Hz)", rms(estimate, runs[3].t)))
        print(row(f"{label}: above {NOISE_CUTOFF_HZ:g} Hz", rms(above(estimate, dt), runs[3].t)))

    print(f"\n### Semi-synthetic flange pushes on run 3 (NDOB {args.bandwidth:g} Hz, identified model)\n")
    print("\n".join(contact_table(robot, [runs[1], runs[2]], runs[3], args.bandwidth, args.pushes, args.force)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
