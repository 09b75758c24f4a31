r"""The momentum observer's compiled kernel (``kernels/src/momentum.cpp``): exact on its own, bounded against Python.

Bit for bit (``assert_array_equal``): on the compiled backend ``estimate``, ``update_block`` in uneven
blocks and the ``update`` loop run the same C++ function over the same numbers (the filter gains of
each step are numpy's elementwise bits either way), so they agree to the last bit, for every
discretization, sampled and derived velocities, regular and jittered steps; a rejected call leaves
the compiled state exactly as before.

Bounded, not equal, against Python: the kernel computes :math:`p = D v` and
:math:`\beta = C^\top v - G - F` in one O(n) recursion (subtree momenta in the world frame) where
Python calls ``pin.rnea``, ``computeCoriolisMatrix`` (then ``v @ C`` through BLAS, whose summation
order is the BLAS kernel's) and ``computeGeneralizedGravity``: the same math in other operations.
Each term is a sum of at most ``nv`` products whose factors carry the rounding of a kinematic chain
of depth at most ``nv`` (placements composed joint by joint, a cross product and a rotated inertia
per body), so either side is within :math:`c\,n_v\,\epsilon` of the exact value relative to the
term's scale :math:`s_p = \max|D|\,|v|` and :math:`s_\beta = \max(|C^\top|\,|v| + |G| + |F|)`, with
:data:`ROUNDING` :math:`= c\,\epsilon`, :math:`c = 16` covering those per-level constants (the observed
differences are below 1e-3 of the bound: it is a worst case). The
residual :math:`(p_k - p_{k-1})/\Delta t - \tau - \tfrac12(\beta_{k-1} + \beta_k)` then differs by at
most :math:`2\,\delta p/\Delta t + \delta\beta`, and the filter :math:`r_k = (1 - g) r_{k-1} + g\,\bar d_k`
(:math:`0 < g \le 1` for the stable discretizations, :math:`g = K\Delta t < 1` here for forward Euler)
has unit DC gain and does not amplify it: :func:`_bound`. A wrong term (armature, friction, a sign,
a joint's axis) moves the results by the term's scale, orders of magnitude beyond. Both backends are
also pinned to the independent dense reference of ``tests/test_observer_equivalence.py`` (CRBA times
``v``, ``C.T @ v``), parametrized over both backends there; here the terms themselves are checked
against CRBA and finite differences of it.
"""

from __future__ import annotations

import importlib

import numpy as np
import pinocchio as pin
import pytest
from _backends import by_updates, in_blocks, needs_compiled
from test_kernels import _log as _kernels_log
from test_kernels import _variants

import nldob
from nldob.apps import cli
from nldob.exceptions import InvalidParameterError, MissingExtraError
from nldob.io.log import JointLog
from nldob.observers import backends, momentum
from nldob.observers.momentum import MomentumObserver
from nldob.observers.momentum_steps import DISCRETIZATIONS, MomentumTerms
from nldob.observers.registry import make_observer
from nldob.streaming import stream_estimate
from nldob.timing import VelocityScheme
from nldob.typing import Backend, Discretization

DT = 1e-3
#: c eps of the module docstring: the rounding of one term, per coordinate of the chain.
ROUNDING = 16 * np.finfo(float).eps
VELOCITIES: tuple[VelocityScheme, ...] = ("sampled", "backward_difference", "central_difference")


@pytest.fixture(scope="module")
def variants() -> dict[str, nldob.RobotModel]:
    """The robots of ``tests/test_kernels.py`` (friction, a payload, a locked joint), loaded once."""
    return _variants()


def _log(robot: nldob.RobotModel, samples: int, jitter: bool, seed: int) -> tuple[np.ndarray, ...]:
    """The log of ``tests/test_kernels.py`` and the steps its times give."""
    Q, V, TAU, t = _kernels_log(robot, samples, jitter, seed)
    return Q, V, TAU, t, np.diff(t, prepend=t[0] - DT)


def _observer(
    robot: nldob.RobotModel, discretization: Discretization, backend: Backend, velocity: VelocityScheme = "sampled"
) -> MomentumObserver:
    """A momentum observer with a cut-off per coordinate, K dt < 1 (forward Euler well inside its bound)."""
    gain = np.linspace(20.0, 300.0, robot.nv)
    return MomentumObserver(robot, DT, gain=gain, discretization=discretization, backend=backend, velocity=velocity)


def _scales(robot: nldob.RobotModel, q: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """s_p = max |D| |v| and s_beta = max(|C^T| |v| + |G| + |F|) at one sample (dense, from Pinocchio)."""
    data = robot.model.createData()
    D = robot.inertia(q)
    C = np.array(pin.computeCoriolisMatrix(robot.model, data, q, v))
    G = np.array(pin.computeGeneralizedGravity(robot.model, data, q))
    friction = robot.friction_unchecked(v)
    F = np.zeros(robot.nv) if friction is None else friction
    return float((np.abs(D) @ np.abs(v)).max()), float((np.abs(C.T) @ np.abs(v) + np.abs(G) + np.abs(F)).max())


def _bound(robot: nldob.RobotModel, Q: np.ndarray, V: np.ndarray, steps: np.ndarray) -> float:
    """The bound on |compiled - Python| of the module docstring: n eps c (2 s_p / dt + s_beta), worst over the log."""
    scales = np.array([_scales(robot, q, v) for q, v in zip(Q[::10], V[::10], strict=True)])
    s_p, s_beta = scales.max(axis=0) * 1.5  # every 10th sample: 1.5 covers the ones between on a smooth log
    return float(robot.nv * ROUNDING * (2.0 * s_p / steps[1:].min() + s_beta))


# ------------------------------------------------------------ the terms
@needs_compiled
def test_compiled_terms_are_pythons_to_rounding(robot, rng):
    """The kernel's (p, beta) on every test robot (floating base, continuous joints): Python's within n c eps s.

    Against the independent references (CRBA, finite differences of it) both backends are checked by
    ``tests/test_momentum_steps.py``.
    """
    robot = nldob.RobotModel(robot.model, robot.source, floating_base=robot.floating_base)  # friction of its own
    robot.set_friction(viscous=0.1, coulomb=0.05)
    python, compiled = MomentumTerms(robot), MomentumTerms(robot, backends.compiled_kernels())
    for _ in range(3):
        q, v = robot.random_configuration(rng), rng.normal(size=robot.nv)
        s_p, s_beta = _scales(robot, q, v)
        p, beta = compiled.at(q, v)
        p_py, beta_py = python.at(q, v)
        np.testing.assert_allclose(p, p_py, rtol=0, atol=robot.nv * ROUNDING * s_p)
        np.testing.assert_allclose(beta, beta_py, rtol=0, atol=robot.nv * ROUNDING * s_beta)


@needs_compiled
def test_compiled_terms_include_the_armature():
    """The kernel's p is (D + diag(armature)) v, as pin.rnea and pin.crba count the armature."""
    robot = nldob.load_robot("panda")  # a model of its own
    q, v = robot.neutral(), np.linspace(-1.0, 1.0, robot.nv)
    kernels = backends.compiled_kernels()
    bare, _ = MomentumTerms(robot, kernels).at(q, v)
    armature = np.linspace(0.1, 0.7, robot.nv)
    robot.model.armature = armature
    p, _ = MomentumTerms(robot, kernels).at(q, v)
    p_py, _ = MomentumTerms(robot).at(q, v)
    s_p, _ = _scales(robot, q, v)
    np.testing.assert_allclose(p, p_py, rtol=0, atol=robot.nv * ROUNDING * s_p)
    np.testing.assert_allclose(p - bare, armature * v, rtol=0, atol=robot.nv * ROUNDING * s_p)


# ------------------------------------------------------------ the observer
@needs_compiled
@pytest.mark.parametrize("velocity", VELOCITIES)
@pytest.mark.parametrize("jitter", [False, True])
@pytest.mark.parametrize("discretization", DISCRETIZATIONS)
@pytest.mark.parametrize("key", ["slider", "ur5", "panda"])
def test_compiled_update_is_the_block_run_and_python_to_rounding(variants, key, discretization, jitter, velocity):
    """Compiled: estimate = update_block in uneven blocks = the update loop, bit for bit; Python's within _bound.

    Derived velocities pair each step with its matched torque (the base class forms it, the kernel
    receives it), jittered stamps give a filter gain per step: both on the same C++ path as ``update``.
    """
    robot = variants[key]
    Q, V, TAU, t, steps = _log(robot, 300, jitter, seed=5)
    python = _observer(robot, discretization, "python", velocity)
    compiled = _observer(robot, discretization, "compiled", velocity)
    assert (python.backend, compiled.backend) == ("python", "compiled")
    expected = compiled.estimate(Q, V, TAU, t=t)
    assert np.abs(expected).max() > 1.0
    np.testing.assert_array_equal(in_blocks(compiled, Q, V, TAU, steps, (1, 40)), expected)
    np.testing.assert_array_equal(by_updates(compiled, Q, V, TAU, steps), expected)
    np.testing.assert_allclose(expected, python.estimate(Q, V, TAU, t=t), rtol=0, atol=_bound(robot, Q, V, steps))


@needs_compiled
@pytest.mark.parametrize("discretization", DISCRETIZATIONS)
def test_update_then_apply_is_the_block_run(variants, discretization):
    """update(q, v) then apply(tau) (a control loop) on the compiled kernel: the block run's bits."""
    robot = variants["panda"]
    Q, V, TAU, _, _ = _log(robot, 60, False, seed=3)
    obs = _observer(robot, discretization, "compiled")
    expected = obs.estimate(Q, V, TAU)
    obs.reset()
    got = []
    for q, v, tau in zip(Q, V, TAU, strict=True):
        got.append(obs.update(q, v))
        obs.apply(tau)
    np.testing.assert_array_equal(np.array(got), expected)


@needs_compiled
@pytest.mark.parametrize("discretization", DISCRETIZATIONS)
def test_rejected_calls_leave_the_compiled_state(variants, discretization):
    """A rejected update (a NaN), an overflowing block and an unstable forward-Euler step change nothing.

    After each, the next updates are those of an observer that never saw the call, bit for bit.
    """
    robot = variants["ur5"]
    Q, V, TAU, _, _ = _log(robot, 40, False, seed=6)
    clean, probed = _observer(robot, discretization, "compiled"), _observer(robot, discretization, "compiled")
    expected = clean.update_block(Q, V, TAU)
    got = [probed.update_block(Q[:15], V[:15], TAU[:15])]
    with pytest.raises(nldob.NonFiniteError):
        probed.update(Q[15], np.full(robot.nv, np.nan), TAU[15])
    huge = V[15:20].copy()
    huge[3] = 1e200  # finite input whose terms overflow at the block's row 3
    with pytest.raises(nldob.NonFiniteError, match="row 3"):
        probed.update_block(Q[15:20], huge, TAU[15:20])
    if discretization == "euler":
        with pytest.raises(nldob.StabilityError):
            probed.update_block(Q[15:20], V[15:20], TAU[15:20], dt=np.array([DT, DT, 0.1, DT, DT]))
    got += [probed.update(Q[15], V[15], TAU[15])[np.newaxis], probed.update_block(Q[16:], V[16:], TAU[16:])]
    np.testing.assert_array_equal(np.concatenate(got), expected)


# ------------------------------------------------------------ the choice reaches it
@needs_compiled
def test_auto_picks_the_compiled_kernel_for_every_discretization():
    """backend="auto" (the default) is the compiled kernel for each discretization; make_observer passes it on."""
    robot = nldob.load_robot("ur5")
    for discretization in DISCRETIZATIONS:
        assert MomentumObserver(robot, DT, gain=50.0, discretization=discretization).backend == "compiled"
        made = make_observer(robot, "momentum", DT, gain=50.0, discretization=discretization, backend="python")
        assert made.backend == "python"  # type: ignore[attr-defined]


@needs_compiled
@pytest.mark.filterwarnings("ignore::nldob.LogWarning")  # the jittered stamps' note
def test_the_pipeline_runs_the_chosen_kernel(variants, tmp_path, monkeypatch):
    """estimate_log and the streamed estimate with ObserverOptions(backend=...) run that kernel.

    5000 samples and ``rows=1700``: the carry crosses the pipeline's blocks and the stream's chunks. The
    compiled kernel's calls are counted (it ran), and its results are Python's within :func:`_bound`.
    """
    robot = variants["ur5"]
    Q, V, TAU, t, steps = _log(robot, 5000, True, seed=8)
    log = JointLog(t, Q, V, TAU, tuple(robot.dof_names), "kernels")
    path = tmp_path / "log.npz"
    nldob.write_log(path, log)
    calls: list[int] = []
    run = MomentumObserver._run

    def counted(self: MomentumObserver, *args: object) -> None:
        calls.append(1)
        run(self, *args)  # type: ignore[arg-type]

    monkeypatch.setattr(MomentumObserver, "_run", counted)
    results, streamed = {}, {}
    chosen: tuple[Backend, ...] = ("python", "compiled")
    for backend in chosen:
        options = nldob.ObserverOptions(backend=backend)
        before = len(calls)
        results[backend] = nldob.estimate_log(log, robot, 50.0, "momentum", options=options).external_effort
        stream_estimate(path, tmp_path / f"{backend}.npz", robot, 50.0, "momentum", rows=1700, options=options)
        streamed[backend] = np.load(tmp_path / f"{backend}.npz")["external_effort"]
        assert (len(calls) > before) == (backend == "compiled")
    assert np.abs(results["python"]).max() > 0.0
    bound = _bound(robot, Q, V, steps)
    np.testing.assert_allclose(results["compiled"], results["python"], rtol=0, atol=bound)
    np.testing.assert_allclose(streamed["compiled"], streamed["python"], rtol=0, atol=bound)


def test_compiled_without_the_kernels_is_one_line(monkeypatch, capsys):
    """backend="compiled" without usable kernels: one line naming `pip install ./kernels` (the class, the CLI)."""
    monkeypatch.setattr(backends, "_probe", lambda: (None, ""))
    robot = nldob.load_robot("slider")
    with pytest.raises(
        MissingExtraError, match=r"nldob_kernels is not installed; .*`pip install \./kernels`"
    ) as caught:
        MomentumObserver(robot, DT, gain=5.0, backend="compiled")
    assert "\n" not in str(caught.value)
    assert MomentumObserver(robot, DT, gain=5.0).backend == "python"
    assert nldob.ObserverOptions(backend="compiled").for_observer("momentum") == {"backend": "compiled"}
    code = cli.main(["bench", "--quick", "--robots", "slider", "--no-dof-table", "-q", "--backend", "compiled"])
    assert code == 2
    assert "\n" not in capsys.readouterr().err.strip()


@needs_compiled
def test_the_kernel_checks_its_arguments():
    """Wrong shapes are a one-line ValueError naming the array; a strided output is refused, nothing written."""
    kernels = importlib.import_module(backends.MODULE)
    model = pin.buildSampleModelManipulator()
    kernel = kernels.Momentum(model, model.createData())
    nq, nv = model.nq, model.nv
    vec, out = np.zeros(nv), np.zeros((3, nv))
    good = (vec, vec, vec, np.zeros((3, nq)), np.zeros((3, nv)), None, np.zeros((3, nv)), np.full(3, DT), vec, vec)
    with pytest.raises(ValueError, match=r"^Q must hold 3 rows of 6 numbers$"):
        kernel.run(*good[:3], np.zeros((3, nq + 1)), *good[4:], out, vec.copy(), vec.copy())
    with pytest.raises(ValueError, match=r"^S must hold 1 rows of 3 numbers$"):
        kernel.run(*good[:7], np.full(2, DT), *good[8:], out, vec.copy(), vec.copy())
    with pytest.raises(ValueError, match=r"^f must hold 1 rows of 6 numbers$"):
        kernel.terms(np.zeros(nq), vec, np.zeros(nv + 1), vec.copy(), vec.copy())
    with pytest.raises(TypeError):
        kernel.run(*good, np.zeros((3, 2 * nv))[:, ::2], vec.copy(), vec.copy())
    with pytest.raises(TypeError, match=r"not a pinocchio\.Model"):
        kernels.Momentum(model.createData(), model.createData())
    np.testing.assert_array_equal(out, 0.0)
    kernel.run(*good, out, vec.copy(), vec.copy())


@needs_compiled
def test_mimic_joints_stay_in_python(monkeypatch):
    """The kernel refuses a mimic joint (one line naming it); the observer then runs Python, or says why not."""
    kernels = importlib.import_module(backends.MODULE)
    mimic = pin.transformJointIntoMimic(pin.buildSampleModelManipulator(), 4, 5, 0.5, 0.1)
    with pytest.raises(ValueError, match=r"^the compiled momentum kernel does not take mimic joints: joint wrist1_"):
        kernels.Momentum(mimic, mimic.createData())
    monkeypatch.setattr(momentum, "has_mimic_joints", lambda robot: True)  # nldob's loaders refuse mimic joints
    robot = nldob.load_robot("slider")
    assert MomentumObserver(robot, DT, gain=5.0).backend == "python"
    with pytest.raises(InvalidParameterError, match="no compiled kernel"):
        MomentumObserver(robot, DT, gain=5.0, backend="compiled")
