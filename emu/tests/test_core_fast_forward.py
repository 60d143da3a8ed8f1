"""The core's exact idle-pass fast-forward (emu/core/ff.cpp), through the
core_probe sketch: with it on a board gives the same pin events, UART bytes
and clocks as with it off, skips the passes that change nothing, and refuses
to skip passes that touch the sketch's memory, the heap or rand().

Every comparison runs the same mode twice, fast-forward on and off, and
compares everything observable.
"""
import pytest

from rtod_emu.board import KIND_LEVEL

MS = 1_000_000
US = 1_000
LED, IN = 13, 4
M_POLL_MILLIS, M_MIRROR = 9, 17
M_FF_POLL, M_FF_RAND, M_FF_HEAP, M_FF_COUNT, M_FF_RAND_ONCE, M_RAND_PRINT = 19, 20, 21, 22, 23, 24
PROBE_IMAGES = ["core_probe", "core_probe32"]


def pair(probe, mode, image, **costs):
    on = probe(mode, image=image, quiet=False, **costs)
    off = probe(mode, image=image, quiet=False, **costs)
    off.set_config(fast_forward=0)
    assert on.stats()["fast_forward"] and not off.stats()["fast_forward"]
    return on, off


def observe(b):
    st = b.stats()
    return {"now": b.now_ns, "pins": b.take_pin_events(), "tx": b.uart_take_tx(0),
            "loops": st["passes_run"] + st["passes_skipped"], "isr": st["isr_calls"]}


@pytest.mark.parametrize("image", PROBE_IMAGES)
def test_polling_millis_toggles_at_the_same_instants_and_most_passes_are_skipped(probe, image):
    on, off = pair(probe, M_FF_POLL, image)
    for t in (3 * MS, 250 * MS, 251 * MS + 7, 1000 * MS):   # odd horizons too
        on.run_until(t)
        off.run_until(t)
    a, b = observe(on), observe(off)
    assert a == b
    toggles = [e.t_ns for e in a["pins"] if e.pin == LED and e.kind == KIND_LEVEL]
    assert len(toggles) == 27   # every 37 ms of millis() up to 1 s
    st_on, st_off = on.stats(), off.stats()
    assert st_off["passes_skipped"] == 0
    assert st_on["passes_skipped"] > 0.95 * (st_on["passes_run"] + st_on["passes_skipped"])
    assert st_on["ff_probes"] > 0 and st_on["ff_verified"] > 0


@pytest.mark.parametrize("image", PROBE_IMAGES)
def test_an_input_edge_inside_a_skipped_window_is_seen_at_its_instant(probe, image):
    on, off = pair(probe, M_MIRROR, image)
    edges = [(5 * MS + 3, 1), (5 * MS + 20_003, 0), (170 * MS, 1), (170 * MS + 260_417, 0)]
    for b in (on, off):
        b.run_until(2 * MS)                  # idle long enough to open a window
        for t, level in edges:
            b.drive_pin(IN, t, level)
        b.run_until(400 * MS)
    a, b = observe(on), observe(off)
    assert a == b
    mirrored = [(e.t_ns, e.value) for e in a["pins"] if e.pin == LED and e.kind == KIND_LEVEL]
    assert [v for _, v in mirrored] == [1, 0, 1, 0]   # each edge, one pass later
    assert on.stats()["passes_skipped"] > 0


@pytest.mark.parametrize("image", PROBE_IMAGES)
def test_after_each_wake_the_first_idle_pass_opens_the_window(probe, image):
    """Many input edges, each waking the sketch for one busy pass: the pass
    after it is verified against a snapshot and, its signature skipped
    before, opens the next window itself: about three passes run per edge
    here, where waiting for two passes alike before the snapshot pass took
    four or more (the busy one, two alike, the verified one); the same
    events as without."""
    on, off = pair(probe, M_MIRROR, image)
    edges = [(3 * MS + k * 2 * MS + 7 * k, k % 2) for k in range(1, 201)]
    for b in (on, off):
        b.run_until(2 * MS)
        for t, level in edges:
            b.drive_pin(IN, t, level)
        b.run_until(410 * MS)
    a, b = observe(on), observe(off)
    assert a == b
    assert len([e for e in a["pins"] if e.pin == LED and e.kind == KIND_LEVEL]) == 200
    st = on.stats()
    assert st["passes_run"] < 3.5 * len(edges), st["passes_run"]


@pytest.mark.parametrize("image", PROBE_IMAGES)
def test_uart_bytes_arriving_in_an_idle_window_are_answered_at_the_same_instants(probe, image):
    on, off = pair(probe, 18, image)        # M_TIMESTAMPS: prints millis() micros() per byte
    for b in (on, off):
        b.run_until(10 * MS)
        b.uart_inject_bytes(0, 33 * MS + 11, b"abc", 86_806)
        b.run_until(80 * MS)
    assert observe(on) == observe(off)
    assert on.stats()["passes_skipped"] > 0


@pytest.mark.parametrize("image", PROBE_IMAGES)
def test_a_pass_left_with_an_unread_byte_is_followed_by_no_snapshot(probe, image):
    """Bytes one by one, each arriving during a pass after its read: the
    next pass reads it (busy), so it is not snapshotted (a compare of the
    whole memory wasted); the pass after it is, and opens the window. The
    same bytes out at the same instants as without fast-forward, and about
    one snapshot per byte."""
    on, off = pair(probe, 18, image)        # M_TIMESTAMPS: prints millis() micros() per byte
    times = [12 * MS + k * 3 * MS + 1_777 * k for k in range(40)]
    for b in (on, off):
        b.run_until(10 * MS)
        for k, t in enumerate(times):
            b.uart_inject_bytes(0, t, bytes([65 + k % 26]), 86_806)
        b.run_until(140 * MS)
    assert observe(on) == observe(off)
    st = on.stats()
    assert st["ff_snapshots_deferred"] > len(times) // 2, st
    assert st["ff_snapshots"] <= len(times) + 8, st
    assert st["passes_skipped"] > 0


@pytest.mark.parametrize("mode,why", [(M_FF_RAND, "rand()"), (M_FF_HEAP, "malloc/free"),
                                      (M_FF_COUNT, "a static counter")])
@pytest.mark.parametrize("image", PROBE_IMAGES)
def test_passes_that_touch_libc_heap_or_memory_are_never_skipped(probe, image, mode, why):
    on, off = pair(probe, mode, image)
    on.run_until(200 * MS)
    off.run_until(200 * MS)
    st = on.stats()
    assert st["passes_skipped"] == 0, f"{why} changes state every pass: nothing may be skipped"
    assert observe(on) == observe(off)


@pytest.mark.parametrize("image", PROBE_IMAGES)
def test_the_counter_reaches_its_threshold_on_the_same_pass(probe, image):
    on, off = pair(probe, M_FF_COUNT, image)
    on.run_until(100 * MS)
    off.run_until(100 * MS)
    a, b = observe(on), observe(off)
    assert a == b
    high = [e.t_ns for e in a["pins"] if e.pin == LED and e.kind == KIND_LEVEL and e.value == 1]
    assert len(high) == 1


@pytest.mark.parametrize("image", PROBE_IMAGES)
def test_a_single_rand_call_after_a_long_idle_stretch_aborts_the_probe_not_the_result(probe, image):
    """The pass that calls rand() lies inside a window that was idle so far:
    the probe hits the mutation, the core bisects, and rand()'s state and the
    toggle instant are those of the plain run."""
    on, off = pair(probe, M_FF_RAND_ONCE, image)
    on.run_until(300 * MS)
    off.run_until(300 * MS)
    assert observe(on) == observe(off)
    st = on.stats()
    assert st["passes_skipped"] > 0 and st["ff_probe_fails"] >= 1


def test_changes_made_from_python_end_the_window(probe):
    """An analog input set between runs is an input the skip did not see:
    the next pass runs (the epoch check), here the mode stays but costs change
    the pass length and the toggle instants follow the new cost exactly."""
    on, off = pair(probe, M_FF_POLL, "core_probe")
    for b in (on, off):
        b.run_until(100 * MS)
        b.set_costs(loop=7_000)
        b.run_until(400 * MS)
    assert observe(on) == observe(off)


def test_idle_until_reports_the_verified_window_and_never_the_past(probe):
    b = probe(M_POLL_MILLIS, quiet=False)
    b.run_until(50 * MS)
    m = b.module
    assert m.idle_until() >= b.now_ns
    b.set_config(fast_forward=0)
    assert m.idle_until() == b.now_ns


def _avr_rand(state):
    x = state or 123459876
    hi, lo = divmod(x, 127773)
    x = 16807 * lo - 2836 * hi
    return x + 0x7FFFFFFF if x < 0 else x


def _newlib_rand(state):
    state = (state * 6364136223846793005 + 1) % 2**64
    return state, (state >> 32) & 0x7FFFFFFF


def _expected_rand_line(image):
    if image == "core_probe":     # avr-libc: rand() % 0x8000, random() its own seed
        r, out = 1, []
        for _ in range(3):
            r = _avr_rand(r)
            out.append(r % 0x8000)
        out.append(_avr_rand(1))
        out.append(_avr_rand(7) % 0x8000)
    else:                         # newlib's 64-bit LCG
        r, out = 1, []
        for _ in range(3):
            r, v = _newlib_rand(r)
            out.append(v)
        out.append(_newlib_rand(1)[1])
        out.append(_newlib_rand(7)[1])
    return " ".join(map(str, out))


@pytest.mark.parametrize("image", PROBE_IMAGES)
def test_rand_is_the_target_libcs_generator_and_each_board_has_its_own(probe, image):
    """Two boards in one process: each starts at seed 1 (libc's own rand()
    would be one sequence shared by every board loaded)."""
    a = probe(M_RAND_PRINT, image=image)
    a.run_until(5 * MS)
    b = probe(M_RAND_PRINT, image=image)
    b.run_until(5 * MS)
    want = _expected_rand_line(image)
    assert a.uart_take_tx_bytes(0).decode().strip() == want
    assert b.uart_take_tx_bytes(0).decode().strip() == want
