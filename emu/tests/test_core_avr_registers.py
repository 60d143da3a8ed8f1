"""The ATmega328P's registers as code on the chip sees them (ROMEO,
emu/core/avr_regs.cpp): timer1 in CTC mode interrupts at the programmed
rate in virtual time, GPIO and INT0 through their registers, SREG's I bit,
unmodelled registers read their values after init()
(emu/tests/sketches/timer1_ctc)."""
from __future__ import annotations

from pathlib import Path

import pytest

from rtod_emu.board import Board
from rtod_emu.sketch import build_sketch

SKETCH = Path(__file__).resolve().parent / "sketches" / "timer1_ctc"
S = 1_000_000_000


@pytest.fixture(scope="module")
def image() -> str:
    return build_sketch(SKETCH, "romeo")["image"]


@pytest.mark.parametrize("fast_forward", [1, 0])
def test_timer1_ctc_interrupts_at_1_khz(image, fast_forward):
    b = Board(image)
    b.set_config({"fast_forward": fast_forward})
    b.run_until(5 * S)
    # the ISR toggles D13 (PINB = _BV(PB5)): one level event per interrupt
    toggles = [e for e in b.take_pin_events() if e.pin == 13 and e.kind == 0]
    assert abs(len(toggles) - 5000) <= 1
    # 1 ms apart (2000 ticks of clk/8) on average exactly; each one late by
    # the ISR latency when it came while interrupts were masked (timer0's
    # ISR, the sketch's cli() around its read)
    gaps = [toggles[i + 1].t_ns - toggles[i].t_ns for i in range(len(toggles) - 1)]
    assert max(abs(g - 1_000_000) for g in gaps) < 20_000
    assert sum(gaps) / len(gaps) == pytest.approx(1_000_000, abs=5)
    out = b.uart_take_tx_bytes(0).decode()
    assert out.startswith("DDRB=20 PIND2=1 TCCR2B=4 UCSR0A=20\r\n")
    assert "ticks=4000 int0=0\r\n" in out


def test_int0_through_eicra_eimsk(image):
    b = Board(image)
    for i in range(3):   # three falling edges on D2 (INT0, falling: ISC01)
        b.drive_pin(2, int(1.2 * S) + i * 10_000_000, 0)
        b.drive_pin(2, int(1.2 * S) + i * 10_000_000 + 5_000_000, 1)
    b.run_until(int(2.5 * S))
    out = b.uart_take_tx_bytes(0).decode()
    assert "ticks=1000 int0=0\r\n" in out and "ticks=2000 int0=3\r\n" in out
