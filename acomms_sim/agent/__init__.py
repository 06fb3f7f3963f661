"""One AUV: its dynamics, autopilot, estimation and formation logic, as swappable parts.

Subpackages:

- ``dynamics``: the rigid-body model of the paper's vehicle (parameters, thrusters, the
  right-hand side, the batched RK4 integrator), pure functions of arrays;
- ``control``: the LQR autopilot (gain design, control law, the control-period loop);
- ``estimation``, ``formation``: the EKF bank and the formation scoring.

``vehicle_info`` says what the vehicle model implies (top speeds, poles, the step response).
Nothing in this package imports ``acomms_sim.scenario``, ``trace.sinks``, ``analysis`` or
``cli``, and nothing here runs SimPy: the agent processes drive these functions. This file
imports nothing, so importing one part does not import the others.
"""

from __future__ import annotations

__all__: list[str] = []
