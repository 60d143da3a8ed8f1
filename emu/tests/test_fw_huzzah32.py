"""Regression tests of the REAL HUZZAH32 bridge firmware (firmware/huzzah32),
compiled with the rig's native Arduino core and run in virtual time.

Link UART = port 2 at 38400 (260.4 us per byte), console = port 0 at
115200, spike output = GPIO 27, UDP 8888 in, host 192.168.4.2:8889 out.
Every board gets ``wifi_set_link(True)`` and 5 ms of virtual time for
setup() before a test injects anything. Frames/datagrams are built and
parsed with rtod_link.protocol; console lines are parsed as
firmware/huzzah32/README.md says.

Bounds used below (and why):
* PASS = 20 us: the bridge generates pulse edges and forwards frames from
  loop() by polling micros(); one idle loop() pass is ~7 us with the default
  ESP32 costs, a pass that handles a datagram or a byte a few us more. An
  edge is therefore at most one pass late.
* MICROS_TICK = 1 us: ESP32 micros() resolution. The bridge waits for a
  micros() difference of more than 50, so a width or gap is at least 50 us
  and at most one tick and one pass longer: [50 us, 50 us + MICROS_TICK + PASS].
* FORWARD = 100 us: a complete frame (or datagram) is forwarded within one
  pass after its last byte (its arrival), a few API calls of 0.3-5 us each.
"""

import pytest

MS, US = 1_000_000, 1_000
PASS = 20 * US
MICROS_TICK = 1 * US
FORWARD = 100 * US


# ------------------------------------------------------------------ helpers
def tof_frame(fw, seq, tof):
    P = fw.P
    return P.encode_frame(P.MsgType.TOF, seq, P.pack_payload(P.MsgType.TOF, tof, 0))


def spike_pulses(fw, b):
    return fw.pulses(b.take_pin_events(), fw.Huzzah.SPIKE)


def status_at_5s(fw, b, con):
    """Run past the first 5 s status: (STATUS line fields, BRIDGE_STATUS
    fields by name: protocol.BRIDGE_STATUS_FIELDS)."""
    b.run_until(5_000 * MS + 100 * MS)  # the ~600 B STATUS line takes ~55 ms at 115200
    st = con.status()
    assert len(st) == 1 and st[0]["t"] == "5000"
    bs = [m for _, m, _ in fw.datagrams(b) if m.type == fw.P.MsgType.BRIDGE_STATUS]
    assert len(bs) == 1
    return st[0], dict(zip(fw.P.BRIDGE_STATUS_FIELDS, bs[0].fields()))


# --------------------------------------------------------------------- boot
def test_boot_lines_and_wifi(fw):
    b = fw.huzzah()
    con = fw.Console(b)
    b.run_until(20 * MS)
    lines = con.poll()
    assert lines[0] == ("BOOT", {"t": "0", "fw": "huzzah32", "proto": str(fw.P.VERSION), "mode": "ap", "ssid": "robot_control",
                                 "ip": "192.168.4.1", "host": "192.168.4.2:8889", "listen": "8888", "open_ap": "1",
                                 "auth": "0"})
    assert lines[1] == ("EVENT", {"t": "0", "ev": "wifi_up", "ip": "192.168.4.1"})
    assert b.uart_info(2)["baud"] == 38400 and b.uart_info(2)["byte_ns"] == fw.LINK_BYTE_NS
    assert b.uart_info(0)["baud"] == 115200
    assert b.wifi_info()["udp_ports"] == [8888]
    assert b.pin_state(fw.Huzzah.SPIKE).out_level == 0


# --------------------------------------------------------- frames -> datagrams
def test_frames_in_datagrams_out(fw):
    b = fw.huzzah()
    ends = []
    for k in range(5):
        # the Romeo's own SEQ (40..44) is not the bridge's
        ends.append(fw.inject_bytes(b, 2, 20 * MS + k * 5 * MS, tof_frame(fw, 40 + k, 1000 + k)))
    b.run_until(60 * MS)
    out = fw.datagrams(b)
    assert len(out) == 5
    for k, (t, m, d) in enumerate(out):
        assert (d.src_port, d.dst_ip, d.dst_port) == (8888, "192.168.4.2", 8889)
        assert m.type == 0x01 and m.seq == k + 1 and m.fields() == (1000 + k, 0)   # 0: the session's ACCEPTED
        assert ends[k] < t <= ends[k] + FORWARD


def test_garbage_between_frames_skipped_and_counted(fw):
    P = fw.P
    b = fw.huzzah()
    con = fw.Console(b)
    fa, fb, fc = tof_frame(fw, 1, 1111), tof_frame(fw, 2, 2222), tof_frame(fw, 3, 3333)
    stream = (fa + b"\x00\x11\x22"          # 3 garbage bytes
              + b"\xa5\x20" + b"\x33"      # bad header (LEN 32), then 0x20, 0x33 skipped
              + b"\xa5\x02\x01" + fb      # start + LEN 2 with a frame inside: bad CRC, resync finds fb
              + b"\x55" * 10 + fc)
    ref = P.FrameDecoder()
    ref_msgs = ref.feed(stream)
    assert [m.fields() for m in ref_msgs] == [(1111, 0), (2222, 0), (3333, 0)]
    fw.inject_bytes(b, 2, 20 * MS, stream)
    b.run_until(100 * MS)
    out = fw.datagrams(b)
    assert [(m.seq, m.fields()) for _, m, _ in out] == [(1, (1111, 0)), (2, (2222, 0)), (3, (3333, 0))]
    assert [e["total"] for e in con.events("uart_bad_header")] == ["1"]
    assert [e["total"] for e in con.events("uart_bad_crc")] == ["1"]
    st, bs = status_at_5s(fw, b, con)
    assert int(st["uart_frames"]) == 3
    assert int(st["uart_skipped"]) == ref.skipped == 3 + 2 + 2 + 10
    assert int(st["uart_bad_header"]) == ref.bad_header == 1
    assert int(st["uart_bad_crc"]) == ref.bad_crc == 1
    assert int(st["uart_truncated"]) == 0 and int(st["uart_seq_lost"]) == 0
    assert (bs["uart_bad"], bs["uart_lost"], bs["udp_bad"], bs["udp_foreign"], bs["spikes_out"]) == (2, 0, 0, 0, 0)


def test_frame_split_by_pause_dropped_as_truncated(fw):
    b = fw.huzzah()
    con = fw.Console(b)
    f1 = tof_frame(fw, 1, 1000)
    assert 0xA5 not in f1[4:]
    t0 = 20_100 * US
    t4 = fw.inject_bytes(b, 2, t0, f1[:4])
    fw.inject_bytes(b, 2, t4 + 15 * MS, f1[4:])       # > 10 ms pause: truncated
    f2 = tof_frame(fw, 2, 2000)
    t5 = fw.inject_bytes(b, 2, 60_100 * US, f2[:5])
    e2 = fw.inject_bytes(b, 2, t5 + 5 * MS, f2[5:])   # 5 ms pause: still one frame
    b.run_until(100 * MS)
    out = fw.datagrams(b)
    assert [(m.seq, m.fields()) for _, m, _ in out] == [(1, (2000, 0))]
    assert e2 < out[0][0] <= e2 + FORWARD
    ev = con.events("uart_truncated")
    assert len(ev) == 1 and ev[0]["total"] == "1"
    # abandoned at the first pass once millis() - last byte's millis() >= 10
    assert int(ev[0]["t"]) == t4 // MS + 10
    st, bs = status_at_5s(fw, b, con)
    assert int(st["uart_truncated"]) == 1 and bs["uart_bad"] == 1
    assert int(st["uart_skipped"]) == len(f1) - 4  # the tail read as garbage


def test_romeo_seq_gap_counted(fw):
    b = fw.huzzah()
    con = fw.Console(b)
    for k, seq in enumerate([7, 8, 11]):
        fw.inject_bytes(b, 2, 20 * MS + k * 5 * MS, tof_frame(fw, seq, 900))
    b.run_until(50 * MS)
    assert len(fw.datagrams(b)) == 3
    ev = con.events("uart_seq_gap")
    assert [(e["lost"], e["total"]) for e in ev] == [("2", "2")]
    _, bs = status_at_5s(fw, b, con)
    assert bs["uart_lost"] == 2   # reported to the host too


# ------------------------------------------------------- datagrams -> pulses
def test_spike_datagram_one_pulse_of_configured_width(fw):
    b = fw.huzzah()
    b.take_pin_events()
    t = 20 * MS
    fw.from_host(b, t, fw.spike_dgram(1, 1234, 0))
    b.run_until(30 * MS)
    p = spike_pulses(fw, b)
    assert len(p) == 1
    rise, fall = p[0]
    assert t < rise <= t + PASS
    assert 50 * US - MICROS_TICK <= fall - rise <= 50 * US + PASS


@pytest.mark.parametrize("n", [2, 6])
def test_spikes_arriving_together_give_one_pulse_each(fw, n):
    # 6 = the socket's receive queue of the core's lwIP model (udp_rx_queue)
    b = fw.huzzah()
    b.take_pin_events()
    t = 20 * MS
    for k in range(n):
        fw.from_host(b, t, fw.spike_dgram(1 + k, 1000 + k, 0))
    b.run_until(30 * MS)
    p = spike_pulses(fw, b)
    assert len(p) == n
    for rise, fall in p:
        assert 50 * US <= fall - rise <= 50 * US + MICROS_TICK + PASS
    for (_, f0), (r1, _) in zip(p, p[1:]):
        assert 50 * US <= r1 - f0 <= 50 * US + MICROS_TICK + PASS
    assert t < p[0][0] <= t + PASS
    assert b.wifi_info()["udp_rx_overflows"] == 0


def test_spike_pulse_width_and_gap_never_below_50us(fw):
    b = fw.huzzah()
    b.take_pin_events()
    for k in range(6):
        fw.from_host(b, 20 * MS, fw.spike_dgram(1 + k))
    b.run_until(30 * MS)
    p = spike_pulses(fw, b)
    assert len(p) == 6
    assert min(f - r for r, f in p) >= 50 * US
    assert min(r1 - f0 for (_, f0), (r1, _) in zip(p, p[1:])) >= 50 * US


def test_rejected_datagrams_no_pulse_and_counted(fw):
    P = fw.P
    b = fw.huzzah()
    con = fw.Console(b)
    b.take_pin_events()
    good = fw.spike_dgram(10)
    bad_crc = bytearray(fw.spike_dgram(99))
    bad_crc[-1] ^= 0xFF
    bad_magic = b"XT" + fw.spike_dgram(98)[2:]
    bad_version = bytearray(fw.spike_dgram(97))
    bad_version[2] = 7
    sends = [
        # (datagram, src ip, src port, expected pulse?)
        (good, "192.168.4.2", 8889, True),             # seq 10: new (after the handshake's)
        (fw.spike_dgram(11), "192.168.4.3", 8889, False),  # foreign IP
        (fw.spike_dgram(11), "192.168.4.2", 5000, False),  # foreign port
        (bytes(bad_crc), "192.168.4.2", 8889, False),
        (bad_magic, "192.168.4.2", 8889, False),
        (bytes(bad_version), "192.168.4.2", 8889, False),
        (fw.spike_dgram(11)[:6], "192.168.4.2", 8889, False),   # truncated below 19 B: short
        (fw.spike_dgram(11)[:-1], "192.168.4.2", 8889, False),  # truncated by one byte: crc
        (fw.spike_dgram(10), "192.168.4.2", 8889, False),  # duplicate seq
        (fw.spike_dgram(11), "192.168.4.2", 8889, True),   # new
        (fw.spike_dgram(5), "192.168.4.2", 8889, True),    # reordered (6 behind, not seen): accepted
        (fw.spike_dgram(5), "192.168.4.2", 8889, False),   # ... once: then a duplicate
        (fw.spike_dgram(-2), "192.168.4.2", 8889, False),  # stale: before the session's first
        (fw.host_dgram(P.MsgType.TOF, 12, payload=b"\xe8\x03"), "192.168.4.2", 8889, False),  # bad type
        (fw.host_dgram(P.MsgType.SPIKE, 13, payload=b"\x01\x02"), "192.168.4.2", 8889, False),  # bad length
        (fw.spike_dgram(14), "192.168.4.2", 8889, True),   # new again (12, 13 were accepted seqs)
    ]
    t = 20 * MS
    expect_pulses = []
    for data, ip, port, pulse in sends:
        fw.from_host(b, t, data, ip=ip, port=port)
        if pulse:
            expect_pulses.append(t)
        t += 2 * MS
    b.run_until(t + 100 * MS)  # let the console lines drain at 115200
    p = spike_pulses(fw, b)
    assert len(p) == len(expect_pulses) == 4
    for (rise, _), ts in zip(p, expect_pulses):
        assert ts < rise <= ts + PASS
    foreign = con.events("udp_foreign")
    assert [(e["ip"], e["port"]) for e in foreign] == [("192.168.4.3", "8889"), ("192.168.4.2", "5000")]
    assert [e["reason"] for e in con.events("udp_malformed")] == ["crc", "magic", "version", "short", "crc"]
    H0 = fw.HOST_SEQ0   # console lines show the datagrams' own SEQ
    assert [e["seq"] for e in con.events("udp_duplicate")] == [str(10 + H0), str(5 + H0)]
    assert [e["seq"] for e in con.events("udp_reordered")] == [str(5 + H0)]
    assert [e["seq"] for e in con.events("udp_stale")] == ["0"]
    assert [(e["type"], e["len"]) for e in con.events("udp_bad_type")] == [("1", "2"), ("2", "2")]
    st, bs = status_at_5s(fw, b, con)
    assert int(st["udp_rx"]) == len(sends) + 2   # + the handshake's two SESSION_OPENs
    assert int(st["udp_foreign"]) == 2 and int(st["udp_malformed"]) == 5
    assert int(st["udp_duplicate"]) == 2 and int(st["udp_stale"]) == 1 and int(st["udp_bad_type"]) == 2
    assert int(st["udp_reordered"]) == 1
    assert int(st["spikes_in"]) == 4 and int(st["spikes_out"]) == 4
    # udp_bad: malformed + bad type; udp_rejected: duplicate + stale; udp_lost:
    # host SEQ 2..11 skipped (10), one of them (7) filled in later
    assert (bs["uart_bad"], bs["udp_bad"], bs["udp_rejected"], bs["udp_foreign"], bs["spikes_out"]) == (0, 7, 3, 2, 4)
    assert bs["udp_lost"] == 9


# ------------------------------------------------------ CMD datagrams -> UART
def test_cmd_datagrams_become_uart_frames(fw):
    P = fw.P
    b = fw.huzzah()
    con = fw.Console(b)
    rx = fw.UartRx(b, 2)
    cmds = [(P.MsgType.CMD_SYNTH, P.pack_payload(P.MsgType.CMD_SYNTH, 2, 100, 3000, 50)),
            (P.MsgType.CMD_TELEMETRY, bytes([0x07])),
            (P.MsgType.CMD_SYNTH, P.pack_payload(P.MsgType.CMD_SYNTH, 0, 0, 0, 0))]
    times = []
    for k, (ty, pl) in enumerate(cmds):
        times.append(20 * MS + k * 10 * MS)
        fw.from_host(b, times[-1], fw.host_dgram(ty, 2 + k, payload=pl))
    b.run_until(60 * MS)
    frames = rx.take()
    # first the bridge's boot frame (its UART SEQ starts again: the Romeo counts gaps from there)
    assert [(m.type, m.seq, m.payload) for _, m in frames[:1]] == [(P.MsgType.BRIDGE_HELLO, 0, bytes([P.VERSION]))]
    frames = frames[1:]
    assert [(m.type, m.seq, m.payload) for _, m in frames] == [(ty, k + 1, pl) for k, (ty, pl) in enumerate(cmds)]
    for (t_end, m), t in zip(frames, times):
        n = 4 + len(m.payload) + 2
        # written right away: the last stop bit ends n byte-times after arrival
        assert t + n * fw.LINK_BYTE_NS < t_end <= t + n * fw.LINK_BYTE_NS + FORWARD
    assert fw.datagrams(b) == []  # never echoed to the host
    st, _ = status_at_5s(fw, b, con)
    assert int(st["cmd_forwarded"]) == 3 and int(st["uart_tx_full"]) == 0


# ----------------------------------------------------------------- WiFi link
def test_link_down_drops_then_resumes(fw):
    b = fw.huzzah()
    con = fw.Console(b)
    b.take_pin_events()
    fw.inject_bytes(b, 2, 20 * MS, tof_frame(fw, 1, 1001))
    b.run_until(40 * MS)
    assert [m.seq for _, m, _ in fw.datagrams(b)] == [1]
    b.wifi_set_link(False)
    for k in range(3):
        fw.inject_bytes(b, 2, 50 * MS + k * 5 * MS, tof_frame(fw, 2 + k, 2000 + k))
    fw.from_host(b, 70 * MS, fw.spike_dgram(1))
    b.run_until(100 * MS)
    assert fw.datagrams(b) == []
    assert spike_pulses(fw, b) == []
    assert b.wifi_info()["udp_rx_link_down"] == 1
    fails = con.events("udp_tx_fail")
    assert len(fails) == 1 and fails[0]["type"] == "1" and fails[0]["total"] == "1"  # once per run
    b.wifi_set_link(True)
    fw.inject_bytes(b, 2, 110 * MS, tof_frame(fw, 5, 3000))
    fw.from_host(b, 120 * MS, fw.spike_dgram(2))
    b.run_until(130 * MS)
    out = fw.datagrams(b)
    # the bridge SEQ advanced for the 3 failed sends: the host sees the gap
    assert [(m.seq, m.fields()) for _, m, _ in out] == [(5, (3000, 0))]
    p = spike_pulses(fw, b)
    assert len(p) == 1 and 120 * MS < p[0][0] <= 120 * MS + PASS
    st, bs = status_at_5s(fw, b, con)
    # udp_tx counts every datagram sent: the handshake's challenge and
    # ACCEPTED, 2 TOFs and this BRIDGE_STATUS
    assert int(st["udp_tx_fail"]) == 3 and int(st["udp_tx"]) == 5 and bs["spikes_out"] == 1
    assert bs["not_sent"] == 3


@pytest.mark.parametrize("spacing_us", [20, 0], ids=["20us_apart", "all_at_once"])
def test_flood_of_garbage_never_stalls_the_bridge(fw, spacing_us):
    b = fw.huzzah()
    con = fw.Console(b)
    b.take_pin_events()
    t = 20 * MS
    # 1000 garbage datagrams, half malformed from the host, half from a
    # foreign peer: each one that reaches the firmware costs a console line.
    # All at once, the core's lwIP model queues 6 and drops the rest.
    for k in range(1000):
        if k % 2:
            fw.from_host(b, t + k * spacing_us * US, bytes([k & 0xFF]) * 12)
        else:
            fw.from_host(b, t + k * spacing_us * US, fw.spike_dgram(k), ip="10.0.0.9", port=4000)
    t_end = t + 1000 * 20 * US
    fw.inject_bytes(b, 2, t_end - 2 * MS, tof_frame(fw, 1, 4321))
    fw.from_host(b, t_end + 100 * US, fw.spike_dgram(7))
    b.run_until(t_end + 10 * MS)
    p = spike_pulses(fw, b)
    assert len(p) == 1
    assert t_end + 100 * US < p[0][0] <= t_end + 100 * US + FORWARD
    out = [(m.type, m.fields()) for _, m, _ in fw.datagrams(b)]
    assert out == [(1, (4321, 0))]  # the uplink kept going during the flood
    w = b.wifi_info()
    st, bs = status_at_5s(fw, b, con)
    handled = int(st["udp_malformed"]) + int(st["udp_foreign"])
    # every datagram either reached the firmware and was counted, or was
    # dropped by the (modelled) lwIP queue before it
    assert handled + w["udp_rx_overflows"] == 1000
    assert int(st["udp_rx"]) == handled + 1 + 2   # + the handshake
    assert bs["spikes_out"] == 1
    if spacing_us:
        assert w["udp_rx_overflows"] == 0 and handled == 1000  # the bridge kept up
        assert int(st["console_skipped"]) > 0  # lines skipped, printing never blocked


# --------------------------------------------------------- Romeo <-> HUZZAH32
def test_romeo_and_huzzah32_wired_tof_to_datagram_and_spike_to_turn(fw):
    R, H = fw.Romeo, fw.Huzzah
    romeo = fw.romeo("romeo_ble", exact_pulse=True)   # readings = echo widths (conftest.EXACT_PULSE_COSTS)
    h = fw.board("huzzah32")
    h.wifi_set_link(True)
    sonar = fw.Sonar(romeo, [1500, 1520, 1480, 1510] + [2500] * 4, after=fw.NO_ECHO)
    con = fw.Console(h)
    romeo_tx = []
    spike_t = 600 * MS
    fw.from_host(h, spike_t, fw.spike_dgram(1))
    P = fw.P
    # the host opens its session at 1 ms (as open_session, in the loop's steps)
    fw.from_host(h, 1 * MS, P.encode_datagram(P.MsgType.SESSION_OPEN, 0, P.pack_payload(P.MsgType.SESSION_OPEN, 0),
                                              fw.SESSION))
    step = 1 * MS
    t = 0
    wired_pulses = []
    while t < 1300 * MS:
        t += step
        if t == 3 * MS:
            (ch,) = fw.datagrams(h)
            fw.from_host(h, t, P.encode_datagram(P.MsgType.SESSION_OPEN, 1, P.pack_payload(
                P.MsgType.SESSION_OPEN, ch[1].fields()[1]), fw.SESSION))
        sonar.run_until(t)
        tx = romeo.uart_take_tx(R.PORT)
        romeo_tx.extend(tx)
        h.uart_inject(H.LINK_PORT, tx)   # Romeo TX -> HUZZAH32 RX2 (same instants)
        h.run_until(t)
        # HUZZAH32 GPIO 27 -> Romeo D2 (edges are at most one step old)
        for e in h.take_pin_events():
            if e.pin == H.SPIKE and e.kind == 0:
                romeo.drive_pin(R.SPIKE, e.t_ns + step, e.value)
                wired_pulses.append((e.t_ns, e.value))
    assert h.stats()["late_uart"] == 0
    out = fw.datagrams(h)
    msgs = [(m.type, m.seq, m.fields()) for _, m, _ in out]
    # the session's ACCEPTED, then the TOFs (the Romeo's boot TLM_HELLO came
    # before any host session: not forwarded, counted in not_sent)
    assert msgs[0][:2] == (P.MsgType.SESSION_STATE, 0) and msgs[0][2][0] == P.SessionState.ACCEPTED
    assert msgs[1:3] == [(0x01, 1, (1500, 0)), (0x01, 2, (2500, 1))]
    assert [(e["build"], e["proto"]) for e in con.events("romeo_hello")] == [("0", str(P.VERSION))]
    # a datagram goes out right after the frame's last byte reaches the bridge
    tof_ends = [t for t, _ in romeo_tx][8 + 9::10]
    assert out[1][0] - tof_ends[0] <= FORWARD and out[1][0] > tof_ends[0]
    # the spike datagram came back as a pulse that turned the Romeo right
    m2 = fw.levels(romeo.take_pin_events(), R.M2_DIR)
    turns = [tt for tt, v in m2 if v == 0]
    assert len(turns) == 1
    assert spike_t < turns[0] <= spike_t + step + 8 * MS + 200 * US
