"""Tests of nldob.io.npz on archives written with numpy.savez."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from _logs import sines
from _robots import robot

from nldob.exceptions import LogFormatError
from nldob.io.npz import read_npz


def _arrays(n=100):
    ur5 = robot("ur5")
    t, q, v = sines(n, 6)
    effort = np.arange(n * 6, dtype=float).reshape(n, 6)
    return ur5, {"t": t, "position": q, "velocity": v, "effort": effort, "joint_names": np.array(ur5.dof_names)}


def test_shuffled_joint_names_come_back_in_robot_order(tmp_path):
    """Joints stored in another order are reordered by name, values unchanged."""
    ur5, arrays = _arrays()
    order = np.random.default_rng(0).permutation(6)
    shuffled = {
        key: value[:, order] if key in ("position", "velocity", "effort") else value for key, value in arrays.items()
    }
    shuffled["joint_names"] = arrays["joint_names"][order]
    np.savez(tmp_path / "log.npz", **shuffled)
    log = read_npz(tmp_path / "log.npz", ur5.dof_names, "ur5")
    for key in ("position", "velocity", "effort"):
        np.testing.assert_array_equal(getattr(log, key), arrays[key])
    np.testing.assert_array_equal(log.t, arrays["t"])


def test_without_velocity(tmp_path):
    """A log without a velocity array has it differentiated (error bounds as in test_io_csv)."""
    ur5, arrays = _arrays(300)
    velocity = arrays.pop("velocity")
    np.savez(tmp_path / "log.npz", **arrays)
    log = read_npz(tmp_path / "log.npz", ur5.dof_names, "ur5")
    np.testing.assert_allclose(log.velocity[1:-1], velocity[1:-1], atol=1e-5)
    assert any("differentiated" in note for note in log.notes)


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (lambda a: a.pop("effort"), "has no array 'effort'"),
        (
            lambda a: a.__setitem__("position", a["position"][:, :5]),
            r"position has shape \(100, 5\), expected \(100, 6\)",
        ),
        (
            lambda a: a.__setitem__("joint_names", np.array([1, 2, 3, 4, 5, 6])),
            "joint_names must be a 1-D string array",
        ),
        (
            lambda a: a["velocity"].__setitem__((42, 1), np.inf),
            r"sample 42: velocity\[:, 1\] \(joint 'shoulder_lift_joint'\) is inf",
        ),
        (lambda a: a["t"].__setitem__(7, 0.0), "sample 7: time goes back"),
        (lambda a: a.__setitem__("joint_names", np.array(["a", "b", "c", "d", "e", "f"])), "is not a log of ur5"),
    ],
)
def test_bad_archives(tmp_path, change, expected):
    """Missing arrays, wrong shapes, non-string names, NaN, time going back and foreign joints are named."""
    ur5, arrays = _arrays()
    change(arrays)
    np.savez(tmp_path / "log.npz", **arrays)
    with pytest.raises(LogFormatError, match=expected):
        read_npz(tmp_path / "log.npz", ur5.dof_names, "ur5")


@pytest.mark.parametrize(
    "write",
    [
        lambda path: path.write_text("hello"),  # text: np.load would call it "pickled data"
        lambda path: np.save(open(path, "wb"), np.zeros(3)),  # a .npy under an .npz name
        lambda path: path.write_bytes(b""),
    ],
)
def test_not_an_archive(tmp_path, write):
    """A file that is not an npz archive (text, a .npy, empty) is called that, not 'pickled data' or a traceback."""
    write(tmp_path / "log.npz")
    with pytest.raises(LogFormatError, match="log\\.npz is not an \\.npz archive") as caught:
        read_npz(tmp_path / "log.npz")
    assert "pickled" not in str(caught.value)


def _joint_arrays(n=100):
    """The same samples as :func:`_arrays`, as the README's q / v / tau arrays in the UR5's joint order."""
    ur5, arrays = _arrays(n)
    return ur5, arrays, {"q": arrays["position"], "v": arrays["velocity"], "tau": arrays["effort"]}


def test_joint_arrays_with_t_read_like_the_named_schema(tmp_path):
    """q, v, tau in the robot's order with t give exactly the log of the named schema's file of the same samples."""
    ur5, arrays, joint_arrays = _joint_arrays()
    np.savez(tmp_path / "named.npz", **arrays)
    np.savez(tmp_path / "log.npz", t=arrays["t"], **joint_arrays)
    named = read_npz(tmp_path / "named.npz", ur5.dof_names, "ur5")
    log = read_npz(tmp_path / "log.npz", ur5.dof_names, "ur5")
    assert log.joint_names == named.joint_names == ur5.dof_names
    for key in ("t", "position", "velocity", "effort"):
        np.testing.assert_array_equal(getattr(log, key), getattr(named, key))
    assert any("ur5's joints in order" in note for note in log.notes)


def test_joint_arrays_with_dt(tmp_path):
    """With dt instead of t the sample times are k dt (numpy's arange times dt, exactly), and a note says so."""
    ur5, _, joint_arrays = _joint_arrays(50)
    np.savez(tmp_path / "log.npz", dt=np.float64(0.002), **joint_arrays)
    log = read_npz(tmp_path / "log.npz", ur5.dof_names, "ur5")
    np.testing.assert_array_equal(log.t, 0.002 * np.arange(50))
    assert any("dt = 0.002 s" in note for note in log.notes)


def test_joint_arrays_with_joint_names_are_mapped_by_name(tmp_path):
    """An optional joint_names with q / v / tau maps shuffled columns back to the robot's order."""
    ur5, arrays, joint_arrays = _joint_arrays()
    order = np.random.default_rng(3).permutation(6)
    shuffled = {key: value[:, order] for key, value in joint_arrays.items()}
    np.savez(tmp_path / "log.npz", t=arrays["t"], joint_names=arrays["joint_names"][order], **shuffled)
    log = read_npz(tmp_path / "log.npz", ur5.dof_names, "ur5")
    np.testing.assert_array_equal(log.effort, arrays["effort"])


def test_joint_arrays_of_one_joint_may_be_one_dimensional(tmp_path):
    """For the 1-DOF slider, (N,) arrays q, tau are its one column; the missing v is differentiated."""
    slider = robot("slider")
    t = np.linspace(0.0, 1.0, 201)
    np.savez(tmp_path / "log.npz", t=t, q=0.01 * t**2, tau=np.ones_like(t))
    log = read_npz(tmp_path / "log.npz", slider.dof_names, "slider")
    assert log.position.shape == (201, 1)
    np.testing.assert_allclose(log.velocity[1:-1, 0], 0.02 * t[1:-1], atol=1e-12)  # central differences of t^2


@pytest.mark.parametrize(
    ("arrays", "expected"),
    [
        ({"x": np.zeros(3)}, r"log\.npz is not a joint log: it has \['x'\]; an NPZ log has \(named: t, position"),
        ({"q": np.zeros((3, 6)), "tau": np.zeros((3, 6))}, "has q and tau but no time: add the sample times 't'"),
        (
            {"q": np.zeros((3, 6)), "tau": np.zeros((3, 6)), "t": np.arange(3.0), "dt": 0.1},
            "has both 't' and 'dt'",
        ),
        ({"q": np.zeros((3, 6)), "tau": np.zeros((3, 6)), "dt": -0.1}, r"dt must be one positive sample period"),
        ({"q": np.zeros((3, 6)), "tau": np.zeros((3, 6)), "dt": [0.1, 0.2]}, r"dt must be one positive"),
        ({"q": np.zeros((3, 6)), "dt": 0.1}, "has no array 'tau'"),
        ({"q": np.zeros((3, 6)), "tau": np.zeros((3, 5)), "dt": 0.1}, r"tau has shape \(3, 5\), expected \(3, 6\)"),
        ({"q": np.zeros((3, 6)), "effort": np.zeros((3, 6)), "dt": 0.1}, "mixes the two NPZ schemas"),
        (
            {"q": np.zeros((3, 6)), "tau": np.zeros((3, 6)), "dt": 0.1, "v": np.full((3, 6), np.nan)},
            r"sample 0: v\[:, 0\] \(joint 'shoulder_pan_joint'\) is nan",
        ),
    ],
)
def test_bad_joint_arrays(tmp_path, arrays, expected):
    """Neither schema, no time, t and dt both, a bad dt, a missing or ill-shaped array, mixed schemas, NaN: named."""
    np.savez(tmp_path / "log.npz", **arrays)
    with pytest.raises(LogFormatError, match=expected):
        read_npz(tmp_path / "log.npz", robot("ur5").dof_names, "ur5")


def test_joint_arrays_need_the_robot_or_names(tmp_path):
    """Arrays q / v / tau without joint_names have no joint names of their own: without a robot, that is said."""
    np.savez(tmp_path / "log.npz", q=np.zeros((3, 6)), tau=np.zeros((3, 6)), dt=0.1)
    with pytest.raises(LogFormatError, match=r"in the robot's joint order; read it with read_log\(path, robot\)"):
        read_npz(tmp_path / "log.npz")


def test_pinocchio_configuration_of_continuous_joints_is_explained(tmp_path):
    """A (N, nq) configuration of continuous joints (cos, sin pairs) is refused with how to convert it."""
    pendulum = robot("double_pendulum_continuous")
    q = np.array([pendulum.from_joint_angles([0.1 * k, -0.2 * k]) for k in range(5)])
    np.savez(tmp_path / "log.npz", q=q, tau=np.zeros((5, 2)), dt=0.01)
    with pytest.raises(LogFormatError, match=r"q has shape \(5, 4\).*RobotModel\.joint_angles.*Trajectory\.to_log"):
        read_npz(tmp_path / "log.npz", pendulum.dof_names, "double_pendulum_continuous")


def test_truncated_archive(tmp_path):
    """An npz cut short (a copy interrupted) gives a one-line LogFormatError naming the file."""
    ur5, arrays = _arrays()
    np.savez(tmp_path / "full.npz", **arrays)
    data = (tmp_path / "full.npz").read_bytes()
    for cut in (len(data) // 3, len(data) - 30):
        (tmp_path / "log.npz").write_bytes(data[:cut])
        with pytest.raises(LogFormatError, match="log\\.npz") as caught:
            read_npz(tmp_path / "log.npz", ur5.dof_names, "ur5")
        assert "\n" not in str(caught.value)


def test_a_joint_named_twice_is_refused(tmp_path):
    """joint_names with a repeated name is refused naming both indices (the last column winning would be a guess)."""
    ur5, arrays = _arrays()
    names = list(ur5.dof_names)
    for twice in ([names[0], *names[:5]], [*names[:5], names[2]]):
        arrays["joint_names"] = np.array(twice)
        np.savez(tmp_path / "log.npz", **arrays)
        first = twice.index(twice[-1] if twice[0] != twice[1] else twice[0])
        with pytest.raises(
            LogFormatError, match=rf"joint_names entry '{twice[first]}' appears twice \(index {first} and"
        ):
            read_npz(tmp_path / "log.npz", ur5.dof_names, "ur5")


@pytest.mark.parametrize(("scale", "dtype"), [(1e9, np.int64), (1e6, np.int64), (1e3, np.uint32)])
def test_integer_times_are_converted_exactly(tmp_path, scale, dtype):
    """Integer ns (epoch, exactly), us or ms times become seconds from the first sample, with a note; as in CSV."""
    ur5, arrays = _arrays()
    start = 1_765_600_000_123_456_789 if scale == 1e9 else 5_000
    arrays["t"] = (start + np.rint(arrays["t"] * scale).astype(np.int64)).astype(dtype)  # integer arithmetic
    np.savez(tmp_path / "log.npz", **arrays)
    log = read_npz(tmp_path / "log.npz", ur5.dof_names, "ur5")
    np.testing.assert_allclose(log.t, np.arange(100) * 1e-3, rtol=0, atol=1e-12)
    assert any("converted to seconds" in note and "1000 Hz" in note for note in log.notes)


def _rezip(source, target, compression=zipfile.ZIP_STORED, rename=lambda name: [name], cut=None):
    """Copy the members of ``source`` into ``target``: each under the names ``rename`` gives, ``cut`` bytes off one."""
    with zipfile.ZipFile(source) as archive, zipfile.ZipFile(target, "w", compression=compression) as out:
        for name in archive.namelist():
            data = archive.read(name)
            if cut is not None and name == cut[0]:
                data = data[: -cut[1]]
            for new in rename(name):
                out.writestr(new, data)
    return target


def test_arrays_in_a_sub_folder_read_as_at_the_top(tmp_path):
    """An archive zipped from a folder (``sub/t.npy``, with the folder's own entry) reads as the top-level one."""
    ur5, arrays = _arrays()
    np.savez(tmp_path / "top.npz", **arrays)
    with zipfile.ZipFile(tmp_path / "sub.npz", "w") as out:
        out.writestr("sub/", b"")
    with zipfile.ZipFile(tmp_path / "top.npz") as archive, zipfile.ZipFile(tmp_path / "sub.npz", "a") as out:
        for name in archive.namelist():
            out.writestr(f"sub/{name}", archive.read(name))
    top, sub = (read_npz(tmp_path / f"{name}.npz", ur5.dof_names, "ur5") for name in ("top", "sub"))
    for key in ("t", "position", "velocity", "effort"):
        np.testing.assert_array_equal(getattr(sub, key), getattr(top, key))


def test_an_array_given_twice_is_refused(tmp_path):
    """``t.npy`` and ``old/t.npy`` in one archive: refused naming both (taking either would be a guess)."""
    ur5, arrays = _arrays()
    np.savez(tmp_path / "top.npz", **arrays)
    _rezip(tmp_path / "top.npz", tmp_path / "two.npz", rename=lambda name: [name, f"old/{name}"])
    with pytest.raises(LogFormatError, match=r"holds the array 't' twice \(t\.npy and old/t\.npy\)") as caught:
        read_npz(tmp_path / "two.npz", ur5.dof_names, "ur5")
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("compression", [zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED])
@pytest.mark.parametrize("member", ["t.npy", "position.npy", "effort.npy"])
def test_a_member_shorter_than_its_header_is_refused(tmp_path, compression, member):
    """A member cut inside its data (a consistent zip) is refused naming it and both sizes, stored or compressed.

    A stored member used to be memory-mapped over the next member's bytes (a silently wrong log, or
    ``mmap length is greater than file size`` at the archive's end), a compressed one ended in a ValueError.
    """
    ur5, arrays = _arrays()
    np.savez(tmp_path / "full.npz", **arrays)
    _rezip(tmp_path / "full.npz", tmp_path / "cut.npz", compression, cut=(member, 8))
    rows = 100 * (1 if member == "t.npy" else 6)
    expected = rf"{member} is truncated: .* \({rows * 8} bytes of data\), it holds"
    with pytest.raises(LogFormatError, match=expected) as caught:
        read_npz(tmp_path / "cut.npz", ur5.dof_names, "ur5")
    assert "\n" not in str(caught.value)


def test_a_corrupt_compressed_member_is_refused(tmp_path):
    """Compressed data that fails its CRC (a flipped byte inside the stream) is one LogFormatError, not BadZipFile."""
    ur5, arrays = _arrays(5000)
    np.savez_compressed(tmp_path / "log.npz", **arrays)
    data = bytearray((tmp_path / "log.npz").read_bytes())
    with zipfile.ZipFile(tmp_path / "log.npz") as archive:
        info = archive.getinfo("effort.npy")
    middle = info.header_offset + 30 + len(info.filename) + info.compress_size // 2
    data[middle] ^= 0xFF
    (tmp_path / "log.npz").write_bytes(bytes(data))
    with pytest.raises(LogFormatError, match="log\\.npz") as caught:
        read_npz(tmp_path / "log.npz", ur5.dof_names, "ur5")
    assert "\n" not in str(caught.value)
