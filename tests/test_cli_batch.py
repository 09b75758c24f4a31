"""Tests of ``nldob batch``: exit codes, printed failures and counts, bad arguments."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from _batch import corpus, dask_client_fixture, pq, read_estimate  # noqa: F401 - a fixture
from _logs import joint_state_csv, pushed_ur5, robot

import nldob
from nldob.apps.cli import main


def _batch(*arguments):
    return main(["batch", *map(str, arguments)])


@pytest.mark.slow
def test_failures_are_printed_and_exit_1_then_0_when_fixed(tmp_path, dask_client, capsys):
    """A failed log: exit 1, its path and reason on stderr, the others done; without it, a rerun skips all: exit 0."""
    corpus(tmp_path / "logs")
    bad = tmp_path / "logs" / "zz_other.csv"
    bad.write_text("t,position.x,velocity.x,effort.x\n0,0,0,0\n")
    address = dask_client.scheduler.address
    common = ["--robot", "ur5", "--gain", "300", "--out", tmp_path / "out", "--scheduler", address]
    assert _batch(tmp_path / "logs", *common) == 1
    captured = capsys.readouterr()
    assert f"nldob batch: failed: {bad}: zz_other.csv is not a log of ur5" in captured.err
    assert "5 logs: 4 ok, 0 skipped, 1 failed; summary written to" in captured.out
    assert "\r" not in captured.err  # no progress bar: not a terminal
    with (tmp_path / "out" / "summary.csv").open(newline="") as handle:
        assert [row["status"] for row in csv.DictReader(handle)].count("ok") == 4
    bad.unlink()
    assert _batch(tmp_path / "logs", *common) == 0
    assert "4 logs: 0 ok, 4 skipped, 0 failed" in capsys.readouterr().out
    assert dask_client.submit(len, [1]).result() == 1  # the cluster given by address is still up


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["--robot", "ur5", "--out", "OUT"], "one of the arguments --gain --bandwidth is required"),
        (["--robot", "ur5", "--gain", "3", "--bandwidth", "1", "--out", "OUT"], "not allowed with argument"),
        (["--robot", "nobot", "--gain", "3", "--out", "OUT"], "unknown robot 'nobot'"),
        (["--robot", "ur5", "--gain", "-3", "--out", "OUT"], "gain must be a positive"),
        (
            ["--robot", "ur5", "--gain", "3", "--out", "OUT", "--segments", "0"],
            "segments must be an integer from 1 to 256",
        ),
        (["--robot", "ur5", "--gain", "3", "--out", "OUT", "--frame", "nowhere"], "has no frame 'nowhere'"),
    ],
)
def test_bad_arguments_exit_2(tmp_path, capsys, arguments, message):
    """Bad arguments exit 2 with one line on stderr, before any cluster starts or any file is written."""
    corpus(tmp_path / "logs")
    arguments = [str(tmp_path / "out") if a == "OUT" else a for a in arguments]
    with pytest.raises(SystemExit) as exit_info:  # argparse's errors
        code = _batch(tmp_path / "logs", *arguments)
        raise SystemExit(code)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out" / "summary.csv").exists()


@pytest.mark.slow
def test_missing_input_and_unreachable_scheduler_exit_2(tmp_path, capsys):
    """A missing input, and a scheduler address nobody listens on, are one-line errors with exit 2."""
    dask = pytest.importorskip("dask")
    assert _batch(tmp_path / "nothing", "--robot", "ur5", "--gain", "3", "--out", tmp_path / "out") == 2
    assert "no such log, directory or pattern" in capsys.readouterr().err
    corpus(tmp_path / "logs")
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        code = _batch(
            tmp_path / "logs",
            "--robot",
            "ur5",
            "--gain",
            "3",
            "--out",
            tmp_path / "o",
            "--scheduler",
            "tcp://127.0.0.1:9",
        )
    assert code == 2
    assert "cannot connect to the Dask scheduler at tcp://127.0.0.1:9" in capsys.readouterr().err


def test_ignore_extra_joints_is_accepted_as_advised(tmp_path, dask_client, capsys):
    """A log with a gripper column fails advising --ignore-extra-joints; with it the log is estimated.

    Before, ``nldob batch`` gave that advice but refused the option. The option is in the manifest's
    parameters, so the rerun with it redoes the failed log.
    """
    trajectory = pushed_ur5()
    names = [*robot("ur5").dof_names, "gripper"]
    q = np.hstack([trajectory.q[:200], np.zeros((200, 1))])
    (tmp_path / "logs").mkdir()
    joint_state_csv(tmp_path / "logs" / "g.csv", trajectory.t[:200], names, q, None, q)
    common = [
        "--robot",
        "ur5",
        "--gain",
        "300",
        "--out",
        tmp_path / "out",
        "--scheduler",
        dask_client.scheduler.address,
    ]
    assert _batch(tmp_path / "logs", *common) == 1
    assert "--ignore-extra-joints" in capsys.readouterr().err
    assert _batch(tmp_path / "logs", *common, "--ignore-extra-joints") == 0
    assert "1 logs: 1 ok, 0 skipped, 0 failed" in capsys.readouterr().out


def _tree(root):
    """Every path below ``root`` (relative), with a file's bytes: what a refused batch must leave as it was."""
    return {p.relative_to(root).as_posix(): (p.read_bytes() if p.is_file() else None) for p in root.rglob("*")}


def _refusal_setup(tmp_path, case):
    """The command line of a refused batch into tmp_path/out, after making its inputs."""
    corpus(tmp_path / "logs")
    out = tmp_path / "out"
    arguments = [tmp_path / "logs", "--robot", "ur5", "--gain", "300", "--out-dir", out]
    if case == "bad option":
        arguments += ["--segments", "0"]
    elif case == "bad tolerance":
        arguments += ["--segments", "2", "--tolerance", "2"]
    elif case == "bad robot":
        arguments[2] = "nobot"
    elif case == "bad frame":
        arguments += ["--frame", "nowhere"]
    elif case == "missing friction":
        arguments += ["--friction", tmp_path / "none.yaml"]
    elif case == "bad friction":
        (tmp_path / "f.yaml").write_text("joints:\n  shoulder_pan_joint: {viscous: -1}\n")
        arguments += ["--friction", tmp_path / "f.yaml"]
    elif case == "output clash":
        (tmp_path / "logs" / "site2__run3.npz").write_bytes((tmp_path / "logs" / "site2" / "run3.npz").read_bytes())
    elif case == "summary is an input":
        out.mkdir()
        (out / "summary.csv").write_bytes((tmp_path / "logs" / "site1" / "robotA" / "run1.csv").read_bytes())
        arguments[0] = out / "summary.csv"
    elif case == "lock is a symlink":
        out.mkdir()
        (out / ".nldob-batch.lock").symlink_to(tmp_path / "logs" / "site1" / "robotA" / "run1.csv")
    elif case == "missing log":
        (tmp_path / "gone.csv").symlink_to(tmp_path / "nowhere.csv")  # dangling: given, it cannot be read
        arguments.insert(1, tmp_path / "gone.csv")
    elif case == "scheduler unreachable":
        arguments += ["--scheduler", "tcp://127.0.0.1:9"]
    elif case == "segments without a contraction":
        arguments[3:5] = ["--observer", "kalman", "--velocity-noise", "0.01", "--disturbance-rate", "50"]
        arguments += ["--segments", "2"]
    elif case == "kalman without its figures":
        arguments[3:5] = ["--observer", "kalman"]
    return arguments


@pytest.mark.slow
@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("bad option", "segments must be an integer from 1 to 256"),
        ("bad tolerance", "tolerance must be in (0, 1)"),
        ("bad robot", "unknown robot 'nobot'"),
        ("bad frame", "has no frame 'nowhere'"),
        ("missing friction", "none.yaml"),
        ("bad friction", "f.yaml"),
        ("output clash", "would both be written as site2__run3.npz"),
        ("summary is an input", "summary.csv (the output would replace it)"),
        ("lock is a symlink", "refusing to use"),
        ("missing log", "gone.csv"),
        ("scheduler unreachable", "cannot connect to the Dask scheduler at tcp://127.0.0.1:9"),
        ("segments without a contraction", "segments=2 needs an observer whose error contraction bounds the stitch"),
        ("kalman without its figures", "needs velocity_noise and disturbance_rate"),
    ],
)
def test_a_refused_batch_leaves_the_folders_as_they_were(tmp_path, capsys, monkeypatch, case, message):
    """Every refusal of ``nldob batch`` exits 2 in one line and creates nothing: no DIR/estimates, lock or staging.

    The whole tree under the test's folder is listed (with each file's bytes) before and after. Before, a
    refusal found once the output folder was entered (an unreachable scheduler, a lock that is a symlink,
    a friction file that fails to load on the workers) left ``estimates/`` and the lock behind.
    """
    from nldob.batch import runner

    monkeypatch.setattr(runner, "SCHEDULER_TIMEOUT", 2.0)
    arguments = _refusal_setup(tmp_path, case)
    before = _tree(tmp_path)
    try:
        code = _batch(*arguments)
    except SystemExit as exit_info:  # argparse's errors
        code = exit_info.code
    error = capsys.readouterr().err
    assert code == 2, error
    assert message in error and error.count("\n") == 1, error
    assert _tree(tmp_path) == before


#: The family's observers with their own figures, and the same with one figure changed. The sliding-mode
#: bound is low (2 N m/s): from about 20 N m/s the implicit super-twisting step slides from the first samples
#: of these logs, where its estimate no longer depends on the gains (equal to 1e-20 N m at 20 and 200).
FAMILY = {
    "kalman": (
        ["--observer", "kalman", "--velocity-noise", "0.01", "--disturbance-rate", "50"],
        ["--observer", "kalman", "--velocity-noise", "0.02", "--disturbance-rate", "50"],
    ),
    "sliding_mode": (
        ["--observer", "sliding_mode", "--rate-bound", "2"],
        ["--observer", "sliding_mode", "--rate-bound", "200"],
    ),
    "higher_order": (
        ["--observer", "higher_order", "--order", "3", "--bandwidth", "10"],
        ["--observer", "higher_order", "--order", "2", "--bandwidth", "10"],
    ),
}


def _estimated(tmp_path, log, name, figures):
    """``nldob estimate`` of ``log`` with ``figures`` into NAME.parquet: its external effort (N, nv)."""
    out = tmp_path / f"{name}.parquet"
    assert main(["estimate", str(log), "--robot", "ur5", *figures, "-o", str(out), "--quiet"]) == 0
    return read_estimate(out)[1]


@pytest.mark.slow
@pytest.mark.parametrize("observer", sorted(FAMILY))
def test_the_family_batch_is_nldob_estimate_bit_for_bit(tmp_path, dask_client, capsys, observer):
    """A Kalman, sliding-mode or third-order batch equals ``nldob estimate`` with the same figures, bit for bit.

    Both run :func:`nldob.streaming.stream_estimate` with the options built by the one function
    (``gain_options.observer_options``), so the numbers must be identical; the estimate with one figure
    changed differs, so the figures did reach the workers (before, the batch's workers ran the defaults:
    ``--order 3`` was dropped, the Kalman and sliding-mode observers were refused for want of a gain).
    The parameter line is printed as ``nldob estimate`` prints it.
    """
    paths = corpus(tmp_path / "logs")
    log = paths["site1__robotA__run1.csv"]
    figures, changed = FAMILY[observer]
    expected = _estimated(tmp_path, log, "same", figures)
    other = _estimated(tmp_path, log, "changed", changed)
    line = next(text for text in capsys.readouterr().out.splitlines() if text.startswith(f"{observer} observer:"))
    arguments = [log, "--robot", "ur5", *figures, "--out-dir", tmp_path / "out"]
    assert _batch(*arguments, "--scheduler", dask_client.scheduler.address, "--quiet") == 0
    assert line in capsys.readouterr().out.splitlines()
    effort = read_estimate(tmp_path / "out" / "estimates" / "run1.csv.parquet")[1]
    np.testing.assert_array_equal(effort, expected)
    assert not np.array_equal(effort, other)


@pytest.mark.slow
def test_the_manifest_key_holds_the_observers_figures(tmp_path, dask_client, capsys):
    """A resumed Kalman batch reruns when --velocity-noise changes, and only then.

    The same figures (one of them given explicitly at its default, ``--torque-noise 0``) are skipped; a
    changed velocity noise reruns the log and writes the new estimate, which is ``nldob estimate``'s with it.
    """
    log = corpus(tmp_path / "logs")["site2__run3.npz"]
    figures, changed = FAMILY["kalman"]
    common = [log, "--robot", "ur5", "--out-dir", tmp_path / "out", "--scheduler", dask_client.scheduler.address]
    assert _batch(*common, *figures) == 0
    assert "1 logs: 1 ok, 0 skipped, 0 failed" in capsys.readouterr().out
    assert _batch(*common, *figures, "--torque-noise", "0") == 0
    assert "1 logs: 0 ok, 1 skipped, 0 failed" in capsys.readouterr().out
    assert _batch(*common, *changed) == 0
    assert "1 logs: 1 ok, 0 skipped, 0 failed" in capsys.readouterr().out
    effort = read_estimate(tmp_path / "out" / "estimates" / "run3.npz.parquet")[1]
    np.testing.assert_array_equal(effort, _estimated(tmp_path, log, "changed", changed))
    assert _batch(*common, *changed) == 0
    assert "1 logs: 0 ok, 1 skipped, 0 failed" in capsys.readouterr().out


@pytest.mark.slow
def test_a_variant_batch_is_nldob_estimate_with_its_options_and_resumes_by_variant(tmp_path, dask_client, capsys):
    """A 5-joint UR5 log in batch with --lock-missing, then --remove-subtree: each is nldob estimate's.

    The --lock-missing note is printed once (not once per worker or log); the rerun with the same
    options skips the log, and the one with another variant (wrist_3_link removed: its mass gone,
    not merged) redoes it, because the variant is in the manifest's parameters.
    """
    ur5 = nldob.load_robot("ur5", lock_joints={"wrist_3_joint": 0.0})
    trajectory = pushed_ur5()
    (tmp_path / "logs").mkdir()
    log = joint_state_csv(
        tmp_path / "logs" / "five.csv",
        trajectory.t[:200],
        ur5.dof_names,
        trajectory.q[:200, :5],
        None,
        trajectory.tau[:200, :5],
    )
    scheduler = dask_client.scheduler.address
    common = ["--robot", "ur5", "--gain", "300", "--out", tmp_path / "out", "--scheduler", scheduler]
    results = {}
    for label, variant in (("locked", ["--lock-missing"]), ("removed", ["--remove-subtree", "wrist_3_link"])):
        assert _batch(tmp_path / "logs", *common, *variant) == 0
        captured = capsys.readouterr()
        assert "1 logs: 1 ok, 0 skipped, 0 failed" in captured.out
        assert captured.err.count("locked the joints the log lacks") == (label == "locked")
        (output,) = (tmp_path / "out" / "estimates").glob("*.parquet")
        table = pq.read_table(output)
        batch = np.column_stack([table.column(f"external_effort.{j}").to_numpy() for j in ur5.dof_names])
        single = tmp_path / f"{label}.csv"
        assert main(["estimate", str(log), "--robot", "ur5", *variant, "--gain", "300", "-o", str(single)]) == 0
        estimate = np.loadtxt(single, delimiter=",", comments="#", skiprows=2)[:, 1:]
        np.testing.assert_allclose(batch, estimate, rtol=1e-9, atol=1e-9)  # the CSV's digits
        results[label] = batch
        if label == "locked":
            assert _batch(tmp_path / "logs", *common, *variant) == 0
            assert "1 logs: 0 ok, 1 skipped, 0 failed" in capsys.readouterr().out
    assert np.abs(results["locked"] - results["removed"]).max() > 0.05  # the wrist_3 link's weight


@pytest.mark.slow
def test_a_force_only_batch_at_a_stated_bandwidth_direction_is_nldob_estimate(tmp_path, dask_client, capsys):
    """``batch --wrench force --bandwidth-direction neutral`` equals ``nldob estimate`` with the same, bit for bit.

    Both options reach the workers: the force-only wrench has zero moments and another force than the full
    6-D wrench, and the neutral direction's gain gives another estimate than the default (slowest) one.
    Before, the batch offered neither option (the workers always solved the full wrench at the slowest
    direction's gain).
    """
    log = corpus(tmp_path / "logs")["site1__robotA__run1.csv"]
    figures = ["--bandwidth", "5", "--bandwidth-direction", "neutral", "--frame", "tool0", "--wrench", "force"]
    outputs = {}
    for name, options in (("same", figures), ("full", [*figures[:-1], "full"]), ("slowest", figures[:2] + figures[4:])):
        out = tmp_path / f"{name}.parquet"
        assert main(["estimate", str(log), "--robot", "ur5", *options, "-o", str(out), "--quiet"]) == 0
        outputs[name] = read_estimate(out)
    arguments = [log, "--robot", "ur5", *figures, "--out-dir", tmp_path / "out"]
    assert _batch(*arguments, "--scheduler", dask_client.scheduler.address, "--quiet") == 0
    t, effort, wrench = read_estimate(tmp_path / "out" / "estimates" / "run1.csv.parquet")
    np.testing.assert_array_equal(t, outputs["same"][0])
    np.testing.assert_array_equal(effort, outputs["same"][1])
    np.testing.assert_array_equal(wrench, outputs["same"][2])
    assert np.all(wrench[:, 3:] == 0.0) and np.abs(outputs["full"][2][:, 3:]).max() > 0
    assert np.abs(wrench[:, :3] - outputs["full"][2][:, :3]).max() > 1e-6
    assert np.abs(effort - outputs["slowest"][1]).max() > 1e-6
