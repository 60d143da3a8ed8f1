"""Recordings made through the bench code (docs/replay.md, "What is recorded").

On the bench nothing sees the firmware's inputs directly; the recording is
put together from what the bench code hears (rtod_tools.rig.BenchRig: the
host's own traffic, the Romeo's test-build telemetry over the link, the
HUZZAH32's console), with the Romeo's clock as the recording's clock:

* pings: TLM_RAW, one per ping (index, pulseIn's reading, TRIG-to-echo
  delay, micros() at the TRIG fall). A reading r is replayed as an echo of
  r us + 500 ns (pulseIn reads r again), a reading of 0 as the module's
  38 ms no-echo pulse; the TRIG instant is micros() minus TRIG_LAG_NS;
* spike-line pulses at the Romeo: TLM_SPIKE's micros() stamps (ISR time)
  minus SPIKE_LAG_NS, 50 us wide. A pulse whose edge falls inside a recorded
  echo is moved to just after it: that reading already lacks the ISR's time
  (the AVR's pulseIn does not count it), and a second ISR would shorten it
  again (not inside a no-echo pulse: that ping reads 0 either way);
* datagrams into the HUZZAH32: what the host sent, at its tick mapped to the
  Romeo's clock. The mapping (`clock.offset_ns`) is the smallest delay from
  a TLM_RAW frame leaving the Romeo (its ping plus the frame's time on the
  UART) to the host tick that accepted it: the host's clock minus the
  Romeo's, plus the quickest trip through the bridge and the network;
* WiFi link events: up from power-on in AP mode (the host is associated), the
  console's `wifi_up` / `wifi_down` events in station mode.

What the bench can be compared on (the recording's `view`, `project`): the
messages the host accepted (UDP_UP, without the bridge's sequence number,
telemetry left out: its millis stamps are compared through the records
below), the TOF frames the Romeo sent (TLM_SENT: its millis() + the frame's
2.08 ms on the wire), its motor changes (TLM_MOTOR, the state), its pings
(TLM_RAW: the reading, at the echo's end) and the HUZZAH32's spike-line
pulses (TLM_SPIKE), from the first recorded ping on. Times are good to the
host's 1 ms tick and the network's jitter: the recording's tolerance
(20 ms by default) says so.

A bench recording starts quiet: the host enables the telemetry at once, and
what happened before the first TLM_RAW (earlier pings, spikes) is not known;
the replay gives those pings no echo. Run it with nothing in front of the
sensor at the start (the shipped profiles begin with "none").
"""
from __future__ import annotations

import bisect
import struct
import time

from rtod_link.protocol import MsgType
from rtod_link.trace import Kind

from .parts import ECHO_DELAY_NS, NO_ECHO_NS
from .record import made_by
from .recording import Ping, Recording

VIEW = "bench"
TELEMETRY = 0x0F             # spikes, motor, sent, raw: what a bench recording asks the test build for
# TLM_RAW's timing as the Romeo measures it, calibrated on the emulator
# (lockstep e3_appear, test build, against the pin log): its micros() is
# read 0..4 us after the TRIG fall (4 us steps), so the fall is 2 us before
# it; its delay reads 3.5 us short on average (both micros() readings floor
# to 4 us, the reading floors to 1 us); a reading r us is an echo of
# r us + 0..1 us
TRIG_LAG_NS = 2_000
DELAY_BIAS_NS = 3_500
WIDTH_FRACTION_NS = 500
SPIKE_LAG_NS = 2_000         # TLM_SPIKE's micros() is read in the ISR, 2..6 us after the edge: the middle
SPIKE_WIDTH_NS = 50_000      # the bridge's pulse (firmware/huzzah32/config.h SPIKE_PULSE_WIDTH_US)
FRAME_BYTE_NS = 260_417      # one byte at 38400 baud 8N1 (10 bits)
TOF_FRAME_NS = 8 * FRAME_BYTE_NS
RAW_FRAME_NS = 16 * FRAME_BYTE_NS
TOLERANCE_US = 20_000.0      # bench timing: host ticks, the network, real-time pacing
# A bench recording knows each ping's reading, not its echo: pulseIn does not
# count the time ISRs run during the pulse (docs/fidelity.md: timer0 6.25 us
# per 1.024 ms, UART RX 4.94 us per byte, UDRE 7.88 us per byte sent), and
# the replay's ISRs fall on other instants than the recorded run's (a
# heartbeat frame arriving during one echo and not the other: 11 bytes).
# So the replayed readings of a bench recording match within the ISR time
# one echo can hold, not to the microsecond.
TOF_TOLERANCE_US = 64
# a replayed trigger this close to the recorded one gets the echo at the
# recorded instant: less than the module's delay (so the echo still follows
# the trigger), more than the drift of a replayed ping schedule rebuilt from
# 4 us readings (up to 0.2 ms over 10 s measured)
TRIG_TOLERANCE_NS = 400_000
HOST_ADDR = ("192.168.4.2", 8889)   # where the HUZZAH32 expects the host (firmware/huzzah32/config.h)
# datagrams the view compares (telemetry goes through its own records)
PLAIN_TYPES = frozenset({MsgType.TOF, MsgType.BRIDGE_STATUS, MsgType.ROMEO_STATUS, MsgType.BRIDGE_IDENT,
                         MsgType.TLM_HELLO, MsgType.TLM_IDENT})
VIEW_KINDS = ("UART_UP", "UDP_UP", "MOTOR", "SENSOR", "SPIKE_PULSE")


class BenchRecordError(RuntimeError):
    """A bench recording that cannot be made (the message says why)."""


def _unwrap(values, bits: int) -> list[int]:
    out, base, last = [], 0, None
    m = 1 << bits
    for v in values:
        if last is not None and v < last and last - v > m // 2:
            base += m
        out.append(base + v)
        last = v
    return out


# ------------------------------------------------------------------ the view
def project(records, view: str = VIEW) -> list[tuple[int, int, bytes]]:
    """A run's trace as the bench sees it (module docstring): applied to a
    replay's records before they are compared with a bench recording."""
    if view != VIEW:
        raise ValueError(f"unknown recording view {view!r}")
    out = []
    for t, k, d in records:
        if k == Kind.UART_UP and d and d[0] == MsgType.TOF:
            out.append((t, k, bytes([d[0]]) + d[2:4]))
        elif k == Kind.UDP_UP and d and d[0] == MsgType.TOF:
            out.append((t, k, bytes([d[0]]) + d[3:5]))   # tof_us: the host's records keep no tof_seq
        elif k == Kind.UDP_UP and d and d[0] in PLAIN_TYPES:
            out.append((t, k, bytes([d[0]]) + d[3:]))
        elif k == Kind.MOTOR:
            out.append((t, k, d[:1]))
        elif k == Kind.SENSOR:
            width_us, no_echo = struct.unpack_from("<IB", d)
            out.append((t, k, struct.pack("<I", 0 if no_echo else width_us)))
        elif k == Kind.SPIKE_PULSE:
            out.append((t, k, b""))
    return out


# ------------------------------------------------------------------ assembly
def assemble(scn, *, host_tx, host_rx, tlm, console, idents, duration_ticks: int, target: str,
             name: str, note: str = "", host_ns=None, extra_meta: dict | None = None,
             tolerance_us: float = TOLERANCE_US, error_us: float | None = None) -> Recording:
    """A recording from what a bench run heard (see the module docstring).
    host_tx [(tick, datagram)], host_rx: the host's HOST_RX trace records
    (tick ms), tlm [(tick, type name, values)], console lines, idents:
    {"romeo": firmware id, "huzzah32": ...} as reported; host_ns(tick): when
    that tick really ran, ns on the host's clock (a real-time host runs late
    ticks back to back: its tick numbers are not its clock), default tick ms."""
    if host_ns is None:
        host_ns = lambda T: T * 1_000_000   # noqa: E731
    from ..cli import version

    raws = [(T, v) for T, n, v in tlm if n == "TLM_RAW"]
    if not raws:
        raise BenchRecordError("no TLM_RAW from the Romeo: it must run the test build (romeo_ble_test), and "
                               "the host must have asked for raw echoes (CMD_TELEMETRY 0x08)")
    idx = _unwrap([v[0] for _, v in raws], 16)
    trig_us = _unwrap([v[3] for _, v in raws], 32)
    pings, windows = [], []
    offset = None
    for (T, (_, reading, delay_us, _)), i, tu in zip(raws, idx, trig_us):
        trig = tu * 1000 - TRIG_LAG_NS
        if reading:
            delay, width = delay_us * 1000 + DELAY_BIAS_NS, reading * 1000 + WIDTH_FRACTION_NS
            frame_start = trig + delay + width
        else:
            delay, width = ECHO_DELAY_NS, NO_ECHO_NS
            frame_start = trig + 8_000_000   # pulseIn's timeout (firmware/romeo_ble/config.h)
        pings.append(Ping(i, trig, delay, width))
        if reading:   # a no-echo ping reads 0 whatever ISRs run during its 38 ms pulse
            windows.append((trig + delay, trig + delay + width))
        o = host_ns(T) - (frame_start + RAW_FRAME_NS)
        offset = o if offset is None else min(offset, o)
    missing = (idx[-1] - idx[0] + 1) - len(set(idx))
    # spike-line pulses from the ISR stamps, out of the recorded echoes
    stamps = [(T, v) for T, n, v in tlm if n == "TLM_SPIKE"]
    counts = _unwrap([v[2] for _, v in stamps], 16)
    lost = (counts[-1] - counts[0] + 1 - len(counts)) if counts else 0
    spikes, moved = [], 0
    wi = 0
    for t_us in _unwrap([v[1] for _, v in stamps], 32):
        t = t_us * 1000 - SPIKE_LAG_NS
        while wi < len(windows) and windows[wi][1] < t:
            wi += 1
        if wi < len(windows) and windows[wi][0] <= t <= windows[wi][1]:
            t = windows[wi][1] + 1_000
            moved += 1
        spikes.append((t, SPIKE_WIDTH_NS))
    end_ns = host_ns(duration_ticks - 1) - offset
    udp_in = [(host_ns(T) - offset, HOST_ADDR[0], HOST_ADDR[1], d) for T, d in host_tx
              if 0 <= host_ns(T) - offset < end_ns]
    wifi = _wifi_events(console)
    # what the bench saw, as the view (project) shows a replay
    events = []
    for t, k, d in host_rx:
        if d and d[0] in PLAIN_TYPES:
            events.append((host_ns(t // 1_000_000) - offset, int(Kind.UDP_UP), bytes([d[0]]) + d[3:]))
    for T, n, v in tlm:
        if n == "TLM_SENT":
            events.append((v[1] * 1_000_000 + TOF_FRAME_NS, int(Kind.UART_UP),
                           bytes([MsgType.TOF]) + struct.pack("<H", v[0])))
        elif n == "TLM_MOTOR":
            events.append((v[1] * 1_000_000, int(Kind.MOTOR), bytes([v[0]])))
    for p, (_, r, _, _) in zip(pings, (v for _, v in raws)):
        events.append((p.trig_fall_ns + p.delay_ns + p.width_ns, int(Kind.SENSOR), struct.pack("<I", r)))
    events += [(t, int(Kind.SPIKE_PULSE), b"") for t, _ in spikes]
    events.sort(key=lambda r: r[0])
    err_ns = (tolerance_us if error_us is None else error_us) * 1000
    from_ns, margin_ns = _quiet_instant(events, pings[0].trig_fall_ns - 15_000_000, tolerance_ns=tolerance_us * 1000,
                                        error_ns=err_ns)
    # the end is a quiet instant too, searched backwards from well inside
    # the run: an event near a plain cut could fall on either side of it
    until_ns, _ = _quiet_instant(events, end_ns - 2 * int(tolerance_us * 1000) - 100_000_000,
                                 tolerance_ns=tolerance_us * 1000, error_ns=err_ns, direction=-1,
                                 limit_ns=from_ns)
    from rtod_tools.cosim import MAX_QUANTUM_NS

    meta = {
        "name": name, "target": target, "made_by": made_by(), "note": note, "rig_version": version(),
        "scenario": scn.data, "scenario_source": scn.source,
        "duration_ns": int(end_ns), "quantum_ns": MAX_QUANTUM_NS,
        "boards": {"romeo": {"image": scn.firmware, "firmware_id": f"{idents.get('romeo', 0):08x}"},
                   "huzzah32": {"image": "huzzah32", "firmware_id": f"{idents.get('huzzah32', 0):08x}"}},
        "spike_line": "recorded", "trig_tolerance_ns": TRIG_TOLERANCE_NS, "view": VIEW,
        "compare": {"kinds": list(VIEW_KINDS), "tolerance_us": tolerance_us, "tof_tolerance_us": TOF_TOLERANCE_US,
                    "from_ns": from_ns,
                    "from_margin_us": margin_ns / 1000, "until_ns": until_ns},
        "clock": {"offset_ns": int(offset), "what": "host tick ns - Romeo ns, from the quickest TLM_RAW"},
        "counters": {"pings": len(pings), "pings_missing": missing, "first_ping": idx[0], "spikes": len(spikes),
                     "spikes_lost": lost, "spikes_moved_out_of_echoes": moved, "host_tx": len(host_tx)},
        **(extra_meta or {}),
    }
    return Recording(meta=meta, pings=pings, udp_in=udp_in, host_tx=list(host_tx), wifi=wifi, spikes=spikes,
                     events=events, console=list(console))


def _quiet_instant(events, start_ns: int, *, tolerance_ns: float, error_ns: float, direction: int = 1,
                   limit_ns: int | None = None, span_ns: int = 5_000_000_000) -> tuple[int, int]:
    """Where the comparison starts (direction +1, searched forwards from
    start_ns, shortly before the first recorded ping) or ends (-1, searched
    backwards), and its margin: the first instant with no host-timed event
    (UDP_UP) within the tolerance and no Romeo-timed one within 3 ms, so
    that no event can fall on the other side of the boundary in the replay.
    When the tolerance is wider than half the gaps between the host-timed
    events (a loaded machine widens an emu-rt recording's), the instant
    farthest from them, if that is farther than `error_ns` (the timing
    error the tolerance covers, without its margin). The search covers
    span_ns and never passes limit_ns."""
    udp = sorted(t for t, k, _ in events if k == Kind.UDP_UP)
    other = sorted(t for t, k, _ in events if k != Kind.UDP_UP)

    def nearest(ts, c):   # distance from c to the nearest of the sorted ts
        i = bisect.bisect_left(ts, c)
        return min((abs(ts[j] - c) for j in (i - 1, i) if 0 <= j < len(ts)), default=float("inf"))

    step = 250_000 * (1 if direction > 0 else -1)
    c, stop = start_ns, start_ns + direction * span_ns
    if limit_ns is not None:
        stop = min(stop, limit_ns) if direction > 0 else max(stop, limit_ns)
    best = (-1, 0)
    while (c < stop) if direction > 0 else (c > stop):
        if nearest(other, c) > 3_000_000:
            margin = nearest(udp, c)
            if margin > tolerance_ns:
                return max(0, c), int(min(margin, 1 << 62))
            best = max(best, (margin, c))
        c += step
    if best[0] > error_ns:
        return max(0, best[1]), int(best[0])
    where = "start" if direction > 0 else "end"
    raise BenchRecordError(f"no quiet instant to {where} the comparison at within {span_ns / 1e9:.0f} s of "
                           f"telemetry (the widest gap between the host's messages leaves {best[0] / 1e6:.1f} ms "
                           f"either side, the timing error is up to {error_ns / 1e6:.1f} ms): record on a quieter "
                           f"machine")


def _wifi_events(console) -> list[tuple[float, bool]]:
    """AP mode: the link is up from power-on (this PC is associated); station
    mode: the console's wifi_up / wifi_down events (t = the HUZZAH32's millis)."""
    sta = any(line.startswith("BOOT") and "mode=sta" in line for line in console)
    if not sta:
        return [(0.0, True)]
    out = []
    for line in console:
        tag, *rest = line.strip().split()
        if tag != "EVENT":
            continue
        f = dict(kv.split("=", 1) for kv in rest if "=" in kv)
        if f.get("ev") in ("wifi_up", "wifi_down") and f.get("t", "").isdigit():
            out.append((int(f["t"]) / 1e3, f["ev"] == "wifi_up"))
    return out


# ------------------------------------------------------------------ recorders
class _HostTx:
    """The host's datagrams as sent, (tick, bytes), from its first one:
    the rig's tap (RealtimeHostRig(tap=...)), installed before the host
    starts (its first heartbeat is what makes the bridge draw a challenge)."""

    def __init__(self):
        self.sent: list[tuple[int, bytes]] = []

    def __call__(self, stack, direction, data, peer, verdict):
        if direction == "tx":
            self.sent.append((stack.t_ms, bytes(data)))


def _capture(rig, host_tx: _HostTx, duration_s: float) -> dict:
    """Run a bench rig for `duration_s` (wall time, from its start), its
    host's datagrams tapped by host_tx; what assemble() needs, with the
    host's clock."""
    from rtod_link.trace import Kind as K, from_host

    stack = rig.stack
    t0 = time.monotonic()
    got = rig.identify()
    if "romeo" not in got or "huzzah32" not in got:
        raise BenchRecordError(f"the robot did not say who it is within a few seconds (got {sorted(got)}): is it "
                               f"running and is this PC on its network?")
    if got["romeo"]["build"] != "test":
        raise BenchRecordError("the Romeo runs a production build: bench recordings need romeo_ble_test "
                               "(TLM_RAW); flash it with `rtod flash romeo --image romeo_ble_test`")
    rig.run_for(max(0.0, duration_s - (time.monotonic() - t0)))
    # the runner stopped first: read while it ticks on, the stack's records
    # ran past the tick starts taken, and a record of a later tick was put
    # at its tick number instead of its instant (its lateness lost). The
    # smallest delay of a TLM_RAW sets the clock's offset: one such record,
    # from a late tick at the end, moved the whole recording 30-40 ms.
    rig.stop_host()
    runner = rig.runner
    n_ticks = stack.t_ms
    starts = [runner.tick_started_ns(T) for T in range(n_ticks)]
    if None in starts:
        raise BenchRecordError(f"the host ran {n_ticks} ticks but has no start time for tick {starts.index(None)} "
                               f"(its runner's ticks begin at {runner.start_tick})")

    def host_ns(T: int) -> int:   # when tick T ran, on the runner's clock
        return starts[T] - runner.start_ns

    lat = runner.lateness_so_far()
    return {"host_tx": list(host_tx.sent), "host_rx": [r for r in from_host(stack).records if r[1] == K.HOST_RX],
            "tlm": list(stack.tlm), "console": list(rig.console_lines),
            "idents": {b: got[b]["firmware_id"] for b in ("romeo", "huzzah32")}, "duration_ticks": n_ticks,
            "host_ns": host_ns,
            "extra_meta": {"host_lateness_us": {k: lat[k] for k in ("lateness_p99_us", "lateness_max_us")}}}


def _tolerance_us(behind_ms: float) -> float:
    """TOLERANCE_US, or more when the robot's clock fell behind the wall
    clock by more than that allows (`rtod emu` on a loaded machine): 1.5 x
    the worst lag + 5 ms. (The host's own lateness does not count: its
    ticks are placed at the instants they really ran.)"""
    return max(TOLERANCE_US, 1000.0 * (1.5 * behind_ms + 5.0))


def bench_scenario(scn):
    """The scenario as recorded: the test build, its telemetry mask with
    everything a recording needs."""
    if scn.firmware != "romeo_ble_test":
        raise BenchRecordError(f"scenario {scn.name!r} runs {scn.firmware}: bench recordings need the test build "
                               f"for TLM_RAW (--firmware romeo_ble_test)")
    return scn.with_overrides(telemetry=int(scn.telemetry) | TELEMETRY)


def record_emu_rt(scn, duration_s: float | None = None, name: str | None = None, note: str = "") -> Recording:
    """The bench code against `rtod emu` running `scn` (rtod_tools.rig.EmuRtRig):
    a bench recording without boards."""
    from ..rig import EmuRtRig

    scn = bench_scenario(scn)
    dur = scn.duration_s if duration_s is None else float(duration_s)
    tx = _HostTx()
    # the emulated bridge's challenges from a seed the recording keeps, so
    # that a replay's bridge issues the same ones (a real bridge's are random)
    import secrets

    seed = secrets.randbits(62)
    rig = EmuRtRig(scn, duration_s=dur + 30, tap=tx, random_seed=seed)
    try:
        cap = _capture(rig, tx, dur)
    finally:
        emu = rig.close()
    cap["extra_meta"]["huzzah_random_seed"] = seed
    # how far the emulated robot fell behind the wall clock: an error of the
    # recorded timing on top of the host's lateness
    behind = float(emu.get("max_behind_ms") or 0.0)
    cap["extra_meta"]["emu_rt"] = {k: emu.get(k) for k in ("behind_quanta", "max_behind_ms", "udp_in", "udp_out")}
    return assemble(scn, target="emu-rt", name=name or scn.name, note=note, tolerance_us=_tolerance_us(behind),
                    error_us=1000.0 * (behind + 5.0),
                    **cap)


def record_bench(scn, robot=("192.168.4.1", 8888), bind=("0.0.0.0", 8889), console: str | None = None,
                 duration_s: float | None = None, name: str | None = None, note: str = "") -> Recording:
    """The real robot (rtod_tools.rig.BenchRig), running the test build; the
    scenario gives the duration and the start commands."""
    from ..rig import BenchRig

    scn = bench_scenario(scn)
    dur = scn.duration_s if duration_s is None else float(duration_s)
    tx = _HostTx()
    rig = BenchRig(robot, bind, console_port=console, scheduled=scn.start_commands(), tap=tx)
    try:
        cap = _capture(rig, tx, dur)
    finally:
        rig.close()
    return assemble(scn, target="bench", name=name or scn.name, note=note, tolerance_us=TOLERANCE_US, **cap)
