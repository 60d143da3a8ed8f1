#!/usr/bin/env python3
"""Romeo BLE firmware: cost per simulated second, native build vs simavr.

    python tools/bench/bench_firmware.py [--quick] [--seconds S] [--repeat N] [--json FILE]

The same firmware logic (firmware/romeo_ble, production image) runs the same
workload twice in one run, side by side:

* native: the sketch compiled with the rig's Arduino core into the Python
  module rtod_emu._romeo_ble, driven from Python through rtod_emu.board.Board
  (set_watch on TRIG; per step Board.step: run_until to the chunk's end or the
  next TRIG edge, the pin events and the UART bytes in one call; drive_pin /
  drive_pulse);
  the wall time includes that Python driving loop, as in every rig run;
* simavr: the real AVR build (firmware/build/romeo_ble/romeo_ble.elf, made by
  `make -C firmware romeo_ble` if needed) on libsimavr's ATmega328P at 16 MHz,
  through a small C harness (tools/bench/simavr_romeo/harness.c, compiled here
  with gcc and `pkg-config simavr`); the wall time is the harness's avr_run
  loop (ELF loading excluded, reported separately as init).

Workload, identical on both: an HC-SR04 stand-in answers every TRIG (D8 = PB0)
fall with an ECHO (D9 = PB1) pulse of --echo-us (1500 us) that starts
--echo-delay-us (460 us, the rig's HC-SR04 model default) after the fall; a
retrigger while an echo is in progress is ignored. Spike pulses of 50 us on D2
(PD2 = INT0) at --spike-hz (50 Hz), the first at 5 ms. Runs --seconds (10;
--quick 2) of simulated time, --repeat times (3; --quick 1) on simavr and at
least 21 times natively (about 1 ms each), the median wall time reported.
The UART bytes each sends are decoded with rtod_link.protocol.FrameDecoder;
the TOF frame counts (and the TRIG/echo and spike counts) show both did the
same work.

If libsimavr cannot be used (no headers / library / compiler), the `simavr`
command is run instead, clearly labelled: it can neither answer TRIG nor stop
at a cycle count, so it only gives a wall-clock-limited run without figures
per simulated second.

Finding the native module: the installed rtod_emu package (make setup); else
the source tree (emu/, host/) plus, if set, $RTOD_NATIVE_DIR = a directory
holding _romeo_ble*.so from a plain CMake build of CMakeLists.txt.
Prints figures; asserts nothing. Exit status 1 when a side could not run.
"""
from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parent))
from benchinfo import machine, machine_line  # noqa: E402  (tools/bench/benchinfo.py)

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HARNESS_SRC = ROOT / "tools" / "bench" / "simavr_romeo" / "harness.c"
ELF = ROOT / "firmware" / "build" / "romeo_ble" / "romeo_ble.elf"
BUILD_DIR = HARNESS_SRC.parent / "build"     # git-ignored (build/)

# pins (firmware/romeo_ble/config.h; read from it when rtod_emu is importable)
PIN_TRIG, PIN_ECHO, PIN_SPIKE, PIN_M2_DIR = 8, 9, 2, 7
NS_PER_S = 1_000_000_000
NATIVE_MIN_REPEAT = 21   # native runs at least (the median of these), but with --quick


# ------------------------------------------------------------------ helpers
def _import_rig():
    """(Board, FrameDecoder, MsgType, firmware_config) or raise ImportError."""
    try:
        import rtod_emu
    except ImportError:
        sys.path[:0] = [str(ROOT / "emu"), str(ROOT / "host")]
    import rtod_emu
    extra = os.environ.get("RTOD_NATIVE_DIR")
    if extra and extra not in rtod_emu.__path__:
        rtod_emu.__path__.append(extra)
    from rtod_emu import firmware_config
    from rtod_emu.board import Board
    from rtod_link.protocol import FrameDecoder, MsgType
    return Board, FrameDecoder, MsgType, firmware_config


def count_frames(data: bytes) -> dict:
    _, FrameDecoder, MsgType, _ = _import_rig()
    dec = FrameDecoder()
    msgs = dec.feed(bytes(data))
    tofs = [int.from_bytes(m.payload[:2], "little") for m in msgs if m.type == MsgType.TOF]
    return {"frames": len(msgs), "tof_frames": len(tofs),
            "tof_min_us": min(tofs) if tofs else None, "tof_max_us": max(tofs) if tofs else None,
            "bad_crc": dec.bad_crc, "bad_header": dec.bad_header, "skipped": dec.skipped}


# ------------------------------------------------------------------ native
def run_native(seconds: float, echo_us: float, echo_delay_us: float, spike_hz: float,
               spike_width_us: float, spike_phase_us: float) -> dict:
    Board, _, _, fwc = _import_rig()
    try:
        c = fwc.constants("romeo_ble")
        trig, echo, spike, m2dir = c["PIN_TRIG"], c["PIN_ECHO"], c["PIN_SPIKE"], c["PIN_M2_DIR"]
    except Exception:  # noqa: BLE001 - fall back to the documented wiring
        trig, echo, spike, m2dir = PIN_TRIG, PIN_ECHO, PIN_SPIKE, PIN_M2_DIR
    t_init = time.perf_counter()
    b = Board("romeo_ble", name="bench")
    init_s = time.perf_counter() - t_init

    end = int(round(seconds * NS_PER_S))
    echo_ns, delay_ns = int(round(echo_us * 1000)), int(round(echo_delay_us * 1000))
    period = int(round(NS_PER_S / spike_hz)) if spike_hz > 0 else 0
    width = int(round(spike_width_us * 1000))
    next_spike = int(round(spike_phase_us * 1000))
    chunk = 100_000_000          # spikes are queued 100 ms of virtual time ahead
    trig_level, busy_until, m2_level = 0, -1, 0
    trig_falls = echoes = ignored_busy = spikes = m2_dir_changes = 0
    uart = bytearray()

    t0 = time.perf_counter()
    b.set_watch(trig, True)
    now = b.now_ns
    while now < end:
        target = min(end, now + chunk)
        while period and next_spike < target:
            b.drive_pulse(spike, next_spike, width)
            spikes += 1
            next_spike += period
        while now < target:
            # one call: run to the target or the next TRIG edge, take the
            # pin events and the UART bytes (Board.step)
            now, stopped, events, tx = b.step(target, 0)
            uart += tx
            for t_ns, pin, kind, value in events:
                if kind != 0:                      # a PWM duty or a pin mode
                    continue
                if pin == m2dir:
                    if value != m2_level:
                        m2_level = value
                        m2_dir_changes += 1
                    continue
                if pin != trig or value == trig_level:
                    continue
                trig_level = value
                if trig_level:
                    continue
                trig_falls += 1
                if t_ns < busy_until:              # the module ignores a trigger while its echo is out
                    ignored_busy += 1
                    continue
                rise = t_ns + delay_ns
                b.drive_pulse(echo, rise, echo_ns)
                busy_until = rise + echo_ns
                echoes += 1
            if not stopped:
                break
    wall = time.perf_counter() - t0
    st = b.stats()
    n = {"trig_falls": trig_falls, "echoes": echoes, "ignored_busy": ignored_busy, "spikes": spikes,
         "m2_dir_changes": m2_dir_changes}
    return dict(n, sim_s=b.now_ns / NS_PER_S, wall_s=wall, init_s=init_s, uart=bytes(uart),
                core={k: st.get(k) for k in ("steps", "loops", "isr_calls", "late_edges", "watch_stops")})


# ------------------------------------------------------------------ simavr
def ensure_elf() -> tuple[Path | None, str]:
    note = ""
    if shutil.which("avr-gcc"):
        r = subprocess.run(["make", "-s", "-C", str(ROOT / "firmware"), "romeo_ble"],
                           capture_output=True, text=True)
        if r.returncode != 0:
            note = "make -C firmware romeo_ble failed: " + (r.stderr or r.stdout).strip()[-400:]
    else:
        note = "avr-gcc not found: using the existing ELF as is"
    return (ELF if ELF.is_file() else None), note


def build_harness() -> tuple[Path | None, str]:
    """Compile harness.c against libsimavr; (path, '') or (None, why not)."""
    cc = shutil.which("gcc") or shutil.which("cc")
    if not cc:
        return None, "no C compiler"
    flags = None
    if shutil.which("pkg-config"):
        r = subprocess.run(["pkg-config", "--cflags", "--libs", "simavr"], capture_output=True, text=True)
        if r.returncode == 0:
            flags = r.stdout.split()
    if flags is None:
        if not Path("/usr/include/simavr/sim_avr.h").is_file():
            return None, "simavr headers missing (apt-get install libsimavr-dev libelf-dev)"
        flags = ["-I/usr/include/simavr", "-lsimavr"]
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    exe = BUILD_DIR / "simavr_romeo_harness"
    if exe.is_file() and exe.stat().st_mtime >= HARNESS_SRC.stat().st_mtime:
        return exe, ""
    cmd = [cc, "-O2", "-Wall", str(HARNESS_SRC), "-o", str(exe)] + flags + ["-lelf"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        return None, f"harness build failed ({' '.join(cmd)}): {r.stderr.strip()[-600:]}"
    return exe, ""


def run_simavr(exe: Path, elf: Path, seconds: float, echo_us: float, echo_delay_us: float,
               spike_hz: float, spike_width_us: float, spike_phase_us: float) -> dict:
    cmd = [str(exe), str(elf), "--seconds", repr(seconds), "--echo-us", repr(echo_us),
           "--echo-delay-us", repr(echo_delay_us), "--spike-hz", repr(spike_hz),
           "--spike-width-us", repr(spike_width_us), "--spike-phase-us", repr(spike_phase_us)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"harness exited {r.returncode}: {r.stderr.strip()[-600:]}")
    d = json.loads(r.stdout.strip().splitlines()[-1])
    d["uart"] = bytes.fromhex(d.pop("uart_hex"))
    return d


def run_simavr_cli(elf: Path, seconds: float) -> dict:
    """Fallback: the simavr command, no stimulus, limited by wall time only."""
    cmd = ["simavr", "-m", "atmega328p", "-f", "16000000", str(elf)]
    t0 = time.perf_counter()
    try:
        subprocess.run(cmd, capture_output=True, timeout=seconds)
        how = "exited"
    except subprocess.TimeoutExpired:
        how = "stopped by the wall-clock timeout"
    return {"wall_s": time.perf_counter() - t0, "how": how, "cmd": " ".join(cmd)}


# ------------------------------------------------------------------ report
def summarize(runs: list[dict]) -> dict:
    walls = [r["wall_s"] for r in runs]
    last = runs[-1]
    wall = statistics.median(walls)
    sim = last["sim_s"]
    out = {k: v for k, v in last.items() if k != "uart"}
    out.update(count_frames(last["uart"]))
    out.update(wall_s=wall, wall_min_s=min(walls), wall_max_s=max(walls), repeats=len(runs),
               ms_per_sim_s=1000.0 * wall / sim, x_real_time=sim / wall, uart_bytes=len(last["uart"]))
    return out


def print_table(rows: list[tuple[str, dict | None, str]]) -> None:
    head = ("build", "sim s", "wall s", "wall ms per sim s", "x real time", "TOF frames")
    table = [head]
    for name, s, why in rows:
        if s is None:
            table.append((name, "-", "-", "-", "-", f"n/a ({why})"))
        else:
            table.append((name, f"{s['sim_s']:.3f}", f"{s['wall_s']:.4f}", f"{s['ms_per_sim_s']:.3f}",
                          f"{s['x_real_time']:.1f}", str(s["tof_frames"])))
    w = [max(len(r[i]) for r in table) for i in range(len(head))]
    for i, r in enumerate(table):
        print("  " + " | ".join(c.ljust(w[j]) if j == 0 else c.rjust(w[j]) for j, c in enumerate(r)))
        if i == 0:
            print("  " + "-+-".join("-" * x for x in w))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 simulated seconds, 1 repeat")
    ap.add_argument("--seconds", type=float, help="simulated seconds per run [10; quick 2]")
    ap.add_argument("--repeat", type=int, help="runs per build, the median wall time is reported [3; quick 1]")
    ap.add_argument("--echo-us", type=float, default=1500.0, help="ECHO HIGH time [1500]")
    ap.add_argument("--echo-delay-us", type=float, default=460.0, help="TRIG fall -> ECHO rise [460]")
    ap.add_argument("--spike-hz", type=float, default=50.0, help="spike pulses on D2 [50]")
    ap.add_argument("--spike-width-us", type=float, default=50.0, help="spike pulse width [50]")
    ap.add_argument("--only", choices=["native", "simavr"], help="run one side only")
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    a = ap.parse_args(argv)
    seconds = a.seconds or (2.0 if a.quick else 10.0)
    repeat = max(1, a.repeat or (1 if a.quick else 3))
    # the native side's run is about 1 ms of wall time: one preemption on a
    # shared machine doubles it, so its median is taken over more runs
    native_repeat = repeat if a.quick else max(repeat, NATIVE_MIN_REPEAT)
    wl = dict(echo_us=a.echo_us, echo_delay_us=a.echo_delay_us, spike_hz=a.spike_hz,
              spike_width_us=a.spike_width_us, spike_phase_us=5000.0)

    m = machine()
    print("bench_firmware: Romeo BLE firmware (production image), native build vs simavr")
    print(f"machine: {machine_line()}")
    print(f"workload: {seconds:g} simulated s; ECHO {a.echo_us:g} us starting {a.echo_delay_us:g} us after each "
          f"TRIG fall; {a.spike_width_us:g} us spike pulses on D2 at {a.spike_hz:g} Hz; "
          f"median wall time of {native_repeat} native and {repeat} simavr run(s)")

    rows: list[tuple[str, dict | None, str]] = []
    result = {"machine": m, "seconds": seconds, "repeat": repeat, "workload": wl}
    failed = False

    # native
    if a.only in (None, "native"):
        try:
            runs = [run_native(seconds, **wl) for _ in range(native_repeat)]
            s = summarize(runs)
            rows.append(("native (rig core, Python-driven)", s, ""))
            result["native"] = s
        except Exception as e:  # noqa: BLE001 - report and go on with simavr
            why = f"{type(e).__name__}: {e}"
            print(f"native: not available: {why}")
            rows.append(("native (rig core, Python-driven)", None, "not available"))
            result["native"] = {"error": why}
            failed = True

    # simavr
    if a.only in (None, "simavr"):
        elf, note = ensure_elf()
        if note:
            print(f"simavr: note: {note}")
        exe, why = build_harness() if elf else (None, "no ELF")
        label = "simavr 1.6 (libsimavr harness, AVR ELF)"
        if elf and exe:
            try:
                runs = [run_simavr(exe, elf, seconds, **wl) for _ in range(repeat)]
                s = summarize(runs)
                rows.append((label, s, ""))
                result["simavr"] = s
            except Exception as e:  # noqa: BLE001
                why = f"{type(e).__name__}: {e}"
                print(f"simavr: harness failed: {why}")
                rows.append((label, None, "harness failed"))
                result["simavr"] = {"error": why}
                failed = True
        else:
            print(f"simavr: the simavr library cannot be used: {why}")
            failed = True
            if elf and shutil.which("simavr"):
                c = run_simavr_cli(elf, seconds)
                print(f"simavr: FALLBACK `{c['cmd']}`: no pin stimulus (TRIG unanswered, no spikes), no cycle count; "
                      f"{c['how']} after {c['wall_s']:.2f} wall s -- no figure per simulated second possible")
                result["simavr_cli_fallback"] = c
            rows.append((label, None, why or "no ELF"))

    print()
    print_table(rows)
    print()
    for name, s, _ in rows:
        if s is None:
            continue
        extra = ""
        if "core" in s:
            extra = "; core " + ", ".join(f"{k} {v}" for k, v in s["core"].items())
        elif "cycles" in s:
            extra = f"; {s['cycles']} cycles, {s['cycles'] / s['wall_s'] / 1e6:.0f} M AVR cycles per wall s"
        print(f"  {name}: wall min/median/max {s['wall_min_s']:.3f}/{s['wall_s']:.3f}/{s['wall_max_s']:.3f} s, "
              f"init {s['init_s'] * 1000:.1f} ms; TRIG falls {s['trig_falls']}, echoes {s['echoes']}, "
              f"spikes {s['spikes']}, M2 DIR changes {s['m2_dir_changes']}; UART {s['uart_bytes']} B = {s['frames']} frames "
              f"({s['tof_frames']} TOF, ToF {s['tof_min_us']}..{s['tof_max_us']} us, bad CRC {s['bad_crc']})"
              f"{extra}")
    if result.get("native", {}).get("wall_s") and result.get("simavr", {}).get("wall_s"):
        ratio = result["simavr"]["wall_s"] / result["native"]["wall_s"]
        print(f"  simavr / native wall time: {ratio:.2f}")
        result["simavr_over_native"] = ratio
    if a.json:
        Path(a.json).write_text(json.dumps(result, indent=2, default=str))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
