"""A run's stimulus and its behaviour, in one file (`*.rtodrec`).

A recording holds everything that entered the robot's firmware from outside
during one run, with the instants it entered, and what the run did (its
event trace), so that the run can be replayed into any firmware build and
the new behaviour compared with the old (docs/replay.md). Times are integer
ns of the robot's clock (the emulator's virtual time; on the bench, the
Romeo's clock since power-on).

Stimulus:
    pings     one entry per accepted HC-SR04 measurement, by index since boot:
              the instant of the TRIG fall, the delay to the ECHO rise and
              the ECHO width (a ping with no echo: the module's 38 ms)
    udp_in    datagrams reaching the HUZZAH32: arrival instant, source
              address, the whole datagram
    host_tx   every datagram the host sent, with its host tick (closed-loop
              replays re-send the commands among them)
    wifi      the HUZZAH32's radio link events: (t_s, up), as the kernel
              applies them (emu/kernel/robot.h add_event)
    spikes    spike-line pulses at the Romeo's pin: (rise instant, width)

The file is a zip archive (deterministic: fixed member dates, sorted JSON
keys) of
    recording.json  format, version, where it was made, the scenario, the
                    boards' images and firmware ids, the quantum, the
                    duration, the clock alignment of a bench run, notes
    stimulus.json   the stimulus above (datagrams as hex)
    events.tsv      the run's event trace (firmware/rtod_link/python/rtod_link/trace.py; the same
                    file `rtod demo --out` writes), what a replay is compared
                    with
    console.log     the HUZZAH32's console lines (bench recordings)
`unzip -p run.rtodrec events.tsv > events.tsv` gives a file `rtod trace`
reads.
"""
from __future__ import annotations

import contextlib
import json
import signal
import threading
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

FORMAT = "rtodrec"
VERSION = 1
SUFFIX = ".rtodrec"
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)   # fixed member dates: the same recording, the same bytes


# a recording's members decompressed, together, at most (the golden ones are
# under 1 MiB; a zip bomb must not take the machine's memory before its error)
MAX_DECOMPRESSED_BYTES = 256 * 1024 * 1024


def _read_capped(z: zipfile.ZipFile, name: str, budget: list[int], where: Path) -> bytes:
    """Member `name`, read in chunks against the remaining budget (the zip's
    declared sizes are not trusted)."""
    out = bytearray()
    with z.open(name) as f:
        while True:
            chunk = f.read(1 << 20)
            if not chunk:
                return bytes(out)
            budget[0] -= len(chunk)
            if budget[0] < 0:
                raise RecordingError(f"{where}: not a recording: its members decompress to more than "
                                     f"{MAX_DECOMPRESSED_BYTES >> 20} MiB")
            out += chunk


class RecordingError(ValueError):
    """A file that is not a readable recording (the message names it)."""


class Ping(NamedTuple):
    index: int          # accepted measurements since boot, from 0
    trig_fall_ns: int   # the TRIG fall that started it
    delay_ns: int       # TRIG fall -> ECHO rise
    width_ns: int       # ECHO high (no echo: the module's timeout, 38 ms)


@contextlib.contextmanager
def _interrupts_held():
    """SIGINT and SIGTERM held back for the block: one that comes meanwhile
    is remembered and delivered to the handler it had (the KeyboardInterrupt
    of rtod_tools.cli's) at the block's end. Python's own handlers, swapped
    (a thread's signal mask would not do: the kernel may hand a process's
    signal to any thread without it, a numpy worker's)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came: list[int] = []
    before = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        h = signal.getsignal(sig)
        if callable(h):   # a Python handler (raising KeyboardInterrupt): the others are left as they are
            before[sig] = h
            signal.signal(sig, lambda signum, _frame: came.append(signum))
    try:
        yield
    finally:
        for sig, h in before.items():
            signal.signal(sig, h)
        if came:
            before[came[0]](came[0], None)


@dataclass
class Recording:
    meta: dict = field(default_factory=dict)
    pings: list[Ping] = field(default_factory=list)
    udp_in: list[tuple[int, str, int, bytes]] = field(default_factory=list)   # (t_ns, src ip, src port, datagram)
    host_tx: list[tuple[int, bytes]] = field(default_factory=list)           # (host tick ms, datagram)
    wifi: list[tuple[float, bool]] = field(default_factory=list)             # (t_s, up)
    spikes: list[tuple[int, int]] = field(default_factory=list)              # (rise t_ns, width ns)
    events: list[tuple[int, int, bytes]] = field(default_factory=list)       # the run's trace
    console: list[str] = field(default_factory=list)

    # ---------------------------------------------------------------- access
    @property
    def target(self) -> str:
        return self.meta.get("target", "?")

    @property
    def duration_ns(self) -> int:
        return int(self.meta["duration_ns"])

    @property
    def quantum_ns(self) -> int:
        return int(self.meta["quantum_ns"])

    def board(self, name: str) -> dict:
        return dict(self.meta.get("boards", {}).get(name, {}))

    def scenario(self):
        """The scenario the run was made with (rtod_emu.scenario.Scenario)."""
        from rtod_emu.scenario import Scenario

        return Scenario.from_dict(self.meta["scenario"], source=self.meta.get("scenario_source", "<recording>"))

    def summary(self) -> dict:
        return {"target": self.target, "scenario": self.meta.get("scenario", {}).get("name"),
                "duration_s": self.duration_ns / 1e9, "pings": len(self.pings), "udp_in": len(self.udp_in),
                "host_tx": len(self.host_tx), "wifi_events": len(self.wifi), "spikes": len(self.spikes),
                "events": len(self.events), "boards": self.meta.get("boards", {})}

    # ---------------------------------------------------------------- files
    def save(self, path: str | Path) -> Path:
        from rtod_link.trace import Trace

        p = Path(path)
        if p.suffix != SUFFIX:
            raise RecordingError(f"{p}: a recording's name ends in {SUFFIX}")
        meta = dict(self.meta, format=FORMAT, version=VERSION)
        stim = {
            "pings": [list(x) for x in self.pings],
            "udp_in": [[t, ip, port, d.hex()] for t, ip, port, d in self.udp_in],
            "host_tx": [[t, d.hex()] for t, d in self.host_tx],
            "wifi": [[t, bool(up)] for t, up in self.wifi],
            "spikes": [list(x) for x in self.spikes],
        }
        members = [("recording.json", json.dumps(meta, indent=1, sort_keys=True) + "\n"),
                   ("stimulus.json", json.dumps(stim, separators=(",", ":"), sort_keys=True) + "\n"),
                   ("events.tsv", Trace(records=list(self.events)).tsv_text())]
        if self.console:
            members.append(("console.log", "\n".join(self.console) + "\n"))
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_name(p.name + ".tmp")
        try:
            # the interrupts wait for the archive's end: one inside a member's
            # write left ZipFile unable to close (a write handle open), and its
            # ValueError hid the interrupt, then came again from its __del__
            with _interrupts_held():
                with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as z:
                    for name, text in members:
                        info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
                        info.compress_type = zipfile.ZIP_DEFLATED
                        info.external_attr = 0o644 << 16
                        z.writestr(info, text.encode())
            tmp.replace(p)
        except BaseException:   # interrupted (SIGINT, SIGTERM: rtod_tools.cli) or failed: no .tmp left
            tmp.unlink(missing_ok=True)
            raise
        return p

    @classmethod
    def load(cls, path: str | Path) -> "Recording":
        p = Path(path)
        if not p.is_file():
            raise RecordingError(f"no recording {p}")
        try:
            with zipfile.ZipFile(p) as z:
                names = set(z.namelist())
                for need in ("recording.json", "stimulus.json", "events.tsv"):
                    if need not in names:
                        raise RecordingError(f"{p}: not a recording (no {need} in it)")
                budget = [MAX_DECOMPRESSED_BYTES]
                meta = json.loads(_read_capped(z, "recording.json", budget, p))
                stim = json.loads(_read_capped(z, "stimulus.json", budget, p))
                events_text = _read_capped(z, "events.tsv", budget, p).decode()
                console = (_read_capped(z, "console.log", budget, p).decode().splitlines()
                           if "console.log" in names else [])
        except zipfile.BadZipFile:
            raise RecordingError(f"{p}: not a recording (not a zip archive)") from None
        except (ValueError, UnicodeDecodeError) as e:
            raise RecordingError(f"{p}: unreadable recording: {e}") from None
        from rtod_link.trace import parse_tsv

        if meta.get("format") != FORMAT:
            raise RecordingError(f"{p}: not a recording (format {meta.get('format')!r})")
        if meta.get("version") != VERSION:
            raise RecordingError(f"{p}: recording format version {meta.get('version')!r}; this rig reads "
                                 f"version {VERSION} (re-make it: see its README or docs/replay.md)")
        try:
            rec = cls(meta=meta,
                      pings=[Ping(*map(int, x)) for x in stim["pings"]],
                      udp_in=[(int(t), str(ip), int(port), bytes.fromhex(d)) for t, ip, port, d in stim["udp_in"]],
                      host_tx=[(int(t), bytes.fromhex(d)) for t, d in stim["host_tx"]],
                      wifi=[(float(t), bool(up)) for t, up in stim["wifi"]],
                      spikes=[(int(t), int(w)) for t, w in stim["spikes"]],
                      events=parse_tsv(events_text.splitlines(), f"{p}: events.tsv"),
                      console=console)
            for k in ("target", "duration_ns", "quantum_ns", "scenario", "boards"):
                if k not in meta:
                    raise KeyError(k)
        except (KeyError, TypeError, ValueError) as e:
            raise RecordingError(f"{p}: unreadable recording: missing or bad {e}") from None
        return rec
