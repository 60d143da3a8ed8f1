"""The rig's event trace.

One record per event: (t_ns, kind, payload <= 8 bytes). The canonical file is
a plain text table (`events.tsv`, byte-identical for the same seed and
inputs); the same records export as python-can logs (ASC by default, BLF by
extension) with one arbitration ID per event kind, timestamps in rig seconds,
so emulated and bench runs can be compared and replayed with can tooling.
Pin-level signals go to VCD (pyvcd) for GTKWave / PulseView.

It lives in the host package because both sides write it: the emulator
records everything it can see (pins, links, world); `rtod host` records the
host's own view (HOST_RX, HOST_INJECT, HOST_SPIKE), on the emulator or on the
bench alike, which is what `rtod trace compare` lines up.
"""
from __future__ import annotations

import datetime as _dt
import enum
import operator
import struct
from dataclasses import dataclass, field
from pathlib import Path

from .protocol import PAYLOAD_STRUCTS, MsgType, trace_payload


class Kind(enum.IntEnum):
    """Event kinds; the value is the CAN arbitration ID in exported logs."""
    UART_UP = 0x101       # frame Romeo -> HUZZAH32: type, seq, payload[:6]
    UART_DOWN = 0x102     # frame HUZZAH32 -> Romeo
    UDP_UP = 0x111        # datagram robot -> host (sent): type, seq(2), payload[:5]
    UDP_DOWN = 0x112      # datagram host -> robot (sent)
    SPIKE_PULSE = 0x121   # spike-line pulse at the Romeo pin: width_ns (u32)
    MOTOR = 0x131         # motor state: state, left duty (s16), right duty (s16)
    SENSOR = 0x141        # HC-SR04 ping: echo width us (u32), no_echo flag
    HOST_INJECT = 0x151   # host injector spike: tick (u32)
    HOST_SPIKE = 0x152    # output spike sent by the host: tick (u32), neuron
    HOST_RX = 0x153       # message accepted by the host: type, seq(2), payload[:5]
    COLLISION = 0x161     # x mm (s16), y mm (s16), box index (u16)
    WIFI = 0x171          # link up (1) / down (0)
    LINK = 0x172          # one direction of a link cut (up 0) / restored (up 1): link id (LINK_IDS), up
    DECISION = 0x181      # a Romeo decision near its threshold: kind, outcome, margin ns (u32) (rtod_emu.decisions)


# Kind.LINK's link ids: the directions a scenario can cut (events uplink_down, ...)
LINK_IDS = {1: "uplink (robot -> host UDP)", 2: "downlink (host -> robot UDP)",
            3: "uart romeo -> huzzah32"}


@dataclass
class Trace:
    records: list[tuple[int, int, bytes]] = field(default_factory=list)
    enabled: bool = True
    # wall-clock start of the run: the date in ASC/VCD headers (events.tsv
    # has none, so the same run writes the same bytes on any day)
    started: _dt.datetime = field(default_factory=_dt.datetime.now)

    def add(self, t_ns: int, kind: Kind, data: bytes = b"") -> None:
        if self.enabled:
            self.records.append((int(t_ns), int(kind), bytes(data[:8])))

    def of(self, kind: Kind) -> list[tuple[int, bytes]]:
        return [(t, d) for t, k, d in self.records if k == kind]

    def sorted(self) -> list[tuple[int, int, bytes]]:
        # stable: events at one instant keep the order they were produced in
        return sorted(self.records, key=lambda r: r[0])

    # ---------------------------------------------------------------- files
    def write_tsv(self, path: str | Path) -> Path:
        p = Path(path)
        with p.open("w") as f:
            f.write(self.tsv_text())
        return p

    def tsv_text(self) -> str:
        """The canonical events.tsv as text."""
        lines = ["t_ns\tkind\tdata\n"]
        lines += [f"{t}\t{Kind(k).name}\t{d.hex()}\n" for t, k, d in self.sorted()]
        return "".join(lines)

    def write_can(self, path: str | Path) -> Path:
        """python-can log; the format follows the suffix (.asc or .blf).
        Both keep nanoseconds: ASC timestamps have 9 decimals (rig seconds)
        and its headers carry the run's real date; BLF stores ns offsets from
        the rig's zero (so its header date is that zero, 1970)."""
        import can  # python-can

        p = check_suffix(path)
        if p.suffix.lower() == ".tsv":
            return self.write_tsv(p)
        if p.suffix.lower() == ".asc":
            log = _asc_writer(p, self.started)
        else:
            log = can.BLFWriter(str(p))
            # offsets from the rig's zero, in ns (python-can would start at
            # the first event, truncated to ms, and read it back as zero);
            # so a BLF header's date is the rig's zero, not the run's
            log.start_timestamp = 0.0
        # BLF's writer truncates seconds * 1e9 to an integer: half a ns more
        # makes that the exact ns (ASC's "%.9f" rounds by itself)
        half = 0.5 if p.suffix.lower() == ".blf" else 0.0
        with log:
            for t, k, d in self.sorted():
                log.on_message_received(can.Message(timestamp=(t + half) / 1e9, arbitration_id=k,
                                                    is_extended_id=False, data=d))
        return p


def _asc_writer(path: Path, started: _dt.datetime):
    """python-can's ASC writer with nanosecond timestamps and the run's date
    in the trigger block (its own takes the date from the first timestamp,
    which for rig seconds is 1970)."""
    import can

    class RigAscWriter(can.ASCWriter):
        FORMAT_EVENT = "{timestamp: 13.9f} {message}\n"

        def __init__(self, file):
            super().__init__(file)
            self.file.write(f"Begin Triggerblock {self._format_header_datetime(started)}\n")
            self.header_written = True
            self.started = self.last_timestamp = 0.0   # timestamps are rig seconds from power-on
            self.log_event("Start of measurement", 0.0)

    return RigAscWriter(str(path))


def read_tsv(path: str | Path) -> list[tuple[int, int, bytes]]:
    with Path(path).open() as f:
        return parse_tsv(f, str(path))


def parse_tsv(lines, where: str = "events.tsv") -> list[tuple[int, int, bytes]]:
    """Records of an events.tsv given as lines (a file, or text.splitlines())."""
    it = iter(lines)
    header = next(it, "").rstrip("\n").split("\t")
    if header != ["t_ns", "kind", "data"]:
        raise ValueError(f"{where}: not an events.tsv file (header {header!r})")
    out = []
    for n, line in enumerate(it, 2):
        try:
            t, k, d = line.rstrip("\n").split("\t")
            if len(t) > 20 or not -2 ** 63 <= int(t) < 2 ** 63:   # the rig's times are int64 ns
                raise ValueError("time out of the int64 ns range")
            out.append((int(t), int(Kind[k]), bytes.fromhex(d)))
        except (ValueError, KeyError) as e:
            raise ValueError(f"{where}:{n}: bad record {line.strip()[:80]!r} ({e})") from None
    return out


SUFFIXES = (".tsv", ".asc", ".blf")


def check_suffix(path: str | Path) -> Path:
    p = Path(path)
    if p.suffix.lower() not in SUFFIXES:
        raise ValueError(f"{p}: trace files are {', '.join(SUFFIXES)} (events.tsv, or a python-can "
                         f"ASC/BLF log), not {p.suffix or 'no suffix'!r}")
    return p


def read(path: str | Path) -> list[tuple[int, int, bytes]]:
    """Records from an events.tsv, a .asc or a .blf log; ValueError (with
    the file's name) for anything that is not one of them."""
    p = check_suffix(path)
    if not p.is_file():
        raise FileNotFoundError(f"no trace file {p}")
    if p.suffix.lower() == ".tsv":
        return read_tsv(p)
    if p.suffix.lower() == ".asc":
        with p.open(errors="replace") as f:
            head = f.read(4096)
        if head.strip() and "base hex" not in head and "base dec" not in head:
            raise ValueError(f"{p}: not an ASC log (no 'base hex|dec' header)")
    try:
        return read_can(p)
    except Exception as e:  # noqa: BLE001 - python-can raises many kinds on a corrupt file
        raise ValueError(f"{p}: cannot read it as a {p.suffix[1:].upper()} log: {type(e).__name__}: {e}") from None


class HostCursor:
    """Turns a HostStack's timelines into trace records, incrementally: each
    `pull` returns the records added since the previous one (what the host
    accepted, injected and sent, stamped with its tick times)."""

    def __init__(self):
        self._n = {"tof": 0, "tlm": 0, "inj": 0, "out": 0}

    def pull(self, stack) -> list[tuple[int, int, bytes]]:
        n = self._n
        n_tof, n_tlm, n_inj, n_out = len(stack.tof_t), len(stack.tlm), len(stack.inj_t), len(stack.out_t)
        if n["tof"] == n_tof and n["tlm"] == n_tlm and n["inj"] == n_inj and n["out"] == n_out:
            return []   # nothing new (most calls of a lockstep run)
        ms = 1_000_000
        recs = []
        sonars = getattr(stack, "tof_sonar", None)
        if n["tof"] != n_tof:
            rx = _HOST_RX
            tof_t, tof_us, tof_seq = stack.tof_t, stack.tof_us, stack.tof_seq
            for i in range(n["tof"], n_tof):
                if sonars is not None and sonars[i] >= 0:   # TOF_SONAR: the sonar index follows
                    rec = _TOF_SONAR_REC.pack(_TOF_SONAR, tof_seq[i] & 0xFFFF, tof_us[i], sonars[i] & 0xFF)
                else:
                    rec = _TOF_REC.pack(_TOF, tof_seq[i] & 0xFFFF, tof_us[i])
                recs.append((tof_t[i] * ms, rx, rec))
            n["tof"] = n_tof
        if n["tlm"] != n_tlm:
            rx = _HOST_RX
            tlm, tlm_seq = stack.tlm, stack.tlm_seq
            for i in range(n["tlm"], n_tlm):
                T, name, values = tlm[i]
                head, payload_struct, cut = _tlm_record_parts(name)
                try:
                    payload = payload_struct.pack(*values)[:cut]   # trace_payload's cut, then the record's 5 bytes
                except struct.error:
                    payload = b""
                recs.append((T * ms, rx, head + _U16.pack(tlm_seq[i] & 0xFFFF) + payload))
            n["tlm"] = n_tlm
        if n["inj"] != n_inj:
            inj = _HOST_INJECT
            for T in stack.inj_t[n["inj"]:]:
                recs.append((T * ms, inj, _U32.pack(T & 0xFFFFFFFF)))
            n["inj"] = n_inj
        if n["out"] != n_out:
            spike = _HOST_SPIKE
            out_t, out_neuron = stack.out_t, stack.out_neuron
            for i in range(n["out"], n_out):
                T = out_t[i]
                recs.append((T * ms, spike, _SPIKE_REC.pack(T & 0xFFFFFFFF, out_neuron[i] & 0xFF)))
            n["out"] = n_out
        recs.sort(key=_t_of)
        return recs


# HostCursor's records, packed by precompiled structs (one call per record)
_HOST_RX, _HOST_INJECT, _HOST_SPIKE = int(Kind.HOST_RX), int(Kind.HOST_INJECT), int(Kind.HOST_SPIKE)
_TOF_REC = struct.Struct("<BHH")      # type, seq (low 16 bits), tof_us
_TOF_SONAR_REC = struct.Struct("<BHHB")   # ... and the sonar
_SPIKE_REC = struct.Struct("<IB")     # tick, neuron
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_t_of = operator.itemgetter(0)
_TLM_PARTS: dict[str, tuple[bytes, struct.Struct, int]] = {}


def _tlm_record_parts(name: str) -> tuple[bytes, struct.Struct, int]:
    """A message type's HOST_RX record parts, by its name: the type byte, its
    payload's struct, how many payload bytes the record keeps (trace_payload's
    cut of an identity message, at most 5). KeyError for a name that is not a type."""
    parts = _TLM_PARTS.get(name)
    if parts is None:
        t = MsgType[name]
        parts = _TLM_PARTS[name] = (bytes([t]), PAYLOAD_STRUCTS[t], len(trace_payload(t, bytes(5))))
    return parts


_TOF, _TOF_SONAR = int(MsgType.TOF), int(MsgType.TOF_SONAR)


def from_host(stack) -> Trace:
    """The host's own view of a whole run as a Trace."""
    return Trace(records=HostCursor().pull(stack))


def compare(a: list[tuple[int, int, bytes]], b: list[tuple[int, int, bytes]],
            kinds: list[int] | None = None) -> dict:
    """Side-by-side statistics per event kind of two traces (e.g. an emulated
    run and a bench run of the same scenario): count, rate, mean interval,
    first and last instant, and, where both have the same count, the largest
    time offset between the n-th events."""
    def by_kind(recs):
        d: dict[int, list[int]] = {}
        for t, k, _ in recs:
            d.setdefault(k, []).append(t)
        return d
    ka, kb = by_kind(a), by_kind(b)
    out = {}
    for k in sorted(set(ka) | set(kb)):
        if kinds and k not in kinds:
            continue
        row = {}
        for side, d in (("a", ka), ("b", kb)):
            ts = sorted(d.get(k, []))
            span = (ts[-1] - ts[0]) / 1e9 if len(ts) > 1 else 0.0
            row[side] = {"count": len(ts),
                         "first_s": ts[0] / 1e9 if ts else None,
                         "last_s": ts[-1] / 1e9 if ts else None,
                         "rate_hz": (len(ts) - 1) / span if span > 0 else None,
                         "mean_interval_ms": span * 1e3 / (len(ts) - 1) if len(ts) > 1 else None}
        ta, tb = sorted(ka.get(k, [])), sorted(kb.get(k, []))
        if ta and len(ta) == len(tb):
            row["max_offset_ms"] = max(abs(x - y) for x, y in zip(ta, tb)) / 1e6
        name = Kind(k).name if k in Kind._value2member_map_ else f"0x{k:03x}"
        out[name] = row
    return out


def read_can(path: str | Path) -> list[tuple[int, int, bytes]]:
    """Records back from a python-can log (for replay and comparison)."""
    import can

    out = []
    for msg in can.LogReader(str(path)):
        out.append((int(round(msg.timestamp * 1e9)), msg.arbitration_id, bytes(msg.data)))
    return out


def u32(v: int) -> bytes:
    return struct.pack("<I", int(v) & 0xFFFFFFFF)


def write_vcd(path: str | Path, signals: dict[str, list[tuple[int, int]]], timescale: str = "1 ns",
              started: _dt.datetime | None = None) -> Path:
    """Pin-level signals {name: [(t_ns, level), ...]} as a VCD file; its
    $date is the run's (`started`, default now)."""
    from vcd import VCDWriter

    p = Path(path)
    changes: list[tuple[int, str, int]] = []
    for name, edges in signals.items():
        changes.extend((t, name, v) for t, v in edges)
    changes.sort(key=lambda c: c[0])
    date = (started or _dt.datetime.now()).strftime("%Y-%m-%d %H:%M:%S")
    with p.open("w") as f, VCDWriter(f, timescale=timescale, date=date, version="spiking-rtod-rig") as w:
        vars_ = {name: w.register_var("rig", name, "wire", size=1, init=0) for name in signals}
        last_t = -1
        for t, name, v in changes:
            t = max(t, last_t)  # VCD time must not go backwards
            w.change(vars_[name], t, 1 if v else 0)
            last_t = t
    return p


_TIMESCALE_NS = {"s": 1_000_000_000, "ms": 1_000_000, "us": 1_000, "ns": 1, "ps": 0.001, "fs": 0.000001}


def read_vcd(path: str | Path) -> dict[str, list[tuple[int, int]]]:
    """Scalar signals of a VCD file as {name: [(t_ns, level), ...]} (the
    file's timescale converted to ns); ValueError when it is not a VCD."""
    from vcd.reader import TokenKind, tokenize

    p = Path(path)
    names: dict[str, str] = {}
    out: dict[str, list[tuple[int, int]]] = {}
    scale = 1.0
    t = 0
    try:
        with p.open("rb") as f:
            for tok in tokenize(f):
                k = tok.kind
                if k is TokenKind.TIMESCALE:
                    ts = tok.timescale
                    scale = int(getattr(ts.magnitude, "value", ts.magnitude)) * _TIMESCALE_NS[ts.unit.value]
                elif k is TokenKind.VAR:
                    names[tok.var.id_code] = tok.var.reference
                    out.setdefault(tok.var.reference, [])
                elif k is TokenKind.CHANGE_TIME:
                    t = int(round(tok.time_change * scale))
                elif k is TokenKind.CHANGE_SCALAR:
                    name = names.get(tok.scalar_change.id_code)
                    if name is not None:
                        v = tok.scalar_change.value
                        out[name].append((t, 1 if v == "1" else 0))
    except Exception as e:  # noqa: BLE001 - pyvcd raises several kinds on a bad file
        raise ValueError(f"{p}: not a readable VCD file: {type(e).__name__}: {e}") from None
    return out


def differences(a: list[tuple[int, int, bytes]], b: list[tuple[int, int, bytes]], tolerance_ns: int = 0,
                kinds: list[int] | None = None, same_payload=None) -> list[dict]:
    """Where two traces disagree, earliest first: per kind the n-th events
    are paired; a pair differs when its payloads differ (or, with
    same_payload(kind, pa, pb), when that says they do) or its times are
    more than `tolerance_ns` apart, and an event without a partner differs.
    [] when the traces match."""
    same = same_payload or (lambda k, pa, pb: pa == pb)
    def by_kind(recs):
        d: dict[int, list[tuple[int, bytes]]] = {}
        for t, k, data in recs:
            if kinds is None or k in kinds:
                d.setdefault(k, []).append((t, bytes(data)))
        for v in d.values():
            v.sort(key=lambda r: r[0])
        return d

    ka, kb = by_kind(a), by_kind(b)
    out = []
    for k in set(ka) | set(kb):
        ea, eb = ka.get(k, []), kb.get(k, [])
        name = Kind(k).name if k in Kind._value2member_map_ else f"0x{k:03x}"
        for i in range(max(len(ea), len(eb))):
            x = ea[i] if i < len(ea) else None
            y = eb[i] if i < len(eb) else None
            if x is not None and y is not None:
                dt = y[0] - x[0]
                eq = same(k, x[1], y[1])
                if eq and abs(dt) <= tolerance_ns:
                    continue
                what = "payload" if not eq else "time"
            else:
                what = "only in a" if y is None else "only in b"
            out.append({"t_ns": min(r[0] for r in (x, y) if r is not None), "kind": name, "index": i,
                        "what": what, "a": None if x is None else [x[0], x[1].hex()],
                        "b": None if y is None else [y[0], y[1].hex()],
                        "dt_ns": (y[0] - x[0]) if x is not None and y is not None else None})
    out.sort(key=lambda d: (d["t_ns"], d["kind"], d["index"]))
    return out
