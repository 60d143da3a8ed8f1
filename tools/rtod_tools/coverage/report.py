"""From the counts of a coverage run to reports and the test map.

Input: a data folder written by the coverage pytest plugin (or by
`rtod coverage demo`): `tests/<key>/` and `outside/<worker>/`, each a
GCOV_PREFIX tree of `.gcda` files mirroring the absolute paths of the
objects in `<tree>/build/coverage` (and of the native unit tests).

Output, in the report folder:
- `total/`: every count added up (gcov-tool merge), with the `.gcno` notes
  linked beside each `.gcda` so gcov can read it;
- `firmware/` and `emu/`: gcovr reports of `firmware/` (sketches, units,
  rtod_link; not firmware/tests) and of `emu/core` + `emu/kernel`:
  `index.html` (per-line detail), `summary.txt`, `cobertura.xml`,
  `summary.json`, and `units.txt` (lines and branches per unit);
- `map.json`: for every source line and function of firmware/ and
  emu/core (not the kernel, not the pybind11 glue), the tests that ran it (what `rtod coverage tests-for` answers and
  `rtod coverage mutate` picks its tests from).

gcov itself reads the counts (the `.gcno` graph is needed to turn arc
counters into lines); gcovr makes the reports; the per-test map comes from
gcov's JSON output of each test's folder.
"""
from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

# what the map looks at (relative to the tree), and the objects it skips:
# the kernel's and the pybind11 glue's counts are mostly template code of
# pybind11 and the standard library (50 MB of gcov JSON per test); the
# reports cover them, the map does not
MAP_ROOTS = ("firmware/", "emu/core/")
MAP_SKIP_OBJECTS = ("/_kernel.dir/", "/module.cpp.gcda")
REPORTS = {
    "firmware": {"filter": ["firmware/"], "exclude": ["firmware/tests/"]},
    "emu": {"filter": ["emu/core/", "emu/kernel/"], "exclude": []},
}


def load_tests(data: Path) -> dict[str, dict]:
    """key -> {nodeid, duration_s, outcome} from the run's index files."""
    out: dict[str, dict] = {}
    for f in sorted((data / "tests").glob("index-*.jsonl")):
        for line in f.read_text().splitlines():
            if line.strip():
                rec = json.loads(line)
                out[rec["key"]] = rec
    return out


def gcda_files(d: Path) -> list[Path]:
    return sorted(d.rglob("*.gcda")) if d.is_dir() else []


def link_notes(prefix_dir: Path) -> list[Path]:
    """Link each .gcda's .gcno (at the object's real path) beside it; the
    .gcda files whose notes exist."""
    ok = []
    for gcda in gcda_files(prefix_dir):
        rel = gcda.relative_to(prefix_dir)
        note = Path("/") / rel.with_suffix(".gcno")
        mirror = gcda.with_suffix(".gcno")
        if not note.is_file():
            continue
        if not mirror.exists():
            try:
                mirror.symlink_to(note)
            except FileExistsError:
                pass
        ok.append(gcda)
    return ok


def _rel(path: str, tree: Path) -> str | None:
    p = os.path.normpath(path)
    t = str(tree)
    if not p.startswith(t + os.sep):
        return None
    rel = p[len(t) + 1:]
    return rel if rel.startswith(MAP_ROOTS) else None


def executed(prefix_dir: Path, tree: Path, code: dict[str, set[int]] | None = None
             ) -> tuple[dict[str, set[int]], dict[str, dict[str, list[int]]]]:
    """What one folder's counts ran: {file: {lines}}, {file: {function: [start, end]}};
    `code`, if given, collects every instrumented line, run or not."""
    files = [f for f in link_notes(prefix_dir) if not any(k in str(f) for k in MAP_SKIP_OBJECTS)]
    lines: dict[str, set[int]] = {}
    funcs: dict[str, dict[str, list[int]]] = {}
    for i in range(0, len(files), 40):
        batch = [str(f) for f in files[i:i + 40]]
        r = subprocess.run(["gcov", "--json-format", "--stdout", *batch], capture_output=True, text=True,
                           cwd=prefix_dir)
        for doc in r.stdout.splitlines():
            doc = doc.strip()
            if not doc.startswith("{"):
                continue
            for f in json.loads(doc).get("files", []):
                rel = _rel(f["file"], tree)
                if rel is None:
                    continue
                got = {ln["line_number"] for ln in f["lines"] if ln["count"] > 0}
                if code is not None:
                    code.setdefault(rel, set()).update(ln["line_number"] for ln in f["lines"])
                if got:
                    lines.setdefault(rel, set()).update(got)
                for fn in f.get("functions", []):
                    if fn.get("execution_count", 0) > 0:
                        name = fn.get("demangled_name") or fn["name"]
                        funcs.setdefault(rel, {})[name] = [fn["start_line"], fn["end_line"]]
    return lines, funcs


def _executed_job(args):
    key, d, tree = args
    code: dict[str, set[int]] = {}
    lines, funcs = executed(Path(d), Path(tree), code)
    return key, {f: sorted(v) for f, v in lines.items()}, funcs, {f: sorted(v) for f, v in code.items()}


def build_map(data: Path, tree: Path, jobs: int = 2) -> dict:
    tests = load_tests(data)
    keys = [k for k in sorted(tests) if (data / "tests" / k).is_dir()]
    order = {k: i for i, k in enumerate(keys)}
    lines: dict[str, dict[int, list[int]]] = {}
    funcs: dict[str, dict[str, dict]] = {}
    code: dict[str, set[int]] = {}
    work = [(k, str(data / "tests" / k), str(tree)) for k in keys]
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as ex:
        for key, ln, fn, cl in ex.map(_executed_job, work, chunksize=4):
            idx = order[key]
            for f, ls in cl.items():
                code.setdefault(f, set()).update(ls)
            for f, ls in ln.items():
                per = lines.setdefault(f, {})
                for n in ls:
                    per.setdefault(n, []).append(idx)
            for f, names in fn.items():
                per = funcs.setdefault(f, {})
                for name, span in names.items():
                    per.setdefault(name, {"lines": span, "tests": []})["tests"].append(idx)
    return {
        "tree": str(tree),
        "tests": [tests[k] for k in keys],
        "lines": {f: {str(n): sorted(v) for n, v in sorted(per.items())} for f, per in sorted(lines.items())},
        "code_lines": {f: sorted(v) for f, v in sorted(code.items())},
        "functions": {f: dict(sorted(per.items())) for f, per in sorted(funcs.items())},
    }


def _tool_env() -> dict:
    """The environment for gcov-tool: without GCOV_PREFIX & co., which its
    libgcov writer would honour (a report made inside a coverage run)."""
    return {k: v for k, v in os.environ.items() if not k.startswith("GCOV_")}


def _merge_pair(a: Path, b: Path, out: Path) -> Path:
    r = subprocess.run(["gcov-tool", "merge", "-o", str(out), str(a), str(b)], capture_output=True, text=True,
                       env=_tool_env())
    if r.returncode != 0:
        raise RuntimeError(f"gcov-tool merge {a} {b} failed: {r.stderr[-2000:]}")
    return out


def merge_total(data: Path, out: Path, jobs: int = 2) -> Path:
    """Every test's and outside folder's counts added up into out
    (gcov-tool merge, pairwise, `jobs` merges at a time)."""
    from concurrent.futures import ThreadPoolExecutor

    dirs = [d for d in sorted((data / "tests").iterdir()) if d.is_dir()] if (data / "tests").is_dir() else []
    if (data / "outside").is_dir():
        dirs += [d for d in sorted((data / "outside").iterdir()) if d.is_dir()]
    dirs = [d for d in dirs if gcda_files(d)]
    work = out.with_name(out.name + ".work")
    for p in (out, work):
        if p.exists():
            shutil.rmtree(p)
    work.mkdir(parents=True)
    level = 0
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as ex:
        while len(dirs) > 1:
            pairs = [(dirs[i], dirs[i + 1], work / f"{level}-{i // 2}") for i in range(0, len(dirs) - 1, 2)]
            merged = list(ex.map(lambda p: _merge_pair(*p), pairs))
            if len(dirs) % 2:          # an odd one out goes up a level as it is
                merged.append(dirs[-1])
            for d in dirs:   # intermediate results of the level before (not the one carried up)
                if work in d.parents and d not in merged:
                    shutil.rmtree(d)
            dirs, level = merged, level + 1
    if dirs:
        shutil.copytree(dirs[0], out, ignore=shutil.ignore_patterns("*.gcno"))
    else:
        out.mkdir(parents=True)
    shutil.rmtree(work)
    link_notes(out)
    return out


def gcovr_reports(total: Path, tree: Path, out: Path, jobs: int = 2) -> dict[str, Path]:
    """gcovr HTML / text / Cobertura / JSON summary per report."""
    made = {}
    for name, spec in REPORTS.items():
        d = out / name
        d.mkdir(parents=True, exist_ok=True)
        cmd = [sys.executable, "-m", "gcovr", "--root", str(tree), "-j", str(jobs),
               "--exclude-throw-branches", "--exclude-unreachable-branches",
               # gcov as gcovr's reader, with GCC 12's missing tags on branches
               # that never ran put back (gcov_tags.py): else the exception
               # edge of a call one image never ran stays in as a branch
               "--gcov-executable", f"{shlex.quote(sys.executable)} -m rtod_tools.coverage.gcov_tags",
               # counts of temporary source copies (a test's scratch tree, since
               # deleted) are outside every report's filter: not an error
               "--gcov-ignore-errors=source_not_found", "--gcov-ignore-errors=no_working_dir_found",
               "--merge-mode-functions", "merge-use-line-min",
               "--html-details", str(d / "index.html"), "--html-title", f"spiking-rtod-rig: {name} coverage",
               "--txt", str(d / "summary.txt"), "--txt-summary",
               "--cobertura", str(d / "cobertura.xml"), "--json-summary-pretty", "--json-summary", str(d / "summary.json")]
        for f in spec["filter"]:
            cmd += ["--filter", str(tree / f)]
        for f in spec["exclude"]:
            cmd += ["--exclude", str(tree / f)]
        cmd.append(str(total))
        r = subprocess.run(cmd, capture_output=True, text=True, cwd=tree)
        if r.returncode != 0:
            raise RuntimeError(f"gcovr ({name}) failed:\n{r.stderr[-3000:]}")
        (d / "units.txt").write_text(units_table(json.loads((d / "summary.json").read_text())))
        made[name] = d
    return made


def unit_of(rel: str) -> str:
    """firmware/romeo_ble/maxhits.cpp and .h -> romeo_ble/maxhits;
    a sketch's .ino -> romeo_ble/romeo_ble.ino; rtod_link/src/* -> rtod_link."""
    parts = rel.split("/")
    if parts[0] == "firmware" and len(parts) >= 3:
        if parts[1] == "rtod_link":
            return "rtod_link"
        stem, ext = os.path.splitext(parts[-1])
        return f"{parts[1]}/{parts[-1]}" if ext == ".ino" else f"{parts[1]}/{stem}"
    if parts[0] == "emu" and len(parts) >= 3:
        return f"{parts[1]}/{os.path.splitext(parts[-1])[0]}"
    return rel


def unit_figures(summary: dict) -> dict[str, dict[str, int]]:
    units: dict[str, dict[str, int]] = {}
    for f in summary.get("files", []):
        u = units.setdefault(unit_of(f["filename"]), {"line_covered": 0, "line_total": 0,
                                                    "branch_covered": 0, "branch_total": 0,
                                                    "function_covered": 0, "function_total": 0})
        for k in u:
            u[k] += int(f.get(k, 0))
    return units


def _pct(a: int, b: int) -> str:
    return f"{100.0 * a / b:5.1f} %" if b else "    -  "


def units_table(summary: dict) -> str:
    rows = ["unit                          lines                branches             functions"]
    for name, u in sorted(unit_figures(summary).items()):
        rows.append(f"{name:28s}  {u['line_covered']:4d}/{u['line_total']:<4d} {_pct(u['line_covered'], u['line_total'])}"
                    f"   {u['branch_covered']:4d}/{u['branch_total']:<4d} {_pct(u['branch_covered'], u['branch_total'])}"
                    f"   {u['function_covered']:3d}/{u['function_total']:<3d}")
    lc, lt = summary.get("line_covered", 0), summary.get("line_total", 0)
    bc, bt = summary.get("branch_covered", 0), summary.get("branch_total", 0)
    rows.append(f"{'TOTAL':28s}  {lc:4d}/{lt:<4d} {_pct(lc, lt)}   {bc:4d}/{bt:<4d} {_pct(bc, bt)}")
    return "\n".join(rows) + "\n"


def report(data: Path, tree: Path, out: Path, jobs: int = 2, with_map: bool = True) -> dict[str, Path]:
    out.mkdir(parents=True, exist_ok=True)
    total = merge_total(data, out / "total", jobs)
    made = gcovr_reports(total, tree, out, jobs)
    if with_map:
        m = build_map(data, tree, jobs)
        (out / "map.json").write_text(json.dumps(m, separators=(",", ":")))
        made["map"] = out / "map.json"
    return made
