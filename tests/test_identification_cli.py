"""Tests of ``nldob identify`` and ``nldob excitation``: outputs, printed figures and one-line errors."""

from __future__ import annotations

import numpy as np
import pytest
from _identification import PAYLOAD_MASS, free_log

import nldob
from nldob.apps.cli import main


def _csv(path, log: nldob.JointLog, velocity: bool = True):
    """The log as CSV written with numpy (t, position.J, [velocity.J,] effort.J), 17 significant digits."""
    fields = [("position", log.position), *([("velocity", log.velocity)] if velocity else []), ("effort", log.effort)]
    header = ["t", *(f"{name}.{joint}" for name, _ in fields for joint in log.joint_names)]
    table = np.column_stack([log.t, *(values for _, values in fields)])
    np.savetxt(path, table, delimiter=",", header=",".join(header), comments="", fmt="%.17g")
    return path


@pytest.mark.slow
def test_identify_payload_only(tmp_path, capsys):
    """--only-payload prints the payload, R^2 and RMS per joint, the condition number, the unexcited.

    The URDF and the friction YAML are written and read back.
    """
    log = _csv(tmp_path / "free.csv", free_log(links_exact=True))
    out, friction = tmp_path / "ur5_payload.urdf", tmp_path / "friction.yaml"
    args = ["identify", str(log), "--robot", "ur5", "--payload-frame", "tool0", "--only-payload"]
    assert main([*args, "-o", str(out), "--friction-out", str(friction)]) == 0
    printed = capsys.readouterr().out
    for text in ("velocity scheme: sampled", "R^2", "RMS", "condition number of the base regressor", "unexcited"):
        assert text in printed
    assert "payload at tool0: mass 2.000" in printed
    robot = nldob.load_robot(out)
    ur5 = nldob.load_robot("ur5")
    q = ur5.neutral()
    expected = ur5.with_payload("tool0", PAYLOAD_MASS, [0.01, -0.02, 0.06]).gravity(q)
    np.testing.assert_allclose(robot.gravity(q), expected, atol=0.05)  # 1e-4 kg, 1e-4 m off: ~1e-2 N m
    assert nldob.load_friction(friction).joint_names == ur5.dof_names


@pytest.mark.slow
def test_identify_detects_differentiated_velocities(tmp_path, capsys):
    """A log without velocity columns: the reader differentiates, and auto pairs central differences."""
    log = _csv(tmp_path / "free.csv", free_log(links_exact=True), velocity=False)
    args = ["identify", str(log), "--robot", "ur5", "--payload-frame", "tool0", "--only-payload"]
    assert main([*args, "-o", str(tmp_path / "out.urdf")]) == 0
    captured = capsys.readouterr()
    assert "velocity scheme: central_difference" in captured.out
    assert "velocity differentiated" in captured.err
    assert "payload at tool0: mass 2.00" in captured.out


def test_excitation_command(tmp_path, capsys):
    """Nldob excitation prints the condition number and the ranges and writes the trajectory."""
    out = tmp_path / "traj.csv"
    assert main(["excitation", "--robot", "asr_twodof", "--duration", "10", "--iterations", "0", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "condition number of the base regressor" in printed and "max |v|" in printed
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert table.shape == (5001, 7)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--only-payload"], "only_payload needs a payload_frame"),
        (["--payload-frame", "flange"], "no frame 'flange'"),
        (["--cutoff", "900"], "Nyquist"),
    ],
)
def test_identify_errors(tmp_path, capsys, extra, message):
    """Bad arguments end in one line on standard error, exit code 2 and no output file."""
    log = _csv(tmp_path / "free.csv", free_log(links_exact=True))
    out = tmp_path / "out.urdf"
    assert main(["identify", str(log), "--robot", "ur5", *extra, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("nldob identify: error:") and message in err[-1]
    assert not out.exists()


def test_excitation_errors(tmp_path, capsys):
    """A malformed --center is one line on standard error, exit code 2."""
    out = tmp_path / "t.csv"
    assert main(["excitation", "--robot", "ur5", "--duration", "5", "--center", "a,b", "-o", str(out)]) == 2
    assert "--center must be comma-separated numbers" in capsys.readouterr().err
    assert not out.exists()


def test_excitation_duration_bounded(tmp_path, capsys):
    """``nldob excitation --duration 1e12`` is one line stating the bound, exit code 2, no file (was a MemoryError)."""
    out = tmp_path / "t.csv"
    assert main(["excitation", "--robot", "ur5", "--duration", "1e12", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "duration must be at most 86400 s (a day)" in err[0]
    assert not out.exists()


@pytest.mark.slow
def test_identify_never_writes_over_its_inputs(tmp_path, capsys):
    """-o onto the --robot URDF (or a log), or --friction-out onto -o, is refused (exit 2); the inputs are untouched."""
    log = _csv(tmp_path / "free.csv", free_log(links_exact=True))
    urdf = tmp_path / "ur5.urdf"
    urdf.write_bytes(nldob.load_robot("ur5").source.read_bytes())
    before = urdf.read_bytes(), log.read_bytes()
    args = ["identify", str(log), "--robot", str(urdf), "--payload-frame", "tool0", "--only-payload"]
    for extra in (["-o", str(urdf)], ["-o", str(log)], ["-o", str(tmp_path / "o.urdf"), "--friction-out", str(urdf)]):
        assert main([*args, *extra]) == 2, extra
        assert "error:" in capsys.readouterr().err
    assert (urdf.read_bytes(), log.read_bytes()) == before


@pytest.mark.slow
def test_identify_refused_friction_out_writes_nothing(tmp_path, capsys):
    """A --friction-out that cannot be written (missing folder, read-only, same as -o) is refused before the URDF.

    The URDF would otherwise be left behind by a command that reports failure.
    """
    log = _csv(tmp_path / "free.csv", free_log(links_exact=True))
    out = tmp_path / "new.urdf"
    read_only = tmp_path / "locked.yaml"
    read_only.write_text("kept\n")
    read_only.chmod(0o444)
    args = ["identify", str(log), "--robot", "ur5", "--payload-frame", "tool0", "--only-payload", "-o", str(out)]
    for friction_out in (tmp_path / "missing" / "f.yaml", read_only, out):
        assert main([*args, "--friction-out", str(friction_out)]) == 2, friction_out
        assert "error:" in capsys.readouterr().err
        assert not out.exists(), friction_out
    assert read_only.read_text() == "kept\n"


def test_identify_refuses_a_log_at_rest(tmp_path, capsys):
    """A log in which no joint moves: one line saying nothing can be fitted from no motion, exit 2, no URDF.

    Before, it exited 0 and wrote friction "fitted" from no motion (the prior, unchanged).
    """
    ur5 = nldob.load_robot("ur5")
    n = 2000
    q = np.tile([0.0, -1.5, 1.0, 0.0, 0.0, 0.0], (n, 1))
    tau = np.tile(ur5.nonlinear_effects(q[0], np.zeros(6)), (n, 1))
    log = nldob.JointLog(np.arange(n, dtype=np.float64) * 2e-3, q, np.zeros((n, 6)), tau, ur5.dof_names, "rest.csv")
    path = _csv(tmp_path / "rest.csv", log)
    out = tmp_path / "rest.urdf"
    assert main(["identify", str(path), "--robot", "ur5", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no joint of ur5 moves faster than 0.05" in err[0] and "from no motion" in err[0]
    assert not out.exists()


def test_excitation_takes_the_robots_variant(tmp_path, capsys):
    """Nldob excitation --lock-joint / --remove-subtree: the trajectory moves only the joints left, as mounted.

    asr_twodof has two joints: locking one leaves a 1-joint trajectory (t, q, v, a of one joint);
    --lock-missing, which needs a log, is not offered.
    """
    out = tmp_path / "traj.csv"
    argv = ["excitation", "--robot", "asr_twodof", "--duration", "10", "--iterations", "0", "-o", str(out)]
    robot = nldob.load_robot("asr_twodof")
    locked, free = robot.dof_names
    assert main([*argv, "--lock-joint", f"{locked}=0.1"]) == 0
    with out.open() as handle:
        header = handle.readline().strip().split(",")
    assert header == ["t", f"position.{free}", f"velocity.{free}", f"acceleration.{free}"]
    capsys.readouterr()
    with pytest.raises(SystemExit):
        main([*argv, "--lock-missing"])
    assert "unrecognized arguments: --lock-missing" in capsys.readouterr().err
