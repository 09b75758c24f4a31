"""The README's examples run as written (with a real URDF and log substituted for the placeholders)."""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import nldob
from nldob.apps.cli import main
from nldob.exceptions import LogWarning

README = Path(__file__).resolve().parents[1] / "README.md"


def _blocks(heading: str) -> list[str]:
    """The python blocks of the README's section ``heading`` (up to the next ``## `` heading)."""
    section = README.read_text(encoding="utf-8").split(heading, 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, re.S)


def test_urdf_example_runs(tmp_path, monkeypatch):
    """The 'Use it on a URDF' block runs on the UR5 URDF and a simulated log, giving (N, nv) finite estimates.

    ``nldob estimate`` reads the same log.npz (with dt) and gives the observer's estimates.
    """
    blocks = _blocks("## Use it on a URDF")
    assert blocks, "no python block after '## Use it on a URDF'"
    code = blocks[0]
    assert len([line for line in code.splitlines() if line.strip()]) <= 12
    robot = nldob.load_robot("ur5")
    q0 = robot.random_configuration(np.random.default_rng(4))
    log = nldob.simulate(robot, lambda t, q, v: robot.gravity(q), lambda t: np.full(6, 0.5), q0, np.zeros(6), 0.2)
    np.savez(tmp_path / "log.npz", q=log.q, v=log.v, tau=log.tau, dt=1e-3)
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, Any] = {}  # what the README block defines
    exec(code.replace("path/to/robot.urdf", str(robot.source)), namespace)
    assert namespace["D_hat"].shape == (len(log.t), 6)
    assert np.isfinite(namespace["D_hat"]).all()
    assert namespace["wrench"].shape == (6,)
    np.testing.assert_allclose(namespace["D_hat"][-1], 0.5, atol=0.05)  # the constant 0.5 N m push, after 0.2 s
    gain = f"{namespace['choice'].gain!r}"
    assert main(["estimate", "log.npz", "--robot", str(robot.source), "--gain", gain, "-o", "est.npz"]) == 0
    with np.load(tmp_path / "est.npz") as estimate:
        # t = k dt: the steps differ from dt by rounding only (1e-19 s), the estimates by far less than 1e-9 N m
        np.testing.assert_allclose(estimate["external_effort"], namespace["D_hat"], rtol=0, atol=1e-9)


@pytest.mark.slow
def test_simulated_run_to_log_example_runs(tmp_path, monkeypatch):
    """The README's simulate -> to_log -> write_log block writes a log that read_log gives back with its samples."""
    blocks = _blocks("## Use it on a URDF")
    assert len(blocks) >= 2, "no second python block (a simulated run written as a log)"
    robot = nldob.load_robot("ur5")
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, Any] = {"np": np, "nldob": nldob, "robot": robot}
    exec(blocks[1], namespace)
    log = nldob.read_log(tmp_path / "run.npz", robot)
    run = namespace["run"]
    np.testing.assert_array_equal(log.position, run.q)  # revolute joints: the angles are the configuration
    np.testing.assert_array_equal(log.effort, run.tau)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_simulated_run_example_stays_within_the_joint_limits(tmp_path, monkeypatch, name):
    """The same block on the Panda (whose zero pose is outside its limits) writes a log read_log accepts silently."""
    robot = nldob.load_robot(name)
    monkeypatch.chdir(tmp_path)
    exec(_blocks("## Use it on a URDF")[1], {"np": np, "nldob": nldob, "robot": robot})
    with warnings.catch_warnings():
        warnings.simplefilter("error", LogWarning)  # a position outside the URDF's limits is a LogWarning
        log = nldob.read_log(tmp_path / "run.npz", robot)
    assert len(log.t) > 1000


def test_quickstart_commands_are_fresh_and_ci_runs_the_readmes():
    """The two quickstart commands make different environments; CI's last line is the README's test command.

    The README states the fast subset (pytest -m "not slow") in that environment, and the marker is registered.
    """
    section = README.read_text(encoding="utf-8").split("## Quickstart", 1)[1].split("\n## ", 1)[0]
    commands = re.findall(r"```bash\n(.*?)\n```", section, re.S)
    made = [re.match(r"python3 -m venv (\S+) && ", command) for command in commands[:2]]
    assert all(made) and made[0][1] != made[1][1]  # type: ignore[index]
    ci = (README.parent / ".ci" / "run").read_text(encoding="utf-8").rstrip().splitlines()[-1]
    assert ci == commands[1] and ci.endswith("-m pytest")  # the full suite
    assert commands[2] == f'{made[1][1]}/bin/python -m pytest -m "not slow"'  # type: ignore[index]
    pyproject = (README.parent / "pyproject.toml").read_text(encoding="utf-8")
    assert re.search(r'^\s+"slow: ', pyproject, re.M)
