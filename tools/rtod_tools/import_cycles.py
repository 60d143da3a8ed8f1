"""The import cycle check: no module of the rig imports itself through
others (docs/architecture.md, "Packages and layers").

    python -m rtod_tools.import_cycles [--config pyproject.toml] [PACKAGE ...]

builds the module graph of the packages with grimp (the graph import-linter
checks its contracts on; every import counts, a function-local one too: a
cycle dodged by importing late is still a cycle), finds its strongly
connected components and reports each one that is not allowed: its modules,
and one cycle through them with the line of every import on it. Exit 0: no
cycle; 1: cycles (listed); 2: bad input (one line).

The packages and the allowed cycles are pyproject.toml's
`[tool.rtod.import-cycles]`: `packages`, and `allow_within`, packages whose
modules may import each other in a circle (each with its reason there). A
component is allowed when all its modules lie inside one such package."""
from __future__ import annotations

import argparse
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

CONFIG_TABLE = ("tool", "rtod", "import-cycles")


@dataclass(frozen=True)
class Cycle:
    modules: tuple[str, ...]            # the component, sorted
    path: tuple[str, ...]               # one cycle through it: path[0] imports path[1] ... imports path[0]
    lines: tuple[int, ...]              # the line of each import on the path (in its importer)
    allowed_by: str | None = None       # the allow_within package that holds it

    def describe(self) -> str:
        steps = [f"{m} (line {ln})" for m, ln in zip(self.path, self.lines)]
        return (f"import cycle among {len(self.modules)} modules: {', '.join(self.modules)}\n"
                f"  e.g. {' -> '.join(steps)} -> {self.path[0]}")


def _components(adj: dict[str, list[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan's
    algorithm, iterative: a deep package must not hit the recursion limit)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = 0
    for root in sorted(adj):
        if root in index:
            continue
        work = [(root, iter(adj[root]))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(adj[w])))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    x = stack.pop()
                    on_stack.discard(x)
                    comp.append(x)
                    if x == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def _shortest_cycle(start: str, members: set[str], adj: dict[str, list[str]]) -> list[str]:
    """The shortest cycle from `start` back to it inside the component (BFS)."""
    prev: dict[str, str] = {}
    frontier = [start]
    seen = {start}
    while frontier:
        nxt = []
        for v in frontier:
            for w in adj[v]:
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(prev[path[-1]])
                    return path[::-1]
                if w in members and w not in seen:
                    seen.add(w)
                    prev[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"{start}: not on a cycle of its component")


def _inside(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def find_cycles(packages: list[str], allow_within: list[str] = ()) -> list[Cycle]:
    """Every import cycle among the modules of `packages` (importable
    names), allowed ones marked with the allow_within package holding them."""
    import grimp

    graph = grimp.build_graph(*packages, cache_dir=None)
    adj = {m: sorted(graph.find_modules_directly_imported_by(m)) for m in graph.modules}
    cycles = []
    for comp in _components(adj):
        path = _shortest_cycle(comp[0], set(comp), adj)
        lines = []
        for a, b in zip(path, path[1:] + path[:1]):
            details = graph.get_import_details(importer=a, imported=b)
            lines.append(min(d["line_number"] for d in details) if details else 0)
        holder = next((p for p in allow_within if all(_inside(m, p) for m in comp)), None)
        cycles.append(Cycle(tuple(comp), tuple(path), tuple(lines), holder))
    return cycles


def read_config(path: Path) -> dict:
    with open(path, "rb") as f:
        data = tomllib.load(f)
    table = data
    for key in CONFIG_TABLE:
        table = table.get(key, {})
    return table


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rtod_tools.import_cycles",
                                 description="Fail on an import cycle among a package's modules.")
    ap.add_argument("packages", nargs="*", help="packages (default: the config's)")
    ap.add_argument("--config", default="pyproject.toml",
                    help=f"TOML file with [{'.'.join(CONFIG_TABLE)}] (default: pyproject.toml)")
    args = ap.parse_args(argv)
    try:
        cfg = read_config(Path(args.config))
    except (OSError, tomllib.TOMLDecodeError) as e:
        print(f"import cycles: cannot read {args.config}: {e}", file=sys.stderr)
        return 2
    packages = args.packages or list(cfg.get("packages", []))
    allow = list(cfg.get("allow_within", []))
    if not packages:
        print(f"import cycles: no packages (give them, or `packages` in {args.config})", file=sys.stderr)
        return 2
    try:
        cycles = find_cycles(packages, allow)
    except (ImportError, ValueError) as e:   # grimp: a package that is not importable
        print(f"import cycles: {type(e).__name__}: {e}", file=sys.stderr)
        return 2
    bad = [c for c in cycles if c.allowed_by is None]
    for c in cycles:
        if c.allowed_by is not None:
            print(f"allowed (within {c.allowed_by}): {len(c.modules)} modules")
    for c in bad:
        print(c.describe())
    print(f"import cycles: {len(bad)} in {', '.join(packages)}"
          + (f" ({len(cycles) - len(bad)} allowed)" if len(cycles) > len(bad) else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
