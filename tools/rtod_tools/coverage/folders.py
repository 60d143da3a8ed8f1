"""Where `rtod coverage` and `rtod coverage mutate` find the tree, the
counts and the reports (both read them: a module below both)."""
from __future__ import annotations

import json
from pathlib import Path


def tree() -> Path:
    from rtod_link.native import source_tree

    t = source_tree()
    if t is None:
        raise SystemExit("rtod coverage: no source tree (run from a checkout or set RTOD_REPO)")
    return t


def dirs(args) -> tuple[Path, Path, Path]:
    t = tree()
    data = Path(args.data) if args.data else t / "build" / "coverage-data"
    out = Path(args.out) if args.out else t / "out" / "coverage"
    return t, data.resolve(), out.resolve()


def load_map(out: Path) -> dict:
    f = out / "map.json"
    if not f.is_file():
        raise SystemExit(f"rtod coverage: {f} missing (run `rtod coverage run` first)")
    return json.loads(f.read_text())
