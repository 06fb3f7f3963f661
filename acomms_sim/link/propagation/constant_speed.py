"""Straight rays at one sound speed, with a path-loss law of distance: the channel's default.

Lives here: ``ConstantSpeedPropagation``, the propagation model ``scenario/build.py`` makes from
``comms.sound_speed``, ``comms.phy.path_loss`` and ``comms.phy.spreading``. Not here: the
laws themselves (``thorp.py``, or a plug-in ``comms.phy.path_loss``) or the sound speed's
formula (``sound_speed.py``).

As ns-3's ``UanPropModelThorp`` (``GetDelay``: distance over 1500 m/s; ``GetPathLossDb``:
spreading plus absorption over the distance), both answers depend on the two positions only
through their distance, so the channel may compute them once per pair of static nodes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from acomms_sim.link.propagation.base import Point, distance_m
from acomms_sim.link.propagation.sound_speed import DEFAULT_SOUND_SPEED
from acomms_sim.link.propagation.thorp import thorp_path_loss_db


@dataclass(frozen=True)
class ConstantSpeedPropagation:
    """Delay ``d / sound_speed`` and path loss ``law(d, f, spreading)``, d the 3-D distance.

    Parameters
    ----------
    sound_speed : float
        m/s (a constant, or Mackenzie's equation for the scenario's water).
    spreading : float
        Spreading exponent k handed to the law (1.5 practical, 1 cylindrical, 2 spherical).
    law : callable
        ``(distance_m, frequency_khz, spreading) -> dB``: ``thorp_path_loss_db`` or the
        plug-in ``comms.phy.path_loss`` names.

    Examples
    --------
    >>> p = ConstantSpeedPropagation(1500.0)
    >>> p.delay_s((0, 0, 0), (300, 400, 0))
    0.3333333333333333
    >>> round(p.path_loss_db((0, 0, 0), (1000, 0, 0), 25.0), 2)
    51.1
    """

    sound_speed: float = DEFAULT_SOUND_SPEED
    spreading: float = 1.5
    law: Callable[[float, float, float], float] = thorp_path_loss_db

    def delay_s(self, a: Point, b: Point) -> float:
        """Travel time from ``a`` to ``b`` (s)."""
        return distance_m(a, b) / self.sound_speed

    def path_loss_db(self, a: Point, b: Point, frequency_khz: float) -> float:
        """Transmission loss from ``a`` to ``b`` at ``frequency_khz`` (dB)."""
        return self.law(distance_m(a, b), frequency_khz, self.spreading)


class ThorpPropagation(ConstantSpeedPropagation):
    """Straight-line delay at ``sound_speed`` and Thorp path loss with spreading ``k``: ns-3's
    ``UanPropModelThorp`` (the ``law`` is ``thorp_path_loss_db``).

    Parameters
    ----------
    sound_speed : float
        m/s; a constant or the value of Mackenzie's equation for the scenario's water.
    spreading : float
        Spreading exponent k (1.5 practical, 1 cylindrical, 2 spherical).
    """
