"""The realistic WiFi effects of the in-process UDP network (models/wifi.py):
heavy-tailed delay, Gilbert-Elliott bursts, scheduled stalls, replayed
delays; and that none of them moves the base model's draws."""
from __future__ import annotations

import math
import statistics

import pytest

from rtod_emu.models import UdpNetwork
from rtod_emu.models.wifi import BurstLoss, DelayTrace, TailDelay, load_delay_csv
from rtod_emu.scenario import Scenario, ScenarioError

BOT = ("192.168.4.1", 8888)
HOST = ("192.168.4.2", 8889)
MS = 1_000_000


def run(n=5000, period_ns=MS, seed=7, **kw):
    net = UdpNetwork(seed=seed, **kw)
    for i in range(n):
        net.send(i * period_ns, BOT, HOST, i.to_bytes(4, "little"))
    return net, net.deliver_until(n * period_ns + 10_000 * MS)


def by_index(out):
    return {int.from_bytes(d.payload, "little"): d for d in out if d.copy == 0}


def quantile(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))]


def test_lognormal_tail_has_the_set_median_and_spread():
    tail = TailDelay("lognormal", scale_ns=5 * MS, shape=1.0)
    net, out = run(n=20000, latency_ns=3 * MS, jitter_ns=0, tail=tail)
    extra = [d.t_ns - d.sent_ns - 3 * MS for d in out]
    assert min(extra) >= 0
    assert statistics.median(extra) == pytest.approx(5 * MS, rel=0.04)
    # p90 of a log-normal = median * exp(1.2816 sigma)
    assert quantile(extra, 0.9) == pytest.approx(5 * MS * math.exp(1.2816), rel=0.06)
    assert net.counters(BOT, HOST).tail_delayed == len(out)


def test_pareto_tail_minimum_index_and_cap():
    tail = TailDelay("pareto", scale_ns=2 * MS, shape=1.5, prob=0.2, max_ns=400 * MS)
    net, out = run(n=20000, latency_ns=3 * MS, jitter_ns=0, tail=tail)
    extra = [d.t_ns - d.sent_ns - 3 * MS for d in out]
    tailed = [x for x in extra if x > 0]
    assert len(tailed) == pytest.approx(0.2 * 20000, rel=0.06)
    assert min(tailed) >= 2 * MS and max(tailed) <= 400 * MS
    # P(X > 2 x_m) = 2^-alpha
    assert sum(x > 4 * MS for x in tailed) / len(tailed) == pytest.approx(2 ** -1.5, rel=0.08)


def test_effects_never_move_the_base_draws():
    """Loss, duplicates, reordering and corruption of every datagram are the
    same with the effects on; only arrivals move, and never earlier."""
    base_kw = dict(loss=0.1, duplicate=0.05, reorder=0.05, corrupt=0.05)
    _, plain = run(**base_kw)
    _, wifi = run(**base_kw, tail=TailDelay("lognormal", 4 * MS, 0.8, prob=0.3),
                  stalls=[(1000 * MS, 200 * MS)])
    a, b = by_index(plain), by_index(wifi)
    assert a.keys() == b.keys()
    assert all(a[i].payload == b[i].payload and b[i].t_ns >= a[i].t_ns for i in a)
    assert sum(d.copy for d in plain) == sum(d.copy for d in wifi)
    # a stall that never comes changes nothing at all
    _, far = run(**base_kw, stalls=[(10 ** 15, MS)])
    assert far == plain


def test_gilbert_elliott_loses_in_bursts_shared_by_both_directions():
    burst = BurstLoss(good_mean_ns=200 * MS, bad_mean_ns=20 * MS, loss_bad=1.0)
    net = UdpNetwork(seed=3, burst=burst)
    n = 100000
    for i in range(n):
        net.send(i * MS, BOT, HOST, i.to_bytes(4, "little"))
        if i < 5000:
            net.send(i * MS, HOST, BOT, i.to_bytes(4, "little"))
    out = net.deliver_until(n * MS + 100 * MS)
    up = {int.from_bytes(d.payload, "little") for d in out if d.dst == HOST}
    down = {int.from_bytes(d.payload, "little") for d in out if d.dst == BOT}
    assert down == {i for i in up if i < 5000}     # one channel: both directions lose together
    lost = [i not in up for i in range(n)]
    assert sum(lost) / n == pytest.approx(burst.bad_fraction, rel=0.2)
    runs = [len(r) for r in "".join("x" if x else "." for x in lost).split(".") if r]
    assert statistics.mean(runs) == pytest.approx(20, rel=0.2)   # mean bad period, 1 datagram per ms
    c = net.counters(BOT, HOST)
    assert c.burst_lost == c.lost == n - len(up)


def test_burst_state_depends_on_time_not_on_traffic():
    burst = BurstLoss(good_mean_ns=100 * MS, bad_mean_ns=30 * MS)
    sparse = UdpNetwork(seed=9, burst=burst)
    dense = UdpNetwork(seed=9, burst=burst)
    for i in range(3000):
        sparse.send(i * 10 * MS, BOT, HOST, i.to_bytes(4, "little"))
        for j in range(10):
            dense.send(i * 10 * MS + j * MS, BOT, HOST, (i if j == 0 else 10 ** 6 + i).to_bytes(4, "little"))
    got_s = {int.from_bytes(d.payload, "little") for d in sparse.deliver_until(10 ** 12)}
    got_d = {int.from_bytes(d.payload, "little") for d in dense.deliver_until(10 ** 12)}
    assert got_s == {i for i in got_d if i < 10 ** 6}
    assert 0 < len(got_s) < 3000


def test_stall_hold_delivers_after_the_stall_and_drop_loses():
    stall = (100 * MS, 300 * MS)
    net, out = run(n=1000, stalls=[stall])
    held = [d for d in out if 100 * MS <= d.sent_ns < 400 * MS]
    assert len(held) == 300 and net.counters(BOT, HOST).stalled == 300
    assert all(400 * MS + MS <= d.t_ns <= 400 * MS + 3 * MS for d in held)
    assert not [d for d in out if 100 * MS + 3 * MS < d.t_ns < 400 * MS]   # nothing arrives during it
    net, out = run(n=1000, stalls=[stall], stall_mode="drop")
    c = net.counters(BOT, HOST)
    assert c.stall_lost == c.lost == 300 and len(out) == 700
    assert not [d for d in out if 100 * MS <= d.sent_ns < 400 * MS]


def test_overlapping_stalls_merge():
    net, out = run(n=600, stalls=[(100 * MS, 200 * MS), (250 * MS, 150 * MS)])
    held = [d for d in out if 100 * MS <= d.sent_ns < 400 * MS]
    assert len(held) == 300 and all(d.t_ns >= 401 * MS for d in held)


def test_delay_trace_replaces_latency_and_sets_the_quantum(tmp_path):
    seq = DelayTrace([5 * MS, 7 * MS, 40 * MS])
    net, out = run(n=9, delay_trace=seq)
    assert net.min_latency_ns == 5 * MS
    assert [d.t_ns - d.sent_ns for d in sorted(out, key=lambda d: d.sent_ns)] == [5 * MS, 7 * MS, 40 * MS] * 3
    p = tmp_path / "trace.csv"
    p.write_text("# RTT/2 of a ping log\nt_s,delay_ms\n0.0,4\n0.1,250\n0.2,6\n")
    tr = load_delay_csv(p)
    assert tr.period_ns == 300 * MS
    assert [tr.delay_ns(t * MS, 0) for t in (0, 99, 100, 250, 300, 420)] == [4 * MS, 4 * MS, 250 * MS, 6 * MS,
                                                                           4 * MS, 250 * MS]


@pytest.mark.parametrize("text, words", [
    ("", "empty"),
    ("delay\n3\n", "no delay_ms column"),
    ("delay_ms\n3\nfast\n", ":3: not a number"),
    ("delay_ms\n-1\n", "finite number >= 0"),
    ("delay_ms\n", "no delays"),
    ("t_s,delay_ms\n0,3\n0,4\n", "increase strictly"),
])
def test_bad_delay_csv_is_a_clear_error(tmp_path, text, words):
    p = tmp_path / "d.csv"
    p.write_text(text)
    with pytest.raises(ValueError, match=words):
        load_delay_csv(p)


def udp(**kw):
    return {"links": {"udp": kw}}


@pytest.mark.parametrize("over, words", [
    (udp(tail="weibull"), "links.udp.tail must be one of"),
    (udp(tail="lognormal"), "links.udp.tail_ms must be > 0"),
    (udp(tail="pareto", tail_ms=2.0, tail_shape=0.0), "links.udp.tail_shape"),
    (udp(tail_prob=1.5), "links.udp.tail_prob"),
    (udp(burst_bad_ms=50.0), "links.udp.burst_good_ms"),
    (udp(burst_loss=-0.1), "links.udp.burst_loss"),
    (udp(stalls=[[1.0]]), "links.udp.stalls[0]"),
    (udp(stalls=[[1.0, 0]]), "links.udp.stalls[0]"),
    (udp(stalls=[[1.0, 300]], stall_mode="pause"), "links.udp.stall_mode"),
    (udp(delay_csv="/no/such/delays.csv"), "links.udp.delay_csv: /no/such/delays.csv: no such file"),
    (udp(delay_csv=3), "links.udp.delay_csv must be a string"),
    (udp(latency_ms=1.0, jitter_ms=2.0), "links.udp.tail"),
])
def test_scenario_wifi_keys_are_validated_by_name(over, words):
    with pytest.raises(ScenarioError) as e:
        Scenario.from_dict(over)
    assert words in str(e.value)


def test_scenario_wifi_kwargs(tmp_path):
    assert Scenario.load("e4_arena").wifi_kwargs() == {}       # the default builds today's network
    (tmp_path / "d.csv").write_text("delay_ms\n4.5\n")
    f = tmp_path / "s.toml"
    f.write_text('[links.udp]\ntail = "lognormal"\ntail_ms = 5.0\nburst_good_ms = 2000.0\nburst_bad_ms = 50.0\n'
                 'stalls = [[2.0, 700]]\nstall_mode = "drop"\ndelay_csv = "d.csv"\n')
    kw = Scenario.load(f).wifi_kwargs()
    assert kw["tail"] == TailDelay("lognormal", 5 * MS, 1.0, 1.0, 1000 * MS)
    assert kw["burst"] == BurstLoss(2000 * MS, 50 * MS, 1.0)
    assert kw["stalls"] == [(2_000_000_000, 700 * MS)] and kw["stall_mode"] == "drop"
    assert kw["delay_trace"].delays_ns == [4_500_000]              # relative to the scenario's folder
    UdpNetwork(seed=1, **kw)
