"""A calibrated detector saved and loaded (nldob.contact.saved), and run live on /contact_events."""

from __future__ import annotations

import json

import _contact_logs as logs
import numpy as np
import pytest

from nldob.contact import ContactDetector
from nldob.contact.saved import FORMAT, calibration_dict, load_calibration, save_calibration
from nldob.contact.thresholds import Thresholds
from nldob.exceptions import LogFileNotFoundError, LogFormatError
from nldob.live import wire
from nldob.live.loop import EFFORT_TOPIC, EVENTS_TOPIC, LiveEstimator
from nldob.live.transport import InProcess


def _simple() -> ContactDetector:
    robot = logs.model()
    n = robot.nv
    thresholds = Thresholds(tuple(robot.dof_names), np.linspace(1.0, 2.0, n), np.full(n, 0.5), np.full(n, 0.1))
    return ContactDetector(robot, thresholds, 30.0, 2e-3, collision_force=60.0, geometry=False)


def test_saved_and_loaded_detector_is_the_same(tmp_path):
    """Saving and loading keeps the thresholds, observer, rules and calibration: the file's object is equal."""
    detector = _simple()
    path = save_calibration(tmp_path / "detector.json", detector)
    data = json.loads(path.read_text())
    assert (data["format"], data["version"]) == (FORMAT, 1) and list(data)[:2] == ["format", "version"]
    loaded = load_calibration(path, logs.model())
    assert calibration_dict(loaded) == calibration_dict(detector)
    assert loaded.rules == detector.rules and loaded.collision_force == 60.0
    assert np.array_equal(loaded.thresholds.offset, detector.thresholds.offset)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(version=2), "calibration version 2; this nldob reads 1"),
        (lambda d: d.update(format="other"), "not an nldob contact calibration"),
        (lambda d: d.update(joints=["a"] * 6), "calibrated for joints"),
        (lambda d: d.pop("gain"), "no 'gain' in the calibration"),
        (lambda d: d.update(gain="fast"), "gain is 'fast', expected int or float"),
        (lambda d: d.update(gain=-1.0), "gain"),
        (lambda d: d["thresholds"].pop("shoulder_pan_joint"), "thresholds need offset"),
    ],
)
def test_bad_calibration_files_are_refused_in_one_line(tmp_path, edit, message):
    """Another version, format, robot, a missing or mistyped field: a LogFormatError naming it."""
    data = calibration_dict(_simple())
    edit(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(LogFormatError, match=message) as raised:
        load_calibration(path, logs.model())
    assert "\n" not in str(raised.value)


def test_missing_or_non_json_file(tmp_path):
    """No file, or not JSON: the library's errors."""
    with pytest.raises(LogFileNotFoundError, match="calibration not found"):
        load_calibration(tmp_path / "none.json", logs.model())
    (tmp_path / "x.json").write_text("{")
    with pytest.raises(LogFormatError, match="not a JSON calibration"):
        load_calibration(tmp_path / "x.json", logs.model())


@pytest.mark.slow
def test_live_events_from_a_loaded_calibration_match_nldob_events(tmp_path):
    """A detector calibrated offline, saved and loaded, declares live the events `detector.events` finds.

    Each event is published when declared (at its `detected` time, end null) and when it ends, with its kind
    and link; live runs the detector's own update, which declares at the same samples (test_contact_detector).
    """
    robot = logs.model()
    calibrated = ContactDetector.calibrate(robot, logs.free_logs(), bandwidth=10.0, false_alarm_rate=1.0)
    loaded = load_calibration(save_calibration(tmp_path / "d.json", calibrated), robot)
    log, _, _ = logs.pushed_log("wrist_2_link", 1)
    found = calibrated.events(log)
    assert found
    transport = InProcess()
    estimator = LiveEstimator(
        robot,
        30.0,
        float(np.median(log.steps)),
        transport.publisher(EFFORT_TOPIC, wire.JOINT_STATE),
        detector=loaded,
        publish_events=transport.publisher(EVENTS_TOPIC, wire.STRING),
        report=lambda line: None,
    )
    encoder = wire.EffortEncoder(robot.dof_names)
    for k in range(len(log)):
        estimator.take(encoder.encode(round(log.t[k] * 1e9), log.position[k], log.velocity[k], log.effort[k]))
    events = [json.loads(wire.decode_string(payload)) for payload, _ in transport.taken(EVENTS_TOPIC)]
    declared = [e for e in events if e["phase"] == "declared"]
    ended = [e for e in events if e["phase"] == "ended"]
    assert len(declared) == len(ended) == len(found) and estimator.stats.events == len(found)
    for live, offline in zip(ended, found):
        assert live["detected"] == pytest.approx(offline.detected, abs=1e-9)
        assert live["end"] == pytest.approx(offline.end, abs=1e-9)
        assert (live["kind"], live["link"]) == (offline.kind, offline.link)
        assert set(live) >= set(offline.as_dict()) and live["point"] is None
    assert all(e["end"] is None for e in declared)
