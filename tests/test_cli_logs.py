"""Tests of the ``nldob estimate`` and ``nldob identify-friction`` subcommands, end to end on real files."""

from __future__ import annotations

import importlib.util
import os
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
from _logs import joint_state_csv, messages_from, pushed_ur5, read_estimate_csv, ur5_with_friction, write_bag, write_csv
from _robots import robot
from rosbags.highlevel import AnyReader

import nldob
from nldob.apps.cli import main
from nldob.bandwidth import observer_gain
from nldob.estimation import estimate_log
from nldob.friction import load_friction
from nldob.io import read_log

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _ur5_csv(path, rows=slice(0, 400), effort=None, trajectory=None):
    trajectory = trajectory or pushed_ur5()
    effort = trajectory.tau if effort is None else effort
    ur5 = robot("ur5")
    return joint_state_csv(
        path, trajectory.t[rows], ur5.dof_names, trajectory.q[rows], trajectory.v[rows], effort[rows]
    )


def _estimate(log, out, *options, gain="300"):
    """Run ``nldob estimate LOG --robot ur5 --gain GAIN [options] -o OUT``; return the exit code."""
    return main(["estimate", str(log), "--robot", "ur5", "--gain", gain, *options, "-o", str(out)])


def _read_table(path):
    return read_estimate_csv(path)


@pytest.mark.slow
def test_estimate_csv_with_frame_and_plot(tmp_path, capsys):
    """A CSV log gives a CSV with t, external_effort.J per joint and force/torque columns, and a PNG."""
    log = _ur5_csv(tmp_path / "log.csv")
    out, png = tmp_path / "est.csv", tmp_path / "est.png"
    code = _estimate(log, (out), "--frame", "tool0", "--plot", str(png))
    assert code == 0
    header, table = _read_table(out)
    names = robot("ur5").dof_names
    assert header == [
        "t",
        *(f"external_effort.{n}" for n in names),
        "force.x",
        "force.y",
        "force.z",
        "torque.x",
        "torque.y",
        "torque.z",
        *(f"observable.{axis}" for axis in ("fx", "fy", "fz", "mx", "my", "mz")),
        "singular",
        "sigma_min",
    ]
    assert table.shape == (400, 21)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    captured = capsys.readouterr()
    assert "estimate written to" in captured.out
    assert "\r" not in captured.err  # no progress bar: stderr is not a terminal here
    assert sorted(p.name for p in tmp_path.iterdir()) == ["est.csv", "est.png", "log.csv"]  # no temporary left


@pytest.mark.slow
def test_estimate_npz_from_ros1_and_ros2_bags(tmp_path):
    """ROS 1 and ROS 2 bags of /joint_states give the same NPZ estimate."""
    trajectory = pushed_ur5()
    ur5 = robot("ur5")
    rows = slice(0, 200)
    messages = messages_from(
        trajectory.t[rows], ur5.dof_names, trajectory.q[rows], trajectory.v[rows], trajectory.tau[rows], 10**18
    )
    results = []
    for name, version in (("log.bag", 1), ("log2", 2)):
        bag = write_bag(tmp_path / name, messages, version=version)
        out = tmp_path / f"{name}.npz"
        assert _estimate(bag, out) == 0
        with np.load(out) as archive:
            assert list(archive["joint_names"]) == list(ur5.dof_names)
            results.append(archive["external_effort"])
    np.testing.assert_array_equal(results[0], results[1])


@pytest.mark.parametrize("observer", ["ndob", "momentum"])
def test_bandwidth_gives_observer_gains_gain(tmp_path, capsys, observer):
    """--bandwidth HZ runs the observer with observer_gain's gain, printed with its unit.

    The CSV equals the run with --gain of that value, bit for bit.
    """
    path = _ur5_csv(tmp_path / "log.csv", rows=slice(0, 80))
    option = f"--observer={observer}"
    assert (
        main(["estimate", str(path), "--robot", "ur5", option, "--bandwidth", "10", "-o", str(tmp_path / "b.csv")]) == 0
    )
    printed = capsys.readouterr().out
    setting = observer_gain(robot("ur5"), observer, 10.0, 1e-3)
    assert str(setting) in printed and ("N m s/rad" if observer == "ndob" else "1/s") in printed
    assert _estimate(path, tmp_path / "g.csv", option, gain=repr(setting.gain)) == 0
    assert "given" in capsys.readouterr().out
    np.testing.assert_array_equal(_read_table(tmp_path / "b.csv")[1], _read_table(tmp_path / "g.csv")[1])


def _ros_messages(path):
    """Every message of the ROS output per topic as (record time, message), read with rosbags itself."""
    out: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([path]) as reader:
        for connection, timestamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append((timestamp, reader.deserialize(raw, connection.msgtype)))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", ["est.mcap", "est.bag", "est_ros2"])
def test_estimate_to_ros_output_lines_up_with_the_bag(tmp_path, name):
    """-o .mcap / .bag / a directory writes the estimate for ROS tools, on the recording's clock.

    /external_effort, /external_wrench (frame_id = the frame) and the damped flags; the efforts equal the NPZ
    output bit for bit (and the CSV's to its 10 digits), the wrench rotated back by the tool's orientation at
    each sample (Pinocchio's oMf of the logged position) equals the NPZ's world-aligned one to round-off, and
    each stamp is the input bag's first stamp + round(1e9 t), so the output lines up with the recording.
    """
    trajectory, ur5, start = pushed_ur5(), robot("ur5"), 1_765_600_000_123_456_789
    rows = slice(0, 150)
    bag = write_bag(
        tmp_path / "in.bag",
        messages_from(
            trajectory.t[rows], ur5.dof_names, trajectory.q[rows], trajectory.v[rows], trajectory.tau[rows], start
        ),
        version=1,
    )
    for out in (tmp_path / name, tmp_path / "est.npz", tmp_path / "est.csv"):
        assert _estimate(bag, out, "--frame", "tool0") == 0
    topics = _ros_messages(tmp_path / name)
    assert set(topics) == {"/external_effort", "/external_wrench", "/external_wrench_singular"}
    with np.load(tmp_path / "est.npz") as archive:
        npz = {key: archive[key] for key in archive.files}
    assert int(npz["start_ns"]) == start
    stamps = [start + round(float(t) * 1e9) for t in npz["t"]]
    for messages in topics.values():
        assert [record for record, _ in messages] == stamps
    efforts = np.array([m.effort for _, m in topics["/external_effort"]])
    np.testing.assert_array_equal(efforts, npz["external_effort"])
    assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in topics["/external_effort"]] == stamps
    wrenches = [m.wrench for _, m in topics["/external_wrench"]]
    forces = np.array([[w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z] for w in wrenches])
    data, tool = ur5.model.createData(), ur5.model.getFrameId("tool0")
    for k, q in enumerate(trajectory.q[rows]):  # the messages are in tool0's axes: back to the world's
        pin.forwardKinematics(ur5.model, data, q)
        rotation = pin.updateFramePlacement(ur5.model, data, tool).rotation
        forces[k] = np.concatenate([rotation @ forces[k, :3], rotation @ forces[k, 3:]])
    world = np.hstack([npz["force"], npz["torque"]])
    np.testing.assert_allclose(forces, world, rtol=0, atol=1e-12 * max(1.0, np.abs(world).max()))
    assert {m.header.frame_id for _, m in topics["/external_wrench"]} == {"tool0"}
    flags = [bool(m.data) for _, m in topics["/external_wrench_singular"]]
    assert flags == npz["singular"].tolist()
    header, table = _read_table(tmp_path / "est.csv")
    np.testing.assert_allclose(table[:, 1:7], efforts, rtol=1e-9, atol=1e-12)  # CSV: %.10g
    assert table[:, header.index("singular")].tolist() == [float(f) for f in flags]


def _bad_inputs(tmp_path):
    """(name, argv tail, message part) for each bad input; each writes its own log."""
    trajectory = pushed_ur5()
    ur5 = robot("ur5")
    t, q, v, tau = trajectory.t[:50], trajectory.q[:50], trajectory.v[:50], trajectory.tau[:50]
    cases = []
    nan = q.copy()
    nan[20, 2] = np.nan
    cases.append(
        (
            "nan",
            joint_state_csv(tmp_path / "nan.csv", t, ur5.dof_names, nan, v, tau),
            "line 22: column 'position.elbow_joint' is nan",
        )
    )
    back = t.copy()
    back[30] = back[10]
    cases.append(
        ("time", joint_state_csv(tmp_path / "time.csv", back, ur5.dof_names, q, v, tau), "line 32: time goes back")
    )
    names = [*ur5.dof_names[:5], "gripper"]
    cases.append(
        ("unknown", joint_state_csv(tmp_path / "unknown.csv", t, names, q, v, tau), "for joint 'wrist_3_joint' of ur5")
    )
    more = [*ur5.dof_names, "gripper"]
    wide = np.hstack([q, q[:, :1]])
    cases.append(
        (
            "extra",
            joint_state_csv(tmp_path / "extra.csv", t, more, wide, None, wide),
            "joint 'gripper' is not a joint of ur5",
        )
    )
    cases.append(
        (
            "other robot",
            joint_state_csv(tmp_path / "slider.csv", t, ["slider"], q[:, :1], v[:, :1], tau[:, :1]),
            "is not a log of ur5",
        )
    )
    np.savez(tmp_path / "neither.npz", position=q, torque=tau)
    cases.append(("neither schema", tmp_path / "neither.npz", "neither.npz has no array 't'"))
    np.savez(tmp_path / "foreign.npz", x=q)
    cases.append(("not a log", tmp_path / "foreign.npz", "is not a joint log: it has ['x']; an NPZ log has (named:"))
    np.savez(tmp_path / "no_time.npz", q=q, v=v, tau=tau)
    np.savez(tmp_path / "whole.npz", t=t, position=q, velocity=v, effort=tau, joint_names=np.array(ur5.dof_names))
    for label, compression in (("stored", zipfile.ZIP_STORED), ("compressed", zipfile.ZIP_DEFLATED)):
        cut = tmp_path / f"cut_{label}.npz"
        with zipfile.ZipFile(tmp_path / "whole.npz") as archive, zipfile.ZipFile(cut, "w", compression) as out:
            for member in archive.namelist():  # effort.npy 8 bytes short of what its header promises
                out.writestr(member, archive.read(member)[: -8 if member == "effort.npy" else None])
        cases.append((f"cut {label}", cut, "effort.npy is truncated: its header promises"))
    cases.append(("no time", tmp_path / "no_time.npz", "has q and tau but no time"))
    cases.append(("missing file", tmp_path / "absent.csv", "log file not found"))
    text = tmp_path / "log.txt"
    text.write_text("t\n0\n")
    cases.append(("format", text, "unknown log format '.txt'"))
    bag = write_bag(tmp_path / "bag.bag", messages_from(t, ur5.dof_names, q, v, tau, 10**18), version=1)
    cases.append(("topic", bag, "has no topic /arm/joint_states"))
    return cases


def test_each_bad_input_fails_cleanly(tmp_path, capsys):
    """Every bad input: exit code 2, one line on stderr naming the problem, no traceback, no output file."""
    for name, log, message in _bad_inputs(tmp_path):
        out = tmp_path / "out" / f"{name}.csv"
        out.parent.mkdir(exist_ok=True)
        options = ["--topic", "/arm/joint_states"] if name == "topic" else []
        assert _estimate(log, out, *options) == 2, name
        err = capsys.readouterr().err.strip()
        errors = [line for line in err.splitlines() if line.startswith("nldob estimate: error: ")]
        assert len(errors) == 1 and message in errors[0], (name, err)
        assert "Traceback" not in err, (name, err)
        assert list(out.parent.iterdir()) == [], name  # neither the output nor a temporary file


def test_ignore_extra_joints_flag(tmp_path):
    """--ignore-extra-joints accepts a CSV with a gripper column."""
    trajectory = pushed_ur5()
    ur5 = robot("ur5")
    q = np.hstack([trajectory.q[:50], np.zeros((50, 1))])
    log = joint_state_csv(tmp_path / "g.csv", trajectory.t[:50], [*ur5.dof_names, "gripper"], q, None, q)
    assert _estimate(log, (tmp_path / "o.npz"), "--ignore-extra-joints") == 0


def test_bad_output_and_frame_leave_nothing(tmp_path, capsys):
    """A bad output extension, a missing output directory or an unknown frame fail with one line and no file."""
    log = _ur5_csv(tmp_path / "log.csv", rows=slice(0, 30))
    assert _estimate(log, (tmp_path / "o.txt")) == 2
    assert "extension must be .csv or .npz" in capsys.readouterr().err
    assert _estimate(log, tmp_path / "o.csv", "--plot", str(tmp_path / "p.xyz")) == 2
    assert "cannot plot to" in capsys.readouterr().err
    assert _estimate(log, (tmp_path / "no" / "o.csv")) == 2
    assert "the folder" in (err := capsys.readouterr().err) and "does not exist" in err and "/." not in err
    assert _estimate(log, tmp_path / "o.csv", "--frame", "hand", "--plot", str(tmp_path / "p.png")) == 2
    assert "ur5 has no frame 'hand'" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv"]


def test_identify_friction_then_estimate_with_it(tmp_path, capsys):
    """identify-friction writes a YAML that estimate --friction accepts; with it a contact-free log reads ~0."""
    trajectory, effort = ur5_with_friction()
    log = _ur5_csv(tmp_path / "free.csv", rows=slice(None), effort=effort, trajectory=trajectory)
    yaml_path = tmp_path / "friction.yaml"
    assert main(["identify-friction", str(log), "--robot", "ur5", "-o", str(yaml_path)]) == 0
    assert "R^2" in capsys.readouterr().out
    assert load_friction(yaml_path).joint_names == robot("ur5").dof_names
    out = tmp_path / "est.npz"
    assert _estimate(log, (out), "--friction", str(yaml_path)) == 0
    with np.load(out) as archive:
        settled = archive["t"] > 0.3
        # identified (not true) friction: the test_friction tolerances (5 % of b |v| <= 0.05 N m) plus the
        # Coulomb transients of test_estimation (< 0.05 N m RMS)
        assert np.sqrt(np.mean(archive["external_effort"][settled] ** 2)) < 0.1


def test_identify_friction_errors(tmp_path, capsys):
    """A bad friction file for estimate, and a log without motion for identify-friction, fail in one line."""
    log = _ur5_csv(tmp_path / "log.csv", rows=slice(0, 60))
    bad = tmp_path / "f.yaml"
    bad.write_text("joints:\n  elbow_joint: {viscous: -2, coulomb: 0}\n")
    assert _estimate(log, (tmp_path / "o.csv"), "--friction", str(bad)) == 2
    assert "joints.elbow_joint.viscous is -2" in capsys.readouterr().err
    still = write_csv(
        tmp_path / "still.csv",
        ["t", "position.slider", "effort.slider"],
        np.column_stack([np.arange(2000) * 1e-3, np.zeros(2000), np.zeros(2000)]),  # 2 s: longer than the edges
    )
    assert main(["identify-friction", str(still), "--robot", "slider", "-o", str(tmp_path / "s.yaml")]) == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if "error:" in line]
    assert len(errors) == 1 and "no joint of slider moved enough" in errors[0] and "Traceback" not in err
    assert not (tmp_path / "s.yaml").exists() and not (tmp_path / "o.csv").exists()


@pytest.mark.parametrize(
    ("flag", "options"),
    [("--observer=momentum", {"observer": "momentum"}), ("--discretization=exact", {"discretization": "exact"})],
)
def test_observer_options(tmp_path, flag, options):
    """--observer and --discretization reach the library: the CSV holds estimate_log's numbers with those options."""
    path = _ur5_csv(tmp_path / "log.csv", rows=slice(0, 50))
    assert _estimate(path, tmp_path / "o.csv", flag, gain="60") == 0
    _, table = _read_table(tmp_path / "o.csv")
    expected = estimate_log(read_log(path, robot("ur5")), robot("ur5"), 60.0, **options)
    np.testing.assert_allclose(table[:, 1:], expected.external_effort, rtol=1e-9, atol=1e-12)  # CSV: 10 digits
    default = estimate_log(read_log(path, robot("ur5")), robot("ur5"), 60.0)
    assert np.abs(default.external_effort - expected.external_effort).max() > 1e-6  # the option changes the numbers


@pytest.mark.slow
def test_three_joint_arm_near_its_singularity(tmp_path, capsys):
    """The issue's case: a few N m of joint torque read as hundreds of N at the tool, and nldob says so.

    A hand-written 3-joint arm whose friction its URDF lacks, swung through its stretched pose with nothing
    touching it (examples/singular_wrench.py). The summary says what the peak force is (a damped value, or how
    much joint torque is amplified there), over the observable force axes only (fz never is, on a planar arm;
    fx and fy where sigma_i >= TORQUE_NOISE / FORCE_NOISE = 0.02, so the peak reads at most 50 N per N m);
    the 'singular' column flags the samples where sigma_min < 0.01.
    """
    spec = importlib.util.spec_from_file_location("singular_wrench", EXAMPLES / "singular_wrench.py")
    assert spec is not None and spec.loader is not None
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    assert example.main(tmp_path) == 0
    out = capsys.readouterr().out
    header, table = _read_table(tmp_path / "arm_estimate.csv")
    column = {name: table[:, k] for k, name in enumerate(header)}
    effort = np.column_stack([column[f"external_effort.{joint}"] for joint in ("shoulder", "elbow", "wrist")])
    seen = np.column_stack([column[f"observable.f{axis}"] for axis in "xyz"]) == 1.0
    assert not seen[:, 2].any() and seen[:, :2].any()  # fz is no joint's; fx, fy where well conditioned
    force = np.where(seen, np.abs(np.column_stack([column[f"force.{axis}"] for axis in "xyz"])), 0.0).max(axis=1)
    peak = int(np.argmax(force))
    assert force[peak] > 30 * np.abs(effort).max()  # over a hundred N from a few N m: amplified, not measured
    np.testing.assert_array_equal(column["singular"], column["sigma_min"] < 0.01)
    assert 0 < column["singular"].sum() < len(force)
    line = next(text for text in out.splitlines() if "peak |force component| at tool:" in text)
    if column["singular"][peak]:
        assert "a DAMPED value, not a measured force" in line
    else:
        match = re.search(r"reads as up to ([\d.]+) N there", line)
        assert match is not None, line
        reads = float(match.group(1))
        assert reads == pytest.approx(1 / column["sigma_min"][peak], rel=1e-2) and 30 < reads <= 50
    assert f"{int(column['singular'].sum())} of {len(force)} samples damped near a singularity" in out
    assert (tmp_path / "arm.png").read_bytes()[:4] == b"\x89PNG"


def test_tare_option_prints_what_it_subtracted(tmp_path, capsys):
    """--tare auto prints the interval and the offsets subtracted, and writes the library's tared estimate.

    A malformed --tare is refused by the parser (exit 2) with the reason, and nothing is written.
    """
    ur5 = robot("ur5")
    t = 1e-3 * np.arange(1500)
    q = np.tile(np.array([0.1, -1.2, 1.4, -1.6, -1.5, 0.3]), (len(t), 1))
    effort = np.tile(ur5.gravity(q[0]) + 0.25, (len(t), 1))  # 0.25 N m of torque-sensor bias on every joint
    path = joint_state_csv(tmp_path / "still.csv", t, ur5.dof_names, q, np.zeros_like(q), effort)
    assert _estimate(path, tmp_path / "tared.csv", "--tare", "auto") == 0
    printed = capsys.readouterr().out
    assert "tare over t = " in printed and "found still" in printed and "shoulder_lift_joint -0.25" in printed
    expected = estimate_log(read_log(path, ur5), ur5, 300.0, tare="auto").external_effort
    np.testing.assert_allclose(
        _read_table(tmp_path / "tared.csv")[1][:, 1:], expected, rtol=1e-9, atol=1e-12
    )  # 10 digits
    with pytest.raises(SystemExit) as exit_info:
        _estimate(path, tmp_path / "bad.csv", "--tare", "3:1")
    assert exit_info.value.code == 2 and "T0 < T1" in capsys.readouterr().err
    assert not (tmp_path / "bad.csv").exists()


def test_velocity_option_and_the_readers_scheme(tmp_path, capsys):
    """A log without velocity columns gets the central-difference torque timing; --velocity overrides it.

    The output equals the library's estimate with the scheme given, and differs from the default's.
    """
    ur5 = robot("ur5")
    trajectory = pushed_ur5()
    path = joint_state_csv(
        tmp_path / "no_v.csv", trajectory.t[:300], ur5.dof_names, trajectory.q[:300], None, trajectory.tau[:300]
    )
    log = read_log(path, ur5)
    default = estimate_log(log, ur5, 300.0)
    assert any("velocity central_difference" in note for note in default.notes)
    assert _estimate(path, tmp_path / "sampled.csv", "--velocity", "sampled") == 0
    expected = estimate_log(log, ur5, 300.0, velocity="sampled").external_effort
    np.testing.assert_allclose(_read_table(tmp_path / "sampled.csv")[1][:, 1:], expected, rtol=1e-9, atol=1e-12)
    assert not np.allclose(expected, default.external_effort, rtol=0, atol=1e-6)  # the timing matters


@pytest.mark.parametrize("alias", ["same", "symlink", "hardlink"])
def test_no_command_writes_over_its_input(tmp_path, capsys, alias):
    """Estimate -o onto the log (or a link to it) and identify-friction -o onto the URDF exit 2; nothing changes."""
    log = _ur5_csv(tmp_path / "log.csv", rows=slice(0, 50))
    urdf = tmp_path / "ur5.urdf"
    urdf.write_text(Path(robot("ur5").source).read_text())
    targets = {}
    for source in (log, urdf):
        target = source if alias == "same" else source.with_name(f"alias_{source.name}")
        if alias == "symlink":
            target.symlink_to(source)
        elif alias == "hardlink":
            os.link(source, target)
        targets[source] = target
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert _estimate(log, targets[log]) == 2
    assert "refusing to write" in capsys.readouterr().err
    assert main(["estimate", str(log), "--robot", str(urdf), "--gain", "300", "-o", str(targets[log])]) == 2
    assert main(["identify-friction", str(log), "--robot", str(urdf), "-o", str(targets[urdf])]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all("it is the input" in line for line in err)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


@pytest.mark.slow
def test_estimate_force_only_recovers_a_planar_push(tmp_path, capsys):
    """--wrench force on the 3-joint planar arm gives back an 8 N push in its plane, moments zero, fz unobservable.

    The arm rests at a bent posture and is pushed at its tool by a constant 8 N in the plane: its motors hold
    gravity minus J_v^T f (computed here by central differences of the tool's position, not by Pinocchio's
    Jacobian). After 0.3 s, 19 time constants of the observer's slowest direction (10 Hz: 16 ms), the
    estimate is the push to 1e-6 N (the start-up transient decays as exp(-19) ~ 6e-9 of 8 N).
    """
    arm = nldob.load_robot(EXAMPLES / "three_joint_arm.urdf")
    q = np.array([0.3, 0.8, -0.5])
    force = 8.0 * np.array([np.cos(1.1), np.sin(1.1), 0.0])
    data, tool = arm.model.createData(), arm.model.getFrameId("tool")

    def position(config):
        pin.framesForwardKinematics(arm.model, data, config)
        return data.oMf[tool].translation.copy()

    push = np.array([force @ (position(q + 1e-6 * e) - position(q - 1e-6 * e)) / 2e-6 for e in np.eye(3)])
    t = np.arange(500) * 1e-3
    effort = np.tile(arm.gravity(q) - push, (len(t), 1))
    log = joint_state_csv(
        tmp_path / "arm.csv", t, arm.dof_names, np.tile(q, (len(t), 1)), np.zeros((len(t), 3)), effort
    )
    out = tmp_path / "est.csv"
    argv = ["estimate", str(log), "--robot", str(EXAMPLES / "three_joint_arm.urdf"), "--bandwidth", "10"]
    assert main([*argv, "--frame", "tool", "--wrench", "force", "-o", str(out)]) == 0
    header, table = _read_table(out)
    column = {name: table[:, k] for k, name in enumerate(header)}
    late = t > 0.3
    estimated = np.column_stack([column[f"force.{axis}"] for axis in "xyz"])[late]
    np.testing.assert_allclose(estimated, np.tile(force, (late.sum(), 1)), atol=1e-6)
    assert all((column[f"torque.{axis}"] == 0.0).all() for axis in "xyz")
    assert (column["observable.fz"] == 0).all() and (column["observable.fx"] == 1).all()
    assert "peak |force component| at tool: 7.13 N" in capsys.readouterr().out  # fy = 8 sin 1.1
