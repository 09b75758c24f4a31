r"""The compiled NDOB "exact" (zero-order-hold) step: bounded against Python, checked against ``expm``.

Why not bit for bit. The step is :math:`d_1 = d_0 + M(\bar d - d_0)` with
:math:`M = U\,\mathrm{diag}(1 - e^{-\alpha/\lambda})\,U^\top = f(D)`, :math:`f(\lambda) = 1 - e^{-\alpha/\lambda}`.
Python takes :math:`U, \lambda` from LAPACK (``numpy.linalg.eigh``) and the products with
:math:`D` and :math:`U` from BLAS; the C++ kernel from Eigen's ``SelfAdjointEigenSolver`` and
Eigen's products. Both are backward stable, so each computes :math:`f(D + \delta D)` with
:math:`\|\delta D\| \le p(n)\,u\,\|D\|` (:math:`u` the unit round-off), eigenvectors being
defined only up to sign and rotation within repeated eigenvalues but :math:`f(D)` not. For a
symmetric matrix the first-order change of :math:`f(D)` is bounded by the largest divided
difference of :math:`f` on the spectrum (Daleckii-Krein), at most
:math:`\max|f'| = \max_\lambda (\alpha/\lambda^2) e^{-\alpha/\lambda} \le 1/(e\,\lambda_{\min})`: so
:math:`\|\delta M\| \le p(n)\,u\,\kappa(D)/e` whatever the gaps between eigenvalues, with
:math:`\kappa = \lambda_{\max}/\lambda_{\min}`. With the round-off of the residual
(:math:`D\,\Delta\dot q/\Delta t` summed in another order: :math:`n u\|D\|\|\Delta\dot q/\Delta t\|`)
and of the two products with :math:`U`, one step from the same :math:`d_0` differs by at most

.. math::

    \varepsilon = p(n)\,u\,\big[(\kappa + 3)\|\bar d - d_0\| + \|D\|\|\Delta\dot q\|/\Delta t
    + \|C\tilde v + G\| + \|E\| + \|d_0\|\big],

and since :math:`d_1 = A d_0 + M\bar d` with :math:`\|A\| = e^{-\alpha/\lambda_{\max}} = \rho < 1`,
the difference of two runs obeys :math:`e_k \le \rho_k e_{k-1} + \varepsilon_k`: the stable
filter does not let it grow. :func:`_bound` computes that recursion along the log with
:math:`p(n) = 4n` (the round-off factors of Householder tridiagonalization and QR
iterations are linear in n, and these matrices are small); the realised differences are far
below it (~1e-15 relative), and the bound itself is asserted small (1e-7 of the estimates'
scale) so that it cannot hide a wrong model or formula. On the slider (:math:`n = 1`)
both compute :math:`\lambda = D`, :math:`U = 1` and the same elementwise operations, except
:math:`\mathrm{expm1}`: numpy's (its SIMD loops, on this machine AVX-512) and the C library's
(C++ ``std::expm1``, Python's ``math.expm1``) differ by an ulp for a few percent of arguments, so
even there the results are equal only to within the bound (whose :math:`\kappa + 3 \ge 4` term
covers a few ulps of the gain).

Independent reference: :math:`I - \exp(-\alpha D^{-1})` by ``scipy.linalg.expm`` (Pade
approximation with scaling and squaring, no eigendecomposition), the residual from ``pin`` in
the test, on a handful of steps from the same :math:`d_0`; both kernels agree with it within
the same :math:`\varepsilon` plus the inverse's and the exponential's own error
(:math:`(\kappa + \alpha/\lambda_{\min})\,u` relative).

Within the compiled backend update, update_block and estimate call the one C++ step: equal bit for bit.
"""

from __future__ import annotations

import importlib

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
from _backends import BACKENDS, by_updates, in_blocks, needs_compiled
from test_kernels import _log  # the benchmark's smooth log, its stamps DT or jittered by +- 20 us

import nldob
from nldob.io.log import JointLog
from nldob.observers import backends
from nldob.streaming import stream_estimate
from nldob.timing import VelocityScheme, matched_torque
from nldob.typing import Backend

DT = 1e-3
EPS = np.finfo(float).eps / 2  # the unit round-off u
ROBOTS = ["slider", "ur5", "panda"]


@pytest.fixture(scope="module")
def robots() -> dict[str, nldob.RobotModel]:
    """The slider (nv = 1, URDF friction), ur5 with a locked wrist joint and friction, panda with a payload."""
    ur5 = nldob.load_robot("ur5", lock_joints={"wrist_3_joint": 0.3})
    ur5.set_friction(viscous=0.2, coulomb=0.05)
    return {
        "slider": nldob.load_robot("slider"),
        "ur5": ur5,
        "panda": nldob.load_robot("panda").with_payload("panda_link8", 1.2, [0.01, -0.02, 0.05]),
    }


def _gain(robot: nldob.RobotModel) -> float:
    """A gain putting alpha / lambda_min at 3 for DT: neither the small- nor the large-gain limit of the step."""
    return 3.0 * nldob.inertia_eigenvalue_range(robot, samples=20)[0] / DT


def _observer(robot: nldob.RobotModel, backend: Backend, velocity: VelocityScheme = "sampled"):
    return nldob.NonlinearDisturbanceObserver(
        robot, DT, gain=_gain(robot), discretization="exact", backend=backend, velocity=velocity
    )


def _terms(robot, q0, q1, v0, v1, tau, dt):
    """D (symmetric), the acceleration, C v + G, the effort E and the residual of one step, from pin directly."""
    model = robot.model
    data = model.createData()
    q, v = pin.interpolate(model, q0, q1, 0.5), 0.5 * (v0 + v1)
    D = robot.inertia(q)
    acceleration = (v1 - v0) / dt
    nle = np.array(pin.nonLinearEffects(model, data, q, v))
    effort = tau - robot.friction(v)
    return D, acceleration, nle, effort, D @ acceleration + nle - effort


def _local(robot, gain, q0, q1, v0, v1, tau, dt, d0) -> tuple[float, float]:
    """The bound eps of one step from d0 (module docstring) and its contraction rho = exp(-alpha / lambda_max)."""
    D, acceleration, nle, effort, residual = _terms(robot, q0, q1, v0, v1, tau, dt)
    lam = np.linalg.eigvalsh(D)
    norm = np.linalg.norm
    kappa = lam[-1] / lam[0]
    eps = (4 * robot.nv * EPS) * (
        (kappa + 3.0) * norm(residual - d0) + lam[-1] * norm(acceleration) + norm(nle) + norm(effort) + norm(d0)
    )
    return float(eps), float(np.exp(-gain * dt / lam[-1]))


def _bound(robot, gain, Q, V, T, steps, estimates) -> np.ndarray:
    """e_k <= rho_k e_{k-1} + eps_k along a log (row k: the step into sample k, e_0 = 0); per-row 2-norm bound."""
    e = np.zeros(len(Q))
    for k in range(1, len(Q)):
        eps, rho = _local(robot, gain, Q[k - 1], Q[k], V[k - 1], V[k], T[k - 1], steps[k], estimates[k - 1])
        e[k] = rho * e[k - 1] + eps
    return e


def _assert_within(actual, expected, bound) -> None:
    """Row k within bound[k] (2-norm), and the bound small beside the estimates."""
    difference = np.linalg.norm(actual - expected, axis=1)
    assert (difference <= bound).all(), f"worst row {int(np.argmax(difference / np.maximum(bound, 1e-300)))}"
    assert bound.max() <= 1e-7 * np.abs(expected).max()  # a bound that would hide a wrong formula fails


@needs_compiled
@pytest.mark.parametrize("jitter", [False, True])
@pytest.mark.parametrize("key", ROBOTS)
def test_compiled_exact_is_python_within_its_bound(robots, key, jitter):
    """estimate: compiled within the propagated round-off bound of Python; update and blocks: the one C++ step.

    On steps all equal to dt and on jittered ones. Within the compiled backend the update loop and
    update_block in uneven blocks are its estimate bit for bit (they call the same C++ step).
    """
    robot = robots[key]
    Q, V, TAU, t = _log(robot, 300, jitter, seed=5)
    python, compiled = _observer(robot, "python"), _observer(robot, "compiled")
    assert (python.backend, compiled.backend) == ("python", "compiled")
    expected = python.estimate(Q, V, TAU, t=t)
    got = compiled.estimate(Q, V, TAU, t=t)
    steps = np.diff(t, prepend=t[0] - DT)
    bound = _bound(robot, python.gain, Q, V, TAU, steps, expected)
    _assert_within(got, expected, bound)
    np.testing.assert_array_equal(in_blocks(compiled, Q, V, TAU, steps, (1, 40)), got)
    np.testing.assert_array_equal(by_updates(compiled, Q, V, TAU, steps), got)


@needs_compiled
@pytest.mark.parametrize(("viscous", "coulomb"), [(0.0, 0.0), (0.3, 0.0), (0.0, 0.4), (0.3, 0.4)])
def test_each_friction_term_and_friction_set_afterwards(viscous, coulomb):
    """No friction, viscous, Coulomb or both (the terms the C++ step forms), set after the observers exist.

    The kernel reads the robot's friction at each call (:meth:`~nldob.RobotModel.friction_terms`), so a
    ``set_friction`` after construction is used, as Python's kernel uses it: within the bound of Python's.
    """
    robot = nldob.load_robot("ur5")
    python, compiled = _observer(robot, "python"), _observer(robot, "compiled")
    robot.set_friction(viscous=viscous, coulomb=coulomb)
    Q, V, TAU, t = _log(robot, 100, True, seed=11)
    expected = python.estimate(Q, V, TAU, t=t)
    steps = np.diff(t, prepend=t[0] - DT)
    _assert_within(compiled.estimate(Q, V, TAU, t=t), expected, _bound(robot, python.gain, Q, V, TAU, steps, expected))
    unfrictioned = nldob.load_robot("ur5")
    unfrictioned.set_friction(viscous=0.0, coulomb=0.0)
    if viscous or coulomb:  # the friction did change the estimate, far beyond the bound
        difference = np.abs(_observer(unfrictioned, "python").estimate(Q, V, TAU, t=t) - expected).max()
        assert difference > 1e-3 * np.abs(expected).max()


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("jitter", [False, True])
@pytest.mark.parametrize("key", ROBOTS)
def test_the_step_is_the_matrix_exponential(robots, key, jitter, backend):
    """One step from the same d0 equals d0 + (I - expm(-alpha D^-1)) (r - d0), expm by scipy, within eps.

    A handful of steps of the log, each from the Python estimate before it (``reset(d0)``, the sample
    before, the step: no error is carried), either backend,
    with the residual formed from pin in the test; the exponential by Pade approximation, not an eigensolver.
    """
    robot = robots[key]
    Q, V, TAU, t = _log(robot, 60, jitter, seed=9)
    steps = np.diff(t, prepend=t[0] - DT)
    gain = _gain(robot)
    d_before = _observer(robot, "python").estimate(Q, V, TAU, t=t)
    observer = _observer(robot, backend)
    for k in (1, 2, 13, 30, 47, 59):
        q0, q1, v0, v1, tau, dt, d0 = Q[k - 1], Q[k], V[k - 1], V[k], TAU[k - 1], float(steps[k]), d_before[k - 1]
        D, *_, residual = _terms(robot, q0, q1, v0, v1, tau, dt)
        alpha = gain * dt
        reference = d0 + (np.eye(robot.nv) - scipy.linalg.expm(-alpha * np.linalg.inv(D))) @ (residual - d0)
        lam = np.linalg.eigvalsh(D)
        eps, _ = _local(robot, gain, q0, q1, v0, v1, tau, dt, d0)
        extra = (4 * robot.nv * EPS) * (lam[-1] / lam[0] + alpha / lam[0]) * np.linalg.norm(residual - d0)
        observer.reset(d0=d0)  # then sample k - 1 and one step from it
        observer.update(q0, v0, tau)
        difference = np.linalg.norm(observer.update(q1, v1, TAU[k], dt=dt) - reference)
        assert difference <= eps + extra, (k, difference, eps + extra)
        assert eps + extra <= 1e-7 * np.linalg.norm(reference)  # the ceiling of _assert_within


@needs_compiled
@pytest.mark.parametrize("velocity", ["backward_difference", "central_difference"])
def test_derived_velocities(robots, velocity):
    """Derived velocities (each step paired with its matched torque): compiled within the bound; blocks are estimate."""
    robot = robots["panda"]
    Q, V, TAU, t = _log(robot, 200, True, seed=7)
    expected = _observer(robot, "python", velocity).estimate(Q, V, TAU, t=t)
    compiled = _observer(robot, "compiled", velocity)
    got = compiled.estimate(Q, V, TAU, t=t)
    steps = np.diff(t, prepend=t[0] - DT)
    _assert_within(got, expected, _bound(robot, compiled.gain, Q, V, matched_torque(TAU, velocity), steps, expected))
    np.testing.assert_array_equal(in_blocks(compiled, Q, V, TAU, steps, (7, 8)), got)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_rejected_update_leaves_the_state(robots, backend):
    """A NaN update, and a block whose dynamics overflow, raise and change nothing: the next updates are clean."""
    robot = robots["ur5"]
    Q, V, TAU, _ = _log(robot, 30, False, seed=6)
    clean, probed = _observer(robot, backend), _observer(robot, backend)
    expected = [clean.update(q, v, tau) for q, v, tau in zip(Q, V, TAU, strict=True)]
    got = []
    for k, (q, v, tau) in enumerate(zip(Q, V, TAU, strict=True)):
        if k == 15:
            with pytest.raises(nldob.NonFiniteError):
                probed.update(q, np.full_like(v, np.nan), tau)
            with pytest.raises(nldob.NonFiniteError, match="row 0"), np.errstate(all="ignore"):
                probed.update_block(Q[k : k + 3], np.full((3, robot.nv), 1e200), TAU[k : k + 3])
        got.append(probed.update(q, v, tau))
    np.testing.assert_array_equal(np.array(got), np.array(expected))


@needs_compiled
@pytest.mark.filterwarnings("ignore::nldob.LogWarning")  # the jittered stamps' note
def test_the_pipeline_and_the_stream_run_the_compiled_step(robots, tmp_path):
    """estimate_log and the streamed estimate with backend="compiled": Python's to round-off, and not its bits.

    5000 jittered samples span the pipeline's blocks and the stream's chunks (``rows=1700``), so the
    estimate crosses block and chunk boundaries in C++. Each agrees with Python's within 1e-7 of the
    scale (the ceiling the bound of the tests above is held under) and differs from it in the last bits
    somewhere: the compiled step did run.
    """
    robot = robots["ur5"]
    Q, V, TAU, t = _log(robot, 5000, True, seed=8)
    log = JointLog(t, Q, V, TAU, tuple(robot.dof_names), "kernels")
    path = tmp_path / "log.npz"
    nldob.write_log(path, log)
    results, streamed = {}, {}
    chosen: tuple[Backend, ...] = ("python", "compiled")
    for backend in chosen:
        options = nldob.ObserverOptions(backend=backend)
        results[backend] = nldob.estimate_log(log, robot, 20.0, discretization="exact", options=options).external_effort
        out = tmp_path / f"{backend}.npz"
        stream_estimate(path, out, robot, 20.0, discretization="exact", rows=1700, options=options)
        streamed[backend] = np.load(out)["external_effort"]
    for got in (results, streamed):
        scale = np.abs(got["python"]).max()
        assert scale > 0.0
        np.testing.assert_allclose(got["compiled"], got["python"], rtol=0.0, atol=1e-7 * scale)
        assert not np.array_equal(got["compiled"], got["python"])


@needs_compiled
def test_the_exact_kernel_checks_its_arguments():
    """Wrong shapes are a ValueError naming the array, a foreign object a TypeError; nothing is written then."""
    kernels = importlib.import_module(backends.MODULE)
    model = pin.buildSampleModelManipulator()
    nq, nv = model.nq, model.nv
    with pytest.raises(TypeError, match=r"not a pinocchio\.Model"):
        kernels.Exact(model.createData(), model.createData())
    kernel = kernels.Exact(model, model.createData())
    out = np.zeros((3, nv))
    rows = (np.zeros((3, nq)), np.zeros((3, nv)), np.ones((3, nv)), np.zeros((3, nv)), np.full(3, DT))
    with pytest.raises(ValueError, match=r"^V1 must hold 3 rows of 6 numbers$"):
        kernel.run(np.zeros(nv), rows[0], rows[1], np.ones((2, nv)), *rows[3:], 5.0, None, None, out)
    with pytest.raises(ValueError, match=r"^coulomb must hold 1 rows of 6 numbers$"):
        kernel.run(np.zeros(nv), *rows, 5.0, None, np.ones(nv + 1), out)
    with pytest.raises(TypeError):  # a strided output would be a silent copy: refused
        kernel.run(np.zeros(nv), *rows, 5.0, None, None, np.zeros((3, 2 * nv))[:, ::2])
    np.testing.assert_array_equal(out, 0.0)
    kernel.run(np.zeros(nv), *rows, 5.0, None, None, out)  # well formed: runs, and its rows are the steps'
    one = np.empty(nv)
    kernel.step(np.zeros(nv), rows[0][0], rows[1][0], rows[2][0], rows[3][0], DT, 5.0, None, None, one)
    np.testing.assert_array_equal(out[0], one)
    assert np.abs(one).max() > 0.0
