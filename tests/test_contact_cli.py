"""``nldob events`` end to end on CSV files: the same events as the library, the documented columns, clean errors."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import _contact_logs as logs
import numpy as np
import pytest
from _logs import joint_state_csv

from nldob.apps.cli import main
from nldob.contact import ContactDetector
from nldob.friction import FrictionModel, friction_yaml
from nldob.identification.urdf import write_urdf
from nldob.io import read_log
from nldob.robots import load_robot


def _csv(path: Path, log) -> Path:
    return joint_state_csv(path, log.t, log.joint_names, log.position, log.velocity, log.effort)


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("events")
    free = [_csv(folder / f"free{i}.csv", log) for i, log in enumerate(logs.free_logs())]
    pushed, _, _ = logs.pushed_log("wrist_2_link", 1)
    return {"free0": free[0], "free1": free[1], "pushed": _csv(folder / "pushed.csv", pushed), "folder": folder}


def _events(files: dict[str, Path], out: Path, *options: str) -> int:
    arguments = [
        "events",
        str(files["pushed"]),
        "--robot",
        "ur5",
        "--calibrate",
        str(files["free0"]),
        str(files["free1"]),
    ]
    return main([*arguments, "--bandwidth", "10", "--false-alarm-rate", "1", *options, "-o", str(out)])


@pytest.mark.slow
def test_events_csv_matches_the_library_and_plots(files: dict[str, Path], tmp_path: Path, capsys) -> None:
    """The CSV has one row per event of ContactDetector.events with the documented columns; the PNG is written.

    The command reads the files back (CSV round trip at 17 significant digits) and the model's friction is
    the plain URDF's, so the library is run here on the same files with the same robot.
    """
    out, png = tmp_path / "events.csv", tmp_path / "events.png"
    assert _events(files, out, "--plot", str(png)) == 0
    with out.open() as handle:
        rows = list(csv.DictReader(handle))
    import nldob

    robot = nldob.load_robot("ur5")
    detector = ContactDetector.calibrate(robot, [files["free0"], files["free1"]], bandwidth=10.0, false_alarm_rate=1.0)
    expected = detector.events(files["pushed"])
    assert len(rows) == len(expected) >= 1
    for row, event in zip(rows, expected):
        assert (row["kind"], row["link"]) == (event.kind, event.link)
        assert float(row["start"]) == pytest.approx(event.start, abs=1e-9)
        assert float(row["peak_force"]) == pytest.approx(event.peak_force, rel=1e-8)
        assert np.allclose([float(row[f"force.{a}"]) for a in "xyz"], event.force, rtol=1e-8, atol=1e-8)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    printed = capsys.readouterr().out
    assert "event(s) in" in printed and "events written to" in printed and "wrist_2_joint" in printed


@pytest.mark.slow
def test_events_json(files: dict[str, Path], tmp_path: Path) -> None:
    """With -o .json the events are a JSON list with force and point arrays."""
    import json

    out = tmp_path / "events.json"
    assert _events(files, out, "--no-geometry") == 0
    data = json.loads(out.read_text())
    assert isinstance(data, list) and len(data[0]["force"]) == 3
    assert data[0]["localization"] in ("line", "none")


@pytest.mark.slow
@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--false-alarm-rate", "0"], "false-alarm rate"),
        (["--release", "1.5"], "release"),
        (["--min-duration", "-1"], "min_duration"),
        (["--plot", "x.nope"], "cannot plot"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(files: dict[str, Path], tmp_path: Path, capsys, options, message) -> None:
    """A bad setting or output gives one 'nldob events: error:' line, exit code 2 and no output file."""
    out = tmp_path / "events.csv"
    assert _events(files, out, *options) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("nldob events: error:") and message in err[0]
    assert not out.exists()


def test_bad_output_extension_and_missing_log(files: dict[str, Path], tmp_path: Path, capsys) -> None:
    """An output that is neither .csv nor .json, or a missing calibration log, fail in one line with code 2."""
    assert _events(files, tmp_path / "events.txt") == 2
    assert "must be .csv or .json" in capsys.readouterr().err
    code = main(
        [
            "events",
            str(files["pushed"]),
            "--robot",
            "ur5",
            "--calibrate",
            str(tmp_path / "nothing.csv"),
            "--gain",
            "300",
            "-o",
            str(tmp_path / "e.csv"),
        ]
    )
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nothing.csv" in err[0]


@pytest.mark.slow
def test_events_bandwidth_direction_sets_the_gain(files: dict[str, Path], tmp_path: Path, capsys) -> None:
    """`--bandwidth-direction fastest` calibrates with gain_for_bandwidth's fastest-direction gain (printed).

    The fastest direction's gain is smaller than the slowest's by lambda_min / lambda_max of D(q) (on the UR5
    about a hundredth), so the printed gain tells them apart; momentum (no direction) refuses the option.
    200 Hz (the later --bandwidth wins) keeps the heavy directions fast enough to settle within the logs.
    """
    import nldob

    out = tmp_path / "events.json"
    assert _events(files, out, "--no-geometry", "--bandwidth", "200", "--bandwidth-direction", "fastest") == 0
    ur5 = nldob.load_robot("ur5")
    fastest = nldob.gain_for_bandwidth(ur5, 200.0, direction="fastest").gain
    slowest = nldob.gain_for_bandwidth(ur5, 200.0).gain
    assert fastest < slowest / 2
    assert f"ndob observer: gain {fastest:.4g} N m s/rad" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        _events(files, out, "--observer", "momentum", "--bandwidth-direction", "fastest")
    assert "--bandwidth-direction is a parameter of ndob" in capsys.readouterr().err


@pytest.mark.slow
def test_save_calibration_writes_the_detector_that_found_the_events(files: dict[str, Path], tmp_path: Path, capsys):
    """--save-calibration writes the calibrated detector: loaded back, it finds the events the command wrote."""
    import json

    import nldob
    from nldob.contact.saved import load_calibration

    out, saved = tmp_path / "events.json", tmp_path / "detector.json"
    assert _events(files, out, "--save-calibration", str(saved)) == 0
    assert f"calibration written to {saved}" in capsys.readouterr().out
    robot = nldob.load_robot("ur5")
    detector = load_calibration(saved, robot, geometry=True)
    found = detector.events(nldob.read_log(files["pushed"], robot))
    written = json.loads(out.read_text())
    written = written["events"] if isinstance(written, dict) else written
    assert [(e["kind"], e["link"], e["detected"]) for e in written] == [(e.kind, e.link, e.detected) for e in found]


def _friction_logs(files: dict[str, Path], folder: Path, friction) -> dict[str, Path]:
    """The logs of ``files`` with ``friction``'s torque F(v) = b v + f_c sgn(v) + o added to the effort."""
    out = {"folder": folder}
    for key in ("free0", "free1", "pushed"):
        log = read_log(files[key], load_robot("ur5"))
        added = friction.viscous * log.velocity + friction.coulomb * np.sign(log.velocity) + friction.offset
        out[key] = _csv(folder / files[key].name, dataclasses.replace(log, effort=log.effort + added))
    return out


def _thresholds(printed: str) -> np.ndarray:
    """The thresholds table ``nldob events`` prints, (nv, 3): a, b, c per joint."""
    lines = printed.split("thresholds T = ")[1].splitlines()[2:8]
    return np.array([[float(word) for word in line.split()[1:]] for line in lines])


@pytest.mark.slow
def test_events_friction_yaml_removes_the_friction_it_describes(files: dict[str, Path], tmp_path: Path, capsys):
    """--friction with a YAML as identify writes it: logs with that friction added give the plain logs' events.

    A viscous friction (0.3-1 N m s/rad) and an offset (up to 1 N m) per joint are added to every
    log's effort. With --friction the model carries them and the offsets come off the effort, so the
    residuals are the plain logs' up to the observer's discretization (it evaluates the friction at the
    mid-step velocity: 3.6e-3 N m at most here, against thresholds of 0.2-1.6 N m): the same event, and
    thresholds in the same proportions to 3 % (their common calibrated scale, extrapolated from a count of
    tail events, may move by a few %). Without --friction the friction left in the residual changes each
    joint's threshold by its own amount: the proportions change by more than 10 % (2.2 here). No Coulomb
    term: added sample by sample, its sign law differs from the mid-step one by up to 2 f_c at each of the
    noisy zero crossings, a property of the observer, not of --friction.
    """
    names = load_robot("ur5").dof_names
    rng = np.random.default_rng(7)
    friction = FrictionModel(
        joint_names=names,
        viscous=rng.uniform(0.3, 1.0, 6),
        coulomb=np.zeros(6),
        offset=rng.uniform(-1.0, 1.0, 6),
        r2=np.full(6, np.nan),
        rms=np.full(6, np.nan),
        samples=(0,) * 6,
        robot="ur5",
    )
    yaml = tmp_path / "friction.yaml"
    yaml.write_text(friction_yaml(friction, yaml))
    with_friction = _friction_logs(files, tmp_path, friction)
    plain, applied = tmp_path / "plain.json", tmp_path / "applied.json"
    assert _events(files, plain) == 0
    expected = _thresholds(capsys.readouterr().out)
    assert _events(with_friction, applied, "--friction", str(yaml)) == 0
    used = _thresholds(capsys.readouterr().out)
    ratio = used[:, 0] / expected[:, 0]  # the calibration's common scale moves with its tail count
    assert np.ptp(ratio) < 0.03 and abs(ratio.mean() - 1.0) < 0.05, ratio
    assert _events(with_friction, tmp_path / "ignored.json") == 0
    ignored = _thresholds(capsys.readouterr().out)[:, 0] / expected[:, 0]
    assert np.ptp(ignored) > 0.1, ignored
    ours, theirs = json.loads(plain.read_text()), json.loads(applied.read_text())
    assert len(ours) == len(theirs) >= 1
    for event, other in zip(ours, theirs, strict=True):
        assert (event["kind"], event["link"]) == (other["kind"], other["link"])
        assert other["start"] == pytest.approx(event["start"], abs=0.01)
        assert other["peak_force"] == pytest.approx(event["peak_force"], rel=0.05)


@pytest.mark.slow
def test_events_finds_the_meshes_of_a_urdf_written_elsewhere(files: dict[str, Path], tmp_path: Path, capsys):
    """The UR5 written by the URDF writer into another folder: events load its meshes and match the source's.

    example-robot-data's package:// paths do not resolve from a temporary folder; the writer makes them
    absolute, so the contact geometry loads (no warning) and the events, localized on the surfaces, are
    those of --robot ur5.
    """
    folder = tmp_path / "elsewhere"
    folder.mkdir()
    urdf = write_urdf(folder / "ur5.urdf", load_robot("ur5"))
    source, written = tmp_path / "source.json", tmp_path / "written.json"
    assert _events(files, source) == 0
    capsys.readouterr()
    arguments = ["events", str(files["pushed"]), "--robot", str(urdf), "--calibrate", str(files["free0"])]
    arguments += [str(files["free1"]), "--bandwidth", "10", "--false-alarm-rate", "1", "-o", str(written)]
    assert main(arguments) == 0
    assert "not loaded" not in capsys.readouterr().err
    ours, theirs = json.loads(source.read_text()), json.loads(written.read_text())
    assert len(ours) == len(theirs) >= 1
    for event, other in zip(ours, theirs, strict=True):
        assert event["link"] == other["link"]
        assert event["point"] is not None
        np.testing.assert_allclose(other["point"], event["point"], rtol=0, atol=1e-9)
