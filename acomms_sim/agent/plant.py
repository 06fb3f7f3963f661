"""The plant: every vehicle's true state, advanced by its autopilot in one batched call.

Lives here: ``Plant``, the true states of all vehicles as one array (n, 12) and the control
period's step: the LQR autopilot acting on each vehicle's *navigated* state (true attitude and
velocities, position with its navigation error) toward its set-point, plus the drag
feed-forward (``L^+ D(nu_ref) nu_ref``), or the thrust a behaviour commanded directly; the T200
curve; the dynamics (RK4) with that thrust held over the period. One call for all vehicles
per control period (compiled: ``control/compiled.py``). Not here: where the set-points come
from (``planner.py``), the navigation error (``navigation.py``), the models themselves
(``control/``, ``dynamics/``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from acomms_sim.agent.control.autopilot import (
    autopilot_step,
    autopilot_thrust,
    feedforward_thrust,
)
from acomms_sim.agent.control.lqr import LQRGains
from acomms_sim.agent.dynamics.integrators import advance
from acomms_sim.agent.dynamics.params import VehicleParams
from acomms_sim.agent.dynamics.thrusters import delivered_thrust

if TYPE_CHECKING:
    from acomms_sim.agent.planner import Planner


class Plant:
    """The vehicles' true states and their autopilots.

    Parameters
    ----------
    x0 : ndarray, shape (n, 12)
        The true states at the start.
    params : VehicleParams
    gains : LQRGains
    substeps : int or None
        RK4 steps per control period (None: chosen from the state, see ``auto_substeps``).
    """

    def __init__(self, x0: NDArray[np.float64], params: VehicleParams, gains: LQRGains,
                 substeps: int | None = None) -> None:
        self.x = np.array(x0, dtype=np.float64, order="C")
        self.params, self.gains, self.substeps = params, gains, substeps
        n = len(self.x)
        self.direct = np.zeros(n, dtype=bool)
        """Vehicles whose thrust a behaviour commands directly (the autopilot is bypassed)."""
        self.direct_thrust = np.zeros((n, params.allocation.shape[1]))
        self._any_direct = False
        self._positions: list[tuple[float, float, float]] = []
        self._positions_of: NDArray[np.float64] | None = None  # the x they are of
        self._kernel: tuple[Any, tuple[Any, ...], NDArray[np.float64],
                            NDArray[np.float64]] | None = None
        if params.deadband_compensation and (gains.params is params or gains.params == params):
            # load the compiled kernels now (from numba's cache; on a machine's first run,
            # compile them), while the world is built, not inside the timed run
            from acomms_sim.agent.control import compiled

            law = compiled.law_constants(gains, params)
            compiled.warm_up(law)
            # what autopilot_step passes the kernel, bound once (the thrust it also returns
            # is not kept: one buffer; the placeholder for a feed-forward it computes itself)
            self._kernel = (compiled.advance_plant, compiled.kernel_args(law),
                            np.empty((n, params.allocation.shape[1])), compiled._NO_FF)
            self._tracking = compiled.track_and_advance
            self._packed = compiled.packed_law(law)

    def position(self, i: int) -> tuple[float, float, float]:
        """Vehicle ``i``'s true position (m)."""
        return self.positions()[i]

    def positions(self) -> list[tuple[float, float, float]]:
        """Every vehicle's true position (m), a tuple each, in vehicle order: made once for
        the states of this step (``step`` makes ``x`` a new array; a change to ``x`` in place
        is not seen until then). A transmission asks for every receiver's position at once."""
        x = self.x
        if self._positions_of is not x:
            self._positions = [(a, b, c) for a, b, c in x[:, :3].tolist()]
            self._positions_of = x
        return self._positions

    def speed(self, i: int) -> float:
        """Vehicle ``i``'s true speed through the water (m/s: the norm of u, v, w)."""
        u, v, w = self.x[i, 6:9]
        return math.sqrt(float(u * u + v * v + w * w))

    def command_thrust(self, i: int, thrust_N: NDArray[np.float64]) -> None:
        """Thrust vehicle ``i`` directly (N per thruster) until ``release(i)``."""
        self.direct_thrust[i] = thrust_N
        self.direct[i] = True
        self._any_direct = True

    def release(self, i: int) -> None:
        """Give vehicle ``i`` back to its autopilot."""
        if self._any_direct:  # (else none is thrust directly: nothing to give back)
            self.direct[i] = False
            self._any_direct = bool(self.direct.any())

    def track_and_advance(self, planner: Planner, nav_err: NDArray[np.float64], t: float,
                          dt: float) -> NDArray[np.float64] | None:
        """``planner.update_at(t, x)`` and then ``step(nav_err, planner.ref, None, dt)`` in one
        compiled call (the fleet's control period: the same arithmetic, so the same bits),
        except that the state after the step is returned, not yet taken: the caller sets
        ``x`` to it once it has read the states before (the fleet's record). None, and
        nothing done, unless the autopilot drives every vehicle and none holds a fixed yaw
        (then make the two calls)."""
        if self._kernel is None or self._any_direct or planner.fixed_yaw:
            return None
        x = self.x
        x_next = np.empty(x.shape)  # (x is C-ordered float64: empty_like's work, in half)
        floats, ints = self._packed
        self._tracking(x, planner.packed, t, nav_err, float(dt),
                       0 if self.substeps is None else int(self.substeps), True, x_next,
                       floats, ints)
        return x_next

    def step(self, nav_err: NDArray[np.float64], ref: NDArray[np.float64],
             ff_thrust: NDArray[np.float64] | None, dt: float) -> None:
        """Advance every vehicle by one control period ``dt``: the autopilot sees the
        navigated state (``x`` with ``nav_err`` (n, 3) on the positions) and tracks ``ref``
        (n, 12) with the feed-forward ``ff_thrust`` (n, 8; None: the drag feed-forward of
        ``ref``'s velocities, ``autopilot.feedforward_thrust``, computed in the step)."""
        p = self.params
        if self._kernel is not None and not self._any_direct:
            # autopilot_step's compiled call (the same arguments, so the same bits), without
            # its checks: the fleet's arrays are the kernel's types
            kernel, args, thrust, no_ff = self._kernel
            x_next = np.empty(self.x.shape)
            kernel(self.x, ref, no_ff if ff_thrust is None else ff_thrust,
                   ff_thrust is not None, nav_err, True, float(dt),
                   0 if self.substeps is None else int(self.substeps), True, x_next, thrust,
                   *args)
            self.x = x_next
            return
        if ff_thrust is None:
            ff_thrust = feedforward_thrust(ref, p)
        if not self.direct.any():
            # the autopilot (LQR plus the drag feed-forward of the moving set-point) acts on
            # the navigated state; the plant integrates the thrust it delivers (one compiled
            # call for all vehicles, the navigation error the offset their autopilots see)
            self.x, _ = autopilot_step(self.x, ref, self.gains, p, dt, self.substeps,
                                       feedforward=ff_thrust, position_offset=nav_err)
            return
        # some thrusters are commanded directly, through the same thruster curve
        nav_state = self.x.copy()
        nav_state[:, :3] += nav_err
        thrust = autopilot_thrust(nav_state, ref, self.gains, p, ff_thrust)
        thrust[self.direct] = delivered_thrust(self.direct_thrust[self.direct],
                                               p.thruster_curve, p.deadband_compensation)
        x_next = advance(nav_state, thrust, dt, self.substeps, p)
        x_next[:, :3] -= nav_err  # the controller saw the navigated state
        self.x = x_next
