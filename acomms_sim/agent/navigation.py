"""Each vehicle's navigation error: what its DVL-aided fix gets wrong.

Lives here: ``NavigationError``, a first-order Gauss-Markov process per axis and vehicle,
``e[k+1] = a e[k] + sigma sqrt(1 - a^2) n[k]``, ``a = exp(-dt / tau)``, with standard
deviation ``sensing.nav_error_m`` (0.2 m, the paper's assumption for the DVL-aided fix) and
correlation time ``sensing.nav_correlation_s``: dead-reckoning errors are correlated in time.
Every draw from the world's ``nav`` stream. Not here: the true states (``plant.py``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray


class NavigationError:
    """The navigation errors (n, 3) of every vehicle, stepped on the control grid.

    Parameters
    ----------
    n : int
        Vehicles.
    sigma_m : float
        Standard deviation per axis (m).
    correlation_s : float
        Correlation time (s).
    dt : float
        The control period (s).
    rng : numpy.random.Generator
        The ``nav`` stream.
    """

    BLOCK = 1000
    """Control periods of noise drawn at a time."""

    def __init__(self, n: int, sigma_m: float, correlation_s: float, dt: float,
                 rng: np.random.Generator) -> None:
        self.rng = rng
        self.n = n
        self.err = rng.normal(0.0, sigma_m, (n, 3))
        self.a = math.exp(-dt / correlation_s)
        self.b = sigma_m * math.sqrt(1.0 - self.a * self.a)
        self._errs: list[NDArray[np.float64]] = []  # the block's errors, a view each
        # compiled (imported here: importing the agent package should not load numba)
        from acomms_sim.agent.control.compiled import gauss_markov

        self._recurrence = gauss_markov

    def step(self, k: int) -> None:
        """Advance over control period ``k`` (0, 1, ...)."""
        j = k % self.BLOCK
        if j == 0:
            # the noise, drawn a thousand steps at a time, and the errors it makes over those
            # steps (``e = a e + b n``, each step as numpy would, in one compiled call)
            draws = self.rng.standard_normal((self.BLOCK, self.n, 3))
            errs = np.empty_like(draws)
            self._recurrence(np.ascontiguousarray(self.err), draws, self.a, self.b, errs)
            self._errs = list(errs)  # (its rows' views made at once, not one each period)
        self.err = self._errs[j]
