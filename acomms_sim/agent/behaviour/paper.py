"""The paper's agent: EKF bank, target tracker, formation strategy and the moving set-point.

Lives here: ``PaperSettings`` (its options, from the scenario's ``formation``, ``estimation``
and ``sensing`` sections), ``PaperAgent`` (the behaviour ``paper``, written against the
behaviour interface of ``base.py`` like any plug-in) and ``ClosedLoopPredictor`` (the
service that predicts every paper agent's closed-loop EKFs in one batched call per estimator
step). Not here: the models it uses (``estimation/``, ``formation/``, ``tracking.py``), the
vehicle and its autopilot (``plant.py``, ``planner.py``).

Each paper agent (the paper's Sections III-B/C, Algorithm 1; docs/agents.md):

- on every pinger fix, updates its target tracker at its navigated position;
- on every delivered ``position`` message, updates its EKF of the sender (the delayed-position
  measurement model, ``estimation/bank.py``); with ``estimation.use_ranges``, on every range
  its modem measures, updates its EKF of that agent (``EstimatorBank.update_range``);
- every formation period (``formation.rate_hz``), predicts its EKFs to now, runs the formation
  strategy on what it knows only (its navigated position, its estimates of the others, its
  target track), and commands its slot on the circle at the target's depth, facing the target,
  moving with the target's estimated velocity, as its autopilot's set-point; it reports its
  view of the formation for the agreement metric;
- with ``estimation.motion_model: closed_loop``, its EKFs predict each other agent steered to
  the slot *its* formation computation gave that agent (``ClosedLoopPredictor``).
"""

from __future__ import annotations

from collections.abc import Callable, Generator
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
import simpy
from numpy.typing import NDArray

from acomms_sim.agent.behaviour.base import (
    AgentContext,
    Behaviour,
    RangeFix,
    Reception,
    TargetFix,
)
from acomms_sim.agent.control.autopilot import force_to_thrust
from acomms_sim.agent.control.compiled import (
    closed_loop_call,
    gather_estimates,
    known_positions,
    law_constants,
    plan_slots,
    rows_differ,
    warm_up,
)
from acomms_sim.agent.control.lqr import LQRGains
from acomms_sim.agent.dynamics.params import VehicleParams
from acomms_sim.agent.estimation.bank import EstimatorBank
from acomms_sim.agent.estimation.closed_loop import (
    STATE_BOUNDS,
    closed_loop_step,
    delayed_position_h12,
)
from acomms_sim.agent.formation import scoring
from acomms_sim.agent.formation.base import Assignment
from acomms_sim.agent.planner import moving_setpoint
from acomms_sim.agent.tracking import TargetTracker, TrackerBatch
from acomms_sim.agent.worker import Job, cores, worker

_COV6_ROWS, _COV6_COLS = np.array([0, 1, 2, 0, 0, 1]), np.array([0, 1, 2, 1, 2, 2])
"""The upper triangle of a position covariance: xx, yy, zz, xy, xz, yz."""
_NO_FQ = np.zeros((0, 0))  # ``PaperEstimates.pending``'s F and Q when nothing is to predict


@dataclass(frozen=True)
class PaperSettings:
    """The paper agent's options (the scenario's values, as plain numbers)."""

    params: VehicleParams
    """The vehicle every agent runs (the closed-loop model predicts the others with it)."""
    gains: LQRGains
    strategy: Callable[..., Assignment]
    strategy_options: dict[str, Any] = field(default_factory=dict)
    radius: float = 10.0
    formation_rate_hz: float = 1.0
    pinger_noise_m: float = 0.3
    nav_error_m: float = 0.2
    estimation_dt: float = 0.05
    """The estimators' prediction step (``estimation.predict_step_s``)."""
    predict_method: str = "euler"
    motion_model: str = "closed_loop"
    """``closed_loop``, ``constant_velocity`` or a plug-in's name."""
    motion_model_factory: Callable[[], Any] | None = None
    """A plug-in's motion model (``estimation.base.MotionModel``), one per agent's bank."""
    closed_loop_noise: float = 0.15
    process_noise: float = 0.05
    measurement_var: float = 0.04
    target_process_noise: float = 0.5
    use_ranges: bool = False
    """Fuse the ranges the modem measures (``estimation.use_ranges``)."""
    owtt_var_m2: float = 0.0
    """A one-way range's variance in the EKF (m^2), besides the agent's navigation error."""
    owtt_var_rate_m2_s2: float = 0.0
    """Its growth with time (m^2/s^2, times t^2: the clocks' drift)."""
    twtt_var_m2: float = 0.0
    """A two-way range's variance in the EKF (m^2), besides the agent's navigation error."""


class PaperAgent(Behaviour):
    """The behaviour ``paper``: the agent of the paper (see the module docstring).

    Parameters
    ----------
    settings : PaperSettings
    fq_cache : dict, optional
        Shared between the trackers of one run (the same intervals recur).
    """

    def __init__(self, settings: PaperSettings,
                 fq_cache: dict[float, Any] | None = None) -> None:
        super().__init__()
        self.s = settings
        self._fq_cache = fq_cache
        self.assignment: Assignment | None = None
        """The agent's last view of the formation."""

    def setup(self, ctx: AgentContext) -> None:
        s, mission = self.s, ctx.mission
        ids = list(mission.ids)
        self.ids = ids
        self.me = mission.index(ctx.id)
        x0 = mission.start_states
        self.bank = EstimatorBank(
            ctx.id, [b for b in ids if b != ctx.id], {b: x0[i, :3] for i, b in enumerate(ids)},
            dt=s.estimation_dt, process_noise=s.process_noise,
            measurement_var=s.measurement_var,
            motion_model=(s.motion_model if s.motion_model_factory is None
                          else s.motion_model_factory()),
            initial_states={b: x0[i] for i, b in enumerate(ids)},
            closed_loop_noise=s.closed_loop_noise)
        self.rows = [mission.index(b) for b in self.bank.subjects]
        self._rows = np.array(self.rows, dtype=np.int64)  # (plan_slots')
        m = len(self.rows)
        # closed loop: what this agent plans for each other agent (slot, velocity, facing)
        self.plan_slot = x0[self.rows, :3].copy()
        self.plan_vel = np.zeros((m, 3))
        self.plan_face = np.repeat(mission.target_start[None], m, axis=0)
        self.plan_t = 0.0
        self.plan_t_rows = np.zeros(m)
        """``plan_t`` once per filter (the batched prediction's view, see ``bind_plans``)."""
        self.control_dt = mission.control_period_s
        self.tracker = TargetTracker(mission.target_start,
                                     s.pinger_noise_m**2 + s.nav_error_m**2,
                                     s.target_process_noise, self._fq_cache)
        if s.strategy is scoring.paper_score:
            scoring.warm_up()

    # -- what it hears ----------------------------------------------------------------------
    def on_target_fix(self, ctx: AgentContext, fix: TargetFix) -> None:
        self.tracker.update(fix.t, fix.position)

    def on_message(self, ctx: AgentContext, reception: Reception) -> None:
        if reception.kind == "position" and reception.src in self.bank.filters:
            f = reception.fields
            self.bank.update(reception.src, (f["x"], f["y"], f["z"]), reception.t_sent,
                             ctx.now)

    def on_range(self, ctx: AgentContext, fix: RangeFix) -> None:
        """With ``estimation.use_ranges``: a range to another agent updates its EKF, from the
        agent's own navigated position at the range's time (taken back along its own
        velocity), with the range's variance plus its own navigation error's."""
        s = self.s
        if not s.use_ranges or fix.src not in self.bank.filters:
            return
        now = ctx.now
        own = delayed_position_h12(ctx.navigation(), now - fix.t_range)
        var = s.nav_error_m**2 + (s.twtt_var_m2 if fix.two_way else
                                  s.owtt_var_m2 + s.owtt_var_rate_m2_s2 * fix.t_range**2)
        self.bank.update_range(fix.src, fix.range_m, fix.t_range, now, own, var)

    # -- what it does -----------------------------------------------------------------------
    def run(self, ctx: AgentContext) -> Generator[simpy.Event, Any, None]:
        period = 1.0 / self.s.formation_rate_hz
        j = 0
        while True:
            t = yield ctx.until(j * period)
            j += 1
            self.plan(ctx, t)

    def plan(self, ctx: AgentContext, t: float) -> None:
        """One formation update at tick ``t``: the strategy on what the agent knows, then its
        slot as the autopilot's set-point."""
        s, bank = self.s, self.bank
        bank.predict_to(t)
        known = np.empty((len(self.ids), 3))
        # its own navigated position, and each subject's estimate (bank.estimate's)
        known_positions(bank.X, self._rows, self.me, ctx.position(), known)
        tpos, tvel = self.tracker.estimate(ctx.now)
        result = s.strategy(known, tpos, s.radius, **s.strategy_options)
        self.assignment = result
        # in place: the batched prediction holds views of these (``bind_plans``)
        angles = result.angles
        if (type(result) is Assignment and type(angles) is np.ndarray
                and angles.dtype == np.float64 and angles.shape == (len(self.ids),)):
            # its points and the plan's copies in one compiled call (the same bits)
            mine = np.empty(3)
            plan_slots(angles, tpos, float(s.radius), self._rows, tvel,
                       self.plan_slot, self.plan_vel, self.plan_face, self.plan_t_rows,
                       float(t), self.me, mine)
        else:  # (a strategy's own Assignment, which may place its points otherwise, or angles
            # of another kind: numpy's form, with its checks)
            points = result.points(tpos, s.radius)
            mine = points[self.me]
            self.plan_slot[:] = points[self.rows]
            self.plan_vel[:] = tvel
            self.plan_face[:] = tpos
            self.plan_t_rows[:] = t
        self.plan_t = t
        ctx.command_setpoint(mine, tvel, face=tpos)
        ctx.record_plan(result)

    def bind_plans(self, slot: NDArray[np.float64], vel: NDArray[np.float64],
                   face: NDArray[np.float64], t_rows: NDArray[np.float64]) -> None:
        """Keep what this agent plans for the others in these arrays (views into the batched
        prediction's, which then reads them without copying): their current values are
        copied over."""
        slot[...], vel[...], face[...], t_rows[...] = (self.plan_slot, self.plan_vel,
                                                       self.plan_face, self.plan_t_rows)
        self.plan_slot, self.plan_vel, self.plan_face, self.plan_t_rows = slot, vel, face, t_rows

    def estimates(self, t: float) -> tuple[list[str], NDArray[np.float64],
                                           NDArray[np.float64]]:
        bank = self.bank
        bank.predict_to(t)
        # estimates and the upper triangle of their position covariance
        P = bank.P
        return (bank.subjects, bank.X[:, :3, 0].copy(),
                P[:, _COV6_ROWS, _COV6_COLS])

    @classmethod
    def batch_estimates(cls, agents: list[Behaviour]) -> PaperEstimates | None:
        """Every paper agent's ``estimates`` at once (``PaperEstimates``)."""
        paper = [a for a in agents if isinstance(a, PaperAgent)]
        return PaperEstimates(paper) if len(paper) == len(agents) else None

    @classmethod
    def batch_fixes(cls, agents: list[Behaviour]) -> TrackerBatch | None:
        """Every paper agent's ``on_target_fix`` at once, when all are paper agents that keep
        its meaning (a tracker update at the fix's world position): their trackers as one
        ``TrackerBatch``, updated with the fixes' world positions (n, 3)."""
        if not all(isinstance(a, PaperAgent)
                   and type(a).on_target_fix is PaperAgent.on_target_fix for a in agents):
            return None
        return TrackerBatch.batch([a.tracker for a in agents])  # type: ignore[attr-defined]

    @classmethod
    def batch_service(cls, agents: list[Behaviour]) -> ClosedLoopPredictor | None:
        paper = [a for a in agents if isinstance(a, PaperAgent)]
        if not paper or paper[0].s.motion_model != "closed_loop":
            return None
        paper = [a for a in paper if a.bank.subjects]  # one agent alone: no filters
        return ClosedLoopPredictor(paper) if paper else None


class ClosedLoopPredictor:
    """One estimator step of every closed-loop filter of every paper agent, batched.

    Each subject is steered by its autopilot to the slot its observer planned for it, over the
    step from ``t - predict_step_s`` to ``t``: the reference is the set-point at the step's
    start, as the subject's own autopilot saw it then (the set-point at ``t`` would lead the
    subject by the target's speed times the step).

    Parameters
    ----------
    agents : list of PaperAgent
        Set up (``setup``), with the same settings, each with at least one subject.
    """

    def __init__(self, agents: list[PaperAgent]) -> None:
        self.agents = agents
        s = agents[0].s
        self.s = s
        self.force_map = force_to_thrust(s.params)
        # every predict_step_s: a whole number of control periods (checked with the scenario)
        self.every = max(1, round(s.estimation_dt / agents[0].control_dt))
        # compiled (``control/compiled.py``): every filter of every agent in one array (the
        # banks' views, ``EstimatorBank.bind``), predicted in one call with the Jacobian in
        # closed form; ``law`` None falls back to the numpy form (central differences)
        p = s.params
        self.law = (law_constants(s.gains, p)
                    if p.deadband_compensation and s.gains.params is p else None)
        sizes = [len(a.bank.subjects) for a in agents]
        total = sum(sizes)
        self.X, self.P = np.zeros((total, 12, 1)), np.zeros((total, 12, 12))
        self.rows: list[slice] = []
        start = 0
        for a, m in zip(agents, sizes, strict=True):
            self.rows.append(slice(start, start + m))
            a.bank.bind(self.X[start:start + m], self.P[start:start + m])
            start += m
        self.lead = np.zeros(total)
        self.slot, self.vel, self.face = (np.zeros((total, 3)) for _ in range(3))
        self.plan_t = np.zeros(total)
        for a, rows in zip(agents, self.rows, strict=True):
            a.bind_plans(self.slot[rows], self.vel[rows], self.face[rows], self.plan_t[rows])
        self.Q = agents[0].bank.Q12
        self.banks = [a.bank for a in agents]
        if self.law is not None:
            warm_up(self.law)
            # the kernel's arguments bound once: these arrays are predicted in place at every
            # step (the plans are views of slot, vel, face and plan_t; lead is set in place)
            self._call = closed_loop_call(self.X, self.P, self.Q, self.slot, self.vel,
                                          self.face, self.lead, s.estimation_dt, self.law,
                                          STATE_BOUNDS, s.predict_method == "rk4")
        self.control_dt = agents[0].control_dt
        self.ahead = (PredictAhead(self) if self.law is not None and total >= AHEAD_MIN_FILTERS
                      and cores() >= 2 else None)
        self.tock: Callable[[int, float], None] | None = (
            self._hand_over if self.ahead is not None else None)
        """``BatchService.tock``: only with a worker (the fleet calls nothing otherwise)."""

    def tick(self, k: int, t: float) -> None:
        if k % self.every == 0 and k > 0:
            self.predict(t)

    def _hand_over(self, k: int, t: float) -> None:
        """``tock``: the next step to the other core once the tick's behaviours have run, so
        that the plans they made at it are in its inputs (handed over at once after the step,
        each plan's filters were predicted again: 5 % of the filter steps at 24 agents)."""
        if k % self.every == 0 and k > 0:
            cast(PredictAhead, self.ahead).start((k + self.every) * self.control_dt)

    def predict(self, t: float) -> None:
        """Every filter of every agent from ``t - predict_step_s`` to ``t``."""
        s = self.s
        if self.law is not None:
            # the agents' plans are views of slot, vel, face and plan_t (bind_plans)
            np.subtract(t - s.estimation_dt, self.plan_t, out=self.lead)
            if self.ahead is None or not self.ahead.finish():
                kernel, args = self._call
                kernel(*args)
            for bank in self.banks:
                bank.stepped()
            return
        xs, refs = [], []
        for a in self.agents:
            x = a.bank.X[:, :, 0]
            lead = t - s.estimation_dt - a.plan_t
            xs.append(x)
            refs.append(moving_setpoint(np.zeros_like(x), a.plan_slot, a.plan_vel,
                                        a.plan_face, lead, x[:, 5]))
        x_next, F = closed_loop_step(np.concatenate(xs), np.concatenate(refs), s.params,
                                     s.gains, s.estimation_dt, self.force_map,
                                     method=s.predict_method)
        start = 0
        for a in self.agents:
            m = len(a.bank.subjects)
            a.bank.apply_step(x_next[start:start + m], F[start:start + m])
            start += m


AHEAD_MIN_FILTERS = 300
"""From this many closed-loop filters (18 agents: 306), part of each step's prediction is
computed ahead on the other core (``PredictAhead``); with fewer the hand-over costs about what
it saves (measured at 12, 16, 18 and 24 agents: docs/performance.md, "Issue 12: the loop,
eighth pass")."""


class PredictAhead:
    """Part of the closed-loop filters' next step computed on the other core while the loop
    goes on.

    After the step at ``t``, ``start(t_next)`` copies the kernel's inputs for the first
    ``ahead`` filters (their ``X``, ``P``; their plans ``slot``, ``vel``, ``face`` and the lead
    each will have at ``t_next``) and hands the copy to the worker thread (``agent.worker``;
    the kernel releases the GIL). At the step at ``t_next``, ``finish()`` predicts the other
    filters itself, then waits for the worker and compares each of its filters' inputs now
    with those it was given, bit for bit (``compiled.rows_differ``): a filter that changed
    meanwhile (an EKF update, a new plan) is predicted again from its inputs now, the others
    take the worker's result. A filter's prediction depends on its own inputs only, not on the
    other filters in the call (``tests/agent/test_compiled.py``), so the results are the same
    bits as one call for all, whatever the timing and however the filters are shared.

    The share moves to where the time is: ``ahead`` grows by ``STEP`` filters when the worker
    had finished before it was waited for, and shrinks by ``STEP`` (to ``least``, never to
    none) when it had not (the other core may be slower, or busy with another job).

    Parameters
    ----------
    predictor : ClosedLoopPredictor
        Compiled (``law`` set); its arrays are the live inputs.
    """

    STEP = 8

    def __init__(self, predictor: ClosedLoopPredictor) -> None:
        p = predictor
        self.est_dt = p.s.estimation_dt
        self.plan_t = p.plan_t
        self.kernel, args = p._call
        self.live = (p.X, p.P, p.slot, p.vel, p.face, p.lead)
        self.given = tuple(a.copy() for a in self.live)  # the inputs the worker was given
        self.out = (p.X.copy(), p.P.copy())  # what it predicts them to (in place)
        self.Q, self.rest = args[2], args[7:]  # the kernel's other arguments: constants
        m = self.m = len(p.X)
        self._now = [a.reshape(m, -1).view(np.int64) for a in self.live]
        self._then = [a.reshape(m, -1).view(np.int64) for a in self.given]
        self.changed = np.zeros(m, dtype=np.bool_)
        self.ahead = (2 * m) // 3
        self.least = min(self.STEP, m // 2)  # (never none: the share can grow again)
        self._job: Job | None = None
        self._started = 0  # the rows the pending job predicts
        self.reused = self.redone = self.here = 0
        """Filter steps taken from the worker, predicted again (changed meanwhile), and
        predicted at the step (not given to the worker)."""

    def start(self, t_next: float) -> None:
        """Predict a copy of the first ``ahead`` filters' inputs as they are now to
        ``t_next``, on the worker."""
        n = self._started = self.ahead
        X, P, slot, vel, face, _ = self.live
        gX, gP, gslot, gvel, gface, glead = self.given
        oX, oP = self.out
        np.copyto(gX[:n], X[:n])
        np.copyto(gP[:n], P[:n])
        np.copyto(gslot[:n], slot[:n])
        np.copyto(gvel[:n], vel[:n])
        np.copyto(gface[:n], face[:n])
        np.subtract(t_next - self.est_dt, self.plan_t[:n], out=glead[:n])  # as predict will
        np.copyto(oX[:n], X[:n])
        np.copyto(oP[:n], P[:n])
        self._job = worker().submit(self.kernel, (
            oX[:n], oP[:n], self.Q, gslot[:n], gvel[:n], gface[:n], glead[:n], *self.rest))

    def finish(self) -> bool:
        """The step now (the live arrays predicted in place), from the worker's result where
        its filters' inputs did not change; False if nothing was started (nothing done)."""
        job = self._job
        if job is None:
            return False
        self._job = None
        n = self._started
        X, P, slot, vel, face, lead = self.live
        if n < self.m:  # the rest here, while the worker finishes
            self.kernel(X[n:], P[n:], self.Q, slot[n:], vel[n:], face[n:], lead[n:],
                        *self.rest)
            self.here += self.m - n
        early = not job.running()
        job.wait()
        self.ahead = min(self.m, n + self.STEP) if early else max(self.least, n - self.STEP)
        changed = self.changed[:n]
        changed[:] = False
        for now, then in zip(self._now, self._then, strict=True):
            rows_differ(now[:n], then[:n], changed)
        oX, oP = self.out
        redo = np.flatnonzero(changed)
        if len(redo):  # (their inputs now, taken before the worker's rows are copied over)
            Xr, Pr = X[redo], P[redo]
            self.kernel(Xr, Pr, self.Q, slot[redo], vel[redo], face[redo], lead[redo],
                        *self.rest)
            oX[redo], oP[redo] = Xr, Pr
        np.copyto(X[:n], oX[:n])
        np.copyto(P[:n], oP[:n])
        self.redone += len(redo)
        self.reused += n - len(redo)
        return True


class PaperEstimates:
    """Every paper agent's ``estimates`` in one go (``Behaviour.batch_estimates``): each bank
    predicted to ``t`` as ``estimates`` does it, then the positions and the covariances'
    upper triangles of all the filters gathered at once, from one pair of arrays of which the
    banks are consecutive views (the closed-loop prediction's; else the banks are bound to a
    pair made here, ``EstimatorBank.bind``): two numpy calls at each output period for the
    whole fleet instead of two an agent (at three agents the calls' overhead, not the copying,
    was the cost).

    Parameters
    ----------
    agents : list of PaperAgent
        Set up (``setup``), in agent order.
    """

    def __init__(self, agents: list[PaperAgent]) -> None:
        self.banks = [a.bank for a in agents]
        self.subjects = [list(b.subjects) for b in self.banks]
        self._filled = banks = [b for b in self.banks if b.subjects]
        self._shared = _consecutive_views([b.X for b in banks], [b.P for b in banks])
        if (self._shared is None and banks
                and len({(b.X.shape[1:], b.P.shape[1:]) for b in banks}) == 1):
            # banks of their own (constant velocity, a plug-in model): one pair of arrays
            # for all from now on (their predictions and updates work in place, on the views)
            self._shared = EstimatorBank.bind_together(banks)
        # closed-loop banks are stepped by their predictor, not to the time asked
        self._predicts = any(b.motion_model != "closed_loop" for b in banks)
        # constant-velocity banks alike (the same step and noise: predict_together's shortcut)
        self._alike = bool(banks) and EstimatorBank.alike(banks)
        if self._shared is not None:
            # the covariances' upper triangles as flat indices into each filter's matrix
            d = self._shared[1].shape[1]
            self._cov6_flat = _COV6_ROWS * d + _COV6_COLS

    def __call__(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        if self._shared is not None:
            X, P = self._predicted(t)
            # (``take`` of the flattened matrices: the same values as P[:, rows, cols], in
            # half the time)
            return X[:, :3, 0].copy(), P.reshape(len(P), -1).take(self._cov6_flat, 1)
        for bank in self.banks:
            bank.predict_to(t)
        return (np.concatenate([b.X[:, :3, 0] for b in self.banks]),
                np.concatenate([b.P[:, _COV6_ROWS, _COV6_COLS] for b in self.banks]))

    def stacked(self, t: float, x: NDArray[np.float64], rows: NDArray[np.intp]
                ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """What ``self(t)`` returns and the subjects' true positions ``x[rows, :3]`` (the
        vehicles' states ``x`` (n, 12), ``rows`` the subject of each row), gathered in one
        compiled call (``compiled.gather_estimates``: the fleet's record; in a whole run each
        numpy call costs several times what it does alone, docs/performance.md, ninth pass)."""
        if self._shared is None:
            positions, cov6 = self(t)
            return positions, cov6, x[:, :3].take(rows, 0)
        X, P = self._predicted(t)
        m = len(X)
        positions, cov6, truths = np.empty((m, 3)), np.empty((m, 6)), np.empty((m, 3))
        gather_estimates(X, P, x, rows, positions, cov6, truths)
        return positions, cov6, truths

    def pending(self, t: float) -> tuple[Any, ...] | None:
        """What ``stacked`` at ``t`` still has to predict, for a caller that makes the
        prediction in its own compiled call (``recorder.Recorder.record_batch``): ``(X, P, F,
        Q, predict)``, the shared arrays and, if ``predict``, the constant-velocity
        transition and noise every filter is to be predicted with (the banks' step counts
        already moved to ``t``: the prediction ``predict_together`` would make in one call);
        banks predicted otherwise are predicted here, then ``predict`` is False. None: no
        shared arrays (``stacked`` gathers them itself)."""
        shared = self._shared
        if shared is None:
            return None
        X, P = shared
        if self._predicts:
            banks = self._filled
            if self._alike and EstimatorBank.level(banks):
                fq = EstimatorBank.advance_rows(banks, t)  # (_predict_rows, without its call)
                if fq is not None:
                    return X, P, fq[0], fq[1], True
            else:
                EstimatorBank.predict_together(banks, t, X, P, alike=self._alike)
        return X, P, _NO_FQ, _NO_FQ, False

    def _predicted(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The shared arrays, each bank predicted to t as ``estimates`` does it (neighbours
        at the same step in one call)."""
        X, P = self._shared  # type: ignore[misc]
        if self._predicts:
            EstimatorBank.predict_together(self._filled, t, X, P, alike=self._alike)
        return X, P


def _consecutive_views(xs: list[NDArray[np.float64]], ps: list[NDArray[np.float64]]
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """The arrays ``(X, P)`` of which ``xs`` and ``ps`` are consecutive row ranges, in order,
    covering them whole; None if they are not."""
    out = []
    for views in (xs, ps):
        bases = [v.base for v in views if len(v)]
        base = bases[0] if bases else None
        if base is None or any(b is not base for b in bases):
            return None
        row, at = base.strides[0], base.ctypes.data
        for v in views:
            if len(v) and (v.ctypes.data != at or v.strides != base.strides
                           or v.shape[1:] != base.shape[1:]):
                return None
            at += len(v) * row
        if at != base.ctypes.data + len(base) * row:
            return None
        out.append(base)
    return out[0], out[1]
