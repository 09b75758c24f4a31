"""Corrupted logs on the command line: exit 2, one error line, no traceback, no output, the input untouched.

Hypothesis corrupts a valid UR5 CSV log in ways that each make it invalid
(a bad or non-finite cell, a missing or extra cell, time repeating or going
back, a column named twice, a velocity that overflows the dynamics, bytes that
are not UTF-8, a file cut short in its header) and runs ``nldob estimate`` and
``nldob identify-friction`` on it.
"""

from __future__ import annotations

import contextlib
import io
import tempfile
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from _logs import joint_state_csv, read_estimate_csv, ur5_with_friction
from _robots import robot
from _strategies import FAST
from hypothesis import given, settings
from hypothesis import strategies as st

from nldob.apps.cli import main

ROWS = 2500  # 2.5 s: both directions of every joint, so identify-friction accepts the uncorrupted log
BAD_CELLS = ("nan", "inf", "-inf", "abc", "", '"0.5"', "1_000", "0x10", "1e", "--1", "1.0.0")


@cache
def _valid_log() -> str:
    """A valid contact-free UR5 log (2500 samples at 1 kHz) as CSV text."""
    trajectory, effort = ur5_with_friction()
    with tempfile.TemporaryDirectory() as folder:
        path = joint_state_csv(
            Path(folder, "log.csv"),
            trajectory.t[:ROWS],
            robot("ur5").dof_names,
            trajectory.q[:ROWS],
            trajectory.v[:ROWS],
            effort[:ROWS],
        )
        return path.read_text()


@st.composite
def corrupted(draw: st.DrawFn) -> bytes:
    """The valid log with one corruption that makes it invalid."""
    header, *rows = _valid_log().splitlines()
    labels = header.split(",")
    kind = draw(st.sampled_from(["cell", "drop", "extra", "time", "twice", "overflow", "bytes", "cut"]))
    r = draw(st.integers(1, ROWS - 1))
    c = draw(st.integers(0, len(labels) - 1))
    cells = rows[r].split(",")
    if kind == "cell":
        cells[c] = draw(st.sampled_from(BAD_CELLS))
    elif kind == "drop":
        del cells[c]
    elif kind == "extra":
        cells.insert(c, "0.0")
    elif kind == "time":
        earlier = rows[draw(st.integers(0, r - 1))].split(",")[0]
        cells[0] = earlier  # repeats t of an earlier row (the one before: repeats; older: goes back)
    elif kind == "twice":
        other = draw(st.integers(0, len(labels) - 1).filter(lambda k: k != c))
        labels[c] = labels[other]
    elif kind == "overflow":  # velocities of 1e300: C(q, v) v overflows, the estimate would be NaN from here on
        # (one joint alone may not overflow: the wrist's velocity enters the others' torques only linearly, and a
        # finite answer of 1e302 is allowed by the rules; every joint at once couples through v_i v_j)
        for j in robot("ur5").dof_names:
            cells[labels.index(f"velocity.{j}")] = "1e300"
    rows[r] = ",".join(cells)
    text = "\n".join([",".join(labels), *rows]) + "\n"
    if kind == "bytes":
        at = draw(st.integers(len(header) + 1, len(text) - 1))
        return text[:at].encode() + b"\xff\xfe" + text[at:].encode()
    if kind == "cut":
        return text[: draw(st.integers(1, len(header) - 1))].encode()
    return text.encode()


@pytest.mark.slow
@settings(FAST, max_examples=40)
@given(data=corrupted(), command=st.sampled_from(["estimate", "identify-friction"]))
def test_a_corrupted_log_is_refused_in_one_line(data, command):
    """Exit code 2, exactly one 'error:' line and no traceback on stderr; no output file; the log byte-identical."""
    with tempfile.TemporaryDirectory() as folder:
        log = Path(folder, "log.csv")
        log.write_bytes(data)
        out = Path(folder, "out.csv" if command == "estimate" else "out.yaml")
        options = ["--gain", "300"] if command == "estimate" else []
        stderr, stdout = io.StringIO(), io.StringIO()
        with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(stdout):
            code = main([command, str(log), "--robot", "ur5", *options, "-o", str(out)])
        errors = [line for line in stderr.getvalue().splitlines() if ": error: " in line]
        assert code == 2, stderr.getvalue()
        assert len(errors) == 1 and errors[0].startswith(f"nldob {command}: error: "), stderr.getvalue()
        assert "Traceback" not in stderr.getvalue()
        assert [p.name for p in Path(folder).iterdir()] == ["log.csv"]
        assert log.read_bytes() == data


@pytest.mark.slow
def test_the_uncorrupted_log_is_accepted(tmp_path):
    """The log the corruptions start from is valid: both commands exit 0 on it (so each refusal is the corruption's)."""
    log = tmp_path / "log.csv"
    log.write_text(_valid_log())
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        assert main(["estimate", str(log), "--robot", "ur5", "--gain", "300", "-o", str(tmp_path / "o.csv")]) == 0
        assert main(["identify-friction", str(log), "--robot", "ur5", "-o", str(tmp_path / "f.yaml")]) == 0
    assert np.isfinite(read_estimate_csv(tmp_path / "o.csv")[1]).all()
    assert ".nan" not in (tmp_path / "f.yaml").read_text()


def _foreign(folder: Path, kind: str) -> Path:
    """A corrupt or foreign log of the given kind in ``folder``."""
    rng = np.random.default_rng(0)
    if kind == "random.bag":
        path = folder / "log.bag"
        path.write_bytes(rng.bytes(4000))
    elif kind == "metadata":
        path = folder / "bag"
        path.mkdir()
        (path / "metadata.yaml").write_text("rosbag2_bagfile_information: [")
    elif kind == "text.npz":
        path = folder / "log.npz"
        path.write_text("t,position.a\n")
    elif kind == "truncated.npz":
        path = folder / "log.npz"
        buffer = io.BytesIO()
        np.savez(buffer, t=np.arange(100.0), position=np.zeros((100, 6)))
        path.write_bytes(buffer.getvalue()[:700])
    elif kind == "truncated.mcap":
        path = folder / "log.mcap"
        path.write_bytes(b"\x89MCAP0\r\n"[:6])
    else:  # a header and no samples
        path = folder / "log.csv"
        path.write_text(_valid_log().splitlines()[0] + "\n")
    return path


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["random.bag", "metadata", "text.npz", "truncated.npz", "truncated.mcap", "empty.csv"])
@pytest.mark.parametrize("command", ["estimate", "identify-friction"])
def test_a_corrupt_or_foreign_file_is_refused_in_one_line(tmp_path, kind, command):
    """Random bytes as a .bag, a bag folder with bad metadata.yaml, a text or truncated .npz, a cut MCAP, no samples."""
    log = _foreign(tmp_path, kind)
    out = tmp_path / ("out.csv" if command == "estimate" else "out.yaml")
    options = ["--gain", "300"] if command == "estimate" else []
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
        code = main([command, str(log), "--robot", "ur5", *options, "-o", str(out)])
    assert code == 2 and not out.exists()
    lines = stderr.getvalue().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"nldob {command}: error: ") and "pickled" not in lines[0]


def test_a_frame_of_the_one_dof_slider(tmp_path):
    """--robot slider --frame handle estimates the force at the handle (was a LinAlgError traceback)."""
    t = np.arange(300) * 1e-3
    q, v = 0.01 * np.sin(5 * t), 0.05 * np.cos(5 * t)
    log = tmp_path / "slider.csv"
    log.write_text(
        "t,position.slider,velocity.slider,effort.slider\n" + "".join(f"{a},{b},{c},0.1\n" for a, b, c in zip(t, q, v))
    )
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        code = main(
            [
                "estimate",
                str(log),
                "--robot",
                "slider",
                "--gain",
                "10",
                "--frame",
                "handle",
                "-o",
                str(tmp_path / "o.csv"),
            ]
        )
    assert code == 0
    header = read_estimate_csv(tmp_path / "o.csv")[0]
    assert header[:2] == ["t", "external_effort.slider"] and "force.x" in header
