"""The contract of a loss model on one directed link, and how several combine.

Lives here: the ``LossModel`` protocol, ``Verdict`` and ``CompositeLoss``. Not here: the
models (one module each beside this file) or the dropout schedule (``schedule.py``), which is
authored time windows rather than a model of the water.

A loss model is asked once for every reception on its link, in transmit order, so a stateful
model (Gilbert-Elliott) steps once per packet and its random stream is consumed the same way
whatever else happens to the packet. It answers with a cause (or ``None``) and, if it knows
it, the SNR. Causes come in two kinds, which matters for collisions: a *physical* loss
(``range``, ``snr``) means the signal is too weak to be detected at all, so it interferes with
nothing; a *corruption* (``random_loss``, ``burst_loss``) arrives with full energy and still
collides with what overlaps it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

PHYSICAL_CAUSES = frozenset({"range", "snr"})


@dataclass(frozen=True, slots=True)
class Verdict:
    """A loss model's answer for one reception."""

    cause: str | None = None
    snr_db: float | None = None


NO_LOSS = Verdict()


class LossModel(Protocol):
    """Decides the fate of each reception on one directed link from its distance."""

    def evaluate(self, dist_m: float) -> Verdict:
        """The verdict for a reception over ``dist_m`` metres (draws from the model's stream)."""
        ...


@dataclass
class NoLoss:
    """Every reception survives (``loss: {kind: none}``)."""

    def evaluate(self, dist_m: float) -> Verdict:
        return NO_LOSS


@dataclass
class CompositeLoss:
    """Several models on one link (``loss: [...]``): every model is asked, the first physical
    cause wins over the first corruption, and the first SNR reported is kept."""

    models: tuple[LossModel, ...]

    def evaluate(self, dist_m: float) -> Verdict:
        verdicts = [m.evaluate(dist_m) for m in self.models]
        snr = next((v.snr_db for v in verdicts if v.snr_db is not None), None)
        causes = [v.cause for v in verdicts if v.cause is not None]
        cause = next((c for c in causes if c in PHYSICAL_CAUSES), causes[0] if causes else None)
        return Verdict(cause, snr)
