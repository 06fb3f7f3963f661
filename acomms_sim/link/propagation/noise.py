"""Ambient noise: the Wenz-curve components in the form of Stojanovic (2007) and ns-3.

Lives here: the noise power spectral density N(f) and the in-band noise level. Not here: path
loss (``thorp.py``) or the SNR decision (``link/loss/snr.py``).

Sources: M. Stojanovic, ACM MC2R 11(4), 2007, eq. (7); ns-3
``src/uan/model/uan-noise-model-default.cc`` ``GetNoiseDbHz`` (which cites Urick, *Principles of
Underwater Sound*). All levels in dB re uPa^2/Hz, f in kHz:

- turbulence  ``17 - 30 log f``
- shipping    ``40 + 20 (s - 0.5) + 26 log f - 60 log(f + 0.03)``, activity s in [0, 1]
- wind        ``50 + 7.5 sqrt(w) + 20 log f - 40 log(f + 0.4)``, w in m/s
- thermal     ``-15 + 20 log f``

summed in linear power. In a receiver of bandwidth B the noise level is ``N(fc) + 10 log10 B``
(ns-3 ``UanPhyGen::CalculateSinrDb``).
"""

from __future__ import annotations

import math


def wenz_noise_psd_db(frequency_khz: float, shipping: float = 0.5, wind_mps: float = 5.0) -> float:
    """Total ambient noise PSD (dB re uPa^2/Hz) at ``frequency_khz``.

    Examples
    --------
    >>> round(wenz_noise_psd_db(10.0, shipping=0.5, wind_mps=5.0), 1)
    46.1
    """
    f = frequency_khz
    lf = math.log10(f)
    nt = 17.0 - 30.0 * lf
    ns = 40.0 + 20.0 * (shipping - 0.5) + 26.0 * lf - 60.0 * math.log10(f + 0.03)
    nw = 50.0 + 7.5 * math.sqrt(wind_mps) + 20.0 * lf - 40.0 * math.log10(f + 0.4)
    nth = -15.0 + 20.0 * lf
    return 10.0 * math.log10(sum(10.0 ** (n / 10.0) for n in (nt, ns, nw, nth)))


def noise_in_band_db(frequency_khz: float, bandwidth_khz: float, shipping: float = 0.5,
                     wind_mps: float = 5.0) -> float:
    """Noise level (dB re uPa^2) in a band of ``bandwidth_khz`` centred on ``frequency_khz``."""
    return wenz_noise_psd_db(frequency_khz, shipping, wind_mps) + 10.0 * math.log10(
        bandwidth_khz * 1000.0)
