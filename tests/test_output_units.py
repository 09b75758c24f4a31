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
