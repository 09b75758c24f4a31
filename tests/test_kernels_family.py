r"""The family's compiled kernels: the Kalman observer's (``kernels/src/kalman.cpp``), exact on its own, bounded.

Bit for bit (``assert_array_equal``): on the compiled backend ``estimate``, ``update_block`` in uneven
blocks and the ``update`` loop run one C++ function (``Kalman.run``) over the same numbers, so they
agree to the last bit, covariance included, for sampled and derived velocities, regular and jittered
steps; a rejected call leaves the compiled state (estimate, momentum estimate, covariance blocks) as
before.

Bounded, not equal, against Python and against an independent dense reference. The compiled step takes
its terms from the momentum kernel's one-pass recursion (``tests/test_kernels_momentum.py`` bounds them:
:math:`\delta p \le \epsilon_c s_p`, :math:`\delta\beta \le \epsilon_c s_\beta`, :math:`\epsilon_c = n_v c\,\epsilon`,
``ROUNDING`` :math:`= c\,\epsilon`), forms :math:`D\Sigma_v D` and the block products with Eigen instead of
BLAS, and solves :math:`S = P^-_{pp} + D\Sigma_v D` by Cholesky where Python's ``np.linalg.solve`` runs
LAPACK's LU; the reference (:func:`_reference`, written here from ``kalman.py``'s docstring) runs the
full :math:`2n_v` filter with dense :math:`F P F^\top`, :math:`K = P^- H^\top S^{-1}` (``scipy``'s
``cho_solve``) and its terms from CRBA times :math:`v`, :math:`C^\top v`, :math:`G`, :math:`F` of
``RobotModel``'s public dynamics. Each solves the same :math:`S`, whose forward error is at most
:math:`\epsilon_c\,\kappa(S)` relative (a backward-stable solve). In the state
:math:`\tilde x = (p/\Delta t, d)` (one unit, N m) a step's results differ by at most

.. math::

    \delta_k = \max\Big(\frac{\epsilon_c}{\Delta t}\big(M\kappa_k|K_{p,k}||e_k|
        + (1 + |K_{p,k}|)(s_p + \Delta t\,s_\beta) + |\hat p_k|\big),\
    \epsilon_c\big(M\kappa_k|K_{d,k}||e_k| + |K_{d,k}|(s_p + \Delta t\,s_\beta) + |\hat d_k|\big)\Big)

(the gain's error on the innovation :math:`e_k`, with :math:`M` for the covariance's own accumulated
error feeding the gain; the terms' error through the update; the elementwise roundings of the state),
infinity norms throughout. The filter is stable: its error transition :math:`A_k = (I - K_k H) F_k`
(in :math:`\tilde x`) contracts, so these add up to at most :math:`M \max_k\delta_k` with
:math:`M = \max_k\sum_{j\le k}|A_k\cdots A_{j+1}|` (:func:`_reference` computes it: about the filter's
memory in steps, 3 to 25 here). The covariances differ by at most :math:`\epsilon_c M \kappa_{\max} |P|`.
Each backend is within those of the reference, and of each other within twice them (:func:`_bounds`).
It is a worst case (the observed differences are 1e-2 to 1e-7 of it: :math:`\kappa(S) \approx \kappa(D)^2`
reaches 400, and the forward error of a solve is rarely its bound), yet a 1 % change of the torque
noise, a 1e-5 relative change of :math:`P^-_{pp}`, moves the estimates by a hundred times it
(:func:`test_the_bound_is_tight_enough_to_see_a_wrong_figure`); a wrong figure (a variance not
squared, :math:`\Delta t^3/2` for :math:`/3`, a transposed block, the friction left out) moves them by
orders of magnitude more. The slider's constant inertia makes its filter converge to the discrete
algebraic Riccati equation's solution (``scipy``): an independent check of the covariance recursion
on the compiled backend.
"""

from __future__ import annotations

import importlib
import math

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
from _backends import by_updates, in_blocks, needs_compiled
from test_kernels import _variants
from test_kernels_momentum import _bound, _log

import nldob
from nldob.exceptions import InvalidParameterError
from nldob.io.log import JointLog
from nldob.observers import backends, higher_order, kalman
from nldob.observers.higher_order import HigherOrderDisturbanceObserver
from nldob.observers.kalman import KalmanDisturbanceObserver
from nldob.observers.momentum import MomentumObserver
from nldob.observers.registry import make_observer
from nldob.observers.sliding_mode import SlidingModeObserver
from nldob.streaming import stream_estimate
from nldob.timing import VelocityScheme, matched_torque
from nldob.typing import Backend

DT = 1e-3
#: c eps of the module docstring: the rounding of one operation chain, per coordinate.
ROUNDING = 16 * np.finfo(float).eps
#: The Kalman figures: a filter of some 50-100 Hz on these robots, a prior of 5 N m.
FIGURES = {"velocity_noise": 2e-3, "disturbance_rate": 20.0, "torque_noise": 0.05, "initial_std": 5.0}
VELOCITIES: tuple[VelocityScheme, ...] = ("sampled", "backward_difference", "central_difference")


@pytest.fixture(scope="module")
def variants() -> dict[str, nldob.RobotModel]:
    """The robots of ``tests/test_kernels.py`` (friction, a payload, a locked joint), loaded once."""
    return _variants()


def _kalman(
    robot: nldob.RobotModel, backend: Backend, velocity: VelocityScheme = "sampled"
) -> KalmanDisturbanceObserver:
    """A Kalman observer with :data:`FIGURES` on ``backend``."""
    return KalmanDisturbanceObserver(robot, DT, backend=backend, velocity=velocity, **FIGURES)  # type: ignore[arg-type]


def _reference(
    robot: nldob.RobotModel, Q: np.ndarray, V: np.ndarray, TAU: np.ndarray, steps: np.ndarray, velocity: VelocityScheme
) -> tuple[np.ndarray, np.ndarray, float, float, float]:
    r"""The dense 2 nv Kalman filter of ``kalman.py``'s docstring: estimates, the last P_dd, and the bounds' figures.

    Returns (estimates (N, nv), P_dd after the last sample, M, max_k delta_k / eps_c, kappa_max) of the
    module docstring.
    """
    nv, n = robot.nv, Q.shape[0]
    velocity_variance = np.full(nv, FIGURES["velocity_noise"] ** 2)
    torque_variance = np.full(nv, FIGURES["torque_noise"] ** 2)
    intensity = np.full(nv, FIGURES["disturbance_rate"] ** 2)
    paired = matched_torque(TAU, velocity)  # row k-1: the torque of the step into sample k
    H = np.hstack((np.eye(nv), np.zeros((nv, nv))))

    def terms(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
        D = robot.inertia(q)
        C, G, F = robot.coriolis_matrix(q, v), robot.gravity(q), robot.friction(v)
        s_p = float((np.abs(D) @ np.abs(v)).max())
        s_beta = float((np.abs(C.T) @ np.abs(v) + np.abs(G) + np.abs(F)).max())
        return D, D @ v, C.T @ v - G - F, s_p, s_beta

    D, z, beta, _, _ = terms(Q[0], V[0])
    x = np.concatenate((z, np.zeros(nv)))
    P = scipy.linalg.block_diag((D * velocity_variance) @ D, FIGURES["initial_std"] ** 2 * np.eye(nv))
    out = np.zeros((n, nv))
    transitions, deltas, kappas = [], [], []
    scale = np.diag(np.concatenate((np.full(nv, 1 / DT), np.ones(nv))))  # the state (p / dt, d): one unit, N m
    unscale = np.linalg.inv(scale)
    for k in range(1, n):
        dt = float(steps[k])
        D, z, beta_k, s_p, s_beta = terms(Q[k], V[k])
        F = np.block([[np.eye(nv), dt * np.eye(nv)], [np.zeros((nv, nv)), np.eye(nv)]])
        noise = np.block(
            [
                [np.diag(intensity * dt**3 / 3 + torque_variance * dt**2), np.diag(intensity * dt**2 / 2)],
                [np.diag(intensity * dt**2 / 2), np.diag(intensity * dt)],
            ]
        )
        predicted = F @ x + np.concatenate((dt * (paired[k - 1] + 0.5 * (beta + beta_k)), np.zeros(nv)))
        prior = F @ P @ F.T + noise
        S = prior[:nv, :nv] + (D * velocity_variance) @ D
        K = scipy.linalg.cho_solve(scipy.linalg.cho_factor(S), prior[:nv, :]).T  # P^- H^T S^-1, (2 nv, nv)
        innovation = z - predicted[:nv]
        x = predicted + K @ innovation
        P = prior - K @ prior[:nv, :]
        P = 0.5 * (P + P.T)
        out[k] = x[nv:]
        beta = beta_k
        kappa = float(np.linalg.cond(S))
        gain_p, gain_d = (float(np.abs(block).sum(axis=1).max()) for block in (K[:nv], K[nv:]))
        error, terms_error = float(np.abs(innovation).max()), s_p + dt * s_beta
        momentum_part = (kappa * gain_p * error, (1 + gain_p) * terms_error + float(np.abs(x[:nv]).max()))
        disturbance_part = (kappa * gain_d * error, gain_d * terms_error + float(np.abs(x[nv:]).max()))
        kappas.append(kappa)
        transitions.append(scale @ (np.eye(2 * nv) - K @ H) @ F @ unscale)
        deltas.append((momentum_part, disturbance_part))
    memory = 1.0
    for k in range(len(transitions)):  # M = max_k sum_{j <= k} |A_k ... A_{j+1}|, cut where it has decayed
        product, total = np.eye(2 * nv), 1.0
        for j in range(k, 0, -1):
            product = product @ transitions[j]
            norm = float(np.abs(product).sum(axis=1).max())
            total += norm
            if norm < 1e-9:
                break
        memory = max(memory, total)
    delta = max(  # the gain's error carries M once more: the covariance's own (docstring); p's rows over dt
        max((memory * gain_p + rest_p) / DT, memory * gain_d + rest_d) for (gain_p, rest_p), (gain_d, rest_d) in deltas
    )
    return out, P[nv:, nv:], memory, delta, max(kappas)


def _bounds(
    robot: nldob.RobotModel, memory: float, delta: float, kappa: float, covariance: np.ndarray
) -> tuple[float, float]:
    """The module docstring's bounds on the estimates and on P_dd: eps_c M max delta, eps_c M kappa |P_dd|."""
    rounding = robot.nv * ROUNDING
    return rounding * memory * delta, rounding * memory * kappa * float(np.abs(covariance).max())


# ------------------------------------------------------------ the observer
@needs_compiled
@pytest.mark.parametrize("velocity", VELOCITIES)
@pytest.mark.parametrize("jitter", [False, True])
@pytest.mark.parametrize("key", ["slider", "ur5", "panda"])
def test_compiled_kalman_is_the_block_run_and_python_and_the_reference_to_rounding(variants, key, jitter, velocity):
    """Compiled: estimate = update_block in uneven blocks = the update loop, bit for bit, covariance too.

    Python's and the dense reference's estimates and P_dd within the module docstring's bounds.
    """
    robot = variants[key]
    Q, V, TAU, t, steps = _log(robot, 200, jitter, seed=5)
    python, compiled = _kalman(robot, "python", velocity), _kalman(robot, "compiled", velocity)
    assert (python.backend, compiled.backend) == ("python", "compiled")
    expected = compiled.estimate(Q, V, TAU, t=t)
    covariance = compiled.covariance
    assert np.abs(expected).max() > 1.0
    np.testing.assert_array_equal(in_blocks(compiled, Q, V, TAU, steps, (1, 40)), expected)
    np.testing.assert_array_equal(compiled.covariance, covariance)
    np.testing.assert_array_equal(by_updates(compiled, Q, V, TAU, steps), expected)
    np.testing.assert_array_equal(compiled.covariance, covariance)
    reference, reference_dd, memory, delta, kappa = _reference(robot, Q, V, TAU, steps, velocity)
    bound, covariance_bound = _bounds(robot, memory, delta, kappa, reference_dd)
    got = python.estimate(Q, V, TAU, t=t)
    np.testing.assert_allclose(expected, got, rtol=0, atol=2 * bound)
    np.testing.assert_allclose(compiled.covariance, python.covariance, rtol=0, atol=2 * covariance_bound)
    for estimates, backend in ((expected, compiled), (got, python)):
        np.testing.assert_allclose(estimates, reference, rtol=0, atol=bound)
        np.testing.assert_allclose(backend.covariance, reference_dd, rtol=0, atol=covariance_bound)


@needs_compiled
def test_the_bound_is_tight_enough_to_see_a_wrong_figure(variants):
    """A torque noise 1 % off (a 1e-5 relative change of P_pp's predict) moves the estimates by > 100 bounds."""
    robot = variants["panda"]
    Q, V, TAU, _, steps = _log(robot, 120, False, seed=7)
    _, reference_dd, memory, delta, kappa = _reference(robot, Q, V, TAU, steps, "sampled")
    bound, _ = _bounds(robot, memory, delta, kappa, reference_dd)
    compiled = _kalman(robot, "compiled").estimate(Q, V, TAU)
    figures = {**FIGURES, "torque_noise": 1.01 * FIGURES["torque_noise"]}
    off = KalmanDisturbanceObserver(robot, DT, backend="compiled", **figures).estimate(Q, V, TAU)  # type: ignore[arg-type]
    assert np.abs(off - compiled).max() > 100 * bound


@needs_compiled
def test_update_then_apply_is_the_block_run(variants):
    """update(q, v) then apply(tau) (a control loop) on the compiled kernel: the block run's bits."""
    robot = variants["panda"]
    Q, V, TAU, _, _ = _log(robot, 60, False, seed=3)
    obs = _kalman(robot, "compiled")
    expected = obs.estimate(Q, V, TAU)
    obs.reset()
    got = []
    for q, v, tau in zip(Q, V, TAU, strict=True):
        got.append(obs.update(q, v))
        obs.apply(tau)
    np.testing.assert_array_equal(np.array(got), expected)


@needs_compiled
def test_rejected_calls_leave_the_compiled_state(variants):
    """A rejected update (a NaN), an overflowing block and a refused solve change nothing, covariance included.

    After each, the next updates are those of an observer that never saw the call, bit for bit.
    """
    robot = variants["ur5"]
    Q, V, TAU, _, _ = _log(robot, 40, False, seed=6)
    clean, probed = _kalman(robot, "compiled"), _kalman(robot, "compiled")
    expected = clean.update_block(Q, V, TAU)
    got = [probed.update_block(Q[:15], V[:15], TAU[:15])]
    with pytest.raises(nldob.NonFiniteError):
        probed.update(Q[15], np.full(robot.nv, np.nan), TAU[15])
    huge = V[15:20].copy()
    huge[3] = 1e200  # finite input whose terms overflow at the block's row 3
    with pytest.raises(nldob.NonFiniteError, match="row 3"):
        probed.update_block(Q[15:20], huge, TAU[15:20])
    with pytest.raises(nldob.NonFiniteError):
        probed.update(Q[15], huge[3], TAU[15])
    noise = probed._noise
    kept, refused = noise.pp, -1e6 * np.eye(robot.nv)  # S not positive definite: the kernel refuses the step
    noise.pp = refused
    snapshot = probed._history()
    with pytest.raises(ValueError, match=r"^the Kalman step into row 0: S = P_pp \+ D Sigma_v D is not positive"):
        probed.update(Q[15], V[15], TAU[15])
    with pytest.raises(ValueError, match="not positive definite"):
        probed.update_block(Q[15:20], V[15:20], TAU[15:20])
    assert all(a is b for a, b in zip(probed._history(), snapshot, strict=True))  # nothing replaced
    noise.pp = kept
    got += [probed.update(Q[15], V[15], TAU[15])[np.newaxis], probed.update_block(Q[16:], V[16:], TAU[16:])]
    np.testing.assert_array_equal(np.concatenate(got), expected)
    np.testing.assert_array_equal(probed.covariance, clean.covariance)


@needs_compiled
def test_the_slider_converges_to_the_riccati_solution():
    r"""Constant inertia: P_dd after 3000 compiled steps is the discrete algebraic Riccati equation's (scipy).

    The prior :math:`P^-` solves the DARE of :math:`(F, H, Q_d, R)`; the posterior is
    :math:`P^- - P^- H^\top S^{-1} H P^-`. Convergence is geometric (the filter's memory is a few steps),
    the fixed point's rounding :math:`\kappa(S)\epsilon`: 1e-9 relative is generous, and a wrong figure
    moves the fixed point by its own relative size.
    """
    robot = nldob.load_robot("slider")
    Q, V, TAU = np.zeros((3000, 1)), np.zeros((3000, 1)), np.zeros((3000, 1))
    Q[:, 0] = 0.1 * np.sin(np.arange(3000) * DT)
    obs = _kalman(robot, "compiled")
    obs.estimate(Q, V, TAU)
    D = robot.inertia(Q[0])
    np.testing.assert_array_equal(D, robot.inertia(Q[-1]))
    q, r = FIGURES["disturbance_rate"] ** 2, float(D[0, 0] ** 2 * FIGURES["velocity_noise"] ** 2)
    F = np.array([[1.0, DT], [0.0, 1.0]])
    noise = np.array([[q * DT**3 / 3 + FIGURES["torque_noise"] ** 2 * DT**2, q * DT**2 / 2], [q * DT**2 / 2, q * DT]])
    H = np.array([[1.0, 0.0]])
    prior = scipy.linalg.solve_discrete_are(F.T, H.T, noise, np.array([[r]]))
    posterior = prior - prior @ H.T @ H @ prior / (prior[0, 0] + r)
    np.testing.assert_allclose(obs.covariance, posterior[1:, 1:], rtol=1e-9)


# ------------------------------------------------------------ the choice reaches it
@needs_compiled
def test_auto_picks_the_compiled_kalman_and_make_observer_passes_the_choice():
    """backend="auto" (the default) is the compiled kernel; make_observer and ObserverOptions pass it on."""
    robot = nldob.load_robot("ur5")
    assert KalmanDisturbanceObserver(robot, DT, velocity_noise=1e-3, disturbance_rate=10.0).backend == "compiled"
    made = make_observer(robot, "kalman", DT, velocity_noise=1e-3, disturbance_rate=10.0, backend="python")
    assert made.backend == "python"  # type: ignore[attr-defined]
    assert nldob.ObserverOptions(backend="compiled").for_observer("kalman")["backend"] == "compiled"


@needs_compiled
@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::nldob.LogWarning")  # the jittered stamps' note
def test_the_pipeline_runs_the_chosen_kalman_kernel(variants, tmp_path, monkeypatch):
    """estimate_log and the streamed estimate with ObserverOptions(backend=...) run that kernel.

    2000 samples and ``rows=700``: the carry crosses the pipeline's blocks and the stream's chunks (the
    covariance blocks carried too). The compiled kernel's calls are counted; the two backends agree to
    the bound of the module docstring.
    """
    robot = variants["ur5"]
    Q, V, TAU, t, steps = _log(robot, 2000, True, seed=8)
    log = JointLog(t, Q, V, TAU, tuple(robot.dof_names), "kernels")
    path = tmp_path / "log.npz"
    nldob.write_log(path, log)
    calls: list[int] = []
    run = KalmanDisturbanceObserver._run

    def counted(self: KalmanDisturbanceObserver, *args: np.ndarray) -> None:
        calls.append(1)
        run(self, *args)

    monkeypatch.setattr(KalmanDisturbanceObserver, "_run", counted)
    results, streamed = {}, {}
    chosen: tuple[Backend, ...] = ("python", "compiled")
    for backend in chosen:
        options = nldob.ObserverOptions(
            backend=backend,
            velocity_noise=FIGURES["velocity_noise"],
            disturbance_rate=FIGURES["disturbance_rate"],
            torque_noise=FIGURES["torque_noise"],
            initial_std=FIGURES["initial_std"],
        )
        before = len(calls)
        results[backend] = nldob.estimate_log(log, robot, None, "kalman", options=options).external_effort
        stream_estimate(path, tmp_path / f"{backend}.npz", robot, None, "kalman", rows=700, options=options)
        streamed[backend] = np.load(tmp_path / f"{backend}.npz")["external_effort"]
        assert (len(calls) > before) == (backend == "compiled")
    _, reference_dd, memory, delta, kappa = _reference(robot, Q, V, TAU, steps, "sampled")
    bound, _ = _bounds(robot, memory, delta, kappa, reference_dd)
    assert np.abs(results["python"]).max() > 1.0
    np.testing.assert_allclose(results["compiled"], results["python"], rtol=0, atol=2 * bound)
    np.testing.assert_allclose(streamed["compiled"], streamed["python"], rtol=0, atol=2 * bound)


@needs_compiled
def test_the_kalman_kernel_checks_its_arguments():
    """Wrong shapes are a one-line ValueError naming the array; a strided output is refused, nothing written."""
    kernels = importlib.import_module(backends.MODULE)
    model = pin.buildSampleModelManipulator()
    nq, nv = model.nq, model.nv
    vec, block, out = np.ones(nv), np.eye(nv), np.zeros((3, nv))
    kernel = kernels.Kalman(model, model.createData(), vec, vec, vec)
    state = (vec, vec, vec, block, 0 * block, block)
    rows = (np.zeros((3, nq)), np.zeros((3, nv)), None, np.zeros((3, nv)), np.full(3, DT))
    last = (vec.copy(), vec.copy(), block.copy(), block.copy(), block.copy())
    with pytest.raises(ValueError, match=r"^Q must hold 3 rows of 6 numbers$"):
        kernel.run(*state, np.zeros((3, nq + 1)), *rows[1:], out, *last)
    with pytest.raises(ValueError, match=r"^PD0 must hold 6 rows of 6 numbers$"):
        kernel.run(*state[:4], np.zeros((nv, nv + 1)), state[5], *rows, out, *last)
    with pytest.raises(ValueError, match=r"^S must hold 1 rows of 3 numbers$"):
        kernel.run(*state, *rows[:4], np.full(2, DT), out, *last)
    with pytest.raises(TypeError):
        kernel.run(*state, *rows, np.zeros((3, 2 * nv))[:, ::2], *last)
    with pytest.raises(ValueError, match=r"^intensity must hold 1 rows of 6 numbers$"):
        kernels.Kalman(model, model.createData(), vec, vec, np.ones(nv + 1))
    with pytest.raises(TypeError, match=r"not a pinocchio\.Model"):
        kernels.Kalman(model.createData(), model.createData(), vec, vec, vec)
    np.testing.assert_array_equal(out, 0.0)
    kernel.run(*state, *rows, out, *last)
    assert np.isfinite(out).all()


@needs_compiled
def test_mimic_joints_keep_the_kalman_in_python(monkeypatch):
    """The kernel refuses a mimic joint (one line naming it); the observer then runs Python, or says why not."""
    kernels = importlib.import_module(backends.MODULE)
    mimic = pin.transformJointIntoMimic(pin.buildSampleModelManipulator(), 4, 5, 0.5, 0.1)
    vec = np.ones(mimic.nv)
    with pytest.raises(ValueError, match=r"^the compiled Kalman kernel does not take mimic joints: joint wrist1_"):
        kernels.Kalman(mimic, mimic.createData(), vec, vec, vec)
    monkeypatch.setattr(kalman, "has_mimic_joints", lambda robot: True)  # nldob's loaders refuse mimic joints
    robot = nldob.load_robot("slider")
    assert _kalman(robot, "auto").backend == "python"
    with pytest.raises(InvalidParameterError, match="no compiled kernel"):
        _kalman(robot, "compiled")


# ------------------------------------------------------------ the higher-order observer
def _higher_order(
    robot: nldob.RobotModel, order: int, backend: Backend, velocity: VelocityScheme = "sampled"
) -> HigherOrderDisturbanceObserver:
    """A higher-order observer of ``order`` poles at -2 pi 15 Hz on ``backend``."""
    return HigherOrderDisturbanceObserver(robot, DT, bandwidth_hz=15.0, order=order, backend=backend, velocity=velocity)


def _higher_order_reference(
    robot: nldob.RobotModel, order: int, Q: np.ndarray, V: np.ndarray, TAU: np.ndarray, steps: np.ndarray, velocity
) -> tuple[np.ndarray, float]:
    r"""The higher-order observer from ``higher_order.py``'s docstring, dense; and the bound of the section below.

    The residual from CRBA times :math:`v`, :math:`C^\top v`, :math:`G`, :math:`F` of ``RobotModel``'s
    public dynamics; :math:`\Phi, \Gamma` of each step from ``scipy.linalg.expm`` of the augmented
    companion form (not the finite sum of :func:`~nldob.observers.higher_order.zero_order_hold`).
    """
    nv, n, omega = robot.nv, order, 2 * np.pi * 15.0
    a = np.array([float(math.comb(n, i)) for i in range(n)])
    A = np.eye(n, k=1)
    A[n - 1] -= a
    paired = matched_torque(TAU, velocity)
    terms, scales = [], []
    for q, v in zip(Q, V, strict=True):
        D, C, G, F = robot.inertia(q), robot.coriolis_matrix(q, v), robot.gravity(q), robot.friction(v)
        terms.append((D @ v, C.T @ v - G - F))
        scales.append(((np.abs(D) @ np.abs(v)).max(), (np.abs(C.T) @ np.abs(v) + np.abs(G) + np.abs(F)).max()))
    lengths, which = np.unique(omega * np.concatenate(([DT], steps[1:])), return_inverse=True)  # h per step
    augmented = np.zeros((lengths.size, n + 1, n + 1))  # row 0: the nominal step
    augmented[:, :n, :n], augmented[:, n - 1, n] = A * lengths[:, np.newaxis, np.newaxis], lengths
    holds = scipy.linalg.expm(augmented)[which.ravel()]
    x, out, residuals = np.zeros((n, nv)), np.zeros((len(Q), nv)), []
    for k in range(1, len(Q)):
        residual = (terms[k][0] - terms[k - 1][0]) / steps[k] - paired[k - 1] - 0.5 * (terms[k - 1][1] + terms[k][1])
        residuals.append(np.abs(residual).max())
        x = holds[k, :n, :n] @ x + holds[k, :n, n : n + 1] * residual
        out[k] = a @ x
    phi, gamma = holds[0, :n, :n], holds[0, :n, n]
    impulse, rows, gains, power = 0.0, 0.0, np.zeros(n), np.eye(n)
    for _ in range(3000):  # the l1 norms of C Phi^k Gamma, C Phi^k and Phi^k Gamma, to where they have decayed
        impulse += abs(a @ power @ gamma)
        rows += np.abs(a @ power).sum()
        gains += np.abs(power @ gamma)
        power = phi @ power
    s_p, s_beta = np.max(scales, axis=0)
    state = max(residuals) * gains.max()  # |x| <= sum_k |Phi^k Gamma| max |residual|
    rounding = nv * ROUNDING
    bound = rounding * (impulse * (2 * s_p / steps[1:].min() + s_beta) + n * rows * state)
    return out, float(bound)


@needs_compiled
@pytest.mark.parametrize("velocity", ["sampled", "central_difference"])
@pytest.mark.parametrize("jitter", [False, True])
@pytest.mark.parametrize("order", [1, 2, 3])
@pytest.mark.parametrize("key", ["slider", "ur5", "panda"])
def test_compiled_higher_order_is_the_block_run_and_python_and_the_reference_to_rounding(
    variants, key, order, jitter, velocity
):
    r"""Compiled: estimate = update_block in uneven blocks = the update loop, bit for bit; order 1 the momentum's.

    Bounded against Python and the dense reference (:func:`_higher_order_reference`): the terms differ by
    :math:`\epsilon_c s_p` and :math:`\epsilon_c s_\beta` (``tests/test_kernels_momentum.py``), the residual by
    :math:`\epsilon_c(2 s_p/\Delta t + s_\beta)`, which the filter passes with the l1 norm of its impulse response
    :math:`\sum_k|C\Phi^k\Gamma|`; each step's sums (and the reference's ``expm``) round by
    :math:`\epsilon_c` relative to :math:`|C||x|`, passed on by :math:`\sum_k|C\Phi^k|`, with
    :math:`|x| \le \sum_k|\Phi^k\Gamma| \max|\bar d|`. Twice that between the backends. The observed
    differences are 1e-2 to 1e-3 of it; a wrong term moves the results by its scale, far beyond.
    """
    robot = variants[key]
    Q, V, TAU, t, steps = _log(robot, 200, jitter, seed=4)
    python, compiled = (
        _higher_order(robot, order, "python", velocity),
        _higher_order(robot, order, "compiled", velocity),
    )
    assert (python.backend, compiled.backend) == ("python", "compiled")
    expected = compiled.estimate(Q, V, TAU, t=t)
    assert np.abs(expected).max() > 1.0
    np.testing.assert_array_equal(in_blocks(compiled, Q, V, TAU, steps, (1, 40)), expected)
    np.testing.assert_array_equal(by_updates(compiled, Q, V, TAU, steps), expected)
    if order == 1:
        first = MomentumObserver(robot, DT, gain=2 * np.pi * 15.0, backend="compiled", velocity=velocity)
        np.testing.assert_array_equal(first.estimate(Q, V, TAU, t=t), expected)
    reference, bound = _higher_order_reference(robot, order, Q, V, TAU, steps, velocity)
    got = python.estimate(Q, V, TAU, t=t)
    np.testing.assert_allclose(expected, got, rtol=0, atol=2 * bound)
    np.testing.assert_allclose(expected, reference, rtol=0, atol=bound)
    np.testing.assert_allclose(got, reference, rtol=0, atol=bound)


@needs_compiled
@pytest.mark.parametrize("order", [1, 3])
def test_rejected_calls_leave_the_compiled_higher_order_state(variants, order):
    """A rejected update (a NaN) and an overflowing block change nothing: the next updates are a clean run's."""
    robot = variants["ur5"]
    Q, V, TAU, _, _ = _log(robot, 40, False, seed=6)
    clean, probed = _higher_order(robot, order, "compiled"), _higher_order(robot, order, "compiled")
    expected = clean.update_block(Q, V, TAU)
    got = [probed.update_block(Q[:15], V[:15], TAU[:15])]
    with pytest.raises(nldob.NonFiniteError):
        probed.update(Q[15], np.full(robot.nv, np.nan), TAU[15])
    huge = V[15:20].copy()
    huge[3] = 1e200  # finite input whose terms overflow at the block's row 3
    with pytest.raises(nldob.NonFiniteError, match="row 3"):
        probed.update_block(Q[15:20], huge, TAU[15:20], dt=np.array([DT, DT, 2 * DT, 2 * DT, DT]))
    with pytest.raises(nldob.NonFiniteError):
        probed.update(Q[15], huge[3], TAU[15])
    got += [probed.update(Q[15], V[15], TAU[15])[np.newaxis], probed.update_block(Q[16:], V[16:], TAU[16:])]
    np.testing.assert_array_equal(np.concatenate(got), expected)


@needs_compiled
def test_the_higher_order_kernel_checks_its_arguments_and_the_choice_reaches_it(monkeypatch):
    """Wrong shapes: a one-line ValueError naming the array; auto picks the kernel; mimic joints stay in Python."""
    kernels = importlib.import_module(backends.MODULE)
    model = pin.buildSampleModelManipulator()
    nq, nv = model.nq, model.nv
    kernel = kernels.HigherOrder(model, model.createData(), 2)
    vec, out = np.zeros(nv), np.zeros((3, nv))
    rows = (np.zeros((3, nq)), np.zeros((3, nv)), None, np.zeros((3, nv)), np.full(3, DT))
    hold = (np.eye(2), np.ones(2), np.ones(2))
    with pytest.raises(ValueError, match=r"^X0 must hold 2 rows of 6 numbers$"):
        kernel.run(vec, vec, np.zeros((3, nv)), *rows, *hold, out, vec.copy(), vec.copy(), np.zeros((2, nv)))
    with pytest.raises(ValueError, match=r"^Phi must hold 2 rows of 2 numbers$"):
        kernel.run(
            vec, vec, np.zeros((2, nv)), *rows, np.eye(3), *hold[1:], out, vec.copy(), vec.copy(), np.zeros((2, nv))
        )
    with pytest.raises(ValueError, match=r"^order must be at least 1, got 0$"):
        kernels.HigherOrder(model, model.createData(), 0)
    mimic = pin.transformJointIntoMimic(pin.buildSampleModelManipulator(), 4, 5, 0.5, 0.1)
    with pytest.raises(ValueError, match=r"^the compiled higher-order kernel does not take mimic joints"):
        kernels.HigherOrder(mimic, mimic.createData(), 2)
    np.testing.assert_array_equal(out, 0.0)
    robot = nldob.load_robot("ur5")
    assert HigherOrderDisturbanceObserver(robot, DT, gain=50.0).backend == "compiled"
    made = make_observer(robot, "higher_order", DT, gain=50.0, order=3, backend="python")
    assert made.backend == "python"  # type: ignore[attr-defined]
    monkeypatch.setattr(higher_order, "has_mimic_joints", lambda robot: True)  # nldob's loaders refuse mimic joints
    assert HigherOrderDisturbanceObserver(robot, DT, gain=50.0).backend == "python"
    with pytest.raises(InvalidParameterError, match="no compiled kernel"):
        HigherOrderDisturbanceObserver(robot, DT, gain=50.0, backend="compiled")


# ------------------------------------------------------------ the sliding-mode observer
def _sliding_mode(
    robot: nldob.RobotModel, backend: Backend, velocity: VelocityScheme = "sampled"
) -> SlidingModeObserver:
    """A super-twisting observer for a 10 Hz sine of 20 N m on ``backend`` (reaching, then sliding)."""
    return SlidingModeObserver(robot, DT, bandwidth_hz=10.0, amplitude=20.0, backend=backend, velocity=velocity)


@needs_compiled
@pytest.mark.parametrize("velocity", ["sampled", "central_difference"])
@pytest.mark.parametrize("jitter", [False, True])
@pytest.mark.parametrize("key", ["slider", "ur5", "panda"])
def test_compiled_sliding_mode_is_the_block_run_and_python_to_rounding(variants, key, jitter, velocity):
    r"""Compiled: estimate = update_block in uneven blocks = the update loop, bit for bit; Python's to a bound.

    The step is elementwise in numpy's order (the same bits from the same residual); the residuals differ
    by the terms' rounding, at most ``_bound`` of ``tests/test_kernels_momentum.py``. The implicit step
    passes it on with gain 1 while sliding (:math:`\sigma_k = \bar d_k + e_{k-1}/\Delta t`, :math:`e = 0`) and
    not at all while reaching (:math:`\sigma` moves by :math:`\pm k_2\Delta t`, :math:`e` 1-Lipschitz in
    :math:`a_k = e + \Delta t(\bar d - \sigma)`), so 4 x that bound covers a reaching phase's accumulation in
    :math:`e` re-entering the slide; the observed differences are below 1e-2 of it. On the slider the
    compiled terms are Python's bits, and so are the estimates: the step's elementwise order is numpy's.
    """
    robot = variants[key]
    Q, V, TAU, t, steps = _log(robot, 200, jitter, seed=9)
    python, compiled = _sliding_mode(robot, "python", velocity), _sliding_mode(robot, "compiled", velocity)
    assert (python.backend, compiled.backend) == ("python", "compiled")
    expected = compiled.estimate(Q, V, TAU, t=t)
    assert np.abs(expected).max() > 1.0
    np.testing.assert_array_equal(in_blocks(compiled, Q, V, TAU, steps, (1, 40)), expected)
    np.testing.assert_array_equal(by_updates(compiled, Q, V, TAU, steps), expected)
    got = python.estimate(Q, V, TAU, t=t)
    np.testing.assert_allclose(expected, got, rtol=0, atol=4 * _bound(robot, Q, V, steps))
    if key == "slider":  # one prismatic joint: the terms are Python's bits, so the whole step is
        np.testing.assert_array_equal(expected, got)


@needs_compiled
def test_rejected_calls_leave_the_compiled_sliding_mode_state(variants):
    """A NaN and an overflow of the terms (which the step's slew limit would hide) are refused, naming the row."""
    robot = variants["ur5"]
    Q, V, TAU, _, _ = _log(robot, 40, False, seed=6)
    clean, probed = _sliding_mode(robot, "compiled"), _sliding_mode(robot, "compiled")
    expected = clean.update_block(Q, V, TAU)
    got = [probed.update_block(Q[:15], V[:15], TAU[:15])]
    with pytest.raises(nldob.NonFiniteError):
        probed.update(Q[15], np.full(robot.nv, np.nan), TAU[15])
    huge = V[15:20].copy()
    huge[3] = 1e200  # finite input whose terms overflow at the block's row 3
    with pytest.raises(nldob.NonFiniteError, match="momentum terms of row 3 are not finite"):
        probed.update_block(Q[15:20], huge, TAU[15:20])
    with pytest.raises(nldob.NonFiniteError, match="momentum terms of this sample are not finite"):
        probed.update(Q[15], huge[3], TAU[15])
    got += [probed.update(Q[15], V[15], TAU[15])[np.newaxis], probed.update_block(Q[16:], V[16:], TAU[16:])]
    np.testing.assert_array_equal(np.concatenate(got), expected)
    assert make_observer(robot, "sliding_mode", DT, rate_bound=10.0, backend="python").backend == "python"  # type: ignore[attr-defined]
    assert SlidingModeObserver(robot, DT, rate_bound=10.0).backend == "compiled"
