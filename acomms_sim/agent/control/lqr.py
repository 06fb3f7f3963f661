"""LQR autopilot of the paper (section III-A, eqs. 14-17): design and the control law.

What lives here: the paper's linearisation ``linearise`` (A, B of eqs. 14-15), the weights
``LQRWeights`` with their tuned defaults, ``design_lqr`` (gains from the continuous
algebraic Riccati equation), the state error ``tracking_error`` (yaw-aligned position
error, wrapped yaw), the trim feed-forward ``trim_thrust`` and the control law
``lqr_thrust`` (with its saturation priority), plus set-point helpers. Pure functions,
batched over agents.
What does not: the thruster curve (``acomms_sim.agent.dynamics.thrusters``), the loop that
holds the thrust over a control period (``acomms_sim.agent.control.autopilot``).

The design model (paper eqs. 14-17, "C = I" as the paper takes it)::

    A = [[0, I], [0, -M^-1 (I + D_l)]]      (12 x 12)
    B = [[0], [M^-1 L]]                      (12 x 8)

i.e. the vehicle linearised at rest and level, where J(eta) = I and the quadratic drag has
zero slope; the paper's "C = I" adds a unit linear damping on every axis (the true
Coriolis terms vanish at rest). The gain K = R^-1 B^T P, with P from
``scipy.linalg.solve_continuous_are``, minimises the integral of e^T Q e + f^T R f.

The control law, per agent::

    f = f_trim(eta) - K e
    e = [R_z(psi)^T (p - p_ref), Theta - Theta_ref (yaw wrapped to [-pi, pi)), nu - nu_ref]

The position error is expressed in yaw-aligned axes so that the design, made at psi = 0,
holds at any heading (the linearisation about any yaw is the same in those axes). The
trim f_trim = -L^+ g(eta) cancels weight and buoyancy at the current attitude with the
minimum-norm thrust (L^+ the pseudo-inverse of the allocation matrix): with the paper's
numbers the vehicle is 122.5 N heavy in water, which the four heave thrusters carry as
38.4 N on each rear one and 22.8 N on each front one (the front pair sits further from the
centre of buoyancy), leaving the rear pair 13.0 N of their 51.4 N. Under saturation the
translational part of the feedback is scaled down so the attitude loops keep their
authority (``lqr_thrust``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from acomms_sim.agent.dynamics.params import VehicleParams

__all__ = [
    "DEFAULT_Q_DIAG",
    "DEFAULT_R_DIAG",
    "LQRGains",
    "LQRWeights",
    "design_lqr",
    "heading_deg_to_yaw",
    "linearise",
    "lqr_thrust",
    "setpoint",
    "tracking_error",
    "trim_thrust",
    "wrap_angle",
]

DEFAULT_Q_DIAG = (100.0, 100.0, 1000.0, 1000.0, 1000.0, 3000.0,
                  2000.0, 2000.0, 100.0, 1000.0, 1000.0, 100.0)
"""Default state weights [x y z (1/m^2), roll pitch yaw (1/rad^2), u v w (s^2/m^2),
p q r (s^2/rad^2)], with R = 1/N^2 per thruster.

Read as Bryson's rule (q_i = 1/e_i^2 for the error e_i that is worth 1 N of thrust): 10 cm
of horizontal position, 3 cm of depth, 1.8 deg of roll or pitch, 1.05 deg of yaw, 2.2 cm/s
of surge or sway speed, 10 cm/s of heave speed, 1.8 deg/s of roll or pitch rate, 0.1 rad/s
of yaw rate. Why: the horizontal loop is the slow one, its position-to-speed ratio
sqrt(100/2000) = 0.22 rad/s placing the two slowest poles at -0.225 1/s, which with the
quadratic drag of the nonlinear model settles the paper's Fig. 3 step in 20 s (the paper
reports about 20 s). Depth and attitude are stiff so that they hold when the thrusters
saturate: the surge pair sits 3 cm above the centre of buoyancy and the sway pair is
asymmetric fore-aft, so full surge thrust pitches and full sway thrust yaws the vehicle,
and these weights keep a 20 m step at full thrust within 2 deg of roll and pitch, 5 deg of
yaw and 6 cm of depth. The price is that the Fig. 3 step shows the paper's coupling
faintly: a 1.9 mm transient in depth, roll/pitch/yaw excursions of 0.08/0.12/0.36 deg
(``docs/vehicle-model.md``). The yaw-rate weight stays low because the yaw rate is
already the fastest mode (open-loop pole -14.4 1/s) and a stiffer one would put a pole
beyond -30 1/s, too fast for a 20 Hz loop."""

DEFAULT_R_DIAG = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
"""Default thrust weights, one per thruster, 1/N^2 (all thrusters alike)."""


@dataclass(frozen=True)
class LQRWeights:
    """The autopilot's tuning: diagonal LQR weights Q (12) and R (8), and saturation handling.

    Parameters
    ----------
    q_diag : tuple of 12 float
        Weights on the state error [x, y, z, roll, pitch, yaw, u, v, w, p, q, r], in
        1/m^2, 1/rad^2, s^2/m^2, s^2/rad^2; >= 0.
    r_diag : tuple of 8 float
        Weights on each thruster's thrust, 1/N^2; > 0.
    prioritise_attitude : bool
        When a command exceeds a thruster's limits, scale down the translational part of
        the feedback just enough that every thruster is within its limits, so the attitude
        loops keep full authority (see ``lqr_thrust``). False: plain saturation (the paper
        does not discuss saturation).
    """

    q_diag: tuple[float, ...] = DEFAULT_Q_DIAG
    r_diag: tuple[float, ...] = DEFAULT_R_DIAG
    prioritise_attitude: bool = True

    def __post_init__(self) -> None:
        q = tuple(float(v) for v in self.q_diag)
        r = tuple(float(v) for v in self.r_diag)
        if len(q) != 12 or not all(np.isfinite(q)) or min(q) < 0.0:
            raise ValueError("q_diag must be 12 finite numbers >= 0")
        if len(r) == 0 or not all(np.isfinite(r)) or min(r) <= 0.0:
            raise ValueError("r_diag must be finite numbers > 0, one per thruster")
        object.__setattr__(self, "q_diag", q)
        object.__setattr__(self, "r_diag", r)
        object.__setattr__(self, "prioritise_attitude", bool(self.prioritise_attitude))


@dataclass(frozen=True, eq=False)
class LQRGains:
    """The result of ``design_lqr``: everything ``lqr_thrust`` needs.

    Attributes
    ----------
    K : ndarray, shape (8, 12)
        Feedback gain, N per unit of state error.
    A : ndarray, shape (12, 12)
        Design model (paper eq. 14).
    B : ndarray, shape (12, 8)
        Design model (paper eq. 15).
    poles : ndarray of complex, shape (12,)
        Eigenvalues of A - B K, 1/s, sorted by real part then imaginary part.
    weights : LQRWeights
    params : VehicleParams
        The vehicle the gains were designed for.
    trim_map : ndarray, shape (8, 3)
        f_trim = trim_map @ k with k the world's up axis in body axes: -L^+ G.
    split_map : ndarray, shape (15, 16)
        [k, e] @ split_map = [trim and roll/pitch feedback | the rest of the feedback],
        the two parts ``lqr_thrust`` adds (scaling the second under saturation).
    thrust_limits_N : tuple of float
        (max forward, max reverse) thrust of the vehicle's thruster curve, N.
    """

    K: NDArray[np.float64]
    A: NDArray[np.float64]
    B: NDArray[np.float64]
    poles: NDArray[np.complex128]
    weights: LQRWeights
    params: VehicleParams = field(repr=False)
    trim_map: NDArray[np.float64] = field(repr=False)
    split_map: NDArray[np.float64] = field(repr=False)
    thrust_limits_N: tuple[float, float] = (0.0, 0.0)


# Error components whose feedback is scaled down under saturation (translation); the trim and
# the attitude part (roll, pitch, yaw and their rates: 3, 4, 5, 9, 10, 11) keep full authority.
_SCALABLE = np.array([0, 1, 2, 6, 7, 8])  # x, y, z, u, v, w


def linearise(params: VehicleParams) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The paper's design model A, B (eqs. 14-15, with C = I).

    Parameters
    ----------
    params : VehicleParams

    Returns
    -------
    A : ndarray, shape (12, 12)
    B : ndarray, shape (12, n_thrusters)
    """
    minv = params.mass_matrix_inv
    n_thr = params.n_thrusters
    a = np.zeros((12, 12))
    a[:6, 6:] = np.eye(6)
    a[6:, 6:] = -minv @ (np.eye(6) + np.diag(params.damping_linear))
    b = np.zeros((12, n_thr))
    b[6:, :] = minv @ params.allocation
    return a, b


def design_lqr(params: VehicleParams, weights: LQRWeights | None = None) -> LQRGains:
    """LQR gains from the continuous algebraic Riccati equation.

    Parameters
    ----------
    params : VehicleParams
    weights : LQRWeights, optional
        Defaults to ``LQRWeights()``.

    Returns
    -------
    LQRGains

    Raises
    ------
    ValueError
        If the number of thrust weights differs from the number of thrusters, or the
        Riccati equation has no stabilising solution.
    """
    w = LQRWeights() if weights is None else weights
    if len(w.r_diag) != params.n_thrusters:
        raise ValueError(f"r_diag has {len(w.r_diag)} weights for {params.n_thrusters} "
                         "thrusters")
    a, b = linearise(params)
    q, r = np.diag(w.q_diag), np.diag(w.r_diag)
    try:
        p = scipy.linalg.solve_continuous_are(a, b, q, r)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(f"no stabilising LQR solution for these weights: {exc}") from exc
    k = np.linalg.solve(r, b.T @ p)
    poles = np.linalg.eigvals(a - b @ k).astype(complex)
    poles = poles[np.lexsort((poles.imag, poles.real))]
    # The solver may return the Riccati solution that is not stabilising (scipy >= 1.17 does
    # where a state has no cost: its pole stays at the origin) rather than raise; a pole whose
    # time constant exceeds 10^6 s is no autopilot either.
    if not np.all(np.isfinite(poles)) or poles.real.max() >= -_SLOWEST_POLE:
        raise ValueError("no stabilising LQR solution for these weights: a closed-loop pole "
                         f"at {poles.real.max():.3g} 1/s (every pole needs a real part below "
                         f"-{_SLOWEST_POLE:g} 1/s; weight every state in q_diag)")
    trim_map = -np.linalg.pinv(params.allocation) @ params.restoring_map
    split = np.zeros((15, 2 * params.n_thrusters))
    split[:3, :params.n_thrusters] = trim_map.T
    kept = np.setdiff1d(np.arange(12), _SCALABLE)
    split[3 + kept, :params.n_thrusters] = -k.T[kept]
    split[3 + _SCALABLE, params.n_thrusters:] = -k.T[_SCALABLE]
    for arr in (k, a, b, poles, trim_map, split):
        arr.setflags(write=False)
    curve = params.thruster_curve
    return LQRGains(K=k, A=a, B=b, poles=poles, weights=w, params=params, trim_map=trim_map,
                    split_map=split, thrust_limits_N=(curve.max_forward_N, curve.max_reverse_N))


_SLOWEST_POLE = 1e-6
"""1/s: the closed loop's poles must have real parts below minus this."""


def wrap_angle(angle: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles to [-pi, pi).

    Parameters
    ----------
    angle : array_like, any shape
        rad.

    Returns
    -------
    ndarray, same shape
    """
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def heading_deg_to_yaw(heading_deg: ArrayLike) -> NDArray[np.float64]:
    """Yaw (rad, counter-clockwise from east) for a compass heading (deg, clockwise from north).

    Parameters
    ----------
    heading_deg : array_like, any shape

    Returns
    -------
    ndarray, same shape, wrapped to [-pi, pi)
    """
    return wrap_angle(np.radians(90.0 - np.asarray(heading_deg, dtype=float)))


def setpoint(x: ArrayLike, y: ArrayLike, z: ArrayLike, yaw: ArrayLike = 0.0) -> NDArray[np.float64]:
    """A position and heading set-point as a reference state (level, at rest).

    Parameters
    ----------
    x, y, z : array_like, scalars or shape (n,)
        World position, m (z up: depth is -z).
    yaw : array_like, scalar or shape (n,)
        Yaw, rad, counter-clockwise from east (``heading_deg_to_yaw`` converts a compass
        heading).

    Returns
    -------
    ndarray, shape (12,) if all are scalars, else (n, 12)
        [x, y, z, 0, 0, yaw, 0, 0, 0, 0, 0, 0].
    """
    parts = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, z, yaw)))
    out = np.zeros(parts[0].shape + (12,))
    out[..., 0], out[..., 1], out[..., 2], out[..., 5] = parts
    return out


def tracking_error(x: ArrayLike, x_ref: ArrayLike) -> NDArray[np.float64]:
    """The state error the gain acts on: position in yaw-aligned axes, yaw wrapped.

    Parameters
    ----------
    x : array_like, shape (12,) or (n, 12)
        State(s).
    x_ref : array_like, shape (12,) or (n, 12)
        Reference state(s), broadcast against ``x``.

    Returns
    -------
    ndarray, shape of ``x`` broadcast with ``x_ref``
        [R_z(psi)^T (p - p_ref), phi - phi_ref, theta - theta_ref, wrap(psi - psi_ref),
        nu - nu_ref], wrap to [-pi, pi).
    """
    xa = np.asarray(x, dtype=float)
    e = xa - np.asarray(x_ref, dtype=float)
    psi = np.broadcast_to(xa[..., 5], e.shape[:-1])
    _rotate_and_wrap(e, np.cos(psi), np.sin(psi))
    return e


def _rotate_and_wrap(e: NDArray[np.float64], c: NDArray[np.float64],
                     s: NDArray[np.float64]) -> None:
    ex = e[..., 0].copy()
    e[..., 0] = c * ex + s * e[..., 1]
    e[..., 1] = c * e[..., 1] - s * ex
    e[..., 5] = (e[..., 5] + np.pi) % (2.0 * np.pi) - np.pi


def trim_thrust(x: ArrayLike, gains: LQRGains) -> NDArray[np.float64]:
    """Feed-forward thrust that cancels weight and buoyancy at the current attitude.

    Parameters
    ----------
    x : array_like, shape (12,) or (n, 12)
        State(s); only roll and pitch matter.
    gains : LQRGains
        Carries the map -L^+ G.

    Returns
    -------
    ndarray, shape (8,) or (n, 8)
        N. Level, with the paper's numbers: 0 on thrusters 1-4, 38.4 N on the rear heave
        thrusters 5 and 8, 22.8 N on the front ones 6 and 7 (sum 122.5 N).
    """
    xa = np.asarray(x, dtype=float)
    phi, theta = xa[..., 3], xa[..., 4]
    ct = np.cos(theta)
    k = np.stack([-np.sin(theta), ct * np.sin(phi), ct * np.cos(phi)], axis=-1)
    return k @ gains.trim_map.T


def lqr_thrust(x: ArrayLike, x_ref: ArrayLike, gains: LQRGains,
               params: VehicleParams | None = None) -> NDArray[np.float64]:
    """Commanded thrust per thruster: trim feed-forward minus LQR feedback.

    ``f = trim_thrust(x) - K tracking_error(x, x_ref)``. With
    ``gains.weights.prioritise_attitude`` (the default) and a command beyond a thruster's
    limits, the translational part of the feedback (the x, y, z, u, v, w columns of K) is
    multiplied by the largest alpha in [0, 1] that brings every thruster within its limits,
    while the trim and the attitude part (roll, pitch, yaw and their rates) keep full
    authority: a simple prioritised allocation, per agent. Without it a large set-point
    change saturates the thrusters on position error and starves the attitude loops: with
    the default weights a set-point 10 m astern with a 180 deg turn then rolls the vehicle
    by 18 deg, and one 100 m to port capsizes it.

    Parameters
    ----------
    x : array_like, shape (12,) or (n, 12)
        State(s).
    x_ref : array_like, shape (12,) or (n, 12)
        Reference(s), e.g. from ``setpoint``; broadcast against ``x``.
    gains : LQRGains
        From ``design_lqr``; carries the trim map and thrust limits of its vehicle.
    params : VehicleParams, optional
        If given, checked to be the vehicle ``gains`` was designed for.

    Returns
    -------
    ndarray, shape (8,) or (n, 8)
        Commanded thrust, N, before the thruster curve (``delivered_thrust``) limits it.
    """
    if params is not None and params is not gains.params and params != gains.params:
        raise ValueError("gains were designed for different vehicle parameters")
    xa = np.asarray(x, dtype=float)
    single = xa.ndim == 1
    x2 = xa.reshape(1, 12) if single else xa
    e = x2 - np.asarray(x_ref, dtype=float)
    n = e.shape[0]
    c = np.cos(x2[:, 3:6])
    s = np.sin(x2[:, 3:6])
    # z = [k, e'] with k the world's up axis in body axes and e' = tracking_error(x, x_ref),
    # written out here because this runs at every control step for every agent.
    z = np.empty((n, 15))
    z[:, 0] = -s[:, 1]
    np.multiply(c[:, 1], s[:, 0], out=z[:, 1])
    np.multiply(c[:, 1], c[:, 0], out=z[:, 2])
    z[:, 3:] = e
    cp, sp = c[:, 2], s[:, 2]
    np.multiply(cp, e[:, 0], out=z[:, 3])
    z[:, 3] += sp * e[:, 1]
    np.multiply(cp, e[:, 1], out=z[:, 4])
    z[:, 4] -= sp * e[:, 0]
    np.remainder(e[:, 5] + np.pi, 2.0 * np.pi, out=z[:, 8])
    z[:, 8] -= np.pi
    parts = z @ gains.split_map  # [kept part | scalable part], (n, 2 m)
    m = gains.K.shape[0]
    kept, scal = parts[:, :m], parts[:, m:]
    f = kept + scal
    if gains.weights.prioritise_attitude:
        hi, lo = gains.thrust_limits_N
        if f.max() > hi or f.min() < lo:
            room = np.where(scal > 0.0, hi - kept, kept - lo)
            ratio = room / np.maximum(np.abs(scal), 1e-300)
            alpha = np.minimum(np.maximum(ratio.min(axis=1, keepdims=True), 0.0), 1.0)
            f = kept + alpha * scal
    return f[0] if single else f
