"""``nldob events`` end to end on CSV files: the same events as the library, the documented columns, clean errors."""

from __future__ import annotations

import csv
from pathlib import Path

import _contact_logs as logs
import numpy as np
import pytest
from _logs import joint_state_csv

from nldob.apps.cli import main
from nldob.contact import ContactDetector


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
