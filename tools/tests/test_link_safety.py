"""Issue 22, safety round 2: the robot stops when either direction of the
link fails (end-to-end liveness: the heartbeat acknowledges the robot's
ToFs), and no single spoofed datagram locks out the peer (a bounded
sequence window), on the closed loop of the lockstep emulator."""
from __future__ import annotations

import json

import pytest

from rtod_tools import emu_process
from rtod_tools.cli import main


def _demo(tmp_path, capsys, scenario: str) -> tuple[dict, list]:
    from rtod_link.trace import Kind, read

    assert main(["demo", "--scenario", scenario, "--json", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    s = json.loads(out[out.index("{"):])
    motor = [(t, d[0]) for t, k, d in read(tmp_path / "events.tsv") if k == Kind.MOTOR]
    links = [(t, d[0], d[1]) for t, k, d in read(tmp_path / "events.tsv") if k == Kind.LINK]
    return s, motor, links


@pytest.mark.parametrize("scenario,link_id", [("e4_uplink_loss", 1), ("e4_uart_cut", 3)])
def test_one_way_loss_stops_the_robot_within_1_1_s_and_it_drives_on(tmp_path, capsys, scenario, link_id):
    """Robot -> host lost (one-way WiFi) or the Romeo -> HUZZAH32 wire cut
    from 5 s to 20 s: the heartbeats still arrive, but they acknowledge no
    new ToF; the Romeo stops within 1.1 s (virtual) of the loss, no
    collision, and drives on after the link is back."""
    s, motor, links = _demo(tmp_path, capsys, scenario)
    assert links == [(5_000_000_000, link_id, 0), (20_000_000_000, link_id, 1)]   # traced as Kind.LINK
    assert s["collisions"] == 0 and s["motor_stops"] >= 1
    stops = [t for t, state in motor if state == 2]
    assert stops and 5.0e9 < stops[0] <= 6.1e9
    assert not [t for t, _ in motor if stops[0] < t < 20.0e9]         # stopped for the whole loss
    assert [t for t, state in motor if state != 2 and t > stops[0]][0] >= 20.0e9   # then on again
    assert s["drops"]["uart_romeo_to_huzzah32" if link_id == 3 else "udp"]


@pytest.mark.parametrize("t0,place", [(11.0, dict(x=2.4, y=0.5, heading_deg=-10.0)),
                                      (31.0, dict(x=0.5, y=1.5, heading_deg=130.0))])
def test_uplink_loss_at_other_times_and_places_gives_no_collision(t0, place):
    from rtod_tools.cosim import LockstepRig
    from rtod_emu.scenario import Scenario

    scn = Scenario.load("e4_uplink_loss").with_overrides(
        events=[[t0, "uplink_down"], [t0 + 12.0, "uplink_up"]], robot=place, duration_s=t0 + 20.0)
    rig = LockstepRig(scn, trace=False)
    rig.run()
    s = rig.summary()
    assert s["collisions"] == 0 and s["motor_stops"] >= 1
    stops = [t for t, st in rig.robot.motors.changes if st == "stopped"]
    assert t0 * 1e9 < stops[0] <= (t0 + 1.1) * 1e9


def test_e4_120_s_at_95_percent_loss_never_collides():
    from rtod_tools.cosim import LockstepRig
    from rtod_emu.scenario import Scenario

    for udp in ({"loss": 0.95}, {"up_loss": 0.95}, {"down_loss": 0.95}):
        rig = LockstepRig(Scenario.load("e4_arena").with_overrides(links={"udp": udp}), trace=False)
        rig.run()
        s = rig.summary()
        assert s["sim_time_s"] == 120.0 and s["collisions"] == 0, udp


def test_up_and_down_loss_override_loss_per_direction():
    from rtod_emu.robot import HOST_ADDR, ROBOT_ADDR
    from rtod_tools.cosim import LockstepRig
    from rtod_emu.scenario import Scenario

    scn = Scenario.load("e4_arena").with_overrides(duration_s=10.0, links={"udp": {"loss": 0.3, "up_loss": 0.0}})
    rig = LockstepRig(scn, trace=False)
    rig.run()
    up, down = rig.net.counters(ROBOT_ADDR, HOST_ADDR), rig.net.counters(HOST_ADDR, ROBOT_ADDR)
    assert up.sent > 30 and up.lost == 0
    assert 0.15 < down.lost / down.sent < 0.45


def test_downlink_cut_stops_on_heartbeat_silence_and_is_counted():
    from rtod_emu.robot import HOST_ADDR, ROBOT_ADDR
    from rtod_tools.cosim import LockstepRig
    from rtod_emu.scenario import Scenario

    scn = Scenario.load("e4_uplink_loss").with_overrides(events=[[5.0, "downlink_down"], [9.0, "downlink_up"]],
                                                         duration_s=15.0)
    rig = LockstepRig(scn, trace=False)
    rig.run()
    down = rig.net.counters(HOST_ADDR, ROBOT_ADDR)
    assert down.cut_lost >= 40 and rig.net.counters(ROBOT_ADDR, HOST_ADDR).cut_lost == 0
    stops = [t for t, st in rig.robot.motors.changes if st == "stopped"]
    assert stops and 5.0e9 < stops[0] <= 6.1e9
    assert rig.summary()["collisions"] == 0


# ------------------------------------------------------ one spoofed datagram

def _spoof(rig, t_ns: int, to_robot: bool, build) -> None:
    """At t_ns, one datagram forged from the peer's address (no key)."""
    from rtod_emu.robot import HOST_ADDR, ROBOT_ADDR

    src, dst = (HOST_ADDR, ROBOT_ADDR) if to_robot else (ROBOT_ADDR, HOST_ADDR)
    rig.net.send(t_ns, src, dst, build())


def test_a_datagram_2_31_ahead_locks_out_neither_peer():
    """One forged datagram in the open session with a SEQ 2^31 (and 2^31 -
    16) ahead, each way: the bridge still pulses every genuine spike after
    it (20/20), and the host keeps accepting the robot's ToFs."""
    from rtod_tools.cosim import LockstepRig
    from rtod_emu.scenario import Scenario
    from rtod_link import protocol as P

    scn = Scenario.load("e1_threshold").with_overrides(duration_s=10.0, synth={"mode": "fixed", "a": 5883})
    rig = LockstepRig(scn, trace=False)
    rig.run(2.0)
    link = rig.host.link
    assert link.session_open
    for k, ahead in enumerate((2 ** 31, 2 ** 31 - 16)):
        t = rig.t_ns + k * 1_000_000
        _spoof(rig, t, True, lambda a=ahead: P.encode_datagram(
            P.MsgType.SPIKE, (link.tx_seq + a) & 0xFFFFFFFF, P.pack_payload(P.MsgType.SPIKE, 1, 0), link.session))
        _spoof(rig, t, False, lambda a=ahead: P.encode_datagram(
            P.MsgType.TOF, (link.tracker.last + a) & 0xFFFFFFFF, P.pack_payload(P.MsgType.TOF, 60, 0),
            link.session))
    rig.run(2.5)
    pulses0 = rig.robot.counters()["spike_line"]["pulses"]
    tofs0 = len(rig.host.tof_t)
    for i in range(20):                       # 20 genuine spikes, 50 ms apart
        link.send_spike(rig.host.t_ms, 0)
        rig.run(2.5 + 0.05 * (i + 1))
    rig.run(5.0)
    assert rig.robot.counters()["spike_line"]["pulses"] - pulses0 == 20
    assert len(rig.host.tof_t) - tofs0 >= 8   # a ToF every 240 ms
    c = link.counters()
    assert c["far"] == 1 and c["stale"] >= 1 and c["lost"] < 100 and c["sessions_opened"] == 1


# ------------------------------------------------- challenges differ per boot

def _auth_scenario(tmp_path):
    p = tmp_path / "auth.toml"
    p.write_text('name = "auth_stand"\nfirmware = "romeo_ble"\nduration_s = 60.0\n[sensor]\nsource = "none"\n'
                 '[link]\nauthenticated = true\n')
    return p


def _emu(tmp_path, scn, host_port, tag):
    p, info = emu_process.start(str(scn), tmp_path / f"ready-{tag}.json", "--no-consoles",
                                host=f"127.0.0.1:{host_port}")
    return p, tuple(info["robot"])


def _stop(p) -> dict:
    return emu_process.stop(p)


@pytest.mark.realtime
def test_two_rtod_emu_starts_give_different_challenges_and_a_replayed_session_opens_nothing(tmp_path):
    """The emulated esp_random is seeded per boot (OS entropy in real time):
    two starts answer the same SESSION_OPEN(0) with different challenges,
    and a captured keyed session (every datagram the host sent, spikes
    included) replayed into a restarted robot opens nothing: 0 pulses."""
    import socket
    import time

    from rtod_emu.board import Board
    from rtod_link import protocol as P
    from rtod_host.link import RobotLink, UdpTransport

    key = Board("huzzah32_auth").link_key
    scn = _auth_scenario(tmp_path)
    tr = UdpTransport(("127.0.0.1", 0))
    port = tr.local_addr[1]
    challenges, captured = [], []
    try:
        p, robot = _emu(tmp_path, scn, port, "a")
        try:
            link = RobotLink(tr, robot, key=key)
            sent: list[bytes] = []
            real_send = tr.send
            tr.send = lambda data, addr: (sent.append(bytes(data)), real_send(data, addr))[1]
            link.tap = lambda d, data, peer, verdict: (
                challenges.append(P.decode_datagram(data, key).fields()[1])
                if d == "rx" and verdict == "challenge" and not challenges else None)
            t0 = time.monotonic()
            spikes = 0
            while time.monotonic() - t0 < 8.0 and spikes < 10:
                t_ms = int((time.monotonic() - t0) * 1000)
                link.service(t_ms)
                link.poll()
                if link.session_open and t_ms % 50 == 0:
                    link.send_spike(t_ms)
                    spikes += 1
                time.sleep(0.001)
            assert link.session_open and spikes == 10
            time.sleep(0.3)
            captured = list(sent)
        finally:
            s1 = _stop(p)
        assert s1["spike_pulses"] == 10
        # the restarted robot (a new boot): its challenge for the same request differs
        p, robot2 = _emu(tmp_path, scn, port, "b")
        try:
            probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            tr.send(P.encode_datagram(P.MsgType.SESSION_OPEN, 0, P.pack_payload(P.MsgType.SESSION_OPEN, 0),
                                      0x1234, key), robot2)
            end = time.monotonic() + 5
            second = None
            while second is None and time.monotonic() < end:
                got = tr.recv_nowait()
                if got is None:
                    time.sleep(0.005)
                    continue
                d = P.decode_datagram(got[0], key)
                if d.type == P.MsgType.SESSION_STATE and d.fields()[0] == P.SessionState.CHALLENGE:
                    second = d.fields()[1]
            probe.close()
            time.sleep(0.2)   # past the bridge's 50 ms challenge interval
            for data in captured:   # the whole captured session, replayed in order
                tr.send(data, robot2)
                time.sleep(0.002)
            time.sleep(0.5)
        finally:
            s2 = _stop(p)
    finally:
        tr.close()
    assert challenges and second is not None and challenges[0] != second
    assert s2["spike_pulses"] == 0


# ------------------------------------------------- no code from data without consent

def _script_scenario(tmp_path):
    marker = tmp_path / "ran.marker"
    (tmp_path / "x.py").write_text(f"open({str(marker)!r}, 'w').write('ran')\n")
    scn = tmp_path / "innocent.toml"
    scn.write_text('name = "innocent"\nduration_s = 1.0\nfirmware = "romeo_ble"\n[sensor]\nsource = "none"\n'
                   '[host]\nbackend = "pynn-rtod"\nnetwork = "x.py"\n')
    return scn, marker


def test_a_scenario_network_script_needs_consent(tmp_path, capsys, monkeypatch):
    import os

    monkeypatch.delenv("RTOD_ALLOW_NETWORK_SCRIPTS", raising=False)
    scn, marker = _script_scenario(tmp_path)
    os.chdir(tmp_path)
    assert main(["demo", "--scenario", str(scn), "--json"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "x.py" in err[0] and "--allow-network-scripts" in err[0]
    assert "Traceback" not in err[0]
    assert not marker.exists()                      # the script did not run


@pytest.mark.parametrize("how", ["flag", "env", "named"])
def test_with_consent_the_script_runs(tmp_path, capsys, monkeypatch, how):
    import os

    monkeypatch.delenv("RTOD_ALLOW_NETWORK_SCRIPTS", raising=False)
    scn, marker = _script_scenario(tmp_path)
    os.chdir(tmp_path)
    args = ["demo", "--scenario", str(scn), "--json"]
    if how == "flag":
        args.append("--allow-network-scripts")
    elif how == "env":
        monkeypatch.setenv("RTOD_ALLOW_NETWORK_SCRIPTS", "1")
    else:
        args += ["--network", str(tmp_path / "x.py")]
    main(args)   # the script is no network: an error after it ran
    capsys.readouterr()
    assert marker.exists()
