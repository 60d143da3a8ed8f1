"""The robot's datagrams to the host sent by the kernel's robot run (the up
leg: HostBeats.expect, emu/kernel/host_beats.h; tools/rtod_tools/cosim.py)
and the host's receipts of them followed there (expect_receipts): the run
goes on past the datagrams the host only counts and records and past its
ToFs, and the host's state, its counters, the network's and the trace are
those of the Python path on the same run, faults on the uplink included (a
corrupted, duplicated or reordered datagram is still the host's counted
drop); the Python path is chosen by itself where a run needs it."""
from __future__ import annotations

import hashlib
import struct

import pytest

from rtod_emu.robot import HOST_ADDR, ROBOT_ADDR
from rtod_emu.scenario import Scenario
from rtod_host.link import RECORD_ONLY
from rtod_link import protocol
from rtod_link.native import load_rig_module
from rtod_link.protocol import MsgType
from rtod_tools.cosim import LockstepRig, _ip_int

K = load_rig_module("kernel")
UPLINK_FAULTS = {"udp": {"loss": 0.1, "duplicate": 0.15, "reorder": 0.15, "corrupt": 0.1}}


def host_state(rig: LockstepRig) -> dict:
    """Everything the host stack holds after a run: its summary and counters,
    its timelines, the network's counters per direction."""
    h = rig.host
    return {
        "summary": h.summary(),
        "counters": h.link.counters(),
        "tracker": (h.link.tracker.last, h.link.tracker.window, h.link.tof_ack, h.link.tx_seq),
        "tof": (list(h.tof_t), list(h.tof_us), list(h.tof_seq)),
        "tlm": (list(h.tlm), list(h.tlm_seq)),
        "inj_out": (list(h.inj_t), list(h.out_t)),
        "net": {k: vars(c) for k, c in rig.net.stats.items()},
        "late": rig.transport.late,
    }


def trace_hash(rig: LockstepRig, path) -> str:
    return hashlib.sha256(rig.trace.write_tsv(path).read_bytes()).hexdigest()


def pair(scn: Scenario) -> tuple[LockstepRig, LockstepRig]:
    """The same run twice: with the kernel's up leg, and on the Python path
    (every datagram of the robot's a scheduler move, sent by the Python network)."""
    kernel = LockstepRig(scn)
    assert kernel._up is not None
    python = LockstepRig(scn)
    python._up = None
    return kernel, python


@pytest.mark.parametrize("name, duration, links, host", [
    ("e2_ramp", 8.0, None, None), ("e4_arena", 12.0, None, None), ("e2_ramp", 8.0, UPLINK_FAULTS, None),
    ("e4_arena", 12.0, None, {"mode": "float64"}),
    ("e5_corridor", 20.0, None, None)])   # the three-sonar bank (a PyNN script reduced to one)
def test_the_up_leg_gives_the_python_paths_host_state_and_trace(tmp_path, name, duration, links, host):
    over = {"links": links} if links else {}
    if host:
        over["host"] = host
    scn = Scenario.load(name).with_overrides(duration_s=duration, **over)
    kernel, python = pair(scn)
    runs = {kernel: 0, python: 0}
    for rig in (kernel, python):
        def counted(*a, _rig=rig, _run=rig.robot.run_quanta):
            runs[_rig] += 1
            return _run(*a)
        rig.robot.run_quanta = counted
        rig.run()
    assert host_state(kernel) == host_state(python)
    assert trace_hash(kernel, tmp_path / "a.tsv") == trace_hash(python, tmp_path / "b.tsv")
    assert python.kernel_carried == 0
    up = kernel.net.stats[(ROBOT_ADDR, HOST_ADDR)]
    assert kernel.kernel_carried > up.sent // 2          # most of the robot's datagrams went the kernel's way
    # the runs went on past the robot's telemetry and ToFs and the host's rate
    # changes and spikes (HostBeats.follow): the session's opening, the
    # scenario's commands and its end are what is left to end them (with the
    # uplink's faults the session takes a few more rounds to open)
    assert runs[kernel] <= (12 if links else 6) < len(kernel.host.tof_t) < runs[python]
    assert kernel.followed_runs >= 1 and python.followed_runs == 0
    assert kernel.kernel_spikes > 0 and kernel.kernel_spikes >= len(kernel.host.out_t) // 2
    if name == "e2_ramp":
        # its telemetry: the robot runs went on past it
        assert sum(kernel.host.link.by_type.get(t.name, 0) for t in RECORD_ONLY) > 200
    if links:
        c = kernel.host.link.counters()
        # the uplink's faults reached the host's receive path and were counted there
        assert up.corrupted > 5 and up.duplicated > 5 and up.reordered > 5 and up.lost > 5
        assert c["malformed"].get("crc", 0) > 0 and c["duplicate"] > 0 and c["reordered"] > 0


def test_the_record_only_rule_takes_telemetry_not_tofs_nor_session_messages():
    up = K.HostBeats(K.NetStream(), 3_000_000, 0, 0.0, 0.0, 0.0, 0, 0, 0.0, [], _ip_int(ROBOT_ADDR[0]),
                     ROBOT_ADDR[1])
    session = 0x1122334455667788

    def datagram(t: MsgType, seq: int) -> bytes:
        payload = bytes(struct.calcsize(protocol.PAYLOAD_FORMATS[t]))   # its values all 0
        return protocol.encode_datagram(t, seq, payload, session, None)

    assert not up.neutral(datagram(MsgType.TLM_SPIKE, 11))   # not expect()ed: carries nothing
    up.expect(_ip_int(ROBOT_ADDR[0]), ROBOT_ADDR[1], _ip_int(HOST_ADDR[0]), HOST_ADDR[1],
              sorted(int(t) for t in RECORD_ONLY), 10, protocol.SEQ_JUMP_MAX, 2 ** 62)
    assert up.neutral(datagram(MsgType.TLM_SPIKE, 11))
    assert up.neutral(datagram(MsgType.TLM_SPIKE, 10 + protocol.SEQ_JUMP_MAX))
    assert not up.neutral(datagram(MsgType.TLM_SPIKE, 11 + protocol.SEQ_JUMP_MAX))   # far: a resync may send
    assert not up.neutral(datagram(MsgType.TLM_SPIKE, 10))   # the newest again: the host's to judge
    assert not up.neutral(datagram(MsgType.TOF, 11))          # sets the heartbeats' ack and the injector
    assert not up.neutral(datagram(MsgType.SESSION_STATE, 11))
    assert not up.neutral(datagram(MsgType.TLM_SPIKE, 11)[:16])   # shorter than a header
    up.plan([], [], 0)
    assert not up.neutral(datagram(MsgType.TLM_SPIKE, 11))   # a new run's leg starts unset


def test_a_message_hook_a_tap_or_a_ported_model_missing_keep_the_python_path(tmp_path):
    scn = Scenario.load("e2_ramp").with_overrides(duration_s=4.0)
    hooked = LockstepRig(scn)
    seen = []
    hooked.host.on_message = lambda T, m: seen.append((T, m.type))
    tapped = LockstepRig(scn)
    tapped.host.link.tap = lambda *a: None
    stepped = LockstepRig(scn, fast_forward=False)
    for rig in (hooked, tapped, stepped):
        rig.run()
    assert hooked.kernel_carried == 0 and tapped.kernel_carried == 0 and stepped._up is None
    assert len(seen) == len(hooked.host.tof_t) + len(hooked.host.tlm) > 100   # the hook saw every message
    # and the runs are the quantum path's
    ref = trace_hash(stepped, tmp_path / "c.tsv")
    assert trace_hash(hooked, tmp_path / "a.tsv") == ref == trace_hash(tapped, tmp_path / "b.tsv")
    tail = LockstepRig(Scenario.load("e2_ramp").with_overrides(
        duration_s=1.0, links={"udp": {"tail": "lognormal", "tail_ms": 1.0, "tail_shape": 0.5}}))
    assert tail._up is None   # a WiFi effect the kernel has not ported


def test_a_host_send_before_the_robot_runs_bound_is_an_error_not_a_silent_misorder():
    rig = LockstepRig(Scenario.load("e1_threshold").with_overrides(duration_s=0.5))
    rig.run()
    tr = rig.transport
    tr.now_ns, tr.planned_until_ns = 10_000_000, 20_000_000
    with pytest.raises(RuntimeError, match="before its robot run's bound"):
        tr.send(b"x", ROBOT_ADDR)


def test_a_keyed_link_or_another_backend_keeps_the_tofs_ending_the_runs(tmp_path):
    """Where the kernel does not run the host's ticks (an authenticated link:
    the kernel has no key; a backend it has no port of), ToFs end the robot
    runs as on the Python path, and the run is that path's."""
    scn = Scenario.load("e4_arena").with_overrides(duration_s=6.0, link={"authenticated": True})
    keyed, python = LockstepRig(scn), LockstepRig(scn)
    python._up = None
    for rig in (keyed, python):
        rig.run()
    assert keyed.followed_runs == 0 and keyed.host.link.key is not None
    assert len(keyed.host.tof_t) > 10 and keyed.host.link.counters()["auth"]["bad_tag"] == 0
    assert host_state(keyed) == host_state(python)
    assert trace_hash(keyed, tmp_path / "a.tsv") == trace_hash(python, tmp_path / "b.tsv")
    rig = LockstepRig(Scenario.load("e4_arena").with_overrides(duration_s=2.0))
    rig.host.backend.set_accelerator(None)   # the reference backend in pure Python: no native tick loop to continue
    rig.run()
    assert rig.followed_runs == 0 and rig.kernel_spikes == 0


def test_the_run_counting_bench_counts_every_run_and_why_it_ended():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "bench" / "bench_robot_runs.py"
    spec = importlib.util.spec_from_file_location("bench_robot_runs", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    row = bench.counted_run("e4_arena", 6.0)
    assert sum(row["run_ends"].values()) == row["robot_runs"] <= 6 < row["tofs"]
    assert row["run_ends"]["scenario end"] == 1 and "host diverges" not in row["run_ends"]
    assert row["moves"] == row["robot_runs"] + row["python_quanta"] and row["kernel_quanta"] > 100
