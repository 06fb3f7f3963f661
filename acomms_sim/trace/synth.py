"""Synthetic runs: a kinematic stand-in for the simulator, for tests, docs and benchmarks.

Lives here: :func:`synthetic_run`, which writes a run folder (``trace.jsonl``,
``states.parquet``, ``estimates.parquet``) for a made-up formation: agents circling a target
that swims north, ALOHA broadcasts, and each reception's fate worked out from the geometry,
the other transmissions and a dropout schedule; and :func:`write_synthetic_trace`, a trace of
about N records for benchmarks. Not here: anything the simulator itself uses. The channel is a
caricature (a range cut-off, a log-distance SNR, Bernoulli loss) and the estimates are dead
reckoning from the last delivered position, so the figures these runs give say nothing about
acoustics; they only exercise the trace tools with every record type and most causes.

Run ``python -m acomms_sim.trace.synth OUT_DIR`` to write the demo run of
docs/inspecting-traces.md.
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from acomms_sim.trace.read import SCHEMA

DEMO_DROPOUTS: tuple[dict[str, Any], ...] = (
    {"node": "auv2", "link": None, "start": 40.0, "end": 70.0, "mode": "tx"},
    {"node": "auv3", "link": None, "start": 90.0, "end": 110.0, "mode": "rx"},
    {"node": None, "link": ["auv1", "auv4"], "start": 20.0, "end": 35.0, "mode": None},
)
"""The dropout schedule of the demo run (a silent auv2, a deaf auv3, one link down)."""


def _positions(t: np.ndarray, i: int, n: int, *, radius: float, omega: float,
               target_speed: float, drift: float) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity (m, m/s; shape (len(t), 3)) of agent ``i`` of ``n`` at times t."""
    theta = 2 * math.pi * i / n + omega * t
    r = radius + drift * t
    c, s = np.cos(theta), np.sin(theta)
    pos = np.column_stack([r * c, target_speed * t + r * s, np.full_like(t, -10.0)])
    vel = np.column_stack([drift * c - r * omega * s,
                           target_speed + drift * s + r * omega * c, np.zeros_like(t)])
    return pos, vel


def _in_windows(t: np.ndarray, windows: Sequence[tuple[float, float]]) -> np.ndarray:
    hit = np.zeros(t.shape, dtype=bool)
    for start, end in windows:
        hit |= (t >= start) & (t < end)
    return hit


def _generate(*, n_nodes: int, duration: float, seed: int, broadcast_period: float,
              byte_rate: float, packet_bytes: int, header_bytes: int, preamble_s: float,
              sound_speed: float, radius: float, omega: float, target_speed: float,
              drift_last: float, access_delay_s: float, jitter_s: float, p_loss: float,
              max_range: float, snr_threshold_db: float, status_every: int,
              dropouts: Sequence[dict[str, Any]]) -> tuple[dict[str, Any], pd.DataFrame]:
    rng = np.random.default_rng(seed)
    nodes = [f"auv{i + 1}" for i in range(n_nodes)]
    index = {name: i for i, name in enumerate(nodes)}
    drift = [drift_last if i == n_nodes - 1 and n_nodes > 1 else 0.0 for i in range(n_nodes)]
    kin = {"radius": radius, "omega": omega, "target_speed": target_speed}
    airtime = (header_bytes + packet_bytes) / byte_rate + preamble_s
    ends = [math.inf if d.get("end") is None else float(d["end"]) for d in dropouts]

    def node_windows(i: int, modes: tuple[str, ...]) -> list[tuple[float, float]]:
        return [(float(d["start"]), e) for d, e in zip(dropouts, ends, strict=True)
                if d.get("node") == nodes[i] and (d.get("mode") or "tx") in modes]

    # Generation: one message per period per node, from a random phase.
    gen_src, gen_t = [], []
    for i in range(n_nodes):
        k = np.arange(int(duration / broadcast_period) + 1)
        g = rng.uniform(0, broadcast_period) + k * broadcast_period
        g = g + rng.uniform(0, jitter_s, g.size) if jitter_s > 0 else g
        g = g[g < duration]
        gen_src.append(np.full(g.size, i))
        gen_t.append(g)
    src = np.concatenate(gen_src)
    t_gen = np.round(np.concatenate(gen_t), 6)
    pkt = np.empty(src.size, dtype=np.int64)
    pkt[np.argsort(t_gen, kind="stable")] = np.arange(1, src.size + 1)
    silenced = np.zeros(src.size, dtype=bool)
    for i in range(n_nodes):
        mine = src == i
        silenced[mine] = _in_windows(t_gen[mine], node_windows(i, ("tx", "both")))
    on_air = ~silenced
    t_tx = np.round(t_gen + rng.uniform(0, access_delay_s, src.size), 6)
    msg = np.where((pkt % status_every) == 0, "status", "position") if status_every else \
        np.full(src.size, "position")

    tx_src, tx_t, tx_pkt = src[on_air], t_tx[on_air], pkt[on_air]
    tx_end = np.round(tx_t + airtime, 6)

    # Receptions: every on-air packet at every other node.
    parts = []
    pos_at = {}
    for i in range(n_nodes):
        pos_at[i] = _positions(tx_t, i, n_nodes, drift=drift[i], **kin)[0]
    for j in range(n_nodes):
        sel = tx_src != j
        s_idx = np.flatnonzero(sel)
        src_pos = np.empty((s_idx.size, 3))
        for i in range(n_nodes):
            m = tx_src[s_idx] == i
            src_pos[m] = pos_at[i][s_idx[m]]
        dist = np.linalg.norm(src_pos - pos_at[j][s_idx], axis=1)
        parts.append(pd.DataFrame({"k": s_idx, "dst": j, "dist": dist}))
    rx = pd.concat(parts, ignore_index=True)
    k = rx["k"].to_numpy()
    dist = rx["dist"].to_numpy()
    dst = rx["dst"].to_numpy()
    delay = dist / sound_speed
    t_start = np.round(tx_t[k] + delay, 6)
    t_rx = np.round(t_start + airtime, 6)
    rsrc = tx_src[k]
    cause = np.full(k.size, None, dtype=object)
    snr = 6.0 + 20 * np.log10(max_range * 0.85 / np.maximum(dist, 1.0)) \
        + snr_threshold_db - 6.0 + rng.normal(0, 1.5, k.size)
    lost_random = rng.random(k.size) < p_loss

    def mark(mask: np.ndarray, name: str) -> None:
        cause[mask & (cause == None)] = name  # noqa: E711 (elementwise on an object array)

    for d, e in zip(dropouts, ends, strict=True):
        if d.get("link") is not None:
            a, b = index[d["link"][0]], index[d["link"][1]]
            mark((rsrc == a) & (dst == b) & (t_start >= float(d["start"])) & (t_start < e),
                 "link_down")
    for j in range(n_nodes):
        mine = dst == j
        mark(mine & _in_windows(t_start, node_windows(j, ("rx", "both"))), "rx_dropout")
        own = np.sort(tx_t[tx_src == j])
        idx = np.searchsorted(own, t_rx[mine], side="left") - 1
        busy = np.zeros(idx.size, dtype=bool)
        ok = idx >= 0
        busy[ok] = own[idx[ok]] + airtime > t_start[mine][ok]
        hd = np.zeros(k.size, dtype=bool)
        hd[np.flatnonzero(mine)] = busy
        mark(hd, "half_duplex")
        where = np.flatnonzero(mine)
        order = where[np.argsort(t_start[where], kind="stable")]
        ts, te = t_start[order], t_rx[order]
        clash = np.zeros(order.size, dtype=bool)
        clash[1:] |= ts[1:] < te[:-1]
        clash[:-1] |= te[:-1] > ts[1:]
        col = np.zeros(k.size, dtype=bool)
        col[order] = clash
        mark(col, "collision")
    out_of_range = dist > max_range
    mark(out_of_range, "range")
    mark(snr < snr_threshold_db, "snr")
    mark(lost_random, "random_loss")
    snr_db: np.ndarray = np.where(out_of_range, np.nan, np.round(snr, 2))

    ev_names = np.array(["tx", "rx", "drop"], dtype=object)
    node_names = np.array(nodes, dtype=object)
    frames = [
        pd.DataFrame({"t": tx_t, "ev": ev_names[0], "pkt": tx_pkt, "src": node_names[tx_src],
                      "bytes": header_bytes + packet_bytes, "t_end": tx_end,
                      "msg": msg[on_air], "t_gen": t_gen[on_air], "order": 0}),
        pd.DataFrame({"t": t_rx, "ev": ev_names[1], "pkt": tx_pkt[k], "src": node_names[rsrc],
                      "dst": node_names[dst], "t_start": t_start,
                      "dist_m": np.round(dist, 3), "delay_s": np.round(delay, 6),
                      "outcome": np.where(cause == None, "delivered", "lost"),  # noqa: E711
                      "cause": cause, "snr_db": snr_db, "order": 1}),
        pd.DataFrame({"t": t_gen[silenced], "ev": ev_names[2], "pkt": pkt[silenced],
                      "src": node_names[src[silenced]], "cause": "tx_dropout",
                      "bytes": header_bytes + packet_bytes, "order": 2}),
    ]
    records = pd.concat(frames, ignore_index=True)
    records = records.sort_values(["t", "order", "pkt"], kind="stable", ignore_index=True)
    header = {
        "schema": SCHEMA, "scenario": "synthetic", "seed": seed, "nodes": nodes,
        "byte_rate": byte_rate, "sound_speed": sound_speed, "duration": duration,
        "header_bytes": header_bytes, "preamble_s": preamble_s,
        "broadcast_period": broadcast_period,
        "dropouts": [{"node": d.get("node"), "link": d.get("link"), "start": float(d["start"]),
                      "end": None if d.get("end") is None else float(d["end"]),
                      "mode": (d.get("mode") or "tx") if d.get("node") else None}
                     for d in dropouts],
    }
    return header, records


def _json_value(name: str, v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "null"
    if isinstance(v, str):
        return json.dumps(v)
    if name in ("pkt", "bytes"):
        return str(int(v))
    return repr(float(v))


_FIELDS = {
    "tx": ("t", "ev", "pkt", "src", "bytes", "t_end", "msg", "t_gen"),
    "rx": ("t", "ev", "pkt", "src", "dst", "t_start", "dist_m", "delay_s", "outcome", "cause",
           "snr_db"),
    "drop": ("t", "ev", "pkt", "src", "cause", "bytes"),
}


def _write_trace(path: Path, header: dict[str, Any], records: pd.DataFrame) -> None:
    cols = [c for c in records.columns if c != "order"]
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(json.dumps(header) + "\n")
        for start in range(0, len(records), 100_000):
            chunk = records.iloc[start:start + 100_000]
            lines = []
            for row in chunk[cols].itertuples(index=False, name=None):
                rec = dict(zip(cols, row, strict=True))
                lines.append("{" + ", ".join(f'"{f}": {_json_value(f, rec[f])}'
                                             for f in _FIELDS[rec["ev"]]) + "}\n")
            fh.write("".join(lines))


def _states_and_estimates(header: dict[str, Any], records: pd.DataFrame, *, state_rate: float,
                          seed: int, kin: dict[str, float],
                          drift_last: float) -> tuple[pd.DataFrame, pd.DataFrame]:
    rng = np.random.default_rng(seed + 1)
    nodes = header["nodes"]
    n = len(nodes)
    duration = float(header["duration"])
    times = np.round(np.arange(0.0, duration + 1e-9, 1.0 / state_rate), 6)
    states = []
    track = {}
    for i, name in enumerate(nodes):
        d = drift_last if i == n - 1 and n > 1 else 0.0
        pos, vel = _positions(times, i, n, drift=d, **kin)
        track[name] = (d, i)
        yaw = np.arctan2(vel[:, 1], vel[:, 0])
        states.append(pd.DataFrame({"t": times, "id": name, "x": pos[:, 0], "y": pos[:, 1],
                                    "z": pos[:, 2], "roll": 0.0, "pitch": 0.0, "yaw": yaw,
                                    "u": np.linalg.norm(vel, axis=1), "v": 0.0, "w": 0.0,
                                    "p": 0.0, "q": 0.0, "r": kin["omega"]}))
    states.append(pd.DataFrame({"t": times, "id": "target", "x": 0.0,
                                "y": kin["target_speed"] * times, "z": -10.0, "roll": 0.0,
                                "pitch": 0.0, "yaw": math.pi / 2, "u": kin["target_speed"],
                                "v": 0.0, "w": 0.0, "p": 0.0, "q": 0.0, "r": 0.0}))
    rx = records[(records["ev"] == "rx") & (records["outcome"] == "delivered")]
    tx = records[records["ev"] == "tx"].set_index("pkt")["t_gen"]
    estimates = []
    for obs in nodes:
        for subj in nodes:
            if obs == subj:
                continue
            link = rx[(rx["src"] == subj) & (rx["dst"] == obs)]
            r_t = link["t"].to_numpy()
            g = np.maximum.accumulate(tx.reindex(link["pkt"]).to_numpy()) if len(link) else \
                np.zeros(0)
            idx = np.searchsorted(r_t, times, side="right") - 1
            G = np.where(idx >= 0, g[np.maximum(idx, 0)] if g.size else 0.0, 0.0)
            d, i = track[subj]
            pos_g, vel_g = _positions(G, i, n, drift=d, **kin)
            age = (times - G)[:, None]
            est = pos_g + vel_g * age + rng.normal(0, 0.3, (times.size, 3))
            var = 0.09 + 0.05 * age[:, 0] ** 2
            estimates.append(pd.DataFrame({"t": times, "observer": obs, "subject": subj,
                                           "x": est[:, 0], "y": est[:, 1], "z": est[:, 2],
                                           "var_x": var, "var_y": var, "var_z": var}))
    return pd.concat(states, ignore_index=True), pd.concat(estimates, ignore_index=True)


def synthetic_run(out_dir: str | os.PathLike[str], *, n_nodes: int = 4, duration: float = 180.0,
                  seed: int = 1, broadcast_period: float = 2.0, byte_rate: float = 200.0,
                  packet_bytes: int = 16, header_bytes: int = 8, preamble_s: float = 0.0,
                  sound_speed: float = 1500.0, radius: float = 40.0, drift_last: float = 2.5,
                  p_loss: float = 0.05, max_range: float = 400.0,
                  dropouts: Sequence[dict[str, Any]] | None = DEMO_DROPOUTS,
                  state_rate: float = 2.0, states: bool = True) -> Path:
    """Write a synthetic run folder: ``trace.jsonl`` (+ ``states.parquet``, ``estimates.parquet``).

    Parameters
    ----------
    out_dir : str or Path
        Created if needed; files in it are replaced.
    n_nodes : int
        Agents ``auv1..auvN`` on a circle of ``radius`` m around a target swimming north at
        0.5 m/s; the circle turns at 0.02 rad/s.
    duration : float
        s; no packet is generated at or after it.
    drift_last : float
        m/s at which the last agent's orbit radius grows, so it drifts out of range.
    p_loss : float
        Probability that an otherwise good reception is lost (``random_loss``).
    max_range : float
        m; farther receptions are lost (``range``); SNR falls with log distance and crosses the
        threshold (``snr``) a little inside it.
    dropouts : sequence of dict
        Header-style windows (node or link, start, end, mode); default :data:`DEMO_DROPOUTS`
        (they name auv1..auv4, so pass ``[]`` for fewer nodes).
    state_rate : float
        Hz of states and estimates.
    states : bool
        Also write ``states.parquet`` and ``estimates.parquet``.

    Returns
    -------
    Path
        The run folder.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    kin = {"radius": radius, "omega": 0.02, "target_speed": 0.5}
    windows: list[dict[str, Any]] = list(dropouts) if dropouts else []
    header, records = _generate(
        n_nodes=n_nodes, duration=duration, seed=seed, broadcast_period=broadcast_period,
        byte_rate=byte_rate, packet_bytes=packet_bytes, header_bytes=header_bytes,
        preamble_s=preamble_s, sound_speed=sound_speed, drift_last=drift_last,
        access_delay_s=0.05, jitter_s=0.5, p_loss=p_loss, max_range=max_range,
        snr_threshold_db=6.0, status_every=10, dropouts=windows, **kin)
    _write_trace(out / "trace.jsonl", header, records)
    if states:
        st, est = _states_and_estimates(header, records, state_rate=state_rate, seed=seed,
                                        kin=kin, drift_last=drift_last)
        st.to_parquet(out / "states.parquet", index=False)
        est.to_parquet(out / "estimates.parquet", index=False)
    return out


def write_synthetic_trace(path: str | os.PathLike[str], n_records: int, *, n_nodes: int = 6,
                          seed: int = 1) -> dict[str, Any]:
    """Write a synthetic ``trace.jsonl`` of about ``n_records`` records (for benchmarks).

    Six agents broadcast once a second, 24-byte packets at 400 B/s (offered load 0.36), with
    collisions, half-duplex losses, 5 % random loss and dropout windows. Returns the header.
    """
    period = 1.0
    duration = float(max(1, round(n_records * period / (n_nodes * n_nodes))))
    dropouts: list[dict[str, Any]] = [
        {"node": "auv2", "start": duration * 0.2, "end": duration * 0.25, "mode": "tx"},
        {"node": "auv3", "start": duration * 0.5, "end": duration * 0.55, "mode": "rx"},
        {"node": None, "link": ["auv1", "auv4"], "start": duration * 0.7, "end": None},
    ] if n_nodes >= 4 else []
    header, records = _generate(
        n_nodes=n_nodes, duration=duration, seed=seed, broadcast_period=period, byte_rate=400.0,
        packet_bytes=24, header_bytes=0, preamble_s=0.0, sound_speed=1500.0, radius=60.0,
        omega=0.02, target_speed=0.5, drift_last=0.0, access_delay_s=0.05, jitter_s=0.5,
        p_loss=0.05, max_range=400.0, snr_threshold_db=6.0, status_every=10, dropouts=dropouts)
    _write_trace(Path(path), header, records)
    return header


if __name__ == "__main__":  # pragma: no cover
    target = sys.argv[1] if len(sys.argv) > 1 else "runs/demo"
    print(synthetic_run(target))
