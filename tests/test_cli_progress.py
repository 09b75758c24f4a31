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
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "\r" not in captured.err and unit not in captured.err  # capsys: not a terminal
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert main(argv) == 0
    drawn = terminal.getvalue()
    assert label in drawn and f" {unit}" in drawn and drawn.count("\r") >= 2, drawn
    if command != "paper":  # a known total: the count and the time left
        assert re.search(r"(\d+)/\1 \[[\d:]+<[\d:]+", drawn), drawn
    quiet = _Terminal()
    monkeypatch.setattr(sys, "stderr", quiet)
    assert main([*argv, "--quiet"]) == 0
    assert quiet.getvalue() == ""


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
    t = 1e-3 * np.arange(4001)  # the samples matter here, not the motion: a sine, its speed, no effort
    position, velocity = (0.01 * np.column_stack([f(t)]).astype(np.float64) for f in (np.sin, np.cos))
    log = JointLog(t.astype(np.float64), position, velocity, np.zeros((len(t), 1)), ("slider",))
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
