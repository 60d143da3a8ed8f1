"""The C++ world (emu/kernel/world.cpp) against the Python model
(rtod_emu.models.world), bit for bit, on randomized inputs.

Values are compared by type and repr (a float's repr round-trips its bits,
so this is bit-exact, with -0.0 != 0.0 and NaN == NaN), boxes by their
index in the arena. Every randomized test is a seeded loop (and a few
hypothesis searches), so a failure names its seed and case. `make test` runs
the first quarter of each search, RTOD_TEST_EFFORT=full all of it
(rtod_tools.effort); the counts each search must reach scale with it.
"""
from __future__ import annotations

import itertools
import math
import random
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtod_emu.models import world as W
from rtod_tools.effort import cases
from rtod_link.native import load_rig_module

K = load_rig_module("kernel")

MS = 1_000_000
S = 1_000_000_000


# ------------------------------------------------------------------ helpers
def same(a, b) -> bool:
    """Exact equality: the same types and the same repr (a float's repr
    round-trips its bits and tells -0.0 from 0.0; NaN equals NaN)."""
    return type(a) is type(b) and repr(a) == repr(b)


def assert_same(a, b, what=""):
    assert same(a, b), f"{what}: python {a!r} != kernel {b!r}"


def both_raise(fpy, fk, what=""):
    """Both raise ValueError with the same message, or both return the same."""
    try:
        rp = fpy()
    except ValueError as e:
        with pytest.raises(ValueError) as ek:
            fk()
        assert str(ek.value) == str(e), what
        return None
    rk = fk()
    return rp, rk


def echo(e):
    """A Python Echo (NamedTuple) or a kernel Echo as a tuple, or None."""
    return None if e is None else (e.distance_m, e.incidence_deg)


def index_of(py_arena, box) -> int | None:
    if box is None:
        return None
    for i, b in enumerate(py_arena.boxes):
        if b is box:
            return i
    raise AssertionError("box not in arena")


def py_hit(py_arena, h):
    return None if h is None else (h.distance, h.incidence_deg, index_of(py_arena, h.box))


def rnd_float(r: random.Random) -> float:
    k = r.random()
    if k < 0.05:
        return struct.unpack("<d", struct.pack("<Q", r.getrandbits(64)))[0]   # any bits
    if k < 0.10:
        return r.random() * 5e-324 * r.getrandbits(52)                          # subnormal
    if k < 0.15:
        return r.choice([0.0, -0.0, math.inf, -math.inf, math.nan, 1.0, 2.0 ** -1023, 2.0 ** 1023])
    return r.uniform(-1, 1) * 10 ** r.uniform(-9, 4)


def rnd_box(r: random.Random, name: str, scale: float = 1.0, region=(-2.0, 2.0, -2.0, 2.0)):
    angle = r.choice([0.0, 90.0, 180.0, -90.0, 45.0, 30.0, r.uniform(-360, 360), r.uniform(-1e4, 1e4)])
    x0, x1, y0, y1 = region
    args = (r.uniform(x0, x1) * scale, r.uniform(y0, y1) * scale, r.uniform(0.01, 1.5) * scale * (x1 - x0) / 4,
            r.uniform(0.01, 1.5) * scale * (y1 - y0) / 4, angle, name)
    return W.Box(*args), K.Box(*args)


# ------------------------------------------------------------ scalar helpers
def test_hypot_is_cpythons():
    r = random.Random(11)
    for i in range(cases(300_000)):
        a, b = rnd_float(r), rnd_float(r)
        assert_same(math.hypot(a, b), K.world_hypot(a, b), f"case {i}: hypot({a!r}, {b!r})")


def test_hypot_is_not_libms_hypot():
    """Why py_hypot exists: CPython's hypot differs from libm's in the last bit."""
    import ctypes
    import ctypes.util

    libm = ctypes.CDLL(ctypes.util.find_library("m"))
    libm.hypot.restype = ctypes.c_double
    libm.hypot.argtypes = [ctypes.c_double, ctypes.c_double]
    r = random.Random(3)
    pairs = [(r.random(), r.random() * 10 ** r.uniform(-5, 0)) for _ in range(50_000)]
    assert any(math.hypot(a, b) != libm.hypot(a, b) for a, b in pairs)
    assert all(same(math.hypot(a, b), K.world_hypot(a, b)) for a, b in pairs)


def test_int_true_division():
    r = random.Random(5)
    for i in range(100_000):
        a = r.randrange(-(2 ** r.randrange(1, 64)), 2 ** r.randrange(1, 64))
        b = r.randrange(1, 2 ** r.randrange(1, 64)) * r.choice([1, -1])
        a = max(-(2 ** 63) + 1, min(2 ** 63 - 1, a))
        assert_same(a / b, K._world_int_div(a, b), f"case {i}: {a} / {b}")


# ---------------------------------------------------------------------- Box
@pytest.mark.parametrize("args", [
    (math.inf, 0, 1, 1, 0, "a"), (0, math.nan, 1, 1, 0, "b"), (0, 0, 1, 1, -math.inf, "c"),
    (0, 0, 0.0, 1, 0, "d"), (0, 0, 1, -2.5, 0, ""), (0, 0, math.nan, 1, 0, "x'y"),
    (0, 0, 1, math.inf, 0, 'q"'), (0, 0, 1e-320, 0.0, 0, "it's \"q\"\n"), (0, 0, -0.0, 1e16, 0, "z"),
    (0, 0, 1e-5, -1.5e-07, 0, "\t\\"), (0, 0, 0.0001, -123456789012345.6, 0, "w"),
])
def test_box_validation_messages(args):
    args = tuple(float(a) if not isinstance(a, str) else a for a in args)
    assert both_raise(lambda: W.Box(*args), lambda: K.Box(*args), repr(args)) is None


def test_box_geometry_random():
    r = random.Random(1)
    n_hits = n_inside = 0
    n = cases(1500)
    for case in range(n):
        pb, kb = rnd_box(r, f"b{case}", scale=r.choice([1.0, 1.0, 1e-3, 1e3]))
        assert_same(pb.corners(), kb.corners(), f"case {case} corners")
        corners = pb.corners()
        for _ in range(30):
            k = r.random()
            if k < 0.2:
                x, y = r.choice(corners)                               # exactly at a corner
            elif k < 0.3:
                (x0, y0), (x1, y1) = r.sample(corners, 2)
                f = r.random()
                x, y = x0 + (x1 - x0) * f, y0 + (y1 - y0) * f          # on an edge / inside
            elif k < 0.4:
                x, y = pb.cx + r.uniform(-0.1, 0.1) * pb.w, pb.cy + r.uniform(-0.1, 0.1) * pb.h
            else:
                x, y = pb.cx + r.uniform(-3, 3) * pb.w, pb.cy + r.uniform(-3, 3) * pb.h
            assert_same(pb.to_local(x, y), kb.to_local(x, y), f"case {case} to_local")
            assert_same(pb.signed_distance(x, y), kb.signed_distance(x, y), f"case {case} sd({x!r}, {y!r})")
            for _ in range(6):
                k = r.random()
                if k < 0.25:
                    cx, cy = r.choice(corners)                         # at a corner
                    a = math.atan2(cy - y, cx - x)
                elif k < 0.45:                                         # along the box's axes
                    a = math.radians(pb.angle_deg) + r.choice([0, 1, 2, 3, -1]) * math.pi / 2
                elif k < 0.55:
                    a = r.choice([0.0, math.pi / 2, math.pi, -math.pi / 2, 2 * math.pi, 1e-13, -1e-12])
                else:
                    a = r.uniform(-4 * math.pi, 4 * math.pi)
                hp, hk = pb.raycast(x, y, a), kb.raycast(x, y, a)
                assert_same(hp, hk, f"case {case} raycast({x!r}, {y!r}, {a!r})")
                n_hits += hp is not None
                n_inside += pb.signed_distance(x, y) < 0
    assert n_hits > 50_000 * n / 1500 and n_inside > 10_000 * n / 1500


def test_box_grazing_rays():
    """Rays along a face's line, from a face, from inside, parallel within _EPS."""
    r = random.Random(2)
    for case in range(cases(3000)):
        angle = r.choice([0.0, 90.0, 180.0, 270.0, -90.0, 1e-10])
        args = (r.uniform(-1, 1), r.uniform(-1, 1), r.uniform(0.1, 1), r.uniform(0.1, 1), angle, "g")
        pb, kb = W.Box(*args), K.Box(*args)
        hx, hy = pb.w / 2, pb.h / 2
        for lx, ly in ((-hx - 0.5, hy), (-hx - 0.5, -hy), (hx, -hy - 0.3), (0.0, hy), (-hx, 0.0),
                       (hx + 1e-15, 0.0), (0.0, 0.0), (hx + 0.2, hy + 1e-13), (-hx - 1, r.uniform(-hy, hy))):
            c, s = math.cos(math.radians(angle)), math.sin(math.radians(angle))
            x, y = pb.cx + lx * c - ly * s, pb.cy + lx * s + ly * c
            for a in (0.0, math.pi / 2, math.pi, -math.pi / 2, math.radians(angle),
                      math.radians(angle) + math.pi / 2, math.radians(angle) + 1e-12,
                      math.radians(angle) + 2e-12, r.uniform(-math.pi, math.pi)):
                assert_same(pb.raycast(x, y, a), kb.raycast(x, y, a), f"case {case} ({x!r}, {y!r}, {a!r})")
            assert_same(pb.signed_distance(x, y), kb.signed_distance(x, y), f"case {case} sd")


@settings(max_examples=cases(3000), deadline=None)
@given(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(1e-6, 1e3), st.floats(1e-6, 1e3),
       st.floats(-1e4, 1e4), st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-10, 10))
def test_box_hypothesis(cx, cy, w, h, ang, x, y, a):
    pb, kb = W.Box(cx, cy, w, h, ang, "h"), K.Box(cx, cy, w, h, ang, "h")
    assert_same(pb.signed_distance(x, y), kb.signed_distance(x, y), "sd")
    assert_same(pb.raycast(x, y, a), kb.raycast(x, y, a), "raycast")


# -------------------------------------------------------------------- Arena
def make_arenas(r: random.Random, n_boxes: int | None = None, walled: bool | None = None,
                size=(0.3, 4.0)):
    n = r.randrange(0, 7) if n_boxes is None else n_boxes
    width, height = r.uniform(*size), r.uniform(*size)
    region = (-2.0, 2.0, -2.0, 2.0) if size[1] > 2 else (0.0, width, 0.0, height)
    pairs = [rnd_box(r, r.choice([f"box{i}", "crate", "wall_east"]), region=region) for i in range(n)]
    pboxes, kboxes = [p for p, _ in pairs], [k for _, k in pairs]
    if walled is None:
        walled = r.random() < 0.8
    if walled:
        th = r.choice([0.05, r.uniform(0.001, 0.3)])
        origin = r.choice([(0.0, 0.0), (r.uniform(-3, 3), r.uniform(-3, 3))])
        pa = W.Arena.walled(width, height, th, origin, pboxes)
        ka = K.Arena.walled(width, height, th, origin, kboxes)
    else:
        pa, ka = W.Arena(pboxes), K.Arena(kboxes)
    return pa, ka


def test_arena_walled_boxes_and_validation():
    r = random.Random(4)
    for case in range(500):
        pa, ka = make_arenas(r)
        kb = ka.boxes
        assert len(pa.boxes) == len(kb)
        for p, k in zip(pa.boxes, kb):
            assert p.name == k.name
            assert_same((p.cx, p.cy, p.w, p.h, p.angle_deg), (k.cx, k.cy, k.w, k.h, k.angle_deg), f"case {case}")
    for bad in [(0.0, 1.0, 0.05), (1.0, -1.0, 0.05), (1.0, 1.0, 0.0), (math.nan, 1.0, 0.05),
                (1.0, math.inf, 0.05), (1.0, 1.0, -math.inf), (-0.0, 1.0, 1.0), (1.0, 1.0, -1e-300)]:
        assert both_raise(lambda: W.Arena.walled(*bad), lambda: K.Arena.walled(*bad), repr(bad)) is None
    # add() appends, as the Python's
    pa, ka = W.Arena(), K.Arena()
    pa.add(W.Box(1, 2, 3, 4, 5, "n"))
    ka.add(K.Box(1, 2, 3, 4, 5, "n"))
    assert [b.name for b in ka.boxes] == ["n"]
    assert_same(py_hit(pa, pa.raycast((-5.0, 2.0), 0.0)), ka.raycast((-5.0, 2.0), 0.0), "after add")


def test_arena_queries_random():
    r = random.Random(6)
    n_hits = n_overlap = 0
    n = cases(600)
    for case in range(n):
        pa, ka = make_arenas(r)
        for _ in range(60):
            x, y = r.uniform(-4, 6), r.uniform(-4, 6)
            if pa.boxes and r.random() < 0.2:
                x, y = r.choice(r.choice(pa.boxes).corners())
            a = r.uniform(-7, 7) if r.random() < 0.8 else r.choice([0.0, math.pi / 2, math.pi, -math.pi / 2])
            mr = r.choice([math.inf, 10.0, r.uniform(0, 3), 0.0])
            hp = py_hit(pa, pa.raycast((x, y), a, mr))
            assert_same(hp, ka.raycast((x, y), a, mr), f"case {case} raycast(({x!r}, {y!r}), {a!r}, {mr!r})")
            if mr == math.inf:
                assert_same(hp, ka.raycast((x, y), a), f"case {case} default range")
            n_hits += hp is not None
            rad = r.choice([0.0, 0.09, r.uniform(0, 1)])
            g, b = pa.clearance(x, y, rad)
            assert_same((g, index_of(pa, b)), ka.clearance(x, y, rad), f"case {case} clearance")
            o = index_of(pa, pa.overlapping(x, y, rad))
            assert_same(o, ka.overlapping(x, y, rad), f"case {case} overlapping")
            n_overlap += o is not None
    assert n_hits > 5_000 * n / 600 and n_overlap > 5_000 * n / 600


# ---------------------------------------------------------------- DiffDrive
def _pins(r: random.Random):
    if r.random() < 0.7:
        d = {}
    else:
        d = dict(left_dir=r.choice([4, 3]), left_pwm=r.choice([5, 3]), right_dir=r.choice([7, 8]),
                 right_pwm=r.choice([6, 8]), left_forward_level=r.choice([1, 0, 2]),
                 right_forward_level=r.choice([1, 0]))
    return W.MotorPins(**d), K.MotorPins(**d)


class Pair:
    """A Python DiffDrive (+ sonar) and its kernel twin, driven alike."""

    def __init__(self, r: random.Random, pa, ka, kw, sonar_kw):
        pp, kp = _pins(r)
        self.pins = pp
        self.pa, self.ka = pa, ka
        self.py = W.DiffDrive(pa, pins=pp, **kw)
        self.k = K.DiffDrive(ka, pins=kp, **kw)
        self.last = None
        self.ps = W.SonarArenaSource(pa, self.py, **sonar_kw)
        self.ks = K.SonarArenaSource(ka, self.k, **sonar_kw)

    def feed(self, evs):
        self.py.on_pin_events(evs)
        self.k.on_pin_events(evs)

    def check(self, what):
        p, k = self.py, self.k
        assert p.t_ns == k.t_ns, what
        assert_same(tuple(p.pose), k.pose, f"{what}: pose")
        assert p.in_contact == k.in_contact, what
        assert_same(p.wheel_speeds(), k.wheel_speeds(), f"{what}: wheel_speeds")
        assert p.late_events == k.late_events, what
        assert len(p._pending) == k.pending_events, what
        assert_same([tuple(c) for c in p.collisions], k.collisions, f"{what}: collisions")
        assert [self.pa.boxes[j].name for j in k.collision_boxes] == [c.box for c in p.collisions], what
        # history: the same length and oldest entry (trimming), and the
        # entries recorded since the last check (entries never change)
        ph = p._hist
        assert len(ph) == k.history_size, what
        start = 0
        if self.last is not None:
            j = len(ph) - 1
            while j >= 0 and ph[j] is not self.last:
                j -= 1
            start = j + 1
        assert_same([ph[0]] + list(itertools.islice(ph, start, None)),
                    [k.history_at(0)] + k.history_since(start), f"{what}: history")
        self.last = ph[-1]

    def query(self, t, what):
        """pose_at, sensor_at and the sonar at t (past or future)."""
        out = both_raise(lambda: self.py.pose_at(t), lambda: self.k.pose_at(t), f"{what}: pose_at({t})")
        if out is None:
            return False
        assert_same(tuple(out[0]), out[1], f"{what}: pose_at({t})")
        assert_same(self.py.sensor_at(t), self.k.sensor_at(t), f"{what}: sensor_at({t})")
        assert_same(echo(self.ps(t)), echo(self.ks(t)), f"{what}: sonar({t})")
        return True


def _command(r: random.Random, pins, t):
    """One drive command: both directions and both duties at t (or spread)."""
    ld = r.choice([0, 1, 1, 1])
    rd = ld if r.random() < 0.6 else r.choice([0, 1])
    duty = [r.choice([0, 255, 255, 128, r.randrange(256)]) for _ in range(2)]
    evs = [(t, pins.left_dir, 0, ld), (t + r.choice([0, 0, 1, 1000]), pins.right_dir, 0, rd)]
    for pin, d in ((pins.left_pwm, duty[0]), (pins.right_pwm, duty[1])):
        k = r.random()
        if k < 0.7:
            evs.append((t, pin, 1, d))
        else:   # digitalWrite on a PWM pin (0/255)
            evs.append((t, pin, 0, r.choice([0, 1, 5])))
    if r.random() < 0.3:
        r.shuffle(evs)
    return evs


def _noise(r: random.Random, pins, t):
    pin = r.choice([pins.left_dir, pins.left_pwm, pins.right_dir, pins.right_pwm, 13, 2])
    kind = r.choice([0, 1, 2, 3])
    value = r.choice([0, 1, 127, 128, 255, 256, -3, r.randrange(-10, 400)])
    return [(t, pin, kind, value)]


def _start_pose(r: random.Random, pa, radius):
    for _ in range(1000):
        x, y = r.uniform(-0.5, 2), r.uniform(-0.5, 2)
        if pa.overlapping(x, y, radius) is None:
            return x, y, r.uniform(-math.pi, math.pi)
    return None


def run_drive_case(seed: int, steps: int = 150) -> dict:
    r = random.Random(seed)
    pa, ka = make_arenas(r, n_boxes=r.randrange(0, 4), walled=r.random() < 0.9, size=(0.4, 1.6))
    kw = dict(wheel_base_m=r.choice([0.15, r.uniform(0.05, 0.5)]),
              max_wheel_speed_mps=r.choice([0.5, 0.5, 1.0, 0.15, r.uniform(0, 3), 0.0]),
              radius_m=r.choice([0.09, r.uniform(0, 0.3), 0.0]),
              sensor_offset_m=r.choice([0.08, 0.10, r.uniform(-0.1, 0.3)]),
              max_substep_ns=r.choice([5 * MS, 1 * MS, 333_333, 7 * MS, 20 * MS]),
              release_m=r.choice([0.001, 0.0, r.uniform(0, 0.05)]),
              history_ns=r.choice([1 * S, 50 * MS, 200 * MS, 0]),
              t0_ns=r.choice([0, 0, r.randrange(0, 10 * S)]))
    pose = _start_pose(r, pa, kw["radius_m"])
    if pose is None:
        return {}
    sonar_kw = dict(cone_half_deg=r.choice([15.0, 0.0, r.uniform(0, 89)]), rays=r.choice([7, 1, 2, 5, 12]),
                    max_incidence_deg=r.choice([60.0, 90.0, 0.0, r.uniform(0, 90)]),
                    max_range_m=r.choice([10.0, 4.0, r.uniform(0.1, 5)]))
    both = Pair(r, pa, ka, dict(kw, pose=pose), sonar_kw)
    pins = both.pins
    t = kw["t0_ns"]
    stats = {"collisions": 0, "releases": 0, "queries": 0, "late": 0, "too_old": 0}
    was_contact = False
    for step in range(steps):
        what = f"seed {seed} step {step}"
        # new motor events around now (some late, some ahead)
        evs = []
        for _ in range(r.choice([0, 0, 0, 1, 1, 2, 3])):
            te = t + r.choice([0, r.randrange(0, 20 * MS), r.randrange(0, 100 * MS), -r.randrange(0, 5 * MS)])
            evs += _command(r, pins, te) if r.random() < 0.7 else _noise(r, pins, te)
        if evs:
            both.feed(evs)
        # queries in the past and the future, before advancing
        for _ in range(r.choice([0, 1, 2])):
            tq = t + r.choice([r.randrange(-300 * MS, 1), r.randrange(1, 60 * MS), 0, -1, 1,
                               r.randrange(-2 * S, -S)])
            stats["queries"] += 1
            if not both.query(tq, what):
                stats["too_old"] += 1
        k = r.random()
        if k < 0.55:
            dt = 20 * MS                   # the scheduler's WORLD_STEP_NS
        elif k < 0.75:
            dt = r.randrange(0, 20 * MS)   # sub-steps
        elif k < 0.9:
            dt = r.choice([0, 1, 2, 999])
        else:
            dt = r.randrange(20 * MS, 100 * MS)
        if r.random() < 0.02:              # advance into the past: both refuse
            assert both_raise(lambda: both.py.advance(t - 1), lambda: both.k.advance(t - 1), what) is None
        t += dt
        both.py.advance(t)
        both.k.advance(t)
        both.check(what)
        if was_contact and not both.py.in_contact:
            stats["releases"] += 1
        was_contact = both.py.in_contact
    stats["collisions"] = len(both.py.collisions)
    stats["late"] = both.py.late_events
    return stats


def test_diffdrive_random_runs():
    total = {}
    n = 0
    seeds = cases(300)
    for seed in range(seeds):
        s = run_drive_case(seed)
        n += bool(s)
        for k, v in s.items():
            total[k] = total.get(k, 0) + v
    f = seeds / 300
    assert n > 250 * f
    # the runs must have exercised what they claim to
    assert total["collisions"] > 120 * f, total
    assert total["releases"] > 80 * f, total
    assert total["late"] > 1000 * f, total
    assert total["too_old"] > 1000 * f, total
    assert total["queries"] > 30_000 * f, total


def test_diffdrive_scheduler_like_runs():
    """Default parameters, a walled 2 x 1.5 m arena with rotated boxes,
    20 ms steps, commands at arbitrary instants (partial sub-steps), sonar
    pings at 60 ms: several virtual seconds, collisions and escapes."""
    n_coll = 0
    seeds = cases(40)
    for seed in range(seeds):
        r = random.Random(1000 + seed)
        boxes = [("crate", 1.2, 0.75, 0.3, 0.2, r.uniform(-60, 60)), ("post", 0.5, 1.1, 0.1, 0.1, 45.0)]
        pa = W.Arena.walled(2.0, 1.5, boxes=[W.Box(cx, cy, w, h, a, n) for n, cx, cy, w, h, a in boxes])
        ka = K.Arena.walled(2.0, 1.5, boxes=[K.Box(cx, cy, w, h, a, n) for n, cx, cy, w, h, a in boxes])
        py = W.DiffDrive(pa, pose=(0.3, 0.3, r.uniform(-3, 3)), max_wheel_speed_mps=0.15, sensor_offset_m=0.1)
        k = K.DiffDrive(ka, pose=py.pose, max_wheel_speed_mps=0.15, sensor_offset_m=0.1)
        ps, ks = W.SonarArenaSource(pa, py), K.SonarArenaSource(ka, k)
        t = 0
        next_cmd = 0
        for step in range(600):
            t1 = t + 20 * MS
            while next_cmd < t1:
                # forward, or a right turn (M1 fwd, M2 back), as the firmware
                fwd = r.random() < 0.7
                ev = [(next_cmd, 4, 0, 1), (next_cmd, 7, 0, int(fwd)), (next_cmd, 5, 1, 255), (next_cmd, 6, 1, 255)]
                py.on_pin_events(ev)
                k.on_pin_events(ev)
                next_cmd += r.randrange(5 * MS, 400 * MS)
            for tp in range(t, t1, 60 * MS):
                tq = tp + r.randrange(0, 60 * MS)
                assert_same(echo(ps(tq)), echo(ks(tq)), f"seed {seed} step {step} ping")
            py.advance(t1)
            k.advance(t1)
            t = t1
            assert_same(tuple(py.pose), k.pose, f"seed {seed} step {step}")
        assert_same([tuple(c) for c in py.collisions], k.collisions, f"seed {seed} collisions")
        assert_same(list(py._hist), k.history, f"seed {seed} history")
        n_coll += len(py.collisions)
    assert n_coll > 40 * seeds / 40


def test_diffdrive_stale_room_overlap_is_ported():
    """world.py quirk (kept for the traces): after a collision in a full
    sub-step, a shorter last sub-step of the same _move may skip the overlap
    test (stale free room) and move 1 mm into the box. The kernel does the same."""
    pa = W.Arena([W.Box(1.5, 0.0, 1.0, 2.0, 0.0, "wall")])
    ka = K.Arena([K.Box(1.5, 0.0, 1.0, 2.0, 0.0, "wall")])
    py, k = W.DiffDrive(pa, pose=(0.908, 0.0, 0.0)), K.DiffDrive(ka, pose=(0.908, 0.0, 0.0))
    ev = [(0, 4, 0, 1), (0, 7, 0, 1), (0, 5, 1, 255), (0, 6, 1, 255)]
    py.on_pin_events(ev)
    k.on_pin_events(ev)
    py.advance(7 * MS)
    k.advance(7 * MS)
    assert_same(tuple(py.pose), k.pose)
    assert_same([tuple(c) for c in py.collisions], k.collisions)
    assert pa.boxes[0].signed_distance(py.pose.x, py.pose.y) < py.radius_m   # inside the wall
    assert ka.overlapping(k.pose[0], k.pose[1], 0.09) == 0


def test_diffdrive_validation_and_errors():
    box = dict(cx=1.0, cy=1.0, w=0.5, h=0.5, angle_deg=10.0, name="it's")
    pa, ka = W.Arena([W.Box(**box)]), K.Arena([K.Box(**box)])
    bad = [dict(wheel_base_m=0.0), dict(wheel_base_m=-1.0), dict(wheel_base_m=math.nan),
           dict(max_wheel_speed_mps=-0.5), dict(max_wheel_speed_mps=math.inf), dict(radius_m=-1e-9),
           dict(max_substep_ns=0), dict(max_substep_ns=-5), dict(release_m=-0.001), dict(release_m=math.nan),
           dict(history_ns=-1), dict(pose=(1.0, 1.0, 0.0)), dict(pose=(1.2, 0.8, 0.0), radius_m=0.2),
           dict(pose=(1.0, 1.2, 0.0), radius_m=3.5e-5), dict(pose=(-0.0, 1.0, 1.0), radius_m=1e16)]
    for kw in bad:
        assert both_raise(lambda: W.DiffDrive(pa, **kw), lambda: K.DiffDrive(ka, **kw), repr(kw)) is None, kw
    # no arena: an empty one of its own
    py, k = W.DiffDrive(), K.DiffDrive()
    ev = [(0, 4, 0, 1), (0, 7, 0, 0), (0, 5, 1, 200), (0, 6, 1, 100), (3 * MS, 6, 0, 1)]
    py.on_pin_events(ev)
    k.on_pin_events(ev)
    for t in (10 * MS, 10 * MS, 1 * S + 7, 2 * S):
        py.advance(t)
        k.advance(t)
        assert_same(tuple(py.pose), k.pose, f"t {t}")
    assert_same(list(py._hist), k.history)
    assert both_raise(lambda: py.advance(S), lambda: k.advance(S)) is None
    assert both_raise(lambda: py.pose_at(0), lambda: k.pose_at(0)) is None
    assert both_raise(lambda: py.pose_at(-5), lambda: k.pose_at(-5)) is None


def test_integrate_random():
    r = random.Random(8)
    for i in range(100_000):
        x, y, h = r.uniform(-5, 5), r.uniform(-5, 5), r.uniform(-10, 10)
        v = r.choice([0.0, -0.0, r.uniform(-2, 2)])
        w = r.choice([0.0, 1e-13, -5e-13, 1e-12, r.uniform(-20, 20), r.uniform(-1e-11, 1e-11)])
        dt = r.choice([0.005, 1e-9, r.uniform(0, 0.2)]) * r.choice([1.0, r.random()])
        assert_same(W.DiffDrive._integrate(x, y, h, v, w, dt), K.DiffDrive.integrate(x, y, h, v, w, dt),
                    f"case {i}")


def test_pending_order_ties_and_late_events():
    """Events at one instant apply in arrival order; late ones at the present."""
    py, k = W.DiffDrive(), K.DiffDrive()
    r = random.Random(9)
    t = 0
    for step in range(2000):
        evs = [(t + r.choice([-2 * MS, 0, 0, MS, 3 * MS]), r.choice([4, 5, 6, 7]), r.choice([0, 1]),
                r.choice([0, 1, 255, 100])) for _ in range(r.randrange(0, 5))]
        py.on_pin_events(evs)
        k.on_pin_events(evs)
        assert_same(py.wheel_speeds(), k.wheel_speeds())
        t += r.choice([0, MS, 2 * MS, 20 * MS])
        py.advance(t)
        k.advance(t)
        assert_same(tuple(py.pose), k.pose, f"step {step}")
        s = k.state
        assert (s["ldir"], s["lpwm"], s["rdir"], s["rpwm"]) == (py._st.ldir, py._st.lpwm, py._st.rdir, py._st.rpwm)
    assert py.late_events == k.late_events > 100


# -------------------------------------------------------------------- sonar
def test_sonar_validation():
    pa, ka = W.Arena(), K.Arena()
    py, k = W.DiffDrive(pa), K.DiffDrive(ka)
    for kw in [dict(cone_half_deg=90.0), dict(cone_half_deg=-1.0), dict(cone_half_deg=math.nan),
               dict(rays=0), dict(rays=-3), dict(max_incidence_deg=90.5), dict(max_incidence_deg=-0.1),
               dict(max_range_m=0.0), dict(max_range_m=math.inf), dict(max_range_m=-2.0)]:
        assert both_raise(lambda: W.SonarArenaSource(pa, py, **kw), lambda: K.SonarArenaSource(ka, k, **kw),
                          repr(kw)) is None
    for rays in (1, 2, 7, 13):
        for cone in (0.0, 15.0, 89.9, 33.3):
            ps, ks = W.SonarArenaSource(pa, py, cone, rays), K.SonarArenaSource(ka, k, cone, rays)
            assert_same(ps._offsets, ks.offsets, f"{rays} rays {cone}")


def test_sonar_echo_random():
    r = random.Random(10)
    n_echo = 0
    n = cases(400)
    for case in range(n):
        pa, ka = make_arenas(r)
        # the robot in an empty arena: the sonar casts in its own
        py, k = W.DiffDrive(pose=(1.0, 0.5, 0.3)), K.DiffDrive(pose=(1.0, 0.5, 0.3))
        kw = dict(cone_half_deg=r.choice([15.0, 0.0, r.uniform(0, 89)]), rays=r.choice([7, 1, 2, 9]),
                  max_incidence_deg=r.choice([60.0, 90.0, 0.0, r.uniform(0, 90)]),
                  max_range_m=r.choice([10.0, 4.0, r.uniform(0.05, 5)]))
        ps, ks = W.SonarArenaSource(pa, py, **kw), K.SonarArenaSource(ka, k, **kw)
        for _ in range(50):
            x, y, h = r.uniform(-4, 6), r.uniform(-4, 6), r.uniform(-7, 7)
            e = echo(ps.echo_from(x, y, h))
            assert_same(e, echo(ks.echo_from(x, y, h)), f"case {case}")
            n_echo += e is not None
        assert_same(echo(ps(0)), echo(ks(0)), f"case {case} at 0")
        assert_same(echo(ps(0)), echo(ks.at(0)), f"case {case} at(0)")
    assert n_echo > 2000 * n / 400


def test_sonar_as_the_kernels_hcsr04_source():
    """The kernel's HcSr04 pinging through SonarArenaSource (a DistanceSource)
    while the robot drives: the same ECHO edges as the Python models."""
    from rtod_emu.models.hcsr04 import HcSr04

    boxes = [("crate", 1.2, 0.75, 0.3, 0.2, 25.0)]
    pa = W.Arena.walled(2.0, 1.5, boxes=[W.Box(cx, cy, w, h, a, n) for n, cx, cy, w, h, a in boxes])
    ka = K.Arena.walled(2.0, 1.5, boxes=[K.Box(cx, cy, w, h, a, n) for n, cx, cy, w, h, a in boxes])
    kw = dict(pose=(0.4, 0.4, 0.3), max_wheel_speed_mps=0.15, sensor_offset_m=0.1)
    py, k = W.DiffDrive(pa, **kw), K.DiffDrive(ka, **kw)
    hp, hk = HcSr04(W.SonarArenaSource(pa, py)), K.HcSr04(K.SonarArenaSource(ka, k))
    assert isinstance(K.SonarArenaSource(ka, k), K.DistanceSource)
    r = random.Random(13)
    t, n_echo = 0, 0
    for step in range(300):
        if step % 25 == 0:
            fwd = r.random() < 0.6
            ev = [(t + 3 * MS, 4, 0, 1), (t + 3 * MS, 7, 0, int(fwd)), (t + 3 * MS, 5, 1, 255), (t + 3 * MS, 6, 1, 255)]
            py.on_pin_events(ev)
            k.on_pin_events(ev)
        trig = [(t + 7 * MS, 1), (t + 7 * MS + 10_000, 0)]
        ep, ek = hp.on_trig_edges(trig), hk.on_trig_edges(trig)
        assert ep == [tuple(e) for e in ek], f"step {step}"
        n_echo += len(ep) == 2 and ep[1][0] - ep[0][0] != hp.no_echo_ns
        t += 60 * MS
        for tt in range(t - 40 * MS, t + 1, 20 * MS):
            py.advance(tt)
            k.advance(tt)
    assert_same(tuple(py.pose), k.pose)
    assert n_echo > 100


# --------------------------------------------------------------- benchmark
def test_kernel_world_speed(capsys):
    """ns (CPU time of this thread: the machine may be busy) per 7-ray echo
    in a walled arena with two boxes, and per 20 ms advance."""
    import time

    boxes = [("crate", 1.2, 0.75, 0.3, 0.2, 20.0), ("post", 0.5, 1.1, 0.1, 0.1, 45.0)]
    ka = K.Arena.walled(2.0, 1.5, boxes=[K.Box(cx, cy, w, h, a, n) for n, cx, cy, w, h, a in boxes])
    r = random.Random(12)
    poses = [(r.uniform(0.1, 1.9), r.uniform(0.1, 1.4), r.uniform(-4, 4)) for _ in range(1000)]
    evs, tc = [], 0
    while tc < 200 * S:
        fwd = r.random() < 0.7
        evs += [(tc, 4, 0, 1), (tc, 7, 0, int(fwd)), (tc, 5, 1, 255), (tc, 6, 1, 255)]
        tc += r.randrange(5 * MS, 400 * MS)
    ns_echo, ns_adv = [], []
    for _ in range(3):
        k = K.DiffDrive(ka, pose=(0.3, 0.3, 0.4), max_wheel_speed_mps=0.15, sensor_offset_m=0.1)
        ks = K.SonarArenaSource(ka, k)
        t0 = time.thread_time_ns()
        K._world_bench_echo(ks, poses, 50)
        ns_echo.append((time.thread_time_ns() - t0) / (50 * len(poses)))
        t0 = time.thread_time_ns()
        K._world_bench_advance(k, evs, 20 * MS, 10_000)
        ns_adv.append((time.thread_time_ns() - t0) / 10_000)
    with capsys.disabled():
        print(f"\nkernel world: {min(ns_echo):.0f} ns per 7-ray echo, {min(ns_adv):.0f} ns per 20 ms advance "
              f"({len(k.collisions)} collisions)")
    assert min(ns_echo) < 20_000 and min(ns_adv) < 20_000
