"""The command line: the demo prints its table, gain and robots, and errors are one line with exit code 2."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from nldob.apps import demo
from nldob.apps.cli import main
from nldob.apps.validation.ideal import momentum_response


@pytest.mark.slow
def test_demo_prints_table_and_saves_plot(tmp_path, capsys):
    """`nldob demo` (the README's command) prints, per observer, errors that follow from a 30 Hz low-pass.

    Both observers are first-order low-passes of the push at f_c = 30 Hz, so:

    - lag: a first-order low-pass delays content at f by tau(f) = tau_0 / (1 + (f/f_c)^2), with
      tau_0 = 1/(2 pi f_c) = 5.31 ms: between 0.8 tau_0 (f = f_c/2, above the presses that carry the
      push's energy) and tau_0; the discrete residual stands for the step's midpoint, half a sample
      later, so the bounds are [0.8 tau_0, tau_0 + dt/2];
    - peak: the ideal low-pass's peak error on the known push (at the 80 ms tap), to within the
      half-sample discretization error dt/2 sup|d'|;
    - RMS: at most 0.125 N, the measured 0.1035 N (NDOB) and 0.0898 N (momentum) plus 20 %: it is
      dominated by Coulomb friction at rest, indeterminate within +-f_c = 0.24 N, which has no closed form.
    """
    out = tmp_path / "demo.png"
    assert main(["demo", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    rows = re.findall(r"^(nonlinear DOB|momentum)\s+([\d.]+)\s+([\d.]+)\s+(-?[\d.]+)$", text, re.M)
    assert [row[0] for row in rows] == ["nonlinear DOB", "momentum"]
    dt, tau_0 = 1e-3, 1.0 / (2 * math.pi * demo.CUTOFF_HZ)
    t = dt * np.arange(round(5.0 / dt) + 1)
    push = np.array([demo.hand_force(s) for s in t])
    ideal_peak = np.abs(momentum_response(push[:, None], dt, 2 * math.pi * demo.CUTOFF_HZ)[:, 0] - push).max()
    half_sample = 0.5 * dt * np.abs(np.diff(push) / dt).max()
    for name, rms, peak, lag_ms in rows:
        assert 0.8 * tau_0 <= 1e-3 * float(lag_ms) <= tau_0 + 0.5 * dt, name
        assert abs(float(peak) - ideal_peak) <= half_sample, (name, peak, ideal_peak, half_sample)
        assert 0 < float(rms) <= 0.125, name
    assert f"first-order lag 1/(2 pi 30 Hz) = {1e3 * tau_0:.2f} ms" in text
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert str(out.resolve()) in text


def test_gain_and_robots(capsys):
    """`nldob gain` prints the gain and its range; `nldob robots` lists the names."""
    assert main(["gain", "slider", "--bandwidth", "30"]) == 0
    assert "gain c = 78.41" in capsys.readouterr().out
    assert main(["robots"]) == 0
    assert "ur5" in capsys.readouterr().out


def test_library_errors_are_one_line_with_exit_code_2(capsys):
    """An unknown robot gives a one-line message on stderr and exit code 2, no traceback."""
    assert main(["gain", "no_such_robot", "--bandwidth", "5"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("nldob gain: error: unknown robot 'no_such_robot'")
    assert err.count("\n") == 1 and "Traceback" not in err


def test_usage_errors_exit_with_argparse_code():
    """A missing argument is a usage error (argparse exits with 2)."""
    with pytest.raises(SystemExit) as exit_info:
        main(["gain", "slider"])
    assert exit_info.value.code == 2


def test_gain_takes_the_robot_either_way_and_each_observer(capsys):
    """`nldob gain ROBOT` and `nldob gain --robot ROBOT` print the same; --observer momentum gives K = 2 pi f in 1/s."""
    assert main(["gain", "slider", "--bandwidth", "30"]) == 0
    positional = capsys.readouterr().out
    assert main(["gain", "--robot", "slider", "--bandwidth", "30"]) == 0
    assert capsys.readouterr().out == positional
    assert "gain c = 78.41 N s/m for >= 30 Hz" in positional
    assert main(["gain", "--robot", "ur5", "--bandwidth", "10", "--observer", "momentum"]) == 0
    out = capsys.readouterr().out
    assert f"gain K = {2 * math.pi * 10:.4g} 1/s for 10 Hz in every joint" in out
    assert "needs K < 2000 1/s" in out


@pytest.mark.parametrize(
    "argv",
    [
        ["gain", "--bandwidth", "5"],  # no robot
        ["gain", "slider", "--robot", "ur5", "--bandwidth", "5"],  # two robots
        ["estimate", "log.csv", "--robot", "ur5", "-o", "o.csv"],  # neither --gain nor --bandwidth
        ["estimate", "log.csv", "--robot", "ur5", "--gain", "3", "--bandwidth", "5", "-o", "o.csv"],  # both
    ],
)
def test_robot_and_gain_choices_are_usage_errors(argv, capsys):
    """A missing or doubled robot, and --gain with --bandwidth (or neither), are argparse usage errors (exit 2)."""
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert "error:" in capsys.readouterr().err


def test_quick_modes_say_what_they_cannot_be_trusted_for(tmp_path, monkeypatch, capsys):
    """bench, validate and paper with --quick print which of their numbers the full run must give; not without it.

    The work itself is replaced by stand-ins: this checks the commands' wiring, not the runs.
    """
    from nldob.apps import bench
    from nldob.apps.paper import experiments
    from nldob.apps.paper import report as paper_report
    from nldob.apps.validation import report as validation_report

    monkeypatch.setattr(bench, "run", lambda **kwargs: "tables")
    monkeypatch.setattr(validation_report, "write_report", lambda out, quick, progress: out / "validation.md")
    monkeypatch.setattr(experiments, "run_all", lambda *args: None)

    def write(results, out, command, seconds):
        out.mkdir(parents=True, exist_ok=True)
        (out / "report.json").write_text("{}\n")
        return [out / "report.json"]

    monkeypatch.setattr(paper_report, "write", write)
    for argv, expected in (
        (["bench"], "run without --quick for the numbers of docs/speed.md"),
        (["validate", "--out", str(tmp_path)], "run without --quick for the numbers to quote"),
        (["paper", "--out", str(tmp_path / "paper")], "the report's first lines list what to trust"),
    ):
        assert main(argv) == 0
        captured = capsys.readouterr()
        assert expected.lower() not in (captured.out + captured.err).lower(), argv
        assert main([*argv, "--quick"]) == 0
        captured = capsys.readouterr()
        assert expected.lower() in (captured.out + captured.err).lower(), argv
        if argv[0] == "paper":  # the JSON on standard output only with --json, the human lines then on stderr
            assert "{}" not in captured.out
            assert main([*argv, "--quick", "--json"]) == 0
            captured = capsys.readouterr()
            assert captured.out == "{}\n" and expected.lower() in captured.err.lower()


def test_gain_options_for_any_command(capsys):
    """add_gain_arguments + chosen_gain, what every observer command uses, give observer_gain's gain and print it."""
    import argparse

    from nldob.apps.gain_options import add_gain_arguments, chosen_gain
    from nldob.bandwidth import observer_gain
    from nldob.robots import load_robot

    parser = argparse.ArgumentParser()
    add_gain_arguments(parser)
    ur5 = load_robot("ur5")
    args = parser.parse_args(["--observer", "momentum", "--bandwidth", "5"])
    assert chosen_gain(args, ur5, 2e-3) == observer_gain(ur5, "momentum", 5.0, 2e-3)
    assert capsys.readouterr().out.strip() == str(observer_gain(ur5, "momentum", 5.0, 2e-3))
    args = parser.parse_args(["--gain", "120"])
    setting = chosen_gain(args, ur5, 1e-3, show=False)
    assert setting is not None and setting.gain == 120.0 and capsys.readouterr().out == ""
