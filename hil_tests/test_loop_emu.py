"""Closed-loop scenarios that need the emulator's ground truth (pins, the
arena, the event trace): spike delivery timing, E3, E4, faults, determinism."""
from __future__ import annotations


import pytest

from rtod_emu.scenario import Scenario
from rtod_link.trace import Kind

NS = 1_000_000


def _pulses(trace):
    return [t for t, _ in trace.of(Kind.SPIKE_PULSE)]


def _host_spikes(trace):
    return [t for t, _ in trace.of(Kind.HOST_SPIKE)]


@pytest.mark.emu_only(reason="reads the spike-line pulse instants from the emulator's event trace")
def test_spike_delivery_latency_and_no_loss_on_nominal_links(make_rig):
    """host output spike -> UDP -> bridge -> spike line -> Romeo pin: every
    spike arrives, each within the budget the link settings imply."""
    rig = make_rig("e1_threshold", duration_s=60.0, telemetry=1, synth={"a": 1177})
    rig.run_for(60.0)
    emu = rig.emu
    host = _host_spikes(emu.trace)
    pulses = _pulses(emu.trace)
    assert len(host) > 800
    assert len(pulses) == len(host), "nominal links lose no spike"
    udp = emu.scn.links["udp"]
    lat_min = (udp["latency_ms"] - udp["jitter_ms"]) * NS
    lat_max = (udp["latency_ms"] + udp["jitter_ms"]) * NS
    # budget: network latency + the bridge's loop (a pass of its loop()) +
    # queueing behind a previous pulse (width 50 us + gap 50 us per spike
    # already waiting); pulses are paired with spikes in order (UDP may
    # reorder by jitter, so compare sorted sequences)
    lat = [p - h for h, p in zip(sorted(host), sorted(pulses))]
    assert min(lat) >= lat_min
    assert max(lat) <= lat_max + 200_000
    # the Romeo's ISR saw every pulse (TLM_SPIKE telemetry counts them)
    isr = rig.telemetry_records("TLM_SPIKE")
    assert len(isr) >= len(pulses) - 3   # the last few may still be in flight at the end
    assert emu.summary()["drops"]["spike_line_lost_short"] == 0


def resend_synth(rig, tof_us):
    """Commands have no acknowledgement (a lossy link may eat the start
    command): send it again after the first second, as `rtod host` does
    once it hears the robot."""
    rig.run_for(1.0)
    rig.synth_fixed(tof_us)


@pytest.mark.emu_only(reason="reads the emulator's own link counters (the injected losses)")
def test_udp_loss_and_jitter_are_counted_and_the_robot_still_turns(make_rig):
    rig = make_rig("e1_threshold", duration_s=20.0, synth={"a": 1177},
                   links={"udp": {"latency_ms": 5.0, "jitter_ms": 3.0, "loss": 0.2}})
    resend_synth(rig, 1177)
    rig.run_for(19.0)
    s = rig.emu.summary()
    lost = sum(c["lost"] for c in s["drops"]["udp"].values())
    assert lost > 0
    host_out = s["output_spikes"]
    assert 0 < s["spike_pulses"] < host_out          # some spikes lost on the way down
    assert s["turns"] >= 1
    # the host's sequence tracking saw the uplink losses as gaps
    assert s["drops"]["host_link"]["lost"] > 0


@pytest.mark.emu_only(reason="reads the emulator's own link counters (the injected duplicates)")
def test_udp_duplicates_and_reordering_are_dropped_by_both_ends(make_rig):
    rig = make_rig("e1_threshold", duration_s=20.0, synth={"a": 1177},
                   links={"udp": {"latency_ms": 4.0, "jitter_ms": 2.0, "duplicate": 0.2, "reorder": 0.1}})
    rig.run_for(20.0)
    s = rig.emu.summary()
    host = s["drops"]["host_link"]
    assert host["duplicate"] > 0                       # robot -> host duplicates dropped by the host
    assert s["drops"]["bridge"]["udp_rejected"] > 0    # host -> robot duplicates/stale dropped by the bridge
    # every output spike still made exactly one pulse: duplicates never double a spike
    assert s["spike_pulses"] <= s["output_spikes"]
    assert s["spike_pulses"] >= 0.9 * s["output_spikes"]


def test_uart_bit_flips_are_caught_by_the_crc_and_the_loop_keeps_working(make_rig, rig_target):
    """On both emulator targets (the UART is emulated in `rtod emu` too);
    asserted through what the host hears: the bridge's own counters, the
    ToF values and the output spikes (on emu also the fault count and the
    turns)."""
    if rig_target == "bench":
        pytest.skip("injects bit flips on the emulated Romeo -> HUZZAH32 wire")
    rig = make_rig("e1_threshold", duration_s=20.0, synth={"a": 1177}, links={"uart": {"flip": 0.02}})
    # a 2 % bit-flip rate loses about one command frame in five on the way
    # to the Romeo (and, in real time, which one is not repeatable): repeat
    # the idempotent commands until the Romeo acts on them
    for _ in range(8):
        rig.run_for(1.0)
        if 1177 in [v for _, v in rig.tof_received()]:
            break
        rig.synth_fixed(1177)
    rig.run_for(14.0)
    st = rig.robot_status()
    assert st["bridge"]["uart_bad"] > 0                # the bridge's decoder rejected the corrupted frames
    tofs = [v for _, v in rig.tof_received()]
    assert set(tofs) <= {1177, 5883}                   # no corrupted value got through
    assert len(rig.output_spikes_ms()) > 50
    if rig.emu is not None:                            # the fault model's own count, the motors' ground truth
        s = rig.emu.summary()
        assert s["drops"]["uart_romeo_to_huzzah32"]["flipped"] > 0 and s["turns"] >= 1


def test_e3_object_appearing_at_25cm_reaction_is_quick_and_bounded(make_rig, rig_target):
    """On both emulator targets: the rig's times count from the robot's
    start on every target, so the profile's instants hold on emu-rt too."""
    if rig_target == "bench":
        pytest.skip("the object is the emulator's distance profile")
    rig = make_rig("e3_appear")
    rig.run_for(Scenario.load("e3_appear").duration_s)
    out_ms = rig.output_spikes_ms()
    appear = [(1000, 3000), (5000, 7000)]
    for t_on, t_off in appear:
        during = [t for t in out_ms if t_on <= t < t_off + 600]
        assert during, f"output while the object is there ({t_on} ms)"
        # reaction bound: one ping period (60 ms) + 4 maxHits readings
        # (240 ms) + UART frame and UDP (~10 ms) + two injector spikes at
        # the 25 cm ISI (~63 ms each) + synapse and membrane (~10 ms)
        assert during[0] - t_on <= 450
        # output ISIs lie between about the input ISI and twice it
        inj = [t for t in rig.injected_ms() if t_on + 500 <= t < t_off]
        in_isi = (inj[-1] - inj[0]) / (len(inj) - 1)
        steady = [t for t in during if t_on + 500 <= t < t_off]
        isis = [b - a for a, b in zip(steady, steady[1:])]
        assert isis
        assert 0.9 * in_isi <= min(isis) and max(isis) <= 2.1 * in_isi
    # silent once it has gone (after the 500 ms turn timeout has no role here:
    # silence is the host's output)
    assert not [t for t in out_ms if 3800 <= t < 5000]
    assert not [t for t in out_ms if 7800 <= t]


@pytest.mark.emu_only(reason="collisions are the arena model's ground truth (and 120 s of real time)")
def test_e4_arena_detects_walls_and_turns_without_colliding(make_rig):
    rig = make_rig("e4_arena")
    s = rig.emu.run()
    assert s["sim_time_s"] == pytest.approx(120.0)
    assert s["collisions"] == 0
    assert s["turns"] >= 5
    # both boards' own counters (ROMEO_STATUS, BRIDGE_STATUS): nothing dropped
    assert set(s["drops"]["romeo"].values()) == {0}
    # not_sent: the Romeo's boot TLM_HELLO, which comes before the host's
    # session is open (nobody to send it to yet)
    assert {k: v for k, v in s["drops"]["bridge"].items() if k != "not_sent"} == dict.fromkeys(
        (k for k in s["drops"]["bridge"] if k != "not_sent"), 0)
    assert s["drops"]["bridge"]["not_sent"] <= 1
    assert s["output_spikes"] > 0
    # the robot went places: its path covers a good part of the pen
    assert s["pings"] > 1500


@pytest.mark.emu_only(reason="compares event traces of virtual-time runs (determinism)")
def test_same_seed_same_trace_different_seed_different_trace(make_rig):
    a = make_rig("e4_arena", duration_s=15.0)
    b = make_rig("e4_arena", duration_s=15.0)
    c = make_rig("e4_arena", duration_s=15.0, seed=99)
    for r in (a, b, c):
        r.emu.run()
    assert a.emu.trace.records == b.emu.trace.records
    assert len(a.emu.trace.records) > 100
    assert a.emu.trace.records != c.emu.trace.records


@pytest.mark.emu_only(reason="writes and reads back the emulator's event trace")
def test_trace_files_roundtrip(make_rig, tmp_path):
    from rtod_link.trace import read_can

    r = make_rig("e1_threshold", duration_s=3.0)
    r.emu.run()
    r.emu.trace.write_can(tmp_path / "t.asc")
    r.emu.trace.write_tsv(tmp_path / "t.tsv")
    back = read_can(tmp_path / "t.asc")
    assert [(k, d) for _, k, d in back] == [(k, d) for _, k, d in r.emu.trace.sorted()]
    r.emu.trace.write_can(tmp_path / "t.blf")
    blf = read_can(tmp_path / "t.blf")
    assert [(k, d) for _, k, d in blf] == [(k, d) for _, k, d in r.emu.trace.sorted()]
    assert all(abs(a[0] - b[0]) < 2_000 for a, b in zip(blf, r.emu.trace.sorted()))
    lines = (tmp_path / "t.tsv").read_text().splitlines()
    assert lines[0] == "t_ns\tkind\tdata" and len(lines) == len(back) + 1
