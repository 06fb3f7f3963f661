"""Medium-access protocols, one module each."""

from acomms_sim.link.mac.aloha import Aloha
from acomms_sim.link.mac.base import Mac
from acomms_sim.link.mac.tdma import Tdma

__all__ = ["Aloha", "Mac", "Tdma"]
