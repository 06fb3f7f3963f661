"""Loss models per directed link (one module each) and the authored dropout schedule."""

from acomms_sim.link.loss.base import CompositeLoss, LossModel, NoLoss, Verdict
from acomms_sim.link.loss.bernoulli import BernoulliLoss
from acomms_sim.link.loss.gilbert_elliott import GilbertElliottLoss, from_mean_loss, long_run_loss
from acomms_sim.link.loss.range import RangeLoss
from acomms_sim.link.loss.schedule import DropoutSchedule, DropoutWindow
from acomms_sim.link.loss.snr import LinkBudget, SnrLoss

__all__ = [
    "BernoulliLoss",
    "CompositeLoss",
    "DropoutSchedule",
    "DropoutWindow",
    "GilbertElliottLoss",
    "LinkBudget",
    "LossModel",
    "NoLoss",
    "RangeLoss",
    "SnrLoss",
    "Verdict",
    "from_mean_loss",
    "long_run_loss",
]
