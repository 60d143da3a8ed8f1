import pytest

from rtod_emu.models import UartChannel

BAUD = 38400
BIT = 1e9 / BAUD


def frame_times(n, baud=BAUD, t0=0, gap_bits=0):
    """End-of-stop-bit instants of n back-to-back bytes."""
    per = (10 + gap_bits) * 1e9 / baud
    return [int(round(t0 + (i + 1) * per)) for i in range(n)]


def test_pass_through_same_baud():
    ch = UartChannel("a->b")
    tx = list(zip(frame_times(8), [0xA5, 2, 1, 7, 0x10, 0x20, 0x34, 0x12]))
    assert ch.carry(tx, BAUD, BAUD) == tx
    c = ch.counters
    assert (c.bytes, c.delivered, c.dropped, c.flipped, c.framing_errors) == (8, 8, 0, 0, 0)


def test_tap_sees_every_delivered_byte():
    seen = []
    ch = UartChannel(tap=lambda t, b: seen.append((t, b)))
    tx = [(1000, 1), (2000, 2)]
    out = ch.carry(tx, BAUD, BAUD)
    assert seen == out == tx


def run_faults(seed):
    ch = UartChannel("f", drop_prob=0.1, flip_prob=0.05, seed=seed)
    tx = [(t, i & 0xFF) for i, t in enumerate(frame_times(10000))]
    out = []
    for k in range(0, 10000, 37):     # several calls, as quanta would
        out += ch.carry(tx[k:k + 37], BAUD, BAUD)
    return ch, tx, out


def test_faults_counts_and_reproducible():
    ch, tx, out = run_faults(seed=7)
    c = ch.counters
    assert c.bytes == 10000
    assert c.dropped + c.delivered == 10000
    assert 900 <= c.dropped <= 1100            # 10 % +- ~3.3 sigma
    assert 370 <= c.flipped <= 530             # 5 % of the 9000 delivered
    sent = dict(tx)
    flipped = [(t, b) for t, b in out if sent[t] != b]
    assert len(flipped) == c.flipped
    assert all(bin(sent[t] ^ b).count("1") == 1 for t, b in flipped)
    # exact reproducibility for a seed, and a different seed differs
    ch2, _, out2 = run_faults(seed=7)
    assert out2 == out and ch2.counters == c
    _, _, out3 = run_faults(seed=8)
    assert out3 != out


def test_receiver_without_begin_loses_bytes():
    ch = UartChannel()
    assert ch.carry([(100, 1), (200, 2)], BAUD, 0) == []
    assert ch.counters.lost_no_receiver == 2
    assert ch.counters.delivered == 0


def test_within_tolerance_passes_through():
    ch = UartChannel()
    tx = [(t, 0x55) for t in frame_times(4)]
    assert ch.carry(tx, 38400, 38000) == tx      # 1 % off
    assert ch.counters.baud_mismatch == 0


def test_mismatch_gives_garbage_and_framing_errors():
    ch = UartChannel()
    data = [0xA5, 0x02, 0x01, 0x07, 0x10, 0x20, 0x00, 0x00]
    tx = list(zip(frame_times(len(data), baud=9600), data))
    out = ch.carry(tx, 9600, 38400, now_ns=tx[-1][0] + 10_000_000)
    assert [b for _, b in out] != data
    assert ch.counters.baud_mismatch == len(data)
    assert ch.counters.framing_errors > 0
    # deterministic: a fresh channel gives the same garbage
    ch2 = UartChannel(seed=99)
    assert ch2.carry(tx, 9600, 38400, now_ns=tx[-1][0] + 10_000_000) == out
    assert ch2.counters == ch.counters


def test_mismatch_receiver_samples_waveform_exactly():
    # 0x00 sent at 38400 (line LOW for 9 of its bits) seen by a 9600 receiver:
    # start bit OK, bit0 sampled LOW, every later sample HIGH -> 0xFE, stop OK.
    ch = UartChannel()
    t_end = int(round(10 * BIT))
    assert ch.carry([(t_end, 0x00)], 38400, 9600) == []          # not complete yet
    out = ch.carry([], 38400, 9600, now_ns=3_000_000)
    assert out == [(int(round(10 * 1e9 / 9600)), 0xFE)]
    assert ch.counters.framing_errors == 0
    # 0xFF at 38400: only a 26 us start bit, a 9600 receiver sees a glitch
    ch = UartChannel()
    assert ch.carry([(t_end, 0xFF)], 38400, 9600, now_ns=3_000_000) == []
    # 0x00 at 9600 (LOW 0..937.5 us) into a 38400 receiver (26.04 us bits):
    # three characters LOW through their stop-bit sample (framing errors), the
    # fourth starts at 742.2 us and samples bit7 (963 us) and stop HIGH -> 0x80
    ch = UartChannel()
    out = ch.carry([(int(round(10e9 / 9600)), 0x00)], 9600, 38400, now_ns=5_000_000)
    bd = 1e9 / 38400
    s0 = int(round(10e9 / 9600)) - 10e9 / 9600       # frame start after rounding t_end
    starts = [s0, s0 + 9.5 * bd, s0 + 19 * bd, s0 + 28.5 * bd]
    assert out == [(int(round(s + 10 * bd)), b) for s, b in zip(starts, [0, 0, 0, 0x80])]
    assert ch.counters.framing_errors == 3


def test_waveform_receiver_decodes_small_mismatch():
    # with tolerance 0 the waveform receiver runs even for 1.5 % error and
    # still decodes correctly (as a real 8N1 receiver would)
    ch = UartChannel(baud_tolerance=0.0)
    data = list(range(0, 256, 7))
    tx = list(zip(frame_times(len(data), baud=38400, gap_bits=1), data))
    out = ch.carry(tx, 38400, 38976, now_ns=tx[-1][0] + 1_000_000)
    assert [b for _, b in out] == data
    assert ch.counters.framing_errors == 0
    assert all(abs(t - t0) < 3 * BIT for (t, _), (t0, _) in zip(out, tx))


@pytest.mark.parametrize("kw", [dict(drop_prob=-0.1), dict(flip_prob=1.5), dict(drop_prob="x")])
def test_bad_config(kw):
    with pytest.raises(ValueError):
        UartChannel(**kw)


def test_tx_out_of_order_rejected():
    with pytest.raises(ValueError):
        UartChannel().carry([(200, 1), (100, 2)], BAUD, BAUD)
