"""Virtual time, pins, pulseIn and interrupts of the native Arduino core,
through the core_probe sketch (emu/tests/sketches/core_probe).

All numbers are exact virtual nanoseconds. "Quiet" costs (every Arduino call
free, one loop() iteration = 1 us) make the arithmetic readable; tests that
need a cost set it explicitly.
"""

import pytest

from rtod_emu.board import KIND_LEVEL, KIND_MODE, PinEvent

MS = 1_000_000
US = 1_000

# core_probe modes (see core_probe.ino)
M_BLINK, M_ECHO, M_IRQ_RISING, M_IRQ_FALLING, M_IRQ_CHANGE, M_IRQ_IN_DELAY = 0, 1, 2, 3, 4, 5
M_PULSEIN, M_NOINT, M_BUSY_MILLIS, M_POLL_MILLIS, M_ISR_CRASH, M_MIRROR, M_TIMESTAMPS = 6, 7, 8, 9, 12, 17, 18

LED, MARK, IRQ, PULSE, IN = 13, 12, 2, 9, 4




def levels(events, pin):
    return [(e.t_ns, e.value) for e in events if e.pin == pin and e.kind == KIND_LEVEL]


def text(b, port=0):
    return b.uart_take_tx_bytes(port).decode()


# --------------------------------------------------------------- clock / delay
# round costs and the ROMEO timing model's background ISRs and boot time off
# (timing.cpp; tested on their own and by `rtod conformance`), so that the
# timestamps below are plain sums
BLINK_COSTS = {"digital_write": 4_000, "digital_write_lead": 0, "pin_mode": 4_000, "loop": 2_000, "boot": 0,
               "timer0_start": 0, "timer0_isr": 0, "uart_rx_isr": 0, "uart_tx_isr": 0}


def test_blink_given_costs_exact_timestamps(probe):
    b = probe(M_BLINK, quiet=False, **BLINK_COSTS)
    c = b.get_costs()
    assert c["analog_read"] == 112_000 and c["digital_write"] == 4_000 and c["loop"] == 2_000
    assert b.now_ns == 0
    assert b.run_until(1_000 * MS) is False
    assert b.now_ns == 1_000 * MS  # run_until stops exactly at the horizon
    ev = b.take_pin_events()
    # setup: analogRead (112 us) then pinMode(13, OUTPUT), logged at the call instant
    assert ev[0] == PinEvent(112_000, LED, KIND_MODE, 1)
    # loop: HIGH, 4 us, delay(100) (measured from the call), LOW, 4 us, delay(100), loop 2 us
    assert levels(ev, LED)[:5] == [
        (116_000, 1),
        (100_120_000, 0),
        (200_126_000, 1),
        (300_130_000, 0),
        (400_136_000, 1),
    ]
    assert b.take_pin_events() == []  # taken
    assert b.stats()["loops"] == 4  # loop() returns and is called again


def test_run_until_past_and_present_is_noop(probe):
    b = probe(M_BLINK)
    assert b.run_until(5 * MS) is False
    assert b.run_until(5 * MS) is False
    assert b.run_until(1 * MS) is False
    assert b.now_ns == 5 * MS


def test_watch_returns_early_at_the_change_instant(probe):
    b = probe(M_BLINK)
    b.set_watch(LED)
    assert b.run_until(10_000 * MS) is True
    assert b.now_ns == 0  # quiet costs: the first HIGH is at t=0
    assert b.run_until(10_000 * MS) is True
    assert b.now_ns == 100 * MS
    assert levels(b.take_pin_events(), LED) == [(0, 1), (100 * MS, 0)]
    b.set_watch(LED, False)
    assert b.run_until(1_000 * MS) is False
    assert b.now_ns == 1_000 * MS
    assert b.stats()["watch_stops"] == 2


def test_busy_wait_on_millis_advances_by_call_costs(probe):
    # loop(): t0 = millis(); while (millis() - t0 < 100) {}; toggle LED
    b = probe(M_BUSY_MILLIS, quiet=False)
    b.set_costs({k: 0 for k in b.get_costs()})
    b.set_costs(millis=1000, loop=1000)
    b.run_until(1_000 * MS)
    lv = levels(b.take_pin_events(), LED)
    # AVR millis() ticks every 1.024 ms and skips a value each 1000/24 ticks:
    # millis() reaches 100 at the first 1.024 ms tick with floor(n*1024/1000) >= 100,
    # n = 98 -> 100.352 ms; the poll (one every 1 us) that sees it starts at
    # 100.352 ms and costs 1 us, then the LED is written.
    assert lv[0] == (100_353_000, 1)
    api = b.stats()["api_calls"]
    assert api > 100_000  # ~1 us per poll


@pytest.mark.parametrize(
    "image,t_ns,expect",
    [
        ("core_probe", 3_001_000, (2, 3000)),  # AVR: millis from 1.024 ms timer0 ticks, micros 4 us steps
        ("core_probe", 1_023_999_000, (1022, 1_023_996)),
        ("core_probe", 1_024_000_000, (1024, 1_024_000)),
        ("core_probe32", 3_001_000, (3, 3001)),  # ESP32: esp_timer, 1 us
        ("core_probe32", 1_023_999_000, (1023, 1_023_999)),
    ],
)
def test_millis_micros_resolution(probe, image, t_ns, expect):
    b = probe(M_TIMESTAMPS, image)
    b.uart_inject(0, [(t_ns, ord("x"))])
    b.run_until(t_ns + 5 * MS)
    assert text(b) == f"{expect[0]} {expect[1]}\r\n"


def test_digital_read_sees_latest_applied_edge(probe):
    b = probe(M_MIRROR)
    b.drive_pin(IN, 1 * MS, 1)
    b.drive_pin(IN, 2 * MS + 500, 0)
    b.run_until(3 * MS)
    # loop polls every 1 us; an edge is applied at its instant, mid-iteration
    assert levels(b.take_pin_events(), LED) == [(1 * MS, 1), (2 * MS + 1000, 0)]
    assert b.pin_state(IN).in_level == 0


def test_late_edge_is_applied_now_and_counted(probe):
    b = probe(M_MIRROR)
    b.run_until(10 * MS)
    b.drive_pin(IN, 5 * MS, 1)  # in the board's past
    b.run_until(11 * MS)
    # the board stopped at 10 ms inside a loop() iteration; the edge is applied
    # at 10 ms, the next digitalRead comes when that iteration ends
    assert levels(b.take_pin_events(), LED) == [(10 * MS + 1000, 1)]
    assert b.stats()["late_edges"] == 1


# --------------------------------------------------------------- pulseIn
def test_pulsein_width_timeout_and_pulse_in_progress(probe):
    # loop(): w = pulseIn(9, HIGH, 20000); toggle LED; Serial.println(w)
    b = probe(M_PULSEIN)
    b.drive_pulse(PULSE, 1 * MS, 500 * US)  # measured: 500 us
    b.drive_pulse(PULSE, 21 * MS, 1 * MS)  # starts inside call 2, ends after its deadline
    b.drive_pulse(PULSE, 23 * MS, 300 * US)  # call 3 starts while HIGH: waits for the end first
    b.run_until(50 * MS)
    assert text(b) == "500\r\n0\r\n300\r\n0\r\n"
    assert levels(b.take_pin_events(), LED) == [
        (1_500_000, 1),  # call 1 (from t=0) returns at the falling edge
        (21_501_000, 0),  # call 2 starts at 1.501 ms: timeout covers the whole call -> 0
        (23_300_000, 1),  # call 3 from 21.502 ms
        (43_301_000, 0),  # call 4 from 23.301 ms: nothing -> 0 after 20 ms
    ]


@pytest.mark.parametrize("image,width", [("core_probe", 493), ("core_probe32", 500)])
def test_isr_runs_inside_pulsein_at_the_edge_instant(probe, image, width):
    b = probe(M_PULSEIN, image, isr_entry=3000, digital_write=4000)
    b.drive_pulse(PULSE, 1 * MS, 500 * US)
    b.drive_pin(IRQ, 1_200_000, 1)  # CHANGE interrupt while pulseIn measures
    b.run_until(1_600_000)
    ev = b.take_pin_events()
    assert levels(ev, MARK) == [(1_203_000, 1)]  # edge + 3 us entry; ISR digitalWrite takes 4 us
    assert levels(ev, LED) == [(1_500_000, 1)]
    # AVR pulseIn counts loop iterations, so the 7 us spent in the ISR are not
    # counted; the ESP32 one measures with the cycle counter
    assert text(b) == f"{width}\r\n"
    assert b.stats()["isr_calls"] == 1


# --------------------------------------------------------------- interrupts
@pytest.mark.parametrize(
    "mode,marks",
    [
        (M_IRQ_RISING, [1, 3]),
        (M_IRQ_FALLING, [2, 4]),
        (M_IRQ_CHANGE, [1, 2, 3, 4]),
    ],
)
@pytest.mark.parametrize("image", ["core_probe", "core_probe32"])
def test_attach_interrupt_modes_fire_at_edge_instant(probe, image, mode, marks):
    b = probe(mode, image, isr_entry=3000)
    for i, t in enumerate([1, 2, 3, 4]):
        b.drive_pin(IRQ, t * MS, 1 if i % 2 == 0 else 0)
    b.uart_inject(0, [(5 * MS, ord("?"))])
    b.run_until(6 * MS)
    got = [t for t, _ in levels(b.take_pin_events(), MARK)]
    assert got == [m * MS + 3000 for m in marks]
    assert text(b) == f"n={len(marks)}\r\n"


def test_isr_fires_while_sketch_sits_in_delay(probe):
    # loop(): delay(1000); toggle LED
    b = probe(M_IRQ_IN_DELAY, isr_entry=3000, digital_write=4000)
    b.drive_pin(IRQ, 500 * MS, 1)
    b.run_until(1_100 * MS)
    ev = b.take_pin_events()
    assert levels(ev, MARK) == [(500_003_000, 1)]
    assert levels(ev, LED) == [(1_000 * MS, 1)]  # delay() ends on time despite the ISR


def test_nointerrupts_defers_and_merges_edges(probe):
    # loop(): noInterrupts(); LED HIGH; delayMicroseconds(1000); LED LOW; interrupts(); delay(10)
    b = probe(M_NOINT, isr_entry=3000)
    b.drive_pin(IRQ, 300 * US, 1)
    b.drive_pin(IRQ, 400 * US, 0)
    b.drive_pin(IRQ, 500 * US, 1)  # two rising edges while masked: one flag, one ISR
    b.drive_pin(IRQ, 5 * MS, 0)
    b.drive_pin(IRQ, 5 * MS + 100, 1)  # enabled (inside delay): immediate
    b.run_until(12 * MS)
    ev = b.take_pin_events()
    assert levels(ev, LED)[:2] == [(0, 1), (1 * MS, 0)]
    assert levels(ev, MARK) == [(1 * MS + 3000, 1), (5 * MS + 100 + 3000, 0)]
    s = b.stats()
    assert s["isr_calls"] == 2 and s["isr_deferred"] == 2 and s["isr_merged"] == 1


def test_firmware_error_in_isr_raises_python_exception(probe):
    b = probe(M_ISR_CRASH)
    b.drive_pin(IRQ, 1 * MS, 1)
    with pytest.raises(RuntimeError, match=r"^firmware image core_probe \(ROMEO, native core\) crashed at "
                       r"t=0\.001\d+ s \(virtual\): .*delay\(\) called inside an ISR"):
        b.run_until(2 * MS)
    with pytest.raises(RuntimeError, match="crashed at t=0.001"):   # and it stays crashed
        b.run_until(3 * MS)
    assert b.stats()["crashed"] is True
