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

import enum
import struct
from dataclasses import dataclass, field
from pathlib import Path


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


@dataclass
class Trace:
    records: list[tuple[int, int, bytes]] = field(default_factory=list)
    enabled: bool = True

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
            f.write("t_ns\tkind\tdata\n")
            for t, k, d in self.sorted():
                f.write(f"{t}\t{Kind(k).name}\t{d.hex()}\n")
        return p

    def write_can(self, path: str | Path) -> Path:
        """python-can log; the format follows the suffix (.asc or .blf)."""
        import can  # python-can

        p = check_suffix(path)
        if p.suffix.lower() == ".tsv":
            return self.write_tsv(p)
        with can.Logger(str(p)) as log:
            for t, k, d in self.sorted():
                log.on_message_received(can.Message(timestamp=t / 1e9, arbitration_id=k,
                                                    is_extended_id=False, data=d))
        return p


def read_tsv(path: str | Path) -> list[tuple[int, int, bytes]]:
    out = []
    with Path(path).open() as f:
        header = f.readline().rstrip("\n").split("\t")
        if header != ["t_ns", "kind", "data"]:
            raise ValueError(f"{path}: not an events.tsv file (header {header!r})")
        for n, line in enumerate(f, 2):
            try:
                t, k, d = line.rstrip("\n").split("\t")
                out.append((int(t), int(Kind[k]), bytes.fromhex(d)))
            except (ValueError, KeyError) as e:
                raise ValueError(f"{path}:{n}: bad record {line.strip()!r} ({e})") from None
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
        from .protocol import PAYLOAD_FORMATS, MsgType

        ms = 1_000_000
        n = self._n
        recs = []
        for i in range(n["tof"], len(stack.tof_t)):
            recs.append((stack.tof_t[i] * ms, int(Kind.HOST_RX),
                         bytes([MsgType.TOF]) + struct.pack("<HH", stack.tof_seq[i] & 0xFFFF, stack.tof_us[i])))
        n["tof"] = len(stack.tof_t)
        for i in range(n["tlm"], len(stack.tlm)):
            T, name, values = stack.tlm[i]
            t = MsgType[name]
            try:
                payload = struct.pack(PAYLOAD_FORMATS[t], *values)
            except (KeyError, struct.error):
                payload = b""
            recs.append((T * ms, int(Kind.HOST_RX),
                         bytes([t]) + struct.pack("<H", stack.tlm_seq[i] & 0xFFFF) + payload[:5]))
        n["tlm"] = len(stack.tlm)
        for T in stack.inj_t[n["inj"]:]:
            recs.append((T * ms, int(Kind.HOST_INJECT), u32(T)))
        n["inj"] = len(stack.inj_t)
        for i in range(n["out"], len(stack.out_t)):
            T = stack.out_t[i]
            recs.append((T * ms, int(Kind.HOST_SPIKE), u32(T) + bytes([stack.out_neuron[i] & 0xFF])))
        n["out"] = len(stack.out_t)
        recs.sort(key=lambda r: r[0])
        return recs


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


def write_vcd(path: str | Path, signals: dict[str, list[tuple[int, int]]], timescale: str = "1 ns") -> Path:
    """Pin-level signals {name: [(t_ns, level), ...]} as a VCD file."""
    from vcd import VCDWriter

    p = Path(path)
    changes: list[tuple[int, str, int]] = []
    for name, edges in signals.items():
        changes.extend((t, name, v) for t, v in edges)
    changes.sort(key=lambda c: c[0])
    with p.open("w") as f, VCDWriter(f, timescale=timescale, date="rtod") as w:
        vars_ = {name: w.register_var("rig", name, "wire", size=1, init=0) for name in signals}
        last_t = -1
        for t, name, v in changes:
            t = max(t, last_t)  # VCD time must not go backwards
            w.change(vars_[name], t, 1 if v else 0)
            last_t = t
    return p
