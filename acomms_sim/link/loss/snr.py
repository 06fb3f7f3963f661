"""SNR-based loss: the passive sonar equation and a packet-error curve.

``SNR = SL - TL(d, f) - (NL(f) + 10 log10 B)`` with TL the Thorp path loss with spreading k
(``propagation/thorp.py``) and NL the Wenz ambient noise PSD (``propagation/noise.py``), as in
Stojanovic (2007) and ns-3's UanPhyGen. The reception is lost (cause snr) when the SNR is below
``threshold_db`` (a step PER, ns-3 ``UanPhyPerGenDefault``, default 8 dB), or with the
probability a PER curve gives (piecewise linear in dB between the given points, constant
beyond them).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from acomms_sim.link.loss.base import Verdict
from acomms_sim.link.propagation.noise import wenz_noise_psd_db
from acomms_sim.link.propagation.thorp import thorp_path_loss_db


@dataclass(frozen=True)
class LinkBudget:
    """The sonar-equation terms of one modem type.

    Parameters
    ----------
    source_level_db : float
        dB re uPa @ 1 m.
    frequency_khz, bandwidth_khz : float
        Carrier and band.
    spreading : float
        Spreading exponent k.
    shipping : float
        Shipping activity in [0, 1].
    wind_mps : float
        Wind speed (m/s).
    path_loss_db, noise_psd_db : callable
        The models chosen by ``comms.phy.path_loss`` and ``comms.phy.noise``.
    """

    source_level_db: float = 180.0
    frequency_khz: float = 25.0
    bandwidth_khz: float = 5.0
    spreading: float = 1.5
    shipping: float = 0.5
    wind_mps: float = 5.0
    path_loss_db: Callable[[float, float, float], float] = thorp_path_loss_db
    """``(distance_m, frequency_khz, spreading) -> dB``."""
    noise_psd_db: Callable[[float, float, float], float] = wenz_noise_psd_db
    """``(frequency_khz, shipping, wind_mps) -> dB re uPa^2/Hz``."""

    @property
    def noise_db(self) -> float:
        """In-band noise level (dB re uPa^2): ``N(f) + 10 log10(B)``."""
        return self.noise_psd_db(self.frequency_khz, self.shipping, self.wind_mps) + (
            10.0 * math.log10(self.bandwidth_khz * 1000.0))

    def received_level_db(self, dist_m: float) -> float:
        """SL - TL at ``dist_m`` (dB re uPa)."""
        return self.source_level_db - self.path_loss_db(dist_m, self.frequency_khz,
                                                        self.spreading)

    def snr_db(self, dist_m: float) -> float:
        """Narrow-band SNR at ``dist_m`` (dB)."""
        return self.received_level_db(dist_m) - self.noise_db


@dataclass
class SnrLoss:
    """Lose receptions whose SNR falls short: a step at ``threshold_db`` or a PER curve.

    Parameters
    ----------
    budget : LinkBudget
    rng : numpy.random.Generator
        Drawn from only when a PER curve is given.
    threshold_db : float
        Step PER: lost when SNR < threshold (used when ``per_curve`` is None).
    per_curve : tuple of (snr_db, per) pairs, optional
        Increasing SNR points with their packet error rates.
    """

    budget: LinkBudget
    rng: np.random.Generator
    threshold_db: float = 8.0
    per_curve: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self) -> None:
        self._noise_db = self.budget.noise_db
        if self.per_curve is not None:
            self._snr_pts = np.array([p[0] for p in self.per_curve], dtype=float)
            self._per_pts = np.array([p[1] for p in self.per_curve], dtype=float)

    def per(self, snr_db: float) -> float:
        """Packet error rate at ``snr_db``."""
        if self.per_curve is None:
            return 1.0 if snr_db < self.threshold_db else 0.0
        return float(np.interp(snr_db, self._snr_pts, self._per_pts))

    def evaluate(self, dist_m: float) -> Verdict:
        snr = self.budget.received_level_db(dist_m) - self._noise_db
        if self.per_curve is None:
            lost = snr < self.threshold_db
        else:
            lost = self.rng.random() < self.per(snr)
        return Verdict("snr" if lost else None, snr)
