"""Trace sinks: where link-layer records go (a JSON Lines file, memory, running counters).

Lives here: ``JsonlSink`` (trace.jsonl exactly as CONTRACT.md says, streamed with bounded
memory, flushed at least once a second of wall time and at close), ``MemorySink`` (records in
lists, for tests and the Python API) and ``CommsCounter`` (the comms figures of metrics.json,
kept as running sums so memory does not grow with the run). Not here: reading traces back
(``read.py``).

No wall-clock time is ever written: the same scenario and seed give a byte-identical file.
"""

from __future__ import annotations

import json
import math
import time
from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from acomms_sim.link.records import DropRecord, RxRecord, TxRecord
from acomms_sim.outdir import dumps_strict

SCHEMA = "acomms-sim.trace/1"


def _f(x: float) -> str:
    """A float as JSON: the shortest repr that round-trips (never numpy's repr)."""
    x = float(x)
    if not math.isfinite(x):
        return "null"
    return repr(x)


class _Raw(str):
    """Text that ``!r`` formats as itself (a number already formatted as JSON)."""

    def __repr__(self) -> str:
        return str(self)


class _Fates(dict[str | None, str]):
    """cause -> the text of ``outcome``, ``cause`` and a null ``snr_db``, made when first
    asked for."""

    def __missing__(self, cause: str | None) -> str:
        text = "null" if cause is None else f'"{cause}"'
        fate = self[cause] = (f'"outcome": "{"lost" if cause else "delivered"}", '
                              f'"cause": {text}, "snr_db": ')
        return fate


class JsonlSink:
    """Writes trace.jsonl: a header line, then one line per record, in the order received.

    Parameters
    ----------
    path : str or Path
        The file (created or truncated).
    header : dict
        Fields of line 1 after ``schema`` (``scenario, seed, nodes, byte_rate, sound_speed``, ...).
    flush_every_s : float
        Wall-clock seconds between flushes (the file is readable while a run goes).
    """

    def __init__(self, path: str | Path, header: dict[str, Any],
                 flush_every_s: float = 1.0) -> None:
        self.path = Path(path)
        self._fh: IO[str] | None = open(self.path, "w", encoding="utf-8", newline="\n")
        self._flush_every = flush_every_s
        self._last_flush = time.monotonic()
        self._names: dict[str, str] = {}
        self._links: dict[tuple[str, str], tuple[str, str, float, float]] = {}
        self._fates: dict[tuple[str, str | None], str] = {}
        self._fate_of = _Fates()
        self._last_of: dict[str, tuple[tuple[str, ...], tuple[float, ...], tuple[float, ...],
                                       tuple[tuple[str, str], ...]]] = {}
        self._batches: dict[tuple[str, tuple[str, ...], tuple[float, ...], tuple[float, ...]],
                            tuple[tuple[str, str], ...]] = {}
        self._buf: list[str] = []
        # Strict JSON: a header value that is not finite is written as null.
        self._fh.write(dumps_strict({"schema": SCHEMA, **header}) + "\n")
        self._fh.flush()  # a reader following the run sees what it is at once
        self.records = 0

    def _n(self, node: str) -> str:
        name = self._names.get(node)
        if name is None:
            name = self._names[node] = json.dumps(node)
        return name

    def _write(self, line: str) -> None:
        # Lines are gathered and written in batches: one write call per line costs as much as
        # formatting it. ``tick``, called by the world as simulated time advances, makes sure
        # nothing waits longer than the flush period, however slow the run.
        buf = self._buf
        buf.append(line)
        if len(buf) >= 512:
            self._drain()

    def tick(self) -> None:
        """Write out and flush what has waited a flush period of wall time or more."""
        if self._fh is not None and time.monotonic() - self._last_flush >= self._flush_every:
            self._drain()
            self._fh.flush()
            self._last_flush = time.monotonic()

    def _drain(self) -> None:
        assert self._fh is not None, "the sink is closed"
        # Take the lines out before writing them: a run stopped at once by a signal (which may
        # land between any two bytecodes here) then loses at most the lines in flight, and
        # never writes a line twice.
        lines, self._buf = self._buf, []
        self.records += len(lines)
        self._fh.write("".join(lines))
        now = time.monotonic()
        if now - self._last_flush >= self._flush_every:
            self._fh.flush()
            self._last_flush = now

    def tx(self, r: TxRecord) -> None:
        # a unicast packet names its destination, an ARQ attempt its number (neither is
        # written otherwise, so traces without them are as they always were)
        tail = ("" if r.dst is None else f', "dst": {self._n(r.dst)}') + (
            "" if r.attempt is None else f', "attempt": {r.attempt}')
        t, t_end, t_gen = r.t, r.t_end, r.t_gen
        if type(t) is float and type(t_end) is float and type(t_gen) is float:
            total = t + t_end + t_gen
            if total - total == 0.0:  # all finite: repr is what _f writes
                buf = self._buf
                start = repr(t)
                names = self._names
                src, msg = names.get(r.src) or self._n(r.src), names.get(r.msg) or self._n(r.msg)
                buf.append(f'{{"t": {start}, "ev": "tx", "pkt": {r.pkt}, "src": {src}, '
                           f'"bytes": {r.bytes}, "t_end": {t_end!r}, "msg": {msg}, '
                           f'"t_gen": {start if t_gen is t else repr(t_gen)}{tail}}}\n')
                if len(buf) >= 512:
                    self._drain()
                return
        self._write(f'{{"t": {_f(t)}, "ev": "tx", "pkt": {r.pkt}, "src": {self._n(r.src)}, '
                    f'"bytes": {r.bytes}, "t_end": {_f(t_end)}, "msg": {json.dumps(r.msg)}, '
                    f'"t_gen": {_f(t_gen)}{tail}}}\n')

    def rx(self, r: RxRecord) -> None:
        self.rx_fields(r.t, r.pkt, r.src, r.dst, r.t_start, r.dist_m, r.delay_s, r.outcome,
                       r.cause, r.snr_db, r.frames, r.frames_ok, r.range_m)

    def rx_fields(self, t: float, pkt: int, src: str, dst: str, t_start: float, dist_m: float,
                  delay_s: float, outcome: str, cause: str | None, snr_db: float | None,
                  frames: int | None = None, frames_ok: int | None = None,
                  range_m: float | None = None) -> None:
        """``rx`` with the record's fields as arguments (``link.hooks``: no record is built)."""
        # What one link repeats is formatted once: the names, and its last distance and delay
        # (the same on every reception between two static nodes; a moving link's are
        # formatted again when they change, one entry a link); what the outcome repeats,
        # once per cause.
        link = self._links.get((src, dst))
        if link is None or link[2] != dist_m or link[3] != delay_s:
            head = (link[0] if link is not None else
                    f', "src": {self._n(src)}, "dst": {self._n(dst)}, "t_start": ')
            link = self._links[(src, dst)] = (
                head, f', "dist_m": {_f(dist_m)}, "delay_s": {_f(delay_s)}, ', dist_m, delay_s)
        fate = self._fates.get((outcome, cause))
        if fate is None:
            text = "null" if cause is None else f'"{cause}"'
            fate = self._fates[(outcome, cause)] = (
                f'"outcome": "{outcome}", "cause": {text}, "snr_db": ')
        snr = "null" if snr_db is None else _f(snr_db)
        if (t + t_start) - (t + t_start) != 0.0:  # NaN or infinite (rare): JSON has no such thing
            t, t_start = _Raw(_f(t)), _Raw(_f(t_start))  # type: ignore[assignment]
        # t and t_start are Python floats from the channel: repr is exact JSON (never NaN).
        buf = self._buf
        line = f'{{"t": {t!r}, "ev": "rx", "pkt": {pkt}{link[0]}{t_start!r}{link[1]}{fate}{snr}'
        if frames is None and range_m is None:
            buf.append(line + '}\n')
        else:
            buf.append(line + ('' if frames is None else
                               f', "frames": {frames}, "frames_ok": {frames_ok}')
                       + ('}\n' if range_m is None else f', "range_m": {_f(range_m)}}}\n'))
        if len(buf) >= 512:  # as _write does, without the call
            self._drain()

    def rx_batch(self, t: Sequence[float], pkt: int, src: str, dst: tuple[str, ...],
                 t_start: Sequence[float], dist_m: tuple[float, ...],
                 delay_s: tuple[float, ...], cause: Sequence[str | None],
                 snr_db: Sequence[float | None] | None = None) -> None:
        """Several receptions of packet ``pkt`` (``link.hooks``): the lines ``rx_fields``
        writes for them, one by one, formatted together."""
        if not math.isfinite(sum(t) + sum(t_start)):  # NaN or infinite (rare): one by one
            for i, ti in enumerate(t):
                c = cause[i]
                self.rx_fields(ti, pkt, src, dst[i], t_start[i], dist_m[i], delay_s[i],
                               "lost" if c else "delivered", c,
                               None if snr_db is None else snr_db[i])
            return
        # what the same receivers, distances and delays repeat is formatted once (a sender's
        # last ones, which the channel hands over as the same objects, known at a glance)
        last = self._last_of.get(src)
        if last is not None and last[0] is dst and last[1] is dist_m and last[2] is delay_s:
            links = last[3]
        else:
            key = (src, dst, dist_m, delay_s)
            found = self._batches.get(key)
            if found is None:
                if len(self._batches) >= 4096:
                    self._batches.clear()
                found = self._batches[key] = tuple(
                    (f', "src": {self._n(src)}, "dst": {self._n(d)}, "t_start": ',
                     f', "dist_m": {_f(x)}, "delay_s": {_f(y)}, ')
                    for d, x, y in zip(dst, dist_m, delay_s, strict=True))
            links = found
            self._last_of[src] = (dst, dist_m, delay_s, links)
        head = f', "ev": "rx", "pkt": {pkt}'
        # t and t_start are Python floats from the channel: repr is exact JSON
        if snr_db is None:
            fates = self._fate_of
            lines = [f'{{"t": {ti!r}{head}{a}{si!r}{b}{fates[c]}null}}\n'
                     for ti, si, (a, b), c in zip(t, t_start, links, cause, strict=True)]
        else:
            fates = self._fate_of
            lines = [f'{{"t": {ti!r}{head}{a}{si!r}{b}{fates[c]}'
                     f'{"null" if v is None else _f(v)}}}\n'
                     for ti, si, (a, b), c, v in zip(t, t_start, links, cause, snr_db,
                                                     strict=True)]
        buf = self._buf
        buf.extend(lines)
        if len(buf) >= 512:
            self._drain()

    def drop(self, r: DropRecord) -> None:
        # the kind is written for every kind but the own-position broadcast (traces without
        # user messages are as they always were)
        msg = "" if r.msg is None or r.msg == "position" else f', "msg": {json.dumps(r.msg)}'
        self._write(f'{{"t": {_f(r.t)}, "ev": "drop", "pkt": {r.pkt}, "src": {self._n(r.src)}, '
                    f'"cause": "{r.cause}", "bytes": {r.bytes}{msg}}}\n')

    def flush(self) -> None:
        """Write out what is gathered and flush the file."""
        if self._fh is not None:
            self._drain()
            self._fh.flush()

    def close(self) -> None:
        if self._fh is not None:
            self._drain()
            self._fh.close()
            self._fh = None

    def __enter__(self) -> JsonlSink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class MemorySink:
    """Keeps every record in lists: ``tx``, ``rx`` and ``drop`` attributes are the records."""

    def __init__(self) -> None:
        self.txs: list[TxRecord] = []
        self.rxs: list[RxRecord] = []
        self.drops: list[DropRecord] = []

    def tx(self, r: TxRecord) -> None:
        self.txs.append(r)

    def rx(self, r: RxRecord) -> None:
        self.rxs.append(r)

    def drop(self, r: DropRecord) -> None:
        self.drops.append(r)


@dataclass
class KindCounter:
    """The running figures of one message kind (``comms.by_kind`` in metrics.json)."""

    packets_sent: int = 0
    retransmissions: int = 0
    receptions: int = 0
    delivered: int = 0
    messages_delivered: int = 0
    payload_bytes_delivered: int = 0
    latency_sum_s: float = 0.0
    latency_max_s: float | None = None
    drops: Counter[str] = field(default_factory=Counter)

    def deliver(self, latency_s: float, payload_bytes: int) -> None:
        self.messages_delivered += 1
        self.payload_bytes_delivered += payload_bytes
        self.latency_sum_s += latency_s
        if self.latency_max_s is None or latency_s > self.latency_max_s:
            self.latency_max_s = latency_s

    def as_dict(self, duration: float) -> dict[str, Any]:
        n = self.messages_delivered
        return {
            "packets_sent": self.packets_sent, "retransmissions": self.retransmissions,
            "receptions": self.receptions, "delivered": self.delivered,
            "pdr": self.delivered / self.receptions if self.receptions else 0.0,
            "messages_delivered": n,
            "latency_mean_s": self.latency_sum_s / n if n else None,
            "latency_max_s": self.latency_max_s,
            "goodput_bps": 8.0 * self.payload_bytes_delivered / duration if duration > 0
            else 0.0,
            "drops_by_cause": dict(sorted(self.drops.items())),
        }


class CommsCounter:
    """Running totals for the ``comms`` section of metrics.json (CONTRACT.md).

    Latency of a delivered reception is ``t_rx_end - t_gen`` of its packet. The age of
    information of a receiver about a sender is ``t - g(t)``, ``g`` the largest generation time
    among that sender's packets delivered to it by ``t`` (0 before the first: agents start
    knowing each other's initial state), averaged exactly over ``[0, duration]`` and over ordered
    pairs. Channel utilisation is the total airtime divided by the duration.

    Per message kind (``by_kind``, see :class:`KindCounter`): the packets it put on air, its
    retransmissions (ARQ attempts after the first), receptions and deliveries, and what its
    messages achieved: a message counts as delivered once to each node it was for (every other
    node for a broadcast, its ``dst`` for a unicast, however many attempts reached it); its
    delivery latency is that first delivery's time minus its generation, retries included;
    goodput is the payload bits (``bytes - header_bytes``) of those deliveries per second.

    Parameters
    ----------
    nodes : list of str
    duration : float
        s, the run's length (AoI and utilisation are over ``[0, duration]``).
    header_bytes : int
        Bytes of every packet that are not payload (goodput leaves them out).
    """

    def __init__(self, nodes: list[str], duration: float, header_bytes: int = 0) -> None:
        self.nodes = list(nodes)
        self.duration = float(duration)
        self.header_bytes = int(header_bytes)
        self.kinds: dict[str, KindCounter] = {}
        self._unicast_done: set[int] = set()
        self.packets_sent = 0
        self.receptions = 0
        self.delivered = 0
        self.lost_by_cause: Counter[str] = Counter()
        self.drops_by_cause: Counter[str] = Counter()
        self.airtime_s = 0.0
        self._latency_sum = 0.0
        # pkt -> [t_gen, receptions still to come, its kind, its dst, its payload bytes]:
        # one entry per packet on air, one lookup per reception
        self._open: dict[int, list[Any]] = {}
        self._fanout = max(len(self.nodes) - 1, 0)
        self._tallies: dict[tuple[str | None, ...], tuple[int, tuple[tuple[str, int], ...]]] = {}
        # (dst, src) -> [time of last change of g, g, integral of g up to that time]
        self._aoi: dict[tuple[str, str], list[float]] = defaultdict(lambda: [0.0, 0.0, 0.0])

    def _kind(self, msg: str) -> KindCounter:
        k = self.kinds.get(msg)
        if k is None:
            k = self.kinds[msg] = KindCounter()
        return k

    def tx(self, r: TxRecord) -> None:
        self.packets_sent += 1
        self.airtime_s += r.t_end - r.t
        kind = self.kinds.get(r.msg) or self._kind(r.msg)
        kind.packets_sent += 1
        if r.attempt is not None and r.attempt > 1:
            kind.retransmissions += 1
        if self._fanout:
            self._open[r.pkt] = [r.t_gen, self._fanout, kind, r.dst,
                                 r.bytes - self.header_bytes]

    def rx(self, r: RxRecord) -> None:
        self.rx_fields(r.t, r.pkt, r.src, r.dst, r.t_start, r.dist_m, r.delay_s, r.outcome,
                       r.cause)

    def rx_fields(self, t: float, pkt: int, src: str, dst: str, t_start: float, dist_m: float,
                  delay_s: float, outcome: str, cause: str | None, *_: Any) -> None:
        """``rx`` with the record's fields as arguments (``link.hooks``: no record is built)."""
        self.receptions += 1
        packet = self._open.get(pkt)
        if packet is None:
            t_gen = t_start - delay_s
        else:
            t_gen = packet[0]
            packet[1] -= 1
            if packet[1] <= 0:
                del self._open[pkt]
            _, _, kind, to, payload = packet
            kind.receptions += 1
            if cause is None:
                kind.delivered += 1
                if to is None or (to == dst and pkt not in self._unicast_done):
                    if to is not None:
                        self._unicast_done.add(pkt)
                    kind.deliver(t - t_gen, payload)
        if cause is not None:
            self.lost_by_cause[cause] += 1
            return
        self.delivered += 1
        self._latency_sum += t - t_gen
        if t <= self.duration:
            state = self._aoi[(dst, src)]
            if t_gen > state[1]:
                state[2] += state[1] * (t - state[0])
                state[0], state[1] = t, t_gen

    def rx_batch(self, t: Sequence[float], pkt: int, src: str, dst: tuple[str, ...],
                 t_start: Sequence[float], dist_m: tuple[float, ...],
                 delay_s: tuple[float, ...], cause: Sequence[str | None],
                 snr_db: Sequence[float | None] | None = None) -> None:
        """Several receptions of packet ``pkt`` (``link.hooks``): what ``rx_fields`` does for
        each, in the same order (the same sums, to the last bit), counted together."""
        n = len(t)
        packet = self._open.get(pkt)
        if not n:
            return
        if packet is None or packet[1] < n:  # not from this run's transmissions: one by one
            for i, ti in enumerate(t):
                c = cause[i]
                self.rx_fields(ti, pkt, src, dst[i], t_start[i], dist_m[i], delay_s[i],
                               "lost" if c else "delivered", c)
            return
        self.receptions += n
        t_gen, left, kind, to, payload = packet
        if left <= n:
            del self._open[pkt]
        else:
            packet[1] = left - n
        kind.receptions += n
        # the losses by cause: the same few tuples of causes come again and again (the
        # channel hands out one per pattern of fates), so their tallies are kept
        key = cause if type(cause) is tuple else tuple(cause)
        tally = self._tallies.get(key)
        if tally is None:
            if len(self._tallies) >= 4096:
                self._tallies.clear()
            counts = Counter(key)
            tally = self._tallies[key] = (counts[None], tuple(
                (c, k) for c, k in counts.items() if c is not None))
        done, losses = tally
        lost = self.lost_by_cause
        for c, k in losses:
            lost[c] += k
        if not done:
            return
        duration = self.duration
        total = self._latency_sum
        # a broadcast's deliveries as ``kind.deliver`` would count them, one by one
        k_sum, k_max = kind.latency_sum_s, kind.latency_max_s
        for i, c in enumerate(cause):
            if c is not None:
                continue
            ti = t[i]
            d = dst[i]
            latency = ti - t_gen
            if to is None:
                k_sum += latency
                if k_max is None or latency > k_max:
                    k_max = latency
            elif to == d and pkt not in self._unicast_done:
                self._unicast_done.add(pkt)
                kind.deliver(latency, payload)
            total += latency
            if ti <= duration:
                state = self._aoi[(d, src)]
                if t_gen > state[1]:
                    state[2] += state[1] * (ti - state[0])
                    state[0], state[1] = ti, t_gen
        self._latency_sum = total
        if to is None:
            kind.messages_delivered += done
            kind.payload_bytes_delivered += done * payload
            kind.latency_sum_s, kind.latency_max_s = k_sum, k_max
        kind.delivered += done
        self.delivered += done

    def drop(self, r: DropRecord) -> None:
        self.drops_by_cause[r.cause] += 1
        self._kind(r.msg or "position").drops[r.cause] += 1

    def aoi_mean_s(self) -> float | None:
        """Mean age of information over ordered pairs and ``[0, duration]``."""
        T = self.duration
        pairs = [(d, s) for d in self.nodes for s in self.nodes if d != s]
        if not pairs or T <= 0:
            return None
        total = 0.0
        for pair in pairs:
            t_last, g, integral = self._aoi.get(pair, (0.0, 0.0, 0.0))
            integral += g * (T - t_last)
            total += (T * T / 2.0 - integral) / T
        return total / len(pairs)

    def as_dict(self) -> dict[str, Any]:
        """The ``comms`` section of metrics.json."""
        return {
            "packets_sent": self.packets_sent,
            "receptions": self.receptions,
            "delivered": self.delivered,
            "pdr": self.delivered / self.receptions if self.receptions else 0.0,
            "lost_by_cause": dict(sorted(self.lost_by_cause.items())),
            "drops_by_cause": dict(sorted(self.drops_by_cause.items())),
            "latency_mean_s": self._latency_sum / self.delivered if self.delivered else None,
            "aoi_mean_s": self.aoi_mean_s(),
            "channel_utilization": self.airtime_s / self.duration if self.duration > 0 else 0.0,
            "by_kind": {name: k.as_dict(self.duration) for name, k in sorted(self.kinds.items())},
        }
