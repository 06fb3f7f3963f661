"""The vehicle's low-level autopilot: the paper's LQR (section III-A, eqs. 14-17).

- ``lqr``: the design model, ``LQRWeights``, ``design_lqr``, the control law ``lqr_thrust``
  with its trim feed-forward, set-point helpers;
- ``autopilot``: the one autopilot law, ``autopilot_thrust`` (LQR plus the drag feed-forward
  ``feedforward_thrust``, through the thruster curve) and ``autopilot_step`` (one control
  period: that law, held while the dynamics integrate), and ``simulate`` (repeat it for a
  fixed reference).

No SimPy: the plant calls ``autopilot_step`` at ``control.rate_hz``, and the closed-loop
estimator calls it to predict the other vehicles.
"""

from __future__ import annotations

from acomms_sim.agent.control.autopilot import (
    DEFAULT_RATE_HZ,
    SimulationResult,
    autopilot_step,
    autopilot_thrust,
    feedforward_thrust,
    force_to_thrust,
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
    "autopilot_thrust",
    "design_lqr",
    "feedforward_thrust",
    "force_to_thrust",
    "heading_deg_to_yaw",
    "linearise",
    "lqr_thrust",
    "setpoint",
    "simulate",
    "tracking_error",
    "trim_thrust",
    "wrap_angle",
]
