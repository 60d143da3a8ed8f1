import pytest

from rtod_emu.models import UdpNetwork

BOT = ("192.168.4.1", 8888)
HOST = ("192.168.4.2", 8889)


def run(seed, n=10000, **kw):
    net = UdpNetwork(seed=seed, **kw)
    for i in range(n):
        net.send(i * 1_000_000, BOT, HOST, i.to_bytes(4, "little"))
    return net, net.deliver_until(n * 1_000_000 + 100_000_000)


def test_latency_and_jitter_bounds():
    net, out = run(1)
    assert net.min_latency_ns == 1_000_000
    lat = [d.t_ns - d.sent_ns for d in out]
    assert len(out) == 10000
    assert min(lat) >= 1_000_000 and max(lat) <= 3_000_000
    assert abs(sum(lat) / len(lat) - 2_000_000) < 20_000
    assert min(lat) < 1_020_000 and max(lat) > 2_980_000     # uses the whole range
    assert [d.t_ns for d in out] == sorted(d.t_ns for d in out)
    c = net.counters(BOT, HOST)
    assert (c.sent, c.delivered, c.lost) == (10000, 10000, 0)


def test_fault_rates_close_to_settings():
    net, out = run(3, loss=0.1, duplicate=0.05, reorder=0.02)
    c = net.counters(BOT, HOST)
    assert c.sent == 10000
    assert 900 <= c.lost <= 1100
    assert 0.05 * 9000 * 0.8 <= c.duplicated <= 0.05 * 9000 * 1.2
    assert 0.02 * 9000 * 0.7 <= c.reordered <= 0.02 * 9000 * 1.3
    assert c.delivered == len(out) == 10000 - c.lost + c.duplicated
    seqs = [int.from_bytes(d.payload, "little") for d in out]
    assert len(set(seqs)) == 10000 - c.lost
    # reordered datagrams really are overtaken (sent 1 ms apart, delayed 2..5 ms extra)
    inversions = sum(1 for a, b in zip(seqs, seqs[1:]) if b < a)
    assert inversions >= c.reordered * 0.9
    # payloads untouched
    assert all(len(d.payload) == 4 for d in out)


def test_identical_for_identical_seed():
    _, a = run(11, n=2000, loss=0.2, duplicate=0.1, reorder=0.1, corrupt=0.05)
    _, b = run(11, n=2000, loss=0.2, duplicate=0.1, reorder=0.1, corrupt=0.05)
    _, c = run(12, n=2000, loss=0.2, duplicate=0.1, reorder=0.1, corrupt=0.05)
    assert a == b
    assert a != c


def test_jitter_independent_of_loss_setting():
    # fixed draws per datagram: surviving datagrams keep their arrival instants
    _, clean = run(5, n=500)
    _, lossy = run(5, n=500, loss=0.3)
    by_sent = {d.sent_ns: d.t_ns for d in clean}
    assert all(by_sent[d.sent_ns] == d.t_ns for d in lossy)


def test_arrival_order_ties_by_send_order_and_inclusive():
    net = UdpNetwork(latency_ns=1_000_000, jitter_ns=0)
    net.send(500, HOST, BOT, b"b")      # host's quantum sent after the bot's
    net.send(0, BOT, HOST, b"x")
    net.send(500, BOT, HOST, b"a")
    assert net.next_arrival_ns() == 1_000_000
    assert net.deliver_until(999_999) == []
    out = net.deliver_until(1_000_000)                      # inclusive
    assert [d.payload for d in out] == [b"x"]
    out = net.deliver_until(2_000_000)
    assert [(d.payload, d.t_ns) for d in out] == [(b"b", 1_000_500), (b"a", 1_000_500)]
    assert net.next_arrival_ns() is None
    assert net.counters(HOST, BOT).delivered == 1
    assert net.counters(BOT, HOST).delivered == 2


def test_corruption_flips_one_byte_counted():
    net = UdpNetwork(corrupt=0.5, seed=2)
    payload = bytes(range(10))
    for i in range(1000):
        net.send(i * 1000, BOT, HOST, payload)
    out = net.deliver_until(10**12)
    bad = [d for d in out if d.payload != payload]
    assert len(bad) == net.counters(BOT, HOST).corrupted
    assert 400 <= len(bad) <= 600
    assert all(sum(x != y for x, y in zip(d.payload, payload)) == 1 for d in bad)


def test_min_latency_never_negative():
    assert UdpNetwork(latency_ns=1000, jitter_ns=5000).min_latency_ns == 0


@pytest.mark.parametrize("kw", [dict(loss=1.1), dict(duplicate=-0.1), dict(reorder=2),
                                dict(latency_ns=-1), dict(jitter_ns=-5),
                                dict(reorder_delay_ns=(5, 1)), dict(corrupt=float("nan"))])
def test_bad_config(kw):
    with pytest.raises(ValueError):
        UdpNetwork(**kw)


def test_bad_endpoint():
    net = UdpNetwork()
    with pytest.raises(ValueError):
        net.send(0, ("1.2.3.4", 70000), HOST, b"")
    with pytest.raises(ValueError):
        net.send(0, "1.2.3.4", HOST, b"")


def test_draws_are_randoms_own_randint_and_randrange():
    """send() takes random's _randbelow directly (its hot path): the stream
    of every datagram's draws is the one randint/randrange give."""
    import random

    for seed, jitter, reo, n_payload in ((3, 1_000_000, (2_000_000, 5_000_000), 4), (9, 0, (0, 0), 0),
                                         (11, 7, (5, 9), 300)):
        ref = random.Random(seed)
        want = []
        for _ in range(200):
            want += [ref.random(), ref.randint(-jitter, jitter) if jitter else 0, ref.random(), ref.randint(*reo),
                     ref.random(), ref.randint(-jitter, jitter) if jitter else 0, ref.random(),
                     ref.randrange(max(1, n_payload)), ref.randint(1, 255)]
        net = UdpNetwork(seed=seed, latency_ns=10_000_000, jitter_ns=jitter, reorder_delay_ns=reo)
        for i in range(200):
            net.send(i, BOT, HOST, bytes(n_payload))
        assert net._rng.getstate() == ref.getstate()
        rng = random.Random(seed)
        got = []
        below = rng._randbelow
        for _ in range(200):
            got += [rng.random(), below(2 * jitter + 1) - jitter if jitter else 0, rng.random(),
                    reo[0] + below(reo[1] - reo[0] + 1), rng.random(), below(2 * jitter + 1) - jitter if jitter else 0,
                    rng.random(), below(max(1, n_payload)), 1 + below(255)]
        assert got == want
