"""``nldob live`` against a simulated robot publishing joint states at 1 kHz over Zenoh from another process.

    PYTHONPATH=src python benchmarks/bench_live.py [--rate 1000] [--duration 10] [--robot ur5] [--frame tool0] [--plain]

Three processes on this host, peer to peer over TCP on localhost (rmw_zenoh's keys and attachment
unless ``--plain``):

- a **robot**: the UR5 (``--robot``) simulated by :func:`nldob.simulate` (RK4, tracking 0.5 Hz sines with a
  gravity-compensated PD, pushed by a known joint torque, a 1 s raised cosine every 2 s), computed before
  it starts and then published at ``--rate``, each message stamped with ``time.time_ns()`` as it is sent,
  as a robot driver stamps its joint states;
- ``nldob live --robot ur5 --rate 1000 --bandwidth 5 [--frame tool0] --stats`` (its final statistics line:
  latency from a joint state's stamp to the moment its estimate is published, percentiles over the run;
  CPU time of the whole process, Zenoh's threads included, per sample);
- this process, which subscribes to ``/external_effort`` and counts the estimates that arrive
  (lost = published - received).

Latency is measured on one clock (one host). Nothing here is a test: a shared machine's times are not
asserted anywhere; the load average is printed before and after.
"""

from __future__ import annotations

import argparse
import math
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

SOURCE = Path(__file__).resolve().parents[1] / "src"


def _port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def _trajectory(robot_name: str, duration: float, rate: float):
    import nldob

    robot = nldob.load_robot(robot_name)
    posture = np.array([0.0, -1.2, 1.4, -1.8, -1.571, 0.0])[: robot.nv]
    omega = 2 * math.pi * 3.0

    def controller(t, q, v):
        reference = posture + 0.2 * np.sin(2 * math.pi * 0.5 * t + np.arange(robot.nv))
        return robot.gravity(q) + robot.inertia(q) @ (omega**2 * (reference - q) - 2 * omega * v)

    def push(t):
        phase = t % 2.0
        size = np.linspace(2.0, 0.2, robot.nv)
        return size * (0.5 - 0.5 * math.cos(2 * math.pi * phase)) if phase < 1.0 else np.zeros(robot.nv)

    run = nldob.simulate(robot, controller, push, posture, np.zeros(robot.nv), duration, dt=1.0 / rate, substeps=2)
    return robot, run


def robot_process(args: argparse.Namespace) -> None:
    """Publish the simulated joint states at the rate, then print how many were sent."""
    from nldob.live import wire
    from nldob.live.zenoh_transport import ZenohTransport

    robot, run = _trajectory(args.robot, args.duration, args.rate)
    encoder = wire.EffortEncoder(robot.dof_names)
    with ZenohTransport(ros=not args.plain, connect=[args.endpoint], node="robot", domain_id=7) as transport:
        publish = transport.publisher("/joint_states", wire.JOINT_STATE)
        time.sleep(args.settle)
        period = 1.0 / args.rate
        start = time.perf_counter()
        for k in range(len(run.t)):
            while time.perf_counter() < start + k * period:
                pass  # a spin: sleep's granularity would make the rate uneven
            stamp = time.time_ns()
            publish(encoder.encode(stamp, run.q[k], run.v[k], run.tau[k]), stamp)
        elapsed = time.perf_counter() - start
        time.sleep(1.0)
    print(f"published {len(run.t)} in {elapsed:.3f} s ({len(run.t) / elapsed:.1f} Hz)", flush=True)


def main() -> None:
    """Start nldob live and the robot, count the estimates, print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--robot", default="ur5")
    parser.add_argument("--plain", action="store_true")
    parser.add_argument("--frame", default=None, help="also publish the wrench at this frame (e.g. tool0)")
    parser.add_argument("--settle", type=float, default=3.0, help=argparse.SUPPRESS)
    parser.add_argument("--robot-process", dest="endpoint", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.endpoint is not None:
        robot_process(args)
        return
    from nldob.live import wire
    from nldob.live.loop import EFFORT_TOPIC
    from nldob.live.zenoh_transport import ZenohTransport

    env = {**os.environ, "PYTHONPATH": str(SOURCE)}
    endpoint = f"tcp/127.0.0.1:{_port()}"
    print(f"load average before: {os.getloadavg()}")
    live_command = [sys.executable, "-m", "nldob.apps.cli", "live", "--robot", args.robot, "--rate", str(args.rate)]
    live_command += ["--bandwidth", "5", "--listen", endpoint, "--domain-id", "7", "--stats", "1"]
    live_command += ["--frame", args.frame] if args.frame else []
    live_command += ["--duration", str(args.duration + args.settle + 40)] + (["--plain"] if args.plain else [])
    live = subprocess.Popen(live_command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    time.sleep(2.0)
    received: list[int] = []
    with ZenohTransport(ros=not args.plain, connect=[endpoint], node="counter", domain_id=7) as transport:
        transport.subscribe(EFFORT_TOPIC, wire.JOINT_STATE, lambda payload, _: received.append(len(payload)))
        robot_command = [sys.executable, __file__, "--robot-process", endpoint, "--rate", str(args.rate)]
        robot_command += ["--duration", str(args.duration), "--robot", args.robot, "--settle", str(args.settle)]
        robot_command += ["--plain"] if args.plain else []
        published = subprocess.run(robot_command, env=env, capture_output=True, text=True, check=True).stdout
        time.sleep(1.0)
    live.terminate()
    lines = live.communicate(timeout=60)[0].strip().splitlines()
    print(f"robot: {published.strip()}")
    print(f"received {len(received)} estimates on /external_effort")
    print("nldob live, last statistics:", lines[-1] if lines else "(none)")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
