"""Thorp absorption with power-law spreading: the path loss ns-3's ``UanPropModelThorp`` uses.

Lives here: the absorption formula and the ``ThorpPropagation`` model (delay at a fixed sound
speed, loss = spreading + absorption). Not here: noise (``noise.py``) or SNR (``link/loss/snr``).

Sources
-------
- Absorption: W. H. Thorp, "Analytic description of the low-frequency attenuation coefficient",
  JASA 42(1):270, 1967, in the form of ns-3 ``src/uan/model/uan-prop-model-thorp.cc``
  (``GetAttenDbKm``) and M. Stojanovic, "On the relationship between capacity and distance in
  an underwater acoustic communication channel", ACM MC2R 11(4), 2007, eq. (3).
- Spreading referenced to 1 m, so source levels in dB re uPa @ 1 m fit:
  ``PL = k * 10 log10(d_m) + (d_m / 1000) * a(f)`` (ns-3 ``GetPathLossDb``); k = 1.5 is
  "practical spreading", 1 cylindrical, 2 spherical.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from acomms_sim.link.propagation.base import Point, distance_m
from acomms_sim.link.propagation.sound_speed import DEFAULT_SOUND_SPEED


def thorp_absorption_db_per_km(frequency_khz: float) -> float:
    """Thorp's absorption coefficient a(f) in dB/km, f in kHz.

    Examples
    --------
    >>> round(thorp_absorption_db_per_km(10.0), 3)
    1.187
    """
    f2 = frequency_khz * frequency_khz
    if frequency_khz >= 0.4:
        return 0.11 * f2 / (1.0 + f2) + 44.0 * f2 / (4100.0 + f2) + 2.75e-4 * f2 + 0.003
    return 0.002 + 0.11 * f2 / (1.0 + f2) + 0.011 * f2


def thorp_path_loss_db(distance: float, frequency_khz: float, spreading: float = 1.5) -> float:
    """Transmission loss (dB) over ``distance`` m: ``k 10 log10 d + d/1000 a(f)``.

    Distances below 1 m are clamped to 1 m (the reference distance of source levels), so the
    loss is never negative.
    """
    d = max(distance, 1.0)
    return spreading * 10.0 * math.log10(d) + d / 1000.0 * thorp_absorption_db_per_km(
        frequency_khz)


@dataclass(frozen=True)
class ThorpPropagation:
    """Straight-line delay at ``sound_speed`` and Thorp path loss with spreading ``k``.

    Parameters
    ----------
    sound_speed : float
        m/s; a constant or the value of Mackenzie's equation for the scenario's water.
    spreading : float
        Spreading exponent k (1.5 practical, 1 cylindrical, 2 spherical).
    """

    sound_speed: float = DEFAULT_SOUND_SPEED
    spreading: float = 1.5

    def delay_s(self, a: Point, b: Point) -> float:
        return distance_m(a, b) / self.sound_speed

    def path_loss_db(self, a: Point, b: Point, frequency_khz: float) -> float:
        return thorp_path_loss_db(distance_m(a, b), frequency_khz, self.spreading)
