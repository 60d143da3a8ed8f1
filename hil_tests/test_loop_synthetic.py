"""Closed-loop scenarios driven by synthetic ToF (the original bench method):
they run unchanged on every target (--target emu | emu-rt | bench)."""
from __future__ import annotations

US_PER_CM = 58.83
NEAR_US = int(20 * US_PER_CM)   # 20 cm: well inside the firing range
FAR_US = 5883                   # 100 cm: must never fire


def test_near_distance_fires_far_distance_is_silent(make_rig):
    rig = make_rig("e1_threshold", synth={"mode": "sensor"})
    rig.wait_ready()
    assert rig.output_spikes_ms() == [], "no output before any near ToF"
    rig.synth_fixed(NEAR_US)
    rig.run_for(3.0)
    near = rig.output_spikes_ms()
    assert len(near) >= 10
    assert any(t == NEAR_US for _, t in rig.tof_received())
    rig.synth_fixed(FAR_US)
    rig.run_for(1.0)                # the far ToF reaches the host and the injector slows
    t_far = rig.host_ms
    rig.run_for(3.0)
    assert [t for t in rig.output_spikes_ms() if t >= t_far] == []


def test_turn_timeout_500ms_through_the_whole_loop(make_rig):
    """Spikes make the Romeo turn right; it goes forward again 500 ms after
    the last spike it received (its own millis from TLM telemetry)."""
    rig = make_rig("e1_threshold", synth={"mode": "sensor"})
    rig.wait_ready()
    rig.telemetry(0x03)             # spikes + motor changes
    rig.synth_fixed(NEAR_US)
    rig.run_for(2.5)
    rig.synth_fixed(FAR_US)
    rig.run_for(2.5)
    spikes = [v for _, _, v in rig.telemetry_records("TLM_SPIKE")]   # (millis, micros, count)
    motor = [v for _, _, v in rig.telemetry_records("TLM_MOTOR")]    # (state, millis)
    assert len(spikes) >= 10, "the Romeo's ISR saw the spikes"
    counts = [n for _, _, n in spikes]
    assert counts == list(range(counts[0], counts[0] + len(counts))), "no telemetry lost"
    turn_starts = [ms for st, ms in motor if st == 1]
    forwards = [ms for st, ms in motor if st == 0]
    assert turn_starts, "the robot turned"
    first_spike_ms = spikes[0][0]
    assert 0 <= turn_starts[0] - first_spike_ms <= 10, "turn starts on the first spike"
    resumed = [ms for ms in forwards if ms > turn_starts[0]]
    assert resumed, "forward again after the spikes stopped"
    last_spike_ms = max(ms for ms, _, _ in spikes if ms < resumed[0])
    # bound: the main loop notices the timeout at its next pass; the longest
    # pass is a ping (pulseIn timeout 8 ms) plus a few ms of loop work
    assert 500 <= resumed[0] - last_spike_ms <= 512


def test_e2_rate_falls_with_distance_silent_above_threshold(make_rig):
    rig = make_rig("e1_threshold", synth={"mode": "sensor"})
    rig.wait_ready()
    t0 = rig.host_ms
    rig.synth_triangle(60, 3000, 20)   # up 8.8 s, down 8.8 s (60 ms pings)
    rig.run_for(18.0)
    tofs = [(t, v) for t, v in rig.tof_received() if t >= t0]
    out = [t for t in rig.output_spikes_ms() if t >= t0]
    assert max(v for _, v in tofs) >= 2900, "the ramp reached its far end"

    def tof_at(t):
        cur = FAR_US
        for tt, v in tofs:
            if tt > t:
                break
            cur = v
        return cur

    at_spike = [tof_at(t) for t in out]
    assert at_spike, "the near part of the ramp fires"
    # silent above the threshold ToF (E1 finds ~39 cm = ~2290 us)
    assert max(at_spike) < 2500
    # output rate (spikes per ToF message interval) falls as distance grows
    def rate(lo, hi):
        n_msgs = sum(1 for _, v in tofs if lo <= v < hi)
        return sum(1 for v in at_spike if lo <= v < hi) / max(1, n_msgs)
    assert rate(60, 700) > rate(1400, 2100) > 0
    # it resumes on the way back down
    t_peak = max(tofs, key=lambda p: p[1])[0]
    assert any(t > t_peak for t in out)


def test_boards_say_who_they_are_on_the_link_and_the_console(make_rig):
    """CMD_HELLO: the bridge answers BRIDGE_IDENT (and logs it on its
    console), the Romeo TLM_IDENT; the ids are this tree's builds."""
    import pytest

    from rtod_link import protocol
    from rtod_tools.rig import check_firmware

    rig = make_rig("e1_threshold", synth={"mode": "sensor"})
    rig.wait_ready()
    got = rig.identify()
    assert got["romeo"]["build"] == "test" and got["romeo"]["proto"] == protocol.VERSION
    assert got["huzzah32"]["wifi_mode"] == "ap"
    ids = check_firmware(rig, "romeo_ble_test", got)
    assert int(ids["huzzah32"], 16) == got["huzzah32"]["firmware_id"]
    tof = rig.expect_frame("TOF", timeout_s=1.0)
    assert tof.values[0] == FAR_US
    if rig.target == "bench" and getattr(rig, "console", None) is None:
        pytest.skip("no --rig-console: the HUZZAH32's console is not read")
    m = rig.expect_console(r"ev=ident fw=huzzah32 id=([0-9a-f]{8})", timeout_s=2.0)
    assert int(m.group(1), 16) == got["huzzah32"]["firmware_id"]
