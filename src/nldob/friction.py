r"""Joint friction identified from a contact-free log, and its YAML file.

Without contact (:math:`d = 0`) the manipulator equation leaves the friction
as the residual of the rigid-body model,

.. math::

    r_j(t) = \tau_j - \big(D(q)\,\ddot q + C(q,\dot q)\,\dot q + G(q)\big)_j
           = b_j\,\dot q_j + f_{c,j}\,\operatorname{sgn}(\dot q_j) + o_j ,

with the rigid-body part from Pinocchio's RNEA (``pinocchio.rnea``, which
has no friction) and, per joint, a viscous coefficient :math:`b_j \ge 0`, a
Coulomb level :math:`f_{c,j} \ge 0` and an offset :math:`o_j` (a torque-sensor
or current bias; it also absorbs a constant model error). The three are found
by bounded linear least squares (``scipy.optimize.lsq_linear``) on the
samples where the joint moves faster than ``min_speed`` (near zero speed the
sign is ill-defined and stiction is not this model).

The samples are those :func:`nldob.identify_dynamics` fits, by the one rule of
:func:`nldob.fit_samples.log_samples`: velocity, matched torque and
:math:`\operatorname{sgn}\dot q` pass through a zero-phase Butterworth low-pass
:math:`H` (order 4, ``sosfiltfilt``) and the acceleration is the difference of
the filtered velocity across a sampling interval, at its middle. As in Gautier's
parallel filtering, the same filter is applied to the regressor columns, so the fit is

.. math::

    H\tau_j - \mathrm{RNEA}(q, H\dot q, \tfrac{d}{dt} H\dot q)_j
        = b_j\,H\dot q_j + f_{c,j}\,H\operatorname{sgn}(\dot q_j) + o_j ,

and the Coulomb step at a velocity reversal is smoothed the same way on both
sides (against :math:`\operatorname{sgn}(H\dot q)` the regressor would keep a
sharp step that the filtered residual does not have). The default cut-off, 10 Hz, is
above the content of identification trajectories (a few Hz, e.g. the
Fourier-series excitations of Swevers et al. 1997 with fundamentals of
0.1-0.2 Hz) and below where encoder-differentiation noise dominates.
Dropouts shorter than :math:`\max(5\Delta, 1/(4 f_c))` are bridged (the filter
runs on a regular grid), a longer gap splits the log into segments filtered
apart, and a sample is kept only where the filter's impulse response puts less
than :data:`~nldob.fit_samples.EDGE_WEIGHT` of its weight beyond a
segment's ends (about 0.36 s at 10 Hz); the samples are kept every
:math:`\lfloor f_s / 4 f_c\rfloor`-th, whose errors are not correlated. The
torque is matched to how the log's velocities were obtained
(:func:`nldob.timing.matched_torque`, the log's ``velocity_scheme``): the
logged torque :math:`\tau_k` is held from :math:`t_k` to :math:`t_{k+1}`
(the timing convention of :mod:`nldob.observers.base`). The notes say what
was bridged, split and kept.

Fit quality per joint: :math:`R^2 = 1 - \sum (r - \hat r)^2 / \sum (r - \bar r)^2`
and the RMS of :math:`r - \hat r`.

The YAML file (PyYAML) lists, per joint, ``viscous`` [N m s/rad or N s/m],
``coulomb`` [N m or N], ``offset`` and the fit quality; it is read back by
:func:`load_friction`, whose :meth:`FrictionModel.apply` sets the robot's
friction (:meth:`nldob.RobotModel.set_friction`) and whose
:meth:`FrictionModel.offsets` are subtracted from the logged effort.
"""

from __future__ import annotations

import math
import os
import reprlib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import yaml

from nldob import _checks
from nldob.exceptions import LogFileNotFoundError, LogFormatError, LogWarning, NonFiniteError
from nldob.fit_samples import Samples, log_samples
from nldob.io.artefacts import check_live_channels
from nldob.io.log import JointLog, check_aligned
from nldob.io.writers import Inputs, check_finite_output, write_text
from nldob.model import RobotModel
from nldob.typing import Matrix, Vector

#: Low-pass cut-off applied to velocity and torque before differentiating [Hz].
DEFAULT_CUTOFF_HZ = 10.0
#: Samples slower than this are left out of the fit [rad/s or m/s].
DEFAULT_MIN_SPEED = 0.05
#: A joint needs this many moving samples in each direction to separate Coulomb friction from the offset.
MIN_SAMPLES_PER_DIRECTION = 20
MODEL_TEXT = "viscous * v + coulomb * sign(v) + offset"
#: Largest friction YAML read [bytes] (a robot's file is a few hundred bytes per joint).
MAX_YAML_BYTES = 1 << 20
#: Most values a friction YAML may hold, every alias expanded (a few per joint).
MAX_YAML_NODES = 100_000
#: Deepest nesting of a friction YAML (it needs three levels: joints, a joint, its numbers).
MAX_YAML_DEPTH = 32
_REPR = reprlib.Repr()


@dataclass(frozen=True)
class FrictionModel:
    r"""Per-joint friction :math:`F_j(v) = b_j v + f_{c,j}\,\mathrm{sgn}(v) + o_j`.

    Attributes:
        joint_names: The joints described (a subset of a robot's ``dof_names``).
        viscous: :math:`b_j` per joint.
        coulomb: :math:`f_{c,j}` per joint.
        offset: :math:`o_j` per joint.
        r2: Coefficient of determination of each joint's fit (``nan`` if not fitted).
        rms: RMS of each joint's fit residual (``nan`` if not fitted).
        samples: Samples used in each joint's fit (0 if not fitted).
        robot: Name of the robot the model belongs to.
        notes: What the identification left out, and why.
    """

    joint_names: tuple[str, ...]
    viscous: Vector
    coulomb: Vector
    offset: Vector
    r2: Vector
    rms: Vector
    samples: tuple[int, ...]
    robot: str = ""
    notes: tuple[str, ...] = field(default=())

    def apply(self, robot: RobotModel) -> None:
        """Set ``robot``'s viscous and Coulomb friction for the joints of this model (others keep theirs)."""
        self._check_joints(robot)
        robot.set_friction(
            viscous=dict(zip(self.joint_names, self.viscous.tolist(), strict=True)),
            coulomb=dict(zip(self.joint_names, self.coulomb.tolist(), strict=True)),
        )

    def offsets(self, robot: RobotModel) -> Vector:
        """The offsets in ``robot``'s order (nv,), zero for joints not in this model."""
        self._check_joints(robot)
        out = np.zeros(robot.nv)
        for name, value in zip(self.joint_names, self.offset, strict=True):
            out[robot.dof_names.index(name)] = value
        return out

    def table(self) -> str:
        """A plain-text table of the coefficients and the fit quality."""
        width = max([5, *(len(name) for name in self.joint_names)])
        lines = [
            f"{'joint':<{width}}  {'viscous':>10}  {'coulomb':>10}  {'offset':>10}  {'R^2':>7}  {'RMS':>9}  samples"
        ]
        for k, name in enumerate(self.joint_names):
            lines.append(
                f"{name:<{width}}  {self.viscous[k]:>10.4g}  {self.coulomb[k]:>10.4g}  {self.offset[k]:>10.4g}  "
                f"{self.r2[k]:>7.4f}  {self.rms[k]:>9.3g}  {self.samples[k]}"
            )
        return "\n".join(lines)

    def _check_joints(self, robot: RobotModel) -> None:
        unknown = [name for name in self.joint_names if name not in robot.dof_names]
        if unknown:
            raise LogFormatError(
                f"the friction model{f' of {self.robot}' if self.robot else ''} names joint {unknown[0]!r}, "
                f"which {robot.name} does not have ({', '.join(robot.dof_names)})"
            )


def identify_friction(
    log: JointLog,
    robot: RobotModel,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    min_speed: float = DEFAULT_MIN_SPEED,
) -> FrictionModel:
    """Fit viscous, Coulomb and offset terms per joint on a contact-free log.

    Args:
        log: A log aligned to the robot (:func:`nldob.read_log` with the robot).
        robot: The robot; its own friction is ignored (the fit is the total friction).
        cutoff_hz: Low-pass cut-off for velocity and torque (see the module docstring).
        min_speed: Samples with ``|v_j|`` below this are not used for joint j.

    Returns:
        The friction of every joint that moved enough both ways; joints that
        did not are left out (a :class:`~nldob.exceptions.LogWarning` and a note say so).

    Raises:
        LogFormatError: The log's joints are not the robot's, a joint's effort is constant or its
            position never moves (a dead or frozen channel), or no joint moved enough.
        InvalidParameterError: A cut-off at or above the Nyquist frequency, or a bad ``min_speed``.
    """
    check_aligned(log, robot.dof_names, robot.name)
    check_live_channels(log, "the friction fit")
    cutoff = _checks.positive("cutoff_hz", cutoff_hz)
    speed = _checks.positive("min_speed", min_speed)
    if not len(log) > 30:
        raise LogFormatError(f"{log.source} has {len(log)} samples; a friction fit needs a longer log")
    samples = log_samples(robot, log, cutoff, log.velocity_scheme)
    with np.errstate(over="ignore", invalid="ignore"):  # reported below, naming the sample
        residual = samples.tau - _rigid_body_torque(robot, samples)
    _check_finite_terms(log, {"filtered velocity": samples.v, "acceleration": samples.a, "residual": residual})
    return _fit(log, robot, samples.v, samples.sign, residual, speed, samples.notes)


def _check_finite_terms(log: JointLog, terms: dict[str, Matrix]) -> None:
    """Raise :class:`~nldob.exceptions.NonFiniteError` at the first fitted sample where a term overflowed."""
    for name, term in terms.items():
        bad = np.argwhere(~np.isfinite(term))
        if bad.size:
            k, j = (int(i) for i in bad[0])
            raise NonFiniteError(
                f"{log.source}: fitted sample {k}: the {name} of joint {log.joint_names[j]!r} "
                f"overflows (largest |velocity| in the log {np.abs(log.velocity).max():.4g}, "
                f"|effort| {np.abs(log.effort).max():.4g}); check the log's units and outliers"
            )


def _rigid_body_torque(robot: RobotModel, samples: Samples) -> Matrix:
    data = robot.model.createData()
    return np.array(
        [pin.rnea(robot.model, data, q, v, a) for q, v, a in zip(samples.q, samples.v, samples.a, strict=True)],
        dtype=np.float64,
    ).reshape(len(samples), robot.nv)


def _fit(
    log: JointLog,
    robot: RobotModel,
    velocity: Matrix,
    signs: Matrix,
    residual: Matrix,
    speed: float,
    kept: tuple[str, ...],
) -> FrictionModel:
    from scipy.optimize import lsq_linear  # as scipy.signal above

    names: list[str] = []
    rows: list[tuple[float, float, float, float, float, int]] = []
    notes: list[str] = []
    for j, name in enumerate(robot.dof_names):
        v = velocity[:, j]
        use = np.abs(v) >= speed
        forward, backward = int((use & (v > 0)).sum()), int((use & (v < 0)).sum())
        if min(forward, backward) < MIN_SAMPLES_PER_DIRECTION:
            notes.append(
                f"{name}: not fitted, {forward} samples moving forward and {backward} backward faster than "
                f"{speed:g} (needs {MIN_SAMPLES_PER_DIRECTION} each way to tell Coulomb friction from the offset)"
            )
            continue
        A = np.column_stack([v[use], signs[use, j], np.ones(int(use.sum()))])
        r = residual[use, j]
        solution = lsq_linear(A, r, bounds=([0.0, 0.0, -np.inf], [np.inf, np.inf, np.inf]))
        error = r - A @ solution.x
        total = float(np.sum((r - r.mean()) ** 2))
        r2 = 1.0 - float(np.sum(error**2)) / total if total > 0 else 1.0
        names.append(name)
        b, fc, o = (float(x) for x in solution.x)
        fit = (b, fc, o, r2, float(np.sqrt(np.mean(error**2))))
        if not all(math.isfinite(x) for x in fit):
            raise NonFiniteError(
                f"{log.source}: the friction fit of joint {name!r} is not finite (viscous, Coulomb, offset, R^2, rms "
                f"= {', '.join(f'{x:.4g}' for x in fit)}): the log holds values the fit overflows on "
                f"(largest |velocity| {np.abs(log.velocity[:, j]).max():.4g}, "
                f"|effort| {np.abs(log.effort[:, j]).max():.4g})"
            )
        rows.append((*fit, int(use.sum())))
    if not rows:
        raise LogFormatError(
            f"{log.source}: no joint of {robot.name} moved enough to identify friction; " + "; ".join(notes)
        )
    for note in notes:
        warnings.warn(f"{log.source}: {note}", LogWarning, stacklevel=3)
    table = np.array([row[:5] for row in rows])
    return FrictionModel(
        joint_names=tuple(names),
        viscous=table[:, 0],
        coulomb=table[:, 1],
        offset=table[:, 2],
        r2=table[:, 3],
        rms=table[:, 4],
        samples=tuple(row[5] for row in rows),
        robot=robot.name,
        notes=(*kept, *notes),
    )


def save_friction(path: str | os.PathLike[str], friction: FrictionModel, inputs: Inputs = ()) -> Path:
    """Write ``friction`` as YAML (atomically, never over one of ``inputs``); returns the path.

    Raises:
        NonFiniteError: A coefficient is NaN or infinite (nothing is written).
        OutputFileError: ``path`` is an input, read-only, or in a missing folder.
    """
    return write_text(path, friction_yaml(friction, path), inputs)


def friction_yaml(friction: FrictionModel, path: str | os.PathLike[str] = "friction.yaml") -> str:
    """The YAML text :func:`save_friction` writes (what :func:`load_friction` reads).

    Args:
        friction: The model.
        path: The file it is meant for, named in the error.

    Raises:
        NonFiniteError: A coefficient is NaN or infinite.
    """
    for key in ("viscous", "coulomb", "offset"):
        check_finite_output(os.fspath(path), key, getattr(friction, key))
    check_finite_output(os.fspath(path), "rms", friction.rms[np.isfinite(friction.r2)])  # written with its R^2
    joints: dict[str, Any] = {}
    for k, name in enumerate(friction.joint_names):
        entry: dict[str, Any] = {
            "viscous": float(friction.viscous[k]),
            "coulomb": float(friction.coulomb[k]),
            "offset": float(friction.offset[k]),
        }
        if math.isfinite(friction.r2[k]):
            entry.update(r2=float(friction.r2[k]), rms=float(friction.rms[k]), samples=int(friction.samples[k]))
        joints[name] = entry
    document = {"robot": friction.robot, "model": MODEL_TEXT, "joints": joints}
    if friction.notes:
        document["notes"] = list(friction.notes)
    header = f"# nldob friction model: per joint, F(v) = {MODEL_TEXT} (SI units; rms in N m or N)\n"
    return header + str(yaml.safe_dump(document, sort_keys=False))


def load_friction(path: str | os.PathLike[str]) -> FrictionModel:
    """Read a friction YAML written by :func:`save_friction` (or by hand: ``viscous`` and ``coulomb`` per joint).

    Raises:
        LogFileNotFoundError: No such file.
        LogFormatError: Not YAML, or a joint entry without numbers ``viscous`` / ``coulomb`` >= 0.
    """
    file = Path(path)
    try:
        size = file.stat().st_size
        if size > MAX_YAML_BYTES:
            raise LogFormatError(
                f"friction file {file.name} is {size} bytes, more than a friction YAML needs "
                f"(at most {MAX_YAML_BYTES}); is it the right file?"
            )
        with file.open("rb") as handle:
            document = _bounded_yaml(file.name, handle.read(MAX_YAML_BYTES + 1).decode("utf-8"))
    except FileNotFoundError as error:
        raise LogFileNotFoundError(f"friction file not found: {file}") from error
    except (OSError, UnicodeDecodeError) as error:
        raise LogFormatError(f"cannot read friction file {file.name}: {' '.join(str(error).split())}") from error
    joints = document.get("joints") if isinstance(document, dict) else None
    if not isinstance(joints, dict) or not joints:
        raise LogFormatError(f"{file.name}: expected a mapping 'joints:' from joint name to viscous/coulomb/offset")
    values: dict[str, list[float]] = {key: [] for key in ("viscous", "coulomb", "offset", "r2", "rms")}
    samples = []
    for name, entry in joints.items():
        if not isinstance(entry, dict):
            raise LogFormatError(f"{file.name}: joints.{name} must be a mapping with viscous and coulomb")
        for key in values:
            required = key in ("viscous", "coulomb")
            default = 0.0 if key == "offset" else math.nan
            values[key].append(_number(file.name, name, key, entry.get(key), required, default))
        count = entry.get("samples", 0)
        if count is None:
            count = 0
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise LogFormatError(f"{file.name}: joints.{name}.samples is {_short(count)}, expected a count >= 0")
        samples.append(count)
    return FrictionModel(
        joint_names=tuple(str(name) for name in joints),
        viscous=np.array(values["viscous"]),
        coulomb=np.array(values["coulomb"]),
        offset=np.array(values["offset"]),
        r2=np.array(values["r2"]),
        rms=np.array(values["rms"]),
        samples=tuple(samples),
        robot=str(document.get("robot", "") or ""),
    )


def _bounded_yaml(name: str, text: str) -> Any:
    """``yaml.safe_load`` of ``text`` once its nodes, counted with every alias expanded, are few and shallow.

    The node graph (:func:`yaml.compose`, which shares an aliased node instead of copying it) is walked
    with each node's expanded size remembered, so nested aliases (a "billion laughs") are measured in
    time linear in the file, and refused before anything is built from them.
    """
    deep = LogFormatError(f"friction file {name} nests deeper than {MAX_YAML_DEPTH} levels")
    try:
        depth = 0
        for event in yaml.parse(text, Loader=yaml.SafeLoader):  # the parser is not recursive, the composer is
            if isinstance(event, yaml.CollectionStartEvent):
                depth += 1
                if depth > MAX_YAML_DEPTH:
                    raise deep
            elif isinstance(event, yaml.CollectionEndEvent):
                depth -= 1
        root = yaml.compose(text, Loader=yaml.SafeLoader)
        sizes: dict[int, int] = {}

        def expanded(node: yaml.Node, depth: int) -> int:
            if depth > MAX_YAML_DEPTH:  # through aliases
                raise deep
            known = sizes.get(id(node))
            if known is not None:
                if known < 0:
                    raise LogFormatError(f"friction file {name} holds an alias inside its own anchor")
                return known
            sizes[id(node)] = -1
            children: list[yaml.Node] = []
            if isinstance(node, yaml.SequenceNode):
                children = list(node.value)
            elif isinstance(node, yaml.MappingNode):
                children = [item for pair in node.value for item in pair]
            total = 1
            for child in children:
                total += expanded(child, depth + 1)
                if total > MAX_YAML_NODES:
                    raise LogFormatError(
                        f"friction file {name} expands to more than {MAX_YAML_NODES} values (nested aliases?); "
                        "a friction YAML has a few per joint"
                    )
            sizes[id(node)] = total
            return total

        if root is not None:
            expanded(root, 0)
        return yaml.safe_load(text)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise LogFormatError(f"cannot read friction file {name}: {error.problem or error.context}{where}") from error
    except yaml.YAMLError as error:
        raise LogFormatError(f"cannot read friction file {name}: {_short(error)}") from error


def _short(value: Any) -> str:
    """``repr`` of ``value`` bounded in length and work (a few items of each level), on one line."""
    text = " ".join(_REPR.repr(value).split())
    return text if len(text) <= 80 else text[:77] + "..."


def _number(source: str, joint: str, key: str, value: Any, required: bool, default: float) -> float:
    if value is None:
        if required:
            raise LogFormatError(f"{source}: joints.{joint} has no {key!r}")
        return default
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise LogFormatError(f"{source}: joints.{joint}.{key} is {_short(value)}, expected a finite number")
    if key in ("viscous", "coulomb") and value < 0:
        raise LogFormatError(f"{source}: joints.{joint}.{key} is {_short(value)}; friction coefficients must be >= 0")
    return float(value)
