"""Robot variants (nldob.robot_variants via load_robot): locks, removed subtrees, mimics, repairs, dynamics tags."""

from __future__ import annotations

import functools
import math
import tempfile
import warnings
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin
import pytest
from _strategies import FAST
from hypothesis import given
from hypothesis import strategies as st

import nldob
from nldob import inertial
from nldob.apps.cli import main
from nldob.estimation.source import LogSource
from nldob.exceptions import InvalidParameterError, LogFormatError, RobotFileError, UnknownRobotError
from nldob.robots import lock_missing

#: The Panda's hand and what hangs below it (example-robot-data's panda.urdf).
HAND = ("panda_hand", "panda_hand_tcp", "panda_leftfinger", "panda_rightfinger")


def _urdf_masses(path: Path) -> dict[str, float]:
    """Each link's ``<mass value>`` as the file writes it, read with ElementTree (not Pinocchio)."""
    masses = {}
    for link in ElementTree.parse(path).getroot().iter("link"):
        mass = link.find("inertial/mass")
        masses[str(link.get("name"))] = 0.0 if mass is None else float(mass.get("value", "0"))
    return masses


def _bare_arm_urdf(tmp_path: Path) -> Path:
    """The Panda URDF with the hand's links and the joints to them deleted by hand (the independent bare arm)."""
    root = ElementTree.parse(nldob.load_robot("panda").source).getroot()
    for element in list(root):
        child = element.find("child")
        if element.get("name") in HAND or (child is not None and child.get("link") in HAND):
            root.remove(element)
    path = tmp_path / "panda_arm.urdf"
    path.write_text(ElementTree.tostring(root, encoding="unicode"))
    return path


def test_removing_the_hand_removes_its_mass_and_links():
    """--remove-subtree panda_hand: the total mass drops by the URDF masses of the hand and fingers; no hand frame."""
    full = nldob.load_robot("panda")
    bare = nldob.load_robot("panda", remove_subtrees=["panda_hand"])
    masses = _urdf_masses(full.source)
    total = sum(float(body.mass) for body in full.model.inertias)
    assert sum(float(body.mass) for body in bare.model.inertias) == pytest.approx(
        total - sum(masses[link] for link in HAND), rel=1e-12
    )
    assert sum(masses[link] for link in HAND) > 0.7  # the 0.73 kg hand and its fingers
    assert not any(bare.model.existFrame(link) for link in HAND)
    assert bare.dof_names == tuple(f"panda_joint{k}" for k in range(1, 8))
    assert any("removed panda_hand" in note for note in bare.notes)


def test_removed_subtree_is_the_arm_without_the_hand(tmp_path):
    """The removed-hand Panda has the dynamics of the URDF with the hand's elements deleted by hand."""
    bare = nldob.load_robot("panda", remove_subtrees=["panda_hand"])
    reference = nldob.load_robot(_bare_arm_urdf(tmp_path))
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, v = reference.random_configuration(rng), rng.normal(size=7)
        np.testing.assert_allclose(bare.inertia(q), reference.inertia(q), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(bare.nonlinear_effects(q, v), reference.nonlinear_effects(q, v), atol=1e-12)


def test_bad_subtrees_are_refused_in_one_line():
    """An unknown link is named with the links there are; the root link cannot be removed."""
    with pytest.raises(UnknownRobotError, match=r"has no link 'panda_gripper' to remove; it has panda_link0"):
        nldob.load_robot("panda", remove_subtrees=["panda_gripper"])
    with pytest.raises(InvalidParameterError, match=r"'panda_link0' is the root link"):
        nldob.load_robot("panda", remove_subtrees=["panda_link0"])


@given(st.floats(-2.0, 2.0))
@FAST
def test_a_locked_joint_is_the_full_robot_held_there(value):
    """Locking the UR5 elbow at VALUE gives D(q) and C v + G of the full robot at that elbow, the elbow's rows gone."""
    full = nldob.load_robot("ur5")
    locked = nldob.load_robot("ur5", lock_joints={"elbow_joint": value})
    elbow = full.dof_names.index("elbow_joint")
    keep = [k for k in range(6) if k != elbow]
    assert locked.dof_names == tuple(full.dof_names[k] for k in keep)
    rng = np.random.default_rng(0)
    q5, v5 = locked.random_configuration(rng), rng.normal(size=5)
    q6, v6 = np.insert(q5, elbow, value), np.insert(v5, elbow, 0.0)
    np.testing.assert_allclose(locked.inertia(q5), full.inertia(q6)[np.ix_(keep, keep)], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(locked.nonlinear_effects(q5, v5), full.nonlinear_effects(q6, v6)[keep], atol=1e-10)


def test_bad_locks_are_refused_in_one_line():
    """An unknown joint, a value outside the limits, a non-finite value and every joint locked are refused."""
    with pytest.raises(UnknownRobotError, match=r"has no joint 'elbow' to lock; it has shoulder_pan_joint"):
        nldob.load_robot("ur5", lock_joints={"elbow": 0.0})
    with pytest.raises(InvalidParameterError, match=r"'elbow_joint' locked at 9.0, outside its limits"):
        nldob.load_robot("ur5", lock_joints={"elbow_joint": 9.0})
    with pytest.raises(InvalidParameterError, match=r"lock value of joint 'elbow_joint' must be finite"):
        nldob.load_robot("ur5", lock_joints={"elbow_joint": math.nan})
    with pytest.raises(InvalidParameterError, match=r"every joint is locked"):
        nldob.load_robot("slider", lock_joints={"slider": 0.0})


def test_lock_missing_locks_what_the_log_lacks_at_neutral_and_keeps_friction():
    """lock_missing: the joints absent from the log are locked at 0 (named in a note); the others keep friction."""
    ur5 = nldob.load_robot("ur5")
    ur5.set_friction(viscous={"wrist_1_joint": 0.7}, coulomb={"shoulder_pan_joint": 0.2})
    logged = [name for name in ur5.dof_names if name != "wrist_3_joint"]
    locked = lock_missing(ur5, logged)
    assert locked.dof_names == tuple(logged)
    assert locked.viscous[logged.index("wrist_1_joint")] == 0.7 and locked.coulomb[0] == 0.2
    assert locked.variant.lock_joints == (("wrist_3_joint", 0.0),)
    assert "wrist_3_joint = 0 (--lock-missing)" in locked.notes[-1]
    assert lock_missing(ur5, ur5.dof_names) is ur5


def _mimic_urdf(tmp_path: Path, mimic: str = '<mimic joint="a" multiplier="-2" offset="0.01"/>') -> Path:
    """Two prismatic joints on one base, ``b`` mimicking ``a``."""
    body = '<inertial><mass value="1"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>'
    joint = (
        '<joint name="{0}" type="prismatic"><parent link="base"/><child link="{0}_link"/><axis xyz="1 0 0"/>'
        '<limit lower="-1" upper="1" effort="10" velocity="1"/>{1}</joint>'
    )
    text = (
        f'<robot name="pair"><link name="base"/><link name="a_link">{body}</link><link name="b_link">{body}</link>'
        + joint.format("a", "")
        + joint.format("b", mimic)
        + "</robot>"
    )
    path = tmp_path / "pair.urdf"
    path.write_text(text)
    return path


def test_a_mimic_joint_following_a_free_joint_is_refused_with_the_way_out(tmp_path):
    """A URDF whose mimic joint follows a free joint is refused in one line naming both and --lock-joint."""
    path = _mimic_urdf(tmp_path)
    with pytest.raises(RobotFileError, match=r"joint 'b' mimics 'a'.*--lock-joint a=VALUE") as caught:
        nldob.load_robot(path)
    assert "\n" not in str(caught.value)
    with pytest.raises(RobotFileError, match=r"joint 'b' mimics 'a'"):
        nldob.load_robot(path, lock_joints={"b": 0.0})  # the leader free: the coupling would be lost


def test_a_mimic_joint_follows_its_locked_leader(tmp_path):
    """Locking the leader at x locks the mimic joint at multiplier * x + offset: its link sits there."""
    robot = nldob.load_robot(_mimic_urdf(tmp_path), lock_joints={"a": 0.2}, floating_base=True)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.neutral())
    position = data.oMf[robot.model.getFrameId("b_link")].translation
    assert position[0] == pytest.approx(-2 * 0.2 + 0.01, abs=1e-12)
    assert robot.variant.lock_joints == (("a", 0.2), ("b", -2 * 0.2 + 0.01))  # every lock made, to load it again
    again = nldob.load_robot(robot.source, lock_joints=dict(robot.variant.lock_joints), floating_base=True)
    np.testing.assert_array_equal(again.inertia(again.neutral()), robot.inertia(robot.neutral()))


def test_the_panda_by_name_loads_without_a_warning_as_the_arm_with_its_hand():
    """'panda': the 7 arm joints, the fingers locked closed (a note says so), the hand's mass kept, no warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        panda = nldob.load_robot("panda")
    assert panda.dof_names == tuple(f"panda_joint{k}" for k in range(1, 8))
    assert any("locked panda_finger_joint1 at the neutral position" in note for note in panda.notes)
    masses = _urdf_masses(panda.source)
    assert sum(float(body.mass) for body in panda.model.inertias) == pytest.approx(sum(masses.values()), rel=1e-12)
    opened = nldob.load_robot("panda", lock_joints={"panda_finger_joint1": 0.04})
    assert opened.notes == ()


@pytest.mark.parametrize(
    ("tag", "message"),
    [
        ('<dynamics damping="1.272" friction="-0.24"/>', r"joint 'slider': dynamics friction='-0.24' is negative"),
        ('<dynamics damping="-1" friction="0.24"/>', r"joint 'slider': dynamics damping='-1' is negative"),
        ('<dynamics damping="1.272" friction="inf"/>', r"joint 'slider': dynamics friction='inf' is not a finite"),
        ('<dynamics damping="nan" friction="0.24"/>', r"joint 'slider': dynamics damping='nan' is not a finite"),
    ],
)
def test_bad_friction_or_damping_tags_are_refused_naming_the_joint(tmp_path, tag, message):
    """A negative or non-finite friction/damping is one line naming the joint (not Pinocchio's min/max message)."""
    text = Path(nldob.load_robot("slider").source).read_text()
    path = tmp_path / "slider_bad.urdf"
    path.write_text(text.replace('<dynamics damping="1.272" friction="0.24"/>', tag))
    with pytest.raises(RobotFileError, match=message) as caught:
        nldob.load_robot(path)
    assert "\n" not in str(caught.value) and "min_dry_friction" not in str(caught.value)


def _ur5_with_inertia(tmp_path: Path, link: str, moments: tuple[float, float, float]) -> Path:
    """The UR5 URDF with ``link``'s principal moments replaced (diagonal, off-diagonals zero)."""
    root = ElementTree.parse(nldob.load_robot("ur5").source).getroot()
    for element in root.iter("link"):
        if element.get("name") == link:
            tensor = element.find("inertial/inertia")
            assert tensor is not None
            for key, value in zip(("ixx", "iyy", "izz"), moments, strict=True):
                tensor.set(key, repr(value))
            for key in ("ixy", "ixz", "iyz"):
                tensor.set(key, "0")
    path = tmp_path / "ur5_bad.urdf"
    path.write_text(ElementTree.tostring(root, encoding="unicode"))
    return path


def test_an_inconsistent_body_is_refused_naming_the_repair_option(tmp_path):
    """A body breaking the triangle inequality is still refused by default; the message names --repair-inertia."""
    path = _ur5_with_inertia(tmp_path, "forearm_link", (0.01, 0.01, 0.05))
    with pytest.raises(RobotFileError, match=r"link 'forearm_link'.*triangle inequality.*--repair-inertia"):
        nldob.load_robot(path)


def test_repair_inertia_makes_the_bad_body_consistent_and_leaves_the_others(tmp_path):
    """--repair-inertia: the bad body satisfies the triangle inequality, the others are bit for bit the URDF's."""
    path = _ur5_with_inertia(tmp_path, "forearm_link", (0.01, 0.01, 0.05))
    repaired = nldob.load_robot(path, repair_inertia=True)
    nominal = nldob.load_robot("ur5")
    elbow = repaired.model.getJointId("elbow_joint")
    for joint in range(1, repaired.model.njoints):
        pi = inertial.parameters(repaired.model.inertias[joint])
        if joint == elbow:
            moments = np.linalg.eigvalsh(np.asarray(repaired.model.inertias[joint].inertia))
            assert moments[0] + moments[1] >= moments[2] and moments[0] > 0.0
            assert inertial.consistency_margin(pi) > 0.0
        else:
            np.testing.assert_array_equal(pi, inertial.parameters(nominal.model.inertias[joint]))
    assert len(repaired.notes) == 1 and repaired.notes[0].startswith("repaired inertias")
    assert "forearm_link: m " in repaired.notes[0] and " -> m " in repaired.notes[0]
    assert nldob.load_robot("ur5", repair_inertia=True).notes == ()  # nothing to repair: nothing said


@functools.cache
def _repaired_forearm() -> tuple[np.ndarray, np.ndarray]:
    """The bad forearm's pseudo-inertia (read by Pinocchio from the file, not repaired) and the repair's."""
    with tempfile.TemporaryDirectory() as folder:
        path = _ur5_with_inertia(Path(folder), "forearm_link", (0.01, 0.01, 0.05))
        robot = nldob.load_robot(path, repair_inertia=True)
        bad = pin.buildModelFromUrdf(str(path))
    elbow = robot.model.getJointId("elbow_joint")
    target = inertial.pseudo_inertia(inertial.parameters(bad.inertias[elbow]))
    return target, inertial.pseudo_inertia(inertial.parameters(robot.model.inertias[elbow]))


@given(st.integers(0, 2**31))
@FAST
def test_the_repair_is_the_nearest_consistent_body(seed):
    """No body with J >= the margin 1e-6 lambda_max is nearer than the repair in J's Frobenius norm (the metric).

    And the margin costs at most two margins of distance to the nearest J >= 0.
    """
    target, repaired = _repaired_forearm()
    distance = np.linalg.norm(repaired - target)
    eigenvalues = np.linalg.eigvalsh(target)
    margin = 1e-6 * eigenvalues[-1]
    cone = np.linalg.norm(np.minimum(eigenvalues, 0.0))  # the distance to the nearest PSD J
    assert eigenvalues[0] < 0.0 and cone <= distance <= cone + 2 * margin
    rng = np.random.default_rng(seed)
    for _ in range(50):
        root = rng.normal(size=(4, 4)) * rng.uniform(1e-3, 1.0)
        values, vectors = np.linalg.eigh(target + root @ root.T + rng.normal(size=(4, 4)) * 1e-3)
        other = (vectors * np.maximum(values, margin)) @ vectors.T  # a body with at least the margin
        other = (other + other.T) / 2
        assert np.linalg.eigvalsh(other)[0] >= margin * (1 - 1e-9)
        assert np.linalg.norm(other - target) >= distance * (1 - 1e-12)


def test_a_bare_arm_log_runs_with_the_hand_removed_and_reads_no_torque(tmp_path, capsys):
    """A contact-free bare-arm log read with the hand removed reads ~0; with the hand kept it does not.

    Issue 21's done-when: ``--robot panda --remove-subtree panda_hand --lock-missing``, no URDF edited.
    """
    arm = nldob.load_robot(_bare_arm_urdf(tmp_path))
    posture = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])
    omega = 2 * math.pi * 3

    def controller(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        reference = posture + 0.2 * np.sin(2 * math.pi * 0.5 * t + np.arange(7))
        effort: np.ndarray = arm.gravity(q) + arm.inertia(q) @ (omega**2 * (reference - q) - 2 * omega * v)
        return effort

    trajectory = nldob.simulate(arm, controller, lambda t: np.zeros(7), posture, np.zeros(7), 0.5, substeps=2)
    log = nldob.write_log(tmp_path / "bare.csv", trajectory.to_log(arm))
    peaks = {}
    for label, variant in (("removed", ["--remove-subtree", "panda_hand", "--lock-missing"]), ("kept", [])):
        out = tmp_path / f"{label}.csv"
        assert main(["estimate", str(log), "--robot", "panda", *variant, "--bandwidth", "10", "-o", str(out)]) == 0
        estimate = np.loadtxt(out, delimiter=",", comments="#", skiprows=2)[:, 1:]
        peaks[label] = float(np.abs(estimate).max())
    assert "note: removed panda_hand" in capsys.readouterr().err
    assert peaks["removed"] < 1e-2  # the model is the plant: discretization error only
    assert peaks["kept"] > 1.0  # the hand's 0.73 kg weighs on the shoulder and elbow


def test_lock_missing_on_the_command_line(tmp_path, capsys):
    """A UR5 log without wrist_3: refused naming the joint; with --lock-missing estimated, with a note."""
    ur5 = nldob.load_robot("ur5", lock_joints={"wrist_3_joint": 0.0})
    q0 = np.array([0.0, -1.2, 1.4, -1.8, -1.571])
    trajectory = nldob.simulate(ur5, lambda t, q, v: ur5.gravity(q), lambda t: np.zeros(5), q0, np.zeros(5), 0.2)
    log = nldob.write_log(tmp_path / "five.csv", trajectory.to_log(ur5))
    argv = ["estimate", str(log), "--robot", "ur5", "--bandwidth", "10", "-o", str(tmp_path / "out.csv")]
    assert main(argv) == 2
    assert "no column 'position.J' for joint 'wrist_3_joint'" in capsys.readouterr().err
    assert main([*argv, "--lock-missing"]) == 0
    assert "wrist_3_joint = 0 (--lock-missing)" in capsys.readouterr().err
    with pytest.raises(LogFormatError):
        nldob.read_log(log, nldob.load_robot("ur5"))


def _panda_log_with_fingers(tmp_path: Path, opening: float) -> tuple[Path, nldob.JointLog]:
    """A short panda log at rest (gravity held) with both finger columns at ``opening`` [m], and its arm part."""
    panda = nldob.load_robot("panda")
    q0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])
    run = nldob.simulate(panda, lambda t, q, v: panda.gravity(q), lambda t: np.zeros(7), q0, np.zeros(7), 0.1)
    arm = run.to_log(panda)
    fingers = np.full((len(arm), 2), opening)
    log = nldob.JointLog(
        arm.t,
        np.hstack([arm.position, fingers]),
        np.hstack([arm.velocity, np.zeros_like(fingers)]),
        np.hstack([arm.effort, np.zeros_like(fingers)]),
        (*arm.joint_names, "panda_finger_joint1", "panda_finger_joint2"),
    )
    return nldob.write_log(tmp_path / f"fingers{opening:g}.csv", log), arm


def _lock_warnings(caught) -> list[str]:
    """The log warnings of ``caught`` but the dead-channel one (the fixture's arm is held still: frozen joints)."""
    return [
        str(w.message)
        for w in caught
        if issubclass(w.category, nldob.LogWarning) and "dead or frozen" not in str(w.message)
    ]


@pytest.mark.parametrize("opening", [0.0, 0.03])
def test_a_locked_joints_column_is_dropped_and_checked_against_the_lock(tmp_path, opening):
    """The panda's locked fingers in a log: dropped without --ignore-extra-joints, warned of off the lock.

    The fingers are locked closed (0 m); a log with them at 0 reads as the arm's log with a note, one
    with them open 3 cm (more than LOCK_TOLERANCE) also warns, naming each joint. The chunked reader
    of nldob estimate (LogSource.open, 16-row chunks here) drops them and warns alike.
    """
    path, arm = _panda_log_with_fingers(tmp_path, opening)
    panda = nldob.load_robot("panda")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        log = nldob.read_log(path, panda)
    said = _lock_warnings(caught)
    if opening:
        assert len(said) == 2 and all("--lock-joint" in message for message in said)
        assert "'panda_finger_joint1' is locked at 0 in panda, but the log has it at 0.03" in said[0]
        assert "'panda_finger_joint2' is locked at 0" in said[1]
    else:
        assert not said
    assert log.joint_names == panda.dof_names
    np.testing.assert_allclose(log.position, arm.position, rtol=1e-8, atol=1e-12)  # write_log: 10 digits
    np.testing.assert_allclose(log.effort, arm.effort, rtol=1e-8, atol=1e-12)
    assert any("panda_finger_joint2 (locked at 0)" in note for note in log.notes)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        opened = LogSource.open(path, panda, rows=16)
    assert _lock_warnings(caught) == said
    assert opened.joint_names == panda.dof_names
    assert any("panda_finger_joint1 (locked at 0)" in note for note in opened.notes)
    assert not any(note.startswith("ignored joints") for note in opened.notes)


def test_nldob_estimate_reads_a_log_with_the_locked_fingers(tmp_path, capsys):
    """``nldob estimate --robot panda`` on a log with finger columns: estimated with a note, no option needed."""
    path, _ = _panda_log_with_fingers(tmp_path, 0.0)
    out = tmp_path / "out.csv"
    assert main(["estimate", str(path), "--robot", "panda", "--bandwidth", "10", "-o", str(out)]) == 0
    assert "note: dropped the columns of joints panda has locked: panda_finger_joint1" in capsys.readouterr().err
    assert np.loadtxt(out, delimiter=",", comments="#", skiprows=2).shape[1] == 1 + 7


def test_an_unlocked_extra_joint_is_still_refused(tmp_path):
    """A column of a joint the robot neither has nor locked is refused as before, naming that joint."""
    path, _ = _panda_log_with_fingers(tmp_path, 0.0)
    panda = nldob.load_robot("panda", remove_subtrees=["panda_hand"])  # fingers removed, not locked
    with pytest.raises(LogFormatError, match="'panda_finger_joint1' is not a joint of panda"):
        nldob.read_log(path, panda)
    assert nldob.read_log(path, panda, extra_joints="ignore").joint_names == panda.dof_names
