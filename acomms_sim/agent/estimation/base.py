"""The contract of an estimator's motion model, and the constant-velocity model written to it.

Lives here: ``MotionModel`` (the Protocol a plug-in named in ``estimation.motion_model`` keeps:
``MODULE:ATTR`` or an entry point in the group ``acomms_sim.motion_models``) and
``ConstantVelocity``, the built-in constant-velocity model (``motion.py``) in that form. Not
here: the bank that runs the filters (``bank.py``), the closed-loop model (``closed_loop.py``:
it steers each estimate to the slot its observer planned, so it needs the observer's plan and
is built into the bank and the paper agent rather than written to this contract).

The bank (``EstimatorBank``) holds one filter per other agent, their states ``X`` (m, dim_x, 1)
and covariances ``P`` (m, dim_x, dim_x) in two arrays, and asks the model:

- ``initial(start_state)``: the state and covariance of a filter started at a vehicle's planned
  start (its 12-state vector: position, attitude, body velocities and rates, at rest);
- ``predict(X, P, dt_s)``: one prediction step of every filter at once, in place (called once
  per estimator step, ``estimation.predict_step_s``, elapsed);
- ``delayed_position(x, delay_s)``: the position a message stamped ``delay_s`` s before the
  filter's time reports, and its Jacobian, for the update. The bank adds the measurement noise
  (the sender's navigation error, the payload noise, the quantisation) and, as for the built-in
  models, the variance a white-noise acceleration of ``estimation.process_noise`` gathers over
  the delay (``q delay^3 / 3`` per axis).

The first three entries of the state are the position (m), which the bank records as the
estimate.
"""

from __future__ import annotations

from typing import ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from acomms_sim.agent.estimation.motion import (
    constant_velocity_FQ,
    delayed_position_H,
    delayed_position_h,
)

__all__ = ["ConstantVelocity", "MotionModel"]


@runtime_checkable
class MotionModel(Protocol):
    """What ``estimation.motion_model: NAME`` may name besides the built-ins.

    Attributes
    ----------
    Params : type of pydantic.BaseModel
        The model's parameters; the scenario names the model only, so its defaults apply
        (subclass to change them).
    dim_x : int
        The state's dimension; ``x[:3]`` is the position (m).

    Notes
    -----
    Built once per observing agent as ``cls(params)``. Methods as in the module docstring;
    they must not draw random numbers (the bank is deterministic given its inputs).
    """

    Params: ClassVar[type[BaseModel]]
    dim_x: int

    def initial(self, start_state: NDArray[np.float64]) -> tuple[NDArray[np.float64],
                                                                 NDArray[np.float64]]:
        """``(x0 (dim_x,), P0 (dim_x, dim_x))`` of a filter started at ``start_state`` (12,)."""
        ...

    def predict(self, X: NDArray[np.float64], P: NDArray[np.float64], dt_s: float) -> None:
        """Predict every filter (``X`` (m, dim_x, 1), ``P`` (m, dim_x, dim_x)) by ``dt_s``, in
        place."""
        ...

    def delayed_position(self, x: NDArray[np.float64], delay_s: float
                         ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The position (3,) that a message stamped ``delay_s`` s before state ``x`` (dim_x,)
        was taken reports, and its Jacobian (3, dim_x)."""
        ...


class ConstantVelocity:
    """The constant-velocity model (``motion.py``; Bar-Shalom, Li & Kirubarajan 2001, 6.2.2)
    written to ``MotionModel``: state ``[p, v]`` (6,), white-noise acceleration of spectral
    density ``process_noise``, the delayed position retrodicted along the velocity."""

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid", frozen=True)
        process_noise: float = Field(0.05, gt=0, description="m^2/s^3")
        initial_pos_var: float = Field(0.25, gt=0, description="m^2")
        initial_vel_var: float = Field(0.04, gt=0, description="(m/s)^2")

    dim_x = 6

    def __init__(self, params: Params | None = None) -> None:
        self.params = params if params is not None else self.Params()
        self._fq: dict[float, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}

    def initial(self, start_state: NDArray[np.float64]) -> tuple[NDArray[np.float64],
                                                                 NDArray[np.float64]]:
        p = self.params
        x0 = np.zeros(6)
        x0[:3] = start_state[:3]
        return x0, np.diag([p.initial_pos_var] * 3 + [p.initial_vel_var] * 3)

    def predict(self, X: NDArray[np.float64], P: NDArray[np.float64], dt_s: float) -> None:
        fq = self._fq.get(dt_s)
        if fq is None:
            fq = self._fq[dt_s] = constant_velocity_FQ(dt_s, self.params.process_noise)
        F, Q = fq
        X[...] = F @ X
        P[...] = F @ P @ F.T + Q

    def delayed_position(self, x: NDArray[np.float64], delay_s: float
                         ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return delayed_position_h(x, delay_s), delayed_position_H(delay_s)
