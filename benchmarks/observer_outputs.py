"""Every observer path's output on fixed logs, to compare two versions of nldob bit for bit.

Run from a checkout (and from a checkout of the other version), then compare::

    PYTHONPATH=src python benchmarks/observer_outputs.py write after.npz
    (cd ../nldob-before && PYTHONPATH=src python /path/to/observer_outputs.py write before.npz)
    python benchmarks/observer_outputs.py compare before.npz after.npz

For five robots (slider, UR5, Panda, continuous-joint double pendulum, floating
Solo12), with and without friction, both observers and every discretization:
``estimate``, the ``update`` loop, irregular times, mixed step lengths, output
saturation with an initial estimate, gain and step reassigned mid-run, an update
after an estimate, and joint-angle logs. Only the public API is used.
"""

from __future__ import annotations

import sys
import warnings

import numpy as np
import pinocchio as pin

import nldob

ROBOTS = {
    "slider": ("slider", False),
    "ur5": ("ur5", False),
    "panda": ("panda", False),
    "dpc": ("double_pendulum_continuous", False),
    "solo": ("solo12", True),
}
KINDS = (("ndob", ("backward_euler", "exact", "euler")), ("mom", ("exact", "backward_euler", "euler")))
DT = 1e-3


def _log(robot: nldob.RobotModel, samples: int = 60) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A smooth random log: q integrated from a random-walk v, random torques, one velocity exactly zero."""
    rng = np.random.default_rng(3)
    q, v = robot.random_configuration(rng), rng.normal(0.0, 0.5, robot.nv)
    Q, V = np.empty((samples, robot.nq)), np.empty((samples, robot.nv))
    for k in range(samples):
        Q[k], V[k] = q, v
        q = np.asarray(pin.integrate(robot.model, q, v * DT))
        v = v + rng.normal(0.0, 0.2, robot.nv)
    V[samples // 2, 0] = 0.0
    return Q, V, 2.0 * rng.normal(0.0, 1.0, (samples, robot.nv))


def outputs() -> dict[str, np.ndarray]:
    """Every path's output, by name."""
    out: dict[str, np.ndarray] = {}
    for key, (source, floating) in ROBOTS.items():
        for friction in (False, True):
            robot = nldob.load_robot(source, floating_base=floating)
            if friction:
                rng = np.random.default_rng(7)
                robot.set_friction(viscous=rng.uniform(0.01, 0.2, robot.nv), coulomb=rng.uniform(0.0, 0.1, robot.nv))
            Q, V, TAU = _log(robot)
            smallest = min(np.linalg.eigvalsh(robot.inertia(q))[0] for q in Q)
            t = np.cumsum(DT * np.random.default_rng(4).uniform(0.5, 1.5, len(Q)))
            for kind, discretizations in KINDS:
                for name in discretizations:

                    def make(kind=kind, name=name, robot=robot, smallest=smallest, **options):  # the loop's values
                        if kind == "ndob":
                            gain = smallest / DT / 3.0 if name == "euler" else 3.0 * smallest / DT
                            return nldob.NonlinearDisturbanceObserver(
                                robot, DT, gain=gain, discretization=name, on_unstable="warn", **options
                            )
                        return nldob.MomentumObserver(
                            robot, DT, gain=np.linspace(20, 200, robot.nv), discretization=name, **options
                        )

                    tag = f"{key}-{int(friction)}-{kind}-{name}"
                    obs = make()
                    out[f"{tag}-est"] = obs.estimate(Q, V, TAU)
                    obs.reset()
                    out[f"{tag}-upd"] = np.array([obs.update(q, v, tau) for q, v, tau in zip(Q, V, TAU)])
                    out[f"{tag}-irr"] = make().estimate(Q, V, TAU, t=t)
                    obs = make()
                    steps = np.where(np.arange(len(Q)) % 3 == 1, 2 * DT, DT)
                    out[f"{tag}-mixed"] = np.array(
                        [obs.update(q, v, tau, dt=None if s == DT else s) for q, v, tau, s in zip(Q, V, TAU, steps)]
                    )
                    obs = make(limit=0.5)
                    obs.reset(d0=np.full(robot.nv, 0.3))
                    out[f"{tag}-lim"] = np.array([obs.update(q, v, tau) for q, v, tau in zip(Q, V, TAU)])
                    obs, rows = make(), []
                    for k, (q, v, tau) in enumerate(zip(Q, V, TAU)):
                        if k == 20 and isinstance(obs, nldob.NonlinearDisturbanceObserver):
                            obs.gain, obs.dt = 1.5 * obs.gain, 0.8 * DT
                        elif k == 20 and isinstance(obs, nldob.MomentumObserver):
                            obs.gain = 80.0
                        rows.append(obs.update(q, v, tau))
                    out[f"{tag}-reassign"] = np.array(rows)
                    obs = make()
                    obs.estimate(Q[:-1], V[:-1], TAU[:-1])
                    out[f"{tag}-continued"] = obs.update(Q[-1], V[-1], TAU[-1])
                    if robot.accepts_joint_angles and robot.nq != robot.nv:
                        angles = np.array([robot.joint_angles(q) for q in Q])
                        out[f"{tag}-angles"] = make().estimate(angles, V, TAU)
    return out


def compare(before: str, after: str) -> str:
    """Which outputs of two files are identical, and the largest relative change of the others."""
    a, b = np.load(before), np.load(after)
    lines, same = [], 0
    for name in sorted(set(a.files) | set(b.files)):
        if name not in a.files or name not in b.files:
            lines.append(f"{name}: only in {'the first' if name in a.files else 'the second'} file")
        elif np.array_equal(a[name], b[name]):
            same += 1
        else:
            change = np.abs(a[name] - b[name]).max() / max(np.abs(a[name]).max(), 1e-300)
            lines.append(f"{name}: differs, max relative change {change:.3g}")
    return "\n".join([*lines, f"{same} identical, {len(lines)} not"])


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "write":
        warnings.simplefilter("ignore")  # forward Euler's warnings: the gains stay below its bound
        np.savez(sys.argv[2], **outputs())
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        print(compare(sys.argv[2], sys.argv[3]))
    else:
        sys.exit(__doc__)
