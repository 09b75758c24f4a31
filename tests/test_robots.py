"""Loading robots (nldob.robots): built-in names, example-robot-data names, URDF paths, and every bad source."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from _strategies import FAST
from hypothesis import given
from hypothesis import strategies as st

import nldob
from nldob.exceptions import InvalidParameterError, RobotFileError, RobotFileNotFoundError, UnknownRobotError


def test_slider_is_the_papers_device(robots):
    """The built-in slider has the identified parameters of Sec. 3.2 and the 4 N, ±0.075 m limits."""
    slider = robots["slider"]
    assert (slider.nq, slider.nv, slider.joint_names) == (1, 1, ("slider",))
    assert slider.inertia([0.0])[0, 0] == pytest.approx(0.416)
    assert slider.viscous[0] == pytest.approx(1.272)
    assert slider.coulomb[0] == pytest.approx(0.24)
    assert slider.model.effortLimit[0] == pytest.approx(4.0)
    assert slider.model.lowerPositionLimit[0] == pytest.approx(-0.075)
    assert slider.gravity([0.03])[0] == 0.0


def test_slider_file_is_the_top_level_robots_file():
    """The packaged slider URDF is byte-identical to robots/slider_1dof.urdf when run from a checkout."""
    checkout = Path(__file__).resolve().parents[1] / "robots" / "slider_1dof.urdf"
    loaded = nldob.load_robot("slider").source
    assert loaded.read_bytes() == checkout.read_bytes()


def test_load_from_path_and_floating_base(tmp_path):
    """A URDF path loads; floating_base adds a free flyer (nq = nv + 1, 6 more dofs)."""
    source = nldob.load_robot("ur5").source
    copy = tmp_path / "my_ur5.urdf"
    copy.write_bytes(source.read_bytes())
    fixed = nldob.load_robot(copy)
    floating = nldob.load_robot(str(copy), floating_base=True)
    assert (fixed.nq, fixed.nv) == (6, 6)
    assert (floating.nq, floating.nv) == (13, 12)
    assert floating.joint_names[0] == "root_joint"
    assert floating.dof_names[:2] == ("root_joint.0", "root_joint.1")
    assert "floating_base=True" in repr(floating)


def test_floating_slider_is_rejected_as_degenerate():
    """The slider's base link is massless, so a free flyer under it duplicates the slide: D is singular."""
    with pytest.raises(RobotFileError, match="not positive definite"):
        nldob.load_robot("slider", floating_base=True)


def test_unknown_name_lists_where_names_come_from():
    """An unknown robot name raises UnknownRobotError listing the built-in and example-robot-data names."""
    with pytest.raises(UnknownRobotError, match=r"'ur55'.*slider.*example-robot-data.*ur5"):
        nldob.load_robot("ur55")


def test_missing_and_malformed_urdf(tmp_path):
    """A missing file raises RobotFileNotFoundError; a malformed, motionless or massless one RobotFileError."""
    with pytest.raises(RobotFileNotFoundError, match="not found"):
        nldob.load_robot(tmp_path / "absent.urdf")
    with pytest.raises(FileNotFoundError):
        nldob.load_robot(str(tmp_path / "absent.urdf"))
    files = {
        "cannot read URDF": ["<robot name='x'><link name='a'></robot", "this is not xml"],
        "no movable joint": [
            "<robot name='x'><link name='a'/></robot>",
            '<robot name="r"><link name="a"/><link name="b"/>'
            '<joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint></robot>',
        ],
        "not positive definite": [
            "<robot name='m'><link name='a'/><link name='b'/>"
            "<joint name='j' type='revolute'><parent link='a'/><child link='b'/><axis xyz='0 0 1'/>"
            "<limit lower='-1' upper='1' effort='1' velocity='1'/></joint></robot>"
        ],
    }
    for message, texts in files.items():
        for k, text in enumerate(texts):
            path = tmp_path / f"bad{k}.urdf"
            path.write_text(text)
            with pytest.raises(RobotFileError, match=message):
                nldob.load_robot(path)


def test_unknown_keyword_is_a_type_error():
    """A misspelt keyword is a TypeError, not silently ignored."""
    with pytest.raises(TypeError):
        nldob.load_robot("slider", floatingbase=True)  # type: ignore[call-arg]


def test_robot_names_list_is_not_empty():
    """example-robot-data is a dependency, so its URDF robots are listed."""
    names = nldob.example_robot_names()
    assert {"ur5", "panda", "solo12", "talos"} <= set(names)
    assert os.fspath(nldob.load_robot("ur5").source).endswith(".urdf")


@FAST
@given(st.text(max_size=20))
def test_load_robot_bad_names(name):
    """An unknown name or missing path raises UnknownRobotError or RobotFileError, nothing else."""
    if name in ("slider", *nldob.example_robot_names()):
        return
    with pytest.raises((UnknownRobotError, RobotFileError)):
        nldob.load_robot(name)


@FAST
@given(st.one_of(st.integers(), st.floats(), st.none(), st.lists(st.text(), max_size=2)))
def test_load_robot_wrong_types(source):
    """A source that is neither a string nor a path raises UnknownRobotError."""
    with pytest.raises(UnknownRobotError):
        nldob.load_robot(source)


@pytest.mark.parametrize("flag", ["yes", 1, None, 0.0])
def test_load_robot_floating_base_must_be_bool(flag):
    """floating_base accepts only True or False."""
    with pytest.raises(InvalidParameterError):
        nldob.load_robot("slider", floating_base=flag)


_FOREARM = (
    '<inertia ixx="0.049443313556" ixy="0.0" ixz="0.0" iyy="0.049443313556" iyz="0.0" izz="0.004095"/>',
    '<mass value="2.275"/>',
)


def _ur5_with(tmp_path: Path, inertia: str | None = None, mass: str | None = None) -> Path:
    """The UR5's URDF with the forearm's inertia or mass element replaced (meshes are not loaded)."""
    text = Path(nldob.load_robot("ur5").source).read_text()
    assert all(element in text for element in _FOREARM)
    if inertia is not None:
        text = text.replace(_FOREARM[0], inertia)
    if mass is not None:
        text = text.replace(_FOREARM[1], mass)
    path = tmp_path / "ur5_edited.urdf"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("ixx", "iyy", "izz", "ixy", "expected"),
    [
        (0.01, 0.01, 0.05, 0.0, "triangle inequality"),  # I_xx + I_yy < I_zz
        (0.05, 0.01, 0.01, 0.0, "triangle inequality"),  # the same about x
        (-0.01, 0.05, 0.05, 0.0, "not positive semi-definite"),  # a negative principal moment
        (0.03, 0.03, 0.03, 0.05, "not positive semi-definite"),  # positive diagonal, negative eigenvalue
    ],
)
def test_impossible_link_inertia_is_refused_naming_the_link(tmp_path, ixx, iyy, izz, ixy, expected):
    """A moving link whose inertia is not PSD or breaks I1 + I2 >= I3 is refused at load, naming the link."""
    element = f'<inertia ixx="{ixx}" ixy="{ixy}" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/>'
    with pytest.raises(RobotFileError, match=f"link 'forearm_link'.*{expected}") as caught:
        nldob.load_robot(_ur5_with(tmp_path, inertia=element))
    assert "elbow_joint" in str(caught.value)


def test_negative_mass_is_refused(tmp_path):
    """A negative link mass is refused at load, naming the link (before the joint-space inertia check)."""
    with pytest.raises(RobotFileError, match=r"link 'forearm_link'.*mass -1"):
        nldob.load_robot(_ur5_with(tmp_path, mass='<mass value="-1"/>'))


@pytest.mark.parametrize(
    "element",
    [
        '<inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.04"/>',  # a thin disc: I1 + I2 = I3 exactly
        '<inertia ixx="0.025" ixy="0.005" ixz="0" iyy="0.025" iyz="0" izz="0.04"/>',  # diag(.02, .03, .04), 45 deg
    ],
)
def test_boundary_and_rotated_inertias_load(tmp_path, element):
    """Physical inertias load: the triangle inequality's equality (a lamina), a rotated body's off-diagonal terms."""
    robot = nldob.load_robot(_ur5_with(tmp_path, inertia=element))
    assert robot.nv == 6


def test_every_stock_robot_passes_the_body_check(robots):
    """The suite's robots (UR5, Panda, slider, ...) have physical bodies: the check refuses none of them."""
    for robot in robots.values():
        nldob.robots.check_bodies(robot.model, robot.source)


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ('<mass value="0.416"/>', '<mass value="nan"/>', "inertial mass value='nan'"),
        ('<mass value="0.416"/>', '<mass value="0,416"/>', "inertial mass value='0,416'"),  # a decimal comma
        ('ixx="1e-4"', 'ixx="abc"', "inertial inertia ixx='abc'"),
        ('ixx="1e-4"', 'ixx="1e400"', "inertial inertia ixx='1e400'"),  # overflows to inf
    ],
)
def test_unparsable_inertial_numbers_are_refused(tmp_path, old, new, expected):
    """A mass or inertia urdfdom cannot parse (it would drop it to zero with a note on stderr) is refused, naming it."""
    text = Path(nldob.load_robot("slider").source).read_text()
    assert old in text
    path = tmp_path / "slider_edited.urdf"
    path.write_text(text.replace(old, new))
    with pytest.raises(RobotFileError, match=rf"link 'handle': {expected} is not a finite number"):
        nldob.load_robot(path)


def test_malformed_xml_is_one_line(tmp_path):
    """A URDF cut short is a RobotFileError naming the file and the XML position."""
    path = tmp_path / "cut.urdf"
    path.write_text(Path(nldob.load_robot("slider").source).read_text()[:300])
    with pytest.raises(RobotFileError, match=r"cannot read URDF .*cut\.urdf: .*line \d+") as caught:
        nldob.load_robot(path)
    assert "\n" not in str(caught.value)


def _slider_with(tmp_path: Path, old: str, new: str, prefix: str = "") -> Path:
    text = Path(nldob.load_robot("slider").source).read_text()
    assert old in text
    text = text.replace(old, new)
    if prefix:
        text = text.replace('<?xml version="1.0"?>', '<?xml version="1.0"?>\n' + prefix)
    path = tmp_path / "slider_edited.urdf"
    path.write_text(text)
    return path


def test_a_doctype_entity_is_refused_not_expanded_one_way_and_dropped_the_other(tmp_path):
    """``<mass value="&m;"/>`` with an internal DTD is refused: Python would read 5.2 kg, urdfdom 0 kg."""
    path = _slider_with(
        tmp_path, '<mass value="0.416"/>', '<mass value="&m;"/>', '<!DOCTYPE robot [<!ENTITY m "5.2">]>'
    )
    with pytest.raises(RobotFileError, match="DOCTYPE or entities is refused") as caught:
        nldob.load_robot(path)
    assert "\n" not in str(caught.value)


def test_two_numbers_where_one_is_taken_are_refused(tmp_path):
    """``value="1 2"`` (urdfdom drops it, leaving the body without mass) and a 2-vector xyz are refused."""
    path = _slider_with(tmp_path, '<mass value="0.416"/>', '<mass value="1 2"/>')
    with pytest.raises(RobotFileError, match=r"link 'handle': inertial mass value='1 2' is not a finite number"):
        nldob.load_robot(path)
    path = _slider_with(tmp_path, '<axis xyz="1 0 0"/>', '<axis xyz="1 0"/>')
    with pytest.raises(RobotFileError, match=r"joint 'slider': axis xyz='1 0' is not 3 finite numbers"):
        nldob.load_robot(path)


@given(st.floats(1e-3, 1e3))
@FAST
def test_the_mass_checked_is_the_mass_loaded(tmp_path_factory, mass):
    """The one text parsed is the one loaded: the body's mass is the URDF's number, exactly."""
    path = _slider_with(tmp_path_factory.mktemp("urdf"), '<mass value="0.416"/>', f'<mass value="{mass!r}"/>')
    assert nldob.load_robot(path).model.inertias[1].mass == mass


def test_urdfdoms_stderr_does_not_precede_the_one_line_error(tmp_path, capfd):
    """A URDF urdfdom refuses (a joint whose child link is missing) is one line; nothing is printed before it."""
    path = _slider_with(tmp_path, '<child link="handle"/>', '<child link="nowhere"/>')
    capfd.readouterr()
    with pytest.raises(RobotFileError, match=r"cannot read URDF .*slider_edited\.urdf") as caught:
        nldob.load_robot(path)
    assert "\n" not in str(caught.value)
    assert capfd.readouterr().err == ""
