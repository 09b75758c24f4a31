"""Tests of nldob.plots: a figure is written, atomically, and can be read (labels, units, legend, shading)."""

from __future__ import annotations

import numpy as np
import pytest
from _figures import readability_problems
from _robots import robot

import nldob
from nldob.estimation import Estimate
from nldob.exceptions import DimensionError, InvalidParameterError, OutputFileError
from nldob.plots import estimate_figure, new_figure, plot_estimate, sample_runs, save_figure


@pytest.mark.slow
def test_writes_a_png_with_and_without_wrench(tmp_path):
    """The PNG exists and is a PNG, for joint-only and joint + wrench estimates; no temporary file is left."""
    t = np.linspace(0, 1, 50)
    effort = np.sin(t)[:, None] * np.arange(1.0, 7.0)
    for name, wrench in (("joints.png", None), ("wrench.png", np.cos(t)[:, None] * np.ones(6))):
        estimate = Estimate(t, effort, robot("ur5").dof_names, "tool0" if wrench is not None else None, wrench)
        path = plot_estimate(estimate, tmp_path / name, truth=effort, wrench_truth=wrench)
        assert path.read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["joints.png", "wrench.png"]


def test_unknown_image_format(tmp_path):
    """An extension matplotlib cannot write is refused before drawing, naming the formats it can."""
    estimate = Estimate(np.zeros(2), np.zeros((2, 6)), robot("ur5").dof_names)
    with pytest.raises(InvalidParameterError, match=r"cannot plot to .*plot\.xyz: use one of .*\.png"):
        plot_estimate(estimate, tmp_path / "plot.xyz")
    assert list(tmp_path.iterdir()) == []


def test_truth_of_the_wrong_shape(tmp_path):
    """A known torque or wrench without one row per sample (or of the wrong width) is refused, and nothing is drawn."""
    estimate = Estimate(np.zeros(3), np.zeros((3, 6)), robot("ur5").dof_names, "tool0", np.zeros((3, 6)))
    with pytest.raises(DimensionError, match=r"truth has 2 rows, expected 3"):
        plot_estimate(estimate, tmp_path / "p.png", truth=np.zeros((2, 6)))
    with pytest.raises(DimensionError, match=r"wrench_truth has shape \(3, 3\), expected \(N, 6\)"):
        plot_estimate(estimate, tmp_path / "p.png", wrench_truth=np.zeros((3, 3)))
    assert list(tmp_path.iterdir()) == []


def _panel(figure, label):
    return next(ax for ax in figure.axes if ax.get_visible() and ax.get_ylabel().startswith(label))


@pytest.mark.slow
def test_estimate_figure_is_readable():
    """The estimate figure can be read: names with units, tick labels, legend, known curves on top, shading.

    Joint panels name the joint and its unit (N m, N on the Panda's prismatic fingers), every panel has its
    tick labels, the legend covers no panel, the known curves are drawn after (over) the estimates, and the
    samples with a damped wrench are shaded in the wrench panels exactly over their time spans.
    """
    panda = nldob.load_robot("panda", remove_subtrees=["panda_rightfinger"])  # its left finger free: N
    n = 40
    t = np.arange(n, dtype=np.float64) * 0.01
    effort = np.sin(t)[:, None] * np.arange(1.0, panda.nv + 1.0)
    damped = np.zeros(n, dtype=bool)
    damped[5:9] = damped[20:21] = True
    estimate = Estimate(
        t,
        effort,
        panda.dof_names,
        "panda_hand_tcp",
        np.ones((n, 6)),
        singular=damped,
        sigma_min=np.full(n, 0.1),
        effort_units=("N m",) * 7 + ("N",),
    )
    figure = estimate_figure(estimate, truth=effort, wrench_truth=np.ones((n, 6)))
    assert readability_problems(figure) == []
    assert _panel(figure, "panda_joint1").get_ylabel() == "panda_joint1\n[N m]"
    assert _panel(figure, "panda_finger_joint1").get_ylabel() == "panda_finger_joint1\n[N]"
    joint = _panel(figure, "panda_joint3")
    assert [line.get_linestyle() for line in joint.get_lines()] == ["-", "--"]  # the known curve drawn last
    for label in ("force", "torque"):
        spans = [patch.get_x() for patch in _panel(figure, label).patches]
        assert spans == pytest.approx([t[5] - 0.005, t[20] - 0.005])  # half a step before each run
    legend_labels = [text.get_text() for text in figure.legends[0].get_texts()]
    assert "wrench damped (near singular)" in legend_labels and "known" in legend_labels


@pytest.mark.slow
def test_unobservable_samples_are_hatched_on_their_panel():
    """Samples with an unobservable force axis are hatched on the force panel only, over their time span.

    The moment axes are all observable here, so the torque panel has no hatching; the legend names it.
    """
    n = 20
    t = np.arange(n, dtype=np.float64) * 0.01
    observable = np.ones((n, 6), dtype=bool)
    observable[4:7, 2] = False  # fz unobservable on samples 4..6
    estimate = Estimate(
        t,
        np.zeros((n, 6)),
        robot("ur5").dof_names,
        "tool0",
        np.ones((n, 6)),
        singular=np.zeros(n, bool),
        sigma_min=np.full(n, 0.1),
        observable=observable,
    )
    figure = estimate_figure(estimate)
    hatched = [patch for patch in _panel(figure, "force").patches if patch.get_hatch()]
    assert [patch.get_x() for patch in hatched] == pytest.approx([t[4] - 0.005])
    assert not [patch for patch in _panel(figure, "torque").patches if patch.get_hatch()]
    legend_labels = [text.get_text() for text in figure.legends[0].get_texts()]
    assert "force not observable (columns observable.*)" in legend_labels


def test_sample_runs():
    """Runs of true samples as (first, last), including runs at both ends; none for an all-false mask."""
    assert sample_runs([True, True, False, True, False, False, True]) == [(0, 1), (3, 3), (6, 6)]
    assert sample_runs(np.zeros(5, dtype=bool)) == []


def test_figures_are_saved_through_the_output_checks(tmp_path):
    """save_figure (plot_estimate, the demo and the reports use it) refuses an input, a read-only file, no folder."""
    figure = new_figure()
    figure.add_subplot().plot([0, 1], [1, 0])
    source = tmp_path / "in.png"
    save_figure(figure, source, 50)
    before = source.read_bytes()
    for target, inputs, expected in (
        (source, [source], "it is the input"),
        (tmp_path / "missing" / "p.png", [], "does not exist"),
    ):
        with pytest.raises(OutputFileError, match=expected):
            save_figure(figure, target, 50, inputs)
    source.chmod(0o444)
    with pytest.raises(OutputFileError, match="read-only"):
        save_figure(figure, source, 50)
    assert source.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["in.png"]
