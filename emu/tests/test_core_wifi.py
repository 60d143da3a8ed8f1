"""WiFi / WiFiUDP of the native core (HUZZAH32 probe), board independence,
fresh copies per Board."""

import pytest

from rtod_emu.board import (
    WL_CONNECTED,
    WL_CONNECTION_LOST,
    WL_DISCONNECTED,
    WL_NO_SSID_AVAIL,
    Board,
    Datagram,
)

MS = 1_000_000
M_IRQ_RISING, M_UDP_AP, M_WIFI_STA, M_BLINK = 2, 13, 14, 0


PROBE_IMAGE = "core_probe32"  # default image of the probe fixture (conftest.py)


def test_udp_ap_in_and_out(probe):
    # setup(): WiFi.mode(AP); softAP("robot_control", "12345678"); udp.begin(8888)
    # loop(): reply to each datagram with its payload reversed; every 100 ms a
    # "tick" to 192.168.4.2:8889; print endPacket() results
    b = probe(M_UDP_AP)
    b.run_until(150 * MS)  # link down: no station associated yet
    info = b.wifi_info()
    assert info["mode"] == "ap" and info["ssid"] == "robot_control" and info["ip"] == "192.168.4.1"
    assert info["stations"] == 0
    assert b.udp_take_tx() == []
    assert b.uart_take_tx_bytes(0) == b"t0\r\n"  # endPacket() == 0: dropped
    assert b.wifi_info()["udp_tx_dropped"] == 1

    b.wifi_set_link(True)
    b.udp_inject(170 * MS, "192.168.4.2", 40000, 8888, b"hello")
    b.udp_inject(180 * MS, "192.168.4.2", 40000, 7777, b"nobody")
    b.run_until(250 * MS)
    assert b.udp_take_tx() == [
        Datagram(170 * MS, 8888, "192.168.4.2", 40000, b"olleh"),
        Datagram(200 * MS, 8888, "192.168.4.2", 8889, b"tick"),
    ]
    assert b.uart_take_tx_bytes(0) == b"r1\r\nt1\r\n"
    info = b.wifi_info()
    assert info["stations"] == 1 and info["udp_rx"] == 1 and info["udp_rx_no_socket"] == 1

    b.wifi_set_link(False)
    b.udp_inject(260 * MS, "192.168.4.2", 40000, 8888, b"lost")
    b.run_until(350 * MS)
    assert b.udp_take_tx() == []
    assert b.uart_take_tx_bytes(0) == b"t0\r\n"
    assert b.wifi_info()["udp_rx_link_down"] == 1


def test_udp_rx_queue_limit(probe):
    b = probe(M_UDP_AP, loop=1000, delay=0)
    b.set_config(udp_rx_queue=2)
    b.wifi_set_link(True)
    for i in range(4):  # all at one instant: the socket holds two
        b.udp_inject(50 * MS, "192.168.4.2", 40000, 8888, bytes([i]))
    b.run_until(60 * MS)
    assert [d.payload for d in b.udp_take_tx()] == [b"\x00", b"\x01"]
    assert b.wifi_info()["udp_rx_overflows"] == 2


def test_wifi_sta_status_and_ip(probe):
    b = probe(M_WIFI_STA)
    b.run_until(50 * MS)
    assert b.uart_take_tx_bytes(0) == b"s6 0.0.0.0\r\n"  # WL_DISCONNECTED
    b.wifi_set_link(True)  # default station IP
    b.run_until(100 * MS)
    assert b.uart_take_tx_bytes(0) == b"s3 192.168.1.50\r\n"
    assert b.wifi_info()["status"] == WL_CONNECTED
    b.wifi_set_link(False)
    b.run_until(150 * MS)
    assert b.uart_take_tx_bytes(0) == b"s5 0.0.0.0\r\n"  # WL_CONNECTION_LOST
    b.wifi_set_link(True, ip="10.0.0.7")  # auto-reconnect (the ESP32 default)
    b.run_until(200 * MS)
    assert b.uart_take_tx_bytes(0) == b"s3 10.0.0.7\r\n"
    b.wifi_set_link(False, status=WL_NO_SSID_AVAIL)
    b.run_until(250 * MS)
    assert b.uart_take_tx_bytes(0) == b"s1 0.0.0.0\r\n"
    info = b.wifi_info()
    assert info["begin_calls"] == 1 and info["sta_ssid"] == "lab" and info["mode"] == "sta"
    assert WL_DISCONNECTED == 6 and WL_CONNECTION_LOST == 5


def test_romeo_has_no_wifi(probe):
    b = probe(M_BLINK, "core_probe")
    with pytest.raises(RuntimeError, match="no WiFi"):
        b.udp_inject(0, "1.2.3.4", 1, 2, b"")


def test_two_boards_of_one_image_are_independent(probe):
    a = probe(M_IRQ_RISING, "core_probe", isr_entry=3000)
    b = probe(M_IRQ_RISING, "core_probe", isr_entry=5000)
    assert a.module is not b.module
    for t in (1, 3):
        a.drive_pin(2, t * MS, 1)
        a.drive_pin(2, t * MS + MS // 2, 0)
    a.uart_inject(0, [(5 * MS, ord("?"))])
    b.uart_inject(0, [(2 * MS, ord("?"))])
    a.run_until(6 * MS)
    assert b.now_ns == 0
    b.run_until(3 * MS)
    assert (a.now_ns, b.now_ns) == (6 * MS, 3 * MS)
    assert a.uart_take_tx_bytes(0) == b"n=2\r\n"  # the sketch's globals are per board
    assert b.uart_take_tx_bytes(0) == b"n=0\r\n"
    assert a.get_costs()["isr_entry"] == 3000 and b.get_costs()["isr_entry"] == 5000
    assert a.stats()["isr_calls"] == 2 and b.stats()["isr_calls"] == 0


def test_a_fresh_board_after_one_is_dropped(probe):
    a = probe(M_IRQ_RISING, "core_probe")
    a.drive_pin(2, 1 * MS, 1)
    a.run_until(2 * MS)
    del a
    b = probe(M_IRQ_RISING, "core_probe")
    assert b.now_ns == 0 and b.stats()["isr_calls"] == 0


def test_romeo_and_huzzah32_in_one_process(probe):
    r = probe(M_BLINK, "core_probe")
    h = probe(M_BLINK, "core_probe32")
    assert (r.board, h.board) == ("ROMEO", "HUZZAH32")
    assert (r.num_pins, h.num_pins, r.num_uarts, h.num_uarts) == (20, 40, 1, 3)
    r.run_until(250 * MS)
    h.run_until(150 * MS)
    assert [e.t_ns for e in r.take_pin_events() if e.kind == 0] == [0, 100 * MS, 200 * MS + 1000]
    assert [e.t_ns for e in h.take_pin_events() if e.kind == 0] == [0, 100 * MS]


def test_missing_image_error_names_the_build_command():
    with pytest.raises(ValueError, match="unknown image"):
        Board("nope")
