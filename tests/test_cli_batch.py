"""Tests of ``nldob batch``: exit codes, printed failures and counts, bad arguments."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from _batch import corpus, dask_client_fixture, pq  # noqa: F401 - a fixture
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
