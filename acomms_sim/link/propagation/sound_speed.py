"""Sound speed in sea water: a constant, or Mackenzie's (1981) nine-term equation.

Lives here: plain functions of temperature, salinity and depth. Not here: delays (see
``thorp.py``, which combines a sound speed with a path-loss law).

Source: K. V. Mackenzie, "Nine-term equation for sound speed in the oceans", J. Acoust. Soc.
Am. 70(3):807-812, 1981. Stated validity: T 2-30 degC, S 25-40 ppt, D 0-8000 m. The same
expression is arlpy's ``uwa.soundspeed``; check values are in shared/reference/acoustics.md 1.5.
"""

from __future__ import annotations

DEFAULT_SOUND_SPEED = 1500.0
"""m/s, the value ns-3's ``UanPropModelThorp::GetDelay`` hard-codes."""


def mackenzie(temperature_c: float = 10.0, salinity_ppt: float = 35.0,
              depth_m: float = 10.0) -> float:
    """Sound speed (m/s) from Mackenzie (1981), eq. (1).

    Parameters
    ----------
    temperature_c : float
        Water temperature (degC).
    salinity_ppt : float
        Salinity (parts per thousand).
    depth_m : float
        Depth below the surface (m, positive down).

    Examples
    --------
    >>> round(mackenzie(10.0, 35.0, 10.0), 2)
    1489.97
    """
    T, S, D = temperature_c, salinity_ppt, depth_m
    return (1448.96 + 4.591 * T - 5.304e-2 * T**2 + 2.374e-4 * T**3
            + 1.340 * (S - 35.0) + 1.630e-2 * D + 1.675e-7 * D**2
            - 1.025e-2 * T * (S - 35.0) - 7.139e-13 * T * D**3)
