"""Units in every table nldob writes: the CSV's leading comment, the NPZ's ``units`` array, Parquet field metadata.

The estimates are estimate_log's on a slider (a prismatic joint: N) and a UR5 (revolute: N m) with a frame,
so the effort's unit follows the joint and the wrench's columns carry theirs.
"""

import csv
import io

import numpy as np
import pytest
from _logs import pushed_slider_log, read_estimate_csv
from _robots import robot

import nldob
from nldob.estimation import estimate_log, write_estimate
from nldob.streaming import stream_estimate


def _ur5_estimate():
    ur5 = robot("ur5")
    run = nldob.simulate(
        ur5, lambda t, q, v: ur5.gravity(q), lambda t: np.full(6, 0.5), ur5.neutral(), np.zeros(6), 0.05
    )
    return estimate_log(run.to_log(ur5), ur5, 100.0, frame="tool0")


def test_csv_leading_comment_names_each_columns_unit(tmp_path):
    """The first line is '# units: t [s], external_effort.J [N m], force.x [N], ..., sigma_min [m]', one per column."""
    estimate = _ur5_estimate()
    write_estimate(tmp_path / "e.csv", estimate)
    first, header = (tmp_path / "e.csv").read_text().splitlines()[:2]
    assert first.startswith("# units: ")
    named = dict(item.rsplit(" [", 1) for item in first.removeprefix("# units: ").split(", "))
    assert list(named) == header.split(",")
    assert named["t"] == "s]" and named["force.x"] == "N]" and named["torque.z"] == "N m]"
    assert named["sigma_min"] == "m]" and named["singular"] == "1]"
    assert {named[f"external_effort.{j}"] for j in robot("ur5").dof_names} == {"N m]"}


def test_the_csv_reads_back_skipping_its_comment(tmp_path):
    """Numpy (comments='#'), the csv module after the comment, and pandas.read_csv(comment='#') read the table."""
    estimate = _ur5_estimate()
    write_estimate(tmp_path / "e.csv", estimate)
    header, table = read_estimate_csv(tmp_path / "e.csv")
    np.testing.assert_allclose(table[:, 1:7], estimate.external_effort, rtol=1e-9, atol=1e-12)
    text = (tmp_path / "e.csv").read_text()
    rows = list(csv.reader(line for line in io.StringIO(text) if not line.startswith("#")))
    assert rows[0] == header and len(rows) == len(estimate.t) + 1
    pandas = pytest.importorskip("pandas")
    frame = pandas.read_csv(tmp_path / "e.csv", comment="#")
    assert list(frame.columns) == header
    np.testing.assert_allclose(frame["t"].to_numpy(), estimate.t, rtol=1e-9)


def test_nldobs_csv_reader_skips_a_units_comment(tmp_path):
    """A log CSV with the same leading '# units:' line reads as without it (nldob.read_log skips comments)."""
    slider = robot("slider")
    plain = tmp_path / "log.csv"
    nldob.write_log(plain, nldob.read_log(pushed_slider_log(tmp_path / "log.npz", 0.1), slider))
    commented = tmp_path / "commented.csv"
    commented.write_text(
        "# units: t [s], position.slider [m], velocity.slider [m/s], effort.slider [N]\n" + plain.read_text()
    )
    a, b = nldob.read_log(plain, slider), nldob.read_log(commented, slider)
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.effort, b.effort)


def test_streamed_and_in_memory_csv_are_the_same_text(tmp_path):
    """The streamed CSV (nldob estimate's default) carries the same units line as write_estimate's (slider: N)."""
    slider = robot("slider")
    log = pushed_slider_log(tmp_path / "log.npz", 0.2)
    stream_estimate(log, tmp_path / "s.csv", slider, 3.0)
    write_estimate(tmp_path / "m.csv", estimate_log(nldob.read_log(log, slider), slider, 3.0))
    assert (tmp_path / "s.csv").read_text() == (tmp_path / "m.csv").read_text()
    assert (tmp_path / "s.csv").read_text().startswith("# units: t [s], external_effort.slider [N]\n")


def test_npz_units_array(tmp_path):
    """The NPZ holds 'units', 'name [unit]' for each column of the CSV layout."""
    estimate = _ur5_estimate()
    write_estimate(tmp_path / "e.npz", estimate)
    with np.load(tmp_path / "e.npz") as archive:
        units = list(archive["units"])
    assert units[0] == "t [s]" and units[1].endswith(" [N m]") and units[-1] == "sigma_min [m]"
    assert len(units) == 1 + 6 + 14  # t, the joints, the wrench's 6 axes, 6 observable flags, singular, sigma_min


def test_parquet_field_metadata(tmp_path):
    """Each Parquet field's metadata holds its unit (b'unit')."""
    pq = pytest.importorskip("pyarrow.parquet")
    slider = robot("slider")
    log = pushed_slider_log(tmp_path / "log.npz", 0.2)
    stream_estimate(log, tmp_path / "e.parquet", slider, 3.0)
    schema = pq.read_schema(tmp_path / "e.parquet")
    assert {name: schema.field(name).metadata[b"unit"] for name in schema.names} == {
        "t": b"s",
        "external_effort.slider": b"N",
    }


@pytest.mark.parametrize("name", ["slider", "ur5"])
def test_write_log_csv_states_each_columns_unit_and_reads_back(tmp_path, name):
    """write_log with the robot's effort units starts the CSV with '# units:' (slider: m, m/s, N; UR5: rad, rad/s, N m).

    The log reads back equal through nldob.read_log, and through the csv module skipping '#' lines (what
    pandas.read_csv(comment='#') does), the header first. Without effort units no comment is written.
    """
    from nldob.units import effort_units

    model = robot(name)
    run = nldob.simulate(
        model, lambda t, q, v: model.gravity(q), lambda t: np.zeros(model.nv), model.neutral(), np.zeros(model.nv), 0.02
    )
    log = run.to_log(model)
    nldob.write_log(tmp_path / "log.csv", log, effort_units=effort_units(model))
    text = (tmp_path / "log.csv").read_text()
    first = text.splitlines()[0]
    named = dict(item.rsplit(" [", 1) for item in first.removeprefix("# units: ").split(", "))
    rows = list(csv.reader(line for line in io.StringIO(text) if not line.startswith("#")))
    assert first.startswith("# units: ") and list(named) == rows[0] and len(rows) == len(log.t) + 1
    turns = name == "ur5"
    for joint in model.dof_names:
        assert named[f"position.{joint}"] == ("rad]" if turns else "m]")
        assert named[f"velocity.{joint}"] == ("rad/s]" if turns else "m/s]")
        assert named[f"effort.{joint}"] == ("N m]" if turns else "N]")
    assert named["t"] == "s]"
    np.testing.assert_allclose(np.array(rows[1:], dtype=float)[:, 0], log.t, rtol=1e-9)
    back = nldob.read_log(tmp_path / "log.csv", model)
    np.testing.assert_allclose(back.position, log.position, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(back.effort, log.effort, rtol=1e-9, atol=1e-12)
    nldob.write_log(tmp_path / "plain.csv", log)
    assert (tmp_path / "plain.csv").read_text() == text.split("\n", 1)[1]


def test_write_log_refuses_effort_units_that_do_not_fit(tmp_path):
    """Effort units of another length or an unknown unit are refused in one line; nothing is written."""
    from nldob.exceptions import InvalidParameterError

    model = robot("slider")
    log = nldob.simulate(model, lambda t, q, v: np.zeros(1), lambda t: np.zeros(1), model.neutral(), np.zeros(1), 0.01)
    for units in (("N", "N"), ("kg",)):
        with pytest.raises(InvalidParameterError, match="effort_units must be one of"):
            nldob.write_log(tmp_path / "log.csv", log.to_log(model), effort_units=units)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["slider", "ur5"])
def test_write_log_npz_holds_the_units_and_reads_back(tmp_path, name):
    """write_log's NPZ holds 'units', the CSV comment's items ('t [s]', 'position.J [rad]', ...), and reads back.

    The items are compared with the CSV's '# units:' line written from the same log (one rule for both), the
    log reads back bit for bit through nldob.read_log, and without effort units no 'units' array is written.
    """
    from nldob.units import effort_units

    model = robot(name)
    run = nldob.simulate(
        model, lambda t, q, v: model.gravity(q), lambda t: np.zeros(model.nv), model.neutral(), np.zeros(model.nv), 0.02
    )
    log = run.to_log(model)
    nldob.write_log(tmp_path / "log.npz", log, effort_units=effort_units(model))
    nldob.write_log(tmp_path / "log.csv", log, effort_units=effort_units(model))
    with np.load(tmp_path / "log.npz") as archive:
        assert archive["units"].dtype.kind == "U"
        units = list(archive["units"])
    first = (tmp_path / "log.csv").read_text().splitlines()[0]
    assert units == first.removeprefix("# units: ").split(", ")
    slides = name == "slider"
    assert f"velocity.{model.dof_names[0]} [{'m/s' if slides else 'rad/s'}]" in units
    back = nldob.read_log(tmp_path / "log.npz", model)
    for field in ("t", "position", "velocity", "effort"):
        np.testing.assert_array_equal(getattr(back, field), getattr(log, field))
    nldob.write_log(tmp_path / "plain.npz", log)
    with np.load(tmp_path / "plain.npz") as archive:
        assert "units" not in archive.files


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            lambda units: [u.replace("[rad/s]", "[m/s]") for u in units],
            "velocity.shoulder_pan_joint in 'm/s', not 'rad/s'",
        ),
        (lambda units: [u.replace("[N m]", "[kg]") for u in units], "effort.shoulder_pan_joint in 'kg'"),
        (lambda units: [u.replace("[s]", "[ms]") for u in units], "t in 'ms', not 's'"),
        (lambda units: units[:-1], "units must be 'name [unit]' for each column"),
        (lambda units: [u.split(" [")[0] for u in units], "units must be 'name [unit]' for each column"),
        (lambda units: np.arange(len(units)), "units must be a 1-D string array"),
    ],
)
def test_npz_units_that_contradict_the_log_are_refused(tmp_path, change, message):
    """A log NPZ whose 'units' contradict its columns is refused in one line.

    Not one 'name [unit]' per column, or units the reader does not read the numbers in (a turning joint's
    velocity in m/s, an effort in kg, t in ms): each is a LogFormatError naming the file.
    """
    from nldob.exceptions import LogFormatError
    from nldob.units import effort_units

    ur5 = robot("ur5")
    run = nldob.simulate(ur5, lambda t, q, v: ur5.gravity(q), lambda t: np.zeros(6), ur5.neutral(), np.zeros(6), 0.01)
    nldob.write_log(tmp_path / "log.npz", run.to_log(ur5), effort_units=effort_units(ur5))
    with np.load(tmp_path / "log.npz") as archive:
        arrays = {key: archive[key] for key in archive.files}
    arrays["units"] = np.asarray(change(list(arrays["units"])))
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(LogFormatError, match=r"bad\.npz") as error:
        nldob.read_log(tmp_path / "bad.npz", ur5)
    assert message in str(error.value) and "\n" not in str(error.value)
