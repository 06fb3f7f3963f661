"""Gilbert-Elliott burst loss: a two-state Markov chain stepped once per packet on the link.

Parameterisation of Hasslinger & Hohlfeld, "The Gilbert-Elliott model for packet loss in real
time services on the Internet", MMB 2008 (also Linux netem's ``loss gemodel p r 1-h 1-k``):
``p = P(G->B)``, ``r = P(B->G)``, ``k = P(delivered | G)``, ``h = P(delivered | B)``. Here the
loss probabilities are given directly: ``loss_good = 1 - k``, ``loss_bad = 1 - h``.

Stationary state probabilities ``pi_G = r/(p+r)``, ``pi_B = p/(p+r)``; long-run loss rate
``(1-k) r/(p+r) + (1-h) p/(p+r)``; the mean sojourn in B (the mean burst, for h = 0) is
``1/r`` packets.

From a mean loss rate ``PLR`` and a mean burst length ``L`` (with k = 1, h = 0):
``r = 1/L``, ``p = r PLR / (1 - PLR)`` (see ``from_mean_loss``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from acomms_sim.link.loss.base import NO_LOSS, Verdict

_LOST = Verdict("burst_loss")


def from_mean_loss(mean_loss: float, mean_burst: float) -> tuple[float, float]:
    """``(p_gb, p_bg)`` giving long-run loss ``mean_loss`` in bursts of ``mean_burst`` packets.

    Examples
    --------
    >>> p, r = from_mean_loss(0.2, 3.0)
    >>> round(p, 4), round(r, 4)
    (0.0833, 0.3333)
    """
    r = 1.0 / mean_burst
    return r * mean_loss / (1.0 - mean_loss), r


def long_run_loss(p_gb: float, p_bg: float, loss_good: float, loss_bad: float) -> float:
    """The stationary loss rate of the chain."""
    return (loss_good * p_bg + loss_bad * p_gb) / (p_gb + p_bg)


@dataclass
class GilbertElliottLoss:
    """Burst loss on one directed link.

    Parameters
    ----------
    p_gb, p_bg : float
        Per-packet transition probabilities good->bad and bad->good.
    loss_good, loss_bad : float
        Loss probability in each state.
    rng : numpy.random.Generator
        This link's stream; the initial state is drawn from the stationary distribution.
    """

    p_gb: float
    p_bg: float
    loss_good: float
    loss_bad: float
    rng: np.random.Generator
    bad: bool = field(init=False)

    def __post_init__(self) -> None:
        total = self.p_gb + self.p_bg
        self.bad = bool(total > 0 and self.rng.random() < self.p_gb / total)

    def evaluate(self, dist_m: float) -> Verdict:
        # One uniform for the loss draw in the current state, one for the transition.
        u_loss, u_step = self.rng.random(2)
        lost = u_loss < (self.loss_bad if self.bad else self.loss_good)
        self.bad = (u_step >= self.p_bg) if self.bad else (u_step < self.p_gb)
        return _LOST if lost else NO_LOSS
