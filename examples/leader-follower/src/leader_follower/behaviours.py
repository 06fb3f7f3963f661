"""The leader and follower behaviours (acomms_sim.agent.behaviour.base.Behaviour subclasses)."""

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from acomms_sim.agent.behaviour.base import Behaviour


class Slot(BaseModel):
    """Where an agent sits: on the circle of radius_m about the target, at bearing_deg (deg
    counter-clockwise from +x, seen from the target)."""

    model_config = ConfigDict(extra="forbid")
    radius_m: float = Field(10.0, gt=0)
    bearing_deg: float = 0.0
    message: str = Field("target_track", description="the kind the track travels in")


def steer(ctx, slot: Slot, target, velocity) -> None:
    """Command the set-point of ``slot`` about ``target`` (m), moving with ``velocity``
    (m/s), facing the target."""
    b = math.radians(slot.bearing_deg)
    offset = slot.radius_m * np.array([math.cos(b), math.sin(b), 0.0])
    ctx.command_setpoint(target + offset, velocity, face=target)


class Leader(Behaviour):
    """Tracks the target with its pinger (the velocity from its last two fixes) and every
    share_s seconds broadcasts the track as a message of kind ``message`` with the fields x,
    y, z, vx, vy (the scenario declares them, with their bounds and resolution)."""

    class Params(Slot):
        share_s: float = Field(2.0, gt=0, description="s between shared tracks")

    def run(self, ctx):
        while True:
            fixes = ctx.target_fixes[-2:]
            if not fixes:  # no fix yet: where the target was found before the start
                target, velocity = ctx.mission.target_start, np.zeros(3)
            elif len(fixes) == 1:
                target, velocity = fixes[0].position, np.zeros(3)
            else:
                (a, b) = fixes
                target, velocity = b.position, (b.position - a.position) / (b.t - a.t)
            del ctx.target_fixes[:-2]  # keep the last two only
            steer(ctx, self.params, target, velocity)
            x, y, z = target
            ctx.send(self.params.message, {"x": x, "y": y, "z": z,
                                           "vx": velocity[0], "vy": velocity[1]})
            yield ctx.sleep(self.params.share_s)


class Follower(Behaviour):
    """Steers to its slot about the leader's last shared track, carried forward at the
    track's velocity since it was sent; holds its start until the first track arrives."""

    class Params(Slot):
        update_s: float = Field(1.0, gt=0, description="s between set-point updates")

    def setup(self, ctx):
        self.track = None  # the last Reception of the leader's track

    def on_message(self, ctx, reception):
        if reception.kind == self.params.message:
            self.track = reception  # replaces the older one: only the newest matters
        else:
            ctx.inbox.append(reception)

    def run(self, ctx):
        start = ctx.mission.start_states[ctx.mission.index(ctx.id)]
        ctx.command_setpoint(start[:3], yaw=float(start[5]))
        while True:
            yield ctx.sleep(self.params.update_s)
            if self.track is not None:
                f = self.track.fields
                velocity = np.array([f["vx"], f["vy"], 0.0])
                target = np.array([f["x"], f["y"], f["z"]])
                steer(ctx, self.params, target + velocity * (ctx.now - self.track.t_sent),
                      velocity)
