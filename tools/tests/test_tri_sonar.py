"""The three-sonar robot (robot.model = "tri_sonar", firmware/romeo_multi,
the network replicated per sensor): it turns away from the side that sees
the obstacle, both ways, and drives arenas it was not tuned on without a
collision; its pieces (the multi-sonar protocol extension, the rate code
per sonar, the side lines into the Romeo) each do what docs/protocol.md
"Several sonars" says."""
from __future__ import annotations

import struct

import pytest

from rtod_emu.scenario import Scenario, ScenarioError
from rtod_host.encoder import Injector, SonarInjectors
from rtod_link.protocol import SONAR_EXT_VERSION, SONAR_LEFT, SONAR_RIGHT, MsgType, pack_payload, unpack_payload
from rtod_link.trace import Kind
from rtod_tools.cosim import LockstepRig


def _run(scn: Scenario) -> tuple[dict, LockstepRig]:
    rig = LockstepRig(scn, trace=True)
    rig.run()
    return rig.summary(), rig


def test_e5_corridor_turns_both_ways_without_a_collision():
    """Reduced from the shipped 300 s (the must-show runs seeds 1-3 for 300 s)."""
    s, rig = _run(Scenario.load("e5_corridor").with_overrides(duration_s=60.0))
    assert s["firmware"] == "romeo_multi"
    assert s["collisions"] == 0
    assert s["turns_left"] >= 1 and s["turns_right"] >= 1
    assert s["losses_total"] == 0 and s["failsafe_stops"] == 0
    # every sonar's ToFs reached the host, each with its index
    sonars = {d[5] for t, k, d in rig.trace.records if k == Kind.HOST_RX and d[0] == MsgType.TOF_SONAR}
    assert sonars == {0, 1, 2}
    # and the host's output spikes went back with the sonar as their neuron
    neurons = {d[4] for t, k, d in rig.trace.records if k == Kind.HOST_SPIKE}
    assert neurons <= {0, 1, 2} and len(neurons) >= 2


def _arena_scenario(tmp_path, name: str, body: str) -> Scenario:
    """A scenario file outside the rig, as a user writes one."""
    p = tmp_path / f"{name}.toml"
    p.write_text(f'name = "{name}"\nduration_s = 120.0\nseed = 3\n\n[robot]\nmodel = "tri_sonar"\n{body}')
    return Scenario.load(p)


ARENAS = {
    # a square pen with a pillar in the middle and a box in a corner
    "pen": 'x = 0.6\ny = 0.6\nheading_deg = 35.0\n\n[arena.walled]\nwidth = 2.5\nheight = 2.5\n\n'
           '[[arena.boxes]]\ncx = 1.25\ncy = 1.25\nw = 0.35\nh = 0.35\nangle_deg = 15.0\n\n'
           '[[arena.boxes]]\ncx = 2.2\ncy = 0.3\nw = 0.3\nh = 0.3\n',
    # an L of walls: a long room with boxes along one side, a slanted one ahead
    "hall": 'x = 0.5\ny = 0.5\nheading_deg = -10.0\n\n[arena.walled]\nwidth = 4.0\nheight = 1.6\n\n'
            '[[arena.boxes]]\ncx = 1.5\ncy = 0.2\nw = 0.4\nh = 0.25\n\n'
            '[[arena.boxes]]\ncx = 2.5\ncy = 1.35\nw = 0.5\nh = 0.3\nangle_deg = 20.0\n\n'
            '[[arena.boxes]]\ncx = 3.4\ncy = 0.6\nw = 0.3\nh = 0.3\nangle_deg = 45.0\n\n'
            '[sensor]\nnoise_std_us = 20.0\n',
}


@pytest.mark.parametrize("arena", sorted(ARENAS))
def test_a_scenario_of_its_own_with_the_tri_sonar_robot_drives_120_s_without_a_collision(arena, tmp_path):
    s, _ = _run(_arena_scenario(tmp_path, arena, ARENAS[arena]))
    assert s["sim_time_s"] == pytest.approx(120.0)
    assert s["collisions"] == 0
    assert s["turns_left"] + s["turns_right"] >= 2   # it met the walls and turned away


def test_the_robot_model_picks_its_firmware_and_network(tmp_path):
    scn = _arena_scenario(tmp_path, "pick", 'x = 1.0\ny = 1.0\n\n[arena.walled]\nwidth = 2.0\nheight = 2.0\n')
    assert scn.firmware == "romeo_multi"
    assert scn.host["backend"] == "pynn-rtod" and scn.host["network"] == "tri_sonar.py"   # the rig's own
    with pytest.raises(ScenarioError, match="runs firmware 'romeo_multi'"):
        Scenario.from_dict({"robot": {"model": "tri_sonar"}, "firmware": "romeo_ble_test"})
    with pytest.raises(ScenarioError, match="no such robot"):
        Scenario.from_dict({"robot": {"model": "hexapod"}})


def test_the_multi_sonar_messages_round_trip():
    p = pack_payload(MsgType.TOF_SONAR, 1177, 42, SONAR_RIGHT)
    assert p == struct.pack("<HHB", 1177, 42, 2) and unpack_payload(MsgType.TOF_SONAR, p) == (1177, 42, 2)
    assert unpack_payload(MsgType.TLM_SONARS, bytes([SONAR_EXT_VERSION, 3])) == (1, 3)


def test_the_romeo_announces_its_sonars_and_tags_every_tof():
    """On the Romeo's UART: TLM_SONARS after the boot TLM_HELLO (which, like
    it, reaches no host: no session is open yet), TOF_SONAR for every ToF,
    no plain TOF; a CMD_HELLO is answered with TLM_IDENT and TLM_SONARS,
    and the host keeps it."""
    scn = Scenario.load("e5_corridor").with_overrides(duration_s=8.0)
    rig = LockstepRig(scn, trace=True)
    rig.run()
    up = [d[0] for t, k, d in rig.trace.sorted() if k == Kind.UART_UP]
    assert up[0] == MsgType.TLM_HELLO and up[1] == MsgType.TLM_SONARS
    assert MsgType.TOF not in up and up.count(MsgType.TOF_SONAR) >= 10
    assert rig.host.link.sonars is None
    rig = LockstepRig(scn, trace=True, commands=[(3000, "send_hello", ())])
    rig.run()
    assert rig.host.link.sonars == (SONAR_EXT_VERSION, 3)


def test_sonar_injectors_are_one_rate_code_per_sonar():
    bank = SonarInjectors(3)
    one = [Injector() for _ in range(3)]
    bank.set_tof(300, SONAR_LEFT)
    one[SONAR_LEFT].set_tof(300)
    fired = []
    for T in range(0, 2500):
        if bank.tick(T):
            fired.append((T, list(bank.fired)))
        want = [i for i, inj in enumerate(one) if inj.tick(T)]
        assert bank.fired == want
    assert bank.spikes == sum(i.spikes for i in one)
    assert sum(1 for _, f in fired if SONAR_LEFT in f) > 100   # 300 us: a 4 ms ISI
    assert bank.next_spike_ms() == min(i.next_spike_ms() for i in one)
    with pytest.raises(ValueError, match="sonar 3 outside"):
        bank.set_tof(100, 3)


def test_the_host_sends_each_spike_with_its_sonar():
    """A right sonar close to a wall: only output neuron 2 fires, and the
    SPIKE datagrams carry neuron 2 (the bridge's side code: turn left)."""
    from rtod_host.link import MemoryTransport, RobotLink
    from rtod_host.pynn.hosted import ScriptBackend
    from rtod_host.runtime import HostStack
    from rtod_host.snn.registry import RIG_NETWORKS

    backend = ScriptBackend(script=str(RIG_NETWORKS / "tri_sonar.py"))
    try:
        assert backend.sonars == 3
        stack = HostStack(RobotLink(MemoryTransport(), ("127.0.0.2", 8888)), backend, send_spikes=False)
        assert isinstance(stack.injector, SonarInjectors)
        stack.injector.set_tof(600, SONAR_RIGHT)   # ~10 cm
        for _ in range(3000):
            stack.tick()
        assert len(stack.out_t) > 10
        assert set(stack.out_neuron) == {SONAR_RIGHT}
    finally:
        backend.close()


def test_the_side_lines_choose_the_turn_on_the_romeo():
    """romeo_multi on its own: a spike with the side lines at 2 (right sonar)
    turns left (M1 DIR low), at 1 (left) or 0 (centre) right (M2 DIR low)."""
    from rtod_emu import firmware_config
    from rtod_emu.board import Board

    c = firmware_config.constants("romeo_multi")
    b = Board("romeo_multi", name="tri-sides")
    ms = 1_000_000
    # the host's heartbeats keep the fail-safe from stopping the motors
    from rtod_link.protocol import encode_frame

    hb = [encode_frame(MsgType.CMD_HEARTBEAT, i, pack_payload(MsgType.CMD_HEARTBEAT, 0, 0)) for i in range(40)]
    b.run_until(50 * ms)
    for i, f in enumerate(hb):
        b.uart_inject_bytes(0, (60 + 100 * i) * ms, f, round(10 * 1e9 / 38400))
    # within the first second: later, the ToFs nobody acknowledges stop the motors (the uplink fail-safe)
    plan = [(150, 2), (750, 1)]   # (ms, side code)
    for t, code in plan:
        b.drive_pin(c["PIN_SIDE0"], t * ms - 20_000, code & 1)
        b.drive_pin(c["PIN_SIDE1"], t * ms - 20_000, code >> 1)
        b.drive_pulse(c["PIN_SPIKE"], t * ms, 50_000)
    b.run_until(1200 * ms)
    ev = [e for e in b.take_pin_events() if e.kind == 0 and e.pin in (c["PIN_M1_DIR"], c["PIN_M2_DIR"])]

    def first(pin, level, after_ms):
        return next((e.t_ns for e in ev if e.pin == pin and e.value == level and e.t_ns >= after_ms * ms), None)
    m1, m2 = c["PIN_M1_DIR"], c["PIN_M2_DIR"]
    # the right sonar's spike: left (M1 backward) at once, forward 500 ms later, M2 untouched
    assert 150 * ms < first(m1, 0, 150) < 151 * ms
    assert 649 * ms <= first(m1, 1, 151) < 651 * ms   # 500 ms of millis(), which lags the clock by < 1 ms
    assert first(m2, 0, 0) > 700 * ms
    # the left sonar's: right (M2 backward)
    assert 750 * ms < first(m2, 0, 700) < 751 * ms


@pytest.mark.avr
def test_the_tri_sonar_robot_runs_its_avr_elf_on_simavr_in_the_loop():
    """Both tiers: the Romeo's AVR ELF (romeo_multi.elf) on simavr in the
    closed loop, the same robot file."""
    import shutil

    if shutil.which("avr-gcc") is None:
        pytest.skip("AVR toolchain missing: tools/setup.sh installs it")
    s, rig = _run(Scenario.load("e5_corridor").with_overrides(duration_s=15.0, romeo_core="simavr"))
    assert s["romeo_core"] == "simavr" and s["firmware"] == "romeo_multi"
    assert s["collisions"] == 0 and s["turns_left"] >= 1 and s["turns_right"] >= 1
    sonars = {d[5] for t, k, d in rig.trace.records if k == Kind.HOST_RX and d[0] == MsgType.TOF_SONAR}
    assert sonars == {0, 1, 2}
