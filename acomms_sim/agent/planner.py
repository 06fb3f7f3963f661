"""The set-points: what each vehicle's autopilot tracks, as its behaviour commanded it.

Lives here: ``moving_setpoint`` (a set-point moving with a velocity, facing a moving point,
its velocity fed forward in body axes) and ``Planner``, which holds every vehicle's last
command (position and the time it was given, velocity, the point faced or a fixed yaw) and
turns them, once per control period and for all vehicles in one call, into the autopilot's
references (n, 12) (the thrust that holds their velocities against drag, ``ff_thrust``, the
plant's compiled step computes itself). Not here: what
the commands are (the behaviours: ``acomms_sim.agent.behaviour``), the autopilot and dynamics
(``plant.py``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from acomms_sim.agent.control.autopilot import feedforward_thrust, force_to_thrust
from acomms_sim.agent.dynamics.params import VehicleParams


def moving_setpoint(ref: NDArray[np.float64], slot: NDArray[np.float64],
                    vel: NDArray[np.float64], face: NDArray[np.float64],
                    lead: float | NDArray[np.float64],
                    psi: NDArray[np.float64]) -> NDArray[np.float64]:
    """Write set-points moving with the target into ``ref`` (n, 12) and return it: the
    slot and the point faced carried ``lead`` s (a number, or one per row, shape (n, 1)) along
    the target's velocity ``vel`` (world), the yaw facing that point, and ``vel`` fed forward
    in the body axes of yaw ``psi``."""
    pos = slot + vel * lead
    ref[:, :3] = pos
    ahead = face + vel * lead
    ref[:, 5] = np.arctan2(ahead[:, 1] - pos[:, 1], ahead[:, 0] - pos[:, 0])
    c, s = np.cos(psi), np.sin(psi)
    ref[:, 6] = c * vel[:, 0] + s * vel[:, 1]
    ref[:, 7] = -s * vel[:, 0] + c * vel[:, 1]
    ref[:, 8] = vel[:, 2]
    return ref


class Planner:
    """Every vehicle's set-point.

    Parameters
    ----------
    x0 : ndarray, shape (n, 12)
        The start states: each vehicle holds its start until commanded.
    face0 : ndarray, shape (n, 3)
        The point each vehicle faces until commanded (the target's start).
    params : VehicleParams
        For the drag feed-forward.
    """

    def __init__(self, x0: NDArray[np.float64], face0: NDArray[np.float64],
                 params: VehicleParams) -> None:
        n = len(x0)
        self.params = params
        self.force_map = force_to_thrust(params)
        # ref, slot, vel, face, t0 and lead as views of one array (``packed``), which the
        # fleet's control period hands its compiled call as one argument (each array
        # argument of a numba call costs its own unboxing)
        self.packed = np.zeros(23 * n)
        """``ref``, ``slot``, ``vel``, ``face``, ``t0`` and ``lead``, flattened one after
        the other (``compiled.track_and_advance``); each is a view of it, written in place."""
        views = np.split(self.packed, np.cumsum([12 * n, 3 * n, 3 * n, 3 * n, n]))
        self.ref = views[0].reshape((n, 12))
        """The references (n, 12) the autopilots track now."""
        self.ref[...] = x0
        self.slot = views[1].reshape((n, 3))
        self.slot[...] = self.ref[:, :3]
        self.vel = views[2].reshape((n, 3))
        self.face = views[3].reshape((n, 3))
        self.face[...] = face0
        self.yaw = np.full(n, np.nan)  # a fixed yaw (NaN: face ``face``)
        self.fixed_yaw = False
        """Whether any vehicle holds a fixed yaw (``update_at`` then sets it after the
        references: ``plant.Plant.track_and_advance`` leaves such a period to the two calls).
        Read it, do not set it (``command`` does). Plain attributes, this and ``lead``, not
        properties: the fleet reads both every control period."""
        self.t0 = views[4].reshape((n, 1))  # when each set-point was commanded
        self.lead = views[5]
        """How long each set-point has moved at the last update (n,), s (written in place)."""
        # compiled (imported here: numba takes a moment to import, which importing the
        # agent package should not pay)
        from acomms_sim.agent.control.compiled import moving_setpoints, planner_references

        self._moving_setpoints, self._references = moving_setpoints, planner_references

    def command(self, i: int, position: NDArray[np.float64], velocity: NDArray[np.float64],
                face: NDArray[np.float64] | None, yaw: float | None, t0: float) -> None:
        """Vehicle ``i``'s new set-point: ``position`` at ``t0``, moving with ``velocity``,
        facing ``face`` (moving with it too) or holding ``yaw``."""
        self.slot[i] = position
        self.vel[i] = velocity
        if face is not None:
            self.face[i] = face
            self.yaw[i] = np.nan
        else:
            self.face[i] = position
            self.yaw[i] = np.nan if yaw is None else yaw
        self.t0[i, 0] = t0
        if self.fixed_yaw or not math.isnan(self.yaw[i]):  # (else none holds a yaw still)
            self.fixed_yaw = bool((~np.isnan(self.yaw)).any())

    def update(self, t: float, psi: NDArray[np.float64]) -> None:
        """The references at ``t`` (yaw ``psi`` (n,) of the vehicles now, for the body-axes
        feed-forward)."""
        # moving_setpoint's arithmetic compiled, bit for bit (tests/agent/test_compiled.py)
        lead = np.subtract(t, self.t0[:, 0], out=self.lead)  # (in place: no new array)
        self._moving_setpoints(self.ref, self.slot, self.vel, self.face, lead, psi)
        if self.fixed_yaw:
            self._hold_yaws()

    def update_at(self, t: float, x: NDArray[np.float64]) -> None:
        """``update(t, x[:, 5])`` for the vehicles' states ``x`` (n, 12), in one compiled call
        (the same arithmetic: the same bits; what the fleet calls every control period)."""
        self._references(self.ref, self.slot, self.vel, self.face, t, self.t0, self.lead, x)
        if self.fixed_yaw:
            self._hold_yaws()

    def _hold_yaws(self) -> None:
        fixed = ~np.isnan(self.yaw)
        self.ref[fixed, 5] = self.yaw[fixed]

    @property
    def ff_thrust(self) -> NDArray[np.float64]:
        """The thrust (n, 8) that holds the references' velocities against drag (the plant's
        compiled step computes the same itself)."""
        return feedforward_thrust(self.ref, self.params, self.force_map)
