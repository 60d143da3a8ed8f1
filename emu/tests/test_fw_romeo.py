"""Regression tests of the REAL Romeo BLE firmware (firmware/romeo_ble),
compiled with the rig's native Arduino core and run in virtual time.

Images: ``romeo_ble`` (production) and ``romeo_ble_test`` (CMD_* handled,
TLM_* telemetry). The HC-SR04 is scripted (``fw.Sonar``): at each falling
edge of TRIG the next scripted ToF is played on ECHO 460 us later. Frames
the firmware writes on its UART (port 0) are decoded with
rtod_link.protocol.FrameDecoder. All times are virtual nanoseconds, default
core costs (docs/architecture.md), no wall clock.

Bounds used below (and why):
* LOOP_PASS = 100 us: a loop() pass that does not ping is ~10 us with the
  default costs; anything reacting "at the next pass" must do so within it.
* LONGEST_PASS = PULSEIN_TIMEOUT (8 ms) + 200 us: the longest pass is a ping
  (2 us LOW + 10 us trigger + pulseIn bounded by its 8 ms timeout).
* MILLIS_SLACK = 2.05 ms: the AVR millis() advances in 1.024 ms timer0
  overflows (steps of 1 or 2 ms, lagging real time by < 2.024 ms), so a
  millis()-based 500 ms timeout spans 500 +- 2.024 ms of real time.
* MICROS_TICK = 4 us: AVR micros() resolution.
"""

import pytest

MS, US = 1_000_000, 1_000
LOOP_PASS = 100 * US
IDLE_PASS = 50 * US      # the test build's idle loop() pass: 636 cycles = 39.75 us on the AVR (avr_profile), rounded up
LONGEST_PASS = 8 * MS + 200 * US
MILLIS_SLACK = 2_050 * US
MICROS_TICK = 4 * US


# ------------------------------------------------------------------ helpers
def tofs(rx):
    """(t_ns, tof_us) of the TOF frames taken from a UartRx."""
    return [(t, m.fields()[0]) for t, m in rx.take() if m.type == 0x01]


def run_script(fw, readings, image="romeo_ble", after=None, extra_ms=100, exact_pulse=True):
    """Boot a Romeo with a scripted sensor, run through all readings
    (exact_pulse: the readings are the echo widths, conftest.EXACT_PULSE_COSTS)."""
    b = fw.romeo(image, exact_pulse=exact_pulse)
    s = fw.Sonar(b, readings, after=after)
    rx = fw.UartRx(b, fw.Romeo.PORT)
    s.run_until(len(readings) * 60 * MS + extra_ms * MS)
    return b, s, rx


def tof_values(fw, readings, **kw):
    b, s, rx = run_script(fw, readings, **kw)
    assert len(s.falls) >= len(readings)
    return [v for _, v in tofs(rx)]


def motor_levels(fw, b):
    ev = b.take_pin_events()
    return fw.levels(ev, fw.Romeo.M1_DIR), fw.levels(ev, fw.Romeo.M2_DIR), ev


def enable_telemetry(fw, b, sonar, t_ns, mask, seq=0):
    """A CMD_TELEMETRY frame injected on port 0 at 38400 baud byte timing."""
    assert b.uart_info(fw.Romeo.PORT)["byte_ns"] == fw.LINK_BYTE_NS == 260_417
    frame = fw.P.encode_frame(fw.P.MsgType.CMD_TELEMETRY, seq, bytes([mask]))
    end = fw.inject_bytes(b, fw.Romeo.PORT, t_ns, frame)
    sonar.run_until(end + 1 * MS)


def first_ms_at_least(fw, target_ms, t_from):
    """First instant >= t_from at which the AVR millis() reads >= target_ms."""
    # millis changes only at timer0 overflows (every 1.024 ms from timer0's start)
    s = fw.timer0_start_ns()
    k = max(0, t_from - s) // 1_024_000
    while fw.avr_millis(s + k * 1_024_000) < target_ms:
        k += 1
    return max(t_from, s + k * 1_024_000)


# --------------------------------------------------------------------- boot
@pytest.mark.parametrize("image,build", [("romeo_ble", 0), ("romeo_ble_test", 1)])
def test_hello_and_boot_state(fw, image, build):
    b = fw.romeo(image)
    s = fw.Sonar(b, [])
    rx = fw.UartRx(b, 0)
    s.run_until(10 * MS)
    info = b.uart_info(0)
    assert info["baud"] == 38400 and info["byte_ns"] == fw.LINK_BYTE_NS
    msgs = rx.take()
    assert [(m.type, m.seq, m.fields()) for _, m in msgs] == [(0x23, 0, (build, fw.P.VERSION))]
    # starts forward: both directions HIGH, PWM 150
    R = fw.Romeo
    assert b.pin_state(R.M1_DIR).out_level == 1 and b.pin_state(R.M2_DIR).out_level == 1
    assert b.pin_state(R.M1_PWM).pwm == 150 and b.pin_state(R.M2_PWM).pwm == 150


# ------------------------------------------------------------------ maxHits
def test_consistent_readings_one_tof_per_four_with_first_value(fw):
    readings = [1000, 1050, 950, 1100, 2000, 2100, 1900, 2010, 3000, 3000, 3000, 3000]
    b, s, rx = run_script(fw, readings)
    msgs = rx.take()
    # HELLO (SEQ 0) then the TOFs with SEQ 1, 2, 3
    assert [(m.type, m.seq) for _, m in msgs] == [(0x23, 0), (0x01, 1), (0x01, 2), (0x01, 3)]
    sent = [(t, m.fields()[0]) for t, m in msgs if m.type == 0x01]
    assert [v for _, v in sent] == [1000, 2000, 3000]
    # each frame follows the 4th reading of its group: its last stop bit ends
    # 10 bytes (2.6 ms) after the firmware starts writing, right after the
    # echo's falling edge
    for k, (t, _) in enumerate(sent):
        echo_fall = s.echoes[4 * k + 3][1]
        first_byte_start = t - 10 * fw.LINK_BYTE_NS
        assert echo_fall < first_byte_start <= echo_fall + LOOP_PASS
    assert b.uart_info(0)["tx_bytes"] == 8 + 3 * 10  # HELLO, then 10-byte ToF frames, nothing else


def test_single_outlier_restarts_count_from_the_outlier(fw):
    # 1000 x3, outlier 3000 (first = 3000, hits 1), 1000 is an outlier to
    # 3000 (first = 1000, hits 1), then 3 more consistent -> send 1000 at
    # reading #8 only
    readings = [1000, 1000, 1000, 3000, 1000, 1000, 1000, 1000]
    b, s, rx = run_script(fw, readings)
    sent = tofs(rx)
    assert [v for _, v in sent] == [1000]
    assert sent[0][0] > s.echoes[7][1]  # after the 8th reading, not before
    # the outlier itself is sent when 3 readings agree with it
    assert tof_values(fw, [1000, 1000, 3000, 3050, 2950, 3100]) == [3000]


def test_alternating_values_send_nothing(fw):
    assert tof_values(fw, [1000, 2000] * 10) == []
    assert tof_values(fw, [1000, 1121] * 10) == []


def test_max_error_boundary_120_accepted_121_rejected(fw):
    assert tof_values(fw, [1000, 1120, 880, 1120]) == [1000]
    # 1121 is an outlier: the count restarts from it
    assert tof_values(fw, [1000, 1121, 1121, 1121, 1121]) == [1121]
    assert tof_values(fw, [1000, 879, 879, 879, 879]) == [879]
    # the reference stays `first`: 1120 then 1240 are both judged against 1000
    assert tof_values(fw, [1000, 1120, 1240, 1240, 1240, 1240]) == [1240]


@pytest.mark.parametrize(
    "reading",
    [pytest.param(None, id="never_rises"), pytest.param("stuck", id="held_high_38ms"),
     pytest.param(7000, id="over_range_7000"), pytest.param(5884, id="over_range_5884")],
)
def test_no_echo_and_over_range_read_far(fw, reading):
    b, s, rx = run_script(fw, [reading] * 8)
    assert [v for _, v in tofs(rx)] == [5883, 5883]


def test_far_readings_mix_and_never_zero(fw):
    # no echo / stuck / over-range all read 5883, which agrees with 5800
    vals = tof_values(fw, [fw.NO_ECHO, fw.STUCK, 7000, 5800, 5883, 100, 100, 100, 100])
    assert vals == [5883, 100]
    assert 0 not in vals


# ------------------------------------------------------------------ ranging
def test_trigger_pulse_width(fw):
    b, s, rx = run_script(fw, [1000] * 10)
    widths = {f - r for r, f in zip(s.rises, s.falls)}
    # delayMicroseconds(10) between the two digitalWrite calls: the HIGH time
    # is TRIG_HIGH_US + the cost of one digitalWrite (4 us on the AVR model)
    assert widths == {10 * US + b.get_costs()["digital_write"]}
    assert min(widths) >= 10 * US


def _ping_spacings(fw):
    # a sweep of echo widths varies the phase of micros() at each ping
    readings = [1000 + (k * 37) % 200 for k in range(40)]
    b, s, rx = run_script(fw, readings)
    assert len(s.rises) >= 40
    return [y - x for x, y in zip(s.rises, s.rises[1:])]


def test_ping_spacing_60ms_within_micros_tick(fw):
    sp = _ping_spacings(fw)
    assert min(sp) >= 60 * MS - MICROS_TICK
    assert max(sp) <= 60 * MS + 2 * MICROS_TICK + LOOP_PASS


def test_ping_spacing_never_below_60ms(fw):
    assert min(_ping_spacings(fw)) >= 60 * MS


@pytest.mark.parametrize("reading", [None, "stuck"], ids=["never_rises", "held_high_38ms"])
def test_pulsein_bounded_by_timeout_spikes_still_serviced(fw, reading):
    R = fw.Romeo
    b = fw.romeo()
    spikes = []

    def on_fall(i, t):
        if i == 2:  # 1 ms into the third ping's pulseIn
            spikes.append(t + 1 * MS)
            b.drive_pulse(R.SPIKE, t + 1 * MS, 50 * US)

    s = fw.Sonar(b, [reading] * 5, on_fall=on_fall)
    s.run_until(400 * MS)
    m1, m2, _ = motor_levels(fw, b)
    fall = s.falls[2]
    turn = [t for t, v in m2 if v == 0]
    assert len(turn) == 1
    # the loop only sees the spike after pulseIn returned: never more than
    # the 8 ms timeout after the trigger (plus the ping's digitalWrite)
    assert fall + 8 * MS <= turn[0] <= fall + 8 * MS + LOOP_PASS
    # and the loop keeps running between pings (executed or skipped as idle)
    st = b.stats()
    assert st["passes_run"] + st["passes_skipped"] > 1000


# -------------------------------------------------------------------- drive
def test_turn_right_on_first_spike_then_forward_500ms_after(fw):
    R = fw.Romeo
    b = fw.romeo()
    s = fw.Sonar(b, [], after=fw.NO_ECHO)  # no echo: every ping blocks the full 8 ms
    fw.inject_heartbeats(b, 0, 50 * MS, 1200 * MS)   # a host is there: no fail-safe stop
    s.run_until(100 * MS)
    b.take_pin_events()
    t1 = 130 * MS  # between two pings (pulseIn of the 120 ms ping ended at ~128.1 ms)
    b.drive_pulse(R.SPIKE, t1, 50 * US)
    s.run_until(1200 * MS)
    m1, m2, ev = motor_levels(fw, b)
    assert m1 == []  # M1 stays forward (HIGH) throughout
    assert len(m2) == 2 and m2[0][1] == 0 and m2[1][1] == 1
    t_turn, t_fwd = m2[0][0], m2[1][0]
    assert t1 < t_turn <= t1 + LOOP_PASS
    # PWM stays at 150 in both states (no PWM events)
    assert [e for e in ev if e.pin in (R.M1_PWM, R.M2_PWM)] == []
    # forward again 500 ms after the spike's ISR millis() stamp
    stamp = fw.avr_millis(t1 + b.get_costs()["isr_entry"])
    t_star = first_ms_at_least(fw, stamp + 500, t1)
    assert t_star <= t_fwd <= t_star + LONGEST_PASS
    assert 500 * MS - MILLIS_SLACK <= t_fwd - t1 <= 500 * MS + MILLIS_SLACK + LONGEST_PASS


def test_timeout_restarts_at_every_spike(fw):
    R = fw.Romeo
    b = fw.romeo()
    s = fw.Sonar(b, [], after=fw.NO_ECHO)
    fw.inject_heartbeats(b, 0, 50 * MS, 2000 * MS)
    s.run_until(100 * MS)
    b.take_pin_events()
    spikes = [130 * MS, 430 * MS, 730 * MS, 1030 * MS]  # 300 ms apart, < 500 ms
    for t in spikes:
        b.drive_pulse(R.SPIKE, t, 50 * US)
    s.run_until(2000 * MS)
    m1, m2, _ = motor_levels(fw, b)
    assert m1 == []
    assert [v for _, v in m2] == [0, 1]
    assert spikes[0] < m2[0][0] <= spikes[0] + LOOP_PASS
    t_fwd = m2[1][0]
    assert 500 * MS - MILLIS_SLACK <= t_fwd - spikes[-1] <= 500 * MS + MILLIS_SLACK + LONGEST_PASS


def test_spike_during_pulsein_counted_and_restarts_timeout(fw):
    R = fw.Romeo
    b = fw.romeo("romeo_ble_test")
    spikes = []

    def on_fall(i, t):
        # ping #7 (~420 ms): a spike 1 ms into its 3 ms echo (ECHO HIGH,
        # the firmware is inside pulseIn)
        if i == 7:
            spikes.append(t + 460 * US + 1 * MS)
            b.drive_pulse(R.SPIKE, spikes[-1], 50 * US)

    s = fw.Sonar(b, [3000] * 40, on_fall=on_fall)
    rx = fw.UartRx(b, 0)
    s.run_until(5 * MS)
    enable_telemetry(fw, b, s, 10 * MS, 0x01 | 0x02)
    fw.inject_heartbeats(b, 0, 50 * MS, 1500 * MS, seq0=1)
    t0 = 100 * MS
    spikes.append(t0)
    b.drive_pulse(R.SPIKE, t0, 50 * US)
    s.run_until(1500 * MS)
    t_in = spikes[1]
    echo = s.echoes[7]
    assert echo[0] < t_in < echo[1]  # really during the echo pulse
    msgs = [(t, m.type, m.fields()) for t, m in rx.take()]
    tlm_spikes = [f for _, ty, f in msgs if ty == 0x20]
    motor = [f for _, ty, f in msgs if ty == 0x21]
    # both spikes stamped by the ISR at their edges (micros within ISR entry + tick)
    assert len(tlm_spikes) == 2
    assert [n for _, _, n in tlm_spikes] == [1, 2]   # the ISR's running count
    for (ms, us, _n), t in zip(tlm_spikes, spikes):
        assert fw.avr_micros(t) <= us <= fw.avr_micros(t + b.get_costs()["isr_entry"]) + 2 * MICROS_TICK // US
        assert ms == fw.avr_millis(t + b.get_costs()["isr_entry"])
    # turn at the first, forward 500 ms after the one inside pulseIn
    assert [st for st, _ in motor] == [1, 0]
    assert motor[1][1] - tlm_spikes[1][0] >= 500
    assert motor[1][1] - tlm_spikes[1][0] <= 500 + LONGEST_PASS // MS + 1
    m1, m2, _ = motor_levels(fw, b)
    t_fwd = m2[-1][0]
    assert 500 * MS - MILLIS_SLACK <= t_fwd - t_in <= 500 * MS + MILLIS_SLACK + LONGEST_PASS
    # AVR pulseIn does not count time in ISRs: every 3 ms echo loses the
    # timer0 overflows inside it (2 or 3), +1 us (pulseIn's count), and the
    # one with the spike inside also that ISR's time; the filter still takes
    # it as consistent
    c = b.get_costs()
    t0_loss = [(3000 * US + US - k * c["timer0_isr"]) // US for k in (3, 2)]
    vals = [f[0] for _, ty, f in msgs if ty == 0x01]
    assert vals and all(v in range(t0_loss[0], t0_loss[1] + 1) for v in vals[1:]), vals
    assert t0_loss[0] - 40 <= vals[0] < t0_loss[0], vals   # the spike's ISR (~30 us) on top


def test_spike_burst_1ms_apart_all_reported(fw):
    R = fw.Romeo
    b = fw.romeo("romeo_ble_test")
    s = fw.Sonar(b, [], after=fw.NO_ECHO)
    rx = fw.UartRx(b, 0)
    s.run_until(5 * MS)
    enable_telemetry(fw, b, s, 10 * MS, 0x01)
    s.run_until(100 * MS)
    rx.take()
    burst = [130 * MS + k * MS for k in range(4)]  # between two pings
    for t in burst:
        b.drive_pulse(R.SPIKE, t, 50 * US)
    s.run_until(800 * MS)
    tl = [m.fields() for _, m in rx.take() if m.type == 0x20]
    assert len(tl) == len(burst)
    assert [n for _, _, n in tl] == list(range(1, len(burst) + 1))
    # the ISR stamps micros() after its entry and millis(); an edge that comes
    # while timer0's overflow ISR runs waits for it (one micros() tick later)
    c = b.get_costs()
    for (_, us, _), t in zip(tl, burst):
        stamp = t + c["isr_entry"] + c["millis"]
        assert fw.avr_micros(stamp) <= us <= fw.avr_micros(stamp + c["timer0_isr"]), (us, t)
    m1, m2, _ = motor_levels(fw, b)
    assert 500 * MS - MILLIS_SLACK <= m2[-1][0] - burst[-1] <= 500 * MS + MILLIS_SLACK + LONGEST_PASS


def _burst_in_pulsein(fw, n, gap_ns):
    R = fw.Romeo
    b = fw.romeo("romeo_ble_test")
    burst = []

    def on_fall(i, t):
        if i == 4:  # no echo: pulseIn waits its full 8 ms
            for k in range(n):
                burst.append(t + 100 * US + k * gap_ns)
                b.drive_pulse(R.SPIKE, burst[-1], 20 * US)

    s = fw.Sonar(b, [], after=fw.NO_ECHO, on_fall=on_fall)
    rx = fw.UartRx(b, 0)
    s.run_until(5 * MS)
    enable_telemetry(fw, b, s, 10 * MS, 0x01)
    b.take_pin_events()  # boot-time pin setup
    s.run_until(1200 * MS)
    tl = [m.fields() for _, m in rx.take() if m.type == 0x20]
    m1, m2, _ = motor_levels(fw, b)
    assert burst[-1] < s.falls[4] + 8 * MS  # whole burst inside one pulseIn
    return b, s, burst, tl, m2


def test_spike_burst_in_pulsein_ring_overflow_still_restarts_timeout(fw):
    # 16 edges 0.5 ms apart inside one pulseIn: 8 stamps fit the ring, 8
    # overflow; the newest edge's time must still restart the timeout
    b, s, burst, tl, m2 = _burst_in_pulsein(fw, 16, 500 * US)
    # the 8 stamps that fit are reported with the ISR's count; a later
    # TLM_SPIKE would carry 17+, so the host sees the 8 lost stamps as a gap
    assert [n for _, _, n in tl] == list(range(1, 9))
    assert [v for _, v in m2] == [0, 1]
    assert s.falls[4] + 8 * MS <= m2[0][0] <= s.falls[4] + LONGEST_PASS
    assert 500 * MS - MILLIS_SLACK <= m2[1][0] - burst[-1] <= 500 * MS + MILLIS_SLACK + LONGEST_PASS


def test_spike_burst_1ms_apart_in_pulsein_all_reported(fw):
    b, s, burst, tl, m2 = _burst_in_pulsein(fw, 8, 1 * MS)
    assert [v for _, v in m2] == [0, 1]
    assert 500 * MS - MILLIS_SLACK <= m2[1][0] - burst[-1] <= 500 * MS + MILLIS_SLACK + LONGEST_PASS
    assert len(tl) == 8
    assert [n for _, _, n in tl] == list(range(1, 9))   # no gap in the count: none lost


# --------------------------------------------------------------- test build
def _synth(fw, image, mode, a, b_, step, run_ms=1500, readings=None):
    b = fw.romeo(image, exact_pulse=True)
    s = fw.Sonar(b, readings or [], after=2500 if readings is None else fw.NO_ECHO)
    rx = fw.UartRx(b, 0)
    s.run_until(50 * MS)
    payload = fw.P.pack_payload(fw.P.MsgType.CMD_SYNTH, mode, a, b_, step)
    frame = fw.P.encode_frame(fw.P.MsgType.CMD_SYNTH, 0, payload)
    end = fw.inject_bytes(b, 0, 50 * MS, frame)
    s.run_until(end + 200 * US)
    n_rises = len(s.rises)
    rx.take()
    s.run_until(end + run_ms * MS)
    return b, s, rx, n_rises, end


def test_synth_fixed_sends_value_without_echo(fw):
    b, s, rx, n_rises, end = _synth(fw, "romeo_ble_test", 1, 1234, 0, 0)
    sent = tofs(rx)
    # no trigger pulse once synthetic: readings replace the sensor
    assert len(s.rises) == n_rises
    assert [v for _, v in sent] == [1234] * len(sent) and len(sent) >= 5
    # same 60 ms ranging loop and maxHits: one TOF per 4 pings = 240 ms; each
    # ping starts at the first pass after its 60 ms, up to an idle pass late
    gaps = [y - x for (x, _), (y, _) in zip(sent, sent[1:])]
    assert all(240 * MS - 4 * MICROS_TICK <= g <= 240 * MS + 4 * MICROS_TICK + 4 * IDLE_PASS for g in gaps), gaps


def _triangle(a, b, step, n):
    v, up, out = a, True, []
    for _ in range(n):
        out.append(v)
        if up:
            v = min(v + step, b)
            up = v != b
        else:
            v = max(v - step, a)
            up = v == a
    return out


def _maxhits(readings):
    hits, first, out = 0, 0, []
    for m in readings:
        if hits == 0 or abs(m - first) > 120:
            first, hits = m, 1
        else:
            hits += 1
        if hits >= 4:
            out.append(first)
            hits = 0
    return out


def test_synth_triangle_values(fw):
    b, s, rx, n_rises, end = _synth(fw, "romeo_ble_test", 2, 1000, 1400, 30, run_ms=6000)
    assert len(s.rises) == n_rises
    got = [v for _, v in tofs(rx)]
    # the Synth values ping by ping, through the same maxHits filter
    seq = _triangle(1000, 1400, 30, 100)
    assert seq[:16] == [1000, 1030, 1060, 1090, 1120, 1150, 1180, 1210, 1240, 1270, 1300, 1330, 1360,
                        1390, 1400, 1370]
    expected = _maxhits(seq)
    assert len(got) >= 20
    assert got == expected[: len(got)]


def test_synth_mode0_returns_to_sensor(fw):
    b = fw.romeo("romeo_ble_test", exact_pulse=True)
    s = fw.Sonar(b, [], after=2500)
    rx = fw.UartRx(b, 0)
    s.run_until(50 * MS)
    P = fw.P
    f1 = P.encode_frame(P.MsgType.CMD_SYNTH, 0, P.pack_payload(P.MsgType.CMD_SYNTH, 1, 777, 0, 0))
    f0 = P.encode_frame(P.MsgType.CMD_SYNTH, 1, P.pack_payload(P.MsgType.CMD_SYNTH, 0, 0, 0, 0))
    fw.inject_bytes(b, 0, 50 * MS, f1)
    s.run_until(700 * MS)
    n = len(s.rises)
    fw.inject_bytes(b, 0, 700 * MS, f0)
    s.run_until(1500 * MS)
    vals = [v for _, v in tofs(rx)]
    assert 777 in vals and vals[-1] == 2500
    assert len(s.rises) > n + 10  # trigger pulses again


def test_production_build_ignores_cmd_frames(fw):
    # same CMD_SYNTH fixed 1234 to the production image: it keeps pinging
    # and sends the sensor's 2500
    b, s, rx, n_rises, end = _synth(fw, "romeo_ble", 1, 1234, 0, 0)
    vals = [v for _, v in tofs(rx)]
    assert len(s.rises) >= n_rises + 20
    assert vals and set(vals) == {2500}


# ------------------------------------------------------------ ROMEO_STATUS
def _status_frames(rx):
    return [(t, m.fields()) for t, m in rx.take() if m.type == 0x04]


def test_romeo_status_every_5s_reports_its_own_drops(fw):
    """ROMEO_STATUS carries the Romeo's drop counters (so none of its losses is
    silent): a CMD frame a production build ignores, a corrupted frame, a
    truncated one."""
    b = fw.romeo("romeo_ble")
    s = fw.Sonar(b, [], after=2500)
    rx = fw.UartRx(b, 0)
    s.run_until(20 * MS)
    good = fw.P.encode_frame(fw.P.MsgType.CMD_TELEMETRY, 0, b"\x01")
    bad = bytearray(good)
    bad[4] ^= 0x01                                   # payload bit flip: CRC fails
    t = fw.inject_bytes(b, 0, 30 * MS, good)         # ignored by production
    t = fw.inject_bytes(b, 0, t + 5 * MS, bytes(bad))
    fw.inject_bytes(b, 0, t + 5 * MS, good[:3])      # then silence: truncated
    s.run_until(10_100 * MS)
    st = _status_frames(rx)
    assert len(st) == 2                              # at ~5 s and ~10 s
    assert 5000 * MS <= st[0][0] <= 5000 * MS + 20 * MS
    tx_dropped, rx_bad, cmd_ignored, stamps_lost, rx_lost, failsafe_stops = st[-1][1]
    assert (tx_dropped, rx_bad, cmd_ignored, stamps_lost) == (0, 2, 1, 0)
    # no heartbeat ever: stopped once by the fail-safe, at 1 s
    assert failsafe_stops == 1 and rx_lost == 0


def test_failsafe_stops_without_heartbeats_and_resumes_on_the_next(fw):
    """The host's heartbeats stop at 1 s: both motors stop HOST_SILENCE_STOP_MS
    (1000 ms) after the last one, whatever the state; the next heartbeat
    starts the robot forward again; each stop is counted (ROMEO_STATUS);
    gaps in the bridge's frame SEQ are counted as rx_lost."""
    R = fw.Romeo
    b = fw.romeo("romeo_ble")    # a production build: the fail-safe is in every build
    s = fw.Sonar(b, [], after=2500)
    rx = fw.UartRx(b, 0)
    seq = fw.inject_heartbeats(b, 0, 50 * MS, 1000 * MS)   # last at 950 ms
    s.run_until(500 * MS)
    b.take_pin_events()
    seq += 5                                                 # 5 frames lost on the way
    fw.inject_heartbeats(b, 0, 3000 * MS, 3300 * MS, seq0=seq)
    s.run_until(5_100 * MS)
    ev = b.take_pin_events()
    pwm1 = [(e.t_ns, e.value) for e in ev if e.pin == R.M1_PWM and e.kind == 1]   # analogWrite duty
    pwm2 = [(e.t_ns, e.value) for e in ev if e.pin == R.M2_PWM and e.kind == 1]
    stops = [t for t, v in pwm1 if v == 0]
    assert len(stops) == 2 and len([t for t, v in pwm2 if v == 0]) == 2
    for stop, last_hb in zip(stops, (950 * MS, 3200 * MS)):
        last_hb += 8 * fw.LINK_BYTE_NS   # its last byte
        # the silence, or sooner the uplink lag: the last ToF it acknowledged
        # was sent up to one ToF period (4 pings) before it
        early = 4 * 60 * MS
        assert last_hb + 1000 * MS - early - MILLIS_SLACK <= stop <= last_hb + 1000 * MS + MILLIS_SLACK + LONGEST_PASS
    starts = [t for t, v in pwm1 if v != 0]
    assert len(starts) == 1 and 3000 * MS < starts[0] <= 3000 * MS + 9 * fw.LINK_BYTE_NS + LONGEST_PASS
    st = _status_frames(rx)
    assert st and st[-1][1][5] == 2 and st[-1][1][4] == 5   # failsafe_stops, rx_lost


def test_romeo_status_counts_spike_stamps_lost_to_a_full_ring(fw):
    b, s, burst, tl, m2 = _burst_in_pulsein(fw, 16, 500 * US)
    rx = fw.UartRx(b, 0)
    s.run_until(5_100 * MS)
    st = _status_frames(rx)
    assert st and st[-1][1][3] == 8                  # 16 edges, 8 stamps fitted the ring


def test_a_rebooted_bridge_restarts_the_frame_sequence_without_a_false_loss(fw):
    """BRIDGE_HELLO (the bridge booted) restarts the Romeo's tracking of the
    bridge's frame SEQ: its SEQ 0 again after 10 frames is not 245 lost."""
    b = fw.romeo("romeo_ble")
    s = fw.Sonar(b, [], after=2500)
    rx = fw.UartRx(b, 0)
    fw.inject_heartbeats(b, 0, 50 * MS, 1050 * MS)                       # SEQ 0..9
    hello = fw.P.encode_frame(fw.P.MsgType.BRIDGE_HELLO, 0, bytes([fw.P.VERSION]))
    fw.inject_bytes(b, 0, 1100 * MS, hello)                              # the bridge rebooted: SEQ 0
    fw.inject_heartbeats(b, 0, 1150 * MS, 5100 * MS, seq0=1)
    s.run_until(5_100 * MS)
    st = _status_frames(rx)
    assert st and st[-1][1][4] == 0 and st[-1][1][5] == 0               # rx_lost 0, no fail-safe stop
