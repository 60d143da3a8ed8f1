"""A replay against a recording: where the behaviour differs.

The comparison is the trace comparer's (firmware/rtod_link/python/rtod_link/trace.py
`differences` and `compare`, what `rtod trace compare` runs): per event kind
the n-th events are paired; a pair differs when the payloads differ or the
times lie more than the tolerance apart, an unpaired event differs. This
module only chooses the kinds and the span to compare and words the result:
the first divergence (what, where, by how much), the counts per kind, and a
figure of both timelines around it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from rtod_link.trace import Kind, compare, differences

# compared by default: what the robot does (open loop), plus the host in
# closed loop, where the network is re-run
OPEN_LOOP_KINDS = ("UART_UP", "UART_DOWN", "UDP_UP", "SPIKE_PULSE", "MOTOR", "SENSOR")
CLOSED_LOOP_KINDS = OPEN_LOOP_KINDS + ("UDP_DOWN", "HOST_RX", "HOST_INJECT", "HOST_SPIKE")


def kind_ids(names) -> list[int]:
    try:
        return [int(Kind[n.upper()]) for n in names]
    except KeyError as e:
        raise ValueError(f"unknown event kind {e.args[0]!r}; see `rtod trace kinds`") from None


def _name(k: int) -> str:
    return Kind(k).name if k in Kind._value2member_map_ else f"0x{k:03x}"


@dataclass
class DiffResult:
    differences: list[dict]
    kinds: dict                      # trace.compare's per-kind statistics
    tolerance_ns: int
    compared: list[str]
    from_ns: int = 0
    until_ns: int | None = None
    labels: tuple[str, str] = ("recorded", "replayed")
    by_kind: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.differences

    @property
    def first(self) -> dict | None:
        return self.differences[0] if self.differences else None

    def describe_first(self) -> str:
        """The first divergence in words: which event, which side, how."""
        from ..cli_trace import describe

        d = self.first
        if d is None:
            return "no divergence"
        a, b = self.labels
        k = int(Kind[d["kind"]]) if d["kind"] in Kind.__members__ else None
        what = lambda side: describe(k, bytes.fromhex(side[1])) if k is not None else side[1]   # noqa: E731
        head = f"{d['kind']} #{d['index']}"
        if d["what"] == "time":
            dt = d["dt_ns"] / 1e6
            return (f"{head} ({what(d['a'])}): {b} {abs(dt):.3f} ms {'earlier' if dt < 0 else 'later'} "
                    f"than {a} ({d['b'][0] / 1e9:.6f} s instead of {d['a'][0] / 1e9:.6f} s)")
        if d["what"] == "payload":
            return (f"{head} at {d['a'][0] / 1e9:.6f} s ({a}) / {d['b'][0] / 1e9:.6f} s ({b}): {a} "
                    f"{what(d['a'])}, {b} {what(d['b'])}")
        if d["what"] == "only in a":
            return f"{head} at {d['a'][0] / 1e9:.6f} s: {what(d['a'])} only in the {a} run ({b} has fewer)"
        return f"{head} at {d['b'][0] / 1e9:.6f} s: {what(d['b'])} only in the {b} run ({a} has fewer)"

    def report(self, max_diffs: int = 10) -> str:
        a, b = self.labels
        tol = f"{self.tolerance_ns / 1e3:g} us"
        lines = [f"{'MATCH' if self.ok else 'DIFFER'}: {b} vs {a}, kinds {' '.join(self.compared)}, "
                 f"tolerance {tol}" + (f", from {self.from_ns / 1e9:.3f} s" if self.from_ns else "")
                 + (f" until {self.until_ns / 1e9:.3f} s" if self.until_ns is not None else "")]
        lines.append(f"  {'kind':12s} {a:>9s} {b:>9s} {'differ':>7s} {'max offset ms':>14s}")
        for name, r in self.kinds.items():
            off = r.get("max_offset_ms")
            lines.append(f"  {name:12s} {r['a']['count']:9d} {r['b']['count']:9d} {self.by_kind.get(name, 0):7d} "
                         f"{'-' if off is None else f'{off:.3f}':>14s}")
        if self.ok:
            return "\n".join(lines)
        lines.append(f"first divergence: {self.describe_first()}")
        lines.append(f"{len(self.differences)} difference(s); the first {min(max_diffs, len(self.differences))}:")
        side = lambda v: "-" if v is None else f"{v[0] / 1e9:.9f} s {v[1]}"   # noqa: E731
        for d in self.differences[:max_diffs]:
            dt = f" ({b} - {a} = {d['dt_ns'] / 1e3:.3f} us)" if d["dt_ns"] is not None else ""
            lines.append(f"  {d['kind']:12s} #{d['index']:<5d} {d['what']:9s} {a}: {side(d['a'])}   "
                         f"{b}: {side(d['b'])}{dt}")
        return "\n".join(lines)

    def as_dict(self, max_diffs: int = 50) -> dict:
        return {"verdict": "match" if self.ok else "differ", "tolerance_us": self.tolerance_ns / 1e3,
                "compared": self.compared, "from_ns": self.from_ns, "until_ns": self.until_ns, "differences": len(self.differences),
                "differences_by_kind": self.by_kind, "first_divergence": self.first,
                "first_divergence_text": self.describe_first(), "first_differences": self.differences[:max_diffs],
                "kinds": self.kinds}

    def figure(self, recorded, replayed, path: str | Path, span_ns: int = 300_000_000) -> Path | None:
        """Both timelines around the first divergence (None when they match)."""
        from ..figures import divergence_figure

        d = self.first
        if d is None:
            return None
        k = int(Kind[d["kind"]])
        marks = [(v[0], k, i) for i, v in enumerate((d["a"], d["b"])) if v is not None]
        return divergence_figure(_span(recorded, self.from_ns, self.until_ns),
                                 _span(replayed, self.from_ns, self.until_ns),
                                 kind_ids(self.compared), d["t_ns"], path, span_ns=span_ns,
                                 title=f"first divergence: {self.describe_first()}"[:160], marks=marks)


def _span(recs, from_ns: int, until_ns: int | None):
    hi = until_ns if until_ns is not None else float("inf")
    return [r for r in recs if from_ns <= r[0] < hi]


def tof_within(tof_tolerance_us: int):
    """same_payload for trace.differences: TOF frames and datagrams (type
    0x01, u16 tof_us next) equal when their ToF values are within the
    tolerance and the rest is equal; everything else byte for byte."""
    def same(k, pa: bytes, pb: bytes) -> bool:
        if pa == pb:
            return True
        if (tof_tolerance_us and len(pa) >= 3 and len(pa) == len(pb) and pa[0] == pb[0] == 0x01
                and pa[3:] == pb[3:]):
            return abs(int.from_bytes(pa[1:3], "little") - int.from_bytes(pb[1:3], "little")) <= tof_tolerance_us
        return False
    return same


def diff(recorded, replayed, tolerance_ns: int = 0, kinds=OPEN_LOOP_KINDS, from_ns: int = 0,
         until_ns: int | None = None, labels: tuple[str, str] = ("recorded", "replayed"),
         tof_tolerance_us: int = 0) -> DiffResult:
    """Compare two traces [(t_ns, kind, data)] on `kinds` (names) in
    [from_ns, until_ns), with trace.differences; ToF values within
    tof_tolerance_us count as equal (a bench recording's, tof_within)."""
    ids = kind_ids(kinds)
    a, b = _span(recorded, from_ns, until_ns), _span(replayed, from_ns, until_ns)
    diffs = differences(a, b, int(tolerance_ns), ids, same_payload=tof_within(int(tof_tolerance_us)))
    by_kind: dict[str, int] = {}
    for d in diffs:
        by_kind[d["kind"]] = by_kind.get(d["kind"], 0) + 1
    stats = compare(a, b, ids)
    for k in ids:   # kinds neither run produced still get a row
        stats.setdefault(_name(k), {"a": {"count": 0}, "b": {"count": 0}})
    return DiffResult(differences=diffs, kinds=stats, tolerance_ns=int(tolerance_ns),
                      compared=[_name(k) for k in ids], from_ns=int(from_ns), until_ns=until_ns, labels=labels,
                      by_kind=by_kind)
