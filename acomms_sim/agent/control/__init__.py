"""The vehicle's low-level autopilot: the paper's LQR (section III-A, eqs. 14-17).

- ``lqr``: the design model, ``LQRWeights``, ``design_lqr``, the control law ``lqr_thrust``
  with its trim feed-forward, set-point helpers;
- ``autopilot``: ``autopilot_step`` (one control period: law, thruster curve, dynamics) and
  ``simulate`` (repeat it for a fixed reference).

No SimPy: the agent processes call ``autopilot_step`` at ``control.rate_hz``.
"""

from __future__ import annotations

from acomms_sim.agent.control.autopilot import (
    DEFAULT_RATE_HZ,
    SimulationResult,
    autopilot_step,
    simulate,
)
from acomms_sim.agent.control.lqr import (
    DEFAULT_Q_DIAG,
    DEFAULT_R_DIAG,
    LQRGains,
    LQRWeights,
    design_lqr,
    heading_deg_to_yaw,
    linearise,
    lqr_thrust,
    setpoint,
    tracking_error,
    trim_thrust,
    wrap_angle,
)

__all__ = [
    "DEFAULT_Q_DIAG",
    "DEFAULT_RATE_HZ",
    "DEFAULT_R_DIAG",
    "LQRGains",
    "LQRWeights",
    "SimulationResult",
    "autopilot_step",
    "design_lqr",
    "heading_deg_to_yaw",
    "linearise",
    "lqr_thrust",
    "setpoint",
    "simulate",
    "tracking_error",
    "trim_thrust",
    "wrap_angle",
]
