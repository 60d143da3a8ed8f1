"""`rtod trace`: look at, convert and compare rig traces (events.tsv or any
python-can log: .asc, .blf, ...)."""
from __future__ import annotations

from . import argtypes

import json
import struct
import sys
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("trace", help="show, convert or compare rig traces",
                       description="Traces are one record per event (time, kind, <= 8 bytes); the kinds "
                                   "and their CAN arbitration IDs are listed by `rtod trace kinds`.")
    tsub = p.add_subparsers(dest="trace_cmd", metavar="ACTION")
    s = tsub.add_parser("show", help="counts per kind and the first events, decoded (or a pins.vcd's signals)")
    s.add_argument("file", help="events.tsv, .asc, .blf, or a pins.vcd")
    s.add_argument("--events", type=int, default=20, help="how many events to list [20]")
    s.add_argument("--kind", action="append", help="only these kinds (name, e.g. HOST_SPIKE)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=show)
    c = tsub.add_parser("convert", help="convert between events.tsv, .asc and .blf")
    c.add_argument("src")
    c.add_argument("dst")
    c.set_defaults(func=convert)
    m = tsub.add_parser("compare", help="compare two traces: per-kind statistics and the first differences; "
                                        "exit 1 when they differ beyond the tolerance",
                        description="Pairs the n-th events of each kind; a pair differs when the payloads differ "
                                    "or the times are more than --tolerance-us apart, and an unpaired event differs. "
                                    "Exit 0: the traces match; 1: they differ; 2: a file could not be read.")
    m.add_argument("a")
    m.add_argument("b")
    m.add_argument("--tolerance-us", type=argtypes.nonneg_us, default=0.0, metavar="T",
                   help="largest time offset of a matching pair, us [0: exact]")
    m.add_argument("--kind", "--kinds", dest="kind", action="append", nargs="+",
                   help="only these kinds (names, e.g. HOST_SPIKE UART_UP)")
    m.add_argument("--max-diffs", type=int, default=10, help="differences to print [10]")
    m.add_argument("--json", action="store_true")
    m.set_defaults(func=compare)
    k = tsub.add_parser("kinds", help="the event kinds and their arbitration IDs")
    k.set_defaults(func=kinds)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _kinds(names) -> list[int] | None:
    from rtod_link.trace import Kind

    if not names:
        return None
    names = [n for group in names for n in (group if isinstance(group, list) else [group])]
    try:
        return [int(Kind[n.upper()]) for n in names]
    except KeyError as e:
        raise ValueError(f"unknown kind {e.args[0]!r}; see `rtod trace kinds`") from None


def _load(path: str):
    from rtod_link.trace import read

    return read(path)


def _sonar(i: int) -> str:
    from rtod_link.protocol import SONAR_NAMES

    return f"{i} ({SONAR_NAMES[i]})" if i in SONAR_NAMES else str(i)


def describe(kind: int, data: bytes) -> str:
    """One event in words."""
    from rtod_link.protocol import TOF_TYPES, MsgType
    from rtod_link.trace import Kind

    try:
        k = Kind(kind)
    except ValueError:
        return data.hex()
    try:
        if k in (Kind.UART_UP, Kind.UART_DOWN):
            extra = f" tof {struct.unpack_from('<H', data, 2)[0]} us" if data[0] in TOF_TYPES else ""
            if data[0] == MsgType.TOF_SONAR and len(data) > 6:
                extra += f" sonar {_sonar(data[6])}"
            return f"{MsgType(data[0]).name} seq {data[1]} payload {data[2:].hex()}{extra}"
        if k in (Kind.UDP_UP, Kind.UDP_DOWN, Kind.HOST_RX):
            name = MsgType(data[0]).name if data[0] in MsgType._value2member_map_ else f"0x{data[0]:02x}"
            extra = f" tof {struct.unpack_from('<H', data, 3)[0]} us" if data[0] in TOF_TYPES else ""
            # the sonar: after tof_seq in a datagram's payload, right after the ToF in the host's record
            at = 5 if k == Kind.HOST_RX else 7
            if data[0] == MsgType.TOF_SONAR and len(data) > at:
                extra += f" sonar {_sonar(data[at])}"
            if data[0] == MsgType.SPIKE and k == Kind.UDP_DOWN and len(data) > 7 and data[7]:
                extra += f" neuron {data[7]}"
            return f"{name} seq {struct.unpack_from('<H', data, 1)[0]}{extra}"
        if k == Kind.SPIKE_PULSE:
            return f"width {struct.unpack('<I', data[:4])[0] / 1000:.1f} us"
        if k == Kind.SENSOR:
            w = struct.unpack('<I', data[:4])[0]
            which = f" (sonar {data[5]})" if len(data) > 5 else ""   # a robot's 2nd, 3rd ... hcsr04 part
            return ("no echo" if data[4] else f"echo {w} us") + which
        if k == Kind.HOST_SPIKE and len(data) > 4 and data[4]:   # a neuron other than 0: the sonar's
            return f"tick {struct.unpack('<I', data[:4])[0]} neuron {data[4]}"
        if k in (Kind.HOST_INJECT, Kind.HOST_SPIKE):
            return f"tick {struct.unpack('<I', data[:4])[0]}"
        if k == Kind.MOTOR:
            st, l, r = struct.unpack("<Bhh", data[:5])
            return f"state {st} duty L {l} R {r}"
        if k == Kind.COLLISION:
            x, y, i = struct.unpack("<hhH", data[:6])
            return f"at ({x / 1000:.3f}, {y / 1000:.3f}) m, box {i}"
        if k == Kind.WIFI:
            return "link up" if data[0] else "link down"
        if k == Kind.DECISION:
            from rtod_emu.decisions import KINDS

            return (f"{KINDS[data[0] - 1]} {'true' if data[1] else 'false'}, margin "
                    f"{struct.unpack_from('<I', data, 2)[0] / 1000:.3f} us")
        if k == Kind.LINK:
            from rtod_link.trace import LINK_IDS
            return f"{LINK_IDS.get(data[0], f'link {data[0]}')} {'restored' if data[1] else 'cut'}"
    except (struct.error, IndexError, ValueError):
        pass
    return data.hex()


def show(args) -> int:
    from rtod_link.trace import Kind

    if Path(args.file).suffix.lower() == ".vcd":
        return show_vcd(args)
    try:
        recs = _load(args.file)
        only = _kinds(args.kind)
    except (OSError, ValueError) as e:
        print(f"rtod trace: {e}", file=sys.stderr)
        return 2
    if only:
        recs = [r for r in recs if r[1] in only]
    counts: dict[str, int] = {}
    for _, k, _ in recs:
        name = Kind(k).name if k in Kind._value2member_map_ else f"0x{k:03x}"
        counts[name] = counts.get(name, 0) + 1
    span = (recs[-1][0] - recs[0][0]) / 1e9 if recs else 0.0
    if args.json:
        print(json.dumps({"file": args.file, "events": len(recs), "span_s": span, "counts": counts,
                          "first": [[t, Kind(k).name if k in Kind._value2member_map_ else k,
                                     describe(k, d)] for t, k, d in recs[:args.events]]}, indent=2))
        return 0
    print(f"{args.file}: {len(recs)} events over {span:.3f} s")
    for name, n in counts.items():
        print(f"  {name:12s} {n}")
    for t, k, d in recs[:args.events]:
        name = Kind(k).name if k in Kind._value2member_map_ else f"0x{k:03x}"
        print(f"  {t / 1e9:12.9f}  {name:12s} {describe(k, d)}")
    return 0


def show_vcd(args) -> int:
    """A pins.vcd: its signals, their edge counts and the first edges."""
    from rtod_link.trace import read_vcd

    try:
        sigs = read_vcd(args.file)
    except (OSError, ValueError) as e:
        print(f"rtod trace: {e}", file=sys.stderr)
        return 2
    if args.kind:
        wanted = {n for group in args.kind for n in (group if isinstance(group, list) else [group])}
        sigs = {k: v for k, v in sigs.items() if k in wanted}
    # the initial value (#0 $dumpvars) is a level, not an edge
    edges = {name: [(t, v) for i, (t, v) in enumerate(ch) if i > 0 or v != 0] for name, ch in sigs.items()}
    merged = sorted((t, name, v) for name, ch in edges.items() for t, v in ch)
    if args.json:
        print(json.dumps({"file": args.file, "signals": {k: len(v) for k, v in edges.items()},
                          "first": [[t, name, v] for t, name, v in merged[:args.events]]}, indent=2))
        return 0
    span = (merged[-1][0] - merged[0][0]) / 1e9 if merged else 0.0
    print(f"{args.file}: {len(sigs)} signals, {len(merged)} edges over {span:.3f} s")
    for name, ch in edges.items():
        print(f"  {name:12s} {len(ch)} edges")
    for t, name, v in merged[:args.events]:
        print(f"  {t / 1e9:12.9f}  {name:12s} -> {v}")
    return 0


def convert(args) -> int:
    from rtod_link.atomic import atomic_path
    from rtod_link.trace import Trace

    try:
        recs = _load(args.src)
        tr = Trace(records=list(recs))
        dst = Path(args.dst)
        # complete or not at all: an error half-way (a record the format
        # cannot hold) leaves no header-only or partial file
        with atomic_path(dst) as tmp:
            if dst.suffix == ".tsv":
                tr.write_tsv(tmp)
            else:
                tr.write_can(tmp)
    except (OSError, ValueError) as e:
        print(f"rtod trace: {e}", file=sys.stderr)
        return 2
    print(f"{args.src} -> {args.dst}: {len(recs)} events")
    return 0


def compare(args) -> int:
    from rtod_link.trace import compare as stats, differences

    if args.tolerance_us < 0:
        print("rtod trace: --tolerance-us must be >= 0", file=sys.stderr)
        return 2
    try:
        a, b = _load(args.a), _load(args.b)
        only = _kinds(args.kind)
    except (OSError, ValueError) as e:
        print(f"rtod trace: {e}", file=sys.stderr)
        return 2
    rows = stats(a, b, only)
    diffs = differences(a, b, int(round(args.tolerance_us * 1000)), only)
    verdict = "match" if not diffs else "differ"
    if args.json:
        print(json.dumps({"a": args.a, "b": args.b, "tolerance_us": args.tolerance_us, "verdict": verdict,
                          "differences": len(diffs), "first_differences": diffs[:args.max_diffs],
                          "kinds": rows}, indent=2))
        return 0 if not diffs else 1
    print(f"a = {args.a}\nb = {args.b}")
    print(f"  {'kind':12s} {'count a':>8s} {'count b':>8s} {'rate a Hz':>10s} {'rate b Hz':>10s} {'max offset ms':>14s}")

    def f(v):
        return "-" if v is None else f"{v:.2f}"
    for name, r in rows.items():
        print(f"  {name:12s} {r['a']['count']:8d} {r['b']['count']:8d} {f(r['a']['rate_hz']):>10s} "
              f"{f(r['b']['rate_hz']):>10s} {f(r.get('max_offset_ms')):>14s}")
    if not diffs:
        print(f"traces match (tolerance {args.tolerance_us:g} us)")
        return 0
    print(f"traces differ: {len(diffs)} difference(s) beyond {args.tolerance_us:g} us; first {min(len(diffs), args.max_diffs)}:")
    for d in diffs[:args.max_diffs]:
        side = lambda v: "-" if v is None else f"{v[0] / 1e9:.9f} s {v[1]}"
        dt = f" (b - a = {d['dt_ns'] / 1e3:.3f} us)" if d["dt_ns"] is not None else ""
        print(f"  {d['kind']:12s} #{d['index']:<5d} {d['what']:9s} a: {side(d['a'])}   b: {side(d['b'])}{dt}")
    return 1


def kinds(args) -> int:
    from rtod_link.trace import Kind

    for k in Kind:
        print(f"  0x{int(k):03x}  {k.name}")
    return 0
