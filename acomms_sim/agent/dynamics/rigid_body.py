"""Six-degree-of-freedom rigid-body equations of motion, batched over agents.

What lives here: the state layout, the kinematic transformations (rotation matrix R, Euler
rate matrix T, J = diag(R, T)), the force terms (Coriolis C(nu) nu, damping D(nu) nu,
restoring forces) and ``rhs(t, x, tau, params)``, the time derivative of the state for
body forces and moments ``tau``. Pure functions of numpy arrays: no SimPy, no integrator.
What does not: thrusters and their curve (``thrusters.py``), integration
(``integrators.py``), the autopilot (``acomms_sim.agent.control``).

State x, shape (12,) or (n_agents, 12)::

    [x, y, z, phi, theta, psi, u, v, w, p, q, r]

- eta = [x, y, z, phi, theta, psi]: position in the world frame (m; x east, y north, z up)
  and the zyx Euler angles roll phi, pitch theta, yaw psi (rad) of Fossen (2021), section
  2.2.1: R = Rz(psi) Ry(theta) Rx(phi). Note: the paper's eq. 12 names theta the roll and
  phi the pitch; here, as in Fossen, phi is roll and theta pitch.
- nu = [u, v, w, p, q, r]: body-frame linear (m/s) and angular (rad/s) velocities.

The body frame is x forward, y to port, z up (the paper's "positive z being up"), so all
formulas are Fossen's but in a z-up frame: yaw psi is measured counter-clockwise from east
(compass heading = 90 deg - psi), a positive pitch puts the nose *down*, a positive roll
lowers the starboard side.

Equations (Fossen 2021, eqs. 2.40 and 6.1-6.3; paper eqs. 6-11)::

    eta_dot = J(eta) nu
    M nu_dot + C(nu) nu + D(nu) nu = tau + G k(eta)

with M = M_rb + M_A, C(nu) the Coriolis-centripetal matrix of M (Fossen 2021, Theorem 3.2;
omitted if ``params.coriolis`` is false), D(nu) = D_l + D_q |nu| (diagonal), and the
restoring forces acting on the body G k(eta), k = R^T e_z the world's up axis in body axes,
G = [(B - W) I; S(B r_b - W r_g)]. The paper neglects C (its eq. 14 puts C = I, which only
its linearisation uses).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from acomms_sim.agent.dynamics.params import VehicleParams

__all__ = [
    "FACTOR_NAMES",
    "PolynomialForm",
    "STATE_NAMES",
    "coriolis_forces",
    "damping_forces",
    "euler_rate_matrix",
    "kinematics_matrix",
    "restoring_forces",
    "input_rates",
    "polynomial_form",
    "rhs",
    "rhs_poly",
    "rhs_t",
    "rotation_matrix",
]

STATE_NAMES = ("x", "y", "z", "roll", "pitch", "yaw", "u", "v", "w", "p", "q", "r")
"""Names of the 12 state components, in order (the column names of ``states.parquet``)."""

# Index tables for the three cross products of C(nu) nu = [w x a; v x a + w x b], where
# [a; b] = M nu: cross k (k = 0..8) is nu[_I1[k]] (M nu)[_J1[k]] - nu[_I2[k]] (M nu)[_J2[k]],
# and _SUM adds the 9 rows up into the 6 of C(nu) nu.
_I1 = (4, 5, 3, 1, 2, 0, 4, 5, 3)
_J1 = (2, 0, 1, 2, 0, 1, 5, 3, 4)
_I2 = (5, 3, 4, 2, 0, 1, 5, 3, 4)
_J2 = (1, 2, 0, 1, 2, 0, 4, 5, 3)
_SUM = np.hstack([np.vstack([np.eye(3), np.zeros((3, 3))]),
                  np.vstack([np.zeros((3, 3)), np.eye(3)]),
                  np.vstack([np.zeros((3, 3)), np.eye(3)])])


def rotation_matrix(euler: ArrayLike) -> NDArray[np.float64]:
    """Body-to-world rotation R = Rz(psi) Ry(theta) Rx(phi) (Fossen 2021, eq. 2.18).

    Parameters
    ----------
    euler : array_like, shape (3,) or (n, 3)
        Roll, pitch, yaw, rad.

    Returns
    -------
    ndarray, shape (3, 3) or (n, 3, 3)
        Proper orthogonal; world-frame vector = R @ body-frame vector.
    """
    e = np.asarray(euler, dtype=float)
    c, s = np.cos(e), np.sin(e)
    cf, ct, cp = c[..., 0], c[..., 1], c[..., 2]
    sf, st, sp = s[..., 0], s[..., 1], s[..., 2]
    rows = [
        [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
        [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
        [-st, ct * sf, ct * cf],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def euler_rate_matrix(euler: ArrayLike) -> NDArray[np.float64]:
    """T(Theta) mapping body angular velocity to Euler-angle rates (Fossen 2021, eq. 2.41).

    Parameters
    ----------
    euler : array_like, shape (3,) or (n, 3)
        Roll, pitch, yaw, rad; singular at pitch = +/-90 deg.

    Returns
    -------
    ndarray, shape (3, 3) or (n, 3, 3)
        [phi_dot, theta_dot, psi_dot] = T @ [p, q, r].
    """
    e = np.asarray(euler, dtype=float)
    cf, sf = np.cos(e[..., 0]), np.sin(e[..., 0])
    ct, tt = np.cos(e[..., 1]), np.tan(e[..., 1])
    one, zero = np.ones_like(cf), np.zeros_like(cf)
    rows = [[one, sf * tt, cf * tt], [zero, cf, -sf], [zero, sf / ct, cf / ct]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def kinematics_matrix(eta: ArrayLike) -> NDArray[np.float64]:
    """J(eta) = diag(R(Theta), T(Theta)), so that eta_dot = J(eta) nu (Fossen 2021, eq. 2.40).

    Parameters
    ----------
    eta : array_like, shape (6,) or (n, 6)
        Position (m) and Euler angles (rad); only the angles matter.

    Returns
    -------
    ndarray, shape (6, 6) or (n, 6, 6)
    """
    e = np.asarray(eta, dtype=float)
    euler = e[..., 3:6]
    out = np.zeros(e.shape[:-1] + (6, 6))
    out[..., :3, :3] = rotation_matrix(euler)
    out[..., 3:, 3:] = euler_rate_matrix(euler)
    return out


def coriolis_forces(nu: ArrayLike, params: VehicleParams) -> NDArray[np.float64]:
    """C(nu) nu for the mass matrix M (Fossen 2021, Theorem 3.2; ``m2c`` in his simulator).

    With [a; b] = M nu, C(nu) nu = [w x a; v x a + w x b], w = [p, q, r], v = [u, v, w].

    Parameters
    ----------
    nu : array_like, shape (6,) or (n, 6)
        Body velocities.
    params : VehicleParams

    Returns
    -------
    ndarray, same shape as ``nu``
        N and N m (zero if ``params.coriolis`` is false).
    """
    n = np.asarray(nu, dtype=float)
    if not params.coriolis:
        return np.zeros_like(n)
    ab = n @ params.mass_matrix.T
    a, b = ab[..., :3], ab[..., 3:]
    v, w = n[..., :3], n[..., 3:]
    return np.concatenate([np.cross(w, a), np.cross(v, a) + np.cross(w, b)], axis=-1)


def damping_forces(nu: ArrayLike, params: VehicleParams) -> NDArray[np.float64]:
    """D(nu) nu = (D_l + D_q |nu|) nu, diagonal (paper eqs. 9-11).

    Parameters
    ----------
    nu : array_like, shape (6,) or (n, 6)
    params : VehicleParams

    Returns
    -------
    ndarray, same shape as ``nu``
        N and N m, opposing the motion.
    """
    n = np.asarray(nu, dtype=float)
    return (params.damping_linear + params.damping_quadratic * np.abs(n)) * n


def restoring_forces(eta: ArrayLike, params: VehicleParams) -> NDArray[np.float64]:
    """Weight and buoyancy acting on the body, in body axes (Fossen 2021, eq. 4.6, z up).

    Parameters
    ----------
    eta : array_like, shape (6,) or (n, 6)
    params : VehicleParams

    Returns
    -------
    ndarray, same shape as ``eta``
        [force (N); moment about the origin (N m)]. Level, with the defaults:
        [0, 0, -122.5, 0, 0, 0] (the vehicle is heavy).
    """
    e = np.asarray(eta, dtype=float)
    phi, theta = e[..., 3], e[..., 4]
    k = np.stack([-np.sin(theta), np.cos(theta) * np.sin(phi), np.cos(theta) * np.cos(phi)],
                 axis=-1)
    return k @ params.restoring_map.T


def rhs(t: float, x: ArrayLike, tau: ArrayLike, params: VehicleParams) -> NDArray[np.float64]:
    """Time derivative of the state for body forces and moments ``tau``.

    Parameters
    ----------
    t : float
        Time, s (unused: the model is time-invariant; kept for integrator signatures).
    x : array_like, shape (12,) or (n, 12)
        State(s), see the module docstring.
    tau : array_like, shape (6,) or (n, 6)
        Control forces and moments in body axes [X, Y, Z, K, M, N] (N, N m), e.g.
        ``params.allocation @ thrust``. Broadcast against ``x``.
    params : VehicleParams

    Returns
    -------
    ndarray, same shape as ``x``
        [eta_dot, nu_dot] (m/s, rad/s, m/s^2, rad/s^2).
    """
    xa = np.asarray(x, dtype=float)
    ta = np.asarray(tau, dtype=float)
    if xa.shape[-1] != 12 or ta.shape[-1] != 6:
        raise ValueError(f"x must end in 12 and tau in 6, got {xa.shape} and {ta.shape}")
    if xa.ndim == 1:
        return rhs_t(xa.reshape(12, 1), ta.reshape(6, 1), params)[:, 0]
    ta2 = np.broadcast_to(ta, (xa.shape[0], 6))
    return np.ascontiguousarray(rhs_t(xa.T, ta2.T, params).T)


def rhs_t(xt: NDArray[np.float64], taut: NDArray[np.float64],
          params: VehicleParams) -> NDArray[np.float64]:
    """``rhs`` on transposed arrays (one column per agent), as the integrators call it.

    Parameters
    ----------
    xt : ndarray, shape (12, n)
        States, one column per agent.
    taut : ndarray, shape (6, n) or (6, 1)
        Body forces and moments, N and N m.
    params : VehicleParams

    Returns
    -------
    ndarray, shape (12, n)
    """
    form = polynomial_form(params)
    return rhs_poly(xt, input_rates(taut, form), form)


@dataclass(frozen=True, eq=False)
class PolynomialForm:
    """The right-hand side as a linear map of products of a few basic quantities.

    Every term of ``rhs`` is a constant times a product of at most four of the 20
    "factors" (``FACTOR_NAMES``): cos and sin of the three Euler angles, sec of the pitch,
    the six body velocities, their absolute values, and 1 (the Coriolis terms are quadratic
    forms in nu, the drag terms |nu_i| nu_i). So
    ``rhs(x) = W @ prod_k factors[g_k] + [0; M^-1 tau]``: a fixed handful of numpy calls
    whatever the number of agents, which makes the batched RK4 about four times faster than
    writing the terms out row by row (numpy's per-call cost dominates for a few agents).
    Built once per ``VehicleParams`` by ``polynomial_form``; the readable matrix forms
    above (``kinematics_matrix``, ``coriolis_forces``, ...) are the specification, and the
    tests check that both agree.

    Attributes
    ----------
    weights : ndarray, shape (12, n_terms)
        W.
    gathers : tuple of 4 ndarray of int, each shape (n_terms,)
        Factor indices of each term (padded with the index of the constant 1).
    mass_matrix_inv : ndarray, shape (6, 6)
    rate_linear, rate_quadratic : ndarray, shape (6, 1)
        D_l,i (M^-1)_ii and 2 D_q,i (M^-1)_ii: the damping rate constant of axis i at speed
        s is rate_linear + rate_quadratic s, 1/s (the integrators' step-count rule).
    """

    weights: NDArray[np.float64]
    gathers: tuple[NDArray[np.intp], ...]
    mass_matrix_inv: NDArray[np.float64]
    rate_linear: NDArray[np.float64]
    rate_quadratic: NDArray[np.float64]


FACTOR_NAMES = ("cphi", "ctheta", "cpsi", "sphi", "stheta", "spsi", "sectheta",
                "u", "v", "w", "p", "q", "r",
                "|u|", "|v|", "|w|", "|p|", "|q|", "|r|", "1")
"""Names of the factors of ``PolynomialForm``, in the order of their rows."""

# eta_dot = J(eta) nu written out term by term (Fossen 2021, eqs. 2.18 and 2.41):
# (output row, coefficient, factors).
_KINEMATIC_TERMS = (
    (0, 1.0, "cpsi ctheta u"), (0, -1.0, "spsi cphi v"), (0, 1.0, "cpsi stheta sphi v"),
    (0, 1.0, "spsi sphi w"), (0, 1.0, "cpsi cphi stheta w"),
    (1, 1.0, "spsi ctheta u"), (1, 1.0, "cpsi cphi v"), (1, 1.0, "sphi stheta spsi v"),
    (1, -1.0, "cpsi sphi w"), (1, 1.0, "stheta spsi cphi w"),
    (2, -1.0, "stheta u"), (2, 1.0, "ctheta sphi v"), (2, 1.0, "ctheta cphi w"),
    (3, 1.0, "p"), (3, 1.0, "sphi stheta sectheta q"), (3, 1.0, "cphi stheta sectheta r"),
    (4, 1.0, "cphi q"), (4, -1.0, "sphi r"),
    (5, 1.0, "sphi sectheta q"), (5, 1.0, "cphi sectheta r"),
)
# k = R^T e_z = [-sin(theta), cos(theta) sin(phi), cos(theta) cos(phi)].
_UP_TERMS = ((-1.0, "stheta"), (1.0, "ctheta sphi"), (1.0, "ctheta cphi"))


def polynomial_form(params: VehicleParams) -> PolynomialForm:
    """The ``PolynomialForm`` of ``params`` (built on first use, then kept on the object).

    Parameters
    ----------
    params : VehicleParams

    Returns
    -------
    PolynomialForm
    """
    cached = params.__dict__.get("_polynomial_form")
    if cached is not None:
        return cast(PolynomialForm, cached)
    form = _build_polynomial_form(params)
    # VehicleParams is frozen; the form is a pure function of it, so caching it is safe.
    object.__setattr__(params, "_polynomial_form", form)
    return form


def _build_polynomial_form(params: VehicleParams) -> PolynomialForm:
    index = {name: i for i, name in enumerate(FACTOR_NAMES)}
    columns: dict[tuple[str, ...], int] = {}
    weights: list[NDArray[np.float64]] = []

    def add(row: int, coeff: float, factors: list[str]) -> None:
        key = tuple(sorted(factors))
        if key not in columns:
            columns[key] = len(columns)
            weights.append(np.zeros(12))
        weights[columns[key]][row] += coeff

    for row, coeff, factors in _KINEMATIC_TERMS:
        add(row, coeff, factors.split())
    minv = params.mass_matrix_inv
    nu_names, abs_names = FACTOR_NAMES[7:13], FACTOR_NAMES[13:19]
    for j in range(6):
        for i in range(6):
            if params.damping_linear[j]:
                add(6 + i, -minv[i, j] * params.damping_linear[j], [nu_names[j]])
            if params.damping_quadratic[j]:
                add(6 + i, -minv[i, j] * params.damping_quadratic[j],
                    [abs_names[j], nu_names[j]])
    restoring = minv @ params.restoring_map
    for j, (sign, factors) in enumerate(_UP_TERMS):
        for i in range(6):
            if restoring[i, j]:
                add(6 + i, sign * restoring[i, j], factors.split())
    if params.coriolis:
        # nu_i (M nu)_j = sum_l M_jl nu_i nu_l: C(nu) nu is a quadratic form in nu.
        coriolis = minv @ _SUM
        mass = params.mass_matrix
        for k in range(9):
            for l in range(6):
                for i in range(6):
                    c1 = -coriolis[i, k] * mass[_J1[k], l]
                    c2 = coriolis[i, k] * mass[_J2[k], l]
                    if c1:
                        add(6 + i, c1, [nu_names[_I1[k]], nu_names[l]])
                    if c2:
                        add(6 + i, c2, [nu_names[_I2[k]], nu_names[l]])
    # Drop terms whose contributions cancelled exactly (e.g. m u v - m v u).
    keep = [col for col in columns.values() if np.any(weights[col])]
    columns = {key: keep.index(col) for key, col in columns.items() if col in keep}
    weights = [weights[col] for col in keep]
    gathers = np.full((4, len(columns)), index["1"], dtype=np.intp)
    for key, col in columns.items():
        for slot, name in enumerate(key):
            gathers[slot, col] = index[name]
    w = np.array(weights).T
    w.setflags(write=False)
    gathers.setflags(write=False)
    diag = np.diagonal(minv)
    return PolynomialForm(weights=w, gathers=tuple(gathers), mass_matrix_inv=minv,
                          rate_linear=(params.damping_linear * diag)[:, None],
                          rate_quadratic=(2.0 * params.damping_quadratic * diag)[:, None])


def input_rates(taut: NDArray[np.float64], form: PolynomialForm) -> NDArray[np.float64]:
    """The input's share of the state derivative, [0; M^-1 tau], shape (12, n).

    Parameters
    ----------
    taut : ndarray, shape (6, n)
        Body forces and moments, N and N m.
    form : PolynomialForm

    Returns
    -------
    ndarray, shape (12, n)
    """
    out = np.zeros((12, taut.shape[1]))
    np.matmul(form.mass_matrix_inv, taut, out=out[6:])
    return out


def rhs_poly(xt: NDArray[np.float64], input_part: NDArray[np.float64],
             form: PolynomialForm) -> NDArray[np.float64]:
    """The fast kernel: ``rhs`` for states ``xt`` (12, n) and ``input_rates`` (12, n)."""
    f = np.empty((20, xt.shape[1]))
    np.cos(xt[3:6], out=f[0:3])
    np.sin(xt[3:6], out=f[3:6])
    np.divide(1.0, f[1], out=f[6])
    f[7:13] = xt[6:12]
    np.abs(f[7:13], out=f[13:19])
    f[19] = 1.0
    g0, g1, g2, g3 = form.gathers
    terms = f.take(g0, axis=0)
    terms *= f.take(g1, axis=0)
    terms *= f.take(g2, axis=0)
    terms *= f.take(g3, axis=0)
    out = form.weights @ terms
    out += input_part
    return out
