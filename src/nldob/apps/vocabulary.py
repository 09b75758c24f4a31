"""The command line's shared vocabulary: one spelling per thing, on every command that has it.

Every subcommand builds the options below from these functions, so that the
same word means the same thing everywhere (the table is in the README and
checked by ``tests/test_cli_vocabulary.py``):

- ``-o/--output FILE``: the one file a command writes;
- ``--out-dir DIR``: the folder a command writes its files into;
- ``--robot``, ``--topic``, ``--ignore-extra-joints``, ``--clock``, ``--friction``, ``--velocity``,
  ``--discretization``: the robot, the log's reading and the model, worded once;
- ``--lock-joint NAME=VALUE``, ``--lock-missing``, ``--remove-subtree LINK``, ``--repair-inertia``:
  the robot as it is mounted (:mod:`nldob.robot_variants`), on every command that reads a log
  (:func:`add_robot_variant`, loaded by :func:`robot_of` and :func:`robot_for_logs`);
- ``--quiet``: no progress bar (it is drawn on standard error only when that is a terminal).

The spelling of 0.2, ``--out`` for either, stays for a release as a deprecated alias:
it is accepted, marked so in ``--help`` and answered with a one-line note on standard error.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any, get_args

from nldob.exceptions import InvalidParameterError
from nldob.io.artefacts import CLOCKS
from nldob.io.log import ExtraJoints
from nldob.model import RobotModel
from nldob.observers.registry import OBSERVERS
from nldob.robot_variants import RobotVariant
from nldob.robots import load_variant, lock_missing_in
from nldob.timing import VELOCITY_SCHEMES
from nldob.typing import Discretization
from nldob.wrench import WRENCH_MODES

#: The spelling of 0.2 that ``-o/--output`` and ``--out-dir`` replace (accepted until 0.4).
DEPRECATED_OUT = "--out"
ROBOT_HELP = "URDF path, 'slider' or an example-robot-data name"
LOG_HELP = "joint log: .csv, .npz, .bag, .db3, .mcap or a ROS 2 bag directory"
#: ``--velocity``'s choices, as the command line spells them.
VELOCITY_CHOICES: tuple[str, ...] = tuple(scheme.replace("_", "-") for scheme in VELOCITY_SCHEMES)


class _Deprecated(argparse.Action):
    """The deprecated spelling (``--out``): stores under the new option's ``dest`` and prints a one-line note."""

    def __init__(self, option_strings: Sequence[str], dest: str, spelling: str = "", **kwargs: Any) -> None:
        """Remember the spelling to recommend."""
        super().__init__(option_strings, dest, **kwargs)
        self.spelling = spelling

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        """Store ``values`` under ``dest``; note the new spelling on standard error."""
        print(f"{parser.prog}: note: {option_string} is deprecated (until 0.4): use {self.spelling}", file=sys.stderr)
        setattr(namespace, self.dest, values)


def add_output(
    parser: argparse.ArgumentParser, help: str, *, required: bool = True, default: str | None = None
) -> None:
    """Add ``-o/--output FILE`` (stored as ``out``), with ``--out`` as its deprecated alias."""
    shown = " (default: %(default)s)" if default is not None else ""
    _add_out(parser, ("-o", "--output"), "FILE", f"{help}{shown}", required, default)


def add_out_dir(parser: argparse.ArgumentParser, help: str, *, required: bool = True) -> None:
    """Add ``--out-dir DIR`` (stored as ``out``), with ``--out`` as its deprecated alias."""
    _add_out(parser, ("--out-dir",), "DIR", help, required, None)


def missing_output(args: argparse.Namespace) -> str | None:
    """The usage error of a required ``-o/--output`` or ``--out-dir`` given neither way, or ``None``.

    The option and its alias are two actions (the alias hidden from the usage), so argparse cannot require
    either one: :func:`nldob.apps.cli.main` asks this after parsing.
    """
    required: str | None = getattr(args, "required_output", None)
    if required is None or getattr(args, "out", None) is not None:
        return None
    return f"the following arguments are required: {required}"


def _add_out(
    parser: argparse.ArgumentParser,
    options: tuple[str, ...],
    metavar: str,
    help: str,
    required: bool,
    default: str | None,
) -> None:
    """The output option ``options`` and its deprecated alias ``--out``, both stored as ``out``."""
    parser.add_argument(
        *options, dest="out", default=default, metavar=metavar, help=f"{help} ({DEPRECATED_OUT}: a deprecated alias)"
    )
    spelling = "/".join(options)
    parser.add_argument(
        DEPRECATED_OUT,
        dest="out",
        action=_Deprecated,
        spelling=spelling,
        default=argparse.SUPPRESS,
        metavar=metavar,
        help=argparse.SUPPRESS,
    )
    if required:
        parser.set_defaults(required_output=spelling)


def add_robot(parser: argparse.ArgumentParser, help: str = ROBOT_HELP) -> None:
    """Add the required ``--robot SOURCE``."""
    parser.add_argument("--robot", required=True, metavar="SOURCE", help=help)


def add_log_reading(parser: argparse.ArgumentParser) -> None:
    """Add how logs are read: ``--topic`` (bags), ``--ignore-extra-joints``, ``--clock`` and the robot's variant."""
    parser.add_argument("--topic", default="/joint_states", help="JointState topic of bags (default: %(default)s)")
    parser.add_argument("--ignore-extra-joints", action="store_true", help="drop log joints the robot does not have")
    add_clock(parser)
    add_robot_variant(parser)


def extra_joints(args: argparse.Namespace) -> ExtraJoints | None:
    """``--ignore-extra-joints`` as the readers' ``extra_joints`` (``None``: the readers' default)."""
    return "ignore" if args.ignore_extra_joints else None


def add_clock(parser: argparse.ArgumentParser) -> None:
    """Add ``--clock auto|logged|uniform``: how a log's stamps become its times (:mod:`nldob.io.artefacts`)."""
    parser.add_argument(
        "--clock",
        choices=CLOCKS,
        default="auto",
        help="auto: stamps jittered around a robot clock are set to its ticks (dropouts kept; said in a note); "
        "logged: the stamps as they are; uniform: t0 + k * median step (default: %(default)s)",
    )


def add_robot_variant(parser: argparse.ArgumentParser, logs: bool = True) -> None:
    """Add the robot as mounted: ``--lock-joint``, ``--lock-missing``, ``--remove-subtree``, ``--repair-inertia``.

    Args:
        parser: The command's parser.
        logs: Whether the command reads logs (``False``: no ``--lock-missing``, which needs one).
    """
    group = parser.add_argument_group("robot variant (the URDF as mounted, without editing it)")
    group.add_argument(
        "--lock-joint",
        action="append",
        default=[],
        type=_lock,
        metavar="NAME=VALUE",
        help="fix a joint at VALUE (rad or m, the joint's unit); its body stays (repeatable)",
    )
    if logs:
        group.add_argument(
            "--lock-missing", action="store_true", help="lock the joints the log lacks at the neutral position"
        )
    group.add_argument(
        "--remove-subtree",
        action="append",
        default=[],
        metavar="LINK",
        help="remove LINK and everything below it, mass included (a hand or tool not mounted; repeatable)",
    )
    group.add_argument(
        "--repair-inertia",
        action="store_true",
        help="replace inertias no rigid body can have by the nearest consistent ones (a table is printed)",
    )


def _lock(text: str) -> tuple[str, float]:
    """``--lock-joint``'s ``NAME=VALUE``."""
    name, equals, value = text.partition("=")
    try:
        number = float(value)
    except ValueError:
        number = float("nan")
    if not equals or not name or number != number or number in (float("inf"), -float("inf")):
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE with a finite VALUE in rad or m, got {text!r:.80}")
    return name, number


def robot_of(args: argparse.Namespace, floating_base: bool = False) -> RobotModel:
    """``--robot`` loaded with the variant options; what was done printed as notes on standard error.

    Raises:
        InvalidParameterError: A joint locked twice.
    """
    robot = load_variant(args.robot, variant_of(args), floating_base=floating_base)
    _notes(robot.notes)
    return robot


def variant_of(args: argparse.Namespace) -> RobotVariant:
    """The robot variant of :func:`add_robot_variant`'s options (the URDF as written where none is given).

    Raises:
        InvalidParameterError: A joint locked twice.
    """
    locks: dict[str, float] = {}
    for name, value in getattr(args, "lock_joint", []):
        if name in locks:
            raise InvalidParameterError(f"--lock-joint {name} is given twice")
        locks[name] = value
    return RobotVariant.of(locks, getattr(args, "remove_subtree", []), getattr(args, "repair_inertia", False))


def robot_for_logs(args: argparse.Namespace, logs: Sequence[str]) -> RobotModel:
    """:func:`robot_of`, with the joints ``logs`` lack locked under ``--lock-missing``."""
    robot = robot_of(args)
    if not getattr(args, "lock_missing", False):
        return robot
    locked = lock_missing_in(robot, logs, args.topic)
    _notes(locked.notes[len(robot.notes) :])
    return locked


def _notes(notes: Sequence[str]) -> None:
    for note in notes:
        print(f"note: {note}", file=sys.stderr)


def add_wrench(parser: argparse.ArgumentParser) -> None:
    """Add ``--wrench full|force`` (with ``--frame``: the 6-D wrench or the force alone)."""
    parser.add_argument(
        "--wrench",
        choices=WRENCH_MODES,
        default="full",
        help="with --frame: the 6-D wrench (full, default) or the force alone, moments zero (force: a pure "
        "force at the frame, e.g. on an arm with fewer than six joints)",
    )


def add_friction(parser: argparse.ArgumentParser) -> None:
    """Add ``--friction YAML`` (an identified friction model instead of the URDF's)."""
    parser.add_argument("--friction", default=None, metavar="YAML", help="friction YAML from 'nldob identify-friction'")


def add_velocity(parser: argparse.ArgumentParser) -> None:
    """Add ``--velocity auto|SCHEME``: how the log's velocities were obtained (``auto``: decided from the log)."""
    parser.add_argument(
        "--velocity",
        choices=("auto", *VELOCITY_CHOICES),
        default="auto",
        help="how the log's velocities were obtained, which sets the torque each step is paired with; auto: "
        "central-difference where the reader differentiated positions, else sampled (default: %(default)s)",
    )


def add_discretization(parser: argparse.ArgumentParser, observers: Sequence[str] | None = None) -> None:
    """Add ``--discretization``, its default per observer from the registry (all observers, or ``observers``)."""
    names = tuple(OBSERVERS) if observers is None else tuple(observers)
    parser.add_argument(
        "--discretization",
        choices=get_args(Discretization),
        default=None,
        help="(default: " + ", ".join(f"{OBSERVERS[name].default_discretization} for {name}" for name in names) + ")",
    )


def add_quiet(parser: argparse.ArgumentParser) -> None:
    """Add ``--quiet``: no progress on standard error (it is drawn only on a terminal anyway)."""
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar on standard error")
