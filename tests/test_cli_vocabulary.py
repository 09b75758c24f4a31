"""The command line's one vocabulary (nldob.apps.vocabulary): the same word for the same thing on every command."""

import argparse
import re
from pathlib import Path

import pytest
from _logs import pushed_slider_log

from nldob.apps.cli import build_parser, main
from nldob.observers import registry
from nldob.observers.registry import OBSERVERS

README = Path(__file__).resolve().parents[1] / "README.md"
#: Options that name one thing: wherever a command has one, its help reads the same.
SHARED_HELP = (
    "--friction",
    "--topic",
    "--ignore-extra-joints",
    "--velocity",
    "--clock",
    "--lock-joint",
    "--lock-missing",
    "--remove-subtree",
    "--repair-inertia",
)
#: The commands whose work is one file (-o/--output), and those that write a folder (--out-dir).
FILE_COMMANDS = {"demo", "estimate", "identify-friction", "identify", "excitation", "events"}
DIR_COMMANDS = {"validate", "paper", "compare", "batch"}


def _commands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _options(command: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    return {option: action for action in command._actions for option in action.option_strings}


def test_every_help_uses_the_shared_vocabulary(capsys):
    """Every command's --help exits 0 and speaks the one vocabulary.

    Outputs are -o/--output (a file) or --out-dir (a folder), --out only as a hidden deprecated alias; a shared
    option has one help text wherever it appears; --friction is on every command that runs an observer on a
    log; each observer's parameter is an option of every command offering that observer.
    """
    commands = _commands()
    assert FILE_COMMANDS | DIR_COMMANDS <= set(commands)
    helps = {}
    for name in commands:
        with pytest.raises(SystemExit) as done:
            main([name, "--help"])
        assert done.value.code == 0
        helps[name] = capsys.readouterr().out
    shared: dict[str, set[str]] = {}
    for name, command in commands.items():
        options = _options(command)
        expected = {"-o", "--output"} if name in FILE_COMMANDS else {"--out-dir"} if name in DIR_COMMANDS else set()
        if expected:
            out = options[sorted(expected)[0]]
            assert set(out.option_strings) == expected and out.dest == options["--out"].dest == "out", name
            assert "(--out: a deprecated alias)" in str(out.help), name
        else:
            assert "--out" not in options, name
        usage = helps[name].split("\n\n")[0]
        assert re.search(r"--out\b(?!-dir|put)", usage) is None, usage  # the old spelling is not advertised
        for option in SHARED_HELP:
            if option in options:
                shared.setdefault(option, set()).add(str(options[option].help))
        if "--observer" in options:
            offered = options["--observer"].choices
            assert offered is not None and set(offered) <= set(OBSERVERS)
            assert {"--robot", "--bandwidth"} <= set(options), name
            if name != "gain":  # the gain of a robot, no log
                assert {"--gain", "--friction", "--discretization"} <= set(options), name
            for parameter, (spec, owners) in registry.parameters().items() if name != "gain" else ():
                flag = "--" + parameter.replace("_", "-")
                if not spec.with_bandwidth and set(owners) & set(offered):
                    assert flag in options, (name, flag)
    assert {option for option, texts in shared.items() if len(texts) > 1} == set()
    assert {"--friction", "--velocity"} <= set(shared)


def test_the_readme_table_lists_the_vocabulary():
    """The README's vocabulary table names every shared option, the two output spellings and the alias."""
    text = README.read_text()
    start = text.index("| option | means | on |")
    table = text[start : text.index("\n\n", start)]
    for option in (*SHARED_HELP, "-o/--output", "--out-dir", "--out`", "--robot", "--observer", "--gain", "-q/--quiet"):
        assert f"`{option}" in table, option


def test_the_old_out_is_a_deprecated_alias(tmp_path, capsys):
    """`--out` still works for a file and for a folder, with a one-line note naming the new spelling."""
    assert main(["demo", "--duration", "0.2", "--out", str(tmp_path / "d.png")]) == 0
    assert (tmp_path / "d.png").stat().st_size > 0
    err = capsys.readouterr().err
    assert "nldob demo: note: --out is deprecated (until 0.4): use -o/--output" in err
    args = build_parser().parse_args(["compare", "--out", str(tmp_path / "c")])
    assert args.out == str(tmp_path / "c")
    assert "use --out-dir" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        ([], "one of the arguments --gain --bandwidth is required with --observer ndob"),
        (["--gain", "3", "--rate-bound", "100"], "--rate-bound is a parameter of sliding_mode, not of --observer ndob"),
        (["--observer", "momentum", "--gain", "3", "--order", "3"], "--order is a parameter of higher_order"),
        (["--observer", "sliding_mode", "--bandwidth", "10"], "give --rate-bound instead of --gain/--bandwidth"),
        (["--observer", "kalman", "--gain", "3"], "give --velocity-noise and --disturbance-rate instead"),
    ],
)
def test_usage_errors_are_the_commands_own(tmp_path, capsys, argv, message):
    """A misfit option is one line prefixed by the command, after that command's usage.

    The Kalman observer's figures are advised only for it; no option is silently ignored.
    """
    with pytest.raises(SystemExit) as done:
        main(["estimate", "log.csv", "--robot", "slider", "-o", str(tmp_path / "o.csv"), *argv])
    assert done.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: nldob estimate ")
    errors = [line for line in err.splitlines() if "error:" in line]
    assert len(errors) == 1 and errors[0].startswith("nldob estimate: error: ") and message in errors[0]
    assert ("velocity-noise" in errors[0]) == ("kalman" in argv)


def test_events_refuses_what_it_does_not_run(tmp_path, capsys):
    """Events offers the contact observers only, and their parameters only, with the command's usage."""
    with pytest.raises(SystemExit):
        main(
            [
                "events",
                "l.csv",
                "--robot",
                "slider",
                "--calibrate",
                "f",
                "--gain",
                "3",
                "-o",
                "e.csv",
                "--rate-bound",
                "1",
            ]
        )
    err = capsys.readouterr().err
    assert "usage: nldob events" in err and "nldob events: error: unrecognized arguments: --rate-bound 1" in err


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["--observer", "kalman", "--velocity-noise", "0.001", "--disturbance-rate", "50"], "kalman observer: "),
        (["--observer", "sliding_mode", "--rate-bound", "300"], "sliding_mode observer: rate bound 300 N m/s"),
        (["--observer", "higher_order", "--gain", "60", "--order", "3"], "higher_order observer: order 3"),
    ],
)
def test_every_observer_prints_its_parameter_line(tmp_path, capsys, argv, line):
    """The gainless observers (and those with figures beside the gain) print their figures with units."""
    pushed_slider_log(tmp_path / "log.npz", 0.2)
    assert main(["estimate", str(tmp_path / "log.npz"), "--robot", "slider", "-o", str(tmp_path / "o.csv"), *argv]) == 0
    out = capsys.readouterr().out
    printed = [text for text in out.splitlines() if text.startswith(line)]
    assert len(printed) == 1, out
    if "kalman" in argv:
        assert "velocity noise 0.001 rad/s" in printed[0] and "disturbance rate 50 N m/s/√Hz" in printed[0]


def test_every_command_that_reads_a_log_has_the_same_clock():
    """--clock auto|logged|uniform (default auto) is on every command that reads joint logs, with one help text."""
    commands = _commands()
    readers = {name for name, command in commands.items() if "--topic" in _options(command)}
    assert {"estimate", "events", "identify", "identify-friction", "batch"} <= readers
    helps = set()
    for name in readers:
        clock = _options(commands[name])["--clock"]
        assert tuple(clock.choices or ()) == ("auto", "logged", "uniform") and clock.default == "auto", name
        helps.add(str(clock.help))
    assert len(helps) == 1
