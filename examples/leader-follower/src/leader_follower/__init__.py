"""A leader-follower formation for acomms-sim, as a plug-in package.

The leader tracks the target with its own pinger and shares its track in a user-defined
message; the followers have no pinger of their own and steer to their slots on the circle
about the leader's track, extrapolated from the last message that got through. Installed, the
behaviours are the entry points ``leader`` and ``follower`` of the group ``acomms_sim.agents``.
"""

from leader_follower.behaviours import Follower, Leader

__all__ = ["Follower", "Leader"]
