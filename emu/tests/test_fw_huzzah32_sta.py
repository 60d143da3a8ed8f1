"""HUZZAH32 in station mode (the image a secrets.h with RTOD_WIFI_MODE
RTOD_WIFI_STA builds): joins the network, notices a lost link within one
check period, retries without ever blocking the bridge, and resumes."""
from __future__ import annotations

import re

from rtod_emu.board import Board
from rtod_link import protocol as P

MS = 1_000_000
S = 1_000_000_000
BYTE_NS = 260_417          # 38400 baud, 10 bits


def console(b: Board) -> str:
    return bytes(x for _, x in b.uart_take_tx(0)).decode(errors="replace")


def send_tof(b: Board, t: int, seq: int, tof: int) -> None:
    frame = P.encode_frame(P.MsgType.TOF, seq, P.pack_payload(P.MsgType.TOF, tof, 0))
    b.uart_inject(2, [(t + i * BYTE_NS, x) for i, x in enumerate(frame)])


def tof_datagrams(b: Board) -> list[tuple[str, int, int]]:
    out = []
    for d in b.udp_take_tx():
        m = P.decode_datagram(d.payload)
        if m.type == P.MsgType.TOF:
            out.append((d.dst_ip, d.dst_port, m.fields()[0]))
    return out


def test_station_mode_joins_loses_and_rejoins_the_network(fw):
    b = Board("huzzah32_sta")
    b.run_until(3 * S)                          # no network yet
    boot = console(b)
    assert "mode=sta" in boot and "ev=wifi_up" not in boot
    assert b.wifi_info()["begin_calls"] == 1
    send_tof(b, b.now_ns, 0, 1000)
    b.run_until(3 * S + 50 * MS)
    assert tof_datagrams(b) == []               # link down: nothing goes out (counted)

    b.wifi_set_link(True, ip="192.168.1.50")
    t_up = b.now_ns
    b.run_until(t_up + 1100 * MS)               # noticed at the next 1 s check
    m = re.search(r"EVENT t=(\d+) ev=wifi_up ip=192\.168\.1\.50", console(b))
    assert m and 0 <= int(m.group(1)) * MS - t_up <= 1000 * MS
    send_tof(b, b.now_ns, 1, 1177)
    b.run_until(b.now_ns + 50 * MS)
    assert tof_datagrams(b) == []               # no host session yet: not forwarded (counted)
    fw.open_session(b, b.now_ns)            # the host's handshake (docs/protocol.md, "Sessions")
    send_tof(b, b.now_ns, 2, 1177)
    b.run_until(b.now_ns + 50 * MS)
    assert tof_datagrams(b) == [("192.168.4.2", 8889, 1177)]

    b.wifi_set_link(False)
    t_down = b.now_ns
    b.run_until(t_down + 21 * S)
    text = console(b)
    m = re.search(r"EVENT t=(\d+) ev=wifi_down", text)
    assert m and int(m.group(1)) * MS - t_down <= 1000 * MS
    retries = re.findall(r"ev=wifi_retry attempt=(\d+) call=(\w+)", text)
    assert [c for _, c in retries][:3] == ["reconnect", "reconnect", "begin"]   # every third: full begin
    info = b.wifi_info()
    assert info["reconnect_calls"] >= 2 and info["begin_calls"] >= 2
    # the bridge kept running its loop meanwhile: status lines every 5 s
    assert len(re.findall(r"^STATUS ", text, re.M)) >= 4

    b.wifi_set_link(True, ip="192.168.1.50")
    b.run_until(b.now_ns + 1100 * MS)
    assert "ev=wifi_up" in console(b)
    send_tof(b, b.now_ns, 3, 2294)
    b.run_until(b.now_ns + 50 * MS)
    assert tof_datagrams(b) == [("192.168.4.2", 8889, 2294)]
