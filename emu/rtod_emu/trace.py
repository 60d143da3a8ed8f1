"""The rig's event trace.

One record per event: (t_ns, kind, payload <= 8 bytes). The canonical file is
a plain text table (`events.tsv`, byte-identical for the same seed and
inputs); the same records export as python-can logs (ASC by default, BLF by
extension) with one arbitration ID per event kind, timestamps in rig seconds,
so emulated and bench runs can be compared and replayed with can tooling.
Pin-level signals go to VCD (pyvcd) for GTKWave / PulseView.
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
        """python-can log; the format follows the suffix (.asc, .blf, ...)."""
        import can  # python-can

        p = Path(path)
        with can.Logger(str(p)) as log:
            for t, k, d in self.sorted():
                log.on_message_received(can.Message(timestamp=t / 1e9, arbitration_id=k,
                                                    is_extended_id=False, data=d))
        return p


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
