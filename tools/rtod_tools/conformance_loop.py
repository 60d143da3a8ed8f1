"""The closed-loop half of the tier conformance (`rtod conformance
--scenario`): a scenario with the Romeo native, then on simavr, both with
the live host stack (rtod_tools.cosim), their event traces compared. It
sits above the emulator and the host because it runs both; the open-loop
stimulus comparison is rtod_emu.conformance's."""
from __future__ import annotations

from rtod_emu.conformance import NS_PER_MS, NS_PER_US, TOF_TOLERANCE_US
from rtod_link.protocol import MsgType

# Two tiers' closed-loop traces agree when each kind's events pair up in
# order with the same payload (ToF values within TOF_TOLERANCE_US, host
# ticks within the time tolerance) and times within SCENARIO_QUANTA lockstep
# quanta: a few microseconds between the tiers can move an event across a
# quantum boundary (the host sees the robot's datagrams at quantum ends) and
# a host tick, so the comparison allows that quantisation, not more.
SCENARIO_QUANTA = 2
SPIKE_WIDTH_TOLERANCE_NS = 5 * NS_PER_US   # a spike-line pulse's width: the bridge's loop pass (native on both)


def _trace_payload_same(tol_ms: int):
    import struct

    from rtod_link.trace import Kind

    def same(kind: int, a: bytes, b: bytes) -> bool:
        if a == b:
            return True
        if len(a) != len(b):
            return False
        if kind in (Kind.HOST_INJECT, Kind.HOST_SPIKE):   # tick (u32) [, neuron]
            return a[4:] == b[4:] and abs(struct.unpack_from("<I", a)[0] - struct.unpack_from("<I", b)[0]) <= tol_ms
        if kind == Kind.SPIKE_PULSE:   # width (ns): the HUZZAH32's loop pass, at whatever phase the spike met it
            return abs(struct.unpack_from("<I", a)[0] - struct.unpack_from("<I", b)[0]) <= SPIKE_WIDTH_TOLERANCE_NS
        if kind in (Kind.UART_UP, Kind.UART_DOWN) and a[0] == b[0] == MsgType.TOF and a[1] == b[1]:
            return abs(struct.unpack_from("<H", a, 2)[0] - struct.unpack_from("<H", b, 2)[0]) <= TOF_TOLERANCE_US
        base, mtype = kind >> 8, kind & 0xFF   # datagrams: (kind, type), payload without seq (_by_message)
        if base in (Kind.UDP_UP, Kind.HOST_RX) and mtype == MsgType.TOF:
            return abs(struct.unpack_from("<H", a, 1)[0] - struct.unpack_from("<H", b, 1)[0]) <= TOF_TOLERANCE_US
        if base == Kind.UDP_DOWN and mtype == MsgType.SPIKE:   # the host's tick (u32), neuron
            return a[5:] == b[5:] and abs(struct.unpack_from("<I", a, 1)[0] - struct.unpack_from("<I", b, 1)[0]) <= tol_ms
        return False
    return same


def _by_message(records: list) -> list:
    """Datagram records split per message type, their shared sequence number
    left out: a spike datagram a tick earlier on one tier swaps its
    sequence number with the heartbeat next to it, which is timing, not a
    different message."""
    from rtod_link.trace import Kind

    out = []
    for t, k, d in records:
        if k in (Kind.UDP_UP, Kind.UDP_DOWN, Kind.HOST_RX) and d:
            out.append((t, (k << 8) | d[0], bytes(d[:1]) + bytes(d[3:])))
        else:
            out.append((t, k, d))
    return out


def _kind_name(k: int) -> str:
    from rtod_link.trace import Kind

    if k > 0xFFF:
        name = MsgType(k & 0xFF).name if (k & 0xFF) in MsgType._value2member_map_ else f"0x{k & 0xFF:02x}"
        return f"{Kind(k >> 8).name}/{name}"
    return Kind(k).name if k in Kind._value2member_map_ else f"0x{k:03x}"


def run_scenario(name: str, duration_s: float | None = None) -> dict:
    """A closed-loop scenario with the Romeo native, then on simavr (the
    same scenario, seed and host), their event traces compared (module
    constants above) and the first divergence explained by the decision
    margins (rtod_emu.decisions), as rtod_emu.conformance.compare() does for the stimulus."""
    import time

    from rtod_link.trace import Kind, differences

    from rtod_emu import decisions
    from rtod_emu.scenario import Scenario

    from .cosim import LockstepRig

    base = Scenario.load(name)
    if duration_s is not None:
        base = base.with_overrides(duration_s=duration_s)
    runs = {}
    for core in ("native", "simavr"):
        rig = LockstepRig(base.with_overrides(romeo_core=core), trace=True)
        t0 = time.perf_counter()
        rig.run()
        runs[core] = (rig, time.perf_counter() - t0)
    (rn, wn), (ra, wa) = runs["native"], runs["simavr"]
    recs = {c: _by_message([r for r in runs[c][0].trace.records if r[1] != Kind.DECISION]) for c in runs}
    tol_ns = SCENARIO_QUANTA * rn.quantum_ns
    diffs = differences(recs["native"], recs["simavr"], tolerance_ns=tol_ns,
                        same_payload=_trace_payload_same(tol_ns // NS_PER_MS))
    dn, da = rn.decisions(), ra.decisions()
    rep = {"scenario": name, "image": base.firmware, "sim_s": rn.t_ns / 1e9,
           "wall_s": {"native": round(wn, 3), "simavr": round(wa, 3)},
           "events_native": len(recs["native"]), "events_avr": len(recs["simavr"]),
           "time_tolerance_ms": tol_ns / NS_PER_MS, "differences": len(diffs),
           "decisions_native": decisions.summary(dn), "decisions_avr": decisions.summary(da),
           "first_divergence": None, "explained_by": None, "unexplained": 0}
    # how far apart the events that do pair up are, per kind
    offsets = {}
    for k in sorted({k for _, k, _ in recs["native"]}):
        ta = sorted(t for t, kk, _ in recs["native"] if kk == k)
        tb = sorted(t for t, kk, _ in recs["simavr"] if kk == k)
        if ta and tb:
            offsets[_kind_name(k)] = round(max(abs(x - y) for x, y in zip(ta, tb)) / NS_PER_MS, 3)
    rep["max_offset_ms"] = offsets
    if diffs:
        d = diffs[0]
        cause = decisions.first_difference(dn, da, before_ns=d["t_ns"])
        kind = next((_kind_name(k) for k in {r[1] for r in recs["native"] + recs["simavr"]}
                     if _kind_name(k) == d["kind"] or f"0x{k:03x}" == d["kind"]), d["kind"])
        rep["first_divergence"] = {"t_s": round(d["t_ns"] / 1e9, 6), "kind": kind, "index": d["index"],
                                   "what": d["what"], "native": d["a"], "avr": d["b"], "decision": cause}
        if cause is not None and cause["marginal"]:
            rep["explained_by"] = cause
        else:
            rep["unexplained"] = 1
    rep["pass"] = rep["unexplained"] == 0
    return rep
