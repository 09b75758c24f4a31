"""The timing of velocities derived from positions: which torque to pair them with, and which scheme to use.

1. The paper's slider under random applied torques, nothing pushing: the
   spurious estimate of the NDOB fed backward- or central-difference
   velocities, paired with tau_{k-1} (today's observers) and with the matched
   torque of ``nldob.timing.matched_torque``, for gains c = 15 and 83.
2. The UR5 of the validation studies (payload, friction, slow sines, pushed on
   every joint) with a 2^19 counts/rev encoder: the estimate's RMS error over
   the RMS external torque for both schemes and both pairings, both
   observers at a 10 Hz bandwidth: the noise that decides the default scheme.

Run: ``python examples/velocity_timing.py [OUTPUT_DIR]`` (nothing is written; the argument is accepted
for the example runner).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import nldob
from nldob.apps.validation import studies
from nldob.timing import matched_torque

DT = 1e-3
SCHEMES = ("backward_difference", "central_difference")


def derived(Q: np.ndarray, v0: np.ndarray, scheme: str) -> np.ndarray:
    """Velocities from positions: backward differences (the first one given) or numpy.gradient."""
    if scheme == "backward_difference":
        return np.vstack([v0[np.newaxis], np.diff(Q, axis=0) / DT])
    return np.asarray(np.gradient(Q, DT, axis=0, edge_order=1))


def slider_table() -> None:
    """Spurious RMS estimate [N] of the slider's NDOB under random torques (0.5 N, white), exact positions.

    With the URDF's Coulomb friction (0.24 N) the slider sticks and slips (a third of the samples reverse
    velocity), and the sgn law evaluated at a derived velocity is an error the torque timing cannot fix;
    with viscous friction only, what is left once the torque is matched is that of the viscous term.
    """
    print("slider, random applied torques (sigma 0.5 N), no push: RMS spurious estimate [N]")
    print(f"{'friction':<16}  {'gain c':>6}  {'velocity':<20}  {'tau_{k-1}':>10}  {'matched':>10}")
    kicks = np.random.default_rng(0).normal(0.0, 0.5, 5001)
    kicks[0] = 0.0
    for label, coulomb in (("URDF (+Coulomb)", 0.24), ("viscous only", 0.0)):
        slider = nldob.load_robot("slider")
        slider.set_friction(coulomb=coulomb)
        run = nldob.simulate(slider, lambda t, q, v: np.array([kicks[round(t / DT)]]), lambda t: np.zeros(1),
                             [0.0], [0.0], 5.0, dt=DT)  # fmt: skip
        for gain in (15.0, 83.0):
            observer = nldob.NonlinearDisturbanceObserver(slider, gain=gain)
            for scheme in SCHEMES:
                V = derived(run.q, run.v[0], scheme)
                naive = observer.estimate(run.q, V, run.tau)[:-1]
                matched = observer.estimate(run.q, V, matched_torque(run.tau, scheme))[:-1]
                rms = [float(np.sqrt(np.mean(x**2))) for x in (naive, matched)]
                print(f"{label:<16}  {gain:>6g}  {scheme:<20}  {rms[0]:>10.4g}  {rms[1]:>10.4g}")


def ur5_table() -> None:
    """RMS error / RMS truth [%] on the validation UR5 with a 2^19 counts/rev encoder, 10 Hz observers."""
    robot = studies.plant()
    run = studies.run_plant(robot, 3.0, studies.joint_push)
    quantum = 2 * math.pi / 2**19
    Q = np.round(run.q / quantum) * quantum
    print("\nUR5 (validation plant), 2^19 counts/rev encoder, 10 Hz: RMS error / RMS external torque [%]")
    print(f"{'observer':<10}  {'velocity':<20}  {'tau_{k-1}':>10}  {'matched':>10}")
    for kind in ("ndob", "momentum"):
        observer = studies.observer_for_bandwidth(robot, kind, 10.0)
        exact = studies.relative_rms(observer.estimate(run.q, run.v, run.tau), run.d)
        print(f"{kind:<10}  {'sampled (exact)':<20}  {100 * exact:>10.2f}  {'':>10}")
        for scheme in SCHEMES:
            V = derived(Q, run.v[0], scheme)
            cells = []
            for torque in (run.tau, matched_torque(run.tau, scheme)):
                estimate = studies.observer_for_bandwidth(robot, kind, 10.0).estimate(Q, V, torque)
                cells.append(100 * studies.relative_rms(estimate, run.d))
            print(f"{kind:<10}  {scheme:<20}  {cells[0]:>10.2f}  {cells[1]:>10.2f}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("directory", nargs="?", default=None, help="unused (the example writes nothing)")
    parser.parse_args()
    slider_table()
    ur5_table()
