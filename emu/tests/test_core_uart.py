"""HardwareSerial of the native core: byte timing, TX blocking, RX overflow,
Print formatting (through the core_probe sketch)."""

import pytest

from rtod_emu.board import KIND_LEVEL

MS = 1_000_000
M_ECHO, M_UART_TX, M_RX_OVERFLOW, M_SERIAL2, M_PRINT = 1, 10, 11, 15, 16
LED = 13




def byte_ns(baud, bits=10):
    return (bits * 1_000_000_000 + baud // 2) // baud


@pytest.mark.parametrize("image", ["core_probe", "core_probe32"])
def test_echo_byte_timing_is_ten_bit_times(probe, image):
    b = probe(M_ECHO, image)
    bt = byte_ns(115200)
    assert bt == 86_806
    b.uart_inject(0, [(1 * MS, ord("a")), (1 * MS + bt, ord("b"))])
    b.run_until(2 * MS)
    tx = b.uart_take_tx(0)
    # 'a' is read at 1 ms and goes straight onto the idle line; 'b' arrives
    # mid loop-iteration (1.086806 ms), is read when it ends (1.087 ms)
    assert tx == [(1 * MS + bt, ord("a")), (1_087_000 + bt, ord("b"))]
    info = b.uart_info(0)
    assert info["baud"] == 115200 and info["rx_bytes"] == 2 and info["tx_bytes"] == 2


def test_tx_buffer_blocks_write_and_flush_waits_for_last_stop_bit(probe):
    # setup(): Serial.write('x') before begin; begin(9600); write 100 bytes;
    # LED HIGH; flush(); LED LOW
    b = probe(M_UART_TX)
    bt = byte_ns(9600)
    assert bt == 1_041_667
    b.run_until(200 * MS)
    tx = b.uart_take_tx(0)
    assert [x.byte for x in tx] == list(range(100))
    assert [x.t_ns for x in tx] == [(k + 1) * bt for k in range(100)]
    lv = [(e.t_ns, e.value) for e in b.take_pin_events() if e.pin == LED and e.kind == KIND_LEVEL]
    # byte 0 goes onto the line, bytes 1..64 fill the buffer (63 ring + UDR);
    # byte k >= 65 waits until byte k-64 starts: the last write returns when
    # byte 35 starts
    assert lv == [(35 * bt, 1), (100 * bt, 0)]
    info = b.uart_info(0)
    assert info["tx_dropped"] == 1  # the write before begin()
    assert info["tx_blocked"] == 35
    assert info["tx_buffer"] == 64 and info["rx_buffer"] == 64


def test_uart_take_tx_until(probe):
    b = probe(M_UART_TX)
    bt = byte_ns(9600)
    b.run_until(10 * MS)
    first = b.uart_take_tx(0, until_ns=10 * MS)
    assert [x.t_ns for x in first] == [(k + 1) * bt for k in range(9)]
    rest = b.uart_take_tx(0)
    # committed bytes that end after now_ns(): at 10 ms the sketch is blocked
    # in write() (byte 9 is on the line, 10..73 fill the buffer)
    assert [x.byte for x in rest] == list(range(9, 74))


@pytest.mark.parametrize("image,stored", [("core_probe", 63), ("core_probe32", 256)])
def test_rx_overflow_is_counted(probe, image, stored):
    # setup(): begin(38400); delay(1000); count available bytes; println(count)
    b = probe(M_RX_OVERFLOW, image)
    bt = byte_ns(38400)
    b.uart_inject_bytes(0, 10 * MS, bytes(range(256)) + bytes(44), bt)
    b.run_until(1_100 * MS)
    assert b.uart_take_tx_bytes(0) == f"{stored}\r\n".encode()
    info = b.uart_info(0)
    assert info["rx_bytes"] == stored
    assert info["rx_overflows"] == 300 - stored


def test_rx_before_begin_is_dropped(probe):
    b = probe(M_RX_OVERFLOW)
    b.uart_inject(0, [(0, 0x55)])  # begin() is called at t=0, after this byte
    b.set_costs(analog_read=1000)
    b.run_until(1_100 * MS)
    assert b.uart_info(0)["rx_dropped_closed"] == 1
    assert b.uart_take_tx_bytes(0) == b"0\r\n"


def test_print_formatting_romeo(probe):
    b = probe(M_PRINT)
    b.run_until(100 * MS)
    assert b.uart_take_tx_bytes(0) == b"FFFFFFFF 12345 -42 101 4000000000 c flash BEEF 1.50 19\r\n"


def test_print_formatting_and_printf_huzzah32(probe):
    b = probe(M_PRINT, "core_probe32")
    b.run_until(100 * MS)
    assert b.uart_take_tx_bytes(0) == (
        b"FFFFFFFF 12345 -42 101 4000000000 c flash BEEF 1.50 19\r\np7-x\r\n192.168.4.1\r\n"
    )


def test_huzzah32_serial2_is_its_own_port(probe):
    b = probe(M_SERIAL2, "core_probe32")
    bt = byte_ns(38400)
    b.uart_inject(2, [(1 * MS, 0xA5), (1 * MS + bt, 0x01)])
    b.uart_inject(1, [(1 * MS, 0x11)])  # Serial1 never begun: dropped
    b.run_until(5 * MS)
    assert b.uart_take_tx_bytes(2) == b"\xa5\x01"
    assert b.uart_take_tx_bytes(0) == b"A501"
    assert b.uart_info(1)["rx_dropped_closed"] == 1
    assert b.uart_info(2)["baud"] == 38400 and b.uart_info(2)["rx_buffer"] == 256
    assert b.uart_info(2)["tx_buffer"] == 128
