"""The vehicle's equations of motion, batched over agents, with no SimPy inside.

- ``params``: ``VehicleParams`` (the paper's numbers) and the allocation matrix L;
- ``thrusters``: the Blue Robotics T200 16 V curve and what a thruster delivers;
- ``rigid_body``: the state layout, J(eta), C(nu), D(nu), restoring forces, ``rhs``;
- ``integrators``: batched fixed-step RK4 and ``advance`` (one control period).

See ``docs/vehicle-model.md`` for every equation and its source.
"""

from __future__ import annotations

from acomms_sim.agent.dynamics.integrators import advance, auto_substeps, body_forces, rk4_step
from acomms_sim.agent.dynamics.params import PAPER_ALLOCATION, VehicleParams
from acomms_sim.agent.dynamics.rigid_body import (
    STATE_NAMES,
    kinematics_matrix,
    restoring_forces,
    rhs,
    rotation_matrix,
)
from acomms_sim.agent.dynamics.thrusters import (
    ThrusterCurve,
    delivered_thrust,
    load_t200_curve,
    pwm_to_thrust,
    thrust_to_pwm,
)

__all__ = [
    "PAPER_ALLOCATION",
    "STATE_NAMES",
    "ThrusterCurve",
    "VehicleParams",
    "advance",
    "auto_substeps",
    "body_forces",
    "delivered_thrust",
    "kinematics_matrix",
    "load_t200_curve",
    "pwm_to_thrust",
    "restoring_forces",
    "rhs",
    "rk4_step",
    "rotation_matrix",
    "thrust_to_pwm",
]
