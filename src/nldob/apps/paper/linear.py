r"""The linearised sampled-data loop and its stability limits.

Linearisation: the hand in contact with its intent fixed, Coulomb friction,
quantization, noise and saturation dropped, the wall always penetrated. The
continuous plant :math:`\dot\xi = A\xi + Bu` (rigid or two-mass, with the
amplifier lag and the attached hand of :mod:`nldob.apps.paper.plant`) is
discretized under the zero-order hold with the matrix exponential
(``scipy.linalg.expm`` of :math:`[[A, B], [0, 0]]\tau`, giving
:math:`e^{A\tau}` and :math:`\Gamma(\tau) = \int_0^\tau e^{As}ds\,B`). With
the DAC updating :math:`\delta` after the sample instant (:math:`u_{k-1}` held
until then),

.. math::

    \xi_{k+1} = e^{AT}\xi_k + e^{A(T-\delta)}\Gamma(\delta)\,u_{k-1} + \Gamma(T-\delta)\,u_k .

The controller adds its own states (previous encoder samples, the observer
estimate, previous commands, a delayed force reading) and, per sample,

.. math::

    \tilde v_k = \frac{x_k - x_{k-1}}{T}, \quad
    \bar d_k = m\frac{\tilde v_k - \tilde v_{k-1}}{T} + b\,\frac{\tilde v_{k-1} + \tilde v_k}2
        - \big(w\,u_{k-1} + (1-w)\,u_{k-2}\big), \quad
    \hat d_k = \hat d_{k-1} + \frac{cT}{m + cT}(\bar d_k - \hat d_{k-1}),

the library's backward-Euler observer in 1-DOF (friction at the step's mean
velocity) fed the aligned torque of the controllers
(:func:`nldob.apps.paper.controllers.aligned_torque`, :math:`w` the torque
timing), and
:math:`u_k = -(1+K_f)K x_k + K_f F` with :math:`F` the force reading (closed
loop) or :math:`\hat d_k` (observer); :math:`u_k = -Kx_k` in open loop.
The loop is stable iff the spectral radius of the one-sample map is below 1;
the stability limit is the smallest :math:`K` at which it reaches 1 (log
grid, then bisection).

Reference results it reproduces: Colgate & Schenkel (1997),
:math:`K < 2b/T` for the rigid device alone; Diolaiti et al. (2006),
:math:`K < b/(T/2 + t_d)` with a delay :math:`t_d` (a DAC delay or a sample
of position delay); force feedback on the device alone,
:math:`K < 2b/((1+K_f)T)`, and with a hand mass :math:`m_h` outside the
sensor an instability at every :math:`K` once
:math:`K_f m_h/(m + m_h) > 1`, i.e. :math:`m_h > m/(K_f - 1)`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import linalg

from nldob.apps.paper.controllers import CONTROLLERS, ControllerKind, aligned_torque
from nldob.apps.paper.parameters import Hand, Parameters
from nldob.exceptions import InvalidParameterError
from nldob.typing import Matrix, Vector


@dataclass(frozen=True)
class ContinuousPlant:
    """Linear plant with the sensed outputs.

    Attributes:
        A: State matrix.
        B: Input matrix (n, 1).
        position: Row giving the handle position.
        force: Row giving the force of the hand on the handle.
        force_input: Coefficient of the held input in the force (ideal amplifier only).
    """

    A: Matrix
    B: Matrix
    position: Vector
    force: Vector
    force_input: float


def continuous_plant(params: Parameters, hand: Hand | None) -> ContinuousPlant:
    """The linear device (+ hand, + amplifier lag), states [(x_m, v_m,) x, v, (x_h, v_h,) (f_a)].

    A rigid grip adds the hand mass to the handle's, outside the sensor (F_s = F_arm - m_h a); a compliant one
    gives the hand mass its own states, x_h and v_h, and the sensor reads the grip force.
    """
    dev, lag = params.device, params.sensors.amplifier_lag
    mh, bh, kh = (hand.mass, hand.damping, hand.stiffness) if hand is not None else (0.0, 0.0, 0.0)
    compliant = hand is not None and hand.compliant
    if compliant and not mh > 0.0:
        raise InvalidParameterError(f"a compliant grip needs a hand mass > 0, got {mh!r}")
    b = dev.viscous
    two = dev.two_mass
    n = (4 if two else 2) + (2 if compliant else 0) + (1 if lag > 0 else 0)
    A, B = np.zeros((n, n)), np.zeros((n, 1))
    pos, force = np.zeros(n), np.zeros(n)
    ix, iv = (2, 3) if two else (0, 1)
    drive = np.zeros(n)  # force driving the handle side, as a row (input part separate)
    drive_input = 0.0
    if lag > 0:
        A[n - 1, n - 1] = -1.0 / lag
        B[n - 1, 0] = 1.0 / lag
    if two:
        kc, cc = dev.cable_stiffness, dev.cable_damping
        cable = np.zeros(n)
        cable[[0, 1, ix, iv]] = (kc, cc, -kc, -cc)
        A[0, 1] = 1.0
        if lag > 0:
            A[1, n - 1] += 1.0 / dev.motor_mass
        else:
            B[1, 0] += 1.0 / dev.motor_mass
        A[1] -= cable / dev.motor_mass
        drive = cable
    elif lag > 0:
        drive[n - 1] = 1.0
    else:
        drive_input = 1.0
    handle = dev.handle_mass
    pos[ix] = 1.0
    A[ix, iv] = 1.0
    if compliant and hand is not None:
        jx, jv = iv + 1, iv + 2
        grip = np.zeros(n)  # force of the hand on the handle, k1 (x_h - x) + b1 (v_h - v)
        grip[[ix, iv, jx, jv]] = (-hand.grip_stiffness, -hand.grip_damping, hand.grip_stiffness, hand.grip_damping)
        net = drive + grip
        net[iv] -= b
        A[iv] += net / handle
        B[iv, 0] += drive_input / handle
        A[jx, jv] = 1.0
        A[jv, jx] -= kh / mh
        A[jv, jv] -= bh / mh
        A[jv] -= grip / mh
        return ContinuousPlant(A=A, B=B, position=pos, force=grip, force_input=0.0)
    total = handle + mh
    arm = np.zeros(n)
    arm[[ix, iv]] = (-kh, -bh)
    net = drive + arm
    net[iv] -= b
    A[iv] += net / total
    B[iv, 0] += drive_input / total
    # F_s = F_arm - m_h a = (m_d/M) F_arm - (m_h/M)(drive - b v)
    force = (handle / total) * arm - (mh / total) * drive
    force[iv] += mh / total * b
    return ContinuousPlant(A=A, B=B, position=pos, force=force, force_input=-(mh / total) * drive_input)


def zoh(A: Matrix, B: Matrix, period: float) -> tuple[Matrix, Matrix]:
    """Zero-order-hold discretization (e^{Aτ}, Γ(τ)) by the matrix exponential of [[A, B], [0, 0]] τ."""
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A, B
    E = linalg.expm(block * period)
    return E[:n, :n], E[:n, n:]


@dataclass(frozen=True)
class Discrete:
    """The plant over one sample: ξ_{k+1} = A ξ_k + B_previous u_{k-1} + B_latest u_k.

    Attributes:
        A: e^{AT}.
        B_latest: Γ(T - δ), the input matrix of the command computed at this sample.
        B_previous: e^{A(T-δ)} Γ(δ), that of the command held until the DAC updates.
    """

    A: Matrix
    B_latest: Matrix
    B_previous: Matrix


def discretize(params: Parameters, plant: ContinuousPlant) -> Discrete:
    """The plant over one sample with the DAC updating ``params.sensors.dac_delay`` after the sample instant."""
    T, delay = params.control.period, params.sensors.dac_delay
    if not 0.0 <= delay < T:
        raise InvalidParameterError(f"dac_delay must lie in [0, T={T!r}), got {delay!r}")
    late_A, late_B = zoh(plant.A, plant.B, T - delay)
    early_A, early_B = zoh(plant.A, plant.B, delay)
    return Discrete(A=late_A @ early_A, B_latest=late_B, B_previous=late_A @ early_B)


def loop_matrix(
    params: Parameters,
    controller: ControllerKind,
    stiffness: float,
    hand: Hand | None,
    observer_gain: float = 83.0,
    position_delay: int = 0,
    discrete: Discrete | None = None,
) -> Matrix:
    """The one-sample map of the linearised closed loop.

    Args:
        params: Parameters (device, lag, DAC delay, force-sensor delay of 0 or 1, gains, torque timing).
        controller: ``"open_loop"``, ``"closed_loop"`` or ``"observer"``.
        stiffness: Wall stiffness K [N/m].
        hand: The attached hand, or ``None`` for the device alone.
        observer_gain: Observer constant c [N s/m].
        position_delay: Extra delay of the encoder reading, 0 or 1 sample.
        discrete: The plant over one sample if already computed (it depends on neither K nor the controller).

    Returns:
        The square matrix M with state_{k+1} = M state_k.
    """
    if controller not in CONTROLLERS:
        raise InvalidParameterError(f"controller {controller!r} is not one of {CONTROLLERS}")
    delay = params.sensors.force_delay
    if delay not in (0, 1) or position_delay not in (0, 1):
        raise InvalidParameterError(f"delays of 0 or 1 sample are supported, got {delay!r} and {position_delay!r}")
    plant = continuous_plant(params, hand)
    step = discretize(params, plant) if discrete is None else discrete
    n = step.A.shape[0]
    # extra states: x_{k-1}, x_{k-2}, d_hat_{k-1}, u_{k-1}, u_{k-2}, F_{k-1}, x(t_{k-1})
    X1, X2, DH, U1, U2, FD, XD = range(n, n + 7)
    size = n + 7

    def unit(i: int) -> Vector:
        row = np.zeros(size)
        row[i] = 1.0
        return row

    def padded(row: Vector) -> Vector:
        return np.concatenate([row, np.zeros(7)])

    true_position = padded(plant.position)
    y = unit(XD) if position_delay else true_position
    force_now = padded(plant.force) + plant.force_input * unit(U1)
    reading = unit(FD) if delay else force_now
    state = ControllerRows(X1=unit(X1), X2=unit(X2), DH=unit(DH), U1=unit(U1), U2=unit(U2))
    u, d_hat = control_law(params, controller, stiffness, observer_gain, y, reading, state)
    M = np.zeros((size, size))
    M[:n] = np.hstack([step.A, np.zeros((n, 7))]) + step.B_latest @ u[None, :] + step.B_previous @ unit(U1)[None, :]
    M[X1], M[X2], M[DH], M[U1], M[U2], M[FD], M[XD] = y, unit(X1), d_hat, u, unit(U1), force_now, true_position
    return M


@dataclass(frozen=True)
class ControllerRows:
    """Rows (linear forms over a loop's state) of the controller's stored samples.

    Attributes:
        X1: Encoder reading one sample ago.
        X2: Encoder reading two samples ago.
        DH: Observer estimate one sample ago.
        U1: Command one sample ago.
        U2: Command two samples ago.
    """

    X1: Vector
    X2: Vector
    DH: Vector
    U1: Vector
    U2: Vector


def control_law(
    params: Parameters,
    controller: ControllerKind,
    stiffness: float,
    observer_gain: float,
    y: Vector,
    reading: Vector,
    state: ControllerRows,
) -> tuple[Vector, Vector]:
    """The command u_k and the observer estimate d_hat_k as rows, from the encoder row ``y`` and force ``reading``."""
    T = params.control.period
    v_now = (y - state.X1) / T
    v_before = (state.X1 - state.X2) / T
    m, b = params.device.mass, params.device.viscous
    torque = aligned_torque(state.U1, state.U2, params.torque_timing)
    residual = m * (v_now - v_before) / T + b * (0.5 * (v_before + v_now)) - torque
    alpha = observer_gain * T
    d_hat = state.DH + alpha / (m + alpha) * (residual - state.DH)
    desired = -stiffness * y
    if controller == "open_loop":
        return desired, d_hat
    kf = params.control.closed_loop_force_gain if controller == "closed_loop" else params.control.observer_force_gain
    return (1.0 + kf) * desired + kf * (reading if controller == "closed_loop" else d_hat), d_hat


def spectral_radius(M: Matrix) -> float:
    """Largest eigenvalue modulus (``numpy.linalg.eigvals``)."""
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def stability_limit(
    params: Parameters,
    controller: ControllerKind,
    hand: Hand | None,
    observer_gain: float = 83.0,
    position_delay: int = 0,
    low: float = 10.0,
    high: float = 1.0e5,
    points: int = 60,
) -> float:
    """Smallest wall stiffness whose linearised loop has spectral radius >= 1.

    Returns ``inf`` if the loop is stable up to ``high``, and 0 if it is unstable already at ``low`` (a loop
    that no wall stiffness makes stable).
    """
    discrete = discretize(params, continuous_plant(params, hand))

    def unstable(K: float) -> bool:
        M = loop_matrix(params, controller, K, hand, observer_gain, position_delay, discrete)
        return spectral_radius(M) >= 1.0

    grid = np.geomspace(low, high, points)
    previous = low
    for K in grid:
        if unstable(float(K)):
            if K == grid[0]:
                return 0.0
            lo, hi = previous, float(K)
            while hi / lo - 1.0 > 1e-5:
                mid = math.sqrt(lo * hi)
                lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
            return hi
        previous = float(K)
    return math.inf
