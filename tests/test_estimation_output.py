"""Tests of nldob.estimation.output: an estimate written as CSV or NPZ, read back with numpy; the summary."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _logs import read_estimate_csv
from _robots import robot

from nldob.estimation import Estimate, estimate_target, summary, write_estimate
from nldob.exceptions import InvalidParameterError


def _estimate(frame: bool = True) -> Estimate:
    t = np.arange(4, dtype=np.float64) * 0.01
    effort = np.arange(24, dtype=np.float64).reshape(4, 6) / 7
    if not frame:
        return Estimate(t, effort, robot("ur5").dof_names)
    wrench = -np.arange(24, dtype=np.float64).reshape(4, 6) / 3
    singular, sigma_min = np.array([False, True, False, False]), np.array([0.3, 0.004, 0.2, 0.1])
    observable = np.ones((4, 6), dtype=bool)
    observable[1, [2, 4]] = False  # the damped sample's weak directions
    return Estimate(
        t,
        effort,
        robot("ur5").dof_names,
        "tool0",
        wrench,
        singular=singular,
        sigma_min=sigma_min,
        observable=observable,
    )


def test_estimate_csv_columns(tmp_path):
    """The CSV has t, external_effort.J, force.x..z, torque.x..z, observable.fx..mz, singular, sigma_min.

    Numbers to 10 significant digits, flags as 0 / 1.
    """
    estimate = _estimate()
    assert estimate.wrench is not None and estimate.singular is not None and estimate.sigma_min is not None
    assert estimate.observable is not None
    write_estimate(tmp_path / "e.csv", estimate)
    header, *rows = (tmp_path / "e.csv").read_text().splitlines()  # a hand-made estimate: no units known
    names = robot("ur5").dof_names
    assert header.split(",") == [
        "t",
        *(f"external_effort.{n}" for n in names),
        *(f"{k}.{a}" for k in ("force", "torque") for a in "xyz"),
        *(f"observable.{a}" for a in ("fx", "fy", "fz", "mx", "my", "mz")),
        "singular",
        "sigma_min",
    ]
    table = np.array([[float(x) for x in row.split(",")] for row in rows])
    expected: list[np.ndarray] = [
        estimate.t,
        estimate.external_effort,
        estimate.wrench,
        estimate.observable,
        estimate.singular,
        estimate.sigma_min,
    ]
    np.testing.assert_allclose(table, np.column_stack(expected), rtol=1e-9)


def test_a_wrench_without_its_flags_is_refused(tmp_path):
    """A hand-made estimate with a wrench but no singular / sigma_min / observable is refused in one line."""
    without_flags = dataclasses.replace(_estimate(), singular=None, sigma_min=None)
    for estimate in (without_flags, dataclasses.replace(_estimate(), observable=None)):
        with pytest.raises(InvalidParameterError, match="needs its singular, sigma_min and observable"):
            write_estimate(tmp_path / "e.csv", estimate)
        assert list(tmp_path.iterdir()) == []  # nothing is written


def test_estimate_npz_arrays(tmp_path):
    """The NPZ has t, external_effort, joint_names, start_ns, force, torque and frame; without a frame, no wrench."""
    estimate = _estimate()
    assert estimate.wrench is not None
    write_estimate(tmp_path / "e.npz", estimate)
    with np.load(tmp_path / "e.npz") as archive:
        np.testing.assert_array_equal(archive["t"], estimate.t)
        np.testing.assert_array_equal(archive["external_effort"], estimate.external_effort)
        np.testing.assert_array_equal(archive["force"], estimate.wrench[:, :3])
        np.testing.assert_array_equal(archive["torque"], estimate.wrench[:, 3:])
        assert archive["observable"].dtype == bool
        np.testing.assert_array_equal(archive["observable"], estimate.observable)
        assert str(archive["frame"]) == "tool0" and list(archive["joint_names"]) == list(robot("ur5").dof_names)
    write_estimate(tmp_path / "plain.npz", _estimate(frame=False))
    with np.load(tmp_path / "plain.npz") as archive:
        assert sorted(archive.files) == ["external_effort", "joint_names", "start_ns", "t"]
        assert archive["start_ns"].dtype == np.int64 and int(archive["start_ns"]) == 0


def test_bad_extension_writes_nothing(tmp_path):
    """An extension other than .csv or .npz is refused, and no file (target or temporary) is created."""
    with pytest.raises(InvalidParameterError, match=r"extension must be \.csv or \.npz"):
        write_estimate(tmp_path / "e.txt", _estimate())
    assert list(tmp_path.iterdir()) == []


def test_singular_flags_and_sigma_min_are_written(tmp_path):
    """With the damped flags, the CSV gains 'singular' (0/1) and 'sigma_min' columns and the NPZ bool / float arrays."""
    flags, sigma = np.array([False, True, True, False]), np.array([0.2, 0.004, 0.009, 0.05])
    estimate = dataclasses.replace(_estimate(), singular=flags, sigma_min=sigma, start_ns=7)
    write_estimate(tmp_path / "e.csv", estimate)
    header, table = read_estimate_csv(tmp_path / "e.csv")
    assert header[-2:] == ["singular", "sigma_min"]
    np.testing.assert_array_equal(table[:, -2], flags.astype(float))
    np.testing.assert_allclose(table[:, -1], sigma, rtol=1e-9)
    write_estimate(tmp_path / "e.npz", estimate)
    with np.load(tmp_path / "e.npz") as archive:
        assert archive["singular"].dtype == bool and archive["singular"].tolist() == flags.tolist()
        np.testing.assert_array_equal(archive["sigma_min"], sigma)
        assert int(archive["start_ns"]) == 7


def test_bad_target_names_every_format(tmp_path):
    """A name that is neither a table nor a ROS output lists both; an existing ROS 2 directory is refused."""
    with pytest.raises(InvalidParameterError, match=r"\.csv or \.npz \(a table\), \.mcap or \.bag .* got '\.txt'"):
        estimate_target(tmp_path / "e.txt")
    assert estimate_target(tmp_path / "e.csv") == "table" and estimate_target(tmp_path / "e.mcap") == "ros"
    assert estimate_target(tmp_path / "bag_dir") == "ros"
    (tmp_path / "bag_dir").mkdir()
    with pytest.raises(InvalidParameterError, match="exists already"):
        estimate_target(tmp_path / "bag_dir")


def test_summary_says_a_damped_peak_is_damped():
    """A peak force at a damped sample is called a damped value; undamped peaks carry their amplification.

    With a damped peak the summary gives the peak where not damped and its 1/sigma_min; an undamped peak
    carries its own 1/sigma_min; when every sample is damped it says that no force can be read.
    """
    n = 5
    wrench = np.zeros((n, 6))
    wrench[:, 0] = [1.0, 2.0, 342.0, 40.0, 3.0]
    sigma = np.array([0.2, 0.1, 0.004, 0.0125, 0.3])
    base = dataclasses.replace(
        _estimate(),
        t=np.arange(n, dtype=np.float64) * 0.5,
        external_effort=np.ones((n, 6)),
        wrench=wrench,
        observable=None,  # not known: every sample counts
    )
    text = summary(dataclasses.replace(base, singular=sigma < 0.01, sigma_min=sigma, effort_units=("N m",) * 6))
    lines = text.splitlines()
    assert lines[1] == "  shoulder_pan_joint: 1 N m"
    assert "peak |force component| at tool0: 342 N at t = 1 s, a DAMPED value, not a measured force" in text
    assert (
        "1 of 5 samples damped near a singularity (column 'singular'); peak where not damped: 40 N at t = 1.5 s" in text
    )
    assert "1 N m of joint torque reads as up to 80 N there" in text  # 1 / 0.0125
    undamped = summary(dataclasses.replace(base, singular=np.zeros(n, bool), sigma_min=sigma))
    assert "342 N at t = 1 s (sigma_min 0.004: 1 N m of joint torque reads as up to 250 N there)" in undamped
    assert "damped" not in undamped
    everything = summary(dataclasses.replace(base, singular=np.ones(n, bool), sigma_min=sigma))
    assert "5 of 5 samples damped near a singularity (column 'singular'): every sample" in everything
    assert summary(dataclasses.replace(base, frame=None, wrench=None)).count("\n") == 6  # joints only


def test_summary_leaves_unobservable_samples_out_of_the_peak_force():
    """A large force along an unobservable axis is not quoted as the peak; the samples with one are counted.

    The 7.1 N along fz at t = 0.5 s (unobservable there) is left out, while that sample's observable fx of
    1.5 N still counts; the peak quoted is the 2 N observed one, and the summary says how many samples had an
    unobservable force axis; with no observable axis anywhere no peak force is given.
    """
    n = 4
    wrench = np.zeros((n, 6))
    wrench[:, 0] = [1.0, 1.5, 2.0, 0.5]
    wrench[1, 2] = 7.1
    observable = np.ones((n, 6), dtype=bool)
    observable[1, 2] = False
    base = dataclasses.replace(
        _estimate(),
        t=np.arange(n, dtype=np.float64) * 0.5,
        wrench=wrench,
        singular=np.zeros(n, bool),
        sigma_min=np.full(n, 0.2),
    )
    text = summary(dataclasses.replace(base, observable=observable))
    assert "1 of 4 samples have a force axis the joints do not observe at tool0" in text
    assert "peak |force component| at tool0: 2 N at t = 1 s" in text and "7.1" not in text
    nothing = summary(dataclasses.replace(base, observable=np.zeros((n, 6), dtype=bool)))
    assert "no sample's force at tool0 is observable: no peak force is reported" in nothing
    assert "peak |force component|" not in nothing
