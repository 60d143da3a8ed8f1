"""The paper's experiments beyond one point (system.md E2, E3) and WiFi
stalls against the 500 ms turn timeout, on the lockstep emulator: the
expected shape, asserted (the exact traces are the trace oracle's job).

- e3_distances: an object at 15, 20, 30, 38, 45 cm in turn;
- e2_jumps: abrupt jumps between near, far and nothing;
- wifi_stall: stalls of 300 ms and 800 ms while the robot turns.
"""
from __future__ import annotations

import statistics

import pytest

from rtod_tools.cosim import LockstepRig
from rtod_emu.scenario import Scenario
from rtod_host.encoder import isi_ticks
from rtod_link.trace import Kind

pytestmark = pytest.mark.emu_only(reason="runs LockstepRig itself and reads its event trace (virtual time)")
MS = 1_000_000


@pytest.fixture
def run(rig_fast_forward, rig_scenario_overrides):
    """run(name, **overrides) -> (scenario, finished LockstepRig)."""
    def _run(name: str, **over):
        scn = Scenario.load(name).with_overrides(**{**over, **rig_scenario_overrides})
        rig = LockstepRig(scn, trace=True, fast_forward=rig_fast_forward)
        rig.run()
        return scn, rig
    return _run


def windows(scn):
    """(start ms, end ms, cm or None) of each step of the scenario's profile."""
    pts = scn.profile_points() + [(scn.duration_s, None)]
    return [(round(t0 * 1000), round(t1 * 1000), cm) for (t0, cm), (t1, _) in zip(pts, pts[1:])]


def reaction_bound_ms(isi_in_ms: float) -> float:
    """First output after the object appears, at most: a ping period to
    start a reading (60 ms), the 4 consistent maxHits readings (240 ms), UART
    frame + UDP (~10 ms), two injector spikes at the input ISI (the first one
    rarely suffices), synapse delay and membrane rise (~10 ms)."""
    return 60 + 240 + 10 + 2 * isi_in_ms + 10


def test_e3_several_distances_output_isi_grows_with_distance_and_stops_beyond_threshold(run):
    scn, rig = run("e3_distances")
    out, inj, tof_t, tof_us = (list(rig.host.out_t), list(rig.host.inj_t), list(rig.host.tof_t),
                               list(rig.host.tof_us))
    medians = {}
    for t0, t1, cm in windows(scn):
        if cm is None:
            # silent once the object has gone (the last near ToF holds until
            # four far readings agree: ~300 ms)
            assert not [t for t in out if t0 + 500 <= t < t1], f"output with nothing there at {t0} ms"
            continue
        during = [t for t in out if t0 <= t < t1 + 300]
        if cm >= 45:
            assert not [t for t in out if t0 + 500 <= t < t1 + 500], "no output beyond the threshold"
            continue
        tof = [us for t, us in zip(tof_t, tof_us) if t0 + 400 <= t < t1]
        isi_in = isi_ticks(statistics.median(tof))
        assert during, f"output at {cm} cm"
        assert during[0] - t0 <= reaction_bound_ms(isi_in), f"reaction at {cm} cm"
        steady = [t for t in during if t0 + 700 <= t < t1]
        isis = [b - a for a, b in zip(steady, steady[1:])]
        assert isis, f"a steady output train at {cm} cm"
        # the injector really ran at that ISI
        inj_w = [t for t in inj if t0 + 700 <= t < t1]
        assert statistics.median([b - a for a, b in zip(inj_w, inj_w[1:])]) == pytest.approx(isi_in, abs=1)
        # E3: output ISIs between about the input ISI and twice it, while
        # well below the threshold; nearer it the neuron needs more inputs
        assert min(isis) >= 0.9 * isi_in
        if cm <= 30:
            assert max(isis) <= 2.1 * isi_in, f"{cm} cm: output ISIs {isis} vs input {isi_in} ms"
        medians[cm] = statistics.median(isis)
    assert list(medians) == [15.0, 20.0, 30.0, 38.0]
    assert list(medians.values()) == sorted(medians.values()) and len(set(medians.values())) == 4


def test_e2_abrupt_jumps_rate_falls_with_distance_silent_above_threshold_and_resumes(run):
    scn, rig = run("e2_jumps")
    out, tof_t, tof_us = list(rig.host.out_t), list(rig.host.tof_t), list(rig.host.tof_us)
    rate = {}
    for t0, t1, cm in windows(scn):
        late = [t for t in out if t0 + 500 <= t < t1]
        if cm is None or cm >= 45:
            assert not late, f"silent at {cm} cm (from 500 ms after the jump)"
            continue
        isi_in = isi_ticks(statistics.median([us for t, us in zip(tof_t, tof_us) if t0 + 400 <= t < t1]))
        after = [t for t in out if t >= t0]
        assert after and after[0] - t0 <= reaction_bound_ms(isi_in), f"resumes after the jump to {cm} cm"
        rate.setdefault(cm, []).append(len(late) / ((t1 - t0 - 500) / 1000))
    assert sorted(rate) == [10.0, 15.0, 25.0]
    r10, r15, r25 = (statistics.mean(rate[c]) for c in (10.0, 15.0, 25.0))
    assert r10 > r15 > r25 > 0
    # the same distance gives the same rate whatever came before the jump;
    # the ToF read at 10 cm varies by the ISR time pulseIn does not count
    # (572..589 us, as on the AVR: docs/fidelity.md), so within 5 %
    assert rate[10.0][0] == pytest.approx(rate[10.0][1], rel=0.05)


def _motor(rig):
    return [(t, d[0]) for t, d in rig.trace.of(Kind.MOTOR)]       # 0 forward, 1 turn right


def test_wifi_stalls_across_the_500_ms_turn_timeout(run):
    scn, rig = run("wifi_stall")
    (s1, d1), (s2, d2) = [(round(t * 1000), ms) for t, ms in scn.links["udp"]["stalls"]]
    assert d1 < 500 < d2
    motor = _motor(rig)
    pulses = [t / MS for t, _ in rig.trace.of(Kind.SPIKE_PULSE)]
    first_turn = next(t / MS for t, st in motor if st == 1)
    # short stall: no spike for ~300 ms, less than the timeout: it keeps turning
    assert not [t for t in pulses if s1 + 5 <= t < s1 + d1]
    assert not [t for t, st in motor if st == 0 and first_turn < t / MS < s2]
    # long stall: forward 500 ms after the last spike that got through (the
    # Romeo's millis() moves in 1.024 ms steps: +-5 ms) ...
    last = max(t for t in pulses if t < s2 + 5)
    fwd = [t / MS for t, st in motor if st == 0 and t / MS > first_turn]
    assert 495 <= fwd[0] - last <= 505 and fwd[0] < s2 + d2
    # ... then the uplink fail-safe (protocol 3): no ToF got through for
    # HOST_SILENCE_STOP_MS counted from the last one the host acknowledged,
    # up to a ToF period (240 ms) before the 800 ms stall: a short stop, the
    # motors back with the first acknowledgement after it
    stops = [t / MS for t, st in motor if st == 2]
    assert len(stops) == 1 and s2 + d2 - 240 <= stops[0] < s2 + d2
    # (the held ToFs reach the host at the stall's end, its next heartbeat
    # on the 100 ms grid acknowledges them)
    assert len(fwd) == 2 and s2 + d2 <= fwd[1] <= s2 + d2 + 120
    # ... and turning again at the first spike once the motors run again
    again = [t / MS for t, st in motor if st == 1 and t / MS > fwd[0]]
    assert again and fwd[1] <= again[0] <= fwd[1] + 30
    # held, not lost: the network lost nothing, and the spikes held by the long
    # stall arrive in one burst right after it
    assert sum(c["lost"] for c in rig.summary()["drops"]["udp"].values()) == 0
    assert len([t for t in pulses if s2 + d2 <= t < s2 + d2 + 10]) >= 3


def test_without_the_stalls_the_robot_never_drives_on(run):
    scn, rig = run("wifi_stall", links={"udp": {"stalls": []}})
    motor = _motor(rig)
    first_turn = next(t for t, st in motor if st == 1)
    assert not [t for t, st in motor if st == 0 and t > first_turn]
