"""The tracked animal: its motion models (still, segments, waypoints, random).

Lives here: ``TargetPath`` implementations, each giving the target's position and velocity at
any time, and ``make_target``. Not here: the pinger measurement an agent takes of it
(``agent/sensing.py``). The target carries an acoustic pinger; it does not join the network.

Conventions (CONTRACT.md): x east, y north, z up; ``heading_deg`` is a compass heading
(0 = north = +y, 90 = east = +x) and a positive ``turn_rate_deg_s`` turns clockwise. The
velocity at heading h and speed v is ``(v sin h, v cos h, 0)``. On an arc of constant turn rate
w (rad/s) from heading h0 the position is, exactly,
``x = x0 + v/w (cos h0 - cos(h0 + w t))``, ``y = y0 + v/w (sin(h0 + w t) - sin h0)``.
Speeds are bounded at 14 m/s (a shark's burst, the paper's Section II-A). Depth is constant
unless waypoints change it.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

Vec = NDArray[np.float64]


class TargetPath(Protocol):
    """Where the target is."""

    def state(self, t: float) -> tuple[Vec, Vec]:
        """Position (3,) and velocity (3,) at time ``t``."""
        ...


@dataclass(frozen=True)
class Still:
    """A target that does not move."""

    start: tuple[float, float, float]

    def state(self, t: float) -> tuple[Vec, Vec]:
        return np.array(self.start, dtype=float), np.zeros(3)


@dataclass(frozen=True)
class Arc:
    """One piece of a path: from ``p0`` at heading ``h0`` (rad, compass), speed ``v``, turn
    rate ``w`` (rad/s, clockwise positive) over ``[t0, t0 + duration]``."""

    t0: float
    duration: float
    p0: tuple[float, float, float]
    h0: float
    v: float
    w: float
    vz: float = 0.0
    _trig0: tuple[float, float] = field(init=False, repr=False, compare=False, default=(0, 0))

    def __post_init__(self) -> None:
        # sin h0 and cos h0, which every ``floats_at`` reads (the recorder's, at 10 Hz)
        object.__setattr__(self, "_trig0", (math.sin(self.h0), math.cos(self.h0)))

    def at(self, t: float) -> tuple[Vec, Vec, float]:
        """Position, velocity and heading ``t`` seconds into the arc."""
        px, py, pz, vx, vy, vz, h = self.floats_at(t)
        return np.array([px, py, pz]), np.array([vx, vy, vz]), h

    def floats_at(self, t: float) -> tuple[float, float, float, float, float, float, float]:
        """``at(t)`` as floats: x, y, z, vx, vy, vz and the heading."""
        v, w = self.v, self.w
        s0, c0 = self._trig0
        h = self.h0 + w * t
        sh, ch = math.sin(h), math.cos(h)
        if abs(w) < 1e-12:
            dx, dy = v * t * s0, v * t * c0
        else:
            r = v / w
            dx = r * (c0 - ch)
            dy = r * (sh - s0)
        p0, vz = self.p0, self.vz
        return p0[0] + dx, p0[1] + dy, p0[2] + vz * t, v * sh, v * ch, vz, h


@dataclass(frozen=True)
class Piecewise:
    """A path of arcs; before the first it is at the start, after the last it holds still."""

    arcs: tuple[Arc, ...]
    start: tuple[float, float, float]
    _t0s: tuple[float, ...] = field(init=False, repr=False, compare=False, default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, "_t0s", tuple(a.t0 for a in self.arcs))

    def state(self, t: float) -> tuple[Vec, Vec]:
        px, py, pz, vx, vy, vz = self.state_floats(t)
        return np.array([px, py, pz]), np.array([vx, vy, vz])

    def state_floats(self, t: float) -> tuple[float, float, float, float, float, float]:
        """``state(t)`` as floats, x y z then the velocity (what the recorder reads at every
        output period, without the two arrays)."""
        if not self.arcs or t <= 0.0:
            if self.arcs and t >= 0.0:
                return self.arcs[0].floats_at(0.0)[:6]
            x, y, z = (float(v) for v in self.start)
            return x, y, z, 0.0, 0.0, 0.0
        i = bisect.bisect_right(self._t0s, t) - 1  # (np.searchsorted(side="right"))
        arc = self.arcs[i]
        if t > arc.t0 + arc.duration:  # after the last arc: hold still
            x, y, z = arc.floats_at(arc.duration)[:3]
            return x, y, z, 0.0, 0.0, 0.0
        return arc.floats_at(t - arc.t0)[:6]


def segments_path(start: tuple[float, float, float],
                  segments: Sequence[tuple[float, float, float | None, float]]) -> Piecewise:
    """A path from ``(duration, speed, heading_deg or None = keep, turn_rate_deg_s)`` items."""
    arcs = []
    t, p, h = 0.0, tuple(float(v) for v in start), 0.0
    for duration, speed, heading_deg, turn in segments:
        if heading_deg is not None:
            h = math.radians(heading_deg)
        arc = Arc(t, duration, p, h, speed, math.radians(turn))  # type: ignore[arg-type]
        arcs.append(arc)
        end, _, h = arc.at(duration)
        p, t = (float(end[0]), float(end[1]), float(end[2])), t + duration
    return Piecewise(tuple(arcs), start)


def waypoints_path(start: tuple[float, float, float],
                   waypoints: list[tuple[float, float, float]], speed: float) -> Piecewise:
    """Straight legs at ``speed`` from ``start`` through each waypoint, then still."""
    arcs = []
    t, p = 0.0, np.array(start, dtype=float)
    for wp in waypoints:
        q = np.array(wp, dtype=float)
        d = q - p
        horiz = math.hypot(d[0], d[1])
        length = float(np.linalg.norm(d))
        if length < 1e-9 or speed <= 0:
            continue
        duration = length / speed
        h = math.atan2(d[0], d[1])  # compass heading of the leg
        arcs.append(Arc(t, duration, (float(p[0]), float(p[1]), float(p[2])), h,
                        speed * horiz / length, 0.0, speed * d[2] / length))
        t, p = t + duration, q
    return Piecewise(tuple(arcs), start)


def random_path(start: tuple[float, float, float], duration: float, rng: np.random.Generator,
                *, mean_speed: float, max_speed: float, max_turn_rate_deg_s: float,
                reversion_s: float, dt: float = 1.0) -> Piecewise:
    """A seeded, mean-reverting wander: speed and turn rate are Ornstein-Uhlenbeck processes
    (reverting to ``mean_speed`` and to 0 over ``reversion_s``), clipped to their bounds and
    held for ``dt`` s at a time; each piece is an exact arc."""
    a = math.exp(-dt / reversion_s)
    v, w = mean_speed, 0.0
    w_max = math.radians(max_turn_rate_deg_s)
    h = float(rng.uniform(0.0, 2.0 * math.pi))
    items = []
    for _ in range(int(math.ceil(duration / dt))):
        items.append((dt, v, math.degrees(h), math.degrees(w)))
        h = h + w * dt
        v = mean_speed + a * (v - mean_speed) + math.sqrt(1 - a * a) * 0.5 * mean_speed * float(
            rng.standard_normal())
        w = a * w + math.sqrt(1 - a * a) * 0.5 * w_max * float(rng.standard_normal())
        v, w = min(max(v, 0.0), max_speed), min(max(w, -w_max), w_max)
    return segments_path(start, items)
