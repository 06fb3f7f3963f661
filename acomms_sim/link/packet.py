"""Packets and the encoding of messages into real bytes.

Lives here: the frozen ``Packet``, the ``PositionMessage`` it carries, the field types of a
bit-packed message (``FieldSpec``: bounded fixed point, ``EnumField``: one of a list) with
``pack_fields``/``unpack_fields``, the two encodings of the own-position broadcast
(``compact``: bit-packed fixed point in the manner of DCCL; ``float64``: naive packing), plus
framing to a fixed modem frame. Not here: user-defined message kinds and their queue policy
(``messages.py``), when packets are sent (``traffic.py``, ``mac/``) or what happens to them on
the way (``channel.py``).

The compact encoding follows Goby's DCCL (Dynamic Compact Control Language,
https://libdccl.org): each field has bounds ``[min, max]`` and a resolution, and occupies
``ceil(log2((max - min) / resolution + 1))`` bits; the message is the fields' bits
concatenated, MSB first, and padded to whole bytes. Values are rounded to the nearest step, so
``decode(encode(m))`` is within half a resolution of ``m`` in every field. An enumerated field
of n values takes ``ceil(log2(n))`` bits (DCCL's default enumeration codec: the values are
numbered in the order given; one value takes no bits). DCCL packs LSB first; the order of bits
on air changes no size, and here it is MSB first.
"""

from __future__ import annotations

import math
import numbers
import operator
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any, Protocol


class EncodingError(ValueError):
    """A message cannot be encoded (a value outside a field's bounds, or too big for a frame)."""


@dataclass(frozen=True, slots=True)
class PositionMessage:
    """The own-position broadcast: where the sender was (world frame, m) and when (s).

    ``t`` is the sender's time stamp of the position (its generation time); receivers use it
    to account for latency.
    """

    t: float
    x: float
    y: float
    z: float

    KIND = "position"


@dataclass(frozen=True, slots=True)
class FieldSpec:
    """One fixed-point field of a compact message: bounds and resolution (the field's units)."""

    name: str
    minimum: float
    maximum: float
    resolution: float

    @property
    def bits(self) -> int:
        """Bits needed for every step in ``[minimum, maximum]``: ``ceil(log2(steps + 1))``.

        Examples
        --------
        >>> FieldSpec("depth", 0.0, 100.0, 0.1).bits  # 1001 values
        10
        """
        steps = round((self.maximum - self.minimum) / self.resolution)
        return max(1, math.ceil(math.log2(steps + 1)))

    def code(self, value: Any) -> int:
        """The unsigned integer sent for ``value`` (rounded to the nearest step).

        Raises
        ------
        EncodingError
            If ``value`` is outside the bounds (or not a number).
        """
        v = value if type(value) is float else (  # the common case first: this is per packet
            float(value) if isinstance(value, numbers.Real) and not isinstance(value, bool)
            else math.nan)
        if not (self.minimum <= v <= self.maximum):  # also rejects NaN
            raise EncodingError(
                f"field {self.name!r} = {value!r} is outside [{self.minimum}, {self.maximum}]")
        return round((v - self.minimum) / self.resolution)

    def value(self, code: int) -> float:
        """The value a received ``code`` stands for."""
        return self.minimum + code * self.resolution


@dataclass(frozen=True, slots=True)
class EnumField:
    """One enumerated field: a value among ``values``, sent as its index (DCCL's enumeration
    codec)."""

    name: str
    values: tuple[str, ...]

    @property
    def bits(self) -> int:
        """``ceil(log2(len(values)))`` bits (0 for a single value).

        Examples
        --------
        >>> EnumField("mode", ("idle", "track", "return")).bits
        2
        """
        return math.ceil(math.log2(len(self.values))) if len(self.values) > 1 else 0

    def code(self, value: Any) -> int:
        """The index of ``value``.

        Raises
        ------
        EncodingError
            If ``value`` is not one of ``values``.
        """
        try:
            return self.values.index(value)
        except ValueError:
            raise EncodingError(f"field {self.name!r} = {value!r} is not one of "
                                f"{list(self.values)}") from None

    def value(self, code: int) -> str:
        """The value a received ``code`` stands for (the last one for a code beyond them)."""
        return self.values[min(code, len(self.values) - 1)]


MessageField = FieldSpec | EnumField
"""A field of a bit-packed message."""


def packed_bits(fields: tuple[MessageField, ...]) -> int:
    """Bits of a message of ``fields``, before padding to whole bytes."""
    return sum(f.bits for f in fields)


def pack_fields(fields: tuple[MessageField, ...], values: Any,
                bits: tuple[int, ...] | None = None) -> bytes:
    """``values`` (a mapping, or an object with the fields as attributes) bit-packed: each
    field's code in its bits, MSB first, the whole padded with zero bits to whole bytes.

    ``bits`` are the fields' bit counts, if the caller has them already (they are worked
    out otherwise).

    Raises
    ------
    EncodingError
        If a field is missing, out of bounds or not among its values.

    Examples
    --------
    >>> f = (FieldSpec("depth", 0.0, 100.0, 0.1), EnumField("mode", ("idle", "track")))
    >>> pack_fields(f, {"depth": 12.34, "mode": "track"}).hex()  # (123 << 1 | 1) << 5
    '1ee0'
    """
    mapping = isinstance(values, Mapping)
    word = 0
    total = 0
    for f, b in zip(fields, bits or tuple(f.bits for f in fields), strict=True):
        value = (values.get(f.name, _MISSING) if mapping
                 else getattr(values, f.name, _MISSING))
        if value is _MISSING:
            raise EncodingError(f"field {f.name!r} is missing")
        word = (word << b) | f.code(value)
        total += b
    n = (total + 7) // 8
    return (word << (8 * n - total)).to_bytes(n, "big")


def unpack_fields(fields: tuple[MessageField, ...], data: bytes,
                  bits: tuple[int, ...] | None = None) -> dict[str, Any]:
    """The values of a message bit-packed by :func:`pack_fields` (padding after it ignored;
    ``bits`` as there).

    Raises
    ------
    EncodingError
        If ``data`` is shorter than the message.
    """
    widths = bits or tuple(f.bits for f in fields)
    total = sum(widths)
    n = (total + 7) // 8
    if len(data) < n:
        raise EncodingError(f"the message needs {n} bytes, got {len(data)}")
    word = int.from_bytes(data[:n], "big") >> (8 * n - total)
    values: dict[str, Any] = {}
    for f, b in zip(reversed(fields), reversed(widths), strict=True):
        values[f.name] = f.value(word & ((1 << b) - 1))
        word >>= b
    return {f.name: values[f.name] for f in fields}


_MISSING = object()

_POSITION_NAMES = tuple(f.name for f in fields(PositionMessage))
"""``PositionMessage``'s fields, in order (``CompactEncoding.decode``'s fast path)."""


POSITION_FIELDS: tuple[FieldSpec, ...] = (
    FieldSpec("t", 0.0, 86_400.0, 0.01),        # s: a day of time stamps at 10 ms
    FieldSpec("x", -5_000.0, 5_000.0, 0.01),    # m: a 10 km box at 1 cm
    FieldSpec("y", -5_000.0, 5_000.0, 0.01),    # m
    FieldSpec("z", -1_000.0, 100.0, 0.01),      # m: up to 1000 m deep, 100 m above (surface ops)
)
"""The field table of the compact own-position message (documented in docs/link-layer.md)."""


class Encoding(Protocol):
    """Turns a ``PositionMessage`` into bytes and back."""

    @property
    def name(self) -> str: ...

    def encode(self, message: PositionMessage) -> bytes: ...

    def decode(self, data: bytes) -> PositionMessage: ...

    def size_bytes(self) -> int: ...


@dataclass(frozen=True)
class CompactEncoding:
    """Bit-packed fixed point (DCCL style) over ``fields``.

    Examples
    --------
    >>> enc = CompactEncoding()
    >>> enc.size_bytes()  # 24 + 20 + 20 + 17 bits = 81 bits -> 11 bytes
    11
    >>> m = enc.decode(enc.encode(PositionMessage(12.346, 1.004, -2.0, -10.0)))
    >>> round(m.x, 2), round(m.t, 2)
    (1.0, 12.35)
    """

    fields: tuple[FieldSpec, ...] = POSITION_FIELDS
    name: str = "compact"
    _bits: tuple[int, ...] = field(init=False, repr=False, compare=False, default=())

    _plan: tuple[tuple[float, float, float, int], ...] = field(
        init=False, repr=False, compare=False, default=())
    _get: Any = field(init=False, repr=False, compare=False, default=None)
    _pad: int = field(init=False, repr=False, compare=False, default=0)
    _size: int = field(init=False, repr=False, compare=False, default=0)
    _position: bool = field(init=False, repr=False, compare=False, default=False)

    def __post_init__(self) -> None:
        bits = tuple(f.bits for f in self.fields)
        object.__setattr__(self, "_bits", bits)
        # encode's fast path: (minimum, maximum, resolution, bits) per field, the values
        # read in one call, and the padding to whole bytes
        fixed = len(self.fields) > 1 and all(type(f) is FieldSpec for f in self.fields)
        if fixed:
            object.__setattr__(self, "_plan", tuple(
                (f.minimum, f.maximum, f.resolution, b)
                for f, b in zip(self.fields, bits, strict=True)))
            object.__setattr__(self, "_get", operator.attrgetter(*(f.name for f in self.fields)))
        # decode's fast path: fixed-point fields named as the own-position message's
        object.__setattr__(self, "_position", fixed and tuple(
            f.name for f in self.fields) == _POSITION_NAMES)
        object.__setattr__(self, "_pad", -sum(bits) % 8)
        object.__setattr__(self, "_size", (sum(bits) + 7) // 8)

    def size_bytes(self) -> int:
        return (sum(self._bits) + 7) // 8

    def encode(self, message: PositionMessage) -> bytes:
        get = self._get
        if get is not None and type(message) is PositionMessage:
            # pack_fields for float values within bounds (every own-position broadcast),
            # the same arithmetic inline; anything else goes through it (and its errors)
            try:
                values = get(message)
            except AttributeError:
                values = ()
            plan = self._plan
            if len(values) == 4 and len(plan) == 4:  # the own-position message's t, x, y, z
                a, b, c, d = values
                (la, ha, ra, _), (lb, hb, rb, bb), (lc, hc, rc, bc), (ld, hd, rd, bd) = plan
                if (type(a) is float and type(b) is float and type(c) is float
                        and type(d) is float and la <= a <= ha and lb <= b <= hb
                        and lc <= c <= hc and ld <= d <= hd):
                    word = (((round((a - la) / ra) << bb | round((b - lb) / rb)) << bc
                             | round((c - lc) / rc)) << bd | round((d - ld) / rd))
                    return (word << self._pad).to_bytes(self._size, "big")
            elif len(values) == len(plan):
                word = 0
                for v, (lo, hi, res, bits) in zip(values, plan, strict=True):
                    if type(v) is not float or not lo <= v <= hi:
                        break
                    word = (word << bits) | round((v - lo) / res)
                else:
                    return (word << self._pad).to_bytes(self._size, "big")
        return pack_fields(self.fields, message, self._bits)

    def decode(self, data: bytes) -> PositionMessage:
        if self._position and len(data) >= self._size:
            # unpack_fields for the own-position message, the same arithmetic inline: the
            # word without its padding, each field's code from the last, minimum + code *
            # resolution
            word = int.from_bytes(data[:self._size], "big") >> self._pad
            (la, _, ra, ba), (lb, _, rb, bb), (lc, _, rc, bc), (ld, _, rd, bd) = self._plan
            z = ld + (word & ((1 << bd) - 1)) * rd
            word >>= bd
            y = lc + (word & ((1 << bc) - 1)) * rc
            word >>= bc
            x = lb + (word & ((1 << bb) - 1)) * rb
            word >>= bb
            return PositionMessage(la + (word & ((1 << ba) - 1)) * ra, x, y, z)
        return PositionMessage(**unpack_fields(self.fields, data, self._bits))


@dataclass(frozen=True)
class Float64Encoding:
    """Naive packing: every field an IEEE-754 double, big-endian (4 x 8 = 32 bytes)."""

    name: str = "float64"
    _fmt: str = field(default=">4d", repr=False)

    def size_bytes(self) -> int:
        return struct.calcsize(self._fmt)

    def encode(self, message: PositionMessage) -> bytes:
        return struct.pack(self._fmt, message.t, message.x, message.y, message.z)

    def decode(self, data: bytes) -> PositionMessage:
        return PositionMessage(*struct.unpack(self._fmt, data[: self.size_bytes()]))


def frames_of(n_bytes: int, frame_bytes: int) -> int:
    """Frames of ``frame_bytes`` that ``n_bytes`` of payload occupy (at least one).

    Examples
    --------
    >>> frames_of(11, 8), frames_of(11, 64), frames_of(0, 64)
    (2, 1, 1)
    """
    return max(1, -(-n_bytes // frame_bytes))


def frame_payload(data: bytes, frame_bytes: int | None, frames_per_packet: int = 1) -> bytes:
    """Pad ``data`` with zero bytes to a whole number of ``frame_bytes`` frames (None: leave it
    as it is); with one frame per packet (the default), exactly ``frame_bytes``.

    Raises
    ------
    EncodingError
        If the encoded message is larger than ``frames_per_packet`` frames.
    """
    if frame_bytes is None:
        return data
    if len(data) > frame_bytes * frames_per_packet:
        room = (f"a {frame_bytes}-byte frame" if frames_per_packet == 1 else
                f"a packet of {frames_per_packet} {frame_bytes}-byte frames")
        raise EncodingError(f"an encoded message of {len(data)} bytes does not fit {room}")
    return data + bytes(frames_of(len(data), frame_bytes) * frame_bytes - len(data))


@dataclass(frozen=True, slots=True)
class Packet:
    """One packet handed to a modem.

    Attributes
    ----------
    id : int
        Unique in a run, in order of generation.
    src : str
        The sending node's id.
    kind : str
        The message kind (``"position"``, a kind of ``messages:``, ``"ack"``).
    payload : bytes
        The encoded (and framed) message.
    header_bytes : int
        Link header added on air.
    t_gen : float
        When the packet was generated (s).
    message : Any
        The message before encoding, kept so the trace and tests can see it; receivers decode
        ``payload`` and never read this.
    dst : str or None
        The one node it is for (unicast); None for a broadcast. Every node still hears it.
    attempt : int or None
        With acknowledged delivery (ARQ): which attempt this transmission is (1 for the first;
        every attempt keeps the packet's ``id``); None without.
    """

    id: int
    src: str
    kind: str
    payload: bytes
    header_bytes: int = 0
    t_gen: float = 0.0
    message: Any = None
    dst: str | None = None
    attempt: int | None = None

    @property
    def bytes_on_air(self) -> int:
        """Header plus payload bytes: what the byte rate is charged for."""
        return self.header_bytes + len(self.payload)
