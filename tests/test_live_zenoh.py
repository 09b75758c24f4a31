"""nldob live over a real Zenoh session: two processes on localhost, and the command without Zenoh installed."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from _logs import pushed_ur5
from _robots import robot

from nldob.live import wire
from nldob.live.loop import EFFORT_TOPIC, LiveEstimator
from nldob.live.transport import InProcess

SOURCE = Path(__file__).resolve().parents[1] / "src"


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(SOURCE)}


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@pytest.mark.slow
@pytest.mark.parametrize("plain", [False, True])
def test_two_processes_over_zenoh_give_the_in_process_estimate(plain):
    """Joint states published here reach `nldob live` in another process, and its estimates come back.

    They equal the in-process estimator's of the same samples, stamped with their joint states' stamps
    (rmw_zenoh keys, or the plain key space).
    """
    pytest.importorskip("zenoh")
    from nldob.live import zenoh_transport

    port = _free_port()
    ur5, run = robot("ur5"), pushed_ur5()
    n = 200
    command = [sys.executable, "-m", "nldob.apps.cli", "live", "--robot", "ur5", "--rate", "1000", "--gain", "30"]
    command += ["--listen", f"tcp/127.0.0.1:{port}", "--domain-id", "41", "--duration", "25"]
    command += ["--plain"] if plain else []
    live = subprocess.Popen(command, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert live.stderr is not None  # stderr=PIPE
    received: list[bytes] = []
    try:
        with zenoh_transport.ZenohTransport(
            ros=not plain, domain_id=41, connect=[f"tcp/127.0.0.1:{port}"], node="robot"
        ) as transport:
            transport.subscribe(EFFORT_TOPIC, wire.JOINT_STATE, lambda payload, _: received.append(payload))
            publish = transport.publisher("/joint_states", wire.JOINT_STATE)
            encoder = wire.EffortEncoder(ur5.dof_names)
            stamps = [1_700_000_000_000_000_000 + k * 1_000_000 for k in range(n)]
            deadline = time.monotonic() + 20
            while not received and time.monotonic() < deadline:  # until nldob live is up and answering
                publish(encoder.encode(stamps[0], run.q[0], run.v[0], run.tau[0]), stamps[0])
                time.sleep(0.05)
            assert received, "nldob live never answered: " + live.stderr.read() if live.poll() is not None else ""
            for k in range(1, n):
                publish(encoder.encode(stamps[k], run.q[k], run.v[k], run.tau[k]), stamps[k])
                time.sleep(0.001)
            deadline = time.monotonic() + 10
            while len(received) < n and time.monotonic() < deadline:
                time.sleep(0.05)
    finally:
        live.terminate()
        out, err = live.communicate(timeout=30)
    assert len(received) == n, (out, err)
    effort = [wire.decode_joint_state(payload) for payload in received]
    assert [m.stamp_ns for m in effort] == stamps
    reference = InProcess()
    estimator = LiveEstimator(ur5, 30.0, 1e-3, reference.publisher(EFFORT_TOPIC, wire.JOINT_STATE))
    for k in range(n):
        estimator.take(wire.EffortEncoder(ur5.dof_names).encode(stamps[k], run.q[k], run.v[k], run.tau[k]))
    expected = [wire.decode_joint_state(payload).effort for payload, _ in reference.taken(EFFORT_TOPIC)]
    assert np.array_equal([m.effort for m in effort], expected)
    assert "repeated" in err and "estimated 200" in err  # the final statistics; the start-up repeats were dropped


@pytest.mark.slow
def test_nldob_works_without_zenoh():
    """With zenoh not importable, `import nldob` and `nldob --help` work and `nldob live` says how to install it."""
    block = "import sys; sys.modules['zenoh'] = None; "
    for code in ("import nldob, nldob.live.loop", "from nldob.apps.cli import main; main(['--help'])"):
        done = subprocess.run([sys.executable, "-c", block + code], env=_env(), capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
    live = "from nldob.apps.cli import main; raise SystemExit(main(['live', '--robot', 'slider', '--rate', '100', "
    live += "'--gain', '10', '--duration', '0.1']))"
    done = subprocess.run([sys.executable, "-c", block + live], env=_env(), capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr.strip().splitlines() == [
        'nldob live: error: the live transports need Zenoh: pip install "nldob[live]" (the eclipse-zenoh package)'
    ]
