import math

import pytest

from rtod_emu.models import Arena, Box, DiffDrive, HcSr04, MotorPins, SonarArenaSource

S = 1_000_000_000
MS = 1_000_000
V255 = 0.5


def drive(left_fwd, right_fwd, lpwm, rpwm, t=0):
    """Romeo pin events: M1 = left (dir 4, pwm 5), M2 = right (dir 7, pwm 6)."""
    return [(t, 4, 0, int(left_fwd)), (t, 7, 0, int(right_fwd)), (t, 5, 1, lpwm), (t, 6, 1, rpwm)]


def test_straight_drive_pwm150_one_second():
    r = DiffDrive(pose=(0, 0, 0))
    r.on_pin_events(drive(1, 1, 150, 150))
    r.advance(1 * S)
    assert r.pose.x == pytest.approx(150 / 255 * V255, abs=1e-12)   # 0.2941 m
    assert r.pose.y == pytest.approx(0, abs=1e-12)
    assert r.pose.heading == 0


def test_events_take_effect_at_their_instant():
    r = DiffDrive()
    r.on_pin_events(drive(1, 1, 255, 255) + [(250 * MS, 5, 1, 0), (250 * MS, 6, 1, 0)])
    r.advance(1 * S)
    assert r.pose.x == pytest.approx(0.125, abs=1e-12)
    # many small advances give the same as one
    r2 = DiffDrive()
    r2.on_pin_events(drive(1, 1, 255, 255) + [(250 * MS, 5, 1, 0), (250 * MS, 6, 1, 0)])
    for k in range(1, 1001):
        r2.advance(k * MS)
    assert r2.pose.x == pytest.approx(r.pose.x, abs=1e-12)


def test_in_place_right_turn():
    r = DiffDrive(pose=(1.0, 1.0, 0.0))
    r.on_pin_events(drive(1, 0, 100, 100))     # M1 forward, M2 backward = right turn
    r.advance(500 * MS)
    v = 100 / 255 * V255
    assert r.pose.heading == pytest.approx(-2 * v / 0.15 * 0.5, abs=1e-9)
    assert (r.pose.x, r.pose.y) == pytest.approx((1.0, 1.0), abs=1e-12)


def test_arc_quarter_circle():
    r = DiffDrive(pose=(0, 0, 0))
    r.on_pin_events(drive(1, 1, 100, 200))
    vl, vr = 100 / 255 * V255, 200 / 255 * V255
    w = (vr - vl) / 0.15
    radius = 0.15 / 2 * (vr + vl) / (vr - vl)
    assert radius == pytest.approx(0.225)
    t = round(math.pi / 2 / w * S)
    r.advance(t)
    assert r.pose.heading == pytest.approx(math.pi / 2, abs=1e-8)
    assert (r.pose.x, r.pose.y) == pytest.approx((radius, radius), abs=1e-8)


def test_pin_mapping_configurable_and_digital_pwm():
    pins = MotorPins(left_forward_level=0, right_forward_level=0)
    r = DiffDrive(pins=pins)
    r.on_pin_events([(0, 4, 0, 0), (0, 7, 0, 0), (0, 5, 0, 1), (0, 6, 0, 1)])  # digitalWrite HIGH on PWM
    r.advance(1 * S)
    assert r.pose.x == pytest.approx(0.5)


def test_collision_stops_and_records_once():
    arena = Arena.walled(2.0, 2.0)
    r = DiffDrive(arena, pose=(1.0, 1.0, 0.0))
    r.on_pin_events(drive(1, 1, 255, 255))
    r.advance(5 * S)
    assert r.pose.x == pytest.approx(2.0 - 0.09, abs=1e-6)
    assert len(r.collisions) == 1
    c = r.collisions[0]
    assert c.box == "wall_east"
    assert c.t_ns == pytest.approx(0.91 / 0.5 * S, abs=1000)
    assert r.in_contact
    # keeps pushing: no new event
    r.advance(6 * S)
    assert len(r.collisions) == 1 and r.pose.x == pytest.approx(2.0 - 0.09, abs=1e-6)
    # turning in place while touching: allowed, no new event; half a turn faces west
    w = 2 * V255 / 0.15
    t_half = round(math.pi / w * S)
    r.on_pin_events(drive(1, 0, 255, 255, t=6 * S))
    r.advance(6 * S + t_half)
    assert r.pose.heading == pytest.approx(-math.pi, abs=1e-6)
    assert r.pose.x == pytest.approx(2.0 - 0.09, abs=1e-6)
    assert len(r.collisions) == 1
    # forward (west) moves free again, then backward into the wall: a second event
    r.on_pin_events(drive(1, 1, 255, 255, t=r.t_ns))
    r.advance(r.t_ns + 400 * MS)
    assert not r.in_contact and r.pose.x == pytest.approx(2.0 - 0.09 - 0.2, abs=1e-6)
    r.on_pin_events(drive(0, 0, 255, 255, t=r.t_ns))
    r.advance(r.t_ns + 2 * S)
    assert len(r.collisions) == 2 and r.collisions[1].box == "wall_east"
    assert r.pose.x == pytest.approx(2.0 - 0.09, abs=1e-6)


def test_initial_pose_inside_box_rejected():
    with pytest.raises(ValueError):
        DiffDrive(Arena([Box(0, 0, 1, 1, name="b")]), pose=(0.3, 0, 0))


def test_pose_at_past_and_future():
    r = DiffDrive()
    r.on_pin_events(drive(1, 1, 255, 255))
    r.advance(100 * MS)
    assert r.pose_at(50 * MS).x == pytest.approx(0.025, abs=1e-9)
    assert r.pose_at(120 * MS).x == pytest.approx(0.060, abs=1e-9)   # predicted
    assert r.t_ns == 100 * MS                                        # nothing committed
    r.on_pin_events([(110 * MS, 5, 1, 0), (110 * MS, 6, 1, 0)])
    assert r.pose_at(120 * MS).x == pytest.approx(0.055, abs=1e-9)   # queued events used
    assert r.sensor_at(100 * MS)[0] == pytest.approx(0.05 + 0.08)


def test_rotated_box_raycast_and_incidence():
    d = Box(2.0, 0.0, 0.5, 0.5, angle_deg=45, name="diamond")
    arena = Arena([d])
    hit = arena.raycast((0.0, 0.1), 0.0, 10)
    # upper-left face: y = x - (2 - 0.25*sqrt2); at y = 0.1
    assert hit.box is d
    assert hit.distance == pytest.approx(2 - 0.25 * math.sqrt(2) + 0.1, abs=1e-12)
    assert hit.incidence_deg == pytest.approx(45, abs=1e-9)
    # head-on onto a face of a box rotated 30 deg
    b = Box(3.0, 1.0, 0.4, 1.0, angle_deg=30, name="b30")
    a = math.radians(30)
    o = (3.0 - 2 * math.cos(a), 1.0 - 2 * math.sin(a))
    hit = Arena([b]).raycast(o, a, 10)
    assert hit.distance == pytest.approx(2 - 0.2, abs=1e-12)
    assert hit.incidence_deg == pytest.approx(0, abs=1e-6)
    # behind, missing, out of range, inside
    assert arena.raycast((0, 0.1), math.pi, 10) is None
    assert arena.raycast((0, 1.0), 0.0, 10) is None
    assert arena.raycast((0, 0.1), 0.0, 1.0) is None
    assert arena.raycast((2.0, 0.0), 0.0, 10) is None


def test_wall_incidence_oblique():
    arena = Arena([Box(2.0, 0.0, 0.1, 10.0, name="wall")])   # face at x = 1.95
    hit = arena.raycast((0, 0), math.radians(40), 10)
    assert hit.distance == pytest.approx(1.95 / math.cos(math.radians(40)))
    assert hit.incidence_deg == pytest.approx(40)


def test_sonar_cone_picks_nearest_valid_ray():
    wall = Box(3.05, 0.0, 0.1, 6.0, name="far_wall")                # face at x = 3.0
    a = math.radians(10)
    post = Box(0.5 * math.cos(a) + 0.08, 0.5 * math.sin(a), 0.05, 0.05, angle_deg=10, name="post")
    arena = Arena([wall, post])
    robot = DiffDrive(arena, pose=(0.0, 0.0, 0.0))
    sonar = SonarArenaSource(arena, robot)                           # rays at 0, +-5, +-10, +-15
    e = sonar(0)
    assert e.distance_m == pytest.approx(0.5 - 0.025, abs=1e-9)      # the post on the 10 deg ray
    assert e.incidence_deg == pytest.approx(0, abs=1e-6)
    narrow = SonarArenaSource(arena, robot, rays=1)
    assert narrow(0).distance_m == pytest.approx(3.0 - 0.08)
    # the whole chain: HC-SR04 fed by the sonar
    sensor = HcSr04(sonar)
    (r, _), (f, _) = sensor.on_trig_edges([(0, 1), (10_000, 0)])
    assert f - r == round(2 * 0.475 / 343.42 * 1e9)


def test_steep_incidence_gives_no_echo():
    arena = Arena([Box(2.05, 0.0, 0.1, 40.0, name="wall")])
    heading = math.radians(78)                                      # rays at 63..93 deg incidence
    robot = DiffDrive(arena, pose=(0.0, 0.0, heading))
    assert SonarArenaSource(arena, robot)(0) is None
    robot2 = DiffDrive(arena, pose=(0.0, 0.0, math.radians(50)))   # 35..65: some rays valid
    e = SonarArenaSource(arena, robot2)(0)
    assert e is not None and e.incidence_deg < 60
    assert e.incidence_deg == pytest.approx(35, abs=1e-6)
    assert HcSr04(SonarArenaSource(arena, robot)).on_trig_edges([(0, 1), (10_000, 0)])[1][0] \
        - 470_000 == 38_000_000


@pytest.mark.parametrize("bad", [lambda: Box(0, 0, -1, 1), lambda: Box(0, 0, 1, 0),
                                 lambda: Arena.walled(-1, 2), lambda: DiffDrive(wheel_base_m=0),
                                 lambda: DiffDrive(max_substep_ns=0),
                                 lambda: SonarArenaSource(Arena(), DiffDrive(), rays=0),
                                 lambda: SonarArenaSource(Arena(), DiffDrive(), max_incidence_deg=120)])
def test_bad_config(bad):
    with pytest.raises(ValueError):
        bad()


def test_advance_backwards_rejected():
    r = DiffDrive()
    r.advance(10)
    with pytest.raises(ValueError):
        r.advance(5)
