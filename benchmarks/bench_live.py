"""``nldob live`` against a simulated robot publishing joint states at 1 kHz over Zenoh from another process.

    PYTHONPATH=src python benchmarks/bench_live.py [--duration 10] [--frame tool0] [--plain]
    PYTHONPATH=src python benchmarks/bench_live.py --events [--pushes 8] [--stamps sent]

Three processes on this host, peer to peer over TCP on localhost (rmw_zenoh's keys and attachment
unless ``--plain``):

- a **robot** publishing precomputed joint states at ``--rate`` (1 kHz), each message stamped with
  its sample's time on the wall clock (``time.time_ns()`` at the start plus the sample's scheduled time),
  as a robot driver stamps a joint state when it is measured; ``--stamps sent`` stamps each message
  with ``time.time_ns()`` as it is sent instead, which bunches the stamps after every stall of this
  process (the extra events of docs/speed.md's first runs: ``nldob live`` counts those steps ``short``);
- ``nldob live --robot ur5 --rate 1000 --bandwidth 10 [--frame tool0] [--events CALIBRATION] --stats 1``
  (its final statistics line: latency from a joint state's stamp to the moment its estimate is
  published, percentiles over the run; CPU time of the whole process, Zenoh's threads included, per
  sample);
- this process, which counts the estimates on ``/external_effort`` (lost = published - received) and
  keeps the ``/contact_events`` messages with their arrival times.

The samples: without ``--events``, the UR5 simulated by :func:`nldob.simulate` (RK4, 0.5 Hz sines under
a gravity-compensated PD, a 1 s raised-cosine joint torque every 2 s) for ``--duration`` seconds. With
``--events``, the MuJoCo validation model of ``nldob validate``'s contact study
(:mod:`nldob.apps.validation.contact_eval`: the UR5 with joint friction, measurement noise, random
smooth motion): 60 s of contact-free motion calibrate the detector offline
(``ContactDetector.calibrate``, 1 false event per minute, saved with
:func:`nldob.contact.saved.save_calibration`), then ``--pushes`` logs of 3 s, each with one push of 20–60 N
on a random link, are published one after the other with a 1 s pause between them (longer than
``--reset-after``: the observer and detector restart at each log). The detection latency of a push is
from the stamp of its first sample with force to the arrival here of its ``"declared"`` event (and, in
stream time, the event's ``detected`` minus that stamp).

Latency is measured on one clock (one host); from the sample's stamp, it includes the robot process's
own lateness in sending. Nothing here is a test: a shared machine's times are not asserted anywhere; the
load average is printed before and after.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SOURCE = Path(__file__).resolve().parents[1] / "src"
PAUSE = 1.0  # s between the logs of --events


def _port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def _sines(robot_name: str, duration: float, rate: float) -> dict[str, np.ndarray]:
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
    return {"q": run.q, "v": run.v, "tau": run.tau, "log": np.zeros(len(run.t), dtype=int), "onsets": np.empty(0)}


def _pushes(count: int, folder: Path) -> tuple[dict[str, np.ndarray], list[dict[str, object]]]:
    """The contact study's calibration (saved to folder/detector.json) and push logs, joined for publishing."""
    import nldob
    from nldob.apps.validation.contact_eval import ContactStudy, simulate_logs
    from nldob.contact import ContactDetector
    from nldob.contact.saved import save_calibration

    study = ContactStudy(calibration_s=60.0, validation_s=0.0, free_log_s=30.0, pushes=count, push_log_s=3.0)
    logs = simulate_logs(study)
    robot = nldob.load_robot("ur5")
    detector = ContactDetector.calibrate(robot, logs.calibration, bandwidth=10.0, false_alarm_rate=1.0, geometry=False)
    save_calibration(folder / "detector.json", detector)
    parts = [push.log for push in logs.pushes]
    onsets = np.array([int(np.searchsorted(push.log.t, push.push.onset)) for push in logs.pushes])
    truth = [
        {
            "link": push.push.link,
            "force_n": float(np.linalg.norm(push.push.force)),
            "offline": [(event.kind, event.link, event.detected) for event in detector.events(push.log)],
        }
        for push in logs.pushes
    ]
    samples = {
        "q": np.concatenate([log.position for log in parts]),
        "v": np.concatenate([log.velocity for log in parts]),
        "tau": np.concatenate([log.effort for log in parts]),
        "log": np.concatenate([np.full(len(log), i) for i, log in enumerate(parts)]),
        "onsets": onsets,
    }
    return samples, truth


def robot_process(args: argparse.Namespace) -> None:
    """Publish the samples of the .npz at the rate; print the stamps of the first sample of each push."""
    import nldob
    from nldob.live import wire
    from nldob.live.zenoh_transport import ZenohTransport

    data = np.load(args.samples)
    q, v, tau, log, onsets = data["q"], data["v"], data["tau"], data["log"], data["onsets"]
    robot = nldob.load_robot(args.robot)
    encoder = wire.EffortEncoder(robot.dof_names)
    onset_stamps: list[int] = []
    with ZenohTransport(ros=not args.plain, connect=[args.endpoint], node="robot", domain_id=7) as transport:
        publish = transport.publisher("/joint_states", wire.JOINT_STATE)
        time.sleep(args.settle)
        period = 1.0 / args.rate
        start, first_of_log, pauses = time.perf_counter(), 0, 0.0
        start_ns = time.time_ns()
        for k in range(len(q)):
            if k and log[k] != log[k - 1]:
                first_of_log, pauses = k, pauses + PAUSE
            while time.perf_counter() < start + k * period + pauses:
                pass  # a spin: sleep's granularity would make the rate uneven
            stamp = time.time_ns() if args.stamps == "sent" else start_ns + round((k * period + pauses) * 1e9)
            publish(encoder.encode(stamp, q[k], v[k], tau[k]), stamp)
            if onsets.size and k - first_of_log == onsets[log[k]]:
                onset_stamps.append(stamp)
        elapsed = time.perf_counter() - start - pauses
        time.sleep(1.0)
    print(json.dumps({"published": len(q), "seconds": elapsed, "onsets": onset_stamps}), flush=True)


def main() -> None:
    """Start nldob live and the robot, count the estimates and events, print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--robot", default="ur5")
    parser.add_argument("--plain", action="store_true")
    parser.add_argument("--frame", default=None, help="also publish the wrench at this frame (e.g. tool0)")
    parser.add_argument("--events", action="store_true", help="the MuJoCo contact study's pushes, detected live")
    parser.add_argument("--pushes", type=int, default=8)
    parser.add_argument(
        "--stamps", choices=("sample", "sent"), default="sample", help="stamp at the sample's time or when sent"
    )
    parser.add_argument("--settle", type=float, default=3.0, help=argparse.SUPPRESS)
    parser.add_argument("--robot-process", dest="endpoint", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--samples", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.endpoint is not None:
        robot_process(args)
        return
    from nldob.live import wire
    from nldob.live.loop import EFFORT_TOPIC, EVENTS_TOPIC
    from nldob.live.zenoh_transport import ZenohTransport

    folder = Path(tempfile.mkdtemp(prefix="bench_live_"))
    started = time.perf_counter()
    samples, truth = _pushes(args.pushes, folder) if args.events else (_sines(args.robot, args.duration, args.rate), [])
    np.savez(folder / "samples.npz", **samples)
    print(f"samples ready in {time.perf_counter() - started:.0f} s ({len(samples['q'])} samples)")
    env = {**os.environ, "PYTHONPATH": str(SOURCE)}
    endpoint = f"tcp/127.0.0.1:{_port()}"
    print(f"load average before: {os.getloadavg()}")
    live_command = [sys.executable, "-m", "nldob.apps.cli", "live", "--robot", args.robot, "--rate", str(args.rate)]
    live_command += ["--bandwidth", "10", "--listen", endpoint, "--domain-id", "7", "--stats", "1"]
    live_command += ["--frame", args.frame] if args.frame else []
    live_command += ["--events", str(folder / "detector.json")] if args.events else []
    live_command += ["--duration", str(len(samples["q"]) / args.rate + args.pushes * PAUSE + args.settle + 40)]
    live_command += ["--plain"] if args.plain else []
    live = subprocess.Popen(live_command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    time.sleep(2.0)
    received: list[int] = []
    events: list[tuple[int, dict[str, object]]] = []
    with ZenohTransport(ros=not args.plain, connect=[endpoint], node="counter", domain_id=7) as transport:
        transport.subscribe(EFFORT_TOPIC, wire.JOINT_STATE, lambda payload, _: received.append(len(payload)))
        transport.subscribe(
            EVENTS_TOPIC, wire.STRING, lambda payload, at: events.append((at, json.loads(wire.decode_string(payload))))
        )
        robot_command = [sys.executable, __file__, "--robot-process", endpoint, "--rate", str(args.rate)]
        robot_command += ["--robot", args.robot, "--settle", str(args.settle), "--samples", str(folder / "samples.npz")]
        robot_command += ["--stamps", args.stamps]
        robot_command += ["--plain"] if args.plain else []
        done = subprocess.run(robot_command, env=env, capture_output=True, text=True, check=True)
        published = json.loads(done.stdout.strip().splitlines()[-1])
        time.sleep(1.0)
    live.terminate()
    lines = live.communicate(timeout=60)[0].strip().splitlines()
    seconds = published["seconds"]
    print(f"robot: published {published['published']} in {seconds:.3f} s ({published['published'] / seconds:.1f} Hz)")
    print(f"received {len(received)} estimates on /external_effort")
    print("nldob live, last statistics:", lines[-1] if lines else "(none)")
    if args.events:
        declared = [(at, event) for at, event in events if event["phase"] == "declared"]
        offline = sum(len(push["offline"]) for push in truth)  # type: ignore[arg-type]
        print(f"{len(declared)} event(s) declared for {len(truth)} pushes ({offline} offline on the same logs):")
        for number, (onset, push) in enumerate(zip(published["onsets"], truth, strict=True)):
            after = [(at, e) for at, e in declared if onset <= at and float(e["detected"]) * 1e9 >= onset - 1e6]
            ends = published["onsets"][number + 1] if number + 1 < len(truth) else math.inf
            after = [(at, e) for at, e in after if float(e["detected"]) * 1e9 < ends]
            if not after:
                print(f"  push {number + 1} ({push['link']}, {push['force_n']:.0f} N): not detected")
                continue
            at, event = after[0]
            stream_ms = (float(event["detected"]) * 1e9 - onset) * 1e-6
            print(
                f"  push {number + 1} ({push['link']}, {push['force_n']:.0f} N): declared {event['kind']} on "
                f"{event['link']}, {stream_ms:.1f} ms after the onset's stamp, received {(at - onset) * 1e-6:.1f} ms"
            )
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
