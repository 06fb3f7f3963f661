"""Estimation: the bank of per-agent EKFs, their motion and measurement models."""

from acomms_sim.agent.estimation.bank import EstimatorBank, nees
from acomms_sim.agent.estimation.motion import constant_velocity_FQ

__all__ = ["EstimatorBank", "constant_velocity_FQ", "nees"]
