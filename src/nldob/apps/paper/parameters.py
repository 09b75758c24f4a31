r"""Every parameter of the simulated haptic experiment, with its value, unit and source.

Nothing here is tuned to reproduce a number from the paper: each value is the
paper's identified device (Gupta & O'Malley 2011, Sec. 3), a data-sheet value,
a measurement from the haptics literature, or a stated assumption where the
paper is silent. :data:`SOURCES` documents every field (the reasoning behind
each assumption is in docs/paper-reproduction.md); :func:`table` lists them for
the report. The observer gain is not a parameter here: it is chosen from the
noise/bandwidth trade-off by :func:`nldob.apps.paper.experiments.estimation.gain_tradeoff`
unless :attr:`Control.observer_gain` is set.

Derived quantities used in the checks:

.. math::

    K_{\text{passive}} = \frac{2b}{T}, \qquad
    \sigma_v \approx \frac{\Delta}{T\sqrt6}, \qquad
    f_{-3\,\text{dB}} = \frac{1}{2\pi}\sqrt{\Big(1-\tfrac{1}{\sqrt2}\Big)\frac{K}{m}}.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Literal

from nldob.exceptions import InvalidParameterError

#: Friction models of the slider: Karnopp's stick-slip (the identified Coulomb value at rest and sliding) or
#: Dahl's pre-sliding model (elastic for motions well below ``presliding``, Coulomb beyond).
FrictionModel = Literal["karnopp", "dahl"]


@dataclass(frozen=True)
class Device:
    """The 1-DOF slider and its optional cable transmission.

    Attributes:
        mass: Total moving mass m (rigid model) [kg].
        viscous: Viscous friction b [N s/m].
        coulomb: Coulomb friction f_c (also the breakaway force) [N].
        friction: ``"karnopp"`` (stick-slip) or ``"dahl"`` (pre-sliding).
        presliding: Dahl's pre-sliding distance z_p = f_c/σ [m] (σ the pre-sliding stiffness).
        two_mass: Use the two-mass (motor/pulley + handle, cable) model.
        motor_mass: Reflected motor/pulley mass of the two-mass model [kg];
            the handle gets ``mass - motor_mass``.
        cable_stiffness: Cable stiffness k_c [N/m].
        cable_damping_ratio: Damping ratio of the cable mode.
        karnopp_band: Karnopp zero-velocity band [m/s].
    """

    mass: float = 0.416
    viscous: float = 1.272
    coulomb: float = 0.24
    friction: FrictionModel = "karnopp"
    presliding: float = 1.0e-5
    two_mass: bool = False
    motor_mass: float = 0.1
    cable_stiffness: float = 1.0e5
    cable_damping_ratio: float = 0.05
    karnopp_band: float = 1.0e-4

    @property
    def handle_mass(self) -> float:
        """Mass on the handle side of the cable [kg]."""
        return self.mass - self.motor_mass if self.two_mass else self.mass

    @property
    def cable_damping(self) -> float:
        """Cable damping c_c = 2 ζ sqrt(k_c μ), μ the reduced mass [N s/m]."""
        reduced = self.motor_mass * (self.mass - self.motor_mass) / self.mass
        return 2.0 * self.cable_damping_ratio * math.sqrt(self.cable_stiffness * reduced)

    @property
    def cable_resonance_hz(self) -> float:
        """Frequency of the cable mode, sqrt(k_c / μ) / 2π [Hz]."""
        reduced = self.motor_mass * (self.mass - self.motor_mass) / self.mass
        return math.sqrt(self.cable_stiffness / reduced) / (2.0 * math.pi)


@dataclass(frozen=True)
class Sensors:
    """Encoder, force sensor, DAC and amplifier.

    Attributes:
        encoder_resolution: Encoder quantum Δ at the handle [m].
        force_resolution: Force-sensor quantum [N].
        force_noise: Force-sensor noise, standard deviation [N].
        force_delay: Force-sensor acquisition delay [samples].
        dac_delay: Time from the sample instant to the DAC's update [s], in [0, T).
        amplifier_lag: Current-loop time constant [s] (0: ideal).
        saturation: Amplifier force limit ±F_max [N].
    """

    encoder_resolution: float = 2.0 * math.pi * 0.01 / 2000.0
    force_resolution: float = 1.0 / 320.0
    force_noise: float = 3.0e-3
    force_delay: int = 0
    dac_delay: float = 0.0
    amplifier_lag: float = 1.0e-4
    saturation: float = 4.0


@dataclass(frozen=True)
class Hand:
    r"""A hand: a mass on the arm's spring and damper, held to the handle rigidly or through a compliant grip.

    The arm pulls the hand mass towards the operator's intended position,
    :math:`F_{arm} = k_h (x_i - x_h) + b_h (\dot x_i - \dot x_h)`. With a rigid
    grip (``grip_stiffness`` infinite, the limiting case) the hand mass moves with the
    handle, :math:`x_h = x`, outside the force sensor. With a compliant grip the hand
    mass is a body of its own, coupled to the handle through the grip spring and damper
    (the two-stage model of Fu & Cavusoglu 2012: handle -grip k1||b1- M -arm k2||b2- ground),
    :math:`F_{grip} = k_1 (x_h - x) + b_1 (\dot x_h - \dot x)`, which the force sensor reads.

    Attributes:
        mass: Hand mass m_h (M) [kg].
        damping: Arm damping b_h (b2) [N s/m].
        stiffness: Arm stiffness k_h (k2) [N/m].
        grip_stiffness: Grip stiffness k1 [N/m]; ``inf`` for a rigid grip.
        grip_damping: Grip damping b1 [N s/m] (unused with a rigid grip).
    """

    mass: float
    damping: float
    stiffness: float
    grip_stiffness: float = math.inf
    grip_damping: float = 0.0

    @property
    def compliant(self) -> bool:
        """Whether the grip is compliant (the hand mass a body of its own)."""
        return math.isfinite(self.grip_stiffness)

    @property
    def compliance(self) -> float:
        """Static compliance of the hand from the handle to the arm's ground, 1/k_h (+ 1/k1) [m/N]."""
        arm = 1.0 / self.stiffness if self.stiffness > 0.0 else math.inf
        return arm + (1.0 / self.grip_stiffness if self.compliant and self.grip_stiffness > 0.0 else 0.0)

    def with_grip(self, stiffness: float, damping: float) -> Hand:
        """This hand behind a grip of ``stiffness`` [N/m] and ``damping`` [N s/m]."""
        return dataclasses.replace(self, grip_stiffness=stiffness, grip_damping=damping)


#: No hand: the device alone (the operator, if any, is a pure force).
NO_HAND = Hand(mass=0.0, damping=0.0, stiffness=0.0)

#: Fu & Cavusoglu (2012), Table II, nominal two-stage models of a pen grasp on a stylus at 1-3 N of grip,
#: per axis: (M [kg], k1 [N/m], k2 [N/m], b1 [N s/m], b2 [N s/m]), as transcribed in the public repository
#: adambickerdike/Stabilisation_Pen, docs/research/ledger/HAP_guidance_impedance.csv, row HAP-26.
FU_CAVUSOGLU_TABLE_II: dict[str, tuple[float, float, float, float, float]] = {
    "x": (0.218, 379.5, 78.75, 1.839, 4.645),
    "y": (0.269, 552.4, 105.3, 3.609, 6.430),
    "z": (0.204, 769.9, 271.7, 0.776, 18.06),
}
#: Fu & Cavusoglu (2012), Table III, 95 % interval of the grip stiffness k1 across subjects and grips, over the
#: X and Z axes (the ledger's row HAP-26 gives X 228-651 and Z 679-1043 N/m) [N/m].
FU_CAVUSOGLU_GRIP_RANGE = (228.0, 1043.0)


def fu_cavusoglu(axis: str) -> Hand:
    """Fu & Cavusoglu's nominal two-stage pen grasp along ``axis`` (``"x"``, ``"y"`` or ``"z"``).

    Raises:
        InvalidParameterError: for another axis.
    """
    if axis not in FU_CAVUSOGLU_TABLE_II:
        raise InvalidParameterError(f"axis must be one of {sorted(FU_CAVUSOGLU_TABLE_II)}, got {axis!r}")
    mass, k1, k2, b1, b2 = FU_CAVUSOGLU_TABLE_II[axis]
    return Hand(mass=mass, damping=b2, stiffness=k2, grip_stiffness=k1, grip_damping=b1)


#: van Beek et al. 2015's arm (Sci. Rep. 5:18004, Fig. 3), a mass bolted to the handle: the rigid limiting case.
VAN_BEEK_ARM = Hand(mass=0.554, damping=6.45, stiffness=135.0)


@dataclass(frozen=True)
class Hands:
    """The operators' hands of the stability study (plus :data:`NO_HAND`), each from the literature.

    Attributes:
        kuchenbecker_joystick: Kuchenbecker's (2006) user model of a joystick grasp: k = 40 N/m,
            b = 23 N s/m, her handle's 14 g as the mass moving with the grasp, a rigid grip.
        fu_cavusoglu_x: Fu & Cavusoglu's (2012) two-stage pen grasp, X axis (left-right).
        fu_cavusoglu_y: The same, Y axis (up-down).
        fu_cavusoglu_z: The same, Z axis (fore-aft).
        van_beek_arm_compliant: van Beek et al.'s (2015) arm behind a compliant grip; no source gives the grip
            of that arm, so it is Fu & Cavusoglu's X grip (k1, b1), and the stiffness is swept over
            :data:`FU_CAVUSOGLU_GRIP_RANGE` in the report.
        arm: van Beek et al.'s arm bolted to the handle (a rigid grip): the limiting case k1 -> inf.
    """

    kuchenbecker_joystick: Hand = field(default_factory=lambda: Hand(mass=0.014, damping=23.0, stiffness=40.0))
    fu_cavusoglu_x: Hand = field(default_factory=lambda: fu_cavusoglu("x"))
    fu_cavusoglu_y: Hand = field(default_factory=lambda: fu_cavusoglu("y"))
    fu_cavusoglu_z: Hand = field(default_factory=lambda: fu_cavusoglu("z"))
    van_beek_arm_compliant: Hand = field(
        default_factory=lambda: VAN_BEEK_ARM.with_grip(FU_CAVUSOGLU_TABLE_II["x"][1], FU_CAVUSOGLU_TABLE_II["x"][3])
    )
    arm: Hand = field(default_factory=lambda: VAN_BEEK_ARM)

    def named(self) -> dict[str, Hand]:
        """Every hand by name, ``"none"`` first."""
        return {"none": NO_HAND, **{f.name: getattr(self, f.name) for f in dataclasses.fields(self)}}


#: Weight of the latest applied torque in the torque the observer is fed (see :attr:`Control.torque_timing`).
CONSISTENT_TIMING = 0.5


@dataclass(frozen=True)
class Control:
    """Sampling, integration, controller gains and the experiment's settings.

    Attributes:
        period: Control period T [s].
        substeps: Runge-Kutta steps per period (10 → 10 kHz).
        closed_loop_force_gain: Kf of the force-sensor controller.
        observer_force_gain: Kf of the observer-based controller.
        observer_gain: Observer constant c [N s/m]; ``None``: chosen from the
            noise/bandwidth trade-off.
        torque_timing: Weight w of the torque u_k applied from sample k in the
            torque the observer's next step is fed, w u_k + (1 - w) u_{k-1}:
            0.5 matches backward-difference velocity under a zero-order hold with an
            ideal amplifier, 1 is the last interval's torque alone, 0 the one before;
            ``None``: consistent with the amplifier, 1/2 - τ_a/T
            (:attr:`Parameters.torque_timing`).
        wall_stiffness: Wall of the estimation and transparency experiments [N/m].
        observer_limit: Output limit of the observer in Figs. 2-3 [N].
    """

    period: float = 1.0e-3
    substeps: int = 10
    closed_loop_force_gain: float = 2.0
    observer_force_gain: float = 1.0
    observer_gain: float | None = None
    torque_timing: float | None = None
    wall_stiffness: float = 800.0
    observer_limit: float = 4.0


@dataclass(frozen=True)
class Parameters:
    """All parameters of the experiment.

    Attributes:
        device: The slider.
        sensors: Encoder, force sensor, DAC and amplifier.
        hands: The operators' hands.
        control: Sampling, gains and wall.
        seed: Seed of every random number generator.
    """

    device: Device = field(default_factory=Device)
    sensors: Sensors = field(default_factory=Sensors)
    hands: Hands = field(default_factory=Hands)
    control: Control = field(default_factory=Control)
    seed: int = 20110601

    def replace(self, **changes: Any) -> Parameters:
        """A copy with dotted fields changed, e.g. ``replace(**{"device.viscous": 2.0, "hands.arm.mass": 0.3})``.

        Raises:
            InvalidParameterError: for an unknown field.
        """
        result = self
        for dotted, value in changes.items():
            result = _replaced(result, dotted.split("."), value, dotted)
        return result

    @property
    def torque_timing(self) -> float:
        """The observer's torque timing w: :attr:`Control.torque_timing`, or 1/2 - τ_a/T if that is ``None``.

        A first-order current loop delivers the command about τ_a late, so the force over a sample is the
        zero-order hold's shifted by τ_a: weighting the latest command τ_a/T less keeps the observer aligned.
        """
        given = self.control.torque_timing
        return given if given is not None else CONSISTENT_TIMING - self.sensors.amplifier_lag / self.control.period

    @property
    def passivity_bound(self) -> float:
        """Colgate & Schenkel's sampled-data bound 2b/T [N/m]."""
        return 2.0 * self.device.viscous / self.control.period

    @property
    def velocity_noise(self) -> float:
        """Standard deviation of the backward-difference velocity of the quantized encoder [m/s]."""
        return self.sensors.encoder_resolution / (self.control.period * math.sqrt(6.0))


def _replaced(record: Any, path: list[str], value: Any, dotted: str) -> Any:
    """``record`` with the field at ``path`` set to ``value`` (frozen dataclasses all the way down)."""
    name = path[0]
    if not dataclasses.is_dataclass(record) or isinstance(record, type):
        raise InvalidParameterError(f"unknown parameter {dotted!r}")
    if name not in {f.name for f in dataclasses.fields(record)}:
        raise InvalidParameterError(f"unknown parameter {dotted!r}")
    inner = value if len(path) == 1 else _replaced(getattr(record, name), path[1:], value, dotted)
    return dataclasses.replace(record, **{name: inner})


_PAPER = "Gupta & O'Malley 2011, Sec. 3"
_DOCS = "docs/paper-reproduction.md"
_LEDGER = "as transcribed in adambickerdike/Stabilisation_Pen, docs/research/ledger/HAP_guidance_impedance.csv"
_KUCHENBECKER = f"Kuchenbecker 2006, PhD thesis, Stanford, Sec. 3.5.2 and Table 3.1, {_LEDGER}, row HAP-25"
_FU = f"Fu & Cavusoglu 2012, IEEE TSMC-B 42(6):1633, Table II (nominal), {_LEDGER}, row HAP-26"
_VAN_BEEK = "van Beek et al. 2015, Sci. Rep. 5:18004, Fig. 3 (one trial, HapticMaster fit)"
#: Unit and source of every field, by dotted name.
SOURCES: dict[str, tuple[str, str]] = {
    "device.mass": ("kg", f"{_PAPER}.2 (identified)"),
    "device.viscous": ("N s/m", f"{_PAPER}.2 (identified)"),
    "device.coulomb": ("N", f"{_PAPER}.2 (identified); breakaway assumed equal (paper gives one value)"),
    "device.friction": ("-", "Karnopp stick-slip; Dahl pre-sliding in the friction study"),
    "device.presliding": ("m", f"assumption: pre-sliding distance of a rolling-element slider ({_DOCS})"),
    "device.two_mass": ("-", "the paper omits the cable (Sec. 3.2); two-mass model used in the sensitivity study"),
    "device.motor_mass": ("kg", "assumption: motor rotor + pulley reflected to the cable, about 1/4 of m"),
    "device.cable_stiffness": ("N/m", f"assumption: steel-cable drive, 2EA/L of order 1e5 ({_DOCS})"),
    "device.cable_damping_ratio": ("-", "assumption: lightly damped cable mode (the most sensitive unknown)"),
    "device.karnopp_band": ("m/s", "numerical: Karnopp (1985) zero-velocity band, > substep velocity jump"),
    "sensors.encoder_resolution": ("m", "assumption: 2000 counts/rev (500 CPR quadrature) on a 10 mm pulley"),
    "sensors.force_resolution": ("N", "ATI Nano17 SI-12-0.12 data sheet, resolution 1/320 N"),
    "sensors.force_noise": ("N", "assumption: about one Nano17 count RMS"),
    "sensors.force_delay": ("samples", "ATI Nano17 resonance ~7 kHz: no delay by default (1 in sensitivity)"),
    "sensors.dac_delay": ("s", "assumption: DAC written at the sample instant; swept in the timing study"),
    "sensors.amplifier_lag": ("s", "assumption: PWM current loop of 1-3 kHz bandwidth (0.05-0.15 ms); mid-range"),
    "sensors.saturation": ("N", f"{_PAPER}.1: maximum continuous force 4 N"),
    **{
        f"hands.kuchenbecker_joystick.{name}": (unit, f"{_KUCHENBECKER}: {what}")
        for name, unit, what in (
            ("mass", "kg", "the handle mass of her fit (Table 3.1), taken as the mass moving with the grasp"),
            ("damping", "N s/m", "user damping b_u (Table 3.1)"),
            ("stiffness", "N/m", "user stiffness k_u (Table 3.1)"),
            ("grip_stiffness", "N/m", "none: a rigid grip (her user model is one spring and damper)"),
            ("grip_damping", "N s/m", "none: a rigid grip"),
        )
    },
    **{
        f"hands.fu_cavusoglu_{axis}.{name}": (unit, f"{_FU}, {axis.upper()} axis: {what}")
        for axis in ("x", "y", "z")
        for name, unit, what in (
            ("mass", "kg", "M"),
            ("damping", "N s/m", "arm damping b2"),
            ("stiffness", "N/m", "arm stiffness k2"),
            ("grip_stiffness", "N/m", "grip stiffness k1"),
            ("grip_damping", "N s/m", "grip damping b1"),
        )
    },
    **{
        f"hands.van_beek_arm_compliant.{name}": (unit, source)
        for name, unit, source in (
            ("mass", "kg", _VAN_BEEK),
            ("damping", "N s/m", _VAN_BEEK),
            ("stiffness", "N/m", _VAN_BEEK),
            ("grip_stiffness", "N/m", f"no source for this arm: {_FU}, X axis k1; swept over Table III's range"),
            ("grip_damping", "N s/m", f"no source for this arm: {_FU}, X axis b1"),
        )
    },
    "hands.arm.mass": ("kg", f"{_VAN_BEEK}; bolted to the handle, the rigid limiting case"),
    "hands.arm.damping": ("N s/m", _VAN_BEEK),
    "hands.arm.stiffness": ("N/m", _VAN_BEEK),
    "hands.arm.grip_stiffness": ("N/m", "inf: a rigid grip, the limiting case of a compliant one"),
    "hands.arm.grip_damping": ("N s/m", "unused with a rigid grip"),
    "control.period": ("s", f"{_PAPER}.1: 1000 Hz update rate"),
    "control.substeps": ("-", "numerical: RK4 at 10 kHz inside the 1 kHz zero-order hold"),
    "control.closed_loop_force_gain": ("-", "paper Sec. 4: force gain 2 for the closed-loop controller"),
    "control.observer_force_gain": ("-", "paper Sec. 4: force gain 1 for the observer-based controller"),
    "control.observer_gain": ("N s/m", "chosen from the noise/bandwidth trade-off (experiment 1)"),
    "control.torque_timing": (
        "-",
        f"None: 1/2 - tau_a/T, consistent with backward-difference velocity under the lagged hold ({_DOCS})",
    ),
    "control.wall_stiffness": ("N/m", "paper Sec. 4: virtual wall of 800 N/m"),
    "control.observer_limit": ("N", "paper Sec. 4: observer output limited to ±4 N"),
    "seed": ("-", "fixed seed of every random generator"),
}


def table(params: Parameters) -> list[tuple[str, Any, str, str]]:
    """Rows ``(name, value, unit, source)`` of every parameter, in :data:`SOURCES` order."""
    rows = []
    for dotted, (unit, source) in SOURCES.items():
        value: Any = params
        for name in dotted.split("."):
            value = getattr(value, name)
        rows.append((dotted, value, unit, source))
    return rows
