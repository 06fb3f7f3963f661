"""ns-3 UAN reference: receptions per wall-second on aloha-ring, and delivered counts on rings.

Run (never in the project's venv; ns-3 lives in its own, see benchmarks/README.md):
``/work/ns3venv/bin/python benchmarks/ns3_aloha_ring.py [--repeat 5] [--duration 1000]
[--seed 1 | --phases acomms | --phases 0.1,0.2,...] [--per default|common]
[--trace none|ascii|both] [--nodes 8] [--radius 10] [--fc-khz 25] [--band-khz 5] [--json]``

``--cases FILE.json`` runs, untimed, every case of a JSON list ``[{"nodes": N, "radius": R,
"phases": [...], "duration": S, "fc_khz": F, "band_khz": B}, ...]`` and prints one JSON line
per case with ns-3's counts (``tx``, ``arrivals``, ``rx_ok``, ``rx_error``): what
``benchmarks/lock_on_vs_ns3.py`` compares acomms-sim's ``collisions: {kind: lock_on}`` with.
The budget is ns-3's defaults: ``UanPhyGen`` TxPower 190 dB, RxThreshold 10 dB,
``UanPhyPerGenDefault`` 8 dB, ``UanNoiseModelDefault`` wind 1 m/s, shipping 0,
``UanPropModelThorp`` spreading 1.5, 1500 m/s.

The workload, built with the ns-3 Python bindings (``from ns import ns``, cppyy): 8 static
nodes evenly on a 10 m circle at one depth, each broadcasting a 23-byte frame (20-byte payload +
3-byte ``UanHeaderCommon``) every second from a phase in [0, 1) s, until ``--duration``;
``UanMacAloha``, ``UanTransducerHd``, ``UanPhyGen`` with one custom ``UanTxMode`` (FSK, 800 bit/s,
800 symbols/s, 25 kHz centre, 5 kHz band: 0.23 s on air), ``UanPhyCalcSinrDefault`` and
``UanPhyPerGenDefault`` (8 dB SINR threshold; ``--per common`` for ``UanPhyPerCommonModes``),
``UanPropModelThorp`` (1500 m/s, 1.5 x 10 log10 d + Thorp absorption) and
``UanNoiseModelDefault``.

What is counted. A reception is one arrival of one transmission at one other node: 7 per
transmission, whatever becomes of it, which is what bench_link.py counts. UanPhyGen's ``RxOk`` /
``RxError`` do not give that: they fire only for the packet the PHY locked on to, so an arrival
while the receiver transmits, while it is locked on another packet, below ``RxThreshold`` at
its start, or cut by the receiver's own transmission, has no PHY verdict at all. Arrivals are
therefore counted where ``UanChannel::TxPacket`` schedules them, by a subclass of
``UanPropModelThorp`` whose ``GetPathLossDb`` (called once per receiver) bumps a counter; the
PHY's ``Tx``, ``RxOk`` and ``RxError`` are counted too, and everything else is reported as
lost without a PHY verdict.

Against acomms-sim (``collisions: true``, ``half_duplex: true``). Arrivals on this ring are
7.7 to 20 m away, at most 6.3 dB apart (15 log10 d), under the 8 dB PER threshold: any overlap
at a receiver fails the frame the PHY is locked on, and the other is never locked on, so both
are lost, as in acomms-sim's protocol model; an arrival during the receiver's transmission is
dropped, and a transmission start kills the frame being received, as in acomms-sim. Given the
same phases, ``RxOk`` equals acomms-sim's delivered count (checked on 8 phase sets, 0 to 21000).

What the bindings cannot do, and the workaround. Python callables cannot be connected to ns-3
trace sources ("Callback based tracing is not yet properly supported for Python", ns-3 manual),
and a Python function scheduled with ``Simulator::Schedule`` would put the interpreter inside the
timed event loop. So the trace sinks, the periodic sender and the counting propagation model are
a few lines of C++ JIT-compiled by cppyy (``ns.cppyy.cppdef``); the topology is built from Python.
``Simulator.Run()`` then runs C++ only, and it alone is timed (``time.perf_counter``).

``--trace ascii`` times runs with ``UanHelper.EnableAsciiAll`` writing to a file instead, for
bench_link.py's "trace written" case; ns-3 writes a line per PHY ``Tx`` and ``RxOk`` only (none
for a lost reception). It calls ``Packet::EnablePrinting``, which aborts once any packet was made
without metadata and cannot be undone, so ``--trace both`` runs the ascii case in a child
process.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import math
import os
import platform
import random
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any

N_NODES = 8
RADIUS_M = 10.0
Z_M = -10.0  # same depth for all, as in acomms-sim
FRAME_BYTES = 23
UAN_HEADER_BYTES = 3  # UanHeaderCommon: dest, src, type/protocol bits (checked at run time)
PERIOD_S = 1.0
RATE_BPS = 800

# The phases of acomms-sim's aloha-ring (seed 1): Streams(1).get(f"phase/auv{i}").uniform(0, 1)
# for auv1..auv8, node i at angle 90 - 45 (i - 1) degrees, as acomms_sim/scenario/build.py draws
# them. With these every frame overlaps another's, so nothing is delivered (acomms-sim: 32006
# collision + 23994 half_duplex of 56000).
ACOMMS_PHASES = (0.9345293318453352, 0.13252138986811013, 0.6616768346921164,
                 0.601845703238437, 0.8467776065420141, 0.7319000489745261,
                 0.4055492709686147, 0.060882245823223546)

CPP_HELPERS = r"""
namespace aloha_ring_bench {
using namespace ns3;

struct Counts {
    uint64_t tx = 0;
    uint64_t arrivals = 0;
    uint64_t rxOk = 0;
    uint64_t rxError = 0;
    uint32_t frameBytes = 0;
};

inline Counts& counts() { static Counts c; return c; }
inline void Reset() { counts() = Counts(); }

// Thorp with a counter: UanChannel::TxPacket calls GetPathLossDb once per other node, i.e.
// once per reception it schedules.
class CountingThorp : public UanPropModelThorp {
  public:
    double GetPathLossDb(Ptr<MobilityModel> a, Ptr<MobilityModel> b, UanTxMode mode) override {
        ++counts().arrivals;
        return UanPropModelThorp::GetPathLossDb(a, b, mode);
    }
};

inline void OnTx(Ptr<const Packet> p, double, UanTxMode) {
    ++counts().tx;
    counts().frameBytes = p->GetSize();
}
inline void OnRxOk(Ptr<const Packet>, double, UanTxMode) { ++counts().rxOk; }
inline void OnRxError(Ptr<const Packet>, double, UanTxMode) { ++counts().rxError; }

inline Ptr<UanChannel> MakeChannel() {
    Ptr<UanChannel> channel = CreateObject<UanChannel>();
    channel->SetPropagationModel(CreateObject<CountingThorp>());
    channel->SetNoiseModel(CreateObject<UanNoiseModelDefault>());
    return channel;
}

inline void Wire(Ptr<NetDevice> dev) {
    Ptr<UanPhy> phy = DynamicCast<UanNetDevice>(dev)->GetPhy();
    phy->TraceConnectWithoutContext("Tx", MakeCallback(&OnTx));
    phy->TraceConnectWithoutContext("RxOk", MakeCallback(&OnRxOk));
    phy->TraceConnectWithoutContext("RxError", MakeCallback(&OnRxError));
}

// Broadcast one frame now, and the next one period later while it is before end.
inline void SendPeriodic(Ptr<NetDevice> dev, uint32_t payload, Time period, Time end) {
    dev->Send(Create<Packet>(payload), dev->GetBroadcast(), 0);
    if (Simulator::Now() + period < end) {
        Simulator::Schedule(period, &SendPeriodic, dev, payload, period, end);
    }
}

inline void StartPeriodic(Ptr<NetDevice> dev, double phase, uint32_t payload, double period,
                          double end) {
    if (phase < end) {
        Simulator::Schedule(Seconds(phase), &SendPeriodic, dev, payload, Seconds(period),
                            Seconds(end));
    }
}
}  // namespace aloha_ring_bench
"""


def load_ns() -> Any:
    """Import the ns-3 bindings (slow: cppyy parses the headers) and JIT the helpers."""
    try:
        from ns import ns  # type: ignore[import-not-found]
    except ImportError as exc:  # ModuleNotFoundError, or cppyy failing to load the libraries
        raise SystemExit(
            f"cannot import the ns-3 Python bindings ({exc}).\n"
            "Install them in their own virtualenv and run this script with its python:\n"
            "  python3 -m venv /work/ns3venv && /work/ns3venv/bin/pip install ns3==3.44.post0\n"
            "  /work/ns3venv/bin/python benchmarks/ns3_aloha_ring.py") from None
    ns.cppyy.cppdef(CPP_HELPERS)
    return ns


def draw_phases(seed: int, n: int = N_NODES) -> list[float]:
    rng = random.Random(seed)
    return [rng.uniform(0.0, PERIOD_S) for _ in range(n)]


def build(ns: Any, phases: list[float], duration: float, per_model: str, seed: int,
          radius: float = RADIUS_M, fc_khz: float = 25.0, band_khz: float = 5.0) -> Any:
    """Nodes (one per phase), devices, positions, traffic and counters for one run; returns
    what must be kept alive until Simulator.Destroy()."""
    cpp = ns.cppyy.gbl.aloha_ring_bench
    cpp.Reset()
    ns.RngSeedManager.SetSeed(seed)
    ns.RngSeedManager.SetRun(1)
    n_nodes = len(phases)

    nodes = ns.NodeContainer()
    nodes.Create(n_nodes)
    positions = ns.CreateObject[ns.ListPositionAllocator]()
    for i in range(n_nodes):
        angle = math.pi / 2 - 2 * math.pi * i / n_nodes  # auv1 at north, then clockwise
        positions.Add(ns.Vector(radius * math.cos(angle), radius * math.sin(angle), Z_M))
    mobility = ns.MobilityHelper()
    mobility.SetPositionAllocator(positions)
    mobility.SetMobilityModel("ns3::ConstantPositionMobilityModel")
    mobility.Install(nodes)

    mode = ns.UanTxModeFactory.CreateMode(ns.UanTxMode.FSK, RATE_BPS, RATE_BPS,
                                          round(fc_khz * 1000), round(band_khz * 1000), 2,
                                          "FSK-800")
    modes = ns.UanModesList()
    modes.AppendMode(mode)
    per = {"default": "ns3::UanPhyPerGenDefault", "common": "ns3::UanPhyPerCommonModes"}[per_model]
    uan = ns.UanHelper()
    uan.SetMac("ns3::UanMacAloha")
    uan.SetTransducer("ns3::UanTransducerHd")
    uan.SetPhy("ns3::UanPhyGen",
               "PerModel", ns.StringValue(per),
               "SinrModel", ns.StringValue("ns3::UanPhyCalcSinrDefault"),
               "SupportedModes", ns.UanModesListValue(modes))
    channel = cpp.MakeChannel()
    devices = uan.Install(nodes, channel)

    payload = FRAME_BYTES - UAN_HEADER_BYTES
    for i in range(n_nodes):
        dev = devices.Get(i)
        cpp.Wire(dev)
        cpp.StartPeriodic(dev, phases[i], payload, PERIOD_S, duration)
    # Safety net only: the run ends by itself once the last reception is resolved.
    ns.Simulator.Stop(ns.Seconds(duration + 60.0))
    return uan, nodes, devices, channel, positions


def once(ns: Any, phases: list[float], duration: float, per_model: str, seed: int,
         ascii_path: str | None, **geometry: float) -> tuple[dict[str, int], float, float]:
    keep = build(ns, phases, duration, per_model, seed, **geometry)
    stream = None
    if ascii_path is not None:
        stream = ns.cppyy.gbl.std.ofstream(ascii_path)
        keep[0].EnableAsciiAll(stream)
    t0, c0 = time.perf_counter(), time.process_time()
    ns.Simulator.Run()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    c = ns.cppyy.gbl.aloha_ring_bench.counts()
    out = {"tx": int(c.tx), "arrivals": int(c.arrivals), "rx_ok": int(c.rxOk),
           "rx_error": int(c.rxError), "frame_bytes": int(c.frameBytes)}
    ns.Simulator.Destroy()
    if stream is not None:
        stream.close()
    del keep
    return out, wall, cpu


def ns3_version() -> str:
    try:
        return importlib.metadata.version("ns3")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def report(label: str, counts: dict[str, int], walls: list[float], as_json: bool = False,
           cpus: list[float] | None = None) -> None:
    n = counts["arrivals"]
    if as_json:  # for benchmarks/bench_link.py --ns3, which prints the ratio
        print(json.dumps({"case": label, "receptions": n, "walls": walls, "cpus": cpus}),
              flush=True)
    best, median = min(walls), statistics.median(walls)
    print(f"{label:14s} receptions {n:7d}  wall best {best:.4f} s  median {median:.4f} s"
          f"  -> {n / best:,.0f} receptions/s (best), {n / median:,.0f} (median)")


def parse_phases(text: str | None, seed: int, n: int = N_NODES) -> list[float]:
    if text is None:
        return draw_phases(seed, n)
    if text == "acomms":
        return list(ACOMMS_PHASES)
    phases = [float(x) for x in text.split(",")]
    if len(phases) != n or not all(0.0 <= p < PERIOD_S for p in phases):
        raise SystemExit(f"--phases needs {n} comma-separated values in [0, {PERIOD_S})")
    return phases


def run_cases(ns: Any, path: str, per_model: str, seed: int) -> None:
    """One untimed run per case of the JSON list in ``path``; a JSON line of counts each."""
    with open(path, encoding="utf-8") as f:
        cases = json.load(f)
    for case in cases:
        geometry = {"radius": float(case["radius"]), "fc_khz": float(case.get("fc_khz", 22.0)),
                    "band_khz": float(case.get("band_khz", 4.0))}
        counts, _, _ = once(ns, [float(p) for p in case["phases"]], float(case["duration"]),
                         per_model, seed, None, **geometry)
        print(json.dumps({**case, **counts}), flush=True)


def run_case(ns: Any, label: str, args: argparse.Namespace, phases: list[float],
             ascii_path: str | None) -> None:
    walls, cpus = [], []
    counts: dict[str, int] = {}
    for _ in range(args.repeat):
        counts, wall, cpu = once(ns, phases, args.duration, args.per, args.seed, ascii_path,
                                 radius=args.radius, fc_khz=args.fc_khz,
                                 band_khz=args.band_khz)
        walls.append(wall)
        cpus.append(cpu)
    if counts["frame_bytes"] != FRAME_BYTES:
        print(f"warning: frames are {counts['frame_bytes']} bytes on air, not {FRAME_BYTES}",
              file=sys.stderr)
    report(label, counts, walls, args.json, cpus)
    lost = counts["arrivals"] - counts["rx_ok"] - counts["rx_error"]
    print(f"{'':14s} tx {counts['tx']} ({counts['frame_bytes']} B, "
          f"{counts['frame_bytes'] * 8 / RATE_BPS:.3f} s on air)  RxOk {counts['rx_ok']}"
          f"  RxError {counts['rx_error']}  lost without a PHY verdict {lost}")
    if ascii_path is not None:
        with open(ascii_path, "rb") as f:
            lines = sum(1 for _ in f)
        print(f"{'':14s} ascii trace {lines} lines, {os.path.getsize(ascii_path):,} bytes")


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--duration", type=float, default=1000.0)
    ap.add_argument("--seed", type=int, default=1,
                    help="seeds the phases (Python's random) and ns-3's RngSeedManager")
    ap.add_argument("--phases", default=None,
                    help="'acomms' (acomms-sim's aloha-ring phases) or 8 comma-separated values")
    ap.add_argument("--per", choices=("default", "common"), default="default",
                    help="UanPhyPerGenDefault (8 dB threshold) or UanPhyPerCommonModes")
    ap.add_argument("--trace", choices=("none", "ascii", "both"), default="none",
                    help="time runs without tracing, with UanHelper.EnableAsciiAll to a "
                         "temporary file, or both (the ascii runs then in a child process)")
    ap.add_argument("--nodes", type=int, default=N_NODES, help="nodes on the ring")
    ap.add_argument("--radius", type=float, default=RADIUS_M, help="ring radius (m)")
    ap.add_argument("--fc-khz", type=float, default=25.0, help="carrier (kHz)")
    ap.add_argument("--band-khz", type=float, default=5.0, help="bandwidth (kHz)")
    ap.add_argument("--json", action="store_true",
                    help="also print a JSON line per case: receptions and every run's wall time")
    ap.add_argument("--cases", default=None,
                    help="a JSON list of cases to run untimed, one JSON line of counts each")
    args = ap.parse_args()
    if args.cases is not None:
        ns = load_ns()
        run_cases(ns, args.cases, args.per, args.seed)
        return
    phases = parse_phases(args.phases, args.seed, args.nodes)

    t0 = time.perf_counter()
    ns = load_ns()
    print(f"ns3 {ns3_version()} (PyPI wheel, cppyy {ns.cppyy.__version__}); bindings loaded in "
          f"{time.perf_counter() - t0:.1f} s", flush=True)
    print(f"python {platform.python_version()} on {platform.machine()}, "
          f"{platform.processor() or platform.platform()}, {os.cpu_count()} CPUs")
    print("phases " + ", ".join(f"{p:.4f}" for p in phases), flush=True)

    if args.trace in ("none", "both"):
        run_case(ns, "no trace", args, phases, None)
    if args.trace == "ascii":
        with tempfile.TemporaryDirectory() as tmp:
            run_case(ns, "ascii trace", args, phases, os.path.join(tmp, "aloha-ring.tr"))
    elif args.trace == "both":
        # Packet::EnablePrinting (which EnableAsciiAll calls) aborts once packets have been
        # created without metadata, and cannot be undone: a fresh process for the ascii runs.
        argv = ["--repeat", str(args.repeat), "--duration", repr(args.duration),
                "--seed", str(args.seed), "--per", args.per, "--nodes", str(args.nodes),
                "--radius", repr(args.radius), "--fc-khz", repr(args.fc_khz),
                "--band-khz", repr(args.band_khz),
                "--phases", ",".join(repr(p) for p in phases), "--trace", "ascii"]
        if args.json:
            argv.append("--json")
        sys.stdout.flush()
        proc = subprocess.run([sys.executable, os.path.abspath(__file__), *argv],
                              capture_output=True, text=True, check=False)
        sys.stdout.write("".join(line + "\n" for line in proc.stdout.splitlines()
                                 if line.startswith((" ", "ascii", "{"))))
        if proc.returncode != 0:
            sys.stderr.write(proc.stderr)
            raise SystemExit(proc.returncode)


if __name__ == "__main__":
    main()
