"""Every long command shows its progress on a terminal (standard error), in its unit, and is silent otherwise.

The estimate runs for real on a 4,000-sample log; the reports (validate, paper, compare, bench) and the batch
are replaced by stand-ins that report their stages as the real ones do (their own tests run them): this
checks the commands' wiring, the unit and the silence under ``--quiet`` and off a terminal.
"""

import io
import re
import sys
from types import SimpleNamespace

import numpy as np
import pytest

import nldob
from nldob.apps import bench
from nldob.apps import compare as compare_command
from nldob.apps.cli import main
from nldob.apps.progress_bar import ProgressBar, progress_rows
from nldob.apps.validation import report as validation_report
from nldob.io import JointLog


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _stages(progress, names):
    for done, name in enumerate(names):
        progress(name, done, len(names))
    progress("done", len(names), len(names))


@pytest.fixture
def stand_ins(monkeypatch, tmp_path):
    """The long work replaced by functions that report their stages (or logs) like the real ones."""
    from nldob.apps.paper import experiments
    from nldob.apps.paper import report as paper_report

    def write_report(out, quick, progress):
        _stages(progress, validation_report.VALIDATION_STAGES)
        return out / "validation.md"

    def run_all(parameters, resolution, progress):
        for message in ("transparency: springs", "stability: nonlinear searches", "friction: sweep"):
            progress(message)

    def write(results, out, command, seconds):
        out.mkdir(parents=True, exist_ok=True)
        (out / "report.json").write_text('{"a": 1}\n')
        return [out / "report.json"]

    def estimate_many(*args, progress, **kwargs):
        for done in range(1, 4):
            progress(done, 3)
        return SimpleNamespace(exit_code=0, path=tmp_path / "summary.csv")

    import nldob.batch

    monkeypatch.setattr(validation_report, "write_report", write_report)
    monkeypatch.setattr(experiments, "run_all", run_all)
    monkeypatch.setattr(paper_report, "write", write)
    monkeypatch.setattr(bench, "run", lambda progress, **kwargs: _stages(progress, ["ur5", "panda"]) or "tables")
    monkeypatch.setattr(compare_command, "compare", lambda bw, quick, progress: _stages(progress, ["ndob"]) or {})
    monkeypatch.setattr(compare_command, "table", lambda result: "table\n")
    monkeypatch.setattr(compare_command, "figure", lambda result, path: path)
    monkeypatch.setattr(nldob.batch, "estimate_many", estimate_many)


def _commands(tmp_path):
    return {
        "validate": (["validate", "--out-dir", str(tmp_path / "v"), "--quick"], "stages", "validate: gain study"),
        "paper": (["paper", "--out-dir", str(tmp_path / "p"), "--quick"], "stages", "paper: friction: sweep"),
        "bench": (["bench", "--quick"], "stages", "bench: panda"),
        "compare": (["compare", "--out-dir", str(tmp_path / "c")], "stages", "compare: ndob"),
        "batch": (["batch", "x.csv", "--robot", "slider", "--gain", "3", "--out-dir", str(tmp_path)], "logs", "batch"),
    }


@pytest.mark.parametrize("command", ["validate", "paper", "bench", "compare", "batch"])
def test_long_commands_show_progress_on_a_terminal_only(stand_ins, tmp_path, monkeypatch, capsys, command):
    """On a terminal each long command draws a bar counting its unit; nothing with --quiet or off a terminal."""
    argv, unit, label = _commands(tmp_path)[command]
    quiet = _shows_progress(argv, unit, label, monkeypatch, capsys, known_total=command != "paper")
    assert quiet == ""


def _shows_progress(argv, unit, label, monkeypatch, capsys, known_total=True):
    """Run ``argv`` off a terminal, on one and with --quiet; check the bar; what --quiet left on stderr."""
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "\r" not in captured.err and unit not in captured.err  # capsys: not a terminal
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert main(argv) == 0
    drawn = terminal.getvalue()
    assert label in drawn and f" {unit}" in drawn and drawn.count("\r") >= 2, drawn
    if known_total:  # the count and the time left
        assert re.search(r"(\d+)/\1 \[[\d:]+<[\d:]+", drawn), drawn
    assert unit not in capsys.readouterr().out  # the bar is on standard error only
    quiet = _Terminal()
    monkeypatch.setattr(sys, "stderr", quiet)
    assert main([*argv, "--quiet"]) == 0
    return quiet.getvalue()


def test_paper_prints_json_only_when_asked(stand_ins, tmp_path, capsys):
    """`paper --quick` writes human lines on standard output; with --json standard output is the JSON alone."""
    assert main(["paper", "--out-dir", str(tmp_path / "p"), "--quick"]) == 0
    out = capsys.readouterr().out
    assert "paper report written to" in out and '"a"' not in out
    assert main(["paper", "--out-dir", str(tmp_path / "p"), "--quick", "--json"]) == 0
    captured = capsys.readouterr()
    assert captured.out == '{"a": 1}\n' and "paper report written to" in captured.err


def test_estimate_bar_moves_through_the_log(tmp_path, monkeypatch, capsys):
    """A 4,000-sample log advances the estimate bar in steps (not 0 then 100 %), counted in samples."""
    t = 1e-3 * np.arange(4001)  # the samples matter here, not the motion: a sine, its speed, an effort that
    position, velocity = (0.01 * np.column_stack([f(t)]).astype(np.float64) for f in (np.sin, np.cos))
    effort = 0.1 * velocity  # is not a dead channel (which would be warned of, under --quiet too)
    log = JointLog(t.astype(np.float64), position, velocity, effort, ("slider",))
    nldob.write_log(tmp_path / "log.npz", log)
    calls = []
    original = ProgressBar.__call__

    def recorded(bar, done, total):
        calls.append((done, total))
        original(bar, done, total)

    monkeypatch.setattr(ProgressBar, "__call__", recorded)
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    argv = ["estimate", str(tmp_path / "log.npz"), "--robot", "slider", "--gain", "3", "-o", str(tmp_path / "o.csv")]
    assert main(argv) == 0
    assert len(calls) >= 10 and calls[-1] == (4001, 4001)  # tqdm redraws at most every 0.1 s of these
    assert re.search(r"estimate: 100%\|#+\| 4.00k/4.00k \[.* samples/s\]", terminal.getvalue())
    quiet = _Terminal()
    monkeypatch.setattr(sys, "stderr", quiet)
    assert main([*argv, "--quiet"]) == 0
    assert quiet.getvalue() == ""


@pytest.mark.parametrize(("samples", "rows"), [(10, 256), (4000, 256), (100_000, 1000), (10**8, 1 << 14)])
def test_progress_rows(samples, rows):
    """About 100 steps a log, at least 256 rows a chunk and at most the reader's chunk."""
    assert progress_rows(samples) == rows


@pytest.fixture(scope="module")
def slider_logs(tmp_path_factory):
    """Two contact-free logs of the slider (sine motion, viscous and Coulomb friction, noise): 20 s at 100 Hz."""
    root = tmp_path_factory.mktemp("slider")
    rng = np.random.default_rng(0)
    t = 1e-2 * np.arange(2001, dtype=np.float64)
    for k in range(2):
        position, velocity = 0.06 * np.sin(3 * t)[:, None], 0.18 * np.cos(3 * t)[:, None]  # within its limits
        effort = 0.5 * velocity + 0.1 * np.sign(velocity) + rng.normal(0, 0.01, velocity.shape)
        nldob.write_log(root / f"log{k}.npz", JointLog(t, position, velocity, effort, ("slider",)))
    return root


def _fitting_commands(logs, out):
    first, second = str(logs / "log0.npz"), str(logs / "log1.npz")
    return {
        "identify-friction": (["identify-friction", first, "--robot", "slider", "-o", str(out / "f.yaml")], "stages"),
        "identify": (["identify", first, second, "--robot", "slider", "-o", str(out / "i.urdf")], "stages"),
        "excitation": (
            ["excitation", "--robot", "slider", "--duration", "10", "--iterations", "3", "-o", str(out / "x.csv")],
            "iterations",
        ),
        "events": (
            [
                *("events", first, "--robot", "slider", "--calibrate", second, "--bandwidth", "10"),
                *("--no-geometry", "--false-alarm-rate", "10", "-o", str(out / "e.csv")),
            ],
            "stages",
        ),
    }


@pytest.mark.slow
@pytest.mark.parametrize("command", ["identify-friction", "identify", "excitation", "events"])
def test_fitting_commands_show_progress_on_a_terminal_only(slider_logs, tmp_path, monkeypatch, capsys, command):
    """identify, identify-friction, excitation and events draw a bar with the count and time left on a terminal.

    They count their stages (read each log, fit, write; events also calibrate and search) or, for the
    excitation, the optimizer's steps (the random draws and its iterations); nothing with --quiet or when
    standard error is not a terminal. Before, all four were silent however long they took.
    """
    argv, unit = _fitting_commands(slider_logs, tmp_path)[command]
    quiet = _shows_progress(argv, unit, f"{command}:", monkeypatch, capsys)
    assert "\r" not in quiet and unit not in quiet  # the logs' notes may remain


def test_excitation_reports_every_step_and_ends_at_all_done():
    """optimize_excitation reports a rising count ending at (total, total), the total being draws + iterations."""
    from nldob.identification.excitation import DRAWS, optimize_excitation

    calls = []
    optimize_excitation(nldob.load_robot("slider"), 10.0, iterations=2, progress=lambda d, n: calls.append((d, n)))
    total = DRAWS + 2
    assert calls[-1] == (total, total) and all(n == total for _, n in calls)
    assert [d for d, _ in calls] == sorted(d for d, _ in calls) and calls[DRAWS - 1] == (DRAWS, total)


def test_calibration_reports_its_steps_in_their_units(slider_logs):
    """ContactDetector.calibrate reports residuals in samples, then threshold fits, then the scale, each rising.

    The residuals' count ends at the samples of every calibration log together (2 x 2001), the fits' at one
    per joint for the shape and per part held against the others, the scale at 1 of 1; no count falls back.
    """
    from nldob.contact.calibration import calibration_pieces
    from nldob.contact.detector import ContactDetector

    slider = nldob.load_robot("slider")
    logs = [nldob.read_log(slider_logs / f"log{k}.npz", slider) for k in range(2)]
    calls = []
    detector = ContactDetector.calibrate(
        slider, logs, bandwidth=10.0, false_alarm_rate=10.0, geometry=False, progress=lambda *c: calls.append(c)
    )
    steps = list(dict.fromkeys(step for step, _, _ in calls))
    assert steps == ["residuals", "threshold fits", "false-alarm scale"]
    for step in steps:
        counts = [(done, total) for name, done, total in calls if name == step]
        assert len({total for _, total in counts}) == 1 and counts[-1][0] == counts[-1][1]
        assert [done for done, _ in counts] == sorted(done for done, _ in counts)
    assert calls[[c[0] for c in calls].index("threshold fits") - 1] == ("residuals", 4002, 4002)
    assert len([c for c in calls if c[0] == "residuals"]) > 2  # within each log, not only at its end
    pieces = calibration_pieces([len(log.t) for log in logs], detector.settle_samples)
    assert ("threshold fits", 1 + len(pieces), 1 + len(pieces)) in calls


@pytest.mark.slow
def test_events_shows_the_calibrate_stages_steps(slider_logs, tmp_path, monkeypatch):
    """On a terminal, events' bar names the calibrate stage's step and its count (residuals in samples, fits).

    Before, the bar stood at 'calibrate' for the whole stage (7.8 s on a 30,000-sample log).
    """
    argv, _ = _fitting_commands(slider_logs, tmp_path)["events"]
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert main(argv) == 0
    drawn = terminal.getvalue()
    assert "events: calibrate: residuals 2.00k/2.00k" in drawn, drawn
    assert re.search(r"events: calibrate: threshold fits (\d+)/\1", drawn), drawn
    assert "events: calibrate: false-alarm scale" in drawn and "events: find the events" in drawn, drawn
