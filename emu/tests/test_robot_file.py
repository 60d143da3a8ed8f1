"""Robot files (emu/rtod_emu/robot_file.py, docs/emulator.md "Parts and
nets"): the shipped robot, the errors, several HC-SR04s with their own
poses, and the Python parts (IR ranger, bumper, wheel encoder) read by a
firmware sketch."""
from __future__ import annotations

import math
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from rtod_emu import robot_file
from rtod_emu.parts import GP2Y0A21_CURVE_CM_V, adc_counts, gp2y0a21_volts
from rtod_emu.robot import EmulatedRobot, Kind, declare
from rtod_emu.scenario import Scenario, ScenarioError

HERE = Path(__file__).resolve().parent
SHIPPED = robot_file.ROBOTS_DIR / "romeo_huzzah32.toml"
PROBE = HERE / "robots" / "parts_probe.toml"
MS = 1_000_000


def _robot(tmp_path: Path, text: str, name: str = "r.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _shipped_text() -> str:
    return SHIPPED.read_text()


def _scenario(tmp_path: Path, model: Path, extra: str = "") -> Path:
    p = tmp_path / "s.toml"
    p.write_text(f'name = "s"\nduration_s = 0.5\n[robot]\nmodel = "{model}"\nx = 1.0\ny = 1.0\n{extra}')
    return p


# ------------------------------------------------------------ the shipped robot
def test_the_default_robot_is_the_shipped_romeo_huzzah32():
    scn = Scenario.load("e4_arena")
    assert scn.robot["model"] == "romeo_huzzah32" and scn.robot_model_path() == SHIPPED
    d = declare(scn)
    assert [b["name"] for b in d.boards] == ["huzzah32", "romeo"]
    assert [b["image"] for b in d.boards] == ["huzzah32", "romeo_ble"]
    # today's wiring, pins from the firmware's config.h (romeo_ble: TRIG 8, ECHO 9, SPIKE 2; huzzah32: SPIKE 27)
    assert d.nets[:3] == [("huzzah32.udp", "network"), ("huzzah32.pin27", "spike_line.in"),
                          ("spike_line.out", "romeo.pin2")]
    assert ("romeo.pin8", "sensor.trig") in d.nets and ("sensor.echo", "romeo.pin9") in d.nets
    assert d.part("motors")["pins"] == (4, 5, 7, 6)
    assert d.part("sensor")["source"]["mount"] == (0.10, 0.0, 0.0)   # [robot] sensor_offset_m ahead
    assert d.events[0] == (0.0, "wifi_up", "huzzah32")


def test_the_scenario_picks_a_robot_by_path_and_the_bridge_image_follows_link_auth(tmp_path):
    rf = _robot(tmp_path, _shipped_text(), "mine.toml")
    scn = Scenario.load(_scenario(tmp_path, Path("mine.toml"), '[link]\nauthenticated = true\n'))
    assert scn.robot_model_path() == rf.resolve()
    assert declare(scn).boards[0]["image"] == "huzzah32_auth"


def test_an_on_axis_mount_is_the_one_sensor_robots_arithmetic_bit_for_bit():
    """The default pose of the HC-SR04 must reproduce DiffDrive.sensor_at
    exactly (the traces of the one-sonar robot did not change)."""
    scn = Scenario.load("e4_arena").with_overrides(duration_s=1.0)
    rob = EmulatedRobot(scn)
    rob.run_quanta(500 * MS)
    from rtod_link.native import load_rig_module

    K = load_rig_module("kernel")
    src = K.SonarArenaSource(rob.arena, rob.world)
    src.set_mount(float(scn.robot["sensor_offset_m"]), 0.0, 0.0)
    for t in range(0, 500 * MS, 7 * MS):
        assert src.pose_at(t) == rob.world.sensor_at(t)


# ------------------------------------------------------------ errors
def _broken(tmp_path, old: str, new: str) -> Path:
    text = _shipped_text()
    assert old in text
    return _robot(tmp_path, text.replace(old, new, 1))


@pytest.mark.parametrize("old,new,words", [
    ('"sensor.trig"', '"sensor.trgi"',
     "net ['romeo.PIN_TRIG', 'sensor.trgi']: part 'sensor' (hcsr04) has no port 'trgi' (ports: trig, echo)"),
    ('"sensor.trig"', '"sonar.trig"', "net ['romeo.PIN_TRIG', 'sonar.trig']: no board or part named 'sonar'"),
    ('["romeo.uart0", "uart_sink"],', '["romeo.uart0", "uart_sink"], ["sensor.echo", "romeo.pin3"],',
     "part 'sensor' (hcsr04): output 'echo' is in more than one net"),
    ('["romeo.PIN_TRIG", "sensor.trig"], ', '', "part 'sensor' (hcsr04): port 'trig' is not connected"),
    ('type = "hcsr04"', 'type = "lidar"', "part 'sensor': unknown part type 'lidar'"),
    ('type = "hcsr04"', 'type = "hcsr04"\nrays = 0', "part 'sensor' (hcsr04): rays must be in 1..1024, got 0"),
    ('type = "hcsr04"', 'type = "hcsr04"\nfov = 3', "part 'sensor' (hcsr04): unknown parameter 'fov'"),
    ('"sensor.echo", "romeo.PIN_ECHO"', '"romeo.PIN_ECHO", "sensor.echo"',
     "port sensor.echo is an output: it cannot be the net's destination"),
    ('direction = "up"', 'direction = "sideways"', "part 'uart_up' (uart): direction must be one of up, down"),
    ('image = "@firmware"', 'image = "romeo_bogus"', "board 'romeo': unknown image 'romeo_bogus' (known: romeo_ble, "),
])
def test_a_broken_robot_file_is_one_error_naming_the_file_and_the_net_or_part(tmp_path, old, new, words):
    rf = _broken(tmp_path, old, new)
    scn = Scenario.load(_scenario(tmp_path, rf))
    with pytest.raises(ScenarioError) as e:
        declare(scn)
    assert str(e.value).startswith(f"robot file {rf}: ") and words in str(e.value), str(e.value)


def test_a_pin_driven_twice_is_an_error_naming_both_nets(tmp_path):
    text = _shipped_text().replace('["romeo.uart0", "uart_sink"],', '["romeo.uart0", "uart_sink"], '
                                   '["romeo.pin11", "side.trig"], ["side.echo", "romeo.pin2"],') + \
        '[[parts]]\nname = "side"\ntype = "hcsr04"\n'
    rf = _robot(tmp_path, text)
    with pytest.raises(ScenarioError) as e:
        declare(Scenario.load(_scenario(tmp_path, rf)))
    assert str(e.value) == (f"robot file {rf}: net ['side.echo', 'romeo.pin2']: romeo.pin2 is driven twice "
                            "(also by net ['spike_line.out', 'romeo.PIN_SPIKE'])")


def test_an_ir_ranger_on_a_digital_pin_is_an_error(tmp_path):
    rf = _robot(tmp_path, PROBE.read_text().replace('"romeo.A0"', '"romeo.pin12"').replace(
        "../sketches/parts_probe", str(HERE / "sketches" / "parts_probe")))
    with pytest.raises(ScenarioError, match=r"net \['ir.out', 'romeo.pin12'\]: romeo.pin12 is not an analog input "
                                            r"of the romeo \(A0..A5\)"):
        declare(Scenario.load(_scenario(tmp_path, rf)))


def test_a_pin_name_the_firmware_lacks_is_an_error_when_the_robot_is_built(tmp_path):
    rf = _broken(tmp_path, '"romeo.PIN_ECHO"', '"romeo.PIN_ECHOO"')
    scn = Scenario.load(_scenario(tmp_path, rf))
    with pytest.raises(ScenarioError, match=r"romeo.PIN_ECHOO: the firmware's config.h \(romeo_ble\) has no "
                                            r"PIN_ECHOO \(its pins: PIN_ECHO, "):
        declare(scn)


def test_a_scenario_on_a_robot_file_with_a_net_to_a_missing_port_exits_2_with_one_line(tmp_path):
    rf = _broken(tmp_path, '"sensor.trig"', '"sensor.trgi"')
    scn = _scenario(tmp_path, rf)
    r = subprocess.run([sys.executable, "-m", "rtod_tools.cli", "demo", "--scenario", str(scn), "--out",
                        str(tmp_path / "out")], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert str(rf) in lines[0] and "['romeo.PIN_TRIG', 'sensor.trgi']" in lines[0] and "'trgi'" in lines[0]


def test_sensor_parts_must_name_an_hcsr04_of_the_robot():
    scn = Scenario.from_dict({"sensor": {"parts": {"sonr": {"noise_std_us": 3.0}}}})
    with pytest.raises(ScenarioError, match=r"sensor.parts.sonr: the robot \(robot file .*romeo_huzzah32.toml\) has "
                                            r"no hcsr04 part named 'sonr' \(its hcsr04 parts: sensor\)"):
        declare(scn)
    with pytest.raises(ScenarioError, match="sensor.parts.sensor: rays must be in 1..1024, got 0"):
        declare(Scenario.from_dict({"sensor": {"parts": {"sensor": {"rays": 0}}}}))


def test_the_closed_loop_on_a_robot_without_the_bridge_board_exits_2_with_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "rtod_tools.cli", "demo", "--scenario", str(_scenario(tmp_path, PROBE)),
                        "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert f"the robot ({PROBE}) has no board named 'huzzah32'" in lines[0]


def test_an_unknown_robot_model_names_the_shipped_ones(tmp_path):
    with pytest.raises(ScenarioError, match="robot.model 'tank': no such robot; shipped: romeo_huzzah32"):
        Scenario.from_dict({"robot": {"model": "tank"}})


# ------------------------------------------------------------ several HC-SR04s
TWO_SONARS = '''
[[parts]]
name = "side"
type = "hcsr04"
x = 0.02
y = 0.06
heading_deg = 90.0
cone_half_deg = 5.0
rays = 3
'''


def test_each_hcsr04_looks_from_its_own_pose_with_its_own_cone(tmp_path):
    """A second sonar on the same TRIG, looking left: it sees the left wall,
    the first one the box ahead; its parameters from the robot file, one of
    them overridden by the scenario's [sensor.parts.side]."""
    text = _shipped_text().replace('["romeo.uart0", "uart_sink"],',
                                   '["romeo.uart0", "uart_sink"], ["romeo.PIN_TRIG", "side.trig"], '
                                   '["side.echo", "romeo.pin12"],') + TWO_SONARS
    rf = _robot(tmp_path, text)
    arena = ('[arena.walled]\nwidth = 3.0\nheight = 2.0\n[[arena.boxes]]\nname = "ahead"\ncx = 1.8\ncy = 1.0\n'
             'w = 0.2\nh = 0.6\n[sensor.parts.side]\nnoise_std_us = 25.0\n')
    scn = Scenario.load(_scenario(tmp_path, rf, "heading_deg = 0.0\nmax_wheel_speed_mps = 0.0\n" + arena))
    d = declare(scn)
    side = d.part("side")
    assert side["source"]["cone_half_deg"] == 5.0 and side["source"]["rays"] == 3
    assert side["noise_std_us"] == 25.0 and d.part("sensor")["noise_std_us"] == 0.0
    assert side["seed"] != d.part("sensor")["seed"]
    rob = EmulatedRobot(scn)
    rob.kernel.set_trace(True)
    rob.run_quanta(300 * MS)
    ahead = rob.sonar_echo_at(100 * MS, "sensor")
    left = rob.sonar_echo_at(100 * MS, "side")
    assert ahead.distance_m == pytest.approx(1.7 - 1.0 - 0.10, abs=1e-9)   # box face at x = 1.7
    assert left.distance_m == pytest.approx(2.0 - 1.0 - 0.06, abs=1e-9)    # north wall at y = 2.0
    counters = rob.counters()
    assert counters["sensor"]["pings"] >= 3 and counters["side"]["pings"] == counters["sensor"]["pings"]
    # the SENSOR records: the first sonar's as ever (5 bytes), the second's with its index; widths of
    # 2 d / c, c = 331.3 + 0.606 T m/s (the model's speed of sound, 343.4 m/s at 20 degC)
    pings = [d for _t, k, d, _q in rob.take_trace() if k == int(Kind.SENSOR)]
    first = [struct.unpack("<IB", d) for d in pings if len(d) == 5]
    second = [struct.unpack("<IBB", d) for d in pings if len(d) == 6]
    assert len(first) == len(second) == counters["sensor"]["pings"]
    c = 331.3 + 0.606 * 20.0
    assert {w for w, _f in first} == {int(2 * 0.6 / c * 1e6)}
    assert {i for _w, _f, i in second} == {1}
    from rtod_tools.cli_trace import describe

    assert describe(int(Kind.SENSOR), pings[1]).endswith(" us (sonar 1)") and "sonar" not in describe(
        int(Kind.SENSOR), pings[0])
    side_w = [w for w, _f, _i in second]   # with its own noise (25 us, its [sensor.parts.side])
    assert len(set(side_w)) > 1 and all(abs(w - 2 * 0.94 / c * 1e6) < 5 * 25.0 for w in side_w)


# ------------------------------------------------------------ IR, bumper, encoder
def test_the_ir_curve_holds_the_datasheet_figures():
    assert gp2y0a21_volts(0.10) == pytest.approx(2.30)       # 1.9 V typical between 10 and 80 cm
    assert gp2y0a21_volts(0.80) == pytest.approx(0.40)       # 0.4 V typical at 80 cm
    assert gp2y0a21_volts(0.25) == pytest.approx(1.08)
    assert gp2y0a21_volts(0.175) == pytest.approx((1.65 + 1.30) / 2)
    assert gp2y0a21_volts(None) == gp2y0a21_volts(2.0) == 0.30
    vs = [v for cm, v in GP2Y0A21_CURVE_CM_V if cm >= 7.0]
    assert vs == sorted(vs, reverse=True)                     # monotonic over the measuring range
    assert adc_counts(2.30, 5.0, 10) == 471 and adc_counts(6.0, 5.0, 10) == 1023


def _probe_lines(scn, t_end_ns: int):
    out = bytearray()
    rob = EmulatedRobot(scn, romeo_uart_sink=out.extend)
    while rob.t_ns < t_end_ns:
        rob.run_quanta(t_end_ns)
        rob.flush_sinks()
    rows = [tuple(int(x) for x in ln.split()) for ln in out.decode().splitlines() if len(ln.split()) == 4]
    return rob, rows


@pytest.mark.parametrize("gap_cm", [10, 20, 30, 50, 80])
def test_analogread_of_the_ir_pin_is_the_curve_at_the_distance(tmp_path, gap_cm):
    """The robot stands still (max wheel speed 0) with the IR 5 cm ahead of
    its centre; a box face gap_cm ahead of the IR: the sketch's analogRead(A0)
    is the curve's voltage at that distance on the Romeo's 10-bit, 5 V ADC."""
    face = 1.0 + 0.05 + gap_cm / 100.0
    scn = Scenario.load(_scenario(tmp_path, PROBE, "max_wheel_speed_mps = 0.0\n"
                                  f'[[arena.boxes]]\nname = "b"\ncx = {face + 0.1}\ncy = 1.0\nw = 0.2\nh = 1.0\n'))
    rob, rows = _probe_lines(scn, 400 * MS)
    want = adc_counts(gp2y0a21_volts(gap_cm / 100.0), 5.0, 10)
    later = [ir for t, ir, _b, _p in rows if t >= 50]   # after the first reading (38.3 ms)
    assert len(later) >= 5 and set(later) == {want}, (want, rows)
    assert rob.declaration.part("ir")["model"].counters["readings"] >= 400 // 38.3


def test_the_bumper_closes_at_contact_and_the_encoder_counts_the_wheels_turns(tmp_path):
    """Full speed (0.15 m/s) at a wall 0.5 m ahead of the robot's edge: the
    bumper (D3) reads 1 until the collision and 0 from it on; the encoder's
    pulses (the sketch's INT0 count) are the left wheel's rolled distance over
    pi * 65 mm / 20, the distance driven while free, then more while it slips."""
    scn = Scenario.load(_scenario(tmp_path, PROBE, "max_wheel_speed_mps = 0.15\n"
                                  '[[arena.boxes]]\nname = "wall"\ncx = 1.69\ncy = 1.0\nw = 0.2\nh = 2.0\n'))
    rob, rows = _probe_lines(scn, 5000 * MS)
    (t_hit, x_hit, _y, box), = rob.world.collisions
    assert box == "wall" and x_hit == pytest.approx(1.59 - 0.09, abs=1e-6)
    assert t_hit == pytest.approx((x_hit - 1.0) / 0.15 * 1e9, rel=2e-3)
    before = [b for t, _ir, b, _p in rows if t * MS < t_hit - 25 * MS]
    after = [b for t, _ir, b, _p in rows if t * MS > t_hit + 25 * MS]
    assert before and set(before) == {1} and after and set(after) == {0}
    assert rob.declaration.part("bumper")["model"].counters["closures"] == 1
    enc = rob.declaration.part("encoder")["model"]
    edge = math.pi * 0.065 / 20
    travel_l = rob.world.wheel_travel[0]
    assert travel_l == pytest.approx(0.15 * rob.world.t_ns * 1e-9, rel=2e-3)   # it rolls on while blocked
    # the part reads the world's travel at a quantum's start, the world lags its boards by up to a world
    # step (20 ms): at the run's end the count is at most two world steps and a quantum behind
    assert 0 <= travel_l - enc.counters["travel_m"] <= 0.15 * 0.042
    assert enc.counters["pulses"] == int(enc.counters["travel_m"] / edge)
    # the firmware counted them all (its last print is <= 50 ms old: a pulse every ~34 ms)
    assert enc.counters["pulses"] - 2 <= rows[-1][3] <= enc.counters["pulses"]
    free = [p for t, _ir, _b, p in rows if t * MS <= t_hit]
    assert free[-1] == pytest.approx((x_hit - 1.0) / edge, abs=2)
