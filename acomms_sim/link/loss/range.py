"""Range cut-off: receptions beyond ``max_range`` are lost (cause range), nearer ones survive.

The protocol-model abstraction of UnetStack's ``ProtocolChannelModel`` (communication range
Rc) and MOOS uFldNodeComms ``comms_range``, but in 3-D: depth counts.
"""

from __future__ import annotations

from dataclasses import dataclass

from acomms_sim.link.loss.base import NO_LOSS, Verdict

_LOST = Verdict("range")


@dataclass
class RangeLoss:
    """Lose every reception over a distance greater than ``max_range`` (m)."""

    max_range: float

    def evaluate(self, dist_m: float) -> Verdict:
        return _LOST if dist_m > self.max_range else NO_LOSS
