"""ContactDetector end to end on simulated UR5 logs with model error and noise: calibration, events, live state."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import _contact_logs as logs
import numpy as np
import pytest
import scipy.stats

import nldob
from nldob.contact import ContactDetector, ContactEvent, write_events
from nldob.exceptions import InvalidParameterError, LogFormatError, LogWarning, NonFiniteError

RATE = 1.0  # false events per minute asked for


@pytest.fixture(scope="module")
def detector() -> ContactDetector:
    """Calibrated on two 15 s contact-free logs (500 Hz) at 10 Hz."""
    return ContactDetector.calibrate(
        logs.model(), logs.free_logs(), bandwidth=10.0, false_alarm_rate=RATE, geometry=logs.geometry()
    )


@pytest.mark.slow
def test_calibration_reports_positive_thresholds_and_how_it_scaled_them(detector: ContactDetector) -> None:
    """Every joint gets a positive offset; the rate fit says how the scale was chosen, for the rate asked."""
    assert (detector.thresholds.offset > 0).all()
    fit = detector.calibration
    assert fit is not None and fit.target_per_minute == RATE and fit.minutes == pytest.approx(30 / 60, rel=1e-2)
    assert fit.method in ("counted", "extrapolated") and fit.scale > 0
    assert "false events/min" in str(fit) and "shoulder_lift_joint" in detector.thresholds.table()


@pytest.mark.slow
def test_held_out_contact_free_log_stays_within_the_false_alarm_band(detector: ContactDetector) -> None:
    """A 10 s contact-free log of another motion has no more events than the Poisson 99.9 % bound at 1/min."""
    held_out, _ = logs.simulate(10.0, seed=7)
    found = detector.events(held_out)
    assert len(found) <= scipy.stats.poisson.ppf(0.999, RATE * 10 / 60)


PUSHES = [("wrist_3_link", 4), ("wrist_2_link", 1), ("wrist_1_link", 1), ("forearm_link", 0)]


@pytest.mark.slow
@pytest.mark.parametrize(("link", "seed"), PUSHES)
def test_push_on_a_link_is_detected_at_onset_and_isolated_to_it(
    detector: ContactDetector, link: str, seed: int
) -> None:
    """A 40 N push whose torque on the link's own joint is well above threshold is one event on that link.

    The push ramps up over 20 ms from t = 1 s: the event starts within 20 ms of the onset and is declared
    within the 10 ms minimum duration after its start; it ends after the push (held 0.3 s); the force is
    found within 30 % where the point is localized (noise and a payload error in the model).
    """
    log, truth, joint = logs.pushed_log(link, seed)
    own = np.abs(truth.d[:, joint - 1]).max()
    assert own > 2.0 * detector.thresholds.offset[joint - 1]  # the chosen pushes are isolable
    found = detector.events(log)
    assert len(found) == 1
    event = found[0]
    assert event.link == link
    assert 1.0 <= event.start <= 1.02
    assert event.detected - event.start == pytest.approx((detector.rules.min_samples - 1) * logs.DT, abs=1e-9)
    assert 1.3 <= event.end <= 1.5
    if event.localization == "surface":
        k = int(np.argmin(np.abs(log.t - event.peak_time)))
        assert np.linalg.norm(event.force) == pytest.approx(40.0 * _ramp(log.t[k]), rel=0.3)


def _ramp(t: float) -> float:
    rise = min(1.0, max(0.0, (t - 1.0) / 0.02), max(0.0, (1.3 - t) / 0.02))
    return float(0.5 - 0.5 * np.cos(np.pi * rise))


@pytest.mark.slow
def test_live_update_declares_the_same_events_at_the_same_samples(detector: ContactDetector) -> None:
    """update() sample by sample, given the log's time steps, is active exactly over each event's samples."""
    log, _, _ = logs.pushed_log("wrist_2_link", 1)
    found = detector.events(log)
    detector.reset()
    states = [
        detector.update(
            log.position[k], log.velocity[k], log.effort[k], dt=None if k == 0 else float(log.t[k] - log.t[k - 1])
        )
        for k in range(len(log))
    ]
    active = np.array([s.active for s in states])
    expected = np.zeros(len(log), dtype=bool)
    for event in found:
        expected[np.searchsorted(log.t, event.detected) : np.searchsorted(log.t, event.end) + 1] = True
    assert np.array_equal(active, expected)
    during = [s for s in states if s.active]
    assert {s.kind for s in during} <= {"contact", "collision"} and all(s.link is not None for s in during)
    assert during[-1].kind == found[0].kind
    assert states[0].flags.shape == (6,) and states[0].kind is None


@pytest.mark.slow
def test_events_written_as_csv_and_json(tmp_path: Path, detector: ContactDetector) -> None:
    """The CSV has the documented columns in order, empty point cells where not localized; JSON mirrors it."""
    event = ContactEvent(1.0, 1.5, "contact", "forearm_link", 1.2, 12.5, np.array([1.0, 2.0, 3.0]), None, 1.01)
    located = ContactEvent(
        2.0, 2.5, "collision", "wrist_3_link", 2.2, 40.0, np.zeros(3), np.array([0.1, 0.2, 0.3]), 2.01
    )
    write_events(tmp_path / "e.csv", [event, located])
    rows = list(csv.DictReader((tmp_path / "e.csv").open()))
    header = (tmp_path / "e.csv").read_text().splitlines()[0].split(",")
    assert header[:12] == [
        "start",
        "end",
        "kind",
        "link",
        "peak_time",
        "peak_force",
        "force.x",
        "force.y",
        "force.z",
        "point.x",
        "point.y",
        "point.z",
    ]
    assert rows[0]["point.x"] == "" and float(rows[1]["point.z"]) == 0.3 and rows[1]["kind"] == "collision"
    write_events(tmp_path / "e.json", [event, located])
    data = json.loads((tmp_path / "e.json").read_text())
    assert data[0]["point"] is None and data[1]["force"] == [0.0, 0.0, 0.0]
    with pytest.raises(InvalidParameterError, match=r"\.csv or \.json"):
        write_events(tmp_path / "e.txt", [event])


def test_bad_calibration_input_is_refused() -> None:
    """Both or neither of gain and bandwidth, no logs, a bad rate, or another robot's log: one clear error each."""
    robot, free = logs.model(), logs.free_logs()
    with pytest.raises(InvalidParameterError, match="either a bandwidth"):
        ContactDetector.calibrate(robot, free, gain=100.0, bandwidth=10.0)
    with pytest.raises(InvalidParameterError, match="either a bandwidth"):
        ContactDetector.calibrate(robot, free)
    with pytest.raises(InvalidParameterError, match="at least one"):
        ContactDetector.calibrate(robot, [], bandwidth=10.0)
    with pytest.raises(InvalidParameterError, match="false-alarm rate"):
        ContactDetector.calibrate(robot, free, bandwidth=10.0, false_alarm_rate=-1.0)
    with pytest.raises(InvalidParameterError, match="observer"):
        ContactDetector.calibrate(robot, free, bandwidth=10.0, observer="kalman")
    panda = nldob.load_robot("panda")
    with pytest.raises(LogFormatError):
        ContactDetector.calibrate(panda, free, bandwidth=10.0, geometry=False)


@pytest.mark.slow
def test_an_event_peaking_below_every_threshold_is_isolated_on_the_nearest_joint(detector: ContactDetector) -> None:
    """An event held on by its release rules whose largest residual falls where no ratio exceeds 1.

    The residual's peak (in thresholds at rest) sits at a sample whose motion-dependent threshold is ten times
    higher (ratio 0.6, above the release fraction, so the event goes on). That used to be an IndexError (no
    candidate link, as ``nldob events --false-alarm-rate 30`` found); it is isolated on the joint of the largest
    ratio (its ``joints``, those above their threshold at the peak, empty).
    """
    log = logs.free_logs(1)[0]
    offset = detector.thresholds.offset
    threshold = np.tile(offset, (len(log.t), 1))
    residual = np.zeros_like(threshold)
    start = detector.settle_samples + 100
    run = detector.rules.min_samples + 5
    residual[start : start + run, 1] = 1.5 * offset[1]
    threshold[start + run, 1] = 10.0 * offset[1]
    residual[start + run, 1] = 6.0 * offset[1]
    events = detector.events(log, (residual, threshold))
    assert len(events) == 1
    assert events[0].peak_time == log.t[start + run]
    assert np.isfinite(events[0].force).all() and np.isfinite(events[0].peak_force)
    assert events[0].joints == ()  # none above its threshold at the peak
    assert events[0].link in [detector.tree.links[j] for j in detector.tree.candidates(np.arange(6) == 1)]


@pytest.mark.parametrize("suffix", [".csv", ".json"])
@pytest.mark.parametrize(
    ("change", "column"),
    [
        ({"force": np.array([1.0, np.nan, 0.0])}, "force.y"),
        ({"point": np.array([0.1, 0.2, np.inf])}, "point.z"),
        ({"peak_force": np.inf}, "peak_force"),
        ({"fit_residual": np.nan}, "fit_residual"),
    ],
)
def test_events_with_a_non_finite_number_are_not_written(tmp_path: Path, suffix: str, change, column: str) -> None:
    """An event holding NaN or infinity is refused naming the event and the column; no file, no temporary.

    Before, the CSV held ``nan`` and the JSON ``NaN`` (which is not JSON).
    """
    good = ContactEvent(1.0, 1.5, "contact", "forearm_link", 1.2, 12.5, np.array([1.0, 2.0, 3.0]), None, 1.01)
    fields = {**good.__dict__, **change}
    bad = ContactEvent(**fields)
    with pytest.raises(NonFiniteError, match=rf"event 2 \(contact on forearm_link at 1\.2 s\) has {column} = "):
        write_events(tmp_path / f"e{suffix}", [good, bad])
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_contact_in_the_calibration_logs_is_said() -> None:
    """A pushed log among the calibration logs is warned of (13x the others' thresholds); free logs are not.

    Before, the push was counted as noise without a word: the thresholds rose until the push itself went
    unseen (0 events on it). Contact-free logs stay below their siblings' thresholds (peaks near 1, the
    warning needs 3), so the fixture's calibration is silent.
    """
    import warnings

    robot, free = logs.model(), logs.free_logs()
    pushed, _, _ = logs.pushed_log("wrist_2_link", 1)
    with pytest.warns(LogWarning, match=r"a calibration log holding \d+(\.\d+)? times the thresholds of the other"):
        ContactDetector.calibrate(robot, [pushed, free[0]], bandwidth=10.0, false_alarm_rate=RATE, geometry=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", LogWarning)
        ContactDetector.calibrate(robot, free, bandwidth=10.0, false_alarm_rate=RATE, geometry=False)


@pytest.mark.slow
@pytest.mark.parametrize(("link", "onset"), [("wrist_2_link", 5.0), ("upper_arm_link", 9.0)])
def test_a_contact_in_a_single_calibration_log_is_said_with_its_time_span(link: str, onset: float) -> None:
    """One pushed calibration log warns once, naming the log and a span that covers the push (0.3 s at onset).

    Before, a single calibration log was not checked at all: the 40 N push (5-19 times the thresholds of the
    rest of the log) was counted as noise without a word. The span's ends are where the held ratio is above
    3, so they lie within the push's 20 ms ramps of its onset and end.
    """
    import re
    import warnings

    pushed, _, _ = logs.pushed_log(link, 1, onset=onset, duration=10.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ContactDetector.calibrate(logs.model(), [pushed], bandwidth=10.0, false_alarm_rate=RATE, geometry=False)
    said = [str(w.message) for w in caught if issubclass(w.category, LogWarning)]
    assert len(said) == 1, said
    found = re.search(r"holding (\S+) times the thresholds of the rest of the log from t = (\S+) to (\S+) s:", said[0])
    assert said[0].startswith(f"{pushed.source}: ") and found, said[0]
    peak, start, end = (float(x) for x in found.groups())
    assert peak >= 3.0 and onset - 0.01 <= start <= onset + 0.05 and onset + 0.2 <= end <= onset + 0.33


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 3, 4])
def test_a_single_contact_free_calibration_log_is_not_warned_of(seed: int) -> None:
    """A contact-free calibration log, alone, raises no contact warning (no false alarm on several seeds).

    Its spans stay near the quantile of the spans apart from them (held peaks 0.84-1.03 on seeds 0-5 of
    this fixture), a third of the warning's level.
    """
    import warnings

    free, _ = logs.simulate(10.0, seed)
    with warnings.catch_warnings():
        warnings.simplefilter("error", LogWarning)
        ContactDetector.calibrate(logs.model(), [free], bandwidth=10.0, false_alarm_rate=RATE, geometry=False)


def test_contact_gain_takes_the_bandwidth_direction() -> None:
    """The detector's gain for a bandwidth is observer_gain's for the stated direction (one path for both).

    The slowest direction (default) is gain_for_bandwidth's default; fastest and neutral give theirs, and the
    momentum observer's K = 2 pi f is the same in every direction.
    """
    from nldob.contact.detector import contact_gain

    ur5 = nldob.load_robot("ur5")
    for direction in ("slowest", "fastest", "neutral"):
        expected = nldob.gain_for_bandwidth(ur5, 10.0, direction=direction).gain
        assert contact_gain(ur5, "ndob", None, 10.0, 1e-3, direction)[0] == pytest.approx(expected, rel=1e-12)
    assert contact_gain(ur5, "ndob", None, 10.0, 1e-3)[0] == pytest.approx(nldob.gain_for_bandwidth(ur5, 10.0).gain)
    momentum = contact_gain(ur5, "momentum", None, 10.0, 1e-3, "fastest")[0]
    assert momentum == pytest.approx(2 * np.pi * 10.0, rel=1e-12)


def test_events_list_their_candidates_and_point_status(tmp_path: Path) -> None:
    """The CSV keeps its columns and adds candidates (';'-joined), point_status and point_spread; JSON mirrors them."""
    open_event = ContactEvent(
        1.0,
        1.5,
        "contact",
        "panda_link6",
        1.2,
        30.0,
        np.array([0.0, 0.0, -30.0]),
        None,
        1.01,
        localization="none",
        candidates=("panda_link6", "panda_hand"),
        point_status="open",
        point_spread=0.13,
    )
    write_events(tmp_path / "e.csv", [open_event])
    header = (tmp_path / "e.csv").read_text().splitlines()[0].split(",")
    assert header[-7:] == [
        "detected",
        "joints",
        "fit_residual",
        "localization",
        "candidates",
        "point_status",
        "point_spread",
    ]
    row = next(csv.DictReader((tmp_path / "e.csv").open()))
    assert row["candidates"] == "panda_link6;panda_hand" and row["point_status"] == "open"
    assert float(row["point_spread"]) == 0.13 and row["point.x"] == ""
    write_events(tmp_path / "e.json", [open_event])
    data = json.loads((tmp_path / "e.json").read_text())[0]
    assert data["candidates"] == ["panda_link6", "panda_hand"] and data["point_status"] == "open"
    assert data["point_spread"] == 0.13
