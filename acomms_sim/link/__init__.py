"""The link layer, the first-class object: everything a packet lives through.

``packet`` (frozen packets, the compact and float64 encodings, framing), ``modem`` (byte rate,
queue, airtime), ``channel`` (delays from positions at transmit time, overlaps, half-duplex,
SINR capture, every reception's fate), ``propagation/`` (sound speed, Thorp, Wenz), ``loss/``
(per-link loss models and the dropout schedule), ``mac/`` (ALOHA, TDMA), ``traffic``
(broadcast generation), ``graph`` (the link graph), ``hooks`` (trace points). Nothing here
imports the scenario layer, the trace sinks, analysis or the CLI; ``scenario/build.py`` picks
the concrete classes by name.
"""

from acomms_sim.link.channel import Channel, Reception
from acomms_sim.link.hooks import TraceHooks
from acomms_sim.link.modem import Modem, airtime_s
from acomms_sim.link.packet import (
    CompactEncoding,
    EncodingError,
    Float64Encoding,
    Packet,
    PositionMessage,
    frame_payload,
)

__all__ = [
    "Channel",
    "CompactEncoding",
    "EncodingError",
    "Float64Encoding",
    "Modem",
    "Packet",
    "PositionMessage",
    "Reception",
    "TraceHooks",
    "airtime_s",
    "frame_payload",
]
