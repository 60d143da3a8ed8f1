"""The Arduino libraries of the native core (emu/core/libraries): EEPROM,
Wire, SPI, SoftwareSerial, Servo and tone on the ROMEO, through one sketch
(emu/tests/sketches/libraries) and the board-side models behind them
(rtod_emu.board.Board eeprom_*/i2c_*/spi_*; the SoftwareSerial pins through
the UART codecs of rtod_emu.models.uart)."""
from __future__ import annotations

import struct
from pathlib import Path

import pytest

from rtod_emu.board import KIND_LEVEL, Board
from rtod_emu.models.uart import UartChannel, frame_edges, pin_frames
from rtod_emu.sketch import build_sketch

SKETCH = Path(__file__).resolve().parent / "sketches" / "libraries"
MS = 1_000_000
SOFT_RX, SOFT_TX, SERVO_PIN, TONE_PIN = 10, 11, 9, 8
KIND_TONE, KIND_SERVO = 3, 4


@pytest.fixture(scope="module")
def image() -> str:
    return build_sketch(SKETCH, "romeo")["image"]


def _board(image: str, eeprom: bytes = b"") -> Board:
    b = Board(image)
    if eeprom:
        b.eeprom_set(eeprom)
    regs = bytearray(128)
    regs[0x75], regs[0x76], regs[0x6B] = 0x71, 0x42, 0x40   # WHO_AM_I, the next one, PWR_MGMT_1
    b.i2c_attach(0x68, bytes(regs))
    b.spi_queue_miso(b"\xef")
    return b


def _lines(b: Board) -> dict[str, str]:
    out = b.uart_take_tx_bytes(0).decode()
    return dict(ln.split("=", 1) for ln in out.splitlines() if "=" in ln)


def test_eeprom_wire_spi(image):
    b = _board(image, eeprom=b"\x05\xff\xff\xff" + struct.pack("<f", 1.25))
    b.run_until(200 * MS)
    r = _lines(b)
    # EEPROM: the counter read and incremented, the float read then put
    assert r["boots"] == "5" and r["stored"] == "1.25"
    cells = b.eeprom_get()
    assert len(cells) == 1024 and cells[0] == 6 and struct.unpack("<f", cells[4:8])[0] == 2.5
    assert cells[8:] == b"\xff" * 1016
    # Wire: pointer set by the write, two registers read, a register written,
    # NACK (2) from an empty address
    assert r["i2c"] == "0,2,71,42,0,2"
    assert b.i2c_regs(0x68)[0x6B] == 0
    info = b.i2c_info()
    assert info["nacks"] == 1 and info["devices"][0x68]["reads"] == 1
    # SPI: the queued answer, then MISO = MOSI (transfer16 MSB first)
    assert r["spi"] == "EF,5A,1234"
    assert b.spi_take_mosi() == b"\x9f\x5a\x12\x34"


def test_eeprom_survives_a_reboot(image):
    first = _board(image)
    first.run_until(50 * MS)
    assert _lines(first)["boots"] == "0"   # erased cells
    second = _board(image, eeprom=first.eeprom_get())
    second.run_until(50 * MS)
    r = _lines(second)
    assert r["boots"] == "1" and r["stored"] == "2.50"


def test_servo_and_tone_are_pin_events(image):
    b = _board(image)
    b.run_until(300 * MS)
    ev = b.take_pin_events()
    servo = [e.value for e in ev if e.pin == SERVO_PIN and e.kind == KIND_SERVO]
    assert servo == [1500, 1472]   # attach: 1500 us; write(90) = map(90, 0, 180, 544, 2400)
    tone = [(e.t_ns, e.value) for e in ev if e.pin == TONE_PIN and e.kind == KIND_TONE]
    assert [v for _, v in tone] == [440, 0]
    assert tone[1][0] - tone[0][0] == 100 * MS   # the duration ends it by itself


def test_software_serial_tx_is_bit_timed(image):
    b = _board(image)
    b.run_until(300 * MS)
    tx = [(e.t_ns, e.value) for e in b.take_pin_events() if e.pin == SOFT_TX and e.kind == KIND_LEVEL]
    frames = pin_frames(tx, 9600)
    assert bytes(f[1] for f in frames) == b"hi"
    assert not any(f[2] for f in frames)
    bit = 104_167
    assert tx[0][1] == 1 and tx[1][1] == 0   # idle HIGH from begin(), then the start bit
    # a frame: start bit ... end of stop bit = 10 bit times
    assert abs((frames[0][0] - tx[1][0]) - 10 * bit) < 10


def test_software_serial_rx_through_the_uart_channel(image):
    b = _board(image)
    b.run_until(300 * MS)
    b.uart_take_tx_bytes(0)
    bit = 104_167
    t0 = b.now_ns + MS
    sent = [(t0 + (i + 1) * 10 * bit, c) for i, c in enumerate(b"ok!")]
    carried = UartChannel("pc->soft").carry(sent, 9600, 9600)
    for t, level in frame_edges(carried, 9600):
        b.drive_pin(SOFT_RX, t, level)
    b.run_until(t0 + 100 * MS)
    assert b.uart_take_tx_bytes(0) == b"ok!"   # loop() echoes SoftwareSerial to Serial


def test_frame_codec_round_trip():
    items = [(2_000_000, 0x55), (4_000_000, 0x00), (4_000_000 + 10 * 104_167, 0xFF)]
    edges = frame_edges(items, 9600)
    assert [(t, b) for t, b, _ in pin_frames(edges, 9600)] == items
    inv = frame_edges(items, 9600, inverse=True)
    assert [b for _, b, _ in pin_frames(inv, 9600, inverse=True)] == [0x55, 0x00, 0xFF]
    with pytest.raises(ValueError):
        frame_edges([(2_000_000, 1), (2_500_000, 2)], 9600)   # overlapping frames
