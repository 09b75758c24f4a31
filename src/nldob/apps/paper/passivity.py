r"""The passivity bound: the stiffness below which the device is passive at the hand's port, whatever the hand.

A loop coupled to a passive hand is stable if the device's port, from the hand's force :math:`F` on the handle to
the handle's velocity, is passive (the passivity theorem); the largest such :math:`K` is then a bound that no
passive hand's stability limit lies below. Colgate & Schenkel (1997) give it in closed form for the ideal
sampled-data virtual wall (zero-order hold, ideal amplifier, position feedback only): :math:`b > KT/2 + B`.

Here it is computed for each controller at the headline conditions (amplifier lag, DAC delay, force-sensor delay,
observer) from the lifted model of the port. The hand's force is held over each of :math:`N` sub-intervals of
length :math:`h = T/N`; over one sample the device maps the stacked forces :math:`f_k \in \mathbb R^N` to the
stacked mean velocities :math:`y_k = \Delta x / h` through the linear periodic system, lifted to the LTI system
:math:`z_{k+1} = A z_k + B f_k`, :math:`y_k = C z_k + D f_k`, whose input power is exact,
:math:`\sum_j f_{k,j}\,\Delta x_{k,j} = h\,f_k^\top y_k`. It is passive iff :math:`A` is stable and

.. math::

    G(e^{j\theta}) + G(e^{j\theta})^H \succeq 0, \qquad G(z) = C(zI - A)^{-1}B + D, \quad 0 \le \theta \le \pi.

The force sensor sits between the handle and the hand (a rigid grip; the hand's mass is the hand's), so it reads
:math:`F` at the sample instant. With :math:`N \to \infty` any force the hand can produce is covered; for the
ideal virtual wall the bound tends to :math:`2b/T` (tested). A force loop that feeds back the held force reading
is not passive at any stiffness: its port's real part at high frequency is about
:math:`(b - \omega m K_f \sin(\omega T/2))/|j\omega m + b|^2 < 0`, so its bound is 0, as the rigid arm's
instability at every K shows.

The time-domain passivity observer (Hannaford & Ryu 2002) watches the same port on a simulated run: with
:math:`f(k)` the force of the hand on the handle and :math:`v(k)` the handle's velocity at sample :math:`k`,

.. math::

    E_{obs}(n) = \Delta T \sum_{k=0}^{n} f(k)\, v(k),

the energy put into the device (positive into it); a device at rest at the start is passive over the run iff
:math:`E_{obs}(n) \ge 0` for every :math:`n`, and the run is *active* when :math:`E_{obs}` falls below
:math:`-\varepsilon` at some sample. The allowance :math:`\varepsilon` (:func:`observer_allowance`) is what the
simulated run adds to the linear port that the bound is computed for, each term a bound on the work it can do:

- encoder quantization: the wall force is computed from :math:`\Delta\,\mathrm{round}(x/\Delta)`, an error of at
  most :math:`K\Delta/2` in :math:`F_d` (times :math:`1 + K_f` in a force loop), which enters the handle's
  equation beside the hand's force, so it can do at most :math:`(1 + K_f) K \Delta/2 \int |v|\,dt`;
- the force reading (closed loop): quantization and noise, at most :math:`K_f (q_F/2 + 3\sigma_F)` per sample
  (three standard deviations), over the same :math:`\int |v|\,dt`; the observer's estimate (observer-based):
  the backward-difference velocity of the quantized position errs by at most :math:`\Delta/T`, which the
  observer passes with its high-frequency gain :math:`c`, so :math:`K_f c \Delta/T`;
- Karnopp friction inside its zero-velocity band, where it may push along the motion: at most
  :math:`f_c \int_{|v| < \delta_v} |v|\,dt`; outside the band friction only dissipates;
- the sampled sum against the integral :math:`\int_0^{t_n} g\,dt`, :math:`g = f v`: the left sum is the trapezoidal
  rule plus :math:`\Delta T (g(0) - g(n))/2`, and the trapezoidal rule errs by :math:`\Delta T^3 |\ddot g|/12` per
  sample, so :math:`\Delta T \max|g|/2 + (\Delta T/12) \sum_k |g(k+1) - 2g(k) + g(k-1)|` (the second difference
  standing for :math:`\Delta T^2 \ddot g`: an estimate, exact to leading order where the sampling resolves
  :math:`g`, and large where it does not, e.g. a buzz at the Nyquist frequency, which a 1 kHz observer cannot see).

The integrals are taken at the samples. Friction, the unilateral wall and the amplifier's limit are nonlinear;
a wall of slope between 0 and :math:`K` is passive under the same condition as the linear one (Miller, Colgate &
Freeman 2000, for the ideal sampled wall), and Coulomb friction only dissipates, so below the bound a run may
dip below zero by :math:`\varepsilon` at most.
"""

from __future__ import annotations

import math

import numpy as np

from nldob.apps.paper.controllers import CONTROLLERS, ControllerKind
from nldob.apps.paper.linear import ControllerRows, continuous_plant, control_law, spectral_radius, zoh
from nldob.apps.paper.parameters import Parameters
from nldob.exceptions import InvalidParameterError
from nldob.typing import Matrix, Vector

#: Sub-intervals per sample over which the hand's force is held.
SUBINTERVALS = 50
#: Frequencies (rad per sample) at which the port's Hermitian part is checked: log-spaced at low frequency, where
#: the margin of the virtual wall shrinks as (1 - cos theta), then evenly to Nyquist.
THETAS = np.concatenate([np.geomspace(1e-3, 0.1, 40, endpoint=False), np.linspace(0.1, math.pi, 400)])


def lifted_port(
    params: Parameters,
    controller: ControllerKind,
    stiffness: float,
    observer_gain: float,
    subintervals: int = SUBINTERVALS,
) -> tuple[Matrix, Matrix, Matrix, Matrix]:
    """The lifted port (A, B, C, D): N held hand forces per sample in, N sub-interval mean velocities out."""
    if controller not in CONTROLLERS:
        raise InvalidParameterError(f"controller {controller!r} is not one of {CONTROLLERS}")
    delay = params.sensors.force_delay
    if delay not in (0, 1):
        raise InvalidParameterError(f"a force-sensor delay of 0 or 1 sample is supported, got {delay!r}")
    plant = continuous_plant(params, None)
    n = plant.A.shape[0]
    ix = int(np.flatnonzero(plant.position)[0])
    hand_input = np.zeros((n, 1))
    hand_input[ix + 1, 0] = 1.0 / params.device.handle_mass
    h = params.control.period / subintervals
    Ad, Bd = zoh(plant.A, np.hstack([plant.B, hand_input]), h)
    dac_steps = round(params.sensors.dac_delay / h)
    X1, X2, DH, U1, U2, FD = range(n, n + 6)
    size = n + 6 + subintervals

    def unit(i: int) -> np.ndarray:
        row = np.zeros(size)
        row[i] = 1.0
        return row

    first_force = unit(n + 6)
    position = np.concatenate([plant.position, np.zeros(6 + subintervals)])
    reading = unit(FD) if delay else first_force
    state = ControllerRows(X1=unit(X1), X2=unit(X2), DH=unit(DH), U1=unit(U1), U2=unit(U2))
    u, d_hat = control_law(params, controller, stiffness, observer_gain, position, reading, state)
    xi = np.hstack([np.eye(n), np.zeros((n, 6 + subintervals))])
    outputs = []
    for j in range(subintervals):
        applied = unit(U1) if j < dac_steps else u
        after = Ad @ xi + np.outer(Bd[:, 0], applied) + np.outer(Bd[:, 1], unit(n + 6 + j))
        outputs.append(plant.position @ (after - xi) / h)
        xi = after
    rows = np.vstack([xi, position, unit(X1), d_hat, u, unit(U1), first_force])
    out = np.vstack(outputs)
    m = n + 6
    return rows[:, :m], rows[:, m:], out[:, :m], out[:, m:]


def port_margin(A: Matrix, B: Matrix, C: Matrix, D: Matrix) -> float:
    """Smallest eigenvalue of G + G^H over :data:`THETAS`; ``-inf`` if A is not stable."""
    if spectral_radius(A) >= 1.0:
        return -math.inf
    z = np.exp(1j * THETAS)
    values, vectors = np.linalg.eig(A)
    if np.linalg.cond(vectors) < 1e8:  # diagonalizable: G(z) = C V diag(1/(z - lambda)) V^-1 B + D, all z at once
        left, right = C @ vectors, np.linalg.solve(vectors, B)
        G = np.einsum("ij,tj,jk->tik", left, 1.0 / (z[:, None] - values[None, :]), right) + D
    else:
        eye = np.eye(A.shape[0])
        G = np.stack([C @ np.linalg.solve(zk * eye - A, B) + D for zk in z])
    return float(np.linalg.eigvalsh(G + np.conj(np.swapaxes(G, 1, 2)))[:, 0].min())


def passive(params: Parameters, controller: ControllerKind, stiffness: float, observer_gain: float) -> bool:
    """Whether the device's port is passive with the wall at ``stiffness`` (margin within round-off of 0 or above)."""
    A, B, C, D = lifted_port(params, controller, stiffness, observer_gain)
    return port_margin(A, B, C, D) >= -1e-9 * float(np.abs(D).max())


def passivity_bound(params: Parameters, controller: ControllerKind, observer_gain: float, high: float = 1.0e5) -> float:
    """The largest stiffness at which the port is passive (0 if it is not passive at any; bisection in ln K)."""
    low = 1.0
    if not passive(params, controller, low, observer_gain):
        return 0.0
    if passive(params, controller, high, observer_gain):
        return math.inf
    while high / low - 1.0 > 1e-4:
        mid = math.sqrt(low * high)
        low, high = (mid, high) if passive(params, controller, mid, observer_gain) else (low, mid)
    return low


def passivity_observer(force: Vector, velocity: Vector, period: float) -> Vector:
    """Hannaford & Ryu's observed energy E_obs(n) = T sum_{k <= n} f(k) v(k) [J], power into the device positive.

    Args:
        force: Force of the hand on the handle at each sample [N].
        velocity: Handle velocity at each sample [m/s].
        period: Sample period T [s].

    Raises:
        InvalidParameterError: Unequal or non-1-D records, a non-positive period or a non-finite sample.
    """
    f = np.asarray(force, dtype=np.float64)
    v = np.asarray(velocity, dtype=np.float64)
    if f.ndim != 1 or f.shape != v.shape:
        raise InvalidParameterError(f"force {f.shape} and velocity {v.shape} must be equal 1-D shapes")
    if not period > 0.0:
        raise InvalidParameterError(f"period must be > 0 s, got {period!r}")
    power = f * v
    if not np.all(np.isfinite(power)):
        raise InvalidParameterError(f"force and velocity must be finite; sample {int(np.argmin(np.isfinite(power)))}")
    energy: Vector = period * np.cumsum(power)
    return energy


def observer_allowance(
    params: Parameters,
    controller: ControllerKind,
    stiffness: float,
    force: Vector,
    velocity: Vector,
    observer_gain: float = 0.0,
) -> float:
    """The energy [J] a run of ``controller`` may fall below zero by with the port passive (see the module).

    The quantization, force-reading (or observer, at ``observer_gain`` c [N s/m]), friction-band and
    discretization terms, from the run's samples ``force`` [N] and ``velocity`` [m/s].
    """
    if controller not in CONTROLLERS:
        raise InvalidParameterError(f"controller {controller!r} is not one of {CONTROLLERS}")
    T, sensors, device = params.control.period, params.sensors, params.device
    v = np.abs(np.asarray(velocity, dtype=np.float64))
    kf = {
        "open_loop": 0.0,
        "closed_loop": params.control.closed_loop_force_gain,
        "observer": params.control.observer_force_gain,
    }[controller]
    force_error = (1.0 + kf) * stiffness * sensors.encoder_resolution / 2.0
    if controller == "closed_loop":
        force_error += kf * (sensors.force_resolution / 2.0 + 3.0 * sensors.force_noise)
    elif controller == "observer":
        force_error += kf * observer_gain * sensors.encoder_resolution / T
    path = T * float(v.sum())
    band = T * float(v[v < device.karnopp_band].sum()) if device.friction == "karnopp" else 0.0
    return force_error * path + device.coulomb * band + sampling_error(force, velocity, T)


def sampling_error(force: Vector, velocity: Vector, period: float) -> float:
    """The sampled sum's error against the integral of f v [J]: T max abs(g) / 2 + (T/12) sum abs(Δ²g)."""
    g = np.asarray(force, dtype=np.float64) * np.asarray(velocity, dtype=np.float64)
    return period * float(np.abs(g).max(initial=0.0)) / 2.0 + period * float(np.abs(np.diff(g, 2)).sum()) / 12.0
