"""Independent random loss: each reception is lost with probability ``p`` (cause random_loss).

The memoryless baseline of every network simulator (e.g. DESERT's uwphysical drop
probability, MOOS uFldNodeComms ``drop_percentage``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acomms_sim.link.loss.base import NO_LOSS, Verdict

_LOST = Verdict("random_loss")


@dataclass
class BernoulliLoss:
    """Lose each reception independently with probability ``p``.

    Parameters
    ----------
    p : float
        Loss probability in [0, 1].
    rng : numpy.random.Generator
        This link's stream.
    """

    p: float
    rng: np.random.Generator

    def evaluate(self, dist_m: float) -> Verdict:
        return _LOST if self.rng.random() < self.p else NO_LOSS
