"""The real-binary tier: the Romeo's AVR ELF on simavr (emu/simavr), and the
conformance of the native core against it (rtod_emu.conformance,
docs/fidelity.md).

The conformance tests run the full stimulus, as `rtod conformance` does
(26.5 s virtual, about 6 s for both cores), once per module: the quick one's
4 spike trains give too few samples for stable medians of the spike -> turn
and timeout latencies (a sample moves by a loop() pass).
"""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from rtod_emu import conformance
from rtod_emu.tolerances import TOLERANCES
from rtod_emu.board import Board, _load_copy
from rtod_link.protocol import FrameDecoder, MsgType

pytestmark = pytest.mark.avr

MS = 1_000_000


@pytest.fixture(scope="module", autouse=True)
def _toolchain():
    missing = [t for t in ("avr-gcc", "avr-nm", "avr-objdump", "make") if shutil.which(t) is None]
    if missing:
        pytest.skip(f"AVR toolchain missing ({', '.join(missing)}): tools/setup.sh installs it")


# ------------------------------------------------------------------ conformance
def test_tolerances_are_the_issues_figures():
    assert TOLERANCES == {
        "tof_diff_us_median": 2.0,
        "tof_diff_us_max_abs": 8.0,
        "spike_to_turn_diff_us_median": 5.0,
        "timeout_diff_us_median": 20.0,
        "echo_end_to_tx_diff_us_median": 10.0,
        "ping_period_diff_us_median": 2.0,
    }


@pytest.fixture(scope="module")
def conformance_logs():
    stim = conformance.stimulus("romeo_ble")
    avr = conformance.run_core("romeo_ble", "simavr", stim)
    nat = conformance.run_core("romeo_ble", "native", stim)
    return stim, nat, avr


def test_production_build_conforms_to_its_elf(conformance_logs):
    stim, nat, avr = conformance_logs
    rep = conformance.compare(nat, avr, stim)
    assert rep["frames_equal"], rep["first_mismatch"]
    assert rep["frames_native"] == rep["frames_avr"] > 50
    # the stimulus reached every measurement with enough samples
    assert rep["tof_frames_compared"] >= 15 and rep["echo_end_to_tx_samples"] >= 40
    assert len(rep["spike_to_turn_us_avr"]) >= 4 and len(rep["timeout_ms_avr"]) >= 4
    assert rep["pings_native"] == rep["pings_avr"] > 200
    for key, tol in TOLERANCES.items():
        assert rep[key] is not None and abs(rep[key]) <= tol, (key, rep[key], tol)
    assert rep["pass"] is True
    # the frame types the stimulus must produce on a production build
    assert {"TOF", "TLM_IDENT", "TLM_HELLO"} <= set(rep["frame_types"])


def test_the_three_sonar_build_conforms_to_its_elf():
    """romeo_multi (issue 27): the stimulus drives its three sensors and its
    side lines; the same tolerances as romeo_ble."""
    stim = conformance.stimulus("romeo_multi")
    assert stim.pings_per_value == 24 and stim.spike_sides[:4] == [0, 1, 2, 0]
    nat = conformance.run_core("romeo_multi", "native", stim)
    avr = conformance.run_core("romeo_multi", "simavr", stim)
    rep = conformance.compare(nat, avr, stim)
    assert rep["frames_equal"], rep["first_mismatch"]
    assert {"TOF_SONAR", "TLM_SONARS", "TLM_IDENT", "TLM_HELLO"} <= set(rep["frame_types"])
    assert "TOF" not in rep["frame_types"]
    assert rep["tof_frames_compared"] >= 50 and rep["pings_native"] == rep["pings_avr"] > 1000
    # every sonar was pinged in turn, each on its own TRIG pin
    trigs = [t for t, _ in conformance.sonar_pins("romeo_multi")]
    rises = [e[1] for e in nat.pin_events if e[1] in trigs and e[2] == 0 and e[3] == 1]
    assert rises[:6] == trigs + trigs
    # the right sonar's trains turned left (M1 DIR), the others right: both measured
    assert len(rep["spike_to_turn_us_avr"]) >= 12
    for key, tol in TOLERANCES.items():
        assert rep[key] is not None and abs(rep[key]) <= tol, (key, rep[key], tol)
    assert rep["pass"] is True


def test_an_uncalibrated_native_core_fails_the_tolerances(conformance_logs):
    """The round defaults the core had before calibration (no background
    ISRs, no timer0 phase, 3 us ISR entry) against the same AVR log."""
    stim, _, avr = conformance_logs
    before = {"timer0_isr": 0, "uart_rx_isr": 0, "uart_tx_isr": 0, "timer0_start": 0, "boot": 0,
              "pulse_in_offset": 0, "pulse_in_exit": 0, "isr_entry": 3000, "loop": 2000, "digital_write": 4000,
              "digital_write_lead": 0, "link_frame": 0, "link_crc_byte": 0, "sketch_spike": 0}
    nat = conformance.run_core("romeo_ble", "native", stim, costs=before)
    rep = conformance.compare(nat, avr, stim)
    assert rep["pass"] is False
    failed = {k for k, ok in rep["checks"].items() if not ok}
    # what the issue found: ToF read long by the ISR time pulseIn does not
    # count, the frame out ~55 us sooner, the turn ~20 us sooner, the
    # timeout off by timer0's boot phase
    assert {"tof_diff_us_median", "echo_end_to_tx_diff_us_median", "spike_to_turn_diff_us_median",
            "timeout_diff_us_median"} <= failed, rep["checks"]
    assert rep["tof_diff_us_median"] < -2 and rep["echo_end_to_tx_diff_us_median"] > 40
    assert rep["timeout_diff_us_median"] > 100


# --------------------------------------------------------------- both images
@pytest.mark.parametrize("image,build", [("romeo_ble", 0), ("romeo_ble_test", 1)])
def test_both_elfs_boot_and_say_hello(image, build):
    b = Board(image, core="simavr")
    assert b.core == "simavr" and Path(b.elf).name == f"{image}.elf"
    b.run_until(20 * MS)
    dec = FrameDecoder()
    msgs = [m for x in b.uart_take_tx(0) for m in dec.feed(bytes([x.byte]))]
    assert [(m.type, m.seq) for m in msgs] == [(MsgType.TLM_HELLO, 0)]
    assert msgs[0].payload[0] == build
    assert abs(b.uart_baud(0) - 38400) < 0.01 * 38400   # UBRR0 = 25 at 16 MHz: 38462 baud
    st = b.stats()
    assert st["crashed"] == 0 and st["cycles"] >= 20 * 16_000


# ------------------------------------------------------------ broken images
def _patched_elf(tmp_path: Path, symbol: str, opcode: int) -> Path:
    """The production ELF with one instruction word at `symbol` replaced."""
    b = Board("romeo_ble", core="simavr")
    src = Path(b.elf)
    nm = subprocess.run(["avr-nm", "-C", str(src)], check=True, capture_output=True, text=True).stdout
    addr = next(int(line.split()[0], 16) for line in nm.splitlines()
                if line.split()[-1] == symbol and line.split()[1] in "tT")
    hdr = subprocess.run(["avr-objdump", "-h", str(src)], check=True, capture_output=True, text=True).stdout
    m = re.search(r"^\s*\d+\s+\.text\s+([0-9a-f]+)\s+([0-9a-f]+)\s+[0-9a-f]+\s+([0-9a-f]+)", hdr, re.M)
    size, vma, off = (int(g, 16) for g in m.groups())
    assert vma <= addr < vma + size
    data = bytearray(src.read_bytes())
    data[off + addr - vma: off + addr - vma + 2] = opcode.to_bytes(2, "little")
    out = tmp_path / "romeo_ble_broken.elf"
    out.write_bytes(bytes(data))
    return out


def test_an_unknown_opcode_names_the_image_and_the_cycle(tmp_path):
    elf = _patched_elf(tmp_path, "main", 0x0001)   # 0000 0000 0000 0001: no AVR instruction
    m = _load_copy("simavr")
    m.load(str(elf), "romeo_ble_broken")
    with pytest.raises(RuntimeError) as e:
        m.run_until(100 * MS)
    msg = str(e.value)
    assert re.search(r"firmware image romeo_ble_broken crashed on simavr at cycle \d+ ", msg), msg
    assert "Invalid Opcode" in msg and str(elf) in msg
    cycle = int(re.search(r"at cycle (\d+)", msg).group(1))
    assert 0 < cycle < 16_000   # at main's first instruction, after the C runtime; not at the run's end
    # it stays stopped: the next call says the same, at once
    with pytest.raises(RuntimeError, match="crashed on simavr at cycle"):
        m.run_until(200 * MS)
    assert m.stats()["crashed"] == 1


def test_a_crash_inside_the_closed_loop_stops_the_run_with_that_error(tmp_path, monkeypatch):
    """The ELF breaks in loop() (serviceSpikes replaced by an unknown
    opcode): a scenario run ends with the error, it does not hang."""
    from rtod_emu import simavr
    from rtod_tools.cosim import LockstepRig
    from rtod_emu.scenario import Scenario

    elf = _patched_elf(tmp_path, "serviceSpikes()", 0x95B8)   # a reserved opcode
    real = simavr.ensure_elf
    monkeypatch.setattr(simavr, "ensure_elf", lambda image: (elf, real(image)[1]))
    scn = Scenario.load("e3_appear").with_overrides(duration_s=1.0, romeo_core="simavr")
    rig = LockstepRig(scn, trace=False)
    with pytest.raises(RuntimeError, match=r"firmware image romeo_ble crashed on simavr at cycle \d+") as e:
        rig.run()
    assert "Invalid Opcode" in str(e.value) and str(elf) in str(e.value)
