"""Block runs per sample against one ``pinocchio.aba`` on the Panda, and where the momentum block's time goes.

Run from a checkout (also from an older one: without ``update_block`` the
irregular runs are timed as ``estimate(..., t=...)``, its per-sample path then)::

    PYTHONPATH=src python benchmarks/bench_blocks.py [repeats]

Rows: ``estimate`` at the default step, ``update_block`` with a step per sample
(all equal to dt: the folded path) and with jittered stamps (1 ms +- 20 us,
uniform: every step unfolded), then the parts of the momentum block (the terms
p = D v, C^T v, G and the filter) timed alone. Minimum per sample over the
round-robin repeats, as ``nldob bench``; the ratios are to the aba of the same run.
"""

from __future__ import annotations

import itertools
import sys

import numpy as np
import pinocchio as pin

import nldob
from nldob.apps.bench.suite import observers
from nldob.apps.bench.timing import per_sample, sample_log

SAMPLES = 2000
DT = 1e-3


def main(repeat: int = 9) -> str:
    """The table as text."""
    robot = nldob.load_robot("panda")
    Q, V, TAU = sample_log(robot, SAMPLES, dt=DT)
    uniform = np.full(SAMPLES, DT)
    jittered = DT + np.random.default_rng(0).uniform(-2e-5, 2e-5, SAMPLES)
    model, data = robot.model, robot.model.createData()
    rows = list(zip(Q, V, TAU, strict=True))

    def floor() -> None:
        for q, v, tau in rows:
            pin.aba(model, data, q, v, tau)

    runs = [("pinocchio.aba", floor)]
    for name, obs in observers(robot, DT).items():
        if name == "ndob exact":  # sample by sample in every path
            continue
        runs.append((f"{name} estimate", lambda obs=obs: obs.estimate(Q, V, TAU)))
        if hasattr(obs, "update_block"):
            runs.append((f"{name} update_block, dt per sample", lambda obs=obs: _block(obs, Q, V, TAU, uniform)))
            runs.append((f"{name} update_block, jittered", lambda obs=obs: _block(obs, Q, V, TAU, jittered)))
        else:
            t = np.cumsum(jittered)
            runs.append((f"{name} estimate(t=jittered)", lambda obs=obs, t=t: obs.estimate(Q, V, TAU, t=t)))
    runs += _momentum_parts(robot, Q, V)
    timings = per_sample(runs, SAMPLES, repeat)
    aba = timings[0].minimum
    lines = [f"panda: one pinocchio.aba {aba * 1e6:.2f} us"]
    lines += [f"  {t.name:<50} {t.minimum * 1e6:7.2f} us {t.minimum / aba:6.2f} x aba" for t in timings[1:]]
    return "\n".join(lines)


def _block(obs: nldob.Observer, Q: np.ndarray, V: np.ndarray, TAU: np.ndarray, steps: np.ndarray) -> None:
    obs.reset()
    obs.update_block(Q, V, TAU, steps)


def _momentum_parts(robot: nldob.RobotModel, Q: np.ndarray, V: np.ndarray) -> list[tuple[str, object]]:
    """The Pinocchio calls of MomentumTerms.rows and the filter loop, each alone."""
    model, data = robot.model, robot.model.createData()
    inertial = model.copy()
    inertial.gravity = pin.Motion.Zero()
    pool = pin.ModelPool(inertial, 1)
    zeros = np.zeros_like(V)
    keep, driven, out = np.full(robot.nv, 0.95), 0.05 * V, np.empty_like(V)

    def momentum() -> None:
        pin.rneaInParallel(1, pool, Q.T, zeros.T, V.T)

    def coriolis() -> None:
        for q, v in zip(Q, V, strict=True):
            v.dot(pin.computeCoriolisMatrix(model, data, q, v))

    def gravity() -> None:
        for q in Q:
            pin.computeGeneralizedGravity(model, data, q)

    def filtered() -> None:  # the loop of momentum_steps.filtered: two vector operations per sample
        r = keep
        for d, k, o in zip(driven, itertools.repeat(keep), out):
            r = np.add(np.multiply(k, r), d, o)

    return [
        ("  part: p = D v (batched RNEA)", momentum),
        ("  part: C^T v (computeCoriolisMatrix, dot)", coriolis),
        ("  part: G (computeGeneralizedGravity)", gravity),
        ("  part: the filter, per sample", filtered),
    ]


if __name__ == "__main__":
    print(main(int(sys.argv[1]) if len(sys.argv) > 1 else 9))
