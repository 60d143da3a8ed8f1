"""Board.step (emu/core/drive_calls.h): one native call per step of a Python
driving loop gives exactly what run_until + take_pin_events +
uart_take_tx_bytes give, on both cores; drive_pin / drive_pulse keep their
checks; the records are the Board's NamedTuples."""
from __future__ import annotations

import pytest

from rtod_emu.board import Board, PinEvent, Step
from rtod_link.protocol import FrameDecoder, MsgType

TRIG, ECHO, SPIKE = 8, 9, 2           # firmware/romeo_ble/config.h
END = 400_000_000                     # 0.4 s: begin(), TLM_HELLO, pings, spikes


def drive(b: Board, use_step: bool) -> tuple[list, bytes, list]:
    """An HC-SR04 stand-in and spikes, as bench_firmware.py drives them;
    returns (pin events, UART bytes, (now, stopped) per step)."""
    b.set_watch(TRIG, True)
    for t in range(5_000_000, END, 20_000_000):
        b.drive_pulse(SPIKE, t, 50_000)
    events, uart, steps = [], bytearray(), []
    now = b.now_ns
    while now < END:
        if use_step:
            now, stopped, evs, tx = b.step(END, 0)
            uart += tx
        else:
            stopped = b.run_until(END)
            now = b.now_ns
            evs = b.take_pin_events()
            uart += b.uart_take_tx_bytes(0)
        steps.append((now, stopped))
        for e in evs:
            events.append(e)
            if e.pin == TRIG and e.kind == 0 and e.value == 0:
                b.drive_pin(ECHO, e.t_ns + 460_000, 1)
                b.drive_pin(ECHO, e.t_ns + 1_960_000, 0)
    return events, bytes(uart), steps


@pytest.mark.parametrize("core", ["native", "simavr"])
def test_step_is_run_until_and_the_takes_in_one_call(core):
    if core == "simavr":
        pytest.importorskip("rtod_emu._simavr")
    one = drive(Board("romeo_ble", core=core), use_step=True)
    other = drive(Board("romeo_ble", core=core), use_step=False)
    assert one == other
    events, uart, steps = one
    assert sum(s for _, s in steps) >= 12 and steps[-1] == (END, False)   # stopped on TRIG edges (a ping per 60 ms)
    frames = FrameDecoder().feed(uart)
    assert [f.type for f in frames][:2] == [MsgType.TLM_HELLO, MsgType.TOF]
    assert all(type(e) is PinEvent for e in events)
    assert any(e.pin == TRIG and e.kind == 0 for e in events)


def test_step_records_and_defaults():
    b = Board("romeo_ble")
    s = b.step(1_000_000)                          # no port: no UART bytes taken
    assert type(s) is Step and s == (1_000_000, False, s.pin_events, b"")
    assert s.now_ns == b.now_ns and all(type(e) is PinEvent for e in s.pin_events)
    assert s.pin_events and s.pin_events[0] == tuple(s.pin_events[0])   # still a tuple
    assert b.step(500_000) == (1_000_000, False, [], b"")                # in the past: returns at once
    # a module used without the Board gives plain tuples, as before
    raw = Board("romeo_ble").module
    raw.set_result_types(None, None)
    r = raw.step(1_000_000)
    assert type(r) is tuple and all(type(e) is tuple for e in r[2])


@pytest.mark.parametrize("call, error", [
    (lambda b: b.drive_pin(99, 1, 1), "pin 99 out of range"),
    (lambda b: b.drive_pin(-1, 1, 1), "pin -1 out of range"),
    (lambda b: b.drive_pin(2, -1, 1), "negative time"),
    (lambda b: b.drive_pulse(2, 10, -20), "negative time"),
    (lambda b: b.step(-1), "negative time"),
    (lambda b: b.step(10, 1), "uart port 1 out of range"),
])
def test_bad_arguments_are_value_errors(call, error):
    with pytest.raises(ValueError, match=error):
        call(Board("romeo_ble"))


def test_times_as_int_makes_them_and_pins_must_be_integers():
    b = Board("romeo_ble")
    b.drive_pulse(SPIKE, 2_000_000.9, 50_000.0)     # int() of a float, as the wrapper did
    b.drive_pin(SPIKE, 3_000_000, True)
    with pytest.raises(TypeError):
        b.drive_pin(2.0, 1, 1)
    with pytest.raises(TypeError):
        b.module.step()
    b.run_until(4_000_000)
    st = b.stats()
    assert st["isr_calls"] == 2 and st["late_edges"] == 0   # the pulse's rise and the edge at 3 ms


def test_set_result_types_takes_namedtuples_only():
    m = Board("romeo_ble").module
    with pytest.raises(TypeError, match="NamedTuple"):
        m.set_result_types(dict, None)

    class Slotted(tuple):
        x = 1

    with pytest.raises(TypeError, match="NamedTuple"):
        m.set_result_types(Slotted, None)      # has a __dict__: not the tuple's layout
