"""The scenario file's schema: frozen pydantic models, unknown keys rejected.

Lives here: one model per section of a scenario (CONTRACT.md, "Scenario file"), each field with
its default, its bounds and a description, and the checks that span sections
(``cross_check``: links and dropouts naming unknown nodes, a frame too small for the message,
TDMA slots too short). Not here: reading YAML and locating errors in it (``load.py``) or
building the world (``build.py``).

Every model is frozen and forbids unknown keys, so a scenario object is valid from construction
and a typo is an error with a "did you mean" hint, never a silently ignored key.
"""

from __future__ import annotations

import builtins
import functools
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    PlainSerializer,
    Tag,
    ValidationInfo,
    field_validator,
    model_serializer,
    model_validator,
)

from acomms_sim.scenario.bounds import Bounds
from acomms_sim.scenario.vehicle_schema import ControlConfig, VehicleConfig

# Every number carries finite bounds with a reason (docs/scenario-format.md, "Bounds").
MAX_DURATION_S = 1e6
"""The longest run: 11.6 days, beyond any AUV's endurance on one battery."""
MAX_AGENTS = 64
"""The most agents a scenario may have (each agent keeps an EKF per peer: N^2 filters)."""

Prob = Annotated[float, Bounds(0, 1, why="a probability")]
Shipping = Annotated[float, Bounds(0, 1, why="Wenz's shipping activity: 0 none to 1 heavy")]
Coord = Annotated[float, Bounds(-1e6, 1e6, unit="m", why=(
    "1000 km from the origin: a hundred times an acoustic modem's range"))]
Vec3 = tuple[Coord, Coord, Coord]
TimeS = Annotated[float, Bounds(0, MAX_DURATION_S, unit="s", why="a time within the longest run")]
PeriodS = Annotated[float, Bounds(0, MAX_DURATION_S, lo_open=True, unit="s",
                                  why="a span within the longest run")]
Db = Annotated[float, Bounds(-100, 300, unit="dB", why="beyond any acoustic level or ratio")]
FreqKhz = Annotated[float, Bounds(0.1, 1000, unit="kHz", why=(
    "Thorp's absorption formula and Wenz's noise curves hold from 100 Hz to 1 MHz"))]
BandKhz = Annotated[float, Bounds(0.01, 1000, unit="kHz", why="10 Hz to 1 MHz of bandwidth")]
Spreading = Annotated[float, Bounds(0, 3, why="0 none, 1 cylindrical, 2 spherical")]
WindMps = Annotated[float, Bounds(0, 60, unit="m/s", why="up to hurricane force")]
SpeedMps = Annotated[float, Bounds(0, 14, unit="m/s", why=(
    "the fastest AUVs and marine animals stay below 14 m/s (27 knots)"))]
TurnDegS = Annotated[float, Bounds(-180, 180, unit="deg/s", why="at most half a turn a second")]
OffsetS = Annotated[float, Bounds(-MAX_DURATION_S, MAX_DURATION_S, unit="s", why=(
    "a shift within the longest run, either way"))]
SlotS = Annotated[float, Bounds(1e-4, 3600, unit="s", why="from 0.1 ms to an hour per slot")]
GuardS = Annotated[float, Bounds(0, 3600, unit="s", why="at most an hour")]
SinrDb = Annotated[float, Bounds(-30, 100, unit="dB", why=(
    "the SINR thresholds of acoustic receivers"))]
SoundMps = Annotated[float, Bounds(1000, 2000, unit="m/s", why=(
    "sound in water is 1400-1600 m/s; wider for what-if studies"))]


NODE_ID = re.compile(r"[A-Za-z][A-Za-z0-9_.-]{0,63}")
"""A node id (CONTRACT.md); ``target`` is reserved for the tracked target."""


def _node_id(value: str) -> str:
    if not NODE_ID.fullmatch(value):
        shown = value if len(value) <= 70 else value[:67] + "..."
        raise ValueError(f"{shown!r} is not a node id (expected a letter, then up to 63 "
                         "letters, digits, '_', '.' or '-')")
    return value


NodeId = Annotated[str, AfterValidator(_node_id)]


def _name(value: str) -> str:
    if not value.strip():
        raise ValueError("is empty (expected a name, which also names the output folder "
                         "runs/<name>)")
    return value


Name = Annotated[str, Field(max_length=200), AfterValidator(_name)]


def output_slug(name: str) -> str:
    """A safe folder name for a scenario's ``name``: runs/<slug> never leaves runs/ (path
    separators, '..', leading dots and anything but letters, digits, '_', '.', '-' become
    '-'; at most 100 characters; 'scenario' if nothing is left)."""
    slug = re.sub(r"[^A-Za-z0-9_.-]+", "-", name)
    slug = re.sub(r"-{2,}", "-", slug).strip("-.")[:100].strip("-.")
    return slug or "scenario"


def default_out_dir(name: str) -> Path:
    """``runs/<a safe slug of name>`` (CONTRACT.md: the default output folder)."""
    return Path("runs") / output_slug(name)


class Strict(BaseModel):
    """Base of every section: frozen, unknown keys are errors."""

    model_config = ConfigDict(frozen=True, extra="forbid")


# --- loss models ---------------------------------------------------------------------------
class NoneLossConfig(Strict):
    """No loss: every reception survives."""

    kind: Literal["none"] = "none"


class BernoulliLossConfig(Strict):
    """Independent loss with probability ``p`` (cause random_loss)."""

    kind: Literal["bernoulli"]
    p: Prob = Field(description="loss probability per reception")


_MEAN_LOSS = Bounds(0, 1, hi_open=True, why="a long-run loss fraction below 1")
_MEAN_BURST = Bounds(1, 1e6, unit="packets", why="a mean burst of at least one packet")


class GilbertElliottLossConfig(Strict):
    """Two-state burst loss (cause burst_loss); give p_gb/p_bg or mean_loss/mean_burst."""

    kind: Literal["gilbert_elliott"]
    p_gb: Prob = Field(description="P(good -> bad) per packet")
    p_bg: Prob = Field(description="P(bad -> good) per packet")
    loss_good: Prob = Field(0.0, description="loss probability in the good state (1 - k)")
    loss_bad: Prob = Field(1.0, description="loss probability in the bad state (1 - h)")

    @model_validator(mode="before")
    @classmethod
    def _from_mean(cls, data: Any) -> Any:
        if isinstance(data, dict) and ("mean_loss" in data or "mean_burst" in data):
            data = dict(data)
            mean_loss = data.pop("mean_loss", None)
            mean_burst = data.pop("mean_burst", None)
            if mean_loss is None or mean_burst is None:
                raise ValueError("mean_loss and mean_burst go together (expected both, or p_gb "
                                 "and p_bg)")
            if "p_gb" in data or "p_bg" in data:
                raise ValueError("give either p_gb/p_bg or mean_loss/mean_burst, not both "
                                 "(expected one pair)")
            mean_loss = _MEAN_LOSS.check(mean_loss)
            mean_burst = _MEAN_BURST.check(mean_burst)
            r = 1.0 / float(mean_burst)
            data["p_bg"] = r
            data["p_gb"] = r * float(mean_loss) / (1.0 - float(mean_loss))
            data.setdefault("loss_good", 0.0)
            data.setdefault("loss_bad", 1.0)
        return data

    @model_validator(mode="after")
    def _moves(self) -> GilbertElliottLossConfig:
        if self.p_gb + self.p_bg <= 0:
            raise ValueError("p_gb + p_bg is 0: the chain never moves (expected p_gb + p_bg > 0)")
        return self


class RangeLossConfig(Strict):
    """Receptions beyond ``max_range`` are lost (cause range)."""

    kind: Literal["range"]
    max_range: Annotated[float, Bounds(0, 1e6, lo_open=True, unit="m", why=(
        "1000 km: a hundred times an acoustic modem's range"))] = Field(description="m")


def _curve(v: list[tuple[float, float]] | None, what: str) -> Any:
    if v is not None:
        if len(v) < 2:
            raise ValueError(f"a {what} curve needs at least two points (expected [[snr_db, "
                             f"{what.lower()}], ...])")
        snrs = [p[0] for p in v]
        if any(b <= a for a, b in zip(snrs, snrs[1:], strict=False)):
            raise ValueError(f"{what} curve SNR points do not increase (expected increasing "
                             "snr_db)")
    return v


class SnrLossConfig(Strict):
    """Sonar-equation SNR against a threshold or a PER curve (cause snr); unset terms are
    taken from ``comms.phy``."""

    kind: Literal["snr"]
    source_level_db: Db | None = Field(None, description="dB re uPa @ 1 m")
    frequency_khz: FreqKhz | None = None
    bandwidth_khz: BandKhz | None = None
    spreading: Spreading | None = None
    shipping: Shipping | None = None
    wind_mps: WindMps | None = None
    threshold_db: Db = Field(8.0, description="step PER: lost below this SNR")
    per_curve: list[tuple[Db, Prob]] | None = Field(
        None, description="[[snr_db, per], ...] in increasing SNR, interpolated linearly")

    @field_validator("per_curve")
    @classmethod
    def _increasing(cls, v: list[tuple[float, float]] | None) -> Any:
        return _curve(v, "PER")


PluginName = Annotated[str, Field(min_length=1, max_length=300)]
"""A model named by a plug-in: ``MODULE:ATTR`` or an entry point's name (``plugins.py``)."""


class PluginConfig(BaseModel):
    """A model from a plug-in (``acomms_sim.scenario.plugins``): ``kind`` names it, the other
    keys are its parameters, validated by the plug-in's own ``Params`` model when the scenario
    is loaded."""

    model_config = ConfigDict(frozen=True, extra="allow")

    kind: PluginName


def _kind_tag(builtin: tuple[str, ...]) -> Callable[[Any], str | None]:
    """A discriminator: a built-in ``kind`` picks its model, any other picks the plug-in's."""
    def tag(v: Any) -> str | None:
        kind = v.get("kind") if isinstance(v, dict) else getattr(v, "kind", None)
        if kind is None:
            return None
        return kind if isinstance(kind, str) and kind in builtin else "plugin"
    return tag


LOSS_KINDS = ("none", "bernoulli", "gilbert_elliott", "range", "snr")

LossConfig = Annotated[
    Annotated[NoneLossConfig, Tag("none")] | Annotated[BernoulliLossConfig, Tag("bernoulli")]
    | Annotated[GilbertElliottLossConfig, Tag("gilbert_elliott")]
    | Annotated[RangeLossConfig, Tag("range")] | Annotated[SnrLossConfig, Tag("snr")]
    | Annotated[PluginConfig, Tag("plugin")],
    Discriminator(_kind_tag(LOSS_KINDS)),
]


def _as_list(v: Any) -> Any:
    """A single loss model may be written as a mapping; inside it is always a list."""
    return [v] if isinstance(v, dict | BaseModel) else v


def _single(v: list[Any]) -> Any:
    return v[0] if len(v) == 1 else v


LossSpec = Annotated[list[LossConfig], BeforeValidator(_as_list), PlainSerializer(
    _single, when_used="always"), Field(min_length=1)]


# --- MAC, propagation, PHY -----------------------------------------------------------------
class AlohaConfig(Strict):
    """Pure ALOHA: send as soon as idle."""

    kind: Literal["aloha"] = "aloha"


class TdmaConfig(Strict):
    """One slot per node in agent order."""

    kind: Literal["tdma"]
    slot_s: SlotS = Field(description="s, should be >= airtime + largest propagation delay")
    guard_s: GuardS = Field(0.0, description="s, idle time after each slot")
    offset_s: TimeS = Field(0.0, description="s, start of the first cycle")


class SlottedAlohaConfig(Strict):
    """Slotted ALOHA: send at the start of the next slot."""

    kind: Literal["slotted_aloha"]
    slot_s: SlotS | None = Field(
        None, description="s; null: the largest airtime + guard_s")
    guard_s: GuardS | None = Field(
        None, description="s; null: the largest propagation delay between nodes at the start")


class CsmaConfig(Strict):
    """Listen before talk: back off while an arrival's received level exceeds the threshold."""

    kind: Literal["csma"]
    sense_threshold_db: Annotated[float, Bounds(0, 300, unit="dB re uPa", why=(
        "the received levels of acoustic arrivals"))] = Field(
        100.0, description="dB re uPa: an arrival above this level makes the channel busy")
    backoff_s: tuple[GuardS, GuardS] = Field(
        (0.5, 2.0), description="[MIN, MAX] s of the uniform random backoff")
    max_attempts: Annotated[int, Bounds(1, 1000, integer=True, why=(
        "a packet is given up long before 1000 tries"))] = Field(
        8, description="busy senses before the packet is dropped (cause channel_busy)")

    @field_validator("backoff_s")
    @classmethod
    def _ordered(cls, v: tuple[float, float]) -> tuple[float, float]:
        if v[1] < v[0]:
            raise ValueError(f"backoff_s [{v[0]}, {v[1]}]: MAX is below MIN (expected MIN <= MAX)")
        return v


MAC_KINDS = ("aloha", "slotted_aloha", "tdma", "csma")

MacConfig = Annotated[
    Annotated[AlohaConfig, Tag("aloha")] | Annotated[SlottedAlohaConfig, Tag("slotted_aloha")]
    | Annotated[TdmaConfig, Tag("tdma")] | Annotated[CsmaConfig, Tag("csma")]
    | Annotated[PluginConfig, Tag("plugin")],
    Discriminator(_kind_tag(MAC_KINDS))]


class ConstantSoundSpeed(Strict):
    kind: Literal["constant"]
    value: SoundMps = 1500.0


class MackenzieSoundSpeed(Strict):
    """Mackenzie (1981) from the water's temperature, salinity and depth."""

    kind: Literal["mackenzie"]
    temperature_c: Annotated[float, Bounds(-2, 40, unit="degC", why=(
        "Mackenzie's (1981) range is -2 to 30 degC"))] = 10.0
    salinity_ppt: Annotated[float, Bounds(0, 45, unit="ppt", why=(
        "Mackenzie's (1981) range is 25 to 40 ppt"))] = 35.0
    depth_m: Annotated[float, Bounds(0, 12000, unit="m", why=(
        "Mackenzie's (1981) range is 0 to 8000 m; the deepest sea is 11 km"))] = 10.0


SoundSpeedConfig = (
    SoundMps | Annotated[ConstantSoundSpeed | MackenzieSoundSpeed, Field(discriminator="kind")])


class PhyConfig(Strict):
    """The acoustic link budget shared by ``collisions: sinr`` and unset snr-loss terms."""

    path_loss: PluginName = Field(
        "thorp", description="spreading + Thorp absorption, or a plug-in (MODULE:ATTR)")
    noise: PluginName = Field(
        "wenz", description="Wenz ambient noise (Stojanovic 2007), or a plug-in (MODULE:ATTR)")
    source_level_db: Db = Field(180.0, description="dB re uPa @ 1 m")
    frequency_khz: FreqKhz = 25.0
    bandwidth_khz: BandKhz = 5.0
    spreading: Spreading = 1.5
    shipping: Shipping = 0.5
    wind_mps: WindMps = 5.0
    sinr_threshold_db: Db = Field(8.0, description="ns-3 UanPhyPerGenDefault's default")


class LockOnConfig(Strict):
    """A single-decoder receiver (ns-3 ``UanPhyGen``): an idle receiver locks on to an arrival
    whose SINR at its first bit exceeds ``rx_threshold_db`` and ignores every other arrival
    until that packet ends (they still interfere); the packet is lost if its SINR falls below
    ``sinr_threshold_db`` (default ``comms.phy.sinr_threshold_db``) at any instant."""

    kind: Literal["lock_on"]
    rx_threshold_db: SinrDb = Field(
        10.0, description="dB, SINR needed to acquire (ns-3 UanPhyGen RxThreshold)")
    sinr_threshold_db: SinrDb | None = Field(
        None, description="dB, the PER threshold; default comms.phy.sinr_threshold_db")


def _collisions_tag(v: Any) -> str:
    return "mapping" if isinstance(v, dict | LockOnConfig) else "flag"


CollisionsSpec = Annotated[
    Annotated[bool | Literal["sinr"], Tag("flag")] | Annotated[LockOnConfig, Tag("mapping")],
    Discriminator(_collisions_tag)]
"""``true | false | sinr``, or a receiver model given as a mapping (``{kind: lock_on, ...}``);
tagged so that an error inside the mapping is reported at its own key only."""


class ClocksConfig(Strict):
    """Each node's clock (offset and drift drawn once per node); with clocks set, a delivered
    reception carries the one-way travel-time range its receiver measured (``range_m``)."""

    offset_s_std: Annotated[float, Bounds(0, 10, unit="s", why=(
        "clocks more than seconds apart measure no range"))] = Field(
        0.0, description="s, standard deviation of each node's clock offset")
    drift_ppm_std: Annotated[float, Bounds(0, 1000, unit="ppm", why=(
        "a crystal drifts a few ppm; 1000 ppm is a broken one"))] = Field(
        0.0, description="ppm, standard deviation of each node's clock drift")


class TwoWayConfig(Strict):
    """Two-way travel-time pings (the WHOI Micro-Modem's ``$CCMPC``): each pinger pings its
    peers in turn every ``period_s``; the addressed modem replies ``turnaround_s`` after the
    ping's last bit; the pinger's reply rx record carries the range (``link/ranging.py``)."""

    period_s: PeriodS = Field(10.0, description="s between one pinger's pings")
    pairs: list[tuple[NodeId, NodeId]] | Literal["all"] = Field(
        "all", description="[[PINGER, REPLIER], ...] or all: every ordered pair of nodes")
    turnaround_s: Annotated[float, Bounds(0, 60, unit="s", why=(
        "a modem answers within a minute"))] = Field(
        0.5, description="s, from the ping's last bit to the reply's first (replier's clock)")
    ping_bytes: Annotated[int, Bounds(1, 65535, integer=True, unit="bytes", why=(
        "no acoustic modem's packet is larger than 64 KiB"))] = Field(
        2, description="payload bytes of a ping and of a reply (a Micro-Modem mini-packet: "
                       "13 bits), comms.header_bytes added on air")
    phase: TimeS | Literal["random"] = Field(
        "random", description="s or random: each pinger's first ping (random: U[0, period_s))")


class RangingConfig(Strict):
    """Ranges from the comms: two-way pings, and timing jitter on every measured travel time
    (one-way ranges come with ``comms.clocks``)."""

    two_way: TwoWayConfig | None = Field(None, description="pings between modems (null: none)")
    travel_time_std_s: Annotated[float, Bounds(0, 1, unit="s", why=(
        "a detector off by a second measures no range"))] = Field(
        0.0, description="s, Gaussian jitter on each measured travel time")


class LinkConfig(Strict):
    """Overrides for one directed link."""

    src: NodeId
    dst: NodeId
    loss: LossSpec


class FartherThan(Strict):
    node: NodeId
    m: Annotated[float, Bounds(0, 1e6, lo_open=True, unit="m", why=(
        "1000 km: a hundred times an acoustic modem's range"))] = Field(
        description="m, the range beyond which the window holds")


class WhenConfig(Strict):
    """A condition on the simulated state, checked every ``comms.dropout_check_s`` while the
    run goes; the window holds while it is true (exactly one condition per window)."""

    inside: list[tuple[Coord, Coord]] | None = Field(
        None, description="[[x, y], ...] m: the node is inside this polygon (a shadow zone)")
    depth_below: Annotated[float, Bounds(-12000, 100, unit="m", why=(
        "z from the deepest sea (-11 km) to just above the surface"))] | None = Field(
        None, description="z in m (negative down): the node is deeper, z < depth_below")
    farther_than: FartherThan | None = Field(
        None, description="{node: ID, m: D}: the node is more than D m from that node")
    speed_above: SpeedMps | None = Field(
        None, description="m/s: the node moves faster (self-noise)")

    @model_validator(mode="after")
    def _one(self) -> WhenConfig:
        given = [k for k in ("inside", "depth_below", "farther_than", "speed_above")
                 if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("a condition names exactly one of inside, depth_below, "
                             f"farther_than, speed_above (got {', '.join(given) or 'none'})")
        return self

    @field_validator("inside")
    @classmethod
    def _polygon(cls, v: list[tuple[float, float]] | None) -> Any:
        if v is not None and len(v) < 3:
            raise ValueError(f"a polygon needs at least 3 corners (got {len(v)})")
        return v


WINDOW_EXTRAS = ("offset", "every", "until", "length", "when")
"""The keys of an authored window that resolve away: a resolved window has none of them."""


class DropoutConfig(Strict):
    """A window: ``node`` (with ``mode``) or ``link: [src, dst]``; ``end`` omitted = open.

    ``length`` is an alternative to ``end`` (0 = no window, so a sweep can scale a silence
    from nothing); ``offset`` shifts the window; ``every`` repeats it (copies start every
    ``every`` s while before ``until``, default the end of the run); ``when`` makes it hold while
    a condition on the simulated state holds instead (``scenario/schedule.py``).
    """

    node: NodeId | None = None
    link: tuple[NodeId, NodeId] | None = None
    start: TimeS = 0.0
    end: TimeS | None = None
    mode: Literal["tx", "rx", "both"] | None = None
    length: TimeS | None = Field(None, description="s, instead of end")
    offset: OffsetS = Field(0.0, description="s, added to start and end")
    every: PeriodS | None = Field(None, description="s, repeat period")
    until: TimeS | None = Field(None, description="s, no copy starts at or after it")
    when: WhenConfig | None = None

    @field_validator("end")
    @classmethod
    def _after_start(cls, v: float | None, info: ValidationInfo) -> float | None:
        start = info.data.get("start")
        if v is not None and start is not None and v <= start:
            raise ValueError(f"ends ({v}) before it starts ({start}) (expected end > start)")
        return v

    @model_serializer(mode="wrap")
    def _lean(self, handler: Any) -> Any:
        # a resolved window is written as node/link, start, end, mode only
        data = handler(self)
        if isinstance(data, dict):
            for key in WINDOW_EXTRAS:
                if data.get(key) in (None, 0.0):
                    data.pop(key, None)
        return data

    @model_validator(mode="after")
    def _shape(self) -> DropoutConfig:
        if (self.node is None) == (self.link is None):
            raise ValueError("a dropout names exactly one of node or link (expected node: ID or "
                             "link: [SRC, DST])")
        if self.link is not None and self.mode is not None:
            raise ValueError("mode applies to node windows only (expected no mode with link)")
        if self.link is not None and self.link[0] == self.link[1]:
            raise ValueError(f"link [{self.link[0]}, {self.link[1]}] joins a node to itself "
                             "(expected two different nodes)")
        if self.end is not None and self.length is not None:
            raise ValueError("give end or length, not both")
        if self.until is not None and self.every is None:
            raise ValueError("until goes with every")
        if self.every is not None and self.end is None and self.length is None:
            raise ValueError("a repeating window needs an end or a length")
        if self.every is not None and self.length is not None and self.length > self.every:
            raise ValueError(f"length ({self.length}) is longer than every ({self.every})")
        if self.every is not None and self.end is not None and (
                self.end - self.start > self.every):
            raise ValueError(f"the window ({self.end - self.start:g} s) is longer than every "
                             f"({self.every})")
        if self.when is not None:
            if self.node is None:
                raise ValueError("a conditional window is a node window (expected node: ID)")
            if self.every is not None or self.offset or self.length is not None:
                raise ValueError("a conditional window takes no offset, every or length")
        return self

    @property
    def resolved(self) -> bool:
        """Whether the window is explicit already (no offset, repetition, length or
        condition)."""
        return (self.when is None and self.every is None and self.length is None
                and not self.offset)


class ScheduleFileConfig(Strict):
    """``{file: PATH}``: the windows of a schedule file (YAML list or CSV), shifted by
    ``offset`` and repeated ``every`` s until ``until``."""

    file: str = Field(description="relative to the scenario file's folder (then the current "
                                  "folder)")
    offset: OffsetS = 0.0
    every: PeriodS | None = None
    until: TimeS | None = None

    @model_validator(mode="after")
    def _until(self) -> ScheduleFileConfig:
        if self.until is not None and self.every is None:
            raise ValueError("until goes with every")
        return self


def _entry_kind(v: Any) -> str:
    if isinstance(v, ScheduleFileConfig) or (isinstance(v, dict) and "file" in v):
        return "schedule file"
    return "dropout window"


DropoutEntry = Annotated[
    Annotated[DropoutConfig, Tag("dropout window")]
    | Annotated[ScheduleFileConfig, Tag("schedule file")],
    Discriminator(_entry_kind)]


class OutageConfig(Strict):
    """A random outage generator: each listed node alternates exponential on (talking) and off
    (silent) periods with the given means; expanded into explicit dropout windows."""

    kind: Literal["exponential"] = "exponential"
    nodes: list[NodeId] | Literal["all"] = "all"
    mean_on_s: Annotated[float, Bounds(1e-3, MAX_DURATION_S, unit="s", why=(
        "windows are kept to the microsecond"))] = Field(
        description="mean time between outages (s)")
    mean_off_s: Annotated[float, Bounds(1e-3, MAX_DURATION_S, unit="s", why=(
        "windows are kept to the microsecond"))] = Field(description="mean outage length (s)")
    mode: Literal["tx", "rx", "both"] = "tx"
    start: TimeS = 0.0
    end: TimeS | None = None


MODEM_KEYS = ("byte_rate", "preamble_s", "frame_bytes", "frames_per_packet", "fer_curve")
"""The keys a ``comms.modem`` preset fills when the scenario leaves them out."""


def _modem_names() -> tuple[str, ...]:
    from acomms_sim.link.modems import MODEMS

    return tuple(MODEMS)


class CommsConfig(Strict):
    """The acoustic link layer."""

    byte_rate: Annotated[float, Bounds(0.01, 1e5, unit="bytes/s", why=(
        "ten times the fastest acoustic modem (about 80 kbit/s)"))] = Field(
        100.0, description="bytes/s on air")
    header_bytes: Annotated[int, Bounds(0, 65535, integer=True, unit="bytes", why=(
        "no acoustic modem's header is larger than 64 KiB"))] = 0
    preamble_s: Annotated[float, Bounds(0, 60, unit="s", why=(
        "a minute of preamble is more than any modem uses"))] = 0.0
    sound_speed: SoundSpeedConfig = 1500.0
    broadcast_period: Annotated[float, Bounds(0.01, 86400, unit="s", why=(
        "from 100 packets/s per node (beyond any acoustic modem) to one a day"))] = 1.0
    broadcast_phase: TimeS | Literal["random"] = "random"
    jitter: TimeS = 0.0
    frame_bytes: Annotated[int, Bounds(1, 65535, integer=True, unit="bytes", why=(
        "no acoustic modem's frame is larger than 64 KiB"))] | None = None
    modem: str | None = Field(
        None, description="a preset (acomms-sim modems) filling byte_rate, preamble_s, "
        "frame_bytes, frames_per_packet and fer_curve where they are not given")
    frames_per_packet: Annotated[int, Bounds(1, 64, integer=True, why=(
        "the Micro-Modem's largest packet is 8 frames"))] | None = Field(
        None, description="frames of frame_bytes a packet may hold (null: 1)")
    fer_curve: list[tuple[Db, Prob]] | None = Field(
        None, description="[[snr_db, fer], ...]: each frame lost with this probability at "
        "its SNR (increasing SNR, interpolated linearly)")
    traffic: PluginName = Field("periodic", description=(
        "periodic, poisson, or a plug-in (MODULE:ATTR or a registered name)"))
    message_encoding: PluginName = Field("compact", description=(
        "compact (11 bytes), float64 (32 bytes), or a plug-in (MODULE:ATTR or a registered "
        "name)"))
    payload_noise_var: Annotated[float, Bounds(0, 1e6, unit="m^2", why=(
        "a 1 km standard deviation: noise that drowns any position"))] = 0.0
    mac: MacConfig = AlohaConfig()
    collisions: CollisionsSpec = True
    half_duplex: bool = True
    loss: LossSpec = [NoneLossConfig()]
    links: list[LinkConfig] = []
    dropouts: list[DropoutEntry] = []
    dropout_check_s: Annotated[float, Bounds(1e-3, 3600, unit="s", why=(
        "from every millisecond to every hour"))] = Field(
        0.1, description="s, how often conditional (when:) windows are checked")
    outages: list[OutageConfig] = []
    queue_size: Annotated[int, Bounds(1, 10000, integer=True, unit="packets", why=(
        "a modem buffers at most thousands of packets"))] = 16
    ack_bytes: Annotated[int, Bounds(1, 64, integer=True, unit="bytes", why=(
        "an acknowledgement names one packet"))] = Field(
        2, description="payload bytes of an ARQ acknowledgement (on air: + header_bytes)")
    phy: PhyConfig = PhyConfig()
    clocks: ClocksConfig | None = Field(
        None, description="node clocks for one-way travel-time ranging (null: no ranges)")
    ranging: RangingConfig = RangingConfig()

    @model_validator(mode="before")
    @classmethod
    def _preset(cls, data: Any) -> Any:
        # The preset's values are defaults: keys written beside it win.
        if isinstance(data, dict) and isinstance(data.get("modem"), str):
            from acomms_sim.link.modems import MODEMS

            preset = MODEMS.get(data["modem"])
            if preset is not None:
                values = {key: getattr(preset, key) for key in MODEM_KEYS}
                values["fer_curve"] = [list(p) for p in preset.fer_curve]
                return {**values, **data}
        return data

    @field_validator("modem")
    @classmethod
    def _known_modem(cls, v: str | None) -> str | None:
        import difflib

        names = _modem_names()
        if v is not None and v not in names:
            close = difflib.get_close_matches(v, names, n=1)
            raise ValueError(f"unknown modem {v!r}" + (f"; did you mean {close[0]!r}?" if close
                                                       else "")
                             + f" (expected one of: {', '.join(names)})")
        return v

    @field_validator("fer_curve")
    @classmethod
    def _fer_increasing(cls, v: list[tuple[float, float]] | None) -> Any:
        return _curve(v, "FER")

    @model_validator(mode="after")
    def _jitter(self) -> CommsConfig:
        if self.jitter >= self.broadcast_period:
            raise ValueError(f"jitter ({self.jitter}) must be shorter than broadcast_period "
                             f"({self.broadcast_period}) (expected jitter < broadcast_period)")
        return self


# --- agents, target, the rest --------------------------------------------------------------
class BehaviourConfig(BaseModel):
    """An agent behaviour (``acomms_sim.agent.behaviour``): ``kind`` names it (``paper``, a
    plug-in's ``MODULE:ATTR`` or a registered name), the other keys are its parameters,
    validated by the behaviour's own ``Params`` model when the scenario is loaded. Written as
    the name alone when it takes no parameters."""

    model_config = ConfigDict(frozen=True, extra="allow")

    kind: PluginName = "paper"


def _behaviour_in(v: Any) -> Any:
    return {"kind": v} if isinstance(v, str) else v


def _behaviour_out(v: BehaviourConfig) -> Any:
    extra = dict(v.model_extra or {})
    return {"kind": v.kind, **extra} if extra else v.kind


BehaviourSpec = Annotated[BehaviourConfig, BeforeValidator(_behaviour_in),
                          PlainSerializer(_behaviour_out, when_used="always")]
"""``NAME`` or ``{kind: NAME, PARAM: VALUE, ...}``."""

VehicleKind = Literal["odysseus", "static"]


class AgentConfig(Strict):
    id: NodeId
    start: Vec3 | None = Field(None, description="[x, y, z] m; default: on the circle")
    vehicle: VehicleKind = "odysseus"
    broadcast_phase: TimeS | Literal["random"] | None = None
    heading_deg: Annotated[float, Bounds(-360, 360, unit="deg", why=(
        "a compass heading, within one turn either way"))] | None = Field(
        None, description="compass heading at the start (0 = north, 90 = east); default: "
                          "facing the target")
    behaviour: BehaviourSpec | None = Field(
        None, description="this agent's behaviour; default: agents.behaviour")


class AgentsConfig(Strict):
    """``count`` agents auv1..auvN evenly on the tracking circle, or an explicit ``list``."""

    count: Annotated[int, Bounds(1, MAX_AGENTS, integer=True, unit="agents", why=(
        "each agent runs a filter per peer, N^2 in all"))] | None = None
    vehicle: VehicleKind = "odysseus"
    list: builtins.list[AgentConfig] | None = None
    behaviour: BehaviourSpec = Field(
        BehaviourConfig(), description="the agents' behaviour: paper, or a plug-in "
                                       "(MODULE:ATTR or a registered name)")

    @model_validator(mode="after")
    def _one(self) -> AgentsConfig:
        if (self.count is None) == (self.list is None):
            raise ValueError("give exactly one of agents.count or agents.list (expected count: "
                             "N or list: [...])")
        if self.list is not None:
            ids = [a.id for a in self.list]
            dup = sorted({i for i in ids if ids.count(i) > 1})
            if dup:
                raise ValueError(f"duplicate agent ids: {dup} (expected each id once)")
            if "target" in ids:
                raise ValueError("'target' is reserved for the tracked target (expected another "
                                 "id)")
            if not ids:
                raise ValueError("agents.list is empty (expected at least one agent)")
        return self

    def ids(self) -> builtins.list[str]:
        """Agent ids in agent order."""
        if self.list is not None:
            return [a.id for a in self.list]
        return [f"auv{k + 1}" for k in range(self.count or 0)]

    def behaviours(self) -> builtins.list[BehaviourConfig]:
        """Each agent's behaviour, in agent order."""
        if self.list is not None:
            return [a.behaviour or self.behaviour for a in self.list]
        return [self.behaviour] * (self.count or 0)


class Segment(Strict):
    duration: PeriodS
    speed: SpeedMps
    heading_deg: Annotated[float, Bounds(-360, 360, unit="deg", why=(
        "a compass heading, within one turn either way"))] | None = Field(
        None, description="compass; omitted: keep the current one")
    turn_rate_deg_s: TurnDegS = 0.0


class TargetMotion(Strict):
    """The target's path: still | segments | waypoints | random."""

    kind: Literal["still", "segments", "waypoints", "random"] = "still"
    segments: list[Segment] = []
    waypoints: list[Vec3] = []
    speed: SpeedMps = 0.5
    max_speed: Annotated[float, Bounds(0, 14, lo_open=True, unit="m/s", why=(
        "the fastest AUVs and marine animals stay below 14 m/s (27 knots)"))] = 1.0
    max_turn_rate_deg_s: Annotated[float, Bounds(0, 180, lo_open=True, unit="deg/s", why=(
        "at most half a turn a second"))] = 10.0
    mean_speed: SpeedMps = 0.5
    reversion_s: PeriodS = 30.0

    @model_validator(mode="after")
    def _needs(self) -> TargetMotion:
        if self.kind == "segments" and not self.segments:
            raise ValueError("kind segments needs a non-empty segments list (expected segments: "
                             "[...])")
        if self.kind == "waypoints" and not self.waypoints:
            raise ValueError("kind waypoints needs a non-empty waypoints list (expected "
                             "waypoints: [...])")
        if self.kind == "random" and self.max_speed < self.mean_speed:
            raise ValueError(f"max_speed ({self.max_speed}) is below mean_speed "
                             f"({self.mean_speed}) (expected max_speed >= mean_speed)")
        return self


class TargetConfig(Strict):
    start: Vec3 = (0.0, 0.0, -10.0)
    motion: TargetMotion = TargetMotion()


class FormationConfig(Strict):
    radius: Annotated[float, Bounds(1e-3, 1e4, unit="m", why=(
        "from co-located comms nodes to a circle beyond acoustic range"))] = Field(
        10.0, description="m, the tracking circle")
    strategy: PluginName = Field("paper_score", description=(
        "paper_score, assignment, or a plug-in (MODULE:ATTR or a registered name)"))
    rate_hz: Annotated[float, Bounds(1e-3, 100, unit="Hz", why=(
        "the planner needs fresh estimates; the paper plans at 1 Hz"))] = 1.0
    candidates: Annotated[int, Bounds(3, 3600, integer=True, why=(
        "one candidate per 0.1 deg of the circle at most"))] = 72
    spacing_weight: Annotated[float, Bounds(0, 1e6, why="a weight, relative to the radial term")
                              ] = Field(2.0, description="paper_score: weight of the clearance "
                                                         "term")
    collision_distance: Annotated[float, Bounds(0, 100, lo_open=True, unit="m", why=(
        "bodies closer than 100 m are not colliding"))] = 1.0
    agreement_tolerance_deg: Annotated[float, Bounds(0, 180, lo_open=True, unit="deg", why=(
        "angles on a circle differ by at most 180 deg"))] = Field(
        10.0, description="two agents agree when every slot they compute is this close")
    gap_tolerance_deg: Annotated[float, Bounds(0, 360, lo_open=True, unit="deg", why=(
        "a gap on a circle exceeds 360/N by less than 360 deg"))] = Field(
        45.0, description="coverage is lost while the largest angular gap between neighbours "
                          "exceeds 360/N by more than this for 10 s in a row")


Noise = Annotated[float, Bounds(1e-9, 1e3, why=(
    "a process noise intensity: zero makes the filter overconfident, 1000 ignores the model"))]


class EstimationConfig(Strict):
    motion_model: PluginName = Field(
        "closed_loop", description="closed_loop: the paper's f(), the peer's own dynamics "
                                   "under its autopilot; constant_velocity: the alternative; "
                                   "or a plug-in (MODULE:ATTR or a registered name)")
    predict_step_s: Annotated[float, Bounds(1e-3, 10, unit="s", why=(
        "a step shorter than 1 ms costs work and buys nothing at AUV speeds"))] = Field(
        0.05, description="s, the estimators' prediction step (the paper: 0.05 s, coarser "
                          "than the plant's)")
    predict_method: Literal["euler", "rk4"] = Field(
        "euler", description="closed_loop: how each prediction step is integrated (the "
                             "plant always uses rk4)")
    process_noise: Noise = Field(0.05, description="m^2/s^3, acceleration noise of the EKFs")
    target_process_noise: Noise = Field(0.5, description="m^2/s^3, of the target tracker")
    closed_loop_noise: Noise = Field(0.15, description="m^2/s, closed_loop model's random walk")
    use_ranges: bool = Field(
        False, description="feed the ranges the comms measure (comms.clocks: one-way; "
                           "comms.ranging.two_way: pings) to the EKF bank")
    range_std_m: Annotated[float, Bounds(1e-4, 1e4, unit="m", why=(
        "from a tenth of a millimetre to 10 km"))] | None = Field(
        None, description="m, a range's standard deviation in the EKF besides the receiver's "
                          "navigation error (null: from comms.clocks and the jitter)")

    @model_validator(mode="before")
    @classmethod
    def _dt_alias(cls, data: Any) -> Any:
        # ``dt`` was this key's first spelling: it keeps working (CHANGELOG.md)
        if isinstance(data, dict) and "dt" in data:
            if "predict_step_s" in data:
                raise ValueError("dt and predict_step_s are the same key (dt is the old "
                                 "spelling): give only predict_step_s")
            data = {("predict_step_s" if k == "dt" else k): v for k, v in data.items()}
        return data


SensorM = Annotated[float, Bounds(0, 1000, unit="m", why="a sensor error below 1 km")]


class SensingConfig(Strict):
    """What each agent measures: the target's pinger and its own navigation fix."""

    pinger_rate_hz: Annotated[float, Bounds(1e-3, 100, unit="Hz", why=(
        "an acoustic pinger pings at most tens of times a second"))] = 1.0
    pinger_noise_m: SensorM = Field(0.3, description="m, per axis, of the relative fix")
    nav_error_m: SensorM = Field(0.2, description="m, per axis, of the DVL-aided position")
    nav_correlation_s: PeriodS = Field(60.0, description="s, correlation time of the nav error")


class OutputConfig(Strict):
    state_rate: Annotated[float, Bounds(1e-3, 1000, unit="Hz", why=(
        "states are sampled at control steps; the autopilot runs at most at 1000 Hz"))] = Field(
        10.0, description="Hz at which states.parquet is sampled")


# --- user-defined messages (CONTRACT.md, Additions: messages) ------------------------------
FieldValue = Annotated[float, Bounds(-1e12, 1e12, why=(
    "a field's bounds, in its own units: beyond any quantity a vehicle reports"))]
FieldName = Annotated[str, AfterValidator(lambda v: _ident(v, "a field name"))]
MessageName = Annotated[str, AfterValidator(lambda v: _ident(v, "a message name"))]


def _ident(value: str, what: str) -> str:
    if not NODE_ID.fullmatch(value):
        shown = value if len(value) <= 70 else value[:67] + "..."
        raise ValueError(f"{shown!r} is not {what} (expected a letter, then up to 63 letters, "
                         "digits, '_', '.' or '-')")
    return value


class NumericFieldConfig(Strict):
    """A bounded fixed-point field: ``ceil(log2((max - min) / resolution + 1))`` bits (DCCL)."""

    name: FieldName
    min: FieldValue
    max: FieldValue
    resolution: Annotated[float, Bounds(0, 1e12, lo_open=True, why=(
        "a step within the widest bounds"))] = Field(description="the field's step")

    @model_validator(mode="after")
    def _ordered(self) -> NumericFieldConfig:
        if self.min >= self.max:
            raise ValueError(f"min ({self.min:g}) is not below max ({self.max:g}) (expected "
                             "min < max)")
        if self.resolution > self.max - self.min:
            raise ValueError(f"resolution {self.resolution:g} is larger than the range "
                             f"max - min = {self.max - self.min:g} (expected resolution <= "
                             "max - min)")
        return self


class EnumFieldConfig(Strict):
    """An enumerated field: ``ceil(log2(len(enum)))`` bits (DCCL's enumeration codec)."""

    name: FieldName
    enum: Annotated[list[Annotated[str, Field(min_length=1, max_length=200)]],
                    Field(max_length=65536)]

    @field_validator("enum")
    @classmethod
    def _values(cls, v: list[str]) -> list[str]:
        if not v:
            raise ValueError("the enum is empty (expected at least one value)")
        dup = sorted({x for x in v if v.count(x) > 1})
        if dup:
            raise ValueError(f"enum values repeat: {dup} (expected each value once)")
        return v


def _field_tag(v: Any) -> str:
    has = v.keys() if isinstance(v, dict) else vars(v) if isinstance(v, BaseModel) else ()
    return "enum" if "enum" in has else "numeric"


MessageFieldConfig = Annotated[
    Annotated[NumericFieldConfig, Tag("numeric")] | Annotated[EnumFieldConfig, Tag("enum")],
    Discriminator(_field_tag)]

POSITION_KIND = "position"
"""The built-in own-position broadcast: a ``messages:`` entry of this name sets its queue
policy only (its fields are ``comms.message_encoding``'s, its period ``broadcast_period``)."""
RESERVED_KINDS = ("ack",)
"""Kinds a message may not be called (ARQ's acknowledgements)."""
POSITION_KEYS = frozenset({"name", "priority", "ttl_s", "replace"})


class MessageConfig(Strict):
    """A message type, DCCL-style: bit-packed bounded fields, sent periodically or on demand,
    queued by priority, ttl and replacement (Goby's queue), optionally acknowledged (ARQ)."""

    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True,
                              serialize_by_alias=True)

    name: MessageName
    fields: list[MessageFieldConfig] = Field([], max_length=1000)
    from_: Literal["all"] | NodeId | list[NodeId] = Field(
        "all", alias="from", description="the nodes that send it: all, an ID or [IDs]")
    period_s: PeriodS | None = Field(None, description="s between messages (or on_demand)")
    on_demand: bool = Field(False, description="sent by the agent (MessageEndpoint.send)")
    phase_s: TimeS | Literal["random"] = Field(
        "random", description="s of the first periodic message; random: U[0, period_s)")
    priority: Annotated[float, Bounds(-1e6, 1e6, why="a rank among message kinds")] = Field(
        0.0, description="the queue sends the highest first (position: 0)")
    ttl_s: PeriodS | None = Field(
        None, description="s after generation at which a queued message is dropped")
    replace: Literal["newest", "none"] = Field(
        "none", description="newest: a new message replaces the queued one of its kind")
    dst: Literal["broadcast"] | NodeId = "broadcast"
    ack: bool = Field(False, description="acknowledged delivery (stop-and-wait ARQ)")
    max_attempts: Annotated[int, Bounds(1, 100, integer=True, why=(
        "ARQ gives up long before 100 transmissions"))] = 4
    timeout_s: PeriodS | None = Field(
        None, description="s to wait for an ACK; null: 2 x largest delay + both airtimes")

    @model_validator(mode="after")
    def _consistent(self) -> MessageConfig:
        if self.name == POSITION_KIND:
            # by value, not by the keys given: the resolved scenario writes every default
            changed = [k for k, f in type(self).model_fields.items()
                       if k not in POSITION_KEYS and getattr(self, k) != f.default]
            if changed:
                bad = "from" if changed[0] == "from_" else changed[0]
                raise ValueError(f"the built-in position message takes only priority, ttl_s "
                                 f"and replace, not {bad} (expected its fields from "
                                 "comms.message_encoding and its period from "
                                 "comms.broadcast_period)")
            return self
        if self.name in RESERVED_KINDS:
            raise ValueError(f"{self.name!r} is reserved for acknowledgements (expected "
                             "another name)")
        if not self.fields:
            raise ValueError("a message needs fields (expected fields: [{name, min, max, "
                             "resolution} | {name, enum: [...]}, ...])")
        names = [f.name for f in self.fields]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"field names repeat: {dup} (expected each name once)")
        if (self.period_s is None) == (not self.on_demand):
            raise ValueError("give exactly one of period_s and on_demand: true (expected "
                             "period_s: S or on_demand: true)")
        if self.ack and self.dst == "broadcast":
            raise ValueError("ack: true on a broadcast (expected dst: ID, one node that "
                             "acknowledges, or ack: false)")
        return self

    def senders(self, ids: builtins.list[str]) -> builtins.list[str]:
        """The nodes that send it, in agent order (``all`` leaves out its destination)."""
        if self.from_ == "all":
            return [i for i in ids if i != self.dst]
        wanted = {self.from_} if isinstance(self.from_, str) else set(self.from_)
        return [i for i in ids if i in wanted]


class Scenario(Strict):
    """A whole scenario file."""

    version: Literal[1] = 1
    name: Name = "scenario"
    description: Annotated[str, Field(max_length=100_000)] = ""
    seed: Annotated[int, Bounds(0, 2**63 - 1, integer=True, why=(
        "a 64-bit seed for numpy's SeedSequence"))] = 1
    duration: PeriodS = 400.0
    target: TargetConfig | None = None
    agents: AgentsConfig
    vehicle: VehicleConfig = VehicleConfig()
    control: ControlConfig = ControlConfig()
    estimation: EstimationConfig = EstimationConfig()
    sensing: SensingConfig = SensingConfig()
    formation: FormationConfig = FormationConfig()
    comms: CommsConfig = CommsConfig()
    messages: list[MessageConfig] = Field([], max_length=1000, description=(
        "user-defined message kinds (DCCL-style fields; Goby queue semantics; ARQ)"))
    output: OutputConfig = OutputConfig()


# --- checks across sections ----------------------------------------------------------------
Loc = tuple[str | int, ...]


def encoded_size_bytes(encoding: str) -> int:
    """Bytes of the own-position message in ``encoding`` (0 for a plug-in that does not
    resolve: the plug-in check reports it)."""
    from acomms_sim.scenario.build import encoding_of

    try:
        return int(encoding_of(encoding).size_bytes())
    except Exception:  # a name that does not resolve, or a plug-in's own code failing
        return 0


def unknown_nodes(data: Any) -> list[tuple[Loc, str]]:
    """Links and dropouts naming nodes the agents section does not define, read from raw
    (not yet valid) data, so these errors are reported together with the schema's."""
    if not isinstance(data, dict):
        return []
    agents = data.get("agents")
    comms = data.get("comms")
    if not isinstance(agents, dict) or not isinstance(comms, dict):
        return []
    if isinstance(agents.get("list"), list):
        ids = [str(a.get("id")) for a in agents["list"] if isinstance(a, dict)]
    elif (isinstance(agents.get("count"), int) and not isinstance(agents["count"], bool)
          and 1 <= agents["count"] <= MAX_AGENTS):  # never build 10**30 ids
        ids = [f"auv{k + 1}" for k in range(agents["count"])]
    else:
        return []
    hint = f"(expected one of {', '.join(ids)})"
    out: list[tuple[Loc, str]] = []
    messages = data.get("messages")
    for i, m in enumerate(messages if isinstance(messages, list) else []):
        if not isinstance(m, dict):
            continue
        dst = m.get("dst")
        if isinstance(dst, str) and dst != "broadcast" and dst not in ids:
            out.append((("messages", i, "dst"), f"unknown node {dst!r} {hint}"))
        src = m.get("from")
        for j, name in (enumerate(src) if isinstance(src, list) else [(None, src)]):
            if isinstance(name, str) and name != "all" and name not in ids:
                out.append((("messages", i, "from") + (() if j is None else (j,)),
                            f"unknown node {name!r} {hint}"))
    for section, keys in (("links", ("src", "dst")), ("dropouts", ("node",))):
        items = comms.get(section)
        for i, item in enumerate(items if isinstance(items, list) else []):
            if not isinstance(item, dict):
                continue
            for key in keys:
                name = item.get(key)
                if isinstance(name, str) and name not in ids:
                    out.append((("comms", section, i, key), f"unknown node {name!r} {hint}"))
            when = item.get("when") if section == "dropouts" else None
            far = when.get("farther_than") if isinstance(when, dict) else None
            name = far.get("node") if isinstance(far, dict) else None
            if isinstance(name, str) and name not in ids:
                out.append((("comms", section, i, "when", "farther_than", "node"),
                            f"unknown node {name!r} {hint}"))
            link = item.get("link") if section == "dropouts" else None
            for j, name in enumerate(link if isinstance(link, list) else []):
                if isinstance(name, str) and name not in ids:
                    out.append((("comms", section, i, "link", j),
                                f"unknown node {name!r} {hint}"))
    return out


def cross_check(s: Scenario) -> tuple[list[tuple[Loc, str]], list[tuple[Loc, str]]]:
    """Errors and warnings that need more than one section, each with its key path."""
    errors: list[tuple[Loc, str]] = []
    warnings: list[tuple[Loc, str]] = []
    ids = s.agents.ids()
    known = set(ids)
    hint = f"(expected one of {', '.join(ids)})"
    c = s.comms
    errors.extend(unknown_nodes(s.model_dump(mode="json")))
    first_link: dict[tuple[str, str], int] = {}
    for i, link in enumerate(c.links):
        if link.src == link.dst:
            errors.append((("comms", "links", i), "a link joins a node to itself (expected two "
                                                  "different nodes)"))
        elif (link.src, link.dst) in first_link:
            errors.append((("comms", "links", i), (
                f"a second override of the link {link.src} -> {link.dst} (expected one entry "
                f"per directed link; the first is comms.links.{first_link[link.src, link.dst]})"
            )))
        else:
            first_link[link.src, link.dst] = i
    for i, d in enumerate(c.dropouts):
        if isinstance(d, DropoutConfig) and d.start + d.offset >= s.duration and d.when is None:
            warnings.append((("comms", "dropouts", i, "start"),
                             f"starts at {d.start} s, after the run ends ({s.duration} s)"))
    for i, o in enumerate(c.outages):
        if o.nodes != "all":
            for j, n in enumerate(o.nodes):
                if n not in known:
                    errors.append((("comms", "outages", i, "nodes", j),
                                   f"unknown node {n!r} {hint}"))
        if o.end is not None and o.end <= o.start:
            errors.append((("comms", "outages", i, "end"),
                           f"ends ({o.end}) before it starts ({o.start}) (expected end > start)"))
        n_nodes = len(ids) if o.nodes == "all" else len(o.nodes)
        span = max(0.0, min(s.duration, o.end if o.end is not None else s.duration) - o.start)
        expected = n_nodes * span / (o.mean_on_s + o.mean_off_s)
        if expected > MAX_OUTAGE_WINDOWS:
            errors.append((("comms", "outages", i), (
                f"would draw about {expected:.3g} dropout windows (expected at most "
                f"{MAX_OUTAGE_WINDOWS}: longer mean_on_s / mean_off_s)")))
    errors.extend(_rate_checks(s))
    errors.extend(_ranging_checks(s))
    message_errors, message_warnings = _message_checks(s)
    errors.extend(message_errors)
    warnings.extend(message_warnings)
    size = encoded_size_bytes(c.message_encoding)
    if c.message_encoding == "compact":
        from acomms_sim.link.packet import POSITION_FIELDS

        bounds = {f.name: (f.minimum, f.maximum) for f in POSITION_FIELDS}
        if s.duration > bounds["t"][1]:
            errors.append((("duration",), f"the compact message's time stamp covers "
                           f"{bounds['t'][1]:g} s (expected <= {bounds['t'][1]:g}, or "
                           "comms.message_encoding: float64)"))
        for agent_id, p in start_positions(s).items():
            for axis, v in zip("xyz", p, strict=True):
                lo, hi = bounds[axis]
                if not lo <= v <= hi:
                    errors.append((("agents",), f"{agent_id} starts at {axis} = {v:g}, outside "
                                   f"the compact message's [{lo:g}, {hi:g}] (expected inside, "
                                   "or comms.message_encoding: float64)"))
    frames = c.frames_per_packet or 1
    if c.frame_bytes is not None and c.frame_bytes * frames < size:
        room = (f"a {c.frame_bytes}-byte frame (expected >= {size})" if frames == 1 else
                f"a packet of {frames} {c.frame_bytes}-byte frames (expected frame_bytes x "
                f"frames_per_packet >= {size})")
        errors.append((("comms", "frame_bytes"),
                       f"a {c.message_encoding} position message is {size} bytes and does not "
                       f"fit {room}"))
    if c.frames_per_packet is not None and c.frame_bytes is None:
        errors.append((("comms", "frames_per_packet"),
                       "frames_per_packet needs frame_bytes (expected comms.frame_bytes, or a "
                       "comms.modem that sets it)"))
    if isinstance(c.mac, TdmaConfig):
        payload = payload_bytes(c)
        airtime = (c.header_bytes + payload) / c.byte_rate + c.preamble_s
        need = airtime + max_span_m(s) / sound_speed_of(c.sound_speed)
        if c.mac.slot_s < need - 1e-12:
            warnings.append((("comms", "mac", "slot_s"),
                             f"slot_s {c.mac.slot_s} s is shorter than airtime {airtime:.4g} s + "
                             f"largest propagation delay: {need:.4g} s; packets may collide"))
        frame = len(ids) * (c.mac.slot_s + c.mac.guard_s)
        if frame > c.broadcast_period * (1 + 1e-9):
            warnings.append((("comms", "mac"),
                             f"a TDMA cycle ({frame:.4g} s) is longer than broadcast_period "
                             f"({c.broadcast_period} s): queues will fill"))
    return errors, warnings


def ranging_pairs(s: Scenario) -> builtins.list[tuple[str, str]]:
    """The (pinger, replier) pairs of ``comms.ranging.two_way`` (none without it)."""
    tw = s.comms.ranging.two_way
    if tw is None:
        return []
    ids = s.agents.ids()
    return ([(a, b) for a in ids for b in ids if a != b] if tw.pairs == "all"
            else [(a, b) for a, b in tw.pairs])


def _ranging_checks(s: Scenario) -> builtins.list[tuple[Loc, str]]:
    """Pairs naming unknown nodes, a node pinging itself, and ranges asked for but never
    measured."""
    out: builtins.list[tuple[Loc, str]] = []
    ids = s.agents.ids()
    r = s.comms.ranging
    tw = r.two_way
    if tw is not None and tw.pairs != "all":
        seen: dict[tuple[str, str], int] = {}
        for i, pair in enumerate(tw.pairs):
            for j, name in enumerate(pair):
                if name not in ids:
                    out.append((("comms", "ranging", "two_way", "pairs", i, j),
                                f"unknown node {name!r} (expected one of {', '.join(ids)})"))
            if pair[0] == pair[1]:
                out.append((("comms", "ranging", "two_way", "pairs", i),
                            f"{pair[0]} pings itself (expected two different nodes)"))
            elif pair in seen:
                out.append((("comms", "ranging", "two_way", "pairs", i),
                            f"the pair [{pair[0]}, {pair[1]}] again (first at "
                            f"comms.ranging.two_way.pairs.{seen[pair]})"))
            else:
                seen[pair] = i
    if tw is not None and not ranging_pairs(s):
        out.append((("comms", "ranging", "two_way", "pairs"),
                    "no pairs to ping (expected two nodes or more)"))
    measured = s.comms.clocks is not None or tw is not None
    if r.travel_time_std_s > 0 and not measured:
        out.append((("comms", "ranging", "travel_time_std_s"),
                    "no travel time is measured (expected comms.clocks or "
                    "comms.ranging.two_way)"))
    if s.estimation.use_ranges and not measured:
        out.append((("estimation", "use_ranges"),
                    "no ranges are measured (expected comms.clocks for one-way ranges or "
                    "comms.ranging.two_way for pings)"))
    return out


MAX_OUTAGE_WINDOWS = 100_000
"""The most dropout windows the random outage generators may draw in one run."""


def _rate_checks(s: Scenario) -> list[tuple[Loc, str]]:
    """What the vehicle agents' control loop can do: every periodic task runs at control steps,
    so no task may ask for a faster rate (it would be silently slowed), the closed-loop
    estimator steps whole control periods, the LQR autopilot must exist for the vehicle, and
    its thrusters must hold its depth."""
    kinds = ([a.vehicle for a in s.agents.list] if s.agents.list is not None
             else [s.agents.vehicle])
    if all(k == "static" for k in kinds):
        return []
    out: list[tuple[Loc, str]] = []
    rate = s.control.rate_hz
    for loc, value, default in (
            (("output", "state_rate"), s.output.state_rate, OutputConfig().state_rate),
            (("formation", "rate_hz"), s.formation.rate_hz, FormationConfig().rate_hz),
            (("sensing", "pinger_rate_hz"), s.sensing.pinger_rate_hz,
             SensingConfig().pinger_rate_hz)):
        if value > rate * (1 + 1e-9):
            # point at the key the file sets: the fast rate, or else the slow control rate
            name = ".".join(loc)
            loc = loc if value != default else ("control", "rate_hz")
            out.append((loc, f"{name} ({value:g} Hz) is faster than the autopilot's "
                             f"control.rate_hz ({rate:g} Hz), at whose steps it runs (expected "
                             f"{name} <= {rate:g} Hz)"))
    e = s.estimation
    if e.motion_model == "closed_loop":
        ratio = e.predict_step_s * rate
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            at: Loc = (("estimation", "predict_step_s")
                       if e.predict_step_s != EstimationConfig().predict_step_s
                       else ("control", "rate_hz"))
            out.append((at, (
                f"estimation.predict_step_s ({e.predict_step_s:g} s) is not a whole number "
                f"of control periods (expected a multiple of 1/control.rate_hz = "
                f"{1 / rate:g} s for the closed_loop motion model)")))
    return out + _vehicle_problems(s.vehicle, s.control) + _target_in_message(s)


def message_kinds_size(m: MessageConfig) -> tuple[int, int]:
    """(bits, bytes) of a message kind's encoded fields (DCCL: ceil(log2(steps + 1)) bits per
    bounded field, ceil(log2(n)) per enumeration; padded to whole bytes)."""
    from acomms_sim.link.packet import EnumField, FieldSpec

    bits = sum((EnumField(f.name, tuple(f.enum)) if isinstance(f, EnumFieldConfig)
                else FieldSpec(f.name, f.min, f.max, f.resolution)).bits for f in m.fields)
    return bits, (bits + 7) // 8


def _message_checks(s: Scenario) -> tuple[list[tuple[Loc, str]], list[tuple[Loc, str]]]:
    """The ``messages:`` list against the nodes and the modem: names once each, senders that
    exist and do not send to themselves, a message that fits the modem's packet, and ARQ
    under a slotted MAC (whose ACK waits for a slot: the default timeout is too short)."""
    errors: list[tuple[Loc, str]] = []
    warnings: list[tuple[Loc, str]] = []
    ids = s.agents.ids()
    c = s.comms
    first: dict[str, int] = {}
    room = None if c.frame_bytes is None else c.frame_bytes * (c.frames_per_packet or 1)
    for i, m in enumerate(s.messages):
        if m.name in first:
            errors.append((("messages", i, "name"), (
                f"a second message called {m.name!r} (expected each name once; the first is "
                f"messages.{first[m.name]})")))
            continue
        first[m.name] = i
        if m.name == POSITION_KIND:
            continue
        if m.dst != "broadcast" and m.from_ != "all":
            listed = [m.from_] if isinstance(m.from_, str) else m.from_
            if m.dst in listed:
                errors.append((("messages", i, "from"), (
                    f"{m.dst} is the message's dst and also sends it (expected from: without "
                    f"{m.dst}: a node does not send to itself)")))
        if not m.senders(ids):
            errors.append((("messages", i, "from"), "no node sends it (expected from: all, "
                                                    "an ID or [IDs] other than its dst)"))
        bits, size = message_kinds_size(m)
        if room is not None and size > room:
            frames = c.frames_per_packet or 1
            where = (f"a {c.frame_bytes}-byte frame" if frames == 1 else
                     f"a packet of {frames} {c.frame_bytes}-byte frames")
            errors.append((("messages", i, "fields"), (
                f"the message is {bits} bits = {size} bytes and does not fit {where} (expected "
                f"at most {room} bytes: fewer or coarser fields, or a larger comms.frame_bytes)"
            )))
        if m.ack and m.timeout_s is None and c.mac.kind in ("tdma", "slotted_aloha"):
            warnings.append((("messages", i, "ack"), (
                f"with mac {c.mac.kind} the ACK waits for its sender's slot, longer than the "
                "default timeout (2 x largest delay + both airtimes): set timeout_s")))
    return errors, warnings


def _target_in_message(s: Scenario) -> list[tuple[Loc, str]]:
    """The compact message carries x, y in a 10 km box and z in [-1000, 100] m: the vehicle
    agents follow the target, so a target path that leaves the box (less the tracking
    circle) would make an agent's broadcast unencodable mid-run. The path is the run's own
    (random paths from the same seeded stream), sampled at most every second."""
    kinds = ([a.vehicle for a in s.agents.list] if s.agents.list is not None
             else [s.agents.vehicle])
    if (s.comms.message_encoding != "compact" or s.target is None
            or all(k == "static" for k in kinds)):
        return []
    from acomms_sim.link.packet import POSITION_FIELDS
    from acomms_sim.scenario.build import target_path
    from acomms_sim.world import Streams

    bounds = {f.name: (f.minimum, f.maximum) for f in POSITION_FIELDS}
    path = target_path(s, Streams(s.seed))
    margin = s.formation.radius + 10.0
    for t in np.linspace(0.0, s.duration, min(20_001, int(s.duration) + 2)):
        pos, _ = path.state(float(t))
        for k, axis in enumerate("xy"):
            lo, hi = bounds[axis]
            if not lo + margin <= pos[k] <= hi - margin:
                return [(("target", "start") if t == 0 else ("target", "motion"), (
                    f"the target reaches {axis} = {pos[k]:.0f} m at t = {t:.0f} s, so its "
                    f"agents (radius {s.formation.radius:g} m) would leave the compact "
                    f"message's [{lo:g}, {hi:g}] m (expected a path inside it, or "
                    "comms.message_encoding: float64)"))]
    return []


@functools.lru_cache(maxsize=64)
def _vehicle_problems(vehicle: VehicleConfig, control: ControlConfig
                      ) -> list[tuple[Loc, str]]:
    """The LQR design and the heave authority of one vehicle (cached: a sweep validates the
    same vehicle for every run)."""
    from acomms_sim.agent.control.lqr import design_lqr
    from acomms_sim.agent.vehicle_info import max_axis_thrust

    out: list[tuple[Loc, str]] = []
    params = vehicle.to_params()
    try:
        design_lqr(params, control.to_weights())
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        where: Loc = ("control",) if control != ControlConfig() else ("vehicle",)
        out.append((where, f"{exc} (expected a vehicle and control weights the LQR "
                           "autopilot can stabilise)"))
    # the thrusters must hold the vehicle's depth against its weight or buoyancy, or it
    # sinks or surfaces however the autopilot steers
    try:
        margin = min(max_axis_thrust(params, 2, sign)[0] for sign in (1.0, -1.0))
    except ValueError:
        margin = -1.0
    if margin <= 0:
        out.append((("vehicle",), (
            f"the thrusters cannot hold the vehicle's depth against its in-water weight of "
            f"{params.in_water_weight_N:.4g} N (expected weight and buoyancy within the "
            "thrusters' heave authority: check mass_kg, volume_m3, rho_kg_m3)")))
    return out


def payload_bytes(c: CommsConfig) -> int:
    """Payload bytes on air of the own-position message: the encoded size, or the whole frames
    of ``frame_bytes`` it occupies."""
    size = encoded_size_bytes(c.message_encoding)
    if c.frame_bytes is None:
        return size
    return max(1, -(-size // c.frame_bytes)) * c.frame_bytes


def sound_speed_of(cfg: SoundSpeedConfig) -> float:
    """The sound speed (m/s) a ``comms.sound_speed`` setting gives."""
    from acomms_sim.link.propagation.sound_speed import mackenzie

    if isinstance(cfg, MackenzieSoundSpeed):
        return mackenzie(cfg.temperature_c, cfg.salinity_ppt, cfg.depth_m)
    if isinstance(cfg, ConstantSoundSpeed):
        return cfg.value
    return float(cfg)


def start_positions(s: Scenario) -> dict[str, Vec3]:
    """Every agent's start: as given, or evenly on the tracking circle around the target's start
    (agent k at compass bearing 360 k / N, at the target's depth)."""
    centre = s.target.start if s.target is not None else TargetConfig().start
    ids = s.agents.ids()
    given = {a.id: a.start for a in s.agents.list or [] if a.start is not None}
    out: dict[str, Vec3] = {}
    for k, agent_id in enumerate(ids):
        if agent_id in given:
            out[agent_id] = given[agent_id]  # type: ignore[assignment]
            continue
        bearing = 2 * math.pi * k / len(ids)
        out[agent_id] = (centre[0] + s.formation.radius * math.sin(bearing),
                         centre[1] + s.formation.radius * math.cos(bearing), centre[2])
    return out


def max_span_m(s: Scenario) -> float:
    """The largest distance between two agents' start positions (m)."""
    pts = list(start_positions(s).values())
    return max((math.dist(a, b) for a in pts for b in pts), default=0.0)
