"""The autopilot law and the closed-loop prediction compiled (numba): the loop's hot kernels.

Lives here: ``LawConstants`` (the arrays the kernels need, built once per vehicle and gains and
kept on the gains) and the kernels, each one call for every agent or filter at once:

- ``advance_plant``: one control period of every vehicle under the autopilot (the same law as
  ``autopilot.autopilot_thrust``: LQR with its trim and prioritised saturation, the drag
  feed-forward, the T200 clip; then RK4 or explicit Euler with ``integrators.auto_substeps``'s
  step count), what ``autopilot.autopilot_step`` runs;
- ``predict_closed_loop``: one estimator step of every closed-loop filter: the set-point the
  observer planned for the subject, the autopilot step ``f`` (Euler or RK4) and its Jacobian
  ``F = df/dx`` in closed form (the tangent-linear model of the same arithmetic: the
  polynomial right-hand side differentiated term by term, the LQR's error map, the
  prioritised-saturation factor and the thruster clip differentiated where they are smooth),
  then ``P = F P F' + Q`` in place;
- ``moving_setpoints``: the set-points moving with the target (``planner.moving_setpoint``),
  and ``planner_references``, the planner's update that calls it;
- ``track_and_advance``: ``planner_references`` then ``advance_plant``, the fleet's control
  period in one call;
- ``gauss_markov``: a block of the navigation errors' recursion (``navigation.py``);
- ``sample_rows``: one output period's rows of states.parquet (``recorder.py``), and
  ``record_sample``, the whole record (the estimates' prediction, their gathering and the
  rows) in one call;
- ``plan_slots``: a paper agent's slots from its formation view (``behaviour/paper.py``);
- ``gather_estimates``: a record's stacked estimates and truths, and ``known_positions``,
  what an agent knows of every agent's position at a plan (``behaviour/paper.py``);
- ``joseph_update``, ``delayed_update`` (and ``delayed_update_row``), ``linear_predict``: the
  estimators' measurement update and the constant-velocity prediction
  (``estimation/bank.py``), and ``track_fix``, the target tracker's prediction and update in
  one call (``tracking.py``), ``track_fixes`` for all the trackers at a ping and
  ``target_fixes``, the pinger's fixes.

Not here: the readable numpy forms, which are the specification (``lqr.lqr_thrust``,
``rigid_body.rhs``, ``integrators.advance``, ``estimation.closed_loop.closed_loop_step`` with its
central differences); ``tests/agent/test_compiled.py`` checks the kernels against them.

Why compiled. At the paper's three agents a control step is a few hundred small numpy calls
(about 2 us each: the interpreter and numpy's call overhead, not arithmetic, were 90 % of the
profile, docs/performance.md); here it is two calls. numba (``pip install`` brings it from
PyPI as a wheel) compiles on first use and caches the machine code next to this file
(``cache=True``), so only the first run on a machine pays the compilation. No ``fastmath``:
the arithmetic is IEEE double as numpy's, summed in a fixed order (results agree with the
numpy forms to rounding, about 1e-15 relative, not bit for bit: numpy's matrix products sum in
BLAS's order).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, cast

import numba
import numpy as np
from numpy.typing import NDArray

from acomms_sim.agent.control.lqr import LQRGains
from acomms_sim.agent.dynamics.integrators import MAX_EULER_LAMBDA_H, MAX_STABLE_LAMBDA_H
from acomms_sim.agent.dynamics.params import VehicleParams
from acomms_sim.agent.dynamics.rigid_body import polynomial_form

__all__ = ["LawConstants", "advance_plant", "closed_loop_call", "closed_loop_predict",
           "delayed_update", "delayed_update_row", "entry", "gather_estimates",
           "gauss_markov", "joseph_update", "kernel_args", "known_positions",
           "law_constants", "linear_predict", "moving_setpoints", "packed_law", "patterns",
           "plan_slots", "planner_references", "plant_step", "predict_closed_loop",
           "record_sample", "rows_differ", "sample_rows", "target_fixes", "track_and_advance",
           "track_fix", "track_fixes", "warm_up"]

_F64 = NDArray[np.float64]

# which state each of the 20 factors of ``rigid_body.FACTOR_NAMES`` depends on (-1: none)
_FACTOR_STATE = np.array([3, 4, 5, 3, 4, 5, 4, 6, 7, 8, 9, 10, 11, 6, 7, 8, 9, 10, 11, -1],
                         dtype=np.int64)


@dataclass(frozen=True, eq=False)
class LawConstants:
    """Everything the kernels read of a vehicle and its gains, as contiguous arrays.

    Attributes
    ----------
    split : ndarray, shape (15, 2 m)
        ``LQRGains.split_map``.
    ff_map : ndarray, shape (3, m)
        ``autopilot.force_to_thrust``.
    drag : ndarray, shape (2, 3)
        Linear and quadratic damping of surge, sway and heave.
    allocation : ndarray, shape (6, m)
    minv : ndarray, shape (6, 6)
        M^-1.
    term_weight, term_row : ndarray, shape (T,)
        The polynomial right-hand side: term t adds ``term_weight[t]`` times the product of
        the factors ``gathers[:, t]`` to row ``term_row[t]`` (every term of the paper's
        vehicle feeds one row; a term feeding several is split into one per row).
    gathers : ndarray of int, shape (4, T)
    rate : ndarray, shape (2, 6)
        ``PolynomialForm.rate_linear`` and ``rate_quadratic``.
    limits : ndarray, shape (3,)
        Largest forward thrust, largest reverse thrust (negative), 1.0 if the saturation is
        prioritised (``LQRWeights.prioritise_attitude``) else 0.0.
    """

    split: _F64
    ff_map: _F64
    drag: _F64
    allocation: _F64
    minv: _F64
    term_weight: _F64
    term_row: NDArray[np.int64]
    gathers: NDArray[np.int64]
    rate: _F64
    limits: _F64


def law_constants(gains: LQRGains, params: VehicleParams | None = None) -> LawConstants:
    """The ``LawConstants`` of ``gains`` (built on first use, then kept on the gains).

    Parameters
    ----------
    gains : LQRGains
    params : VehicleParams, optional
        Defaults to ``gains.params`` (the vehicle the kernels simulate).

    Returns
    -------
    LawConstants
    """
    p = gains.params if params is None else params
    cache = gains.__dict__.setdefault("_law_constants", {})
    hit = cache.get(id(p))
    if hit is not None and hit[0] is p:
        return cast(LawConstants, hit[1])
    from acomms_sim.agent.control.autopilot import force_to_thrust

    form = polynomial_form(p)
    rows, cols = np.nonzero(form.weights)
    gathers = np.stack([np.asarray(g)[cols] for g in form.gathers]).astype(np.int64)
    curve = p.thruster_curve
    c = LawConstants(
        split=_own(gains.split_map, dtype=np.float64),
        ff_map=_own(force_to_thrust(p)),
        drag=_own(np.stack([p.damping_linear[:3], p.damping_quadratic[:3]])),
        allocation=_own(p.allocation, dtype=np.float64),
        minv=_own(form.mass_matrix_inv, dtype=np.float64),
        term_weight=_own(form.weights[rows, cols]),
        term_row=_own(rows, np.int64),
        gathers=_own(gathers, np.int64),
        rate=_own(np.stack([form.rate_linear[:, 0], form.rate_quadratic[:, 0]])),
        limits=np.array([curve.max_forward_N, curve.max_reverse_N,
                         1.0 if gains.weights.prioritise_attitude else 0.0]))
    # LQRGains is frozen; the constants are a pure function of it and the vehicle.
    cache[id(p)] = (p, c)
    return c


def _own(a: Any, dtype: Any = np.float64) -> Any:
    """A writable C-contiguous copy (numba's signatures tell read-only arrays apart)."""
    return np.array(a, dtype=dtype, order="C", copy=True)


def kernel_args(c: LawConstants) -> tuple[Any, ...]:
    """The law's arrays, in the order the kernels take them after their own arguments."""
    return _args(c)


def _args(c: LawConstants) -> tuple[Any, ...]:
    return (c.split, c.ff_map, c.drag, c.allocation, c.minv, c.term_weight, c.term_row,
            c.gathers, c.rate, c.limits)


def packed_law(c: LawConstants) -> tuple[_F64, NDArray[np.int64]]:
    """The law's arrays packed in two, the floats and the integers (``track_and_advance``'s
    last arguments; built once, then kept on ``c``).

    Why: a compiled call unboxes each array argument on its own (about 65 ns alone on these
    machines, several times that inside a run; docs/performance.md, tenth pass), and the
    fleet makes one such call every control period. The kernel takes the same arrays back as
    views (``_unpacked``: the same values and types, so the same bits). The integers begin
    with the shapes: m (thrusters) and T (terms)."""
    hit = c.__dict__.get("_packed")
    if hit is not None:
        return cast(tuple[_F64, NDArray[np.int64]], hit)
    m, T = c.allocation.shape[1], len(c.term_weight)
    shapes = ((c.split, (15, 2 * m)), (c.ff_map, (3, m)), (c.drag, (2, 3)),
              (c.allocation, (6, m)), (c.minv, (6, 6)), (c.term_weight, (T,)),
              (c.rate, (2, 6)), (c.limits, (3,)), (c.term_row, (T,)), (c.gathers, (4, T)))
    for a, shape in shapes:
        if a.shape != shape:
            raise ValueError(f"law constants of shape {a.shape}, expected {shape}")
    floats = np.concatenate([a.ravel() for a, _ in shapes[:8]])
    ints = np.concatenate([np.array([m, T], dtype=np.int64), c.term_row, c.gathers.ravel()])
    packed = (floats, ints)
    object.__setattr__(c, "_packed", packed)  # (frozen: a cache, not a field)
    return packed


_jit = numba.njit(cache=True, nogil=True, error_model="numpy")


# -- the pieces (one vehicle at a time) ----------------------------------------------------
@_jit
def _factors(x: _F64, f: _F64) -> None:
    for j in range(3):
        f[j] = math.cos(x[3 + j])
        f[3 + j] = math.sin(x[3 + j])
    f[6] = 1.0 / f[1]
    for j in range(6):
        f[7 + j] = x[6 + j]
        f[13 + j] = abs(x[6 + j])
    f[19] = 1.0


@_jit
def _rhs(x: _F64, b: _F64, term_weight: _F64, term_row: NDArray[np.int64],
         gathers: NDArray[np.int64], f: _F64, out: _F64) -> None:
    """out = rhs(x) for the input rates b (6,): the polynomial form plus [0; b]."""
    _factors(x, f)
    _rhs_from(b, term_weight, term_row, gathers, f, out)


@_jit
def _rhs_from(b: _F64, term_weight: _F64, term_row: NDArray[np.int64],
              gathers: NDArray[np.int64], f: _F64, out: _F64) -> None:
    """``_rhs`` with the state's factors ``f`` (``_factors``) already computed.

    Each row's sum is kept in a register while its terms come in turn (``polynomial_form``
    lists them row by row) and stored when the row changes: the same additions in the same
    order as ``out[row] += ...`` term by term, without a store and a load between each two
    (the sum's chain through memory was most of this function's time)."""
    for i in range(12):
        out[i] = 0.0
    row, acc = 0, 0.0
    for t in range(term_weight.shape[0]):
        prod = f[gathers[0, t]] * f[gathers[1, t]]
        prod *= f[gathers[2, t]]
        prod *= f[gathers[3, t]]
        r = term_row[t]
        if r != row:
            out[row] = acc
            row, acc = r, out[r]
        acc += term_weight[t] * prod
    out[row] = acc
    for i in range(6):
        out[6 + i] += b[i]


@_jit
def _rhs_jacobian(x: _F64, term_weight: _F64, term_row: NDArray[np.int64],
                  gathers: NDArray[np.int64], factor_state: NDArray[np.int64], f: _F64,
                  df: _F64, J: _F64) -> None:
    """J (12, 12) = d rhs / dx at fixed input (each factor is a function of one state)."""
    _factors(x, f)
    _rhs_jacobian_from(x, term_weight, term_row, gathers, factor_state, f, df, J)


@_jit
def _rhs_jacobian_from(x: _F64, term_weight: _F64, term_row: NDArray[np.int64],
                       gathers: NDArray[np.int64], factor_state: NDArray[np.int64], f: _F64,
                       df: _F64, J: _F64) -> None:
    """``_rhs_jacobian`` with the state's factors ``f`` (``_factors``) already computed."""
    for j in range(3):
        df[j] = -f[3 + j]
        df[3 + j] = f[j]
    df[6] = f[4] * f[6] * f[6]  # d sec(theta) = sin(theta) sec^2(theta)
    for j in range(6):
        df[7 + j] = 1.0
        df[13 + j] = 1.0 if x[6 + j] > 0.0 else (-1.0 if x[6 + j] < 0.0 else 0.0)
    df[19] = 0.0
    for i in range(12):
        for j in range(12):
            J[i, j] = 0.0
    for t in range(term_weight.shape[0]):
        for s in range(4):
            g = gathers[s, t]
            k = factor_state[g]
            if k < 0:
                continue
            prod = term_weight[t] * df[g]
            for s2 in range(4):
                if s2 != s:
                    prod *= f[gathers[s2, t]]
            J[term_row[t], k] += prod


@_jit
def _thrust(x: _F64, ref: _F64, ff: _F64, split: _F64, limits: _F64, z: _F64,
            parts: _F64, out: _F64) -> float:
    """The delivered thrust (m,) of the law at x; returns the saturation factor alpha."""
    return _thrust_cs(x, ref, ff, split, limits, z, parts, out, math.cos(x[3]), math.sin(x[3]),
                      math.cos(x[4]), math.sin(x[4]), math.cos(x[5]), math.sin(x[5]))


@_jit
def _thrust_cs(x: _F64, ref: _F64, ff: _F64, split: _F64, limits: _F64, z: _F64,
               parts: _F64, out: _F64, cf: float, sf: float, ct: float, st: float, cp: float,
               sp: float) -> float:
    """``_thrust`` with the cosines and sines of roll, pitch and yaw given."""
    m = out.shape[0]
    z[0] = -st
    z[1] = ct * sf
    z[2] = ct * cf
    for j in range(12):
        z[3 + j] = x[j] - ref[j]
    e0, e1 = z[3], z[4]
    z[3] = cp * e0 + sp * e1
    z[4] = cp * e1 - sp * e0
    z[8] = (z[8] + math.pi) % (2.0 * math.pi) - math.pi
    for c in range(2 * m):
        acc = 0.0
        for r in range(15):
            w = split[r, c]
            if w != 0.0:  # half of them: a product with an exact zero leaves a sum from +0.0
                acc += z[r] * w
        parts[c] = acc
    hi, lo = limits[0], limits[1]
    alpha = 1.0
    if limits[2] != 0.0:
        beyond = False
        for j in range(m):
            fj = parts[j] + parts[m + j]
            if fj > hi or fj < lo:
                beyond = True
        if beyond:
            best = np.inf
            for j in range(m):
                kept, scal = parts[j], parts[m + j]
                room = hi - kept if scal > 0.0 else kept - lo
                ratio = room / max(abs(scal), 1e-300)
                best = min(best, ratio)
            alpha = min(max(best, 0.0), 1.0)
    for j in range(m):
        f = parts[j] + alpha * parts[m + j] + ff[j]
        out[j] = min(max(f, lo), hi)
    return alpha


@_jit
def _thrust_jacobian(x: _F64, ref: _F64, ff: _F64, split: _F64, limits: _F64, z: _F64,
                     parts: _F64, thrust: _F64, dz: _F64, dparts: _F64, dthrust: _F64,
                     f: _F64) -> None:
    """thrust (m,) as ``_thrust`` and its Jacobian dthrust (m, 12) in x, given x's factors
    ``f`` (``_factors``: the cosines and sines of the angles)."""
    m = thrust.shape[0]
    cf, ct, cp, sf, st, sp = f[0], f[1], f[2], f[3], f[4], f[5]
    alpha = _thrust_cs(x, ref, ff, split, limits, z, parts, thrust, cf, sf, ct, st, cp, sp)
    for r in range(15):
        for k in range(12):
            dz[r, k] = 0.0
    dz[0, 4] = -ct
    dz[1, 3] = ct * cf
    dz[1, 4] = -st * sf
    dz[2, 3] = -ct * sf
    dz[2, 4] = -st * cf
    dz[3, 0], dz[3, 1], dz[3, 5] = cp, sp, z[4]
    dz[4, 0], dz[4, 1], dz[4, 5] = -sp, cp, -z[3]
    for j in range(2, 12):
        dz[3 + j, j] = 1.0
    # dparts = split' dz, each element summed over r in ascending order with dz's zeros
    # skipped (most of it: a sum from +0.0 never turns -0.0, and x + 0.0 is x): the bits of
    # the plain triple loop
    for c in range(2 * m):
        for k in range(12):
            dparts[c, k] = 0.0
    for r in range(15):
        for k in range(12):
            d = dz[r, k]
            if d != 0.0:
                for c in range(2 * m):
                    dparts[c, k] += d * split[r, c]
    hi, lo = limits[0], limits[1]
    # d alpha: alpha = min_j ratio_j where it lies strictly inside (0, 1)
    arg = -1
    if alpha > 0.0 and alpha < 1.0:
        best = np.inf
        for j in range(m):
            kept, scal = parts[j], parts[m + j]
            room = hi - kept if scal > 0.0 else kept - lo
            ratio = room / max(abs(scal), 1e-300)
            if ratio < best:
                best, arg = ratio, j
    for j in range(m):
        f = parts[j] + alpha * parts[m + j] + ff[j]
        inside = (f >= lo) and (f <= hi)
        for k in range(12):
            dthrust[j, k] = (dparts[j, k] + alpha * dparts[m + j, k]) if inside else 0.0
    if arg >= 0:
        kept, scal = parts[arg], parts[m + arg]
        sign = 1.0 if scal > 0.0 else -1.0
        room = hi - kept if scal > 0.0 else kept - lo
        for k in range(12):
            droom = -sign * dparts[arg, k]
            dabs = sign * dparts[m + arg, k]
            dalpha = (droom * abs(scal) - room * dabs) / (scal * scal)
            for j in range(m):
                f = parts[j] + alpha * parts[m + j] + ff[j]
                if (f >= lo) and (f <= hi):
                    dthrust[j, k] += parts[m + j] * dalpha


@_jit
def _input_rates(thrust: _F64, allocation: _F64, minv: _F64, tau: _F64, b: _F64) -> None:
    m = thrust.shape[0]
    for i in range(6):
        acc = 0.0
        for j in range(m):
            acc += thrust[j] * allocation[i, j]
        tau[i] = acc
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += minv[i, j] * tau[j]
        b[i] = acc


@_jit
def _feedforward(ref: _F64, ff_map: _F64, drag: _F64, ff: _F64) -> None:
    m = ff.shape[0]
    for j in range(m):
        ff[j] = 0.0
    for a in range(3):
        v = ref[6 + a]
        tau = (drag[0, a] + drag[1, a] * abs(v)) * v
        for j in range(m):
            ff[j] += tau * ff_map[a, j]


@_jit
def _rate(x: _F64, k1: _F64, dt: float, rate: _F64) -> float:
    """The largest damping rate constant over the period (``integrators._substeps_t``)."""
    worst = 0.0
    for i in range(6):
        speed = max(abs(x[6 + i]), abs(x[6 + i] + dt * k1[6 + i]))
        worst = max(worst, rate[0, i] + rate[1, i] * speed)
    return worst


@_jit
def _steps(worst: float, dt: float, limit: float) -> int:
    return max(1, math.ceil(worst * dt / limit))


# -- the kernels ---------------------------------------------------------------------------
@_jit
def moving_setpoints(ref: _F64, slot: _F64, vel: _F64, face: _F64, lead: _F64,
                     psi: _F64) -> None:
    """``planner.moving_setpoint`` into ``ref`` (n, 12) in place (the other columns are kept);
    ``lead`` (n,): how long each set-point has moved, s."""
    for i in range(ref.shape[0]):
        li = lead[i]
        px = slot[i, 0] + vel[i, 0] * li
        py = slot[i, 1] + vel[i, 1] * li
        ref[i, 0] = px
        ref[i, 1] = py
        ref[i, 2] = slot[i, 2] + vel[i, 2] * li
        ax = face[i, 0] + vel[i, 0] * li
        ay = face[i, 1] + vel[i, 1] * li
        ref[i, 5] = math.atan2(ay - py, ax - px)
        c, s = math.cos(psi[i]), math.sin(psi[i])
        ref[i, 6] = c * vel[i, 0] + s * vel[i, 1]
        ref[i, 7] = -s * vel[i, 0] + c * vel[i, 1]
        ref[i, 8] = vel[i, 2]


@_jit
def planner_references(ref: _F64, slot: _F64, vel: _F64, face: _F64, t: float, t0: _F64,
                       lead: _F64, x: _F64) -> None:
    """``moving_setpoints`` at ``t`` of set-points commanded at ``t0`` (n, 1), each ``lead``
    (n,) written as ``t - t0``, with the yaw of the vehicles' states ``x`` (n, 12) (the
    planner's update, ``planner.Planner.update_at``: one call instead of three)."""
    for i in range(lead.shape[0]):
        lead[i] = t - t0[i, 0]
    moving_setpoints(ref, slot, vel, face, lead, x[:, 5])


@_jit
def plan_slots(angles: _F64, centre: _F64, radius: float, rows: NDArray[np.int64],
               vel: _F64, slot: _F64, slot_vel: _F64, face: _F64, t_rows: _F64, t: float,
               me: int, me_point: _F64) -> None:
    """A paper agent's plan from its formation view (``behaviour.paper.PaperAgent.plan``, one
    call instead of seven numpy calls): the slots as world points, each ``centre + radius
    (cos a, sin a)`` at the centre's depth for the angles ``angles`` (n,) (what
    ``formation.base.Assignment.points`` computes, the same operations in the same order:
    numpy's ``cos`` and ``sin`` of float64 are the C library's, as numba's), its own
    (agent ``me``) into ``me_point`` (3,), and for each other agent ``rows[i]`` its slot,
    the velocity ``vel`` (3,), the point faced (``centre``) and ``t`` into row i of
    ``slot``, ``slot_vel``, ``face`` and ``t_rows`` (what it plans for the others)."""
    for i in range(rows.shape[0]):
        a = angles[rows[i]]
        slot[i, 0] = centre[0] + radius * math.cos(a)
        slot[i, 1] = centre[1] + radius * math.sin(a)
        slot[i, 2] = centre[2]
        for c in range(3):
            slot_vel[i, c] = vel[c]
            face[i, c] = centre[c]
        t_rows[i] = t
    a = angles[me]
    me_point[0] = centre[0] + radius * math.cos(a)
    me_point[1] = centre[1] + radius * math.sin(a)
    me_point[2] = centre[2]


@_jit
def known_positions(X: _F64, rows: NDArray[np.int64], me: int, mine: _F64,
                    out: _F64) -> None:
    """What a paper agent knows of every agent's position, into ``out`` (n, 3): its own
    ``mine`` (3,) in row ``me``, and filter i's position ``X[i, :3, 0]`` in row ``rows[i]``
    (``behaviour.paper.PaperAgent.plan``, where a row assignment and a fancy-indexed one
    took 1.8-2.6 us alone). Copies only: the same bits."""
    for c in range(3):
        out[me, c] = mine[c]
    for i in range(rows.shape[0]):
        r = rows[i]
        for c in range(3):
            out[r, c] = X[i, c, 0]


@_jit
def gather_estimates(X: _F64, P: _F64, x: _F64, rows: NDArray[np.intp], positions: _F64,
                     cov6: _F64, truths: _F64) -> None:
    """A record's stacked estimates in one call (``behaviour.paper.PaperEstimates.stacked``,
    where three numpy calls did it): each filter's position ``X[i, :3, 0]`` into
    ``positions`` (M, 3), its position covariance's upper triangle (xx yy zz xy xz yz) into
    ``cov6`` (M, 6), and its subject's true position ``x[rows[i], :3]`` into ``truths``.
    Copies only: the same bits."""
    for i in range(X.shape[0]):
        r = rows[i]
        for c in range(3):
            positions[i, c] = X[i, c, 0]
            truths[i, c] = x[r, c]
        cov6[i, 0] = P[i, 0, 0]
        cov6[i, 1] = P[i, 1, 1]
        cov6[i, 2] = P[i, 2, 2]
        cov6[i, 3] = P[i, 0, 1]
        cov6[i, 4] = P[i, 0, 2]
        cov6[i, 5] = P[i, 1, 2]


@_jit
def record_sample(X: _F64, P: _F64, F: _F64, Q: _F64, predict: bool, x: _F64, ref: _F64,
                  rows: NDArray[np.intp], tx: float, ty: float, tz: float, yaw: float,
                  speed: float, vz: float, out: _F64, positions: _F64, cov6: _F64,
                  truths: _F64) -> None:
    """A record of the fleet in one call (``recorder.Recorder.record_batch``): if
    ``predict``, ``linear_predict`` of the filters ``X``, ``P`` with ``F`` and ``Q``; then
    ``gather_estimates`` of them into ``positions``, ``cov6`` and ``truths``, and
    ``sample_rows`` of the states ``x`` and set-points ``ref`` with the target's floats into
    ``out``. The three kernels' arithmetic, called in turn: the same bits as the three calls."""
    if predict:
        linear_predict(X, P, F, Q)
    gather_estimates(X, P, x, rows, positions, cov6, truths)
    sample_rows(x, ref, tx, ty, tz, yaw, speed, vz, out)


@_jit
def linear_predict(X: _F64, P: _F64, F: _F64, Q: _F64) -> None:
    """``x = F x``, ``P = F P F' + Q`` for every filter of a bank in place: ``X`` (m, d, 1),
    ``P`` (m, d, d) (the constant-velocity bank's prediction, ``estimation/bank.py``; what
    filterpy's ``predict`` computes, each sum in ascending order of its index)."""
    m, d = X.shape[0], X.shape[1]
    tau = _cv_step(F)
    if tau == tau:  # F is [[I, tau I], [0, I]]: its nonzero terms only
        _cv_predict(X, P, tau, Q)
        return
    xn, FP = np.empty((d, 1)), np.empty((d, d))
    for i in range(m):
        _mm(F, X[i], xn)
        X[i] = xn
        _mm(F, P[i], FP)
        _mm(FP, F.T, P[i])
        P[i] += Q


@_jit
def _cv_step(F: _F64) -> float:
    """``tau`` if ``F`` (d, d), d even, is the constant-velocity transition
    ``[[I, tau I], [0, I]]`` (``estimation.motion.constant_velocity_FQ``), else NaN."""
    d = F.shape[0]
    h = d // 2
    if d == 0 or d != 2 * h or F.shape[1] != d:
        return math.nan
    tau = F[0, h]
    for r in range(d):
        for c in range(d):
            want = 1.0 if r == c else (tau if c == r + h else 0.0)
            if F[r, c] != want:
                return math.nan
    return tau


@_jit
def _cv_predict(X: _F64, P: _F64, tau: float, Q: _F64) -> None:
    """``linear_predict`` with ``F = [[I, tau I], [0, I]]``: the same sums without their
    terms of an exact zero (``_mm`` sums from +0.0 in ascending order; a term ``0 * v`` is
    +-0, which leaves a sum that is nonzero or +0.0 as it is, and a sum from +0.0 is never
    -0.0; a term ``1 * v`` is ``v``): the same bits for finite states and covariances, with
    39 multiplications a filter of six states instead of 468. (An infinite entry would give
    NaN in the full product and not here.)"""
    m, d = X.shape[0], X.shape[1]
    h = d // 2
    FP = np.empty((d, d))
    for i in range(m):
        x, p = X[i], P[i]
        for r in range(h):
            x[r, 0] = (0.0 + x[r, 0]) + tau * x[r + h, 0]
        for r in range(h, d):
            x[r, 0] = 0.0 + x[r, 0]
        for c in range(d):  # F P
            for r in range(h):
                FP[r, c] = (0.0 + p[r, c]) + tau * p[r + h, c]
            for r in range(h, d):
                FP[r, c] = 0.0 + p[r, c]
        for r in range(d):  # (F P) F' + Q
            for c in range(h):
                p[r, c] = ((0.0 + FP[r, c]) + FP[r, c + h] * tau) + Q[r, c]
            for c in range(h, d):
                p[r, c] = (0.0 + FP[r, c]) + Q[r, c]


@_jit
def rows_differ(now: NDArray[np.int64], then: NDArray[np.int64],
                out: NDArray[np.bool_]) -> None:
    """``out[i] = True`` where row i of ``now`` and ``then`` (M, K) differ, bit for bit (float
    arrays viewed as int64: -0.0 and +0.0 differ, a NaN equals itself); other rows untouched
    (``paper.PredictAhead``: which filters' inputs changed while their step was computed)."""
    for i in range(now.shape[0]):
        bits = 0
        for j in range(now.shape[1]):  # (no early exit: the loop vectorises)
            bits |= now[i, j] ^ then[i, j]
        if bits != 0:
            out[i] = True


@_jit
def _inverse(S: _F64) -> _F64:
    """The inverse of a small matrix (Gauss-Jordan elimination with partial pivoting: LU's
    arithmetic, as ``scipy.linalg.inv``'s, to rounding)."""
    k = S.shape[0]
    A = S.copy()
    out = np.eye(k)
    for c in range(k):
        p = c
        for r in range(c + 1, k):
            if abs(A[r, c]) > abs(A[p, c]):
                p = r
        if p != c:
            for j in range(k):
                A[c, j], A[p, j] = A[p, j], A[c, j]
                out[c, j], out[p, j] = out[p, j], out[c, j]
        d = A[c, c]
        for j in range(k):
            A[c, j] /= d
            out[c, j] /= d
        for r in range(k):
            if r != c:
                f = A[r, c]
                if f != 0.0:
                    for j in range(k):
                        A[r, j] -= f * A[c, j]
                        out[r, j] -= f * out[c, j]
    return out


@_jit
def delayed_update(x: _F64, P: _F64, z: _F64, delay: float, r: float, bounds: _F64) -> None:
    """An estimator's update with a delayed position ``z`` (3,) in place (``x`` (n, 1), ``P``
    (n, n)): ``h`` and ``H`` of ``estimation.motion.delayed_position_h`` (n = 6, constant
    velocity: ``p - delay v``) or ``estimation.closed_loop.delayed_position_h12`` (n = 12:
    ``p - delay (Rz(psi) [u, v], w)``), ``R = r I``, ``joseph_update``, then the state
    clipped to ``bounds`` (n,) if any are given (``closed_loop.constrain``)."""
    _delayed(x, P, z[0], z[1], z[2], delay, r, bounds)


@_jit
def delayed_update_row(X: _F64, P: _F64, i: int, zx: float, zy: float, zz: float,
                       delay: float, r: float, bounds: _F64) -> None:
    """``delayed_update`` of filter ``i`` of a bank's arrays ``X`` (m, n, 1), ``P`` (m, n, n)
    with the position given as floats (``estimation.bank.EstimatorBank.update``: no arrays
    made for the row views and the position)."""
    _delayed(X[i], P[i], zx, zy, zz, delay, r, bounds)


@_jit
def _delayed(x: _F64, P: _F64, zx: float, zy: float, zz: float, delay: float, r: float,
             bounds: _F64) -> None:
    n = x.shape[0]
    H = np.zeros((3, n))
    h = np.empty(3)
    for a in range(3):
        H[a, a] = 1.0
    if n == 6:
        for a in range(3):
            H[a, 3 + a] = -delay
            h[a] = x[a, 0] - delay * x[3 + a, 0]
    else:
        psi, u, v, w = x[5, 0], x[6, 0], x[7, 0], x[8, 0]
        c, s = math.cos(psi), math.sin(psi)
        h[0] = x[0, 0] - delay * (c * u - s * v)
        h[1] = x[1, 0] - delay * (s * u + c * v)
        h[2] = x[2, 0] - delay * w
        H[0, 5] = -delay * (-s * u - c * v)
        H[1, 5] = -delay * (c * u - s * v)
        H[0, 6], H[0, 7] = -delay * c, delay * s
        H[1, 6], H[1, 7] = -delay * s, -delay * c
        H[2, 8] = -delay
    y = np.empty(3)
    y[0], y[1], y[2] = zx - h[0], zy - h[1], zz - h[2]
    R = np.zeros((3, 3))
    for a in range(3):
        R[a, a] = r
    joseph_update(x, P, y, H, R)
    if bounds.shape[0]:
        for c in range(n):
            x[c, 0] = min(max(x[c, 0], -bounds[c]), bounds[c])


@_jit
def _mm(A: _F64, B: _F64, out: _F64) -> None:
    """out = A B (small matrices, ``B`` a transposed view too; each sum over q ascending, from
    +0.0)."""
    for r in range(A.shape[0]):
        for c in range(B.shape[1]):
            acc = 0.0
            for q in range(A.shape[1]):
                acc += A[r, q] * B[q, c]
            out[r, c] = acc


@_jit
def joseph_update(x: _F64, P: _F64, y: _F64, H: _F64, R: _F64) -> None:
    """The EKF's measurement update in place, as ``filterpy.kalman.ExtendedKalmanFilter.update``
    computes it: ``S = H P H' + R``, ``K = P H' S^-1``, ``x = x + K y`` (``y``, (k,): the
    innovation ``z - h(x)``), and the Joseph form ``P = (I - K H) P (I - K H)' + K R K'``
    (Bucy & Joseph 1968; Bar-Shalom, Li & Kirubarajan 2001, 5.2.3). ``x`` (n, 1), ``P``
    (n, n), ``H`` (k, n), ``R`` (k, k); each sum in ascending order of its index."""
    n, k = P.shape[0], H.shape[0]
    PHT, K, KR = np.empty((n, k)), np.empty((n, k)), np.empty((n, k))
    S = np.empty((k, k))
    A, AP, T = np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
    _mm(P, H.T, PHT)
    _mm(H, PHT, S)
    S += R
    _mm(PHT, _inverse(S), K)
    for r in range(n):
        acc = 0.0
        for q in range(k):
            acc += K[r, q] * y[q]
        x[r, 0] = x[r, 0] + acc
    _mm(K, H, A)
    for r in range(n):  # I - K H
        for c in range(n):
            A[r, c] = (1.0 if r == c else 0.0) - A[r, c]
    _mm(A, P, AP)
    _mm(K, R, KR)
    _mm(AP, A.T, P)
    _mm(KR, K.T, T)
    P += T


@_jit
def track_fix(X: _F64, P: _F64, F: _F64, Q: _F64, predict: bool, z: _F64, H: _F64,
              R: _F64) -> None:
    """A target tracker's fix in one call (``tracking.TargetTracker.update``): if
    ``predict``, ``linear_predict`` of the filter ``X`` (1, d, 1), ``P`` (1, d, d) with ``F``
    and ``Q``; then ``joseph_update`` with the fix ``z`` (k,) of its first k states, the
    innovation ``z - x[:k]`` (numpy's subtraction, element by element). The two kernels'
    arithmetic: the same bits as the calls one by one."""
    if predict:
        linear_predict(X, P, F, Q)
    k = z.shape[0]
    y = np.empty(k)
    for c in range(k):
        y[c] = z[c] - X[0, c, 0]
    joseph_update(X[0], P[0], y, H, R)


@_jit
def track_fixes(X: _F64, P: _F64, F: _F64, Q: _F64, predict: bool, Z: _F64, H: _F64,
                R: _F64) -> None:
    """``track_fix`` of every filter ``i`` of ``X`` (n, d, 1), ``P`` (n, d, d) with the one
    ``F`` and ``Q``, the fix ``Z[i]`` (n, k) and the noise ``R[i]`` (n, k, k) (the trackers of a
    fleet at a ping, all at the same time, ``tracking.TrackerBatch``): their arithmetic filter
    by filter, so the same bits as one call each."""
    for i in range(X.shape[0]):
        track_fix(X[i:i + 1], P[i:i + 1], F, Q, predict, Z[i], H, R[i])


@_jit
def target_fixes(x: _F64, err: _F64, tx: float, ty: float, tz: float, noise: _F64,
                 rel: _F64, world: _F64) -> None:
    """The pinger's fixes (``tracking.Pinger.fixes``): each vehicle's fix relative to its true
    position, ``rel = (target - x[:, :3]) + noise``, and where it puts the target from its
    navigated position, ``world = (x[:, :3] + err) + rel`` (numpy's arithmetic element by
    element, for the target at ``tx ty tz``, the states ``x`` (n, 12), the navigation errors
    ``err`` (n, 3) and the noise (n, 3))."""
    for i in range(x.shape[0]):
        rel[i, 0] = (tx - x[i, 0]) + noise[i, 0]
        rel[i, 1] = (ty - x[i, 1]) + noise[i, 1]
        rel[i, 2] = (tz - x[i, 2]) + noise[i, 2]
        for c in range(3):
            world[i, c] = (x[i, c] + err[i, c]) + rel[i, c]


@_jit
def gauss_markov(e0: _F64, draws: _F64, a: float, b: float, out: _F64) -> None:
    """The first-order Gauss-Markov recursion ``e[k] = a e[k-1] + b n[k]`` over the draws
    ``n`` (K, n, 3) from ``e0`` (n, 3) into ``out`` (K, n, 3) (``navigation.NavigationError``:
    each element's arithmetic that of numpy's ``a * e + b * n``)."""
    for k in range(draws.shape[0]):
        for i in range(draws.shape[1]):
            for c in range(draws.shape[2]):
                prev = e0[i, c] if k == 0 else out[k - 1, i, c]
                out[k, i, c] = a * prev + b * draws[k, i, c]


@_jit
def sample_rows(x: _F64, ref: _F64, tx: float, ty: float, tz: float, yaw: float,
                speed: float, vz: float, out: _F64) -> None:
    """One sample's rows of states.parquet into ``out`` (n + 1, 16) (``recorder.Recorder.states``,
    one call instead of five numpy assignments): each vehicle's state ``x`` (n, 12) and its
    set-point's x y z yaw (columns 0, 1, 2 and 5 of ``ref`` (n, 12)), then the target's state
    row (position ``tx ty tz``, ``yaw``, ``speed`` as u, ``vz`` as w, the rest 0) with a NaN
    set-point. Copies only: the same bits as the assignments."""
    n = x.shape[0]
    for i in range(n):
        for j in range(12):
            out[i, j] = x[i, j]
        out[i, 12] = ref[i, 0]
        out[i, 13] = ref[i, 1]
        out[i, 14] = ref[i, 2]
        out[i, 15] = ref[i, 5]
    for j in range(16):
        out[n, j] = 0.0
    out[n, 0], out[n, 1], out[n, 2] = tx, ty, tz
    out[n, 5], out[n, 6], out[n, 8] = yaw, speed, vz
    for j in range(12, 16):
        out[n, j] = math.nan


@_jit
def advance_plant(x: _F64, ref: _F64, ff_in: _F64, use_ff: bool, offset: _F64,
                  use_offset: bool, dt: float, substeps: int,
                  rk4: bool, x_out: _F64, thrust_out: _F64, split: _F64, ff_map: _F64,
                  drag: _F64, allocation: _F64, minv: _F64, term_weight: _F64,
                  term_row: NDArray[np.int64], gathers: NDArray[np.int64], rate: _F64,
                  limits: _F64) -> None:
    """One control period of every vehicle: x (n, 12), ref (n, 12) -> x_out, thrust_out.

    ``ff_in`` (n, m) is the feed-forward if ``use_ff``, else it is computed from ``ref``;
    ``offset`` (n, 3), if ``use_offset``, is added to the positions the autopilot sees (the
    navigation error: the dynamics do not depend on the position, so the vehicle moves as if
    it were where it believes it is); ``substeps`` < 1: automatic (the largest over all
    vehicles, as ``integrators.advance``).
    """
    n, m = x.shape[0], thrust_out.shape[1]
    # the scratch arrays (this kernel's and _integrate's) as views of one allocation:
    # thirteen allocations cost some 0.2 us of its 4.4 at three vehicles
    work = np.empty(113 + 3 * m + 18 * n)
    z, parts = work[:15], work[15:15 + 2 * m]
    o = 15 + 2 * m
    f, ff, tau = work[o:o + 20], work[o + 20:o + 20 + m], work[o + 20 + m:o + 26 + m]
    o += 26 + m
    seen, xs, k2, k3, k4, kk = (work[o:o + 12], work[o + 12:o + 24], work[o + 24:o + 36],
                                work[o + 36:o + 48], work[o + 48:o + 60], work[o + 60:o + 72])
    o += 72
    b = work[o:o + 6 * n].reshape((n, 6))
    k1 = work[o + 6 * n:o + 18 * n].reshape((n, 12))
    worst = 0.0
    for i in range(n):
        if use_ff:
            for j in range(m):
                ff[j] = ff_in[i, j]
        else:
            _feedforward(ref[i], ff_map, drag, ff)
        for c in range(12):
            seen[c] = x[i, c]
        if use_offset:
            for c in range(3):
                seen[c] += offset[i, c]
        _thrust(seen, ref[i], ff, split, limits, z, parts, thrust_out[i])
        _input_rates(thrust_out[i], allocation, minv, tau, b[i])
        _rhs(x[i], b[i], term_weight, term_row, gathers, f, k1[i])
        worst = max(worst, _rate(x[i], k1[i], dt, rate))
    if substeps < 1:
        substeps = _steps(worst, dt, MAX_STABLE_LAMBDA_H if rk4 else MAX_EULER_LAMBDA_H)
    h = dt / substeps
    _integrate(x, b, k1, h, substeps, rk4, x_out, term_weight, term_row, gathers, f, xs, k2, k3,
               k4, kk)


@_jit
def _unpacked(floats: _F64, ints: NDArray[np.int64]) -> tuple[Any, ...]:
    """``packed_law``'s arrays back as views, in ``kernel_args``' order."""
    m, T = ints[0], ints[1]
    split = floats[:30 * m].reshape((15, 2 * m))
    o = 30 * m
    ff_map = floats[o:o + 3 * m].reshape((3, m))
    o += 3 * m
    drag = floats[o:o + 6].reshape((2, 3))
    allocation = floats[o + 6:o + 6 + 6 * m].reshape((6, m))
    o += 6 + 6 * m
    minv = floats[o:o + 36].reshape((6, 6))
    term_weight = floats[o + 36:o + 36 + T]
    o += 36 + T
    rate = floats[o:o + 12].reshape((2, 6))
    limits = floats[o + 12:o + 15]
    term_row = ints[2:2 + T]
    gathers = ints[2 + T:2 + 5 * T].reshape((4, T))
    return (split, ff_map, drag, allocation, minv, term_weight, term_row, gathers, rate,
            limits)


@_jit
def track_and_advance(x: _F64, planned: _F64, t: float, offset: _F64, dt: float,
                      substeps: int, rk4: bool, x_out: _F64, floats: _F64,
                      ints: NDArray[np.int64]) -> None:
    """A control period of the fleet in one call (``plant.Plant.track_and_advance``):
    ``planner_references`` at ``t`` into the references, then ``advance_plant`` of ``x``
    toward them with the drag feed-forward computed from them and the navigation error
    ``offset``, the law as ``packed_law`` packs it (the thrust is not kept). ``planned``: the
    planner's ``ref`` (n, 12), ``slot``, ``vel``, ``face`` (n, 3 each), ``t0`` (n, 1) and
    ``lead`` (n,) one after the other (``planner.Planner.packed``). The two kernels'
    arithmetic, called in turn: the same bits as the two calls."""
    (split, ff_map, drag, allocation, minv, term_weight, term_row, gathers, rate,
     limits) = _unpacked(floats, ints)
    n = x.shape[0]
    ref = planned[:12 * n].reshape((n, 12))
    slot = planned[12 * n:15 * n].reshape((n, 3))
    vel = planned[15 * n:18 * n].reshape((n, 3))
    face = planned[18 * n:21 * n].reshape((n, 3))
    t0 = planned[21 * n:22 * n].reshape((n, 1))
    lead = planned[22 * n:23 * n]
    planner_references(ref, slot, vel, face, t, t0, lead, x)
    thrust = np.empty((n, allocation.shape[1]))  # (also the unread feed-forward)
    advance_plant(x, ref, thrust, False, offset, True, dt, substeps, rk4, x_out, thrust,
                  split, ff_map, drag, allocation, minv, term_weight, term_row, gathers, rate,
                  limits)


@_jit
def _integrate(x: _F64, b: _F64, k1: _F64, h: float, substeps: int, rk4: bool, x_out: _F64,
               term_weight: _F64, term_row: NDArray[np.int64], gathers: NDArray[np.int64],
               f: _F64, xs: _F64, k2: _F64, k3: _F64, k4: _F64, kk: _F64) -> None:
    """``advance_plant``'s integration of every vehicle from ``x`` with its first stage
    ``k1`` into ``x_out``; ``xs``, ``k2``, ``k3``, ``k4`` and ``kk`` (12,) its scratch."""
    n = x.shape[0]
    half, sixth = 0.5 * h, h / 6.0
    for i in range(n):
        for c in range(12):
            x_out[i, c] = x[i, c]
            kk[c] = k1[i, c]
        for step in range(substeps):
            if step:
                _rhs(x_out[i], b[i], term_weight, term_row, gathers, f, kk)
            if not rk4:
                for c in range(12):
                    x_out[i, c] = x_out[i, c] + h * kk[c]
                continue
            for c in range(12):
                xs[c] = x_out[i, c] + half * kk[c]
            _rhs(xs, b[i], term_weight, term_row, gathers, f, k2)
            for c in range(12):
                xs[c] = x_out[i, c] + half * k2[c]
            _rhs(xs, b[i], term_weight, term_row, gathers, f, k3)
            for c in range(12):
                xs[c] = x_out[i, c] + h * k3[c]
            _rhs(xs, b[i], term_weight, term_row, gathers, f, k4)
            for c in range(12):
                x_out[i, c] = x_out[i, c] + (((k2[c] + k3[c]) * 2.0 + kk[c]) + k4[c]) * sixth


@_jit
def _prepare(lo: int, hi: int, X: _F64, ref: _F64, dt: float, bounds: _F64, split: _F64,
             ff_map: _F64, drag: _F64, allocation: _F64, minv: _F64, ML: _F64,
             term_weight: _F64, term_row: NDArray[np.int64], gathers: NDArray[np.int64],
             rate: _F64, limits: _F64, xc: _F64, mask: _F64, b: _F64, db: _F64,
             k1: _F64, limit: float, steps: NDArray[np.int64], fac: _F64) -> None:
    """Filters lo..hi-1 at the start of the step: the clipped state ``xc`` and the clip's
    derivative ``mask``, the input rates ``b`` and their Jacobian ``db``, the first slope
    ``k1``, the factors ``fac`` (M, 20) of ``xc`` (``_factors``), and each filter's step
    count ``steps`` (its largest damping rate constant times the step within ``limit``, as
    ``integrators.auto_substeps``)."""
    m = split.shape[1] // 2
    z, parts, thrust, tau = np.empty(15), np.empty(2 * m), np.empty(m), np.empty(6)
    dz, dparts = np.empty((15, 12)), np.empty((2 * m, 12))
    dthrust = np.empty((m, 12))
    ff, row = np.empty(m), np.empty(12)
    for i in range(lo, hi):
        for c in range(12):
            v, lim = X[i, c, 0], bounds[c]
            xc[i, c] = min(max(v, -lim), lim)
            # the projection's derivative (a central difference at the bound gives 1/2)
            mask[i, c] = 1.0 if abs(v) < lim else (0.5 if abs(v) == lim else 0.0)
        _feedforward(ref[i], ff_map, drag, ff)
        _factors(xc[i], fac[i])  # the angles' cosines and sines, once for the law and rhs
        _thrust_jacobian(xc[i], ref[i], ff, split, limits, z, parts, thrust, dz, dparts,
                         dthrust, fac[i])
        _input_rates(thrust, allocation, minv, tau, b[i])
        # d b / d x = M^-1 L d thrust / d x, then the projection: each element summed over
        # j in ascending order, the loop over k innermost (the same bits as the plain loop)
        for r in range(6):
            for k in range(12):
                row[k] = 0.0
            for j in range(m):
                mlj = ML[r, j]
                if mlj != 0.0:  # half of M^-1 L (each thruster acts on some axes only)
                    for k in range(12):
                        row[k] += mlj * dthrust[j, k]
            for k in range(12):
                db[i, r, k] = row[k] * mask[i, k]
        _rhs_from(b[i], term_weight, term_row, gathers, fac[i], k1[i])
        steps[i] = _steps(_rate(xc[i], k1[i], dt, rate), dt, limit)


PREP_WORK_FIXED, PREP_WORK_PER_THRUSTER = 97, 41
"""Floats of ``_prepare_soa``'s work space per filter: this many, plus this many per
thruster."""


@_jit
def _factors_soa(x: _F64, f: _F64, B: int) -> None:
    """``_factors`` of ``B`` filters side by side: ``x`` (12, B) -> ``f`` (20, B)."""
    for j in range(3):
        for i in range(B):
            f[j, i] = math.cos(x[3 + j, i])
            f[3 + j, i] = math.sin(x[3 + j, i])
    for i in range(B):
        f[6, i] = 1.0 / f[1, i]
    for j in range(6):
        for i in range(B):
            f[7 + j, i] = x[6 + j, i]
            f[13 + j, i] = abs(x[6 + j, i])
    for i in range(B):
        f[19, i] = 1.0


@_jit
def _rhs_soa(f: _F64, b: _F64, term_weight: _F64, term_row: NDArray[np.int64],
             gathers: NDArray[np.int64], out: _F64, B: int) -> None:
    """``_rhs_from`` of ``B`` filters side by side: the polynomial right-hand side of the
    factors ``f`` (20, B) plus the input rates ``b`` (6, B) into ``out`` (12, B)."""
    for c in range(12):
        for i in range(B):
            out[c, i] = 0.0
    for t in range(term_row.shape[0]):
        g0, g1, g2, g3 = gathers[0, t], gathers[1, t], gathers[2, t], gathers[3, t]
        row, wt = term_row[t], term_weight[t]
        for i in range(B):
            pr = f[g0, i] * f[g1, i]
            pr *= f[g2, i]
            pr *= f[g3, i]
            out[row, i] += wt * pr
    for c in range(6):
        for i in range(B):
            out[6 + c, i] += b[c, i]


@_jit
def _prepare_soa(lo: int, hi: int, X: _F64, ref: _F64, dt: float, bounds: _F64, split: _F64,
                 ff_map: _F64, drag: _F64, allocation: _F64, minv: _F64, ML: _F64,
                 term_weight: _F64, term_row: NDArray[np.int64], gathers: NDArray[np.int64],
                 rate: _F64, limits: _F64, xc: _F64, mask: _F64, b: _F64, db: _F64,
                 k1: _F64, limit: float, steps: NDArray[np.int64], fac: _F64, work: _F64,
                 which: NDArray[np.int64]) -> None:
    """``_prepare`` for filters lo..hi-1 side by side (``_propagate_soa``'s layout: each array
    of the block with the filter index last), the same outputs, the same bits.

    Each filter's arithmetic is ``_prepare``'s, operation for operation and in the same order.
    The thrust Jacobian's state map ``dz`` (15 x 12, ``_thrust_jacobian``) is written out by
    its structural non-zeros (rows 0-2 in pitch and roll, rows 3-4 in x, y and yaw, the
    identity on the errors 2-11): ``_thrust_jacobian`` skips its zeros as they come, and an
    exact zero added to a sum from +0.0 leaves it unchanged, so the sums are the same. The
    identity's columns make a column of ``split'`` the same for every filter. ``work``: at
    least ``PREP_WORK_FIXED + PREP_WORK_PER_THRUSTER m`` floats per filter; ``which`` (int,
    at least hi - lo): the saturation's binding thruster."""
    B = hi - lo
    m = split.shape[1] // 2
    m2 = 2 * m
    o = 0
    x = work[o:o + 12 * B].reshape((12, B))
    o += 12 * B
    mk = work[o:o + 12 * B].reshape((12, B))
    o += 12 * B
    f = work[o:o + 20 * B].reshape((20, B))
    o += 20 * B
    z = work[o:o + 15 * B].reshape((15, B))
    o += 15 * B
    acc = work[o:o + B]
    o += B
    alpha = work[o:o + B]
    o += B
    tau = work[o:o + 6 * B].reshape((6, B))
    o += 6 * B
    bb = work[o:o + 6 * B].reshape((6, B))
    o += 6 * B
    dbw = work[o:o + 12 * B].reshape((12, B))
    o += 12 * B
    kk = work[o:o + 12 * B].reshape((12, B))
    o += 12 * B
    ff = work[o:o + m * B].reshape((m, B))
    o += m * B
    parts = work[o:o + m2 * B].reshape((m2, B))
    o += m2 * B
    th = work[o:o + m * B].reshape((m, B))
    o += m * B
    dp = work[o:o + m2 * 12 * B].reshape((m2, 12, B))
    o += m2 * 12 * B
    dth = work[o:o + m * 12 * B].reshape((m, 12, B))
    o += m * 12 * B
    inside = work[o:o + m * B].reshape((m, B))  # 1.0 where the thruster is not clipped
    tmax, tmin = limits[0], limits[1]
    # the state clipped to its bounds and the projection's derivative
    for c in range(12):
        lim = bounds[c]
        for i in range(B):
            v = X[lo + i, c, 0]
            xv = min(max(v, -lim), lim)
            mv = 1.0 if abs(v) < lim else (0.5 if abs(v) == lim else 0.0)
            x[c, i] = xv
            mk[c, i] = mv
            xc[lo + i, c] = xv
            mask[lo + i, c] = mv
    # _feedforward
    for j in range(m):
        for i in range(B):
            ff[j, i] = 0.0
    for a in range(3):
        d0, d1 = drag[0, a], drag[1, a]
        for i in range(B):
            v = ref[lo + i, 6 + a]
            acc[i] = (d0 + d1 * abs(v)) * v
        for j in range(m):
            w = ff_map[a, j]
            for i in range(B):
                ff[j, i] += acc[i] * w
    _factors_soa(x, f, B)
    for j in range(20):
        for i in range(B):
            fac[lo + i, j] = f[j, i]
    # _thrust_cs: the law's input z, its parts, the saturation factor and the thrust
    for i in range(B):
        z[0, i] = -f[4, i]
        z[1, i] = f[1, i] * f[3, i]
        z[2, i] = f[1, i] * f[0, i]
    for j in range(12):
        for i in range(B):
            z[3 + j, i] = x[j, i] - ref[lo + i, j]
    for i in range(B):
        cp, sp = f[2, i], f[5, i]
        e0, e1 = z[3, i], z[4, i]
        z[3, i] = cp * e0 + sp * e1
        z[4, i] = cp * e1 - sp * e0
        z[8, i] = (z[8, i] + math.pi) % (2.0 * math.pi) - math.pi
    for c in range(m2):
        for i in range(B):
            acc[i] = 0.0
        for r in range(15):
            w = split[r, c]
            if w != 0.0:
                for i in range(B):
                    acc[i] += z[r, i] * w
        for i in range(B):
            parts[c, i] = acc[i]
    for i in range(B):
        al = 1.0
        if limits[2] != 0.0:
            beyond = False
            for j in range(m):
                fj = parts[j, i] + parts[m + j, i]
                if fj > tmax or fj < tmin:
                    beyond = True
            if beyond:
                best = np.inf
                for j in range(m):
                    kept, scal = parts[j, i], parts[m + j, i]
                    room = tmax - kept if scal > 0.0 else kept - tmin
                    ratio = room / max(abs(scal), 1e-300)
                    best = min(best, ratio)
                al = min(max(best, 0.0), 1.0)
        alpha[i] = al
        # d alpha's binding thruster (_thrust_jacobian)
        arg = -1
        if al > 0.0 and al < 1.0:
            best = np.inf
            for j in range(m):
                kept, scal = parts[j, i], parts[m + j, i]
                room = tmax - kept if scal > 0.0 else kept - tmin
                ratio = room / max(abs(scal), 1e-300)
                if ratio < best:
                    best, arg = ratio, j
        which[i] = arg
        for j in range(m):
            fj = parts[j, i] + al * parts[m + j, i] + ff[j, i]
            th[j, i] = min(max(fj, tmin), tmax)
            inside[j, i] = 1.0 if (fj >= tmin) and (fj <= tmax) else 0.0
    # dparts = split' dz over dz's structural non-zeros, each sum over r ascending from +0.0
    for c in range(m2):
        s0, s1, s2, s3, s4 = split[0, c], split[1, c], split[2, c], split[3, c], split[4, c]
        s5, s6, s7, s8 = split[5, c], split[6, c], split[7, c], split[8, c]
        for i in range(B):
            cf, ct, cp, sf, st, sp = f[0, i], f[1, i], f[2, i], f[3, i], f[4, i], f[5, i]
            dp[c, 0, i] = (0.0 + cp * s3) + -sp * s4
            dp[c, 1, i] = (0.0 + sp * s3) + cp * s4
            dp[c, 2, i] = 0.0 + 1.0 * s5
            dp[c, 3, i] = ((0.0 + (ct * cf) * s1) + (-ct * sf) * s2) + 1.0 * s6
            dp[c, 4, i] = (((0.0 + -ct * s0) + (-st * sf) * s1) + (-st * cf) * s2) + 1.0 * s7
            dp[c, 5, i] = ((0.0 + z[4, i] * s3) + -z[3, i] * s4) + 1.0 * s8
        for k in range(6, 12):
            w = 0.0 + 1.0 * split[3 + k, c]
            for i in range(B):
                dp[c, k, i] = w
    # dthrust: through the prioritised saturation where the thruster is not clipped
    for j in range(m):
        for k in range(12):
            for i in range(B):
                dth[j, k, i] = ((dp[j, k, i] + alpha[i] * dp[m + j, k, i])
                                if inside[j, i] != 0.0 else 0.0)
    for i in range(B):
        arg = which[i]
        if arg >= 0:
            kept, scal = parts[arg, i], parts[m + arg, i]
            sign = 1.0 if scal > 0.0 else -1.0
            room = tmax - kept if scal > 0.0 else kept - tmin
            for k in range(12):
                droom = -sign * dp[arg, k, i]
                dabs = sign * dp[m + arg, k, i]
                dalpha = (droom * abs(scal) - room * dabs) / (scal * scal)
                for j in range(m):
                    if inside[j, i] != 0.0:
                        dth[j, k, i] += parts[m + j, i] * dalpha
    # _input_rates
    for r in range(6):
        for i in range(B):
            acc[i] = 0.0
        for j in range(m):
            w = allocation[r, j]
            for i in range(B):
                acc[i] += th[j, i] * w
        for i in range(B):
            tau[r, i] = acc[i]
    for r in range(6):
        for i in range(B):
            acc[i] = 0.0
        for q in range(6):
            w = minv[r, q]
            for i in range(B):
                acc[i] += w * tau[q, i]
        for i in range(B):
            bb[r, i] = acc[i]
            b[lo + i, r] = acc[i]
    # d b / d x = M^-1 L d thrust / d x, then the projection
    for r in range(6):
        for k in range(12):
            for i in range(B):
                dbw[k, i] = 0.0
        for j in range(m):
            mlj = ML[r, j]
            if mlj != 0.0:
                for k in range(12):
                    for i in range(B):
                        dbw[k, i] += mlj * dth[j, k, i]
        for k in range(12):
            for i in range(B):
                db[lo + i, r, k] = dbw[k, i] * mk[k, i]
    # _rhs_from: the first slope
    _rhs_soa(f, bb, term_weight, term_row, gathers, kk, B)
    for c in range(12):
        for i in range(B):
            k1[lo + i, c] = kk[c, i]
    # _rate and _steps
    for i in range(B):
        worst = 0.0
        for c in range(6):
            v = x[6 + c, i]
            speed = max(abs(v), abs(v + dt * kk[6 + c, i]))
            worst = max(worst, rate[0, c] + rate[1, c] * speed)
        steps[lo + i] = _steps(worst, dt, limit)


@_jit
def _ml(minv: _F64, allocation: _F64) -> _F64:
    """M^-1 L: d (input rates) / d thrust."""
    m = allocation.shape[1]
    ML = np.zeros((6, m))
    for r in range(6):
        for j in range(m):
            for q in range(6):
                ML[r, j] += minv[r, q] * allocation[q, j]
    return ML


@_jit
def predict_closed_loop(X: _F64, P: _F64, Q: _F64, slot: _F64, vel: _F64, face: _F64,
                        lead: _F64, dt: float, rk4: bool, bounds: _F64,
                        factor_state: NDArray[np.int64], jcols: NDArray[np.int64],
                        jcount: NDArray[np.int64], pcols: NDArray[np.int64],
                        pcount: NDArray[np.int64], split: _F64, ff_map: _F64,
                        drag: _F64, allocation: _F64, minv: _F64, term_weight: _F64,
                        term_row: NDArray[np.int64], gathers: NDArray[np.int64], rate: _F64,
                        limits: _F64) -> None:
    """One estimator step of M closed-loop filters, in place: X (M, 12, 1), P (M, 12, 12).

    Each filter's subject is steered to the set-point its observer planned (``slot``, ``vel``,
    ``face`` (M, 3) carried ``lead`` (M,) s), ``x = f(x)`` and ``P = F P F' + Q`` with the Jacobian
    ``F`` of ``f`` in closed form. Each filter's step count is its own, automatic (from its
    largest damping rate constant, as ``integrators.auto_substeps``): a filter's prediction
    does not depend on the others in the call.
    """
    M = X.shape[0]
    # the prepared filters' arrays indexed [filter, ...] but stored filter index last, as the
    # blocks side by side read and write them (one filter's values far apart)
    ref, xc, mask = np.zeros((M, 12)), np.empty((12, M)).T, np.empty((12, M)).T
    b, k1 = np.empty((6, M)).T, np.empty((12, M)).T
    db = np.empty((6, 12, M)).transpose((2, 0, 1))
    psi, steps, fac = np.empty(M), np.empty(M, dtype=np.int64), np.empty((20, M)).T
    for i in range(M):
        psi[i] = X[i, 5, 0]
    moving_setpoints(ref, slot, vel, face, lead, psi)
    ML = _ml(minv, allocation)
    limit = MAX_STABLE_LAMBDA_H if rk4 else MAX_EULER_LAMBDA_H
    if M < SOA_MIN:
        _prepare(0, M, X, ref, dt, bounds, split, ff_map, drag, allocation, minv, ML,
                 term_weight, term_row, gathers, rate, limits, xc, mask, b, db, k1, limit,
                 steps, fac)
    else:  # in blocks side by side
        B = min(M, SOA_BLOCK)
        m = split.shape[1] // 2
        work = np.empty((PREP_WORK_FIXED + PREP_WORK_PER_THRUSTER * m) * B)
        which = np.empty(B, dtype=np.int64)
        for lo in range(0, M, B):
            _prepare_soa(lo, min(lo + B, M), X, ref, dt, bounds, split, ff_map, drag,
                         allocation, minv, ML, term_weight, term_row, gathers, rate, limits,
                         xc, mask, b, db, k1, limit, steps, fac, work, which)
    _propagate_blocks(X, P, Q, steps, dt, rk4, factor_state, term_weight, term_row,
                      gathers, xc, mask, b, db, k1, fac, SOA_BLOCK, jcols, jcount, pcols,
                      pcount)


@_jit
def _propagate_blocks(X: _F64, P: _F64, Q: _F64, steps: NDArray[np.int64], dt: float,
                      rk4: bool, factor_state: NDArray[np.int64], term_weight: _F64,
                      term_row: NDArray[np.int64], gathers: NDArray[np.int64], xc: _F64,
                      mask: _F64, b: _F64, db: _F64, k1: _F64, fac: _F64,
                      block: int, cols: NDArray[np.int64], count: NDArray[np.int64],
                      pcols: NDArray[np.int64], pcount: NDArray[np.int64]) -> None:
    """Every filter over the step, each with its own step count ``steps`` (M,): the filters
    of one count (ascending rows) in blocks of ``block`` side by side (``_propagate_soa``),
    a block of fewer than ``SOA_MIN`` one filter at a time (``_propagate``). ``cols``,
    ``count``: the Jacobian's pattern (``_jacobian_pattern``); ``pcols[n - 1]``,
    ``pcount[n - 1]``: the flow's over n steps (``_flow_pattern``), the last for any more."""
    M = X.shape[0]
    work = np.empty(SOA_WORK * min(M, block)) if M >= SOA_MIN else np.empty(0)
    order = np.argsort(steps, kind="mergesort")  # by count; stable: ascending rows in each
    start = 0
    while start < M:
        n = steps[order[start]]
        end = start
        while end < M and steps[order[end]] == n:
            end += 1
        level = min(n, pcols.shape[0]) - 1
        dcols, dcount = pcols[level], pcount[level]
        for lo in range(start, end, block):
            hi = min(lo + block, end)
            rows = order[lo:hi]
            if hi - lo < SOA_MIN:
                _propagate(rows, X, P, Q, n, dt, rk4, factor_state, term_weight, term_row,
                           gathers, xc, mask, b, db, k1, fac, dcols, dcount)
            else:
                _propagate_soa(rows, X, P, Q, n, dt, rk4, factor_state, term_weight,
                               term_row, gathers, xc, mask, b, db, k1, fac, cols, count,
                               dcols, dcount, work)
        start = end


@_jit
def _flow_pattern(cols: NDArray[np.int64], count: NDArray[np.int64], substeps: int,
                  rk4: bool) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Where the flow's Jacobian ``D`` over ``substeps`` steps can be non-zero (for row r,
    ``dcols[r, :dcount[r]]`` ascending; every other entry is 0.0 for every state): from the
    identity, each stage adds the pattern of ``J Ds`` (J's, ``_jacobian_pattern``) and, on
    the velocity rows, every column (the input rates' Jacobian)."""
    S = np.eye(12, dtype=np.bool_)
    K = np.zeros((12, 12), dtype=np.bool_)
    stage = np.zeros((12, 12), dtype=np.bool_)
    nst = 4 if rk4 else 1
    for _ in range(substeps):
        total = S.copy()
        for s in range(nst):
            for r in range(12):  # the stage's state: S, plus the previous slope
                for k in range(12):
                    stage[r, k] = S[r, k] or (s > 0 and K[r, k])
            for r in range(12):  # its slope: J stage (+ the input rates' Jacobian)
                for k in range(12):
                    hit = r >= 6
                    for e in range(count[r]):
                        if stage[cols[r, e], k]:
                            hit = True
                    K[r, k] = hit
                    if hit:
                        total[r, k] = True
        S = total
    dcols = np.zeros((12, 12), dtype=np.int64)
    dcount = np.zeros(12, dtype=np.int64)
    for r in range(12):
        for q in range(12):
            if S[r, q]:
                dcols[r, dcount[r]] = q
                dcount[r] += 1
    return dcols, dcount


@_jit
def _covariance_aos(D: _F64, P: _F64, i: int, Q: _F64, dcols: NDArray[np.int64],
                    dcount: NDArray[np.int64], FP: _F64, row: _F64) -> None:
    """P[i] = D P[i] D' + Q for one filter, in place: ``_block_covariance``'s arithmetic."""
    for r in range(12):
        for c in range(12):
            row[c] = 0.0
        for e in range(dcount[r]):
            q = dcols[r, e]
            d = D[r, q]
            for c in range(12):
                row[c] += d * P[i, q, c]
        for c in range(12):
            FP[r, c] = row[c]
    for r in range(12):
        for c in range(r, 12):
            acc = 0.0
            for e in range(dcount[c]):
                q = dcols[c, e]
                acc += FP[r, q] * D[c, q]
            P[i, r, c] = acc + Q[r, c]
            P[i, c, r] = acc + Q[c, r]


@_jit
def _propagate(rows: NDArray[np.int64], X: _F64, P: _F64, Q: _F64, substeps: int, dt: float,
               rk4: bool, factor_state: NDArray[np.int64], term_weight: _F64,
               term_row: NDArray[np.int64], gathers: NDArray[np.int64], xc: _F64,
               mask: _F64, b: _F64, db: _F64, k1: _F64, fac: _F64, dcols: NDArray[np.int64],
               dcount: NDArray[np.int64]) -> None:
    """``_propagate_soa`` one filter at a time (the same arithmetic, so the same bits: for a few
    filters, where the block's loops would be too short to pay for themselves): filters
    ``rows``, all of ``substeps`` steps."""
    f, df = np.empty(20), np.empty(20)
    h = dt / substeps
    half, sixth = 0.5 * h, h / 6.0
    J = np.empty((12, 12))
    D = np.empty((12, 12))  # d x_now / d x_start
    Ds = np.empty((12, 12))
    dk = np.empty((4, 12, 12))
    xk, xs = np.empty(12), np.empty(12)
    kv = np.empty((4, 12))
    FP = np.empty((12, 12))
    row = np.empty(12)
    for i in rows:
        for r in range(12):
            xk[r] = xc[i, r]
            for c in range(12):
                D[r, c] = mask[i, c] if r == c else 0.0
        for step in range(substeps):
            nst = 4 if rk4 else 1
            for s in range(nst):
                if s == 0:
                    for c in range(12):
                        xs[c] = xk[c]
                        for k in range(12):
                            Ds[c, k] = D[c, k]
                else:
                    w = h if s == 3 else half
                    for c in range(12):
                        xs[c] = xk[c] + w * kv[s - 1, c]
                        for k in range(12):
                            Ds[c, k] = D[c, k] + w * dk[s - 1, c, k]
                if step == 0 and s == 0:  # the slope and factors at the start: _prepare's
                    for c in range(12):
                        kv[0, c] = k1[i, c]
                    _rhs_jacobian_from(xs, term_weight, term_row, gathers, factor_state,
                                       fac[i], df, J)
                else:
                    _rhs(xs, b[i], term_weight, term_row, gathers, f, kv[s])
                    _rhs_jacobian_from(xs, term_weight, term_row, gathers, factor_state, f,
                                       df, J)
                # dk = J Ds (+ [0; db]): each element summed over q in ascending order as
                # the plain triple loop, but with the loop over k innermost (independent
                # sums: the compiler keeps them in vector registers) and J's zeros skipped
                # (a sum from +0.0 never turns -0.0, and x + 0.0 is x): the same bits
                first = step == 0 and s == 0  # Ds is the diagonal mask: J's own entries
                for r in range(12):
                    for k in range(12):
                        row[k] = 0.0
                    for q in range(12):
                        jr = J[r, q]
                        if jr != 0.0:
                            if first:
                                row[q] += jr * Ds[q, q]
                            else:
                                for k in range(12):
                                    row[k] += jr * Ds[q, k]
                    if r >= 6:
                        for k in range(12):
                            row[k] += db[i, r - 6, k]
                    for k in range(12):
                        dk[s, r, k] = row[k]
            if rk4:
                for c in range(12):
                    xk[c] = xk[c] + (((kv[1, c] + kv[2, c]) * 2.0 + kv[0, c]) + kv[3, c]) * sixth
                    for k in range(12):
                        D[c, k] = D[c, k] + (((dk[1, c, k] + dk[2, c, k]) * 2.0 + dk[0, c, k])
                                             + dk[3, c, k]) * sixth
            else:
                for c in range(12):
                    xk[c] = xk[c] + h * kv[0, c]
                    for k in range(12):
                        D[c, k] = D[c, k] + h * dk[0, c, k]
        for c in range(12):
            X[i, c, 0] = xk[c]
        # P = F P F' + Q: over D's possible non-zeros only, the upper triangle mirrored
        _covariance_aos(D, P, i, Q, dcols, dcount, FP, row)


SOA_BLOCK = 64
"""Filters propagated together by ``_propagate_soa`` (each array of the block, filter index
last, fits the core's cache; the loops over the block are what the compiler vectorises)."""
SOA_MIN = 16
"""Fewer filters than this are propagated one at a time (``_propagate``)."""
SOA_WORK = 1355
"""Floats of ``_propagate_soa``'s work space per filter of a block."""


@_jit
def _jacobian_pattern(term_row: NDArray[np.int64], gathers: NDArray[np.int64],
                      factor_state: NDArray[np.int64]) -> tuple[NDArray[np.int64],
                                                                NDArray[np.int64]]:
    """Where ``_rhs_jacobian`` can write: for row r, the columns ``cols[r, :count[r]]`` in
    ascending order (every other entry of J is 0.0 for every state)."""
    hit = np.zeros((12, 12), dtype=np.int64)
    for t in range(term_row.shape[0]):
        for s in range(4):
            k = factor_state[gathers[s, t]]
            if k >= 0:
                hit[term_row[t], k] = 1
    cols = np.zeros((12, 12), dtype=np.int64)
    count = np.zeros(12, dtype=np.int64)
    for r in range(12):
        for q in range(12):
            if hit[r, q]:
                cols[r, count[r]] = q
                count[r] += 1
    return cols, count


@_jit
def _propagate_soa(rows: NDArray[np.int64], X: _F64, P: _F64, Q: _F64, substeps: int,
                   dt: float,
                   rk4: bool, factor_state: NDArray[np.int64], term_weight: _F64,
                   term_row: NDArray[np.int64], gathers: NDArray[np.int64], xc: _F64,
                   mask: _F64, b: _F64, db: _F64, k1: _F64, fac: _F64,
                   cols: NDArray[np.int64], count: NDArray[np.int64], dcols: NDArray[np.int64],
                   dcount: NDArray[np.int64], work: _F64) -> None:
    """Filters ``rows`` (at most ``SOA_BLOCK``) over the step (``substeps`` steps, Euler or
    RK4): ``x = f(x)`` with the flow's Jacobian ``F`` propagated alongside (``dF = J F + [0;
    db]`` at every stage), then ``P = F P F' + Q``, in place.

    The block's filters side by side: every array with the filter index last, so that each
    operation runs over the block in one loop (which the compiler vectorises). Each filter's
    arithmetic is what one filter at a time would do, operation for operation and in the
    same order (each sum over its index in ascending order; the Jacobian's products over its
    possible non-zeros only, ``_jacobian_pattern``, the others adding exact zeros), so the
    results do not depend on the block (tests/agent/test_compiled.py)."""
    B = rows.shape[0]
    T = term_weight.shape[0]
    h = dt / substeps
    half, sixth = 0.5 * h, h / 6.0
    # the block's arrays, carved out of ``work`` (one allocation per call, not per array)
    o = 0
    xk = work[o:o + 12 * B].reshape((12, B))
    o += 12 * B
    xs = work[o:o + 12 * B].reshape((12, B))
    o += 12 * B
    kv = work[o:o + 48 * B].reshape((4, 12, B))
    o += 48 * B
    D = work[o:o + 144 * B].reshape((12, 12, B))
    o += 144 * B
    Ds = work[o:o + 144 * B].reshape((12, 12, B))
    o += 144 * B
    dk = work[o:o + 576 * B].reshape((4, 12, 12, B))
    o += 576 * B
    J = work[o:o + 144 * B].reshape((12, 12, B))
    o += 144 * B
    f = work[o:o + 20 * B].reshape((20, B))
    o += 20 * B
    df = work[o:o + 20 * B].reshape((20, B))
    o += 20 * B
    bs = work[o:o + 6 * B].reshape((6, B))
    o += 6 * B
    dbs = work[o:o + 72 * B].reshape((6, 12, B))
    o += 72 * B
    Ps = work[o:o + 144 * B].reshape((12, 12, B))
    o += 144 * B
    FP = work[o:o + 12 * B].reshape((12, B))
    o += 12 * B
    acc = work[o:o + B]
    for r in range(12):
        for i in range(B):
            xk[r, i] = xc[rows[i], r]
    for r in range(6):
        for i in range(B):
            bs[r, i] = b[rows[i], r]
        for k in range(12):
            for i in range(B):
                dbs[r, k, i] = db[rows[i], r, k]
    for r in range(12):
        for c in range(12):
            for i in range(B):
                D[r, c, i] = mask[rows[i], c] if r == c else 0.0
    nst = 4 if rk4 else 1
    for step in range(substeps):
        for s in range(nst):
            # the stage's state and flow Jacobian (the first stage's: the step's own)
            xv, Dv = xk, D
            if s > 0:
                w = h if s == 3 else half
                for c in range(12):
                    for i in range(B):
                        xs[c, i] = xk[c, i] + w * kv[s - 1, c, i]
                    for k in range(12):
                        for i in range(B):
                            Ds[c, k, i] = D[c, k, i] + w * dk[s - 1, c, k, i]
                xv, Dv = xs, Ds
            # the factors (_factors) of every filter's stage state (at the start: _prepare's)
            if step == 0 and s == 0:
                for j in range(20):
                    for i in range(B):
                        f[j, i] = fac[rows[i], j]
            else:
                _factors_soa(xv, f, B)
            if step == 0 and s == 0:  # the slope at the start: _prepare's k1
                for c in range(12):
                    for i in range(B):
                        kv[0, c, i] = k1[rows[i], c]
            else:
                _rhs_soa(f, bs, term_weight, term_row, gathers, kv[s], B)
            # _rhs_jacobian
            for j in range(3):
                for i in range(B):
                    df[j, i] = -f[3 + j, i]
                    df[3 + j, i] = f[j, i]
            for i in range(B):
                df[6, i] = f[4, i] * f[6, i] * f[6, i]
            for j in range(6):
                for i in range(B):
                    df[7 + j, i] = 1.0
                    v = xv[6 + j, i]
                    df[13 + j, i] = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
            for i in range(B):
                df[19, i] = 0.0
            # (J's possible non-zeros only: the products below read no other entry)
            for r in range(12):
                for e in range(count[r]):
                    q = cols[r, e]
                    for i in range(B):
                        J[r, q, i] = 0.0
            for t in range(T):
                row, wt = term_row[t], term_weight[t]
                for sg in range(4):
                    g = gathers[sg, t]
                    k = factor_state[g]
                    if k < 0:
                        continue
                    # the other three factors in ascending order, in one pass over the block
                    o1 = gathers[1 if sg == 0 else 0, t]
                    o2 = gathers[2 if sg <= 1 else 1, t]
                    o3 = gathers[2 if sg == 3 else 3, t]
                    for i in range(B):
                        pr = wt * df[g, i]
                        pr *= f[o1, i]
                        pr *= f[o2, i]
                        pr *= f[o3, i]
                        J[row, k, i] += pr
            # dk = J Ds (+ [0; db]); at the start Ds is the diagonal mask, so only each
            # J[r, q] Ds[q, q] lands (the other products are exact zeros)
            first = step == 0 and s == 0
            for r in range(12):
                for k in range(12):
                    for i in range(B):
                        dk[s, r, k, i] = 0.0
                for e in range(count[r]):
                    q = cols[r, e]
                    if first:
                        for i in range(B):
                            dk[s, r, q, i] += J[r, q, i] * Dv[q, q, i]
                    else:
                        for k in range(12):
                            for i in range(B):
                                dk[s, r, k, i] += J[r, q, i] * Dv[q, k, i]
                if r >= 6:
                    for k in range(12):
                        for i in range(B):
                            dk[s, r, k, i] += dbs[r - 6, k, i]
        if rk4:
            for c in range(12):
                for i in range(B):
                    xk[c, i] = xk[c, i] + (((kv[1, c, i] + kv[2, c, i]) * 2.0 + kv[0, c, i])
                                           + kv[3, c, i]) * sixth
                for k in range(12):
                    for i in range(B):
                        D[c, k, i] = D[c, k, i] + (((dk[1, c, k, i] + dk[2, c, k, i]) * 2.0
                                                    + dk[0, c, k, i]) + dk[3, c, k, i]) * sixth
        else:
            for c in range(12):
                for i in range(B):
                    xk[c, i] = xk[c, i] + h * kv[0, c, i]
                for k in range(12):
                    for i in range(B):
                        D[c, k, i] = D[c, k, i] + h * dk[0, c, k, i]
    for c in range(12):
        for i in range(B):
            X[rows[i], c, 0] = xk[c, i]
    # P = F P F' + Q over D's possible non-zeros (``_flow_pattern``), the upper triangle
    # mirrored: exactly symmetric
    for q in range(12):
        for c in range(12):
            for i in range(B):
                Ps[q, c, i] = P[rows[i], q, c]
    _block_covariance(D, Ps, FP, acc, dcols, dcount, P, rows, Q)


@_jit
def _block_covariance(D: _F64, Ps: _F64, FP: _F64, acc: _F64, dcols: NDArray[np.int64],
                      dcount: NDArray[np.int64], P: _F64, rows: NDArray[np.int64],
                      Q: _F64) -> None:
    """P[rows[i]] = D Ps D' + Q for the block's filters side by side (D and Ps 12 x 12 x B
    each), into the bank's P (M, 12, 12): row r of FP = D Ps (``FP``: 12 x B, one row), then
    row r of the upper triangle of FP D' (which reads row r of FP only), mirrored. Each sum
    over q ascending from +0.0 and over D's possible non-zeros only (``dcols``, ``dcount``:
    the others add exact zeros, which leave a sum from +0.0 unchanged)."""
    B = D.shape[2]
    for r in range(12):
        for c in range(12):
            for i in range(B):
                FP[c, i] = 0.0
        for e in range(dcount[r]):  # (each FP[c, i] still summed over q ascending)
            q = dcols[r, e]
            for c in range(12):
                for i in range(B):
                    FP[c, i] += D[r, q, i] * Ps[q, c, i]
        for c in range(r, 12):
            for i in range(B):
                acc[i] = 0.0
            for e in range(dcount[c]):
                q = dcols[c, e]
                for i in range(B):
                    acc[i] += FP[q, i] * D[c, q, i]
            qa, qb = Q[r, c], Q[c, r]
            for i in range(B):
                P[rows[i], r, c] = acc[i] + qa
                P[rows[i], c, r] = acc[i] + qb


def plant_step(x: _F64, ref: _F64, c: LawConstants, dt: float, substeps: int | None,
               rk4: bool = True, feedforward: _F64 | None = None,
               position_offset: _F64 | None = None, x_out: _F64 | None = None,
               thrust_out: _F64 | None = None) -> tuple[_F64, _F64]:
    """``advance_plant`` for (n, 12) arrays (allocating the outputs unless given)."""
    n, m = x.shape[0], c.allocation.shape[1]
    xo = np.empty((n, 12)) if x_out is None else x_out
    to = np.empty((n, m)) if thrust_out is None else thrust_out
    ff = _NO_FF if feedforward is None else feedforward
    off = _NO_FF if position_offset is None else position_offset
    advance_plant(x, ref, ff, feedforward is not None, off, position_offset is not None,
                  float(dt), 0 if substeps is None else int(substeps), rk4, xo, to,
                  *_args(c))
    return xo, to


def closed_loop_predict(X: _F64, P: _F64, Q: _F64, slot: _F64, vel: _F64, face: _F64,
                        lead: float | _F64, dt: float, c: LawConstants, bounds: _F64,
                        rk4: bool = False) -> None:
    """``predict_closed_loop`` with the vehicle's constants (``lead`` one for all filters, or
    one each)."""
    leads = (np.full(len(X), lead) if isinstance(lead, float | int)
             else np.asarray(lead, dtype=np.float64))
    kernel, args = closed_loop_call(X, P, Q, slot, vel, face, leads, dt, c, bounds, rk4)
    kernel(*args)


def closed_loop_call(X: _F64, P: _F64, Q: _F64, slot: _F64, vel: _F64, face: _F64,
                     lead: _F64, dt: float, c: LawConstants, bounds: _F64,
                     rk4: bool = False) -> tuple[Any, tuple[Any, ...]]:
    """``predict_closed_loop`` and its arguments, bound once: ``kernel(*args)`` is
    ``closed_loop_predict`` of these arrays (``lead`` (M,)) as they are when it is called (a
    caller that predicts the same arrays at every step saves the binding, ClosedLoopPredictor).
    ``kernel`` is the compiled function for exactly these arguments' types (``entry``)."""
    args = (X, P, Q, slot, vel, face, lead, float(dt), bool(rk4), bounds, _FACTOR_STATE,
            *patterns(c, rk4), *_args(c))
    return entry(predict_closed_loop, args), args


def entry(kernel: Any, args: tuple[Any, ...]) -> Any:
    """``kernel``'s compiled function for arguments of exactly the types of ``args`` (loaded
    from numba's cache, or compiled, now), to be called without numba's dispatcher.

    The dispatcher works out every argument's type at every call to pick the compiled
    function (about 0.8 us of the closed-loop prediction's 25 arguments, docs/performance.md);
    the function it would pick is the one returned here, so the results are the same bits.
    The caller must pass arguments of these same types at every call (the same arrays, bound
    once): the compiled function does not check them."""
    return kernel.compile(tuple(kernel.typeof_pyval(a) for a in args))


_I64 = NDArray[np.int64]
_PATTERNS: dict[tuple[LawConstants, bool], tuple[_I64, _I64, _I64, _I64]] = {}


def patterns(c: LawConstants, rk4: bool) -> tuple[_I64, _I64, _I64, _I64]:
    """The Jacobian's pattern and the flow's for 1, 2, ... steps (``_jacobian_pattern``,
    ``_flow_pattern``), up to the count from which it no longer grows (it only grows: the
    last level holds for any more steps); computed once per law and method."""
    key = (c, bool(rk4))
    found = _PATTERNS.get(key)
    if found is None:
        cols, count = _jacobian_pattern(c.term_row, c.gathers, _FACTOR_STATE)
        levels = [_flow_pattern(cols, count, 1, rk4)]
        while len(levels) < 12:  # a 12 x 12 pattern that grows fills in within 12 levels
            nxt = _flow_pattern(cols, count, len(levels) + 1, rk4)
            if np.array_equal(nxt[1], levels[-1][1]):
                break
            levels.append(nxt)
        found = _PATTERNS[key] = (cols, count, np.stack([lv[0] for lv in levels]),
                                  np.stack([lv[1] for lv in levels]))
    return found


_NO_FF = np.zeros((1, 1))


def warm_up(c: LawConstants) -> None:
    """Call every kernel once on a tiny problem, so that loading (or, on a machine's first
    run, compiling) them happens here, not inside a timed run (``moving_setpoints``' psi is
    passed both contiguous and as a column view of a state array)."""
    from acomms_sim.agent.estimation.closed_loop import STATE_BOUNDS

    x = np.zeros((2, 12))
    for rk4 in (True, False):
        plant_step(x, x.copy(), c, 0.05, None, rk4)
        planned = np.zeros(46)
        planned[36:42] = 1.0  # (the faces: one metre off the slots)
        track_and_advance(x, planned, 0.0, np.zeros((2, 3)), 0.05, 0, rk4, np.empty_like(x),
                          *packed_law(c))
        plant_step(x, x.copy(), c, 0.05, None, rk4, position_offset=np.zeros((2, 3)))
        plant_step(x, x.copy(), c, 0.05, None, rk4, np.zeros((2, c.allocation.shape[1])),
                   np.zeros((2, 3)))
        plant_step(x, x.copy(), c, 0.05, 1, rk4, np.zeros((2, c.allocation.shape[1])))
        closed_loop_predict(np.zeros((2, 12, 1)), np.zeros((2, 12, 12)), np.zeros((12, 12)),
                            np.zeros((2, 3)), np.zeros((2, 3)), np.ones((2, 3)), 0.0, 0.05, c,
                            STATE_BOUNDS, rk4)
    lead = np.zeros(2)
    moving_setpoints(x, np.zeros((2, 3)), np.zeros((2, 3)), np.ones((2, 3)), lead, x[:, 5])
    moving_setpoints(x, np.zeros((2, 3)), np.zeros((2, 3)), np.ones((2, 3)), lead, lead)
    planner_references(x, np.zeros((2, 3)), np.zeros((2, 3)), np.ones((2, 3)), 0.0,
                       np.zeros((2, 1)), lead, x.copy())
    gauss_markov(np.zeros((2, 3)), np.zeros((1, 2, 3)), 0.5, 0.5, np.empty((1, 2, 3)))
    sample_rows(x, x, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, np.empty((3, 16)))
    for d in (6, 12):
        gather_estimates(np.zeros((1, d, 1)), np.zeros((1, d, d)), x, np.zeros(1, dtype=np.intp),
                         np.empty((1, 3)), np.empty((1, 6)), np.empty((1, 3)))
    known_positions(np.zeros((1, 6, 1)), np.zeros(1, dtype=np.int64), 0, np.zeros(3),
                    np.empty((2, 3)))
    plan_slots(np.zeros(2), np.zeros(3), 1.0, np.zeros(1, dtype=np.int64), np.zeros(3),
               np.empty((1, 3)), np.empty((1, 3)), np.empty((1, 3)), np.empty(1), 0.0, 0,
               np.empty(3))
    joseph_update(np.zeros((2, 1)), np.eye(2), np.zeros(1), np.ones((1, 2)), np.eye(1))
    linear_predict(np.zeros((2, 6, 1)), np.zeros((2, 6, 6)), np.eye(6), np.eye(6))
    for d in (6, 12):
        record_sample(np.zeros((1, d, 1)), np.zeros((1, d, d)), np.eye(d), np.eye(d), True, x,
                      x, np.zeros(1, dtype=np.intp), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                      np.empty((3, 16)), np.empty((1, 3)), np.empty((1, 6)), np.empty((1, 3)))
    track_fix(np.zeros((1, 6, 1)), np.eye(6)[None].copy(), np.eye(6), np.eye(6), True,
              np.zeros(3), np.eye(6)[:3].copy(), np.eye(3))
    track_fixes(np.zeros((2, 6, 1)), np.tile(np.eye(6), (2, 1, 1)), np.eye(6), np.eye(6), True,
                np.zeros((2, 3)), np.eye(6)[:3].copy(), np.tile(np.eye(3), (2, 1, 1)))
    target_fixes(x, np.zeros((2, 3)), 0.0, 0.0, 0.0, np.zeros((2, 3)), np.empty((2, 3)),
                 np.empty((2, 3)))
    rows_differ(np.zeros((2, 3), dtype=np.int64), np.zeros((2, 3), dtype=np.int64),
                np.zeros(2, dtype=np.bool_))
    for n in (6, 12):
        delayed_update(np.zeros((n, 1)), np.eye(n), np.zeros(3), 0.1, 1.0, np.zeros(0))
        delayed_update(np.zeros((n, 1)), np.eye(n), np.zeros(3), 0.1, 1.0, np.ones(n))
        for bounds in (np.zeros(0), np.ones(n)):
            delayed_update_row(np.zeros((1, n, 1)), np.eye(n)[None].copy(), 0, 0.0, 0.0, 0.0,
                               0.1, 1.0, bounds)
