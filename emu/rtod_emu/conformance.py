"""Native core vs the AVR ELF: the same stimulus on both, their logs aligned.

`run(image)` drives one Romeo board of each core (`Board(image,
core="native")` and `core="simavr"`) through the same fixed stimulus, from
Python, with the board interface only:

1. **ranging**: every TRIG fall gets an ECHO pulse 460 us later (the HC-SR04
   model's delay) whose width follows a schedule by ping number, 8 pings a
   value: ToFs across the range, just under TOF_MAX, over-range (7000 us),
   no echo (ECHO high 38 ms, pulseIn times out) and very short ones;
2. **spikes**: trains of 1..4 pulses (50 us, 25 ms apart) on the spike pin at
   fixed instants, each followed by more than the 500 ms turn timeout; the
   pings go on with short echoes (100 us after the fall, 150 us wide) so
   that the loop is rarely inside pulseIn when a spike or the timeout comes;
3. **link**: UART frames from the HUZZAH32's side at fixed instants:
   CMD_HELLO (every build answers TLM_IDENT), CMD_TELEMETRY on (the test
   build then reports TLM_SPIKE / TLM_MOTOR / TLM_SENT) with two more spike
   trains, CMD_SYNTH fixed and back to the sensor; a production build
   ignores all but CMD_HELLO (ROMEO_STATUS counts them).

Because the echoes answer each core's own TRIG by ping number, both cores
get the same readings even where their ping instants drift apart; spikes
and UART frames come at the same absolute instants, as from the HUZZAH32.

`compare(native_log, avr_log)` aligns the two logs and measures what the
issue asks (docs/fidelity.md): the UART frames (same types, sequence numbers
and payloads; ToF within TOF_TOLERANCE_US, telemetry stamps within
STAMP_TOLERANCE), ToF read (AVR - native, per frame), echo end -> first
byte of the TOF frame, spike -> M2 DIR low (turn), last spike -> M2 DIR high
(the 500 ms timeout), ping period (per ping), UART byte spacing. A spike or
timeout sample is left out when either core was inside a ping (TRIG rise to
echo end + 200 us) at that instant: the loop then reacts after pulseIn
returns, which depends on where that core's pings fell, not on timing
fidelity; the counts left out are reported.
"""
from __future__ import annotations

import statistics
from dataclasses import dataclass, field

from rtod_link.protocol import TOF_TYPES, FrameDecoder, MsgType, encode_frame, pack_payload, unpack_payload

from . import firmware_config
from .tolerances import TOLERANCES

NS_PER_US = 1000
NS_PER_MS = 1_000_000

TOF_TOLERANCE_US = 8          # a TOF payload may differ by this much and still be "the same frame"
STAMP_TOLERANCE = {"ms": 1, "us": 20}   # telemetry time stamps (millis(), micros())
# two frames further apart than this are not the same ping's / command's:
# the streams have parted (the built-in stimulus drifts < 3 ms over 26 s)
FRAME_ALIGN_NS = 10 * NS_PER_MS

ECHO_DELAY_NS = 460 * NS_PER_US       # rtod_emu.models.hcsr04 default
NO_ECHO_NS = 38 * NS_PER_MS            # HC-SR04: ECHO high ~38 ms without an echo
SHORT_ECHO = (100 * NS_PER_US, 150 * NS_PER_US)   # (delay, width) in the spike and link phases
PINGS_PER_VALUE = 8
# ToF per ping group (us); None: no echo; 7000: over-range (beyond TOF_MAX_US)
TOF_SCHEDULE: tuple[int | None, ...] = (2294, 4000, 5883, 300, 1000, 1500, 2000, 2500, 3000, 3500, 4500, 5000,
                                        5500, 5880, 7000, None, 1177, 2290, 120, 3333)
SPIKE_WIDTH_NS = 50 * NS_PER_US
SPIKE_GAP_NS = 25 * NS_PER_MS
TRAIN_EVERY_NS = 1000 * NS_PER_MS
TRAINS = 12
WINDOW_PAD_NS = 200 * NS_PER_US        # a ping's window: TRIG rise .. echo end + this


@dataclass
class Stimulus:
    tof_schedule: tuple = TOF_SCHEDULE
    spike_trains: list = field(default_factory=list)     # [(t_first_ns, n)]: n pulses SPIKE_GAP_NS apart
    uart: list = field(default_factory=list)             # [(t_first_byte_end_ns, frame bytes, label)]
    end_ns: int = 0
    echo_widths: list | None = None                      # outside stimulus: ping k's echo width (ns), 0 = none
    spike_list: list | None = None                       # outside stimulus: spike rising edges (ns)
    source: str = "built-in"
    # a multi-sonar image's side-line code per train (the spike's sonar, in
    # the trains' order), held from SIDE_SETUP_NS before its first pulse
    spike_sides: list | None = None
    pings_per_value: int = PINGS_PER_VALUE   # a multi-sonar image: PINGS_PER_VALUE per sonar
    short_echo: tuple = SHORT_ECHO           # the spike and link phases' echoes (a multi-sonar image: shorter)


    def echo_for(self, k: int) -> tuple[int, int] | None:
        """(delay, width) of ping k's echo; None: no echo (ECHO high 38 ms)."""
        if self.echo_widths is not None:
            if k < len(self.echo_widths):
                w = self.echo_widths[k]
                return None if w == 0 else (ECHO_DELAY_NS, w)
            return self.short_echo
        g = k // self.pings_per_value
        if g < len(self.tof_schedule):
            v = self.tof_schedule[g]
            return None if v is None else (ECHO_DELAY_NS, v * NS_PER_US)
        return self.short_echo

    def trains(self) -> list[list[int]]:
        """The spike pulses' rising edges, grouped in trains: the pulses of one
        turn (each closer than the turn timeout to the one before)."""
        if self.spike_list is None:
            return [[t0 + i * SPIKE_GAP_NS for i in range(n)] for t0, n in sorted(self.spike_trains)]
        gap = firmware_config.get("romeo_ble", "TURN_TIMEOUT_MS") * NS_PER_MS
        out: list[list[int]] = []
        for t in sorted(self.spike_list):
            if out and t - out[-1][-1] < gap:
                out[-1].append(t)
            else:
                out.append([t])
        return out

    def ranging_end_ns(self) -> int:
        """Before the first spike: the ranging phase (ToF compared)."""
        return min((tr[0] for tr in self.trains()), default=self.end_ns)


def read_stimulus_file(path: str, what: str, max_us: int) -> list[int]:
    """One value in us per line ('#' comments and blank lines skipped), as
    ns; ValueError (one line, naming the file and line) for anything else."""
    from pathlib import Path

    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{what} {path}: cannot read it ({getattr(e, 'strerror', None) or e})") from None
    out = []
    for n, line in enumerate(text.splitlines(), 1):
        v = line.split("#", 1)[0].strip()
        if not v:
            continue
        try:
            x = float(v)
        except ValueError:
            raise ValueError(f"{what} {path}:{n}: {v!r} is not a number of microseconds") from None
        if not (0 <= x <= max_us):
            raise ValueError(f"{what} {path}:{n}: {v} us is outside 0..{max_us} us")
        out.append(int(round(x * NS_PER_US)))
    if not out:
        raise ValueError(f"{what} {path}: no values (one number of microseconds per line)")
    return out


def file_stimulus(echo_file: str | None, spike_file: str | None) -> Stimulus:
    """An outside stimulus: echo widths per ping (us, 0 = no echo; pings past
    the list get short echoes) and spike-line rise times (us, 50 us pulses),
    with the host's heartbeats every 100 ms as in the built-in stimulus. It
    ends 1 s after the last echo or spike."""
    ping_ns = firmware_config.get("romeo_ble", "PING_PERIOD_MS") * NS_PER_MS
    s = Stimulus(source="files")
    if echo_file:
        s.echo_widths = read_stimulus_file(echo_file, "--echo-file", NO_ECHO_NS // NS_PER_US)
    if spike_file:
        spikes = sorted(read_stimulus_file(spike_file, "--spike-file", 3600 * 1_000_000))
        for a, b in zip(spikes, spikes[1:]):
            if b - a < 2 * SPIKE_WIDTH_NS:
                raise ValueError(f"--spike-file {spike_file}: rises at {a / 1e3:g} and {b / 1e3:g} us are closer "
                                 f"than two pulse widths ({2 * SPIKE_WIDTH_NS / 1e3:g} us)")
        s.spike_list = spikes
    last = max(len(s.echo_widths or []) * ping_ns, max(s.spike_list or [0]))
    s.end_ns = last + 1000 * NS_PER_MS
    _heartbeats(s, [])
    return s


def _heartbeats(s: Stimulus, wanted: list) -> None:
    """The host's heartbeat every 100 ms, as the bridge forwards it (protocol
    v3): without it the Romeo's fail-safe stops the motors after
    HOST_SILENCE_STOP_MS and no spike turns. Off the 100 ms grid by 37 ms,
    and none within 5 ms of another frame (no two frames on the wire at
    once); then every frame of `wanted` and the heartbeats into s.uart with
    sequence numbers in time order. They acknowledge no ToF yet (flags 0):
    run_core fills that in as the run goes (ACK_MARGIN_NS)."""
    others = [w[0] for w in wanted]
    hb = 37 * NS_PER_MS
    wanted = list(wanted)
    while hb < s.end_ns:
        if all(abs(hb - o) > 5 * NS_PER_MS for o in others):
            wanted.append((hb, MsgType.CMD_HEARTBEAT, (0, 0), "CMD_HEARTBEAT"))
        hb += 100 * NS_PER_MS
    for seq, (at, mtype, values, label) in enumerate(sorted(wanted, key=lambda w: w[0])):
        s.uart.append((at, encode_frame(mtype, seq, pack_payload(mtype, *values)), label))


# the multi-sonar images (the three-sonar robot): their sketch's config.h,
# the sonars' (TRIG, ECHO) constants by index, the side lines, the ping period
MULTI_SONAR = {"romeo_multi": {"sketch": "romeo_multi",
                               "sonars": (("PIN_TRIG", "PIN_ECHO"), ("PIN_TRIG_LEFT", "PIN_ECHO_LEFT"),
                                          ("PIN_TRIG_RIGHT", "PIN_ECHO_RIGHT")),
                               "sides": ("PIN_SIDE0", "PIN_SIDE1"), "ping": "SONAR_PING_PERIOD_MS"}}
SIDE_SETUP_NS = 20 * NS_PER_US   # the bridge's SIDE_SETUP_US (firmware/huzzah32/bridge.h)


def _sketch(image: str) -> str:
    return MULTI_SONAR[image]["sketch"] if image in MULTI_SONAR else "romeo_ble"


def sonar_pins(image: str) -> list[tuple[int, int]]:
    """(TRIG, ECHO) of each sonar of the image, by index (romeo_ble: one)."""
    c = firmware_config.constants(_sketch(image))
    names = MULTI_SONAR[image]["sonars"] if image in MULTI_SONAR else (("PIN_TRIG", "PIN_ECHO"),)
    return [(c[t], c[e]) for t, e in names]


def stimulus(image: str, quick: bool = False) -> Stimulus:
    """The fixed stimulus (module docstring); quick: fewer ToF values and
    trains. A multi-sonar image's pings answer by ping number whichever sonar
    pinged (so the ToF schedule covers all of them) and its trains come from
    the centre, left and right sonar in turn (the side lines)."""
    sched = TOF_SCHEDULE[:8] if quick else TOF_SCHEDULE
    trains = 4 if quick else TRAINS
    multi = MULTI_SONAR.get(image)
    ping_ns = (firmware_config.get(_sketch(image), multi["ping"]) if multi else
               firmware_config.get("romeo_ble", "PING_PERIOD_MS")) * NS_PER_MS
    per_value = PINGS_PER_VALUE * (len(multi["sonars"]) if multi else 1)
    spike_t0 = (len(sched) * per_value + 10) * ping_ns
    s = Stimulus(tof_schedule=sched, pings_per_value=per_value)
    # the trains' phases against the ping and timer grids differ from train to train
    for i in range(trains):
        s.spike_trains.append((spike_t0 + i * TRAIN_EVERY_NS + i * 173_000 + 7_000, 1 + i % 4))
    t = spike_t0 + trains * TRAIN_EVERY_NS + 100 * NS_PER_MS
    wanted = []   # (at, type, values): sequence numbers are given in time order below

    def frame(at, mtype, *values, label=""):
        wanted.append((at, mtype, values, label or MsgType(mtype).name))

    frame(t, MsgType.CMD_HELLO)
    frame(t + 300 * NS_PER_MS, MsgType.CMD_TELEMETRY, 0x07)
    for j in range(2):
        s.spike_trains.append((t + (600 + 1000 * j) * NS_PER_MS + j * 311_000, 2 + j))
    t += 2700 * NS_PER_MS
    frame(t, MsgType.CMD_SYNTH, 1, 1177, 0, 0)     # fixed synthetic ToF (test builds)
    frame(t + 700 * NS_PER_MS, MsgType.CMD_SYNTH, 0, 0, 0, 0)   # back to the sensor
    frame(t + 900 * NS_PER_MS, MsgType.CMD_HELLO)
    s.end_ns = t + 1500 * NS_PER_MS
    if multi:
        s.spike_sides = [i % 3 for i in range(len(s.spike_trains))]
        # three times the pings: echoes a third as long, so that a spike lands
        # inside one (and pulseIn reads the ISR's time as echo) as rarely as
        # on the one-sonar image
        s.short_echo = (SHORT_ECHO[0], SHORT_ECHO[1] // len(multi["sonars"]))
    _heartbeats(s, wanted)
    return s


# ------------------------------------------------------------------ running
@dataclass
class Log:
    core: str
    image: str
    trig_rise: list = field(default_factory=list)     # ns
    trig_fall: list = field(default_factory=list)
    echo: list = field(default_factory=list)          # (rise_ns, fall_ns) or (rise_ns, None)
    pin_events: list = field(default_factory=list)    # (t, pin, kind, value)
    tx: list = field(default_factory=list)            # (t_end_ns, byte)
    byte_ns: int = 0
    spikes: list = field(default_factory=list)        # rise instants (ns)
    uart_in: list = field(default_factory=list)       # (t_last_byte_end_ns, label)
    stats: dict = field(default_factory=dict)
    pc_hits: list = field(default_factory=list)       # simavr with pc_probes: (cycle, byte address)
    observations: list = field(default_factory=list)  # the firmware's decision inputs (Board.take_observations)


def run_core(image: str, core: str, stim: Stimulus, pc_probes: list[int] | None = None,
             costs: dict | None = None) -> Log:
    """One board of `core` through the stimulus (simavr: with PC probes at
    these flash byte addresses, their hits in log.pc_hits; native: `costs`
    over the calibrated ones, e.g. to see what a cost moves)."""
    from .board import Board

    c = firmware_config.constants(_sketch(image))
    spike_pin = c["PIN_SPIKE"]
    sonars = sonar_pins(image)
    echo_of = {t: e for t, e in sonars}
    if costs and core != "native":
        raise ValueError("costs are for the native core (the simavr tier runs instructions)")
    b = Board(image, name=f"conformance-{core}", core=core, costs=costs)
    if pc_probes:
        b.module.set_pc_probes(list(pc_probes))
    log = Log(core=core, image=image)
    sides = [c[n] for n in MULTI_SONAR[image]["sides"]] if image in MULTI_SONAR else []
    side_level = 0
    for i, train in enumerate(stim.trains()):
        code = stim.spike_sides[i] if stim.spike_sides and i < len(stim.spike_sides) else 0
        if sides and code != side_level:   # as the bridge: the side lines first, then the pulses
            for bit, pin in enumerate(sides):
                if ((code ^ side_level) >> bit) & 1:
                    b.drive_pin(pin, train[0] - SIDE_SETUP_NS, (code >> bit) & 1)
            side_level = code
        for t in train:
            b.drive_pulse(spike_pin, t, SPIKE_WIDTH_NS)
            log.spikes.append(t)
    for trig, _ in sonars:
        b.set_watch(trig, True)
    pending_uart = sorted(stim.uart, key=lambda u: u[0])
    level = {trig: 0 for trig, _ in sonars}
    k = 0
    busy_until = {trig: -1 for trig, _ in sonars}   # each module ignores a trigger while its echo is out

    def lead(frame) -> int:
        # a heartbeat goes in ACK_MARGIN_NS ahead, once the ToFs it acknowledges are known
        return ACK_MARGIN_NS if frame[2] == "CMD_HEARTBEAT" else 100 * NS_PER_MS

    while b.now_ns < stim.end_ns:
        # UART frames go in once the board's baud is known (bytes into a closed UART are dropped)
        while pending_uart and b.uart_baud(0) and pending_uart[0][0] - lead(pending_uart[0]) <= b.now_ns:
            at, data, label = pending_uart.pop(0)
            if label == "CMD_HEARTBEAT":
                log.tx += [(x.t_ns, x.byte) for x in b.uart_take_tx(0)]
                data = _acknowledging(data, log.tx, at - ACK_MARGIN_NS)
            byte_ns = round(10 * 1e9 / 38400)   # the HUZZAH32's side (its Serial2 at the link baud)
            b.uart_inject_bytes(0, at, data, byte_ns)
            log.uart_in.append((at + (len(data) - 1) * byte_ns, label))
        # until Serial.begin() the board runs in 1 ms steps, so that no frame
        # is injected after its instant; never past a heartbeat's lead
        step = 50 * NS_PER_MS if (b.uart_baud(0) or not pending_uart) else NS_PER_MS
        target = min(stim.end_ns, b.now_ns + step)
        if pending_uart and b.uart_baud(0):
            target = max(b.now_ns + 1, min(target, pending_uart[0][0] - lead(pending_uart[0])))
        now = b.now_ns
        while now < target:
            now, stopped, events, _ = b.step(target)
            for e in events:
                log.pin_events.append(tuple(e))
                if e.pin not in level or e.kind != 0 or e.value == level[e.pin]:
                    continue
                level[e.pin] = e.value
                if e.value:
                    log.trig_rise.append(e.t_ns)
                    continue
                log.trig_fall.append(e.t_ns)
                if e.t_ns < busy_until[e.pin]:   # the module ignores a trigger while its echo is out
                    continue
                echo_pin = echo_of[e.pin]
                ech = stim.echo_for(k)
                k += 1
                if ech is None:
                    rise, fall = e.t_ns + ECHO_DELAY_NS, e.t_ns + ECHO_DELAY_NS + NO_ECHO_NS
                else:
                    rise, fall = e.t_ns + ech[0], e.t_ns + ech[0] + ech[1]
                b.drive_pin(echo_pin, rise, 1)
                b.drive_pin(echo_pin, fall, 0)
                log.echo.append((rise, fall if ech is not None else None))
                busy_until[e.pin] = fall
            if not stopped:
                break
        log.tx += [(x.t_ns, x.byte) for x in b.uart_take_tx(0)]
        log.observations += b.take_observations()
        if pc_probes:
            log.pc_hits += b.module.take_pc_hits()
    log.byte_ns = int(b.uart_info(0)["byte_ns"])
    log.stats = dict(b.stats())
    return log


# ------------------------------------------------------------------ aligning
@dataclass
class Frame:
    type: int
    seq: int
    payload: bytes
    t_first_end: int   # end of the first byte's stop bit
    t_last_end: int

    def values(self) -> tuple:
        try:
            return unpack_payload(self.type, self.payload)
        except ValueError:
            return tuple(self.payload)


def frames(tx: list) -> list[Frame]:
    """The frames in a TX byte log, with their first and last byte instants
    (a frame is start, length, type, seq, payload, CRC-16: 6 + payload bytes)."""
    dec = FrameDecoder()
    out: list[Frame] = []
    for i, (t, byte) in enumerate(tx):
        for m in dec.feed(bytes([byte])):
            n = 6 + len(m.payload)
            out.append(Frame(m.type, m.seq, m.payload, tx[i - n + 1][0], t))
    return out


def _same_frame(a: Frame, b: Frame) -> tuple[bool, str]:
    if a.type != b.type or a.seq != b.seq:
        return False, f"type/seq {a.type:#04x}/{a.seq} vs {b.type:#04x}/{b.seq}"
    if a.payload == b.payload:
        return True, ""
    va, vb = a.values(), b.values()
    if len(va) != len(vb):
        return False, "payload lengths"
    t = a.type
    if t in TOF_TYPES:
        tol = [TOF_TOLERANCE_US, 0, 0]
    elif t == MsgType.TLM_SENT:
        tol = [TOF_TOLERANCE_US, STAMP_TOLERANCE["ms"]]
    elif t == MsgType.TLM_SPIKE:
        tol = [STAMP_TOLERANCE["ms"], STAMP_TOLERANCE["us"], 0]
    elif t == MsgType.TLM_MOTOR:
        tol = [0, STAMP_TOLERANCE["ms"]]
    else:
        tol = [0] * len(va)
    for x, y, d in zip(va, vb, tol):
        if abs(int(x) - int(y)) > d:
            return False, f"{MsgType(t).name} payload {va} vs {vb}"
    return True, ""


def _ping_windows(log: Log) -> list[tuple[int, int]]:
    out = []
    for i, r in enumerate(log.trig_rise):
        if i < len(log.echo) and log.echo[i][1] is not None:
            end = log.echo[i][1]
        else:
            end = r + 9 * NS_PER_MS   # no echo: pulseIn's 8 ms timeout
        out.append((r - 50 * NS_PER_US, end + WINDOW_PAD_NS))
    return out


def _inside(t: int, windows: list[tuple[int, int]]) -> bool:
    import bisect

    i = bisect.bisect_right([w[0] for w in windows], t) - 1
    return i >= 0 and windows[i][0] <= t <= windows[i][1]


def _level_changes(log: Log, pin: int) -> list[tuple[int, int]]:
    out, last = [], None
    for t, p, kind, v in log.pin_events:
        if p == pin and kind == 0 and v != last:
            out.append((t, v))
            last = v
    return out


def _med(v: list) -> float | None:
    return float(statistics.median(v)) if v else None


def _us(v: float | None) -> float | None:
    return None if v is None else round(v / NS_PER_US, 3)


def compare(nat: Log, avr: Log, stim: Stimulus) -> dict:
    """The conformance report (module docstring) as a dict."""
    c = firmware_config.constants(_sketch(nat.image))
    tof_max = c["TOF_MAX_US"]
    fn, fa = frames(nat.tx), frames(avr.tx)
    mismatch = ""
    if len(fn) != len(fa):
        mismatch = f"{len(fn)} frames native vs {len(fa)} on the AVR"
    div = None          # the first divergence: (frame index, instant, what)
    i_align = None      # the first frame whose pair is no longer the same ping's / command's
    for i, (a, b) in enumerate(zip(fn, fa)):
        ok, why = _same_frame(a, b)
        dt = b.t_first_end - a.t_first_end
        apart = abs(dt) > FRAME_ALIGN_NS
        if not ok and not mismatch:
            mismatch = f"frame {i}: {why}"
        if (not ok or apart) and div is None:
            div = (i, min(a.t_first_end, b.t_first_end),
                   why if not ok else f"frame {i} ({MsgType(a.type).name}) {dt / NS_PER_MS:+.3f} ms apart")
        if i_align is None and (apart or a.type != b.type or a.seq != b.seq):
            i_align = i
    if div is None and len(fn) != len(fa):
        i = min(len(fn), len(fa))
        extra = (fn if len(fn) > len(fa) else fa)[i]
        div = (i, extra.t_first_end, mismatch)
        i_align = i
    # measured over the frames both streams still pair up (before they part)
    pairs = list(zip(fn, fa))[:i_align]

    # ToF read: the ranging phase's frames with a value under TOF_MAX in both
    # (the later phases' short echoes only pace the loop)
    t_ranging = stim.ranging_end_ns()
    tof_d = [b.values()[0] - a.values()[0] for a, b in pairs
             if a.type in TOF_TYPES and b.type == a.type and a.t_first_end < t_ranging
             and a.values()[0] < tof_max and b.values()[0] < tof_max]

    # echo end -> first byte of the TOF frame (the frame sent by the ping that ended just before)
    def echo_lat(log: Log, fr: Frame) -> int | None:
        start = fr.t_first_end - log.byte_ns
        ends = [f for _, f in log.echo if f is not None and f <= start]
        if not ends or start - ends[-1] > 5 * NS_PER_MS:
            return None
        return start - ends[-1]
    lat = []
    for a, b in pairs:
        if a.type in TOF_TYPES and b.type == a.type:
            la, lb = echo_lat(nat, a), echo_lat(avr, b)
            if la is not None and lb is not None:
                lat.append((la, lb))

    # spikes: turn (M2 DIR low: right; M1 DIR low: left, a multi-sonar
    # image's right sonar) and timeout (that DIR high again), per train
    m2 = c["PIN_M2_DIR"]
    m1 = c["PIN_M1_DIR"]
    wn, wa = _ping_windows(nat), _ping_windows(avr)
    turn, timeout = [], []
    excl_turn = excl_timeout = 0
    trains = stim.trains()

    def after(changes, t, level):
        return next((tt for tt, v in changes if tt >= t and v == level), None)
    for i, train in enumerate(trains):
        left = bool(stim.spike_sides) and i < len(stim.spike_sides) and stim.spike_sides[i] == 2
        dn, da = _level_changes(nat, m1 if left else m2), _level_changes(avr, m1 if left else m2)
        t0, last = train[0], train[-1]
        ln, la_ = after(dn, t0, 0), after(da, t0, 0)
        if ln is not None and la_ is not None:
            if _inside(t0, wn) or _inside(t0, wa):
                excl_turn += 1
            else:
                turn.append((ln - t0, la_ - t0))
        fwd_n, fwd_a = after(dn, last, 1), after(da, last, 1)
        if fwd_n is not None and fwd_a is not None:
            if any(_inside(x, w) for x in (fwd_n, fwd_a) for w in (wn, wa)):
                excl_timeout += 1
            else:
                timeout.append((fwd_n - last, fwd_a - last))

    # ping period, per ping
    pn = [b - a for a, b in zip(nat.trig_rise, nat.trig_rise[1:])]
    pa = [b - a for a, b in zip(avr.trig_rise, avr.trig_rise[1:])]
    pd = [b - a for a, b in zip(pn, pa)]

    def spacing(fr: list[Frame], tx: list) -> list[int]:
        out = []
        i = 0
        for f in fr:
            n = 6 + len(f.payload)
            while i < len(tx) and tx[i][0] != f.t_first_end:
                i += 1
            out += [tx[j + 1][0] - tx[j][0] for j in range(i, min(i + n - 1, len(tx) - 1))]
            i += n
        return out

    # UART frame from the HUZZAH32 side -> first byte of the answer
    def reply_lat(log: Log, fr: list[Frame], label: str, want: int) -> list[int]:
        out = []
        for t_in, lab in log.uart_in:
            if lab != label:
                continue
            f = next((f for f in fr if f.type == want and f.t_first_end - log.byte_ns >= t_in), None)
            if f is not None:
                out.append(f.t_first_end - log.byte_ns - t_in)
        return out
    hello_n, hello_a = reply_lat(nat, fn, "CMD_HELLO", MsgType.TLM_IDENT), reply_lat(avr, fa, "CMD_HELLO",
                                                                                  MsgType.TLM_IDENT)

    r = {
        "image": nat.image,
        "frames_equal": not mismatch,
        "frames_native": len(fn),
        "frames_avr": len(fa),
        "first_mismatch": mismatch or None,
        "frame_types": sorted({MsgType(f.type).name for f in fn}),
        "tof_frames_compared": len(tof_d),
        "tof_diff_us_median": _med(tof_d),
        "tof_diff_us_max_abs": float(max((abs(d) for d in tof_d), default=0)) if tof_d else None,
        "tof_diff_us_min": float(min(tof_d)) if tof_d else None,
        "tof_diff_us_max": float(max(tof_d)) if tof_d else None,
        "echo_end_to_tx_us_native_median": _us(_med([a for a, _ in lat])),
        "echo_end_to_tx_us_avr_median": _us(_med([b for _, b in lat])),
        "echo_end_to_tx_diff_us_median": _us(_med([b - a for a, b in lat])),
        "echo_end_to_tx_samples": len(lat),
        "spike_to_turn_us_native": [_us(a) for a, _ in turn],
        "spike_to_turn_us_avr": [_us(b) for _, b in turn],
        "spike_to_turn_diff_us_median": _us(_med([b - a for a, b in turn])),
        "spike_to_turn_excluded": excl_turn,
        "timeout_ms_native": [round(a / NS_PER_MS, 3) for a, _ in timeout],
        "timeout_ms_avr": [round(b / NS_PER_MS, 3) for _, b in timeout],
        "timeout_diff_us_median": _us(_med([b - a for a, b in timeout])),
        "timeout_excluded": excl_timeout,
        "pings_native": len(nat.trig_rise),
        "pings_avr": len(avr.trig_rise),
        "ping_period_us_native_median": _us(_med(pn)),
        "ping_period_us_avr_median": _us(_med(pa)),
        "ping_period_diff_us_median": _us(_med(pd)),
        "ping_period_diff_us_mean": _us(statistics.fmean(pd)) if pd else None,
        "uart_byte_spacing_us_native_median": _us(_med(spacing(fn, nat.tx))),
        "uart_byte_spacing_us_avr_median": _us(_med(spacing(fa, avr.tx))),
        "hello_to_ident_us_native": [_us(x) for x in hello_n],
        "hello_to_ident_us_avr": [_us(x) for x in hello_a],
        "tolerances": dict(TOLERANCES),
    }
    checks = {}
    for key, tol in TOLERANCES.items():
        v = r.get(key)
        checks[key] = v is not None and abs(v) <= tol
    checks["frames_equal"] = r["frames_equal"]
    r.update(explain(nat, avr, div))
    # a divergence that a marginal decision explains is no failure: both
    # tiers were right within their tolerance (docs/fidelity.md)
    checks["frames_equal"] = r["frames_equal"] or (r["unexplained"] == 0)
    r["checks"] = checks
    r["pass"] = all(checks.values())
    return r


def explain(nat: Log, avr: Log, div: tuple | None) -> dict:
    """The tiers' decision margins (rtod_emu.decisions) and, when their
    frame streams part, what parted them: the earliest decision up to the
    divergence whose outcome differs between the tiers; `explained_by` it
    when both tiers' margins were within the tier tolerance, else the
    divergence is `unexplained`."""
    from . import decisions

    dn, da = decisions.from_log(nat), decisions.from_log(avr)
    out = {"decisions_native": decisions.summary(dn), "decisions_avr": decisions.summary(da),
           "first_divergence": None, "explained_by": None, "unexplained": 0}
    if div is None:
        return out
    i, t, what = div
    cause = decisions.first_difference(dn, da, before_ns=t)
    out["first_divergence"] = {"frame": i, "t_s": round(t / 1e9, 6), "what": what, "decision": cause}
    if cause is not None and cause["marginal"]:
        out["explained_by"] = cause
    else:
        out["unexplained"] = 1
    return out


# the host's heartbeats acknowledge the ToFs as a host in the loop would
# (protocol 3; without it the uplink fail-safe stops the motors and no
# spike turns): each heartbeat, put on the wire ACK_MARGIN_NS ahead of its
# instant, acknowledges the newest ToF frame that board had finished by
# then. Each tier gets its own acknowledgements, decided as its run goes
# (two tiers part where their ToFs do; and a host's acknowledgements change
# the loop's timing, so they cannot be worked out from another pass); the
# frames keep their lengths and instants.
ACK_MARGIN_NS = 2 * NS_PER_MS


def _acknowledging(heartbeat: bytes, tx: list, upto_ns: int) -> bytes:
    from rtod_link import protocol as P

    done = [P.unpack_payload(f.type, f.payload)[1] for f in frames(tx)
            if f.type in TOF_TYPES and len(f.payload) >= P.PAYLOAD_LEN_TOF and f.t_last_end <= upto_ns]
    payload = pack_payload(MsgType.CMD_HEARTBEAT, done[-1] if done else 0, P.HEARTBEAT_ACK_VALID if done else 0)
    return encode_frame(MsgType.CMD_HEARTBEAT, heartbeat[3], payload)


def run(image: str = "romeo_ble", quick: bool = False, stim: Stimulus | None = None) -> dict:
    """Both cores through the stimulus (default: the built-in one); the report (see compare)."""
    import time

    stim = stim or stimulus(image, quick=quick)
    t0 = time.perf_counter()
    nat = run_core(image, "native", stim)
    t1 = time.perf_counter()
    avr = run_core(image, "simavr", stim)
    t2 = time.perf_counter()
    rep = compare(nat, avr, stim)
    rep["sim_s"] = stim.end_ns / 1e9
    rep["wall_s"] = {"native": round(t1 - t0, 3), "simavr": round(t2 - t1, 3)}
    rep["elf"] = str(avr.stats.get("elf", "")) or None
    rep["stimulus"] = stim.source
    return rep


def run_files(image: str, echo_file: str | None, spike_file: str | None) -> dict:
    """Both cores through an outside stimulus (file_stimulus); the report as run()."""
    return run(image, stim=file_stimulus(echo_file, spike_file))
