"""The robot as parts and nets (emu/rtod_emu/robot.py, emu/kernel/robot.h)
and the event-driven scheduler (tools/rtod_tools/cosim.py): a run never goes
past its duration, runs in pieces equal one run, a Python model plugs into
the nets in place of a C++ part, and declaration mistakes are clear errors.
"""
from __future__ import annotations

import hashlib

import pytest

from rtod_tools.cosim import LockstepRig
from rtod_emu.robot import declare
from rtod_emu.scenario import Scenario, ScenarioError

MS = 1_000_000
US = 1_000
TRIG, ECHO = 8, 9        # firmware/romeo_ble/config.h


def tsv_hash(rig, tmp_path, name="events.tsv") -> str:
    return hashlib.sha256(rig.trace.write_tsv(tmp_path / name).read_bytes()).hexdigest()


# ------------------------------------------------------------ run bounds
@pytest.mark.parametrize("fast_forward", [True, False])
def test_a_run_stops_at_its_duration_even_when_datagrams_take_longer(fast_forward):
    scn = Scenario.load("e1_threshold").with_overrides(duration_s=0.5, links={"udp": {"latency_ms": 2000.0,
                                                                                        "jitter_ms": 0.0}})
    rig = LockstepRig(scn, trace=True, fast_forward=fast_forward)
    s = rig.run()
    assert rig.t_ns == 500 * MS and s["sim_time_s"] == 0.5
    assert rig.host.t_ms == 500                  # the host ran its ticks to the end, not past it
    assert s["tof_messages"] == 0                # nothing could arrive within 0.5 s
    assert rig.robot.t_ns == 500 * MS


def test_an_absurd_latency_ends_the_run_on_time():
    """1e12 ms is refused now (physical bounds: at most 60 s); the longest
    latency allowed, far beyond the run, still ends it at its duration (the
    run used to step forever)."""
    import pytest

    from rtod_emu.scenario import ScenarioError

    with pytest.raises(ScenarioError, match="latency_ms must be <= 60000"):
        Scenario.load("e3_appear").with_overrides(links={"udp": {"latency_ms": 1e12, "jitter_ms": 0.0}})
    scn = Scenario.load("e3_appear").with_overrides(duration_s=0.3, links={"udp": {"latency_ms": 60000.0,
                                                                                     "jitter_ms": 0.0}})
    rig = LockstepRig(scn, trace=False)
    s = rig.run()
    assert rig.t_ns == 300 * MS
    assert s["injected_spikes"] == 0 and s["tof_messages"] == 0


def test_runs_in_pieces_equal_one_run(tmp_path):
    """The sweep runs a scenario in chunks (run(duration_s=t) is absolute):
    the trace is the one of a single run, byte for byte."""
    scn = Scenario.load("e3_appear").with_overrides(duration_s=2.0)
    whole = LockstepRig(scn)
    whole.run()
    pieces = LockstepRig(scn)
    for t in (0.0004, 0.3, 0.3, 0.7771, 1.5, 2.0):
        pieces.run(duration_s=t)
        assert pieces.t_ns == int(round(t * 1e9))
    assert tsv_hash(whole, tmp_path, "a.tsv") == tsv_hash(pieces, tmp_path, "b.tsv")


def test_single_quantum_steps_then_a_run_equal_one_run(tmp_path):
    scn = Scenario.load("e1_threshold").with_overrides(duration_s=1.0)
    whole = LockstepRig(scn)
    whole.run()
    stepped = LockstepRig(scn)
    for i in range(37):
        stepped.step()
        assert stepped.t_ns == (i + 1) * stepped.quantum_ns
    stepped.run()
    assert tsv_hash(whole, tmp_path, "a.tsv") == tsv_hash(stepped, tmp_path, "b.tsv")


def test_fast_forward_skips_most_passes_and_steps_few_quanta():
    scn = Scenario.load("e3_appear").with_overrides(duration_s=3.0)
    on = LockstepRig(scn, trace=False).run()
    off = LockstepRig(scn, trace=False, fast_forward=False).run()
    assert on["fast_forward"] is True and off["fast_forward"] is False
    assert off["passes_skipped"] == 0 and off["quanta_stepped"] == 3000 // off["quantum_ms"]
    assert on["passes_skipped"] > 0.9 * off["passes_skipped"] + 1000
    assert on["quanta_stepped"] < off["quanta_stepped"] / 4
    for k in ("tof_messages", "injected_spikes", "output_spikes", "spike_pulses", "turns", "pings"):
        assert on[k] == off[k], k


# ------------------------------------------------------------ Python parts
class EchoAtDistance:
    """An HC-SR04 in Python: each TRIG pulse (>= 10 us high) answers with an
    echo `tof_ns` long, `delay_ns` after TRIG falls. A user-written model as
    the nets see it: on_pin / take_drives / next_activity."""

    def __init__(self, tof_ns: int, delay_ns: int = 460 * US):
        self.tof_ns, self.delay_ns = tof_ns, delay_ns
        self.rise = None
        self.pings = 0
        self.drives: list = []

    def on_pin(self, board, pin, t_ns, value):
        assert (board, pin) == ("romeo", TRIG)
        if value:
            self.rise = t_ns
        elif self.rise is not None and t_ns - self.rise >= 10 * US:
            self.pings += 1
            t0 = t_ns + self.delay_ns
            self.drives += [("romeo", ECHO, t0, 1), ("romeo", ECHO, t0 + self.tof_ns, 0)]

    def take_drives(self):
        d, self.drives = self.drives, []
        return d

    def next_activity(self):
        return None


def python_sensor_declaration(scn, part):
    d = declare(scn)
    d.parts = [p for p in d.parts if p["type"] != "hcsr04"]
    d.parts.append({"name": "py_sonar", "type": "python", "model": part, "listen": [f"romeo.pin{TRIG}"]})
    d.nets = [n for n in d.nets if not (n[0].startswith("sensor.") or n[1].startswith("sensor."))]
    d.vcd = {k: v for k, v in d.vcd.items() if not v.startswith("sensor.")}
    return d


@pytest.mark.parametrize("fast_forward", [True, False])
def test_a_python_sensor_model_replaces_the_cpp_part_through_the_nets(fast_forward):
    scn = Scenario.load("e3_appear").with_overrides(duration_s=2.0)
    part = EchoAtDistance(tof_ns=1177 * US)          # 20 cm: fires
    rig = LockstepRig(scn, declaration=python_sensor_declaration(scn, part), fast_forward=fast_forward)
    s = rig.run()
    assert 30 <= part.pings <= 34                    # one ping per 60 ms
    tofs = rig.host.tof_us
    assert len(tofs) == part.pings // 4              # maxHits: one ToF per 4 consistent readings
    # AVR pulseIn does not count time in ISRs (timer0, the UART's, the spike
    # line's INT0 while the host fires): a reading is short by up to ~40 us
    assert all(1177 - 45 <= t <= 1177 + 1 for t in tofs), sorted(set(tofs))
    assert s["output_spikes"] > 10 and s["spike_pulses"] > 10 and s["turns"] >= 1


def test_the_python_sensor_gives_the_same_run_with_fast_forward_on_and_off(tmp_path):
    scn = Scenario.load("e3_appear").with_overrides(duration_s=1.5)
    hashes = []
    for ff in (True, False):
        rig = LockstepRig(scn, declaration=python_sensor_declaration(scn, EchoAtDistance(2350 * US)),
                          fast_forward=ff)
        rig.run()
        hashes.append(tsv_hash(rig, tmp_path, f"{ff}.tsv"))
    assert hashes[0] == hashes[1]


class TimedPin:
    """A part with a timer and no inputs: raises a Romeo input pin at t_ns."""

    def __init__(self, board, pin, t_ns):
        self.pending = [(board, pin, t_ns, 1)]

    def on_pin(self, *a):
        raise AssertionError("listens to nothing")

    def take_drives(self):
        if self.pending and self.pending[0][2] is not None:
            d, self.pending = self.pending, []
            return d
        return []

    def next_activity(self):
        return self.pending[0][2] if self.pending else None


def test_a_timed_python_part_brings_the_scheduler_to_its_instant():
    scn = Scenario.load("e3_appear").with_overrides(duration_s=0.5)
    d = declare(scn)
    part = TimedPin("romeo", 3, 123_456_789)
    d.parts.append({"name": "bumper", "type": "python", "model": part, "listen": []})
    rig = LockstepRig(scn, declaration=d)
    rig.run()
    assert part.pending == []
    assert rig.robot.romeo.pin_state(3).in_level == 1


def test_a_drive_of_an_unknown_board_is_an_error_not_a_silent_drop():
    scn = Scenario.load("e3_appear").with_overrides(duration_s=0.2)
    d = declare(scn)
    d.parts.append({"name": "bad", "type": "python", "model": TimedPin("romeo2", 3, 10 * MS), "listen": []})
    rig = LockstepRig(scn, declaration=d)
    with pytest.raises(ValueError, match="python part bad: no board 'romeo2'"):
        rig.run()


# ------------------------------------------------------------ declaration errors
@pytest.mark.parametrize("edit,msg", [
    (lambda d: d.nets.append(("romeo.pin3", "nowhere.in")), "no part named 'nowhere'"),
    (lambda d: d.nets.append(("romeo.pin3", "uart_up.in")), "a pin cannot feed 'uart_up.in'"),
    (lambda d: d.vcd.update(bogus="sensor.nope"), "vcd signal bogus: unknown tap"),
    (lambda d: d.parts.append({"name": "p", "type": "python", "model": TimedPin("romeo", 3, 0),
                               "listen": ["romeo.uart0"]}), "listens to 'board.pinN'"),
    (lambda d: d.parts.append({"name": "q", "type": "thermistor"}), "unknown part type 'thermistor'"),
])
def test_declaration_mistakes_are_errors_that_name_the_net(edit, msg):
    scn = Scenario.load("e3_appear")
    d = declare(scn)
    edit(d)
    with pytest.raises((ScenarioError, ValueError), match=msg):
        LockstepRig(scn, declaration=d)


def test_the_default_declaration_names_every_part_and_net():
    d = declare(Scenario.load("e4_arena"))
    assert [b["name"] for b in d.boards] == ["huzzah32", "romeo"]
    assert {p["type"] for p in d.parts} == {"spike_line", "uart", "motors", "world", "hcsr04"}
    assert ("huzzah32.pin27", "spike_line.in") in d.nets or any(n[1] == "spike_line.in" for n in d.nets)
    assert (f"romeo.pin{TRIG}", "sensor.trig") in d.nets and ("sensor.echo", f"romeo.pin{ECHO}") in d.nets
