"""Replay regression (tools/rtod_tools/replay, docs/replay.md): record a run,
replay it into a firmware build, diff the behaviour."""
from __future__ import annotations

import json
import random
import shutil
import struct
import zipfile
from pathlib import Path

import pytest

from rtod_link.native import load_rig_module
from rtod_emu.scenario import Scenario
from rtod_link.trace import Kind
from rtod_tools.cli import main
from rtod_tools.replay import Ping, Recording, RecordingError, record_emu, replay, replay_and_diff
from rtod_tools.replay.diff import diff
from rtod_tools.replay.parts import ECHO_DELAY_NS, MIN_TRIGGER_NS, NO_ECHO_NS, EchoReplay

K = load_rig_module("kernel")

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def e4_recording(tmp_path_factory):
    """E4 (120 s, the arena) recorded on the emulator."""
    p = tmp_path_factory.mktemp("rec") / "e4.rtodrec"
    assert main(["record", "--target", "emu", "--scenario", "e4_arena", "--out", str(p)]) == 0
    return p


@pytest.fixture(scope="module")
def max_hits_3(tmp_path_factory):
    """A scratch copy of the Romeo sketch with MAX_HITS 4 -> 3 (firmware/ is never edited)."""
    d = tmp_path_factory.mktemp("fw") / "romeo_ble"
    shutil.copytree(REPO / "firmware" / "romeo_ble", d)
    cfg = d / "config.h"
    text = cfg.read_text()
    assert "static const uint8_t MAX_HITS = 4;" in text
    cfg.write_text(text.replace("static const uint8_t MAX_HITS = 4;", "static const uint8_t MAX_HITS = 3;"))
    return d


# ------------------------------------------------------------ what it must show
def test_e4_recorded_and_replayed_into_the_same_build_is_identical(e4_recording, tmp_path, capsys):
    rc = main(["replay", str(e4_recording), "--against", str(e4_recording), "--out", str(tmp_path / "r"),
               "--json"])
    s = json.loads(capsys.readouterr().out)
    assert rc == 0, s["comparison"]["first_divergence_text"]
    c = s["comparison"]
    assert c["verdict"] == "match" and c["differences"] == 0 and c["tolerance_us"] == 0
    assert c["kinds"]["UART_UP"]["a"]["count"] > 400 and c["kinds"]["SENSOR"]["a"]["count"] == 2000
    assert s["echo_replay"]["pings"] == 2000 and s["echo_replay"]["trig_moved"] == 0
    assert (tmp_path / "r" / "events.tsv").is_file() and (tmp_path / "r" / "report.txt").is_file()
    assert not (tmp_path / "r" / "divergence.png").exists()   # nothing diverged


def test_closed_loop_replay_of_the_same_build_is_identical_host_included(e4_recording):
    r = replay_and_diff(e4_recording, loop="closed")
    assert r.ok, r.report()
    assert "HOST_SPIKE" in r.diff.compared and r.diff.kinds["HOST_SPIKE"]["a"]["count"] > 0


def test_max_hits_3_build_diverges_first_at_an_early_tof_frame(e4_recording, max_hits_3, tmp_path, capsys):
    rc = main(["replay", str(e4_recording), "--romeo-image", str(max_hits_3), "--against", str(e4_recording),
               "--out", str(tmp_path / "r"), "--json"])
    s = json.loads(capsys.readouterr().out)
    assert rc == 1
    first = s["comparison"]["first_divergence"]
    assert first["kind"] == "UART_UP" and first["what"] == "time"
    assert bytes.fromhex(first["a"][1])[0] == 0x01 == bytes.fromhex(first["b"][1])[0]   # a TOF frame
    assert first["dt_ns"] < 0                                                         # sent earlier
    assert "TOF" in s["comparison"]["first_divergence_text"] and "earlier" in s["comparison"]["first_divergence_text"]
    assert s["boards"]["romeo"]["module_file"] and s["boards"]["romeo"]["image"].startswith("romeo_ble_v")
    png = tmp_path / "r" / "divergence.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "first divergence: UART_UP #1" in (tmp_path / "r" / "report.txt").read_text()


def test_replay_and_diff_as_a_tests_helper(e4_recording, max_hits_3):
    assert replay_and_diff(str(e4_recording)).ok
    bad = replay_and_diff(str(e4_recording), romeo_image=str(max_hits_3))
    assert not bad.ok and "earlier" in bad.report()


@pytest.mark.realtime
def test_a_bench_path_recording_against_rtod_emu_replays_with_exit_0(tmp_path, capsys):
    """`rtod record --target emu-rt`: the bench code (BenchRig: host, console,
    TLM_RAW) against `rtod emu` over loopback, then replayed."""
    p = tmp_path / "bench.rtodrec"
    assert main(["record", "--target", "emu-rt", "--scenario", "e3_appear", "--firmware", "romeo_ble_test",
                 "--duration", "6", "--out", str(p)]) == 0
    capsys.readouterr()
    rec = Recording.load(p)
    assert rec.target == "emu-rt" and rec.meta["view"] == "bench" and rec.meta["spike_line"] == "recorded"
    assert rec.meta["counters"]["pings_missing"] == 0 and len(rec.pings) > 80
    assert rec.board("romeo")["firmware_id"] != "00000000"
    rc = main(["replay", str(p), "--against", str(p), "--json"])
    s = json.loads(capsys.readouterr().out)
    assert rc == 0, s["comparison"]["first_divergence_text"]
    # TOF frames, from TLM_SENT, in the compared window (it starts and ends at
    # quiet instants, so a run that lags on a loaded machine or the gcov build
    # compares fewer of them: any, and the same on both sides)
    up = s["comparison"]["kinds"]["UART_UP"]
    assert up["a"]["count"] >= 1 and up["a"]["count"] == up["b"]["count"]
    assert s["comparison"]["kinds"]["SENSOR"]["a"]["count"] > 80


class _TickingStack:
    """A host stack whose runner is still ticking while it is read: each
    read of its telemetry runs one more tick first (a TLM_RAW in it), until
    the runner is stopped."""

    def __init__(self, runner):
        self.runner, self.t_ms, self._tlm = runner, 0, []
        self.tof_t, self.tof_us, self.tof_seq, self.tof_sonar = [], [], [], []
        self.tlm_seq, self.inj_t, self.out_t, self.out_neuron = [], [], [], []

    def tick(self):
        T = self.t_ms
        self.runner.lateness_ns.append(300_000 + 7 * T)   # every tick late by its own amount
        self._tlm.append((T, "TLM_RAW", (T, 0, 0, T * 1000)))
        self.tlm_seq.append(T)
        self.t_ms = T + 1

    @property
    def tlm(self):
        if self.runner.running:
            self.tick()
        return self._tlm


class _StoppableRig:
    def __init__(self):
        from rtod_host.runtime import RealtimeRunner

        self.runner = RealtimeRunner(stack=None)
        self.runner.start_ns, self.runner.start_tick, self.runner.running = 5_000_000_000, 0, True
        self.stack = _TickingStack(self.runner)
        self.console_lines = []

    def identify(self):
        return {b: {"build": "test", "firmware_id": 1} for b in ("romeo", "huzzah32")}

    def run_for(self, seconds):
        for _ in range(round(seconds * 1000)):
            self.stack.tick()

    def stop_host(self):
        self.runner.running = False


def test_a_bench_capture_times_every_record_by_the_tick_it_ran_in():
    """What a bench recording reads is of one instant: the host stops before
    it, so every record's tick has its own start (with its lateness), never
    its tick number instead. (Read while the runner ticked on, the records
    ran past the tick starts taken; one late tick at the end set the clock
    offset 30-40 ms off and the replay failed.)"""
    from rtod_tools.replay.bench import _capture, _HostTx

    rig = _StoppableRig()
    cap = _capture(rig, _HostTx(), 0.02)
    n = cap["duration_ticks"]
    assert n == 20 and [T for T, _, _ in cap["tlm"]] == list(range(n))
    assert [cap["host_ns"](T) for T in range(n)] == [T * 1_000_000 + 300_000 + 7 * T for T in range(n)]


def test_bench_comparison_starts_and_ends_at_quiet_instants():
    """The comparison of a bench recording starts where no event can cross
    the boundary; with a tolerance wider than half the gaps between the
    host's messages (a loaded machine), at the widest gap when that still
    exceeds the timing error, else a clear error."""
    from rtod_tools.replay.bench import BenchRecordError, _quiet_instant

    udp = [(t, int(Kind.UDP_UP), b"") for t in range(196_000_000, 6_000_000_000, 240_000_000)]
    udp[3] = (udp[3][0] + 40_000_000, udp[3][1], b"")   # one gap of 280 ms
    udp += [(t, int(Kind.UDP_UP), b"") for t in (35_000_000, 37_000_000, 42_000_000)]   # the replies to HELLO
    pings = [(t, int(Kind.SENSOR), b"") for t in range(60_000_000, 6_000_000_000, 60_000_000)]
    ev = sorted(udp + pings)
    start = 60_000_000 - 15_000_000
    c, margin = _quiet_instant(ev, start, tolerance_ns=20e6, error_ns=20e6)   # 20 ms: the first instant that clears it
    assert start <= c and margin > 20e6
    assert all(abs(t - c) > 20e6 for t, k, _ in udp) and all(abs(t - c) > 3e6 for t, k, _ in pings)
    c, margin = _quiet_instant(ev, start, tolerance_ns=145e6, error_ns=95e6)  # wider than 280/2 ms: the widest gap's middle
    assert udp[2][0] < c < udp[3][0] and 135e6 < margin <= 140e6
    with pytest.raises(BenchRecordError, match="no quiet instant to start"):
        _quiet_instant(ev, start, tolerance_ns=200e6, error_ns=150e6)
    # the end: searched backwards from a cut that falls 1 ms after a datagram
    cut = udp[20][0] + 1_000_000
    e, margin = _quiet_instant(ev, cut, tolerance_ns=20e6, error_ns=20e6, direction=-1, limit_ns=c)
    assert c < e < cut and margin > 20e6
    assert all(abs(t - e) > 20e6 for t, k, _ in udp) and all(abs(t - e) > 3e6 for t, k, _ in pings)
    with pytest.raises(BenchRecordError, match="no quiet instant to end"):
        _quiet_instant(ev, cut, tolerance_ns=200e6, error_ns=150e6, direction=-1, limit_ns=c)


def test_romeo_core_simavr_is_a_clear_error(e4_recording, capsys):
    assert main(["replay", str(e4_recording), "--romeo-core", "simavr"]) == 2
    assert "needs the simavr tier (issue 9)" in capsys.readouterr().err


# ------------------------------------------------------------ the recording file
def test_recording_saves_and_loads_the_same(tmp_path):
    rec = record_emu(Scenario.load("e3_appear").with_overrides(duration_s=2.0))
    p = rec.save(tmp_path / "a.rtodrec")
    back = Recording.load(p)
    assert back.pings == rec.pings and back.udp_in == rec.udp_in and back.host_tx == rec.host_tx
    assert back.wifi == rec.wifi and back.spikes == rec.spikes
    assert sorted(back.events) == sorted(rec.events)
    assert back.meta["boards"]["romeo"]["firmware_id"] == f"{rec.meta['boards']['romeo']['firmware_id']}"
    # deterministic: the same recording writes the same bytes
    assert back.save(tmp_path / "b.rtodrec").read_bytes() == p.read_bytes()
    with zipfile.ZipFile(p) as z:
        assert z.read("events.tsv").decode().startswith("t_ns\tkind\tdata\n")


def test_bad_recordings_are_clear_errors(tmp_path, capsys):
    junk = tmp_path / "junk.rtodrec"
    junk.write_bytes(b"not a zip")
    with pytest.raises(RecordingError, match="not a zip archive"):
        Recording.load(junk)
    empty = tmp_path / "empty.rtodrec"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("recording.json", "{}")
    with pytest.raises(RecordingError, match="no stimulus.json"):
        Recording.load(empty)
    rec = record_emu(Scenario.load("e3_appear").with_overrides(duration_s=1.0))
    p = tmp_path / "v.rtodrec"
    rec.save(p)
    with zipfile.ZipFile(p) as z:
        members = {n: z.read(n) for n in z.namelist()}
    meta = json.loads(members["recording.json"])
    meta["version"] = 99
    with zipfile.ZipFile(p, "w") as z:
        for n, data in members.items():
            z.writestr(n, json.dumps(meta) if n == "recording.json" else data)
    with pytest.raises(RecordingError, match="version 99"):
        Recording.load(p)
    assert main(["replay", str(junk)]) == 2
    assert "not a zip archive" in capsys.readouterr().err
    with pytest.raises(RecordingError, match="ends in .rtodrec"):
        rec.save(tmp_path / "x.zip")
    assert main(["replay", str(p.with_name("missing.rtodrec"))]) == 2
    assert "no recording" in capsys.readouterr().err
    rec.pings.append(rec.pings[-1])   # a ping recorded twice: the echo part refuses it
    rec.save(p)
    assert main(["replay", str(p)]) == 2
    assert "recorded twice" in capsys.readouterr().err


def test_a_bad_image_is_a_clear_error(e4_recording, tmp_path, capsys):
    assert main(["replay", str(e4_recording), "--romeo-image", "no_such_image"]) == 2
    assert "not an image" in capsys.readouterr().err
    (tmp_path / "notasketch").mkdir()
    assert main(["replay", str(e4_recording), "--romeo-image", str(tmp_path / "notasketch")]) == 2
    assert "not a sketch folder" in capsys.readouterr().err


# ------------------------------------------------------------ the echo part
class KernelEcho:
    """The kernel's part (emu/kernel/echo_replay.h) behind the Python part's
    interface, so one test checks both."""

    def __init__(self, pings, echo_pin=9, trig_tolerance_ns=0):
        self.k = K.EchoReplay([(p.index, p.trig_fall_ns, p.delay_ns, p.width_ns) for p in pings], trig_tolerance_ns)
        self.echo_pin = echo_pin
        self._drives = []

    def on_pin(self, board, pin, t_ns, level):
        self._drives += [("romeo", self.echo_pin, t, v) for t, v in self.k.on_trig_edges([(t_ns, level)])]

    def take_drives(self):
        out, self._drives = self._drives, []
        return out

    @property
    def counters(self):
        return self.k.counters


ECHO_PARTS = {"python": EchoReplay, "kernel": KernelEcho}


def _trig(part, t_fall, high_ns=10_000):
    part.on_pin("romeo", 8, t_fall - high_ns, 1)
    part.on_pin("romeo", 8, t_fall, 0)
    return part.take_drives()


@pytest.mark.parametrize("impl", ECHO_PARTS)
def test_echo_replay_per_ping_index_with_the_sensor_rules(impl):
    pings = [Ping(0, 1_000_000, 460_000, 1_455_943), Ping(1, 61_000_000, 460_000, NO_ECHO_NS)]
    p = ECHO_PARTS[impl](pings, echo_pin=9)
    assert _trig(p, 1_000_000) == [("romeo", 9, 1_460_000, 1), ("romeo", 9, 2_915_943, 0)]
    assert _trig(p, 1_500_000) == []                        # while the echo is high: busy
    assert p.counters["ignored_busy"] == 1
    assert _trig(p, 30_000_000, high_ns=5_000) == []        # shorter than 10 us
    assert p.counters["ignored_short_trigger"] == 1
    # the firmware pings 2 us later than recorded: relative to this trigger, counted as moved
    assert _trig(p, 61_002_000) == [("romeo", 9, 61_462_000, 1), ("romeo", 9, 61_462_000 + NO_ECHO_NS, 0)]
    assert p.counters["trig_moved"] == 1 and p.counters["max_trig_offset_ns"] == 2_000
    # beyond the recording: no echo, counted
    assert _trig(p, 121_000_000) == [("romeo", 9, 121_000_000 + ECHO_DELAY_NS, 1),
                                     ("romeo", 9, 121_000_000 + ECHO_DELAY_NS + NO_ECHO_NS, 0)]
    assert p.counters["unrecorded"] == 1 and p.counters["pings"] == 3
    if impl == "python":   # SENSOR records as the HC-SR04 traces them: width us, no-echo flag, at the fall
        assert p.records[0] == (2_915_943, int(Kind.SENSOR), struct.pack("<IB", 1455, 0))
        assert p.records[1][2] == struct.pack("<IB", 38000, 1)


@pytest.mark.parametrize("impl", ECHO_PARTS)
def test_echo_replay_within_the_tolerance_keeps_the_recorded_instant(impl):
    p = ECHO_PARTS[impl]([Ping(0, 1_000_000, 457_000, 1_000_500)], echo_pin=9, trig_tolerance_ns=400_000)
    assert _trig(p, 1_003_000) == [("romeo", 9, 1_457_000, 1), ("romeo", 9, 2_457_500, 0)]
    assert p.counters["trig_moved"] == 0 and p.counters["max_trig_offset_ns"] == 3_000


def test_kernel_echo_part_constants_are_the_references():
    assert (K.EchoReplay.NO_ECHO_NS, K.EchoReplay.ECHO_DELAY_NS, K.EchoReplay.MIN_TRIGGER_NS) == \
        (NO_ECHO_NS, ECHO_DELAY_NS, MIN_TRIGGER_NS)


@pytest.mark.parametrize("case", range(30))
def test_kernel_echo_part_differential(case):
    """The kernel's part against the reference on random recordings and TRIG
    edge streams: the same echoes and counters, call by call."""
    r = random.Random(7100 + case)
    tol = r.choice([0, 0, 2_000, 400_000])
    pings, t = [], r.randint(0, 10**6)
    for i in range(r.randint(0, 40)):
        t += r.choice([60_000_000, 60_000_000, r.randint(0, 80_000_000)])
        if r.random() < 0.85:   # a bench recording can lose pings
            pings.append(Ping(i, t + r.choice([0, 1, -1, 1_500, -3_000, 500_000]), r.choice([457_000, 460_000, 0]),
                              r.choice([NO_ECHO_NS, 1, r.randint(100_000, 23_000_000)])))
    r.shuffle(pings)
    py, kp = EchoReplay(pings, echo_pin=9, trig_tolerance_ns=tol), KernelEcho(pings, 9, tol)
    # the k-th TRIG fall near ping k's recorded one (on the tolerance's edges
    # too) or anywhere, with short and busy triggers between
    by_index = {p.index: p.trig_fall_ns for p in pings}
    edges, t = [], 0
    for k in range(60):
        if k in by_index and r.random() < 0.7:
            t = max(t + 20_000, by_index[k] + r.choice([0, tol, tol + 1, -tol, -tol - 1, 1, -1]))
        else:
            t += r.choice([1, 9_999, 10_000, 10_001, r.randint(0, 30_000), r.randint(0, 70_000_000)])
        high = r.choice([10_000, 10_000, 10_000, 9_999, 1, 20_000])
        if t - high > (edges[-1][0] if edges else -1):
            edges += [(t - high, 1), (t, 0)]
        if r.random() < 0.1:   # a repeated level is no edge
            edges.append((t + 1, 0))
            t += 1
    for call, (t, level) in enumerate(edges):
        for p in (py, kp):
            p.on_pin("romeo", 8, t, level)
        what = f"case {case} call {call}"
        assert py.take_drives() == kp.take_drives(), what
        assert py.counters == kp.counters, what


def test_kernel_echo_part_rejects_bad_pings():
    with pytest.raises(ValueError, match="recorded twice"):
        K.EchoReplay([(0, 1, 2, 3), (0, 4, 5, 6)])
    with pytest.raises(ValueError, match="width > 0"):
        K.EchoReplay([(0, 1, 2, 0)])
    with pytest.raises(ValueError, match="index must be >= 0"):
        K.EchoReplay([(-1, 1, 2, 3)])


def test_replay_with_the_reference_echo_part_is_the_same(e4_recording):
    """The whole replay with the Python reference part in the kernel's place:
    the same trace, record for record."""
    rec = Recording.load(e4_recording)
    a, b = replay(rec), replay(rec, echo_part="python")
    assert sorted(a.trace.records) == sorted(b.trace.records)
    assert a.summary["echo_replay"] == b.summary["echo_replay"]


def test_the_replay_really_comes_from_the_recording(e4_recording):
    """Changing the recorded echoes changes the replay (the recording is the sensor)."""
    rec = Recording.load(e4_recording)
    rec.pings = [q._replace(width_ns=q.width_ns + 200_000) if 100 <= q.index < 110 else q for q in rec.pings]
    r = replay_and_diff(rec)
    assert not r.ok and r.diff.first["kind"] in ("SENSOR", "UART_UP")
    run = replay(rec)
    widths = [struct.unpack_from("<I", d)[0] for t, k, d in run.trace.records if k == Kind.SENSOR]
    assert len(widths) == 2000


# ------------------------------------------------------------ the report
def test_diff_words_the_first_divergence():
    tof = lambda v, seq=1: bytes([0x01, seq]) + struct.pack("<H", v)   # noqa: E731
    a = [(100_000_000, int(Kind.UART_UP), tof(5883)), (200_000_000, int(Kind.UART_UP), tof(1000, 2))]
    assert diff(a, list(a)).ok
    d = diff(a, [(40_000_000, int(Kind.UART_UP), tof(5883)), a[1]])
    assert not d.ok and "60.000 ms earlier" in d.describe_first() and "TOF seq 1" in d.describe_first()
    d = diff(a, [a[0], (200_000_000, int(Kind.UART_UP), tof(999, 2))])
    assert d.first["what"] == "payload" and "tof 1000 us" in d.describe_first() and "tof 999 us" in d.describe_first()
    d = diff(a, a[:1])
    assert "only in the recorded run" in d.describe_first()
    assert diff(a, [(100_000_500, int(Kind.UART_UP), tof(5883)), a[1]], tolerance_ns=1_000).ok
    assert diff(a, [a[0]], from_ns=0, until_ns=150_000_000).ok
    assert "DIFFER" in diff(a, a[:1]).report()


def test_bench_tof_values_match_within_their_tolerance_only():
    """A bench recording's ToF values compare within tof_tolerance_us
    (the ISR time pulseIn does not count); other payloads byte for byte."""
    from rtod_tools.replay.diff import tof_within

    same = tof_within(64)
    tof = lambda v, rest=b"": bytes([0x01]) + v.to_bytes(2, "little") + rest   # noqa: E731
    assert same(0, tof(1450), tof(1439)) and same(0, tof(1450), tof(1514))
    assert not same(0, tof(1450), tof(1515)) and not same(0, tof(1450, b"\x01"), tof(1440, b"\x02"))
    assert not same(0, bytes([0x05, 0xaa, 0x05]), bytes([0x05, 0x9f, 0x05]))   # not a TOF: exact
    assert not tof_within(0)(0, tof(1450), tof(1449))                           # emulator recordings: exact
