"""Building a World from a Scenario: the only module that knows every concrete class.

Lives here: the registries that map the scenario's names (``loss.kind``, ``mac.kind``,
``message_encoding``, ``collisions``) to link-layer objects, the expansion of random outage
generators into explicit dropout windows (``expand_outages``), and ``build_world``. Not here:
the models themselves (``acomms_sim.link``), the schema (``schema.py``) or running (``runner``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from acomms_sim.agent.behaviour.base import Behaviour
from acomms_sim.agent.behaviour.paper import PaperAgent, PaperSettings
from acomms_sim.agent.control.lqr import design_lqr
from acomms_sim.agent.estimation.base import ConstantVelocity
from acomms_sim.agent.estimation.closed_loop import closed_loop_step
from acomms_sim.agent.fleet import Fleet, FleetSettings
from acomms_sim.agent.formation import STRATEGIES
from acomms_sim.link.channel import Channel
from acomms_sim.link.clocks import draw_clocks
from acomms_sim.link.loss.base import CompositeLoss, LossModel, NoLoss
from acomms_sim.link.loss.bernoulli import BernoulliLoss
from acomms_sim.link.loss.conditions import Conditional, ConditionMonitor, inside_polygon
from acomms_sim.link.loss.gilbert_elliott import GilbertElliottLoss
from acomms_sim.link.loss.range import RangeLoss
from acomms_sim.link.loss.schedule import DropoutSchedule, DropoutWindow
from acomms_sim.link.loss.snr import LinkBudget, SnrLoss
from acomms_sim.link.mac.aloha import Aloha
from acomms_sim.link.mac.base import Mac
from acomms_sim.link.mac.csma import Csma
from acomms_sim.link.mac.slotted_aloha import SlottedAloha, default_slot_s
from acomms_sim.link.mac.tdma import Tdma
from acomms_sim.link.messages import Framing, MessageEndpoint, MessageKind, ReceivedMessage
from acomms_sim.link.modem import Modem, QueuePolicy
from acomms_sim.link.modems import FrameErrors
from acomms_sim.link.packet import (
    CompactEncoding,
    Encoding,
    EnumField,
    FieldSpec,
    Float64Encoding,
    Packet,
    PositionMessage,
    frame_payload,
)
from acomms_sim.link.propagation.constant_speed import ConstantSpeedPropagation
from acomms_sim.link.propagation.noise import wenz_noise_psd_db
from acomms_sim.link.propagation.thorp import thorp_path_loss_db
from acomms_sim.link.ranging import RangeNoise, TwoWayRanging
from acomms_sim.link.traffic import Broadcaster, periodic_times, poisson_times
from acomms_sim.scenario.schema import (
    POSITION_KIND,
    DropoutConfig,
    EnumFieldConfig,
    LockOnConfig,
    MessageConfig,
    PhyConfig,
    Scenario,
    SnrLossConfig,
    TargetConfig,
    WhenConfig,
    max_span_m,
    payload_bytes,
    ranging_pairs,
    sound_speed_of,
    start_positions,
)
from acomms_sim.target import (
    Still,
    TargetPath,
    random_path,
    segments_path,
    waypoints_path,
)
from acomms_sim.world import CountingEnvironment, Streams, World


class BuildError(ValueError):
    """A valid scenario that this version cannot build (said plainly, with the key path)."""


# --- registries ----------------------------------------------------------------------------
def _budget(phy: PhyConfig, cfg: SnrLossConfig | None = None) -> LinkBudget:
    def pick(name: str) -> Any:
        v = getattr(cfg, name, None) if cfg is not None else None
        return getattr(phy, name) if v is None else v

    return LinkBudget(pick("source_level_db"), pick("frequency_khz"), pick("bandwidth_khz"),
                      pick("spreading"), pick("shipping"), pick("wind_mps"),
                      _named("path_loss", phy.path_loss), _named("noise", phy.noise))


def _named(kind: str, name: str) -> Any:
    """The model ``name`` of ``kind``: a built-in, or a plug-in (``plugins.resolve``; the
    loader has checked that it resolves and keeps its contract)."""
    from acomms_sim.scenario.plugins import resolve

    return resolve(kind, name).obj


def _plugin_model(kind: str, cfg: Any, *args: Any) -> Any:
    """A plug-in model built from its validated ``Params`` (the mapping's other keys)."""
    plugin = _named(kind, cfg.kind)
    return plugin(plugin.Params.model_validate(dict(cfg.model_extra or {})), *args)


def propagation_of(c: Any) -> ConstantSpeedPropagation:
    """The propagation model ``comms`` names: straight rays at ``comms.sound_speed``, path
    loss by ``comms.phy.path_loss`` (a built-in law or a plug-in) with ``comms.phy.spreading``."""
    return ConstantSpeedPropagation(sound_speed_of(c.sound_speed), c.phy.spreading,
                                    _named("path_loss", c.phy.path_loss))


PATH_LOSS: dict[str, Callable[[float, float, float], float]] = {"thorp": thorp_path_loss_db}
"""``comms.phy.path_loss`` -> ``(distance_m, frequency_khz, spreading) -> dB``."""

NOISE: dict[str, Callable[[float, float, float], float]] = {"wenz": wenz_noise_psd_db}
"""``comms.phy.noise`` -> ``(frequency_khz, shipping, wind_mps) -> dB re uPa^2/Hz``."""


LOSS_MODELS: dict[str, Callable[[Any, np.random.Generator, PhyConfig], LossModel]] = {
    "none": lambda cfg, rng, phy: NoLoss(),
    "bernoulli": lambda cfg, rng, phy: BernoulliLoss(cfg.p, rng),
    "gilbert_elliott": lambda cfg, rng, phy: GilbertElliottLoss(
        cfg.p_gb, cfg.p_bg, cfg.loss_good, cfg.loss_bad, rng),
    "range": lambda cfg, rng, phy: RangeLoss(cfg.max_range),
    "snr": lambda cfg, rng, phy: SnrLoss(
        _budget(phy, cfg), rng, cfg.threshold_db,
        tuple(tuple(p) for p in cfg.per_curve) if cfg.per_curve is not None else None),
}
"""``loss.kind`` -> builder(config, the link's stream, comms.phy)."""

@dataclass(frozen=True)
class MacContext:
    """What a MAC builder may need besides its own configuration."""

    nodes: list[str]
    channel: Channel
    streams: Streams
    max_airtime_s: float
    """The longest packet's airtime (s)."""
    max_delay_s: float
    """The largest propagation delay between two nodes at the start (s)."""


MACS: dict[str, Callable[[Any, MacContext], Mac]] = {
    "aloha": lambda cfg, ctx: Aloha(),
    "slotted_aloha": lambda cfg, ctx: SlottedAloha(default_slot_s(
        ctx.max_airtime_s, ctx.max_delay_s, cfg.slot_s, cfg.guard_s)),
    "tdma": lambda cfg, ctx: Tdma(len(ctx.nodes), cfg.slot_s, cfg.guard_s, cfg.offset_s),
    "csma": lambda cfg, ctx: Csma(
        cfg.sense_threshold_db, cfg.backoff_s[0], cfg.backoff_s[1], cfg.max_attempts,
        ctx.channel.busy, {n: ctx.streams.get(f"mac/{n}") for n in ctx.nodes}),
}
"""``mac.kind`` -> builder(config, context)."""

SENSING_MACS = frozenset({"csma"})
"""MACs that sense received levels: the channel computes every reception's level for them."""

ENCODINGS: dict[str, Callable[[], Encoding]] = {
    "compact": CompactEncoding,
    "float64": Float64Encoding,
}
"""``comms.message_encoding`` -> the own-position broadcast's encoding (a plug-in: any
``MODULE:ATTR`` or ``acomms_sim.encodings`` entry point keeping ``Encoding``)."""

TRAFFIC: dict[str, Callable[[float, float, float, np.random.Generator], Iterator[float]]] = {
    "periodic": periodic_times,
    "poisson": lambda period, phase, jitter, rng: poisson_times(period, phase, rng),
}
"""``comms.traffic`` -> ``(period_s, phase_s, jitter_s, rng) -> generation times``."""


def encoding_of(name: str) -> Encoding:
    """The own-position encoding ``name`` names (built-in or plug-in)."""
    return ENCODINGS[name]() if name in ENCODINGS else _named("encoding", name)()

COLLISIONS: dict[object, str] = {True: "all", False: "none", "sinr": "sinr",
                                 "lock_on": "lock_on"}
"""``comms.collisions`` (a bool, ``sinr``, or the ``kind`` of a mapping) -> the channel's mode."""


def _collisions(c: Any) -> tuple[str, float, float]:
    """The channel's collision mode, acquisition and PER thresholds from ``comms``."""
    cfg = c.collisions
    if isinstance(cfg, LockOnConfig):
        per = c.phy.sinr_threshold_db if cfg.sinr_threshold_db is None else cfg.sinr_threshold_db
        return COLLISIONS[cfg.kind], cfg.rx_threshold_db, per
    return COLLISIONS[cfg], 10.0, c.phy.sinr_threshold_db


# --- messages ------------------------------------------------------------------------------
def message_kind(m: MessageConfig) -> MessageKind:
    """The link layer's ``MessageKind`` of a ``messages:`` entry (not ``position``)."""
    fields = tuple(EnumField(f.name, tuple(f.enum)) if isinstance(f, EnumFieldConfig)
                   else FieldSpec(f.name, f.min, f.max, f.resolution) for f in m.fields)
    return MessageKind(m.name, fields, m.priority, m.ttl_s, m.replace == "newest",
                       None if m.dst == "broadcast" else m.dst, m.ack, m.max_attempts,
                       m.timeout_s)


def position_policy(s: Scenario) -> QueuePolicy | None:
    """The queue policy a ``messages:`` entry named ``position`` gives the own-position
    broadcast (None: the default, FIFO at priority 0)."""
    for m in s.messages:
        if m.name == POSITION_KIND:
            return QueuePolicy(m.priority, m.ttl_s, m.replace == "newest")
    return None


def build_messages(s: Scenario, world: World, channel: Channel) -> None:
    """Each node's ``MessageEndpoint`` (``world.endpoints``), its periodic messages started
    (phase from the node's stream ``phase/ID/KIND``), wired to the channel and the trace
    hooks (acknowledged kinds follow their attempts there)."""
    kinds = {m.name: message_kind(m) for m in s.messages if m.name != POSITION_KIND}
    if not kinds:
        return
    c = s.comms
    ids = s.agents.ids()
    framing = Framing(c.header_bytes, c.frame_bytes, c.frames_per_packet or 1, c.ack_bytes,
                      c.byte_rate, c.preamble_s, max_span_m(s) / sound_speed_of(c.sound_speed))
    for node in ids:
        sends = {m.name for m in s.messages if m.name in kinds and node in m.senders(ids)}
        endpoint = MessageEndpoint(world.env, node, ids, world.modems[node], kinds, sends,
                                   world.packet_ids, framing, world.hooks, s.duration)
        world.endpoints[node] = endpoint
        channel.handlers[node] = endpoint.deliver
        fleet = world.fleet
        if fleet is not None and node in fleet.index:
            # a vehicle agent's behaviour gets its messages as it gets the position broadcast
            receive = fleet.receiver(node)

            def to_agent(m: ReceivedMessage, receive: Any = receive) -> None:
                receive(m.packet, m, m.record)

            endpoint.on_message = to_agent
        if any(kinds[k].ack for k in sends):
            world.hooks.on_tx.append(endpoint.on_tx)
            world.hooks.on_drop.append(endpoint.on_drop)
        for m in s.messages:
            if m.name in sends and m.period_s is not None:
                phase = (float(world.streams.get(f"phase/{node}/{m.name}").uniform(
                    0.0, m.period_s)) if m.phase_s == "random" else float(m.phase_s))
                endpoint.start_periodic(m.name, periodic_times(
                    m.period_s, phase, 0.0, world.streams.get(f"traffic/{node}/{m.name}")))


# --- outages -------------------------------------------------------------------------------
def expand_outages(s: Scenario) -> Scenario:
    """The scenario with its random outage generators replaced by the explicit dropout windows
    they draw (each node's windows from its own stream of the scenario's seed), so the resolved
    scenario shows, and replays, the exact schedule."""
    if not s.comms.outages:
        return s
    streams = Streams(s.seed)
    windows = list(s.comms.dropouts)
    for i, o in enumerate(s.comms.outages):
        nodes = s.agents.ids() if o.nodes == "all" else o.nodes
        end = s.duration if o.end is None else min(o.end, s.duration)
        for node in nodes:
            rng = streams.get(f"outages/{i}/{node}")
            t = o.start + float(rng.exponential(o.mean_on_s))
            while t < end:
                off = float(rng.exponential(o.mean_off_s))
                stop = min(t + off, end)
                # windows are kept to the microsecond; one that rounds to nothing is none
                start_us, stop_us = round(t, 6), round(stop, 6)
                if stop_us > start_us:
                    windows.append(DropoutConfig(node=node, start=start_us, end=stop_us,
                                                 mode=o.mode))
                t = stop + float(rng.exponential(o.mean_on_s))
    comms = s.comms.model_copy(update={"dropouts": windows, "outages": []})
    return s.model_copy(update={"comms": comms})


def schedule_of(s: Scenario, live: bool = False) -> DropoutSchedule:
    """The dropout schedule of a scenario (outages must have been expanded): its explicit
    windows (conditional ones open and close while the run goes, on a ``live`` schedule)."""
    return DropoutSchedule(tuple(
        DropoutWindow(d.start, d.end, d.node, tuple(d.link) if d.link else None,  # type: ignore[arg-type]
                      (d.mode or "tx") if d.node is not None else None)
        for d in s.comms.dropouts if isinstance(d, DropoutConfig) and d.when is None), live=live)


# --- the world -----------------------------------------------------------------------------
def link_losses(s: Scenario, streams: Streams) -> tuple[
        dict[tuple[str, str], LossModel], dict[tuple[str, str], Any]]:
    """A loss model for every directed link: ``comms.loss``, overridden by ``comms.links``."""
    ids = s.agents.ids()
    configs: dict[tuple[str, str], Any] = {(a, b): s.comms.loss for a in ids for b in ids
                                           if a != b}
    for link in s.comms.links:
        configs[(link.src, link.dst)] = link.loss
    models: dict[tuple[str, str], LossModel] = {}
    for (a, b), cfgs in configs.items():
        parts = [LOSS_MODELS[c.kind](c, streams.get(f"loss/{a}->{b}/{k}"), s.comms.phy)
                 if c.kind in LOSS_MODELS
                 else _plugin_model("loss", c, streams.get(f"loss/{a}->{b}/{k}"))
                 for k, c in enumerate(cfgs)]
        models[(a, b)] = parts[0] if len(parts) == 1 else CompositeLoss(tuple(parts))
    return models, configs


def target_path(s: Scenario, streams: Streams) -> TargetPath:
    """The target's path from ``target.motion`` (a still target at the default start if the
    scenario has none)."""
    cfg = s.target if s.target is not None else TargetConfig()
    m, start = cfg.motion, cfg.start
    if m.kind == "segments":
        return segments_path(start, [(g.duration, g.speed, g.heading_deg, g.turn_rate_deg_s)
                                     for g in m.segments])
    if m.kind == "waypoints":
        return waypoints_path(start, list(m.waypoints), m.speed)
    if m.kind == "random":
        return random_path(start, s.duration, streams.get("target"), mean_speed=m.mean_speed,
                           max_speed=m.max_speed, max_turn_rate_deg_s=m.max_turn_rate_deg_s,
                           reversion_s=m.reversion_s)
    return Still(start)


def vehicle_ids(s: Scenario) -> list[str]:
    """The agents that are vehicles (not static comms nodes), in agent order."""
    kinds = ({a.id: a.vehicle for a in s.agents.list} if s.agents.list
             else dict.fromkeys(s.agents.ids(), s.agents.vehicle))
    return [i for i in s.agents.ids() if kinds[i] != "static"]


def range_variances(s: Scenario) -> dict[str, float]:
    """What the EKF bank takes a range's variance (m^2) to be, beside the receiver's navigation
    error (``PaperSettings``): ``estimation.range_std_m`` squared if given, else from the
    clocks and the jitter: one way, ``2 (c offset_s_std)^2 + (c travel_time_std_s)^2`` plus
    ``2 (c drift_ppm_std 1e-6 t)^2`` growing with the time t (two independent clocks); two
    way, ``(c travel_time_std_s)^2 / 2`` (offsets cancel; drift is negligible)."""
    e, c = s.estimation, s.comms
    if e.range_std_m is not None:
        var = e.range_std_m**2
        return {"owtt_var_m2": var, "owtt_var_rate_m2_s2": 0.0, "twtt_var_m2": var}
    speed = sound_speed_of(c.sound_speed)
    jitter = (speed * c.ranging.travel_time_std_s) ** 2
    clocks = c.clocks
    offset = 0.0 if clocks is None else clocks.offset_s_std
    drift = 0.0 if clocks is None else clocks.drift_ppm_std * 1e-6
    return {"owtt_var_m2": 2.0 * (speed * offset) ** 2 + jitter,
            "owtt_var_rate_m2_s2": 2.0 * (speed * drift) ** 2, "twtt_var_m2": jitter / 2.0}


def _motion_model(name: str) -> Callable[[], Any] | None:
    """A plug-in motion model's factory (None for the built-ins)."""
    if name in MOTION_MODELS:
        return None
    cls = _named("motion_model", name)
    return lambda: cls(cls.Params())


def paper_settings(s: Scenario) -> PaperSettings:
    """The paper agent's options from the scenario's formation, estimation and sensing."""
    # estimation.predict_step_s against the control rate is checked with the scenario (schema.py)
    params = s.vehicle.to_params()
    f, e, n = s.formation, s.estimation, s.sensing
    return PaperSettings(
        params=params, gains=design_lqr(params, s.control.to_weights()),
        strategy=STRATEGIES.get(f.strategy) or _named("strategy", f.strategy),
        strategy_options={"candidates": f.candidates, "spacing_weight": f.spacing_weight},
        radius=f.radius, formation_rate_hz=f.rate_hz,
        pinger_noise_m=n.pinger_noise_m, nav_error_m=n.nav_error_m,
        estimation_dt=e.predict_step_s, predict_method=e.predict_method,
        motion_model=e.motion_model, motion_model_factory=_motion_model(e.motion_model),
        process_noise=e.process_noise,
        closed_loop_noise=e.closed_loop_noise,
        # the sender's navigation error, the payload noise and the 1 cm quantisation
        measurement_var=n.nav_error_m**2 + s.comms.payload_noise_var + 1e-4 / 12,
        target_process_noise=e.target_process_noise, use_ranges=e.use_ranges,
        **range_variances(s))


MOTION_MODELS: dict[str, Any] = {"closed_loop": closed_loop_step,
                                 "constant_velocity": ConstantVelocity}
"""``estimation.motion_model`` -> the model: the closed-loop model's ``f`` (built into the
paper agent and its bank), the constant-velocity model (the bank's built-in form of
``ConstantVelocity``). A plug-in is a ``MotionModel`` class, built once per observer."""

BEHAVIOURS: dict[str, type[Behaviour]] = {"paper": PaperAgent}
"""``agents.behaviour`` -> the behaviour's class (the built-ins are built by
``build_behaviours``; a plug-in as ``cls(params)``)."""


def build_behaviours(s: Scenario, ids: list[str], paper: PaperSettings) -> list[Behaviour]:
    """One behaviour per vehicle agent ``ids``, in agent order (``agents.behaviour``,
    overridden per agent in ``agents.list``)."""
    cache: dict[float, Any] = {}  # the paper agents' trackers share their (F, Q) by interval
    specs = dict(zip(s.agents.ids(), s.agents.behaviours(), strict=True))
    out: list[Behaviour] = []
    for agent in ids:
        spec = specs[agent]
        if spec.kind == "paper":
            out.append(PaperAgent(paper, cache))
            continue
        cls = _named("agent", spec.kind)
        out.append(cls(cls.Params.model_validate(dict(spec.model_extra or {}))))
    return out


def build_fleet(s: Scenario, world: World, ids: list[str],
                positions: dict[str, tuple[float, float, float]],
                target: TargetPath | None = None) -> Fleet:
    """The vehicle agents: the world-side components and each agent's behaviour."""
    paper = paper_settings(s)
    n = s.sensing
    settings = FleetSettings(
        control_rate_hz=s.control.rate_hz, substeps=s.control.substeps,
        pinger_rate_hz=n.pinger_rate_hz, pinger_noise_m=n.pinger_noise_m,
        nav_error_m=n.nav_error_m, nav_correlation_s=n.nav_correlation_s,
        output_rate_hz=s.output.state_rate,
        agreement_tolerance_deg=s.formation.agreement_tolerance_deg, duration=s.duration)
    starts = np.array([positions[i] for i in ids], dtype=float)
    path = target if target is not None else target_path(s, world.streams)
    headings = {a.id: a.heading_deg for a in s.agents.list or []
                if a.heading_deg is not None}
    yaw0 = np.array([np.angle(np.exp(1j * np.radians(90.0 - headings[i])))
                     if i in headings else np.nan
                     for i in ids])  # compass heading to the math yaw from +x, in (-pi, pi]
    return Fleet(world.env, ids, starts, path, paper.params, paper.gains, settings,
                 world.streams.get, behaviours=build_behaviours(s, ids, paper),
                 start_yaw=yaw0)


def _sender(world: World, node: str, modem: Modem, encoding: Encoding, frame_bytes: int | None,
            header_bytes: int, frames_per_packet: int) -> Callable[..., None]:
    """``ctx.send`` for ``node``: a message handed to its modem now (the built-in kind
    ``position``, or a kind of the scenario's ``messages:`` through the node's
    ``MessageEndpoint``, ``world.endpoints``)."""
    def send(kind: str, fields: Any, dst: str | None) -> None:
        if kind != PositionMessage.KIND:
            endpoint = world.endpoints.get(node)
            if endpoint is None:
                raise ValueError(f"unknown message kind {kind!r} (expected one of: "
                                 f"{PositionMessage.KIND}; declare others in messages:)")
            endpoint.send(kind, fields, dst)
            return
        if dst is not None:
            raise ValueError(f"a {kind} message is broadcast (expected dst=None, got {dst!r})")
        missing = [k for k in ("x", "y", "z") if k not in fields]
        if missing:
            raise ValueError(f"a {kind} message needs fields x, y, z (missing: "
                             f"{', '.join(missing)})")
        now = world.env.now
        message = PositionMessage(now, float(fields["x"]), float(fields["y"]),
                                  float(fields["z"]))
        payload = frame_payload(encoding.encode(message), frame_bytes, frames_per_packet)
        modem.send(Packet(world.packet_ids.take(), node, kind, payload, header_bytes, now,
                          message))
    return send


def condition_of(node: str, when: WhenConfig, world: World) -> Callable[[float], bool]:
    """The predicate of a ``when:`` condition on ``node``, read from the world's state."""
    speed = world.speed_of

    def pos(n: str) -> tuple[float, float, float]:
        return world.position_of(n)  # looked up at each check: World.place may move a node

    if when.inside is not None:
        polygon = [tuple(p) for p in when.inside]
        return lambda t: inside_polygon(pos(node)[0], pos(node)[1], polygon)  # type: ignore[arg-type]
    if when.depth_below is not None:
        z = when.depth_below
        return lambda t: pos(node)[2] < z
    if when.farther_than is not None:
        other, d = when.farther_than.node, when.farther_than.m
        return lambda t: math.dist(pos(node), pos(other)) > d
    assert when.speed_above is not None
    v = when.speed_above
    return lambda t: speed(node) > v


def build_world(s: Scenario, *, env: CountingEnvironment | None = None,
                target: TargetPath | None = None, live_schedule: bool = False) -> World:
    """A World ready to run for scenario ``s`` (outages already expanded).

    ``env`` replaces the simulation environment (the interactive mode's real-time one),
    ``target`` the scenario's target path (the interactive mode's steered target), and
    ``live_schedule`` lets windows open while the run goes (the interactive mode's keys; a
    scenario with conditional windows has one anyway).
    """
    ids = s.agents.ids()
    world = (World(s.name, s.seed, s.duration, ids) if env is None
             else World(s.name, s.seed, s.duration, ids, env=env))
    conditional = [(i, d) for i, d in enumerate(s.comms.dropouts)
                   if isinstance(d, DropoutConfig) and d.when is not None]
    world.schedule = schedule_of(s, live=live_schedule or bool(conditional))
    positions = start_positions(s)
    moving = vehicle_ids(s)
    fleet = build_fleet(s, world, moving, positions, target) if moving else None
    world.fleet = fleet

    def position_of(node: str) -> tuple[float, float, float]:
        if fleet is not None and node in fleet.index:
            return fleet.position_of(node)
        return positions[node]

    def speed_of(node: str) -> float:
        return fleet.speed_of(node) if fleet is not None and node in fleet.index else 0.0

    world.position_of, world.speed_of = position_of, speed_of
    if conditional:
        monitor = ConditionMonitor(world.env, world.schedule, [
            Conditional(d.node or "", d.mode or "tx", condition_of(d.node or "", d.when, world),
                        tag=i) for i, d in conditional if d.when is not None],
            s.comms.dropout_check_s, s.duration)
        world.starters.insert(0, monitor.start)

    c = s.comms
    encoding = encoding_of(c.message_encoding)
    losses, _ = link_losses(s, world.streams)
    clocks = None if c.clocks is None else draw_clocks(
        ids, c.clocks.offset_s_std, c.clocks.drift_ppm_std, world.streams.get)
    collisions, rx_threshold_db, sinr_threshold_db = _collisions(c)
    channel = Channel(
        world.env, ids, position_of, sound_speed_of(c.sound_speed), losses,
        world.schedule, world.hooks, collisions=collisions,
        half_duplex=c.half_duplex, budget=_budget(c.phy),
        sinr_threshold_db=sinr_threshold_db, encoding=encoding,
        payload_noise_var=c.payload_noise_var, rng=world.streams.get("channel"),
        rx_threshold_db=rx_threshold_db, sense_levels=c.mac.kind in SENSING_MACS,
        frame_errors=None if c.fer_curve is None else FrameErrors(
            tuple((float(a), float(b)) for a, b in c.fer_curve), c.frame_bytes,
            world.streams.get("frames")),
        clocks=clocks,
        range_noise=None if c.ranging.travel_time_std_s == 0 else RangeNoise(
            c.ranging.travel_time_std_s, world.streams.get("ranging/noise")),
        propagation=propagation_of(c), static=[n for n in ids if n not in moving])
    world.channel = channel
    mac_context = MacContext(
        ids, channel, world.streams,
        (c.header_bytes + payload_bytes(c)) / c.byte_rate + c.preamble_s,
        max_span_m(s) / sound_speed_of(c.sound_speed))
    mac = (MACS[c.mac.kind](c.mac, mac_context) if c.mac.kind in MACS
           else _plugin_model("mac", c.mac, mac_context))
    phases = {a.id: a.broadcast_phase for a in s.agents.list or [] if a.broadcast_phase is not None}
    policy = position_policy(s)
    for index, node in enumerate(ids):
        modem = Modem(world.env, node, index, channel, mac, c.byte_rate, c.preamble_s,
                      c.queue_size, world.schedule, world.hooks, end_s=s.duration,
                      policies=None if policy is None else {POSITION_KIND: policy})
        world.modems[node] = modem
        phase_cfg = phases.get(node, c.broadcast_phase)
        phase = (float(world.streams.get(f"phase/{node}").uniform(0.0, c.broadcast_period))
                 if phase_cfg == "random" else float(phase_cfg))
        rng = world.streams.get(f"traffic/{node}")
        traffic = TRAFFIC.get(c.traffic) or _named("traffic", c.traffic)
        times = traffic(c.broadcast_period, phase, c.jitter, rng)
        if fleet is not None and node in fleet.index:
            message_of = fleet.message_of(node)
            channel.receivers[node] = fleet.receiver(node)
            fleet.set_sender(node, _sender(world, node, modem, encoding, c.frame_bytes,
                                           c.header_bytes, c.frames_per_packet or 1))
        else:
            here = positions[node]

            def message_of(t: float, p: tuple[float, float, float] = here) -> PositionMessage:
                return PositionMessage(t, p[0], p[1], p[2])

        world.broadcasters[node] = Broadcaster(
            world.env, node, modem, times, message_of, encoding, c.frame_bytes,
            c.header_bytes, world.packet_ids, s.duration, c.frames_per_packet or 1)
        if fleet is not None and node in fleet.index and (
                c.clocks is not None or c.ranging.two_way is not None):
            channel.range_receivers[node] = fleet.range_receiver(node)
    tw = c.ranging.two_way
    if tw is not None:
        pairs = ranging_pairs(s)
        pingers = list(dict.fromkeys(a for a, _ in pairs))
        ranging = TwoWayRanging(
            world.env, world.modems, {a: [b for p, b in pairs if p == a] for a in pingers},
            {a: (float(world.streams.get(f"ranging/phase/{a}").uniform(0.0, tw.period_s))
                 if tw.phase == "random" else float(tw.phase)) for a in pingers},
            tw.period_s, tw.turnaround_s, tw.ping_bytes, c.header_bytes, c.byte_rate,
            c.preamble_s, sound_speed_of(c.sound_speed), clocks, world.packet_ids, s.duration,
            channel.range_noise)
        channel.ranging = ranging
        world.hooks.on_tx.append(ranging.tx)
    build_messages(s, world, channel)
    return world
