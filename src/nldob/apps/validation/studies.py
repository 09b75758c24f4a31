r"""Studies of how wrong the estimate gets when the sensors or the model are not perfect.

All three use a UR5 (example-robot-data) simulated by :func:`nldob.simulate`
(Pinocchio ABA, RK4 at 10 kHz inside a 1 kHz zero-order hold; the MuJoCo
cross-check in :mod:`nldob.apps.validation.crosscheck` is what establishes that
this simulator and the observers agree with an independent engine). The robot
tracks slow joint sinusoids :math:`q_0 + A(1 - \cos\omega_i t)` under a PD
controller plus the plant's gravity, while a known joint torque :math:`d(t)`
(smooth presses on every joint) pushes it.

- **Sensor noise.** Encoder quantization (14-bit and 20-bit per revolution),
  velocity from backward differences of the quantized angle
  :math:`\dot q_k = (q_k - q_{k-1})/\Delta t`, and white torque noise
  (:data:`TORQUE_NOISE_NM`, an assumption standing for current-sensing noise).
  Estimate error against the truth over a range of bandwidths, the NDOB and the momentum observer:
  lag dominates at low bandwidth, noise at high bandwidth.
- **Model error.** The plant carries a 2 kg payload and joint friction; the
  observer's model gets the payload mass ±20 %, link inertias +10 % or ±10 %
  at random, or the friction mis-identified. Bias (estimate minus truth) per
  joint at rest (the observers converge to :math:`G_{model}(q) - G(q)`; a
  joint's static friction at rest is indeterminate within :math:`\pm f_c` and
  taken as zero) and in motion (RMS over the run, no push).
- **Gain choice.** Error against the truth over gains from 1 Hz to 1 kHz of
  bandwidth for every discretization of the NDOB and the momentum observer: the default steps
  stay stable and consistent at every gain (the error falls to the floor of
  the one-step residual), forward Euler is refused beyond its bound
  (``on_unstable="warn"`` shows what it would do).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from nldob.bandwidth import gain_for_bandwidth, observer_gain
from nldob.estimation import make_observer
from nldob.exceptions import InvalidParameterError, NonFiniteError, StabilityWarning
from nldob.model import RobotModel
from nldob.observers import MomentumObserver, NonlinearDisturbanceObserver
from nldob.robots import load_robot
from nldob.simulation import Trajectory, simulate
from nldob.typing import Discretization, Matrix, ObserverName, Vector

#: Posture of the UR5 studies (rad), the same as the MuJoCo cross-check's.
POSTURE = np.array([0.0, -1.2, 1.5, -1.0, -1.57, 0.0])
#: Payload carried by the plant: 2 kg, centre of mass 5 cm beyond the flange (UR5 rated payload 5 kg).
PAYLOAD_KG, PAYLOAD_OFFSET_M = 2.0, 0.05
#: Joint friction of the plant per joint: viscous (N m s/rad) and Coulomb (N m); assumed orders of magnitude
#: (larger on the three big joints). Coulomb friction is in the model-error study only: at a velocity
#: reversal the sgn law jumps by 2 f_c within one sample, an error no observer can avoid, which would
#: mask the sensor and gain effects.
PLANT_VISCOUS = np.array([1.0, 1.0, 0.6, 0.3, 0.3, 0.3])
PLANT_COULOMB = np.array([1.0, 1.0, 0.8, 0.3, 0.3, 0.3])
#: Standard deviation of the white torque noise (N m), assumed (current sensing).
TORQUE_NOISE_NM = 0.1
#: Joint encoder resolutions studied, bits per revolution: 14 bits is a bare magnetic absolute encoder;
#: a 14-bit motor encoder behind a 100:1 gear gives about 20.6 bits at the joint.
ENCODER_BITS = (14, 17, 20)
#: Discretizations of each observer, default first.
DISCRETIZATIONS: dict[ObserverName, tuple[Discretization, ...]] = {
    "ndob": ("backward_euler", "exact", "euler"),
    "momentum": ("exact", "backward_euler", "euler"),
}


@dataclass(frozen=True)
class StudyConfig:
    """Sizes of a study run.

    Attributes:
        duration: Simulated seconds per scenario.
        bandwidths_hz: Bandwidths of the noise study.
        gain_bandwidths_hz: Bandwidths of the gain study.
        seed: Seed of every random draw.
    """

    duration: float
    bandwidths_hz: tuple[float, ...]
    gain_bandwidths_hz: tuple[float, ...]
    seed: int = 0

    @classmethod
    def full(cls) -> StudyConfig:
        """The full study (a minute or two)."""
        bands = (1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0)
        return cls(3.0, bands, (0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0))

    @classmethod
    def quick(cls) -> StudyConfig:
        """A short version for CI (seconds)."""
        return cls(1.5, (2.0, 10.0, 50.0, 200.0), (0.3, 3.0, 30.0, 300.0, 1000.0))


# ------------------------------------------------------------------ plant
def with_payload(robot: RobotModel, mass: float) -> RobotModel:
    """The UR5 carrying a near point-like payload of ``mass`` kg, PAYLOAD_OFFSET_M along tool0's z.

    Its rotational inertia is 1e-4 m² times the mass about its centre, the same about every axis
    (:meth:`nldob.RobotModel.with_payload` does the attaching).
    """
    return robot.with_payload("tool0", mass, [0.0, 0.0, PAYLOAD_OFFSET_M], 1e-4 * mass * np.eye(3))


def scaled_links(robot: RobotModel, factors: Vector) -> RobotModel:
    """A copy with each moving link's mass and rotational inertia scaled by ``factors`` (centres of mass kept)."""
    model = robot.model.copy()
    for joint, factor in zip(range(1, model.njoints), factors, strict=True):
        inertia = model.inertias[joint]
        model.inertias[joint] = pin.Inertia(factor * inertia.mass, inertia.lever, factor * inertia.inertia)
    return RobotModel(model, robot.source, name=robot.name)


def plant(coulomb: bool = False) -> RobotModel:
    """The simulated UR5: payload and viscous friction, with Coulomb friction if asked (:data:`PLANT_COULOMB`)."""
    robot = with_payload(load_robot("ur5"), PAYLOAD_KG)
    robot.set_friction(viscous=PLANT_VISCOUS, coulomb=PLANT_COULOMB if coulomb else 0.0)
    return robot


def joint_push(t: float) -> Vector:
    """The known external torque (N m): a press on every joint, staggered in time, zero at t = 0."""
    starts = 0.2 + 0.15 * np.arange(6)
    heights = np.array([6.0, -8.0, 5.0, 2.0, -1.5, 1.0])
    phase = np.clip((t - starts) / 0.6, 0.0, 1.0)
    push: Vector = heights * np.sin(np.pi * phase) ** 2
    return push


def no_push(t: float) -> Vector:
    """No external torque."""
    del t
    return np.zeros(6)


def run_plant(
    robot: RobotModel, duration: float, external: Callable[[float], Vector], moving: bool = True
) -> Trajectory:
    r"""Simulate the plant tracking :math:`q_0 + A(1 - \cos\omega t)` (A = 0.3 rad) from rest."""
    frequency = 0.5 + 0.1 * np.arange(6)
    omega = 2.0 * math.pi * frequency
    amplitude = 0.3 if moving else 0.0
    diagonal = np.diag(robot.inertia(POSTURE))
    wn = 2.0 * math.pi * 3.0
    kp, kd = wn**2 * diagonal, 2.0 * wn * diagonal

    def torque(t: float, q: Vector, v: Vector) -> Vector:
        target = POSTURE + amplitude * (1.0 - np.cos(omega * t))
        rate = amplitude * omega * np.sin(omega * t)
        tau: Vector = robot.gravity(q) + kp * (target - q) + kd * (rate - v)
        return tau

    return simulate(robot, torque, external, POSTURE, np.zeros(6), duration)


def relative_rms(estimate: Matrix, truth: Matrix) -> float:
    """RMS of the error norm over RMS of the truth norm."""
    error = float(np.sqrt(np.mean(np.sum((estimate - truth) ** 2, axis=1))))
    return error / float(np.sqrt(np.mean(np.sum(truth**2, axis=1))))


def observer_for_bandwidth(
    robot: RobotModel, kind: ObserverName, bandwidth_hz: float, discretization: Discretization | None = None
) -> NonlinearDisturbanceObserver | MomentumObserver:
    """The observer of ``kind`` at 1 kHz with the gain for ``bandwidth_hz`` (NDOB: its slowest direction).

    An unstable forward-Euler gain warns instead of raising: the gain study shows what it would do.
    """
    gain = observer_gain(robot, kind, bandwidth_hz).gain  # refuses the observers without one gain
    observer = make_observer(robot, gain, 1e-3, kind, discretization, on_unstable="warn")
    if not isinstance(observer, NonlinearDisturbanceObserver | MomentumObserver):
        raise InvalidParameterError(f"the studies compare the ndob and momentum observers, not {kind!r}")
    return observer


# ------------------------------------------------------------ sensor noise
def sensor_cases(traj: Trajectory, seed: int) -> dict[str, tuple[Matrix, Matrix, Matrix]]:
    """Measured (q, v, tau) per noise case: exact, quantized encoders + differenced velocity, + torque noise."""
    rng = np.random.default_rng(seed)
    dt = float(traj.t[1] - traj.t[0])
    noisy_tau = traj.tau + rng.normal(0.0, TORQUE_NOISE_NM, traj.tau.shape)
    cases = {
        "exact samples": (traj.q, traj.v, traj.tau),
        f"torque noise {TORQUE_NOISE_NM:g} N m": (traj.q, traj.v, noisy_tau),
    }
    for bits in ENCODER_BITS:
        step = 2.0 * math.pi / 2**bits
        q = np.round(traj.q / step) * step
        v = np.vstack([traj.v[:1], np.diff(q, axis=0) / dt])  # the first sample's velocity is known (at rest)
        cases[f"{bits}-bit encoder, differenced velocity"] = (q, v, traj.tau)
    q, v, _ = cases[f"{ENCODER_BITS[-1]}-bit encoder, differenced velocity"]
    cases[f"{ENCODER_BITS[-1]}-bit + torque noise"] = (q, v, noisy_tau)
    return cases


def noise_study(config: StudyConfig) -> dict[str, Any]:
    """Relative RMS error against the truth per noise case, observer and bandwidth."""
    robot = plant()
    traj = run_plant(robot, config.duration, joint_push)
    errors: dict[str, dict[str, list[float]]] = {}
    for case, (q, v, tau) in sensor_cases(traj, config.seed).items():
        errors[case] = {}
        for kind in DISCRETIZATIONS:
            row = []
            for bandwidth in config.bandwidths_hz:
                estimate = observer_for_bandwidth(robot, kind, bandwidth).estimate(q, v, tau)
                row.append(relative_rms(estimate, traj.d))
            errors[case][kind] = row
    best = {
        case: {kind: config.bandwidths_hz[int(np.argmin(row))] for kind, row in rows.items()}
        for case, rows in errors.items()
    }
    return {
        "bandwidths_hz": list(config.bandwidths_hz),
        "errors": errors,
        "best_bandwidth_hz": best,
        "truth_rms_nm": float(np.sqrt(np.mean(np.sum(traj.d**2, axis=1)))),
    }


# ------------------------------------------------------------- model error
def model_cases(seed: int) -> dict[str, RobotModel]:
    """The observer's (wrong) models, by label; ``"exact model"`` is the plant itself."""
    nominal = load_robot("ur5")
    rng = np.random.default_rng(seed)
    cases = {
        "exact model": plant(coulomb=True),
        "payload -20 %": with_payload(nominal, 0.8 * PAYLOAD_KG),
        "payload +20 %": with_payload(nominal, 1.2 * PAYLOAD_KG),
        "link inertias +10 %": scaled_links(with_payload(nominal, PAYLOAD_KG), np.full(6, 1.1)),
        "link inertias ±10 % random": scaled_links(with_payload(nominal, PAYLOAD_KG), rng.uniform(0.9, 1.1, 6)),
        "viscous friction x0.5": with_payload(nominal, PAYLOAD_KG),
        "Coulomb friction x0.5": with_payload(nominal, PAYLOAD_KG),
        "friction ignored": with_payload(nominal, PAYLOAD_KG),
    }
    for label, robot in cases.items():
        if label == "exact model" or label == "friction ignored":
            continue
        viscous = 0.5 * PLANT_VISCOUS if label.startswith("viscous") else PLANT_VISCOUS
        coulomb = 0.5 * PLANT_COULOMB if label.startswith("Coulomb") else PLANT_COULOMB
        robot.set_friction(viscous=viscous, coulomb=coulomb)
    return cases


def model_error_study(config: StudyConfig, bandwidth_hz: float = 10.0) -> dict[str, Any]:
    """Per joint: bias at rest (converged value) and RMS bias in motion, per model case and observer."""
    truth_plant = plant(coulomb=True)
    moving = run_plant(truth_plant, config.duration, no_push)
    n_rest = round(1.0 / (moving.t[1] - moving.t[0]))
    rest_q = np.tile(POSTURE, (n_rest, 1))
    rest_v = np.zeros_like(rest_q)
    rest_tau = np.tile(truth_plant.gravity(POSTURE), (n_rest, 1))
    settle = len(moving.t) // 5  # skip the first fifth: the observers start from zero
    out: dict[str, Any] = {"joints": list(truth_plant.dof_names), "bandwidth_hz": bandwidth_hz, "cases": {}}
    for label, model in model_cases(config.seed).items():
        out["cases"][label] = {}
        for kind in DISCRETIZATIONS:
            rest = observer_for_bandwidth(model, kind, bandwidth_hz).estimate(rest_q, rest_v, rest_tau)[-1]
            motion = observer_for_bandwidth(model, kind, bandwidth_hz).estimate(moving.q, moving.v, moving.tau)[settle:]
            out["cases"][label][kind] = {
                "rest_nm": rest.tolist(),
                "motion_rms_nm": np.sqrt(np.mean(motion**2, axis=0)).tolist(),
                "motion_peak_nm": np.abs(motion).max(axis=0).tolist(),
            }
        out["cases"][label]["gravity_error_nm"] = (model.gravity(POSTURE) - truth_plant.gravity(POSTURE)).tolist()
    return out


# -------------------------------------------------------------- gain choice
def gain_study(config: StudyConfig) -> dict[str, Any]:
    """Relative RMS error against the truth per observer, discretization and bandwidth (``None``: diverged)."""
    robot = plant()
    traj = run_plant(robot, config.duration, joint_push)
    results: dict[str, dict[str, list[float | None]]] = {}
    gains: dict[str, list[float]] = {kind: [] for kind in DISCRETIZATIONS}
    for kind, names in DISCRETIZATIONS.items():
        results[kind] = {}
        for name in names:
            row: list[float | None] = []
            for bandwidth in config.gain_bandwidths_hz:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", StabilityWarning)
                    warnings.simplefilter("ignore", RuntimeWarning)  # overflow of the diverging Euler step
                    observer = observer_for_bandwidth(robot, kind, bandwidth, name)
                    try:
                        error = relative_rms(observer.estimate(traj.q, traj.v, traj.tau), traj.d)
                    except NonFiniteError:  # the unstable Euler step diverged to overflow: refused, not NaN
                        error = math.inf
                row.append(error if error < 1e3 else None)
                if name == names[0]:
                    gains[kind].append(float(np.max(observer.gain)))
            results[kind][name] = row
    choice = gain_for_bandwidth(robot, 1.0)
    return {
        "bandwidths_hz": list(config.gain_bandwidths_hz),
        "gains": gains,
        "errors": results,
        "euler_max_gain_ndob": choice.euler_max_gain,
        "euler_max_gain_momentum": 2.0 / 1e-3,
    }
