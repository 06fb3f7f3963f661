"""Thorp absorption with power-law spreading: the path loss ns-3's ``UanPropModelThorp`` uses.

Lives here: the absorption formula and the path-loss law (spreading + absorption). Not here: the
model that puts it to use (``ThorpPropagation``, ``constant_speed.py``), noise (``noise.py``)
or SNR (``link/loss/snr``).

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
