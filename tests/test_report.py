"""The validation report: files written, numbers consistent, MuJoCo optional; the CLI wiring."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest
from _figures import readability_problems
from matplotlib.figure import Figure

from nldob.apps import cli
from nldob.apps.validation import report, studies

TINY = studies.StudyConfig(duration=0.5, bandwidths_hz=(5.0, 50.0), gain_bandwidths_hz=(1.0, 100.0))


def _saved_figures(monkeypatch) -> list[Figure]:
    """The figures saved from now on (Figure.savefig still writes them), in order."""
    figures: list[Figure] = []
    save = Figure.savefig

    def recording(self, *args, **kwargs):
        figures.append(self)
        return save(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", recording)
    return figures


@pytest.mark.slow
def test_report_files(tmp_path, monkeypatch):
    """validation.md, validation.json and the three study PNGs are written; the JSON holds the tables' numbers.

    Each figure can be read (a y label and tick labels on every panel, no legend over a panel or over data).
    """
    pytest.importorskip("mujoco", reason="the MuJoCo section needs the 'validate' extra")
    figures = _saved_figures(monkeypatch)
    path = report.write_report(
        tmp_path, quick=True, config=TINY, mujoco_names=("double_pendulum_continuous",), contact=False
    )
    assert len(figures) == 3
    assert {problem for figure in figures for problem in readability_problems(figure)} == set()
    names = {p.name for p in tmp_path.iterdir()}
    # the MuJoCo figure shows the UR5, which this short run leaves out
    assert names == {"validation.md", "validation.json", "noise_tradeoff.png", "model_error.png", "gain_choice.png"}
    data = json.loads((tmp_path / "validation.json").read_text())
    runs = data["mujoco"]["scenarios"]["double_pendulum_continuous"]["runs"]
    text = path.read_text()
    assert len(runs) == 4 and f"{100 * runs[0]['vs_ideal']:.3g} %" in text
    assert "## Sensor noise" in text and "## Model error" in text and "## Gain choice" in text
    assert f"**{report.quick_caveat(TINY)}**" in text  # a quick report says what its numbers are not good for
    assert "a 0.5 s study run over 2 bandwidths" in report.quick_caveat(TINY)


@pytest.mark.slow
def test_report_without_mujoco(tmp_path, monkeypatch):
    """Without MuJoCo the report is still written, with the reason the cross-check was skipped."""

    def missing() -> None:
        raise ImportError("no mujoco here")

    monkeypatch.setattr("nldob.apps.validation.mujoco_robot.import_mujoco", missing)
    text = report.write_report(tmp_path, config=TINY).read_text()
    assert "Skipped: no mujoco here" in text
    assert "quick mode" not in text
    assert json.loads((tmp_path / "validation.json").read_text())["mujoco"] is None


def test_cli_validate(tmp_path, monkeypatch, capsys):
    """`nldob validate --out-dir DIR --quick` calls the report writer with those arguments and exits 0."""
    calls = []

    def write_report(out, quick, progress):
        calls.append((out, quick))
        return out / "validation.md"

    monkeypatch.setattr(report, "write_report", write_report)
    assert cli.main(["validate", "--out-dir", str(tmp_path), "--quick"]) == 0
    assert calls == [(tmp_path, True)]
    assert "validation report written" in capsys.readouterr().out


@pytest.mark.slow
def test_mujoco_figure_shows_the_ideal_and_the_joint_names(tmp_path, monkeypatch):
    """The UR5 figure names the joints and shows the ideal responses, which coincide with the estimates.

    Each ideal is drawn as markers over its estimate and their difference in panels of its own; the figure
    can be read (labels, tick labels, legend clear of the panels).
    """
    figures = _saved_figures(monkeypatch)
    t = np.linspace(0.0, 0.6, 601)
    samples: dict[str, Any] = {"t": t, "truth": np.sin(np.outer(t, np.arange(1.0, 7.0)))}
    samples["joint_names"] = [f"joint_{k}" for k in range(6)]
    for kind, lag in (("ndob", 0.01), ("momentum", 0.02)):
        samples[f"{kind}_ideal"] = np.sin(np.outer(t - lag, np.arange(1.0, 7.0)))
        samples[kind] = samples[f"{kind}_ideal"] * 1.005
    report._mujoco_figure(samples, 10.0, tmp_path / "mujoco_ur5.png")
    (figure,) = figures
    assert readability_problems(figure) == []
    assert [ax.get_title() for ax in figure.axes[:2]] == ["joint_1", "joint_2"]
    ideal = [line for line in figure.axes[0].get_lines() if "ideal" in str(line.get_label())]
    assert len(ideal) == 2 and all(line.get_marker() in ("o", "s") for line in ideal)
    difference = np.asarray(figure.axes[2].get_lines()[0].get_ydata(), dtype=float)
    np.testing.assert_allclose(difference, samples["ndob"][:, 1] - samples["ndob_ideal"][:, 1])
