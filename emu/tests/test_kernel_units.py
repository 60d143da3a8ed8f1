"""The kernel's C++ units against their Python models, bit for bit.

PyRandom vs random.Random, UartChannel / SpikeLine vs models.uart /
models.spike_line, HcSr04 and the distance sources vs models.hcsr04 /
models.profiles, MotorTracker vs cosim.MotorTracker. Every randomized test is
a seeded loop (a failure names its case) or a hypothesis search, driving the Python model and the
C++ port with the same inputs and comparing every output, counter and state
after every call; floats are compared by float.hex() (so -0.0 != 0.0).
Errors must be the same ValueError with the same message, and leave both in
the same state.
"""
from __future__ import annotations

import math
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtod_emu.models.motors import MOTOR_CODES, MOTOR_SETTLE_NS, MotorTracker
from rtod_emu.models import HcSr04, MotorPins, ProfileSource, SpikeLine, UartChannel, profiles
from rtod_emu.models.hcsr04 import Echo
from rtod_link.native import load_rig_module
from rtod_tools.effort import cases   # hypothesis searches: a share in make test, all at RTOD_TEST_EFFORT=full

K = load_rig_module("kernel")


def exact(a, b) -> bool:
    """Equal values of equal types; floats to the bit (via their hex form)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, float):
        return a.hex() == b.hex() or (math.isnan(a) and math.isnan(b))
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(exact(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(exact(a[k], b[k]) for k in a)
    return a == b


def call_both(fpy, fk, case):
    """Run both; they must return exact-equal values or raise the same ValueError."""
    try:
        rp = fpy()
    except ValueError as e:
        with pytest.raises(ValueError) as ek:
            fk()
        assert str(ek.value) == str(e), case
        return None
    rk = fk()
    assert exact(rp, rk), f"{case}: python {rp!r} != kernel {rk!r}"
    return rp


# ================================================================== PyRandom
def _seeds():
    fixed = [0, 1, 2, 5, 42, 12345, 2**31 - 1, 2**32 - 1, 2**32, 2**32 + 1, 2**53 + 7, 2**63, 2**64 - 1,
             2**64, 2**100 + 12345, 3**90, -1, -7, -(2**40)]
    derived = []
    for s in range(12):   # the 32-bit seeds cosim derives: random.Random(seed).getrandbits(32)
        r = random.Random(s)
        derived += [r.getrandbits(32) for _ in range(4)]
    return fixed + derived


@pytest.mark.parametrize("seed", _seeds())
def test_pyrandom_stream(seed):
    py, k = random.Random(seed), K.PyRandom(seed)
    assert exact(py.getstate(), k.getstate())
    ops = random.Random(seed ^ 0x5EED)   # which draw comes next (independent of both)
    for i in range(3000):
        op = ops.randrange(8)
        if op == 0:
            case = ("random",)
            a, b = py.random(), k.random()
        elif op == 1:
            n = ops.randint(0, 64)
            case = ("getrandbits", n)
            a, b = py.getrandbits(n), k.getrandbits(n)
        elif op == 2:
            n = ops.choice([1, 2, 3, 7, 8, 9, 255, 256, 1000, 2**31, 2**32 - 1, 2**32, 2**32 + 1,
                            ops.getrandbits(40) + 1, ops.getrandbits(64) or 1, 2**64 - 1])
            case = ("randbelow", n)
            a, b = py._randbelow(n), k.randbelow(n)
        elif op == 3:
            n = ops.choice([1, 2, 8, 10, 1000, ops.getrandbits(62) + 1])
            case = ("randrange", n)
            a, b = py.randrange(n), k.randrange(n)
        elif op == 4:
            lo = ops.randint(-(2**62), 2**62)
            hi = lo + ops.choice([1, 2, 8, 1000, ops.getrandbits(61) + 1])
            case = ("randrange", lo, hi)
            a, b = py.randrange(lo, hi), k.randrange(lo, hi)
        elif op == 5:
            lo = ops.randint(-1000, 1000)
            hi = lo + ops.randint(0, 2000)
            case = ("randint", lo, hi)
            a, b = py.randint(lo, hi), k.randint(lo, hi)
        else:
            mu, sigma = ops.choice([(0.0, 1.0), (0.0, 17.0), (3.5, 0.25), (-2.0, 1e-3)])
            case = ("gauss", mu, sigma)
            a, b = py.gauss(mu, sigma), k.gauss(mu, sigma)
        assert exact(a, b), f"seed {seed} draw {i} {case}: python {a!r} != kernel {b!r}"
    assert exact(py.getstate(), k.getstate())
    assert exact(py.gauss_next, k.gauss_next)


def test_pyrandom_long_runs_and_reseed():
    # beyond several twists of the 624-word state, each draw kind alone
    for seed in (0, 7, 2**32 - 1):
        for kind in ("random", "gauss", "bits"):
            py, k = random.Random(seed), K.PyRandom(seed)
            for i in range(5000):
                if kind == "random":
                    a, b = py.random(), k.random()
                elif kind == "gauss":
                    a, b = py.gauss(0.0, 1.0), k.gauss(0.0, 1.0)
                else:
                    a, b = py.getrandbits(32), k.getrandbits(32)
                assert exact(a, b), (seed, kind, i)
            py.seed(seed + 1)
            k.seed(seed + 1)   # reseeding forgets the cached gauss
            assert exact(py.getstate(), k.getstate())
            assert exact(py.gauss(), k.gauss())


def test_pyrandom_setstate_and_errors():
    py = random.Random(3)
    py.gauss()
    k = K.PyRandom(0)
    k.setstate(py.getstate())
    assert exact([py.gauss() for _ in range(5)], [k.gauss() for _ in range(5)])
    assert exact([py.random() for _ in range(5)], [k.random() for _ in range(5)])
    k = K.PyRandom(1)
    py = random.Random(1)
    for fpy, fk in [(lambda: py.randrange(0), lambda: k.randrange(0)),
                    (lambda: py.randrange(-3), lambda: k.randrange(-3)),
                    (lambda: py.randrange(5, 5), lambda: k.randrange(5, 5)),
                    (lambda: py.randrange(9, 2), lambda: k.randrange(9, 2)),
                    (lambda: py.randrange(2**62, -(2**62)), lambda: k.randrange(2**62, -(2**62))),
                    (lambda: py.randint(4, 2), lambda: k.randint(4, 2)),
                    (lambda: py.getrandbits(-1), lambda: k.getrandbits(-1))]:
        call_both(fpy, fk, "errors")
    assert exact(py.getstate(), k.getstate())
    assert exact(py.randint(2**63 - 5, 2**63 - 1), k.randint(2**63 - 5, 2**63 - 1))


def _random_doubles(r: random.Random, n: int):
    out = [0.0, -0.0, 0.5, 1.5, 2.5, -0.5, -2.5, 1e16, 1e15, 123456789.0, 1e-4, 1e-5, 9.999999999999999e15,
           0.1, 1 / 3, 2.0**-1074, 1.7976931348623157e308, 5e-324, 1e22, 1e-7, 260416.6666666667]
    while len(out) < n:
        x = r.choice([r.uniform(-1e6, 1e6), r.uniform(-10, 10), r.randint(-10**9, 10**9) + r.choice([0.5, 0.0]),
                      math.ldexp(r.random(), r.randint(-1080, 1023)) * r.choice([1, -1]),
                      round(r.uniform(-1e4, 1e4), r.randint(0, 6))])
        out.append(x)
    return out


def test_cpython_numeric_helpers():
    r = random.Random(11)
    xs = _random_doubles(r, 4000)
    for x in xs:
        assert K._py_repr(x) == repr(x), x
        if abs(x) < 2**62:
            assert K._py_round_int(x) == int(round(x)), x
    for x in (math.inf, -math.inf, math.nan):
        assert K._py_repr(x) == repr(x)
    for _ in range(20000):
        x = r.choice(xs)
        y = r.choice([r.uniform(0.001, 1e6), -r.uniform(0.001, 1e6), 1e9 / r.choice([9600, 38400, 115200, 37000]),
                      r.choice(xs)]) or 1.0
        assert exact(K._py_floordiv(x, y), x // y), (x, y)
    import bisect
    for _ in range(3000):   # CPython's bisect loop, also on unsorted lists
        a = [r.choice([0.0, 1.0, 2.0, 3.0, r.uniform(-5, 5)]) for _ in range(r.randint(0, 12))]
        if r.random() < 0.5:
            a.sort()
        x = r.uniform(-6, 6) if r.random() < 0.7 else r.choice(a or [0.0])
        assert K._py_bisect_right(a, x) == bisect.bisect_right(a, x), (a, x)


# ================================================================== UART
BAUDS = [9600, 19200, 38400, 38000, 38399, 37632, 39168, 57600, 115200, 31250, 4800, 250000]


def _uart_pair(r: random.Random, name="u"):
    drop = r.choice([0.0, 0.0, 0.05, 0.3, 1.0])
    flip = r.choice([0.0, 0.0, 0.1, 0.5, 1.0])
    tol = r.choice([0.02, 0.02, 0.0, 0.05, 0.5])
    seed = r.getrandbits(32)
    return (UartChannel(name, drop_prob=drop, flip_prob=flip, seed=seed, baud_tolerance=tol),
            K.UartChannel(name, drop, flip, seed, tol))


def _uart_tx(r: random.Random, t: int, baud: int):
    """Bytes timed as a core would (end of stop bit), sometimes with gaps,
    sometimes overlapping (two bytes closer than a frame: the model allows it)."""
    frame = 10 * 1e9 / baud
    tx = []
    for _ in range(r.choice([0, 1, 1, 2, 5, 16, 40])):
        gap = r.choice([frame, frame, frame * r.uniform(1, 3), frame * r.uniform(0, 1), 0.0, r.uniform(0, 5e6)])
        t += int(round(gap))
        tx.append((t, r.choice([0x00, 0xFF, 0x55, 0xAA, 0x80, 0x01, r.randrange(256)])))
    return tx, t


@pytest.mark.parametrize("case", range(60))
def test_uart_differential(case):
    r = random.Random(1000 + case)
    py, k = _uart_pair(r, f"uart{case}")
    mode = case % 4   # 0: matched, 1: fixed mismatch, 2: bauds change between calls, 3: anything
    src = r.choice(BAUDS)
    dst = src if mode == 0 else r.choice(BAUDS)
    t = r.randint(0, 10**9)
    for call in range(60):
        if mode >= 2 and r.random() < 0.2:
            src = r.choice(BAUDS + [0]) if mode == 3 else r.choice(BAUDS)
            dst = r.choice(BAUDS + [0]) if mode == 3 else r.choice(BAUDS)
        tx, t = _uart_tx(r, t, src or 38400)
        now = r.choice([None, t, t + r.randint(0, 3_000_000), t + 50_000_000])
        if mode == 3 and r.random() < 0.05 and len(tx) > 1:
            tx[0], tx[-1] = tx[-1], tx[0]            # out of order: ValueError, no state change
        if mode == 3 and r.random() < 0.05:
            t -= r.randint(0, 5_000_000)              # the next call goes back in time (allowed)
        what = f"case {case} call {call} src {src} dst {dst} now {now}"
        call_both(lambda: py.carry(tx, src, dst, now), lambda: k.carry(tx, src, dst, now), what)
        assert exact(vars(py.counters), k.counters), what
        assert len(py._frames) == k.frames_pending, what
        if now is not None and now > t:
            t = now
    # a final matched call flushes what an earlier mismatch left
    call_both(lambda: py.carry([], 38400, 38400), lambda: k.carry([], 38400, 38400), f"case {case} flush")
    assert exact(vars(py.counters), k.counters)


def test_uart_mismatch_streams():
    # long back-to-back streams at the classic mismatches, in quanta
    for src, dst in [(9600, 38400), (38400, 9600), (38400, 57600), (115200, 38400), (38400, 39400),
                     (38400, 37500), (19200, 38400)]:
        for seed in range(3):
            r = random.Random(seed * 7919 + src)
            py, k = UartChannel("m", flip_prob=0.01, seed=seed), K.UartChannel("m", 0.0, 0.01, seed)
            frame = 10e9 / src
            t, q = 0, 1_000_000
            data = [(int(round((i + 1) * frame)) + (i // 64) * 3_000_000, r.randrange(256)) for i in range(600)]
            while data:
                t += q
                tx = [d for d in data if d[0] <= t]
                data = data[len(tx):]
                assert exact(py.carry(tx, src, dst, now_ns=t), k.carry(tx, src, dst, t)), (src, dst, t)
            assert exact(vars(py.counters), k.counters), (src, dst)
            assert py.counters.framing_errors == k.counters["framing_errors"]


def test_uart_errors_and_matched_faults():
    for fpy, fk in [(lambda: UartChannel("x", drop_prob=1.5), lambda: K.UartChannel("x", 1.5)),
                    (lambda: UartChannel("x", flip_prob=-0.25), lambda: K.UartChannel("x", 0.0, -0.25)),
                    (lambda: UartChannel("x", baud_tolerance=math.nan),
                     lambda: K.UartChannel("x", 0.0, 0.0, 0, math.nan))]:
        call_both(lambda: fpy() and None, lambda: fk() and None, "constructor")
    py, k = UartChannel("e"), K.UartChannel("e")
    for args in [([(5, 1)], -1, 9600), ([(5, 1)], 9600, -2), ([(9, 1), (5, 2)], 9600, 9600)]:
        call_both(lambda: py.carry(*args), lambda: k.carry(*args), args)
    assert exact(vars(py.counters), k.counters)
    # bytes above 255 / negative, as int(b) & 0xFF
    tx = [(1, 256 + 7), (2, -1), (3, 1000)]
    assert exact(py.carry(tx, 9600, 9600), k.carry(tx, 9600, 9600))
    # the matched path draws random(), random(), randrange(8) for every byte
    py, k = UartChannel("f", 0.2, 0.3, seed=99), K.UartChannel("f", 0.2, 0.3, 99)
    tx = [(i * 1000, i & 0xFF) for i in range(20000)]
    assert exact(py.carry(tx, 38400, 38400), k.carry(tx, 38400, 38400))
    assert exact(vars(py.counters), k.counters)
    pr = random.Random(99)
    for _ in range(20000):
        pr.random(), pr.random(), pr.randrange(8)
    assert exact(py._rng.getstate(), pr.getstate())
    py.reset_counters()
    k.reset_counters()
    assert exact(vars(py.counters), k.counters)


# ================================================================== SpikeLine
@pytest.mark.parametrize("case", range(80))
def test_spike_line_differential(case):
    r = random.Random(2000 + case)
    mp = r.choice([125, 125, 0, 1, 63, 1000])
    py, k = SpikeLine(mp, name=f"sl{case}"), K.SpikeLine(mp, f"sl{case}")
    t = r.randint(0, 10**6)
    level = 0
    for call in range(80):
        edges = []
        for _ in range(r.choice([0, 0, 1, 1, 2, 3, 6])):
            t += r.choice([0, 1, mp - 1, mp, mp + 1, r.randint(0, 3 * mp + 10), r.randint(0, 10**6)])
            level = r.choice([level ^ 1, level ^ 1, level, 2 if level == 0 else 0])   # redundant, truthy 2
            edges.append((t, level))
        # the source's clock: just after the last edge, or far on, or within a pending rise's window
        now = t + r.choice([0, 1, mp - 1, mp, mp + 1, r.randint(0, 10**5)])
        if r.random() < 0.03 and edges:
            edges.append((edges[-1][0] - r.randint(1, 100), 0))   # out of order: ValueError
        what = f"case {case} call {call} edges {edges} now {now}"
        call_both(lambda: py.carry(edges, now), lambda: k.carry(edges, now), what)
        assert exact(vars(py.counters), k.counters), what
        assert py.pending_rise_ns == k.pending_rise_ns and py.level == k.level, what
        for h in (now, now - mp, t, t + 10**6):
            assert py.horizon_ns(h) == k.horizon_ns(h), (what, h)
        t = max(t, now)
        if r.random() < 0.05:
            t += 1   # strict progress now and then


def test_spike_line_held_rise_and_errors():
    py, k = SpikeLine(), K.SpikeLine()
    # rise held across calls, then released by the source's clock, then fall
    for edges, now in [([(1000, 1)], 1050), ([], 1124), ([], 1125), ([(5000, 0)], 6000),
                       ([(7000, 1)], 7001), ([(7100, 0)], 7200), ([(8000, 1)], 8010), ([(8200, 0)], 8300)]:
        assert exact(py.carry(edges, now), k.carry(edges, now)), (edges, now)
        assert py.pending_rise_ns == k.pending_rise_ns
        assert exact(vars(py.counters), k.counters)
    assert k.counters["held"] == 2 and k.counters["lost_short"] == 1
    call_both(lambda: SpikeLine(-1), lambda: K.SpikeLine(-1), "min_pulse_ns")
    call_both(lambda: py.carry([(8300, 1), (10, 0)], 9000), lambda: k.carry([(8300, 1), (10, 0)], 9000), "order")
    assert py.pending_rise_ns == k.pending_rise_ns == 8300   # the edge before the bad one was applied


# ================================================================== HC-SR04
def _steps_points(r: random.Random):
    pts = []
    for _ in range(r.randint(1, 12)):
        t = r.choice([r.uniform(0, 3), float(r.randint(0, 3)), 0.5, -1.0, math.inf])
        cm = r.choice([None, r.uniform(0, 500), r.uniform(1, 3), float(r.randint(0, 450)), 0.0, 400.0, 2.0])
        pts.append((t, cm))
    before = r.choice([None, None, r.uniform(0, 300)])
    return pts, before


def test_steps_profile_source():
    r = random.Random(3)
    for case in range(300):
        pts, before = _steps_points(r)
        ps, ks = ProfileSource(profiles.steps(pts, before=before)), K.StepsProfileSource(pts, before)
        fn = profiles.steps(pts, before=before)
        probes = [p[0] for p in pts] + [r.uniform(-2, 4) for _ in range(30)]
        for t_s in probes:
            if math.isfinite(t_s):
                t_ns = int(t_s * 1e9) + r.choice([0, 0, -1, 1])
                e = ps(t_ns)
                ke = ks.at(t_ns)
                assert (e is None) == (ke is None), (case, t_ns)
                if e is not None:
                    assert exact((e.distance_m, e.incidence_deg), (ke.distance_m, ke.incidence_deg)), (case, t_ns)
            assert exact(fn(t_s), ks.cm_at(t_s)), (case, t_s)
    assert K.NoSource().at(123) is None and ProfileSource(profiles.constant(None))(123) is None
    for args in [([],), ([(0.0, -1.0)],), ([(0.0, math.inf)],), ([(0.0, 1.0)], -2.0), ([(0.0, math.nan)],)]:
        call_both(lambda: profiles.steps(*args) and None, lambda: K.StepsProfileSource(*args) and None, args)


def _sources(r: random.Random, kind: str):
    """(python distance_source, kernel distance_source) pairs."""
    if kind == "steps":
        pts, before = _steps_points(r)
        return ProfileSource(profiles.steps(pts, before=before)), K.StepsProfileSource(pts, before)
    if kind == "none":
        return ProfileSource(profiles.constant(None)), K.NoSource()
    # a user's Python model: Echo, bare float / int metres or None, by time
    rr = random.Random(r.getrandbits(32))
    table = [rr.choice([None, Echo(rr.uniform(0, 5), 10.0), rr.uniform(0.01, 4.5), rr.randint(0, 4),
                        Echo(1.0), rr.uniform(0.019, 0.021), 4.0, 0.02]) for _ in range(97)]

    def fn(t_ns):
        return table[(t_ns // 1000) % 97]
    return fn, K.PyCallableSource(fn) if kind == "callable_obj" else fn


@pytest.mark.parametrize("case", range(60))
def test_hcsr04_differential(case):
    r = random.Random(3000 + case)
    kind = ["steps", "none", "callable", "callable_obj"][case % 4]
    psrc, ksrc = _sources(r, kind)
    cfg = dict(temperature_c=r.choice([20.0, 14.36, -10.0, 35.5]),
               noise_std_us=r.choice([0.0, 0.0, 17.0, 0.5, 3000.0]),
               echo_delay_us=r.choice([460.0, 0.0, 200.5, 460.0004]),
               no_echo_ns=r.choice([38_000_000, 1_000_000, 0]),
               min_range_m=r.choice([0.02, 0.0, 0.5]), max_range_m=r.choice([4.0, 2.0, 10.0]),
               min_trigger_us=r.choice([10.0, 0.0, 9.9995, 12.5]), seed=r.getrandbits(32))
    py = HcSr04(psrc, **cfg)
    k = K.HcSr04(ksrc, **cfg)
    assert (py.echo_delay_ns, py.min_trigger_ns, py.no_echo_ns) == (k.echo_delay_ns, k.min_trigger_ns, k.no_echo_ns)
    assert exact(py.speed_mps, k.speed_mps)
    t = r.randint(0, 10**9)
    level = 0
    for call in range(60):
        edges = []
        for _ in range(r.choice([0, 1, 2, 2, 4, 7])):
            t += r.choice([1, 9_999, 10_000, 10_001, r.randint(0, 30_000), r.randint(0, 70_000_000),
                           py.min_trigger_ns, py.min_trigger_ns - 1])
            level = r.choice([level ^ 1, level ^ 1, level ^ 1, level, 3 if level == 0 else 0])
            edges.append((t, level))
        what = f"case {case} ({kind}) call {call} edges {edges}"
        call_both(lambda: py.on_trig_edges(edges), lambda: k.on_trig_edges(edges), what)
        assert exact(vars(py.counters), k.counters), what
        assert exact(None if py.last_ping is None else tuple(py.last_ping), k.last_ping), what
        for probe in (t, t + 1, t + 5_000_000, t + 40_000_000):
            assert py.busy(probe) == k.busy(probe), what
    for d in (0.0, 0.02, 0.1, 1.0, 3.999, 1e-9, r.uniform(0, 4), 123.456):
        assert py.round_trip_ns(d) == k.round_trip_ns(d), d


def test_hcsr04_noise_draws_and_rounding():
    # noise only when > 0; width max(1, round-half-even); every ping consumes one gauss
    for seed in range(5):
        src = lambda t: Echo(0.5)
        py = HcSr04(src, noise_std_us=5000.0, seed=seed)     # big noise: widths clamp at 1 ns
        k = K.HcSr04(src, noise_std_us=5000.0, seed=seed)
        t = 0
        for i in range(400):
            t += 60_000_000
            edges = [(t, 1), (t + 10_000, 0)]
            assert exact(py.on_trig_edges(edges), k.on_trig_edges(edges)), (seed, i)
        assert exact(vars(py.counters), k.counters)
        pr = random.Random(seed)
        for _ in range(400):
            pr.gauss(0.0, 5000.0)
        assert exact(py._rng.getstate(), pr.getstate())
    # a width exactly at .5 ns rounds to even: d chosen so 2 d / c * 1e9 = n + 0.5 in doubles
    py, k = HcSr04(lambda t: None), K.HcSr04(K.NoSource())
    c = py.speed_mps
    hits = 0
    for n in range(1_000_000, 1_000_400):
        d = (n + 0.5) / 1e9 * c / 2.0
        if 2.0 * d / c * 1e9 == n + 0.5:
            hits += 1
            assert py.round_trip_ns(d) == k.round_trip_ns(d) == (n if n % 2 == 0 else n + 1)
    assert hits > 0


def test_hcsr04_sources_and_errors():
    # a C++ source works as the Python model's distance_source too (Echo has .distance_m)
    pts = [(0.0, 30.0), (0.5, None), (1.0, 250.0)]
    py = HcSr04(ProfileSource(profiles.steps(pts)))
    pyk = HcSr04(K.StepsProfileSource(pts))
    for t in range(0, 2_000_000_000, 70_000_000):
        edges = [(t, 1), (t + 20_000, 0)]
        assert py.on_trig_edges(edges) == pyk.on_trig_edges(edges)
    bad = [dict(temperature_c=95.0), dict(temperature_c=math.nan), dict(noise_std_us=-1.0),
           dict(noise_std_us=math.inf), dict(echo_delay_us=-0.5), dict(no_echo_ns=-3), dict(min_range_m=-0.1),
           dict(min_range_m=2.0, max_range_m=1.0), dict(max_range_m=0.02), dict(min_trigger_us=-10.0)]
    for kw in bad:
        call_both(lambda: HcSr04(lambda t: None, **kw) and None, lambda: K.HcSr04(K.NoSource(), **kw) and None, kw)
    call_both(lambda: HcSr04(42) and None, lambda: K.HcSr04(42) and None, "not callable")
    # what a Python source raises propagates, after `pings` counted
    def boom(t):
        raise RuntimeError("source failed")
    py, k = HcSr04(boom), K.HcSr04(boom)
    for dev in (py, k):
        with pytest.raises(RuntimeError, match="source failed"):
            dev.on_trig_edges([(0, 1), (20_000, 0)])
    assert exact(vars(py.counters), k.counters)
    # an object without distance_m: AttributeError in both
    py, k = HcSr04(lambda t: object()), K.HcSr04(lambda t: object())
    for dev in (py, k):
        with pytest.raises(AttributeError):
            dev.on_trig_edges([(0, 1), (20_000, 0)])


# ================================================================== motors
def _pins(r: random.Random):
    return r.choice([dict(), dict(left_forward_level=0), dict(right_forward_level=0, left_forward_level=0),
                     dict(left_dir=3, left_pwm=3, right_dir=3, right_pwm=6), dict(left_dir=7, right_dir=4)])


@pytest.mark.parametrize("case", range(60))
def test_motor_tracker_differential(case):
    r = random.Random(4000 + case)
    pins = _pins(r)
    py, k = MotorTracker(MotorPins(**pins)), K.MotorTracker(K.MotorPins(**pins))
    t = r.randint(0, 10**9)
    for step in range(400):
        if r.random() < 0.15:
            now = t + r.choice([0, MOTOR_SETTLE_NS, MOTOR_SETTLE_NS + 1, r.randint(0, 10**6)])
            py.flush(now)
            k.flush(now)
            what = f"case {case} step {step} flush {now}"
        else:
            t += r.choice([0, 4, MOTOR_SETTLE_NS, MOTOR_SETTLE_NS + 1, r.randint(0, 400_000), r.randint(0, 10**8)])
            pin = r.choice([3, 4, 5, 6, 7, 8])
            kind = r.choice([0, 0, 1, 1, 2])
            value = r.choice([0, 1, 1, 128, 255, 255, 2, 40])
            py.feed(t, pin, kind, value)
            k.feed(t, pin, kind, value)
            what = f"case {case} step {step} feed {(t, pin, kind, value)}"
        assert py.state == k.state, what
        assert py.changes == k.changes, what
        assert py.signed_duties() == k.signed_duties(), what
        assert py.turns == k.turns, what
        assert py._pending == k.pending, what


def test_motor_codes_and_pins():
    assert K.MOTOR_CODES == MOTOR_CODES and K.MOTOR_SETTLE_NS == MOTOR_SETTLE_NS
    a, b = MotorPins(), K.MotorPins()
    assert [getattr(a, f) for f in ("left_dir", "left_pwm", "right_dir", "right_pwm", "left_forward_level",
                                    "right_forward_level")] == \
        [getattr(b, f) for f in ("left_dir", "left_pwm", "right_dir", "right_pwm", "left_forward_level",
                                 "right_forward_level")]
    # the firmware's forward / right turn / stop, one settle window apart
    py, k = MotorTracker(MotorPins()), K.MotorTracker()
    seq = [(0, 4, 0, 1), (0, 7, 0, 1), (10, 5, 1, 255), (12, 6, 1, 255),          # forward
           (1_000_000, 7, 0, 0), (1_000_004, 6, 1, 255),                          # turn right
           (1_150_000, 7, 0, 1), (2_000_000, 5, 1, 0), (2_000_001, 6, 1, 0)]      # (too soon) forward, stop
    for e in seq:
        py.feed(*e)
        k.feed(*e)
    py.flush(3_000_000)
    k.flush(3_000_000)
    assert py.changes == k.changes and py.turns == k.turns == 0
    assert [s for _, s in k.changes] == ["forward", "stopped"]


# ================================================================== hypothesis searches
_calls = st.lists(st.tuples(st.lists(st.tuples(st.integers(0, 2_000_000), st.integers(-5, 300)), max_size=12),
                            st.integers(300, 1_000_000), st.integers(0, 1_000_000),
                            st.one_of(st.none(), st.integers(-1_000_000, 20_000_000))), max_size=8)


@settings(max_examples=cases(250), deadline=None)
@given(seed=st.integers(0, 2**32 - 1), drop=st.sampled_from([0.0, 0.1, 0.9]), flip=st.sampled_from([0.0, 0.2, 1.0]),
       tol=st.floats(0.0, 1.0), calls=_calls)
def test_uart_any_bauds(seed, drop, flip, tol, calls):
    """Arbitrary bauds (any ratio), byte spacings (back to back, overlapping,
    idle) and sender clocks, several calls."""
    py, k = UartChannel("h", drop, flip, seed, tol), K.UartChannel("h", drop, flip, seed, tol)
    t = 0
    for gaps, src, dst, now in calls:
        tx = []
        for dt, b in gaps:
            t += dt
            tx.append((t, b))
        now = None if now is None else t + now
        call_both(lambda: py.carry(tx, src, dst, now), lambda: k.carry(tx, src, dst, now), (src, dst, now))
        assert exact(vars(py.counters), k.counters)


@settings(max_examples=cases(250), deadline=None)
@given(mp=st.integers(0, 400), calls=st.lists(st.tuples(st.lists(st.tuples(st.integers(0, 500), st.integers(0, 2)),
                                                                  max_size=8), st.integers(-50, 600)), max_size=12))
def test_spike_line_any_edges(mp, calls):
    py, k = SpikeLine(mp), K.SpikeLine(mp)
    t = 0
    for gaps, now in calls:
        edges = []
        for dt, lvl in gaps:
            t += dt
            edges.append((t, lvl))
        call_both(lambda: py.carry(edges, t + now), lambda: k.carry(edges, t + now), (edges, now))
        assert exact(vars(py.counters), k.counters)
        assert py.pending_rise_ns == k.pending_rise_ns and py.horizon_ns(t + now) == k.horizon_ns(t + now)


@settings(max_examples=cases(200), deadline=None)
@given(points=st.lists(st.tuples(st.floats(-1.0, 3.0), st.one_of(st.none(), st.floats(0.0, 600.0))),
                       min_size=1, max_size=8),
       temperature=st.floats(-60.0, 80.0), noise=st.one_of(st.just(0.0), st.floats(0.0, 10_000.0)),
       delay=st.floats(0.0, 2000.0), min_trigger=st.floats(0.0, 50.0), seed=st.integers(0, 2**32 - 1),
       pulses=st.lists(st.tuples(st.integers(0, 80_000_000), st.integers(0, 60_000)), max_size=20))
def test_hcsr04_any_profile(points, temperature, noise, delay, min_trigger, seed, pulses):
    cfg = dict(temperature_c=temperature, noise_std_us=noise, echo_delay_us=delay, min_trigger_us=min_trigger,
               seed=seed)
    py = HcSr04(ProfileSource(profiles.steps(points)), **cfg)
    k = K.HcSr04(K.StepsProfileSource(points), **cfg)
    t = 0
    for gap, width in pulses:
        t += gap
        edges = [(t, 1), (t + width, 0)]
        t += width
        assert exact(py.on_trig_edges(edges), k.on_trig_edges(edges)), edges
        assert exact(vars(py.counters), k.counters)
        assert exact(None if py.last_ping is None else tuple(py.last_ping), k.last_ping)


@settings(max_examples=cases(200), deadline=None)
@given(events=st.lists(st.tuples(st.integers(0, 450_000), st.integers(3, 8), st.integers(0, 3),
                                 st.integers(-300, 300)), max_size=40),
       fwd=st.integers(0, 1))
def test_motor_tracker_any_events(events, fwd):
    py = MotorTracker(MotorPins(left_forward_level=fwd))
    k = K.MotorTracker(K.MotorPins(left_forward_level=fwd))
    t = 0
    for dt, pin, kind, value in events:
        t += dt
        if kind == 3:
            py.flush(t)
            k.flush(t)
        else:
            py.feed(t, pin, kind, value)
            k.feed(t, pin, kind, value)
        assert (py.state, py.changes, py.signed_duties(), py.turns, py._pending) == \
            (k.state, k.changes, k.signed_duties(), k.turns, k.pending)
