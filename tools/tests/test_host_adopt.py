"""After a followed robot run (HostBeats.follow: the kernel ran the host's
ticks) the Python host adopts the kernel's end state (HostBeats.track /
host_report, emu/kernel/host_beats.h; LockstepRig._adopt_host; the host
classes' adopt_followed) instead of replaying the ticks. The replay stays
the oracle: with check_follow the rig replays them too and raises
FollowMismatch at the first field of the host's that differs, on every
shipped scenario here, and a tampered report (one counter, one timeline
entry, one neuron value off) fails that check by its field's name."""
from __future__ import annotations

import hashlib
import re

import pytest

from rtod_emu.scenario import Scenario, shipped
from rtod_tools.cosim import FollowMismatch, LockstepRig, _host_fields

# long enough for each scenario's events (the E4 variants' cuts at 5 s and
# their restoring at 20 s, wifi_stall's stalls at 3 s and 6 s)
DURATION = {"e4_uart_cut": 22.0, "e4_uplink_loss": 22.0, "e4_wifi_loss": 22.0, "e4_arena": 20.0,
            "e5_corridor": 20.0, "wifi_stall": 9.0, "e2_ramp": 20.0}
UPLINK_FAULTS = {"udp": {"loss": 0.1, "duplicate": 0.15, "reorder": 0.15, "corrupt": 0.1}}


def _scn(name: str, **over) -> Scenario:
    scn = Scenario.load(name)
    return scn.with_overrides(duration_s=min(scn.duration_s, DURATION.get(name, 6.0)), **over)


def _trace(rig: LockstepRig, path) -> str:
    return hashlib.sha256(rig.trace.write_tsv(path).read_bytes()).hexdigest()


def _state(rig: LockstepRig) -> dict:
    fields = _host_fields(rig.host, rig.transport.now_ns, list(rig.transport.inbox()))
    return {"fields": fields, "summary": rig.summary()["tof_messages"], "host": rig.host.summary()}


@pytest.mark.parametrize("name", shipped())
def test_every_shipped_scenario_adopts_what_its_replay_gives(name, tmp_path):
    scn = _scn(name)
    checked = LockstepRig(scn, check_follow=True)
    checked.run()   # raises FollowMismatch at a field that differs
    assert checked.followed_runs >= 1 and checked.checked_runs == checked.adopted_runs >= 1
    adopted = LockstepRig(scn, check_follow=False)
    adopted.run()
    assert adopted.adopted_runs == checked.adopted_runs and adopted.checked_runs == 0
    # ... and the replay path itself (the host's link refusing to be followed exactly)
    replayed = LockstepRig(scn, check_follow=False)
    replayed.host.link.followable = lambda: False
    replayed.run()
    assert replayed.adopted_runs == 0 and replayed.followed_runs == adopted.followed_runs
    assert _state(adopted) == _state(replayed) == _state(checked)
    assert _trace(adopted, tmp_path / "a.tsv") == _trace(replayed, tmp_path / "r.tsv") \
        == _trace(checked, tmp_path / "c.tsv")


@pytest.mark.parametrize("faults", [{"loss": 0.1, "duplicate": 0.15, "reorder": 0.15}, UPLINK_FAULTS["udp"]],
                         ids=["lost-duplicated-reordered", "corrupted-too"])
def test_a_faulty_uplink_adopts_or_keeps_the_replay_as_its_receipts_allow(faults, tmp_path):
    """Lost, duplicated and reordered datagrams are the tracker's (kept by
    the kernel: those runs adopt); a CRC failure (link.py's corrupt-arrival
    bookkeeping) is not kept by the kernel: a run with one replays. Either
    way the host is the replay's."""
    scn = _scn("e2_ramp", links={"udp": faults}).with_overrides(duration_s=8.0)
    checked = LockstepRig(scn, check_follow=True)
    checked.run()
    c = checked.host.link.counters()
    assert c["duplicate"] > 0 and c["reordered"] > 0 and c["lost"] > 0
    assert checked.followed_runs >= 1 and checked.adopted_runs == checked.checked_runs
    if "corrupt" in faults:
        assert c["malformed"]["crc"] > 0 and checked.adopted_runs < checked.followed_runs
    else:
        assert checked.adopted_runs == checked.followed_runs
    plain = LockstepRig(scn, check_follow=False)
    plain.run()
    assert _state(plain) == _state(checked)
    assert _trace(plain, tmp_path / "a.tsv") == _trace(checked, tmp_path / "b.tsv")


def _bump_bytes(raw: bytes) -> bytes:
    """The first int64 of raw one more."""
    v = int.from_bytes(raw[:8], "little", signed=True) + 1
    return v.to_bytes(8, "little", signed=True) + raw[8:]


def _tracker(r, i):
    t = list(r["tracker"])
    t[i] += 1
    r["tracker"] = tuple(t)


def _state0(r, i):
    s = list(r["states"][0])
    s[i] += 1
    r["states"][0] = tuple(s)


# a field of the report off by one -> the host field the check names
TAMPER = {
    "tx_seq": (lambda r: r.__setitem__("tx_seq", r["tx_seq"] + 1), "link.tx_seq"),
    "beats": (lambda r: r.__setitem__("beats", r["beats"] + 1), "link.tx_datagrams"),
    "no_peer": (lambda r: r.__setitem__("no_peer", r["no_peer"] + 1), "link.tx_spikes"),
    "rx": (lambda r: r.__setitem__("rx", r["rx"] + 1), "link.rx_datagrams"),
    "old_session": (lambda r: r.__setitem__("old_session", r["old_session"] + 1), "link.old_session"),
    "accepted": (lambda r: r.__setitem__("accepted", r["accepted"] + 1), "link.accepted"),
    "by_type": (lambda r: r.__setitem__("by_type", [(c, n + 1) for c, n in r["by_type"]]), "link.by_type"),
    "heard": (lambda r: r.__setitem__("heard", r["heard"] + 1), "link._heard_ms"),
    "last_accept": (lambda r: r.__setitem__("last_accept", r["last_accept"] + 1), "link._last_accept_ms"),
    "next_due": (lambda r: r.__setitem__("next_due", r["next_due"] + 1), "link._next_due"),
    "tof_ack": (lambda r: r.__setitem__("tof_ack", (r["tof_ack"] or 0) + 1), "link.tof_ack"),
    "tracker_lost": (lambda r: _tracker(r, 8), "link.tracker.lost"),
    "tracker_window": (lambda r: _tracker(r, 2), "link.tracker.window"),
    "last_clock": (lambda r: r.__setitem__("last_clock", r["last_clock"] + 1), "transport.now_ns"),
    "tof_us": (lambda r: r.__setitem__("tof_us", _bump_bytes(r["tof_us"])), "host.tof_us"),
    "tof_t": (lambda r: r.__setitem__("tof_t", _bump_bytes(r["tof_t"])), "host.tof_t"),
    "tlm_payload": (lambda r: r.__setitem__("tlm_payload", bytes([r["tlm_payload"][0] ^ 1]) + r["tlm_payload"][1:]),
                    "host.tlm"),
    "out_t": (lambda r: r.__setitem__("out_t", _bump_bytes(r["out_t"])), "host.out_t"),
    "inj": (lambda r: r.__setitem__("inj", [_bump_bytes(r["inj"][0])] + list(r["inj"][1:])), "host.inj_t"),
    "inj_last": (lambda r: r.__setitem__("inj_last", [r["inj_last"][0] + 1] + list(r["inj_last"][1:])),
                 "injector[0].last_ms"),
    "neuron_V": (lambda r: _state0(r, 1), "neuron[0].state"),
    "ring": (lambda r: r["rings"][0].__setitem__(0, r["rings"][0][0] + 1), "neuron[0].ring"),
    "rec_v": (lambda r: r.__setitem__("rec_v", _bump_bytes(r["rec_v"])), "neuron[0]._v"),
}


@pytest.mark.parametrize("field", sorted(TAMPER))
def test_the_check_fails_on_a_field_that_differs(field, monkeypatch):
    tamper, where = TAMPER[field]
    real = LockstepRig._adopt_host

    def tampered(self, r, t1):
        if r["rx"] and len(r["inj"][0]) and len(r["tlm_payload"]) and len(r["out_t"]) and len(r["tof_t"]):
            tamper(r)   # a run with receipts, telemetry, injections and spikes: every field has something
        return real(self, r, t1)

    monkeypatch.setattr(LockstepRig, "_adopt_host", tampered)
    rig = LockstepRig(_scn("e2_ramp").with_overrides(duration_s=6.0), check_follow=True)
    with pytest.raises(FollowMismatch, match=f"differs from its replay at {re.escape(where)}:"):
        rig.run()


def test_the_environment_turns_the_check_on(monkeypatch):
    monkeypatch.setenv("RTOD_CHECK_FOLLOW", "1")
    assert LockstepRig(_scn("e1_threshold")).check_follow
    monkeypatch.setenv("RTOD_CHECK_FOLLOW", "0")
    assert not LockstepRig(_scn("e1_threshold")).check_follow
