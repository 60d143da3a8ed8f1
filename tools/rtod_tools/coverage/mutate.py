"""Mutation score of the firmware units: does the rig's suite notice a bug?

`rtod coverage mutate [UNIT ...]` (`make mutate`) makes small source changes
(mutants) to the firmware units, one at a time, and runs the tests that
cover the changed line; a mutant some test fails on is *killed*, one every
test passes on *survived*. No LLVM mutation tool (mull) is packaged for
this machine's Debian, so this is the rig's own small driver:

1. A scratch copy of the tree (`build/mutate/tree`, the checkout's tracked
   and new files) is built once (its own build/native). The worktree's
   firmware/ is never touched.
2. Mutants are made lexically from the C++ tokens of the unit's sources
   (comments, strings and preprocessor lines skipped), only on lines gcov
   instruments (the coverage map, `rtod coverage run`):
   - `ror`  relational: < <= > >= each to its boundary and its opposite,
            == and != to each other;
   - `aor`  arithmetic: binary + and - swapped, ++ and --, += and -=;
   - `bit`  bitwise: & and | swapped, << and >>;
   - `lcr`  logical: && and || swapped, a unary ! dropped;
   - `const` off by one: every integer literal +1 and -1;
   - `bool` true and false swapped;
   - `neg`  the condition of an if / while negated (the branches swapped);
   - `sdl`  a statement deleted (expression statements and the statement
            controlled by an if; declarations, returns and jumps kept).
3. Per mutant: the mutated file is written into the scratch tree, only the
   images that contain it are rebuilt (rtod_link.native, RTOD_REPO = the
   scratch tree; a mutant that does not compile is `invalid`), and pytest
   runs the covering tests (fastest first, `-x`) against it, with a
   timeout of 5x their measured time + 60 s (`timeout`). A mutant on a line
   no test runs is `uncovered` (a survivor no test can catch).
4. `equivalent.toml` lists the mutants that cannot change behaviour, each
   with the reason; they are reported apart and not run.

Results go to `out/mutate/` (results.jsonl, resumable; report.md with the
figures per unit and every survivor's diff and covering tests).
"""
from __future__ import annotations

import difflib
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import time
import tomllib
from dataclasses import asdict, dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent

# unit -> its source files (relative to the tree); `make mutate` runs all
UNITS: dict[str, list[str]] = {
    "maxhits": ["firmware/romeo_ble/maxhits.cpp", "firmware/romeo_ble/maxhits.h"],
    "drive": ["firmware/romeo_ble/drive.cpp", "firmware/romeo_ble/drive.h"],
    "synth": ["firmware/romeo_ble/synth.cpp"],
    "spike_ring": ["firmware/romeo_ble/spike_ring.h"],
    "bridge": ["firmware/huzzah32/bridge.cpp", "firmware/huzzah32/bridge.h"],
    "console": ["firmware/huzzah32/console.cpp"],
    "rtod_link": ["firmware/rtod_link/src/rtod_link.cpp", "firmware/rtod_link/src/rtod_link.h"],
    "romeo_ble.ino": ["firmware/romeo_ble/romeo_ble.ino"],
    "huzzah32.ino": ["firmware/huzzah32/huzzah32.ino"],
}
OPERATORS = ("ror", "aor", "bit", "lcr", "const", "bool", "neg", "sdl")


# ------------------------------------------------------------------ lexer
@dataclass
class Tok:
    kind: str      # "id", "num", "op"
    text: str
    start: int     # offset in the file
    line: int


_PUNCT = sorted(["<<=", ">>=", "...", "->*", "::", "->", "++", "--", "<<", ">>", "<=", ">=", "==", "!=", "&&",
                 "||", "+=", "-=", "*=", "/=", "%=", "&=", "|=", "^="], key=len, reverse=True)
_ID = re.compile(r"[A-Za-z_]\w*")
_NUM = re.compile(r"(0[xX][0-9a-fA-F]+|\d+)([uUlL]*)(?![\w.])")


def lex(src: str) -> list[Tok]:
    """C++ tokens outside comments, string/char literals and preprocessor lines."""
    out: list[Tok] = []
    i, n, line, bol = 0, len(src), 1, True
    while i < n:
        c = src[i]
        if c == "\n":
            line += 1
            bol = True
            i += 1
            continue
        if c in " \t\r":
            i += 1
            continue
        if bol and c == "#":                      # preprocessor line (with continuations)
            while i < n and src[i] != "\n":
                if src[i] == "\\" and i + 1 < n and src[i + 1] == "\n":
                    line += 1
                    i += 1
                i += 1
            continue
        bol = False
        if src.startswith("//", i):
            while i < n and src[i] != "\n":
                i += 1
            continue
        if src.startswith("/*", i):
            j = src.find("*/", i + 2)
            j = n if j < 0 else j + 2
            line += src.count("\n", i, j)
            i = j
            continue
        if c in "\"'":
            j = i + 1
            while j < n and src[j] != c:
                j += 2 if src[j] == "\\" else 1
            i = j + 1
            continue
        m = _ID.match(src, i)
        if m:
            out.append(Tok("id", m.group(), i, line))
            i = m.end()
            continue
        m = _NUM.match(src, i)
        if m and (i == 0 or not (src[i - 1].isalnum() or src[i - 1] == "_")):
            out.append(Tok("num", m.group(), i, line))
            i = m.end()
            continue
        if c.isdigit():                              # floats etc.: not mutated
            j = i
            while j < n and (src[j].isalnum() or src[j] in "._"):
                j += 1
            i = j
            continue
        p = next((p for p in _PUNCT if src.startswith(p, i)), c)
        out.append(Tok("op", p, i, line))
        i += len(p)
    return out


# ------------------------------------------------------------------ mutants
@dataclass
class Mutant:
    file: str        # relative to the tree
    line: int
    op: str          # one of OPERATORS
    start: int       # offset of the replaced text
    end: int
    old: str
    new: str
    context: str     # the original line, stripped (stable id across line shifts)
    nth: int         # which occurrence of (op, old, new) on that line

    @property
    def id(self) -> str:
        h = hashlib.sha1(f"{self.file}|{self.context}|{self.op}|{self.old}|{self.new}|{self.nth}".encode())
        return h.hexdigest()[:12]

    def apply(self, src: str) -> str:
        assert src[self.start:self.end] == self.old, (self.file, self.line, self.old)
        return src[:self.start] + self.new + src[self.end:]

    def diff(self, src: str) -> str:
        a = src.splitlines(keepends=True)
        b = self.apply(src).splitlines(keepends=True)
        return "".join(difflib.unified_diff(a, b, f"a/{self.file}", f"b/{self.file}", n=1))


_ROR = {"<": ("<=", ">="), "<=": ("<", ">"), ">": (">=", "<="), ">=": (">", "<"), "==": ("!=",), "!=": ("==",)}
_VALUE_END = ("id", "num")
_DECL_START = {"return", "break", "continue", "goto", "case", "default", "static", "const", "constexpr",
               "typedef", "using", "namespace", "class", "struct", "enum", "template", "public", "private",
               "protected", "extern", "volatile", "unsigned", "signed", "inline", "virtual", "explicit", "friend",
               "else", "do", "for", "switch"}
_NOT_VALUE_IDS = {"return", "case", "else", "do", "sizeof"}


def _is_value_end(t: Tok | None) -> bool:
    if t is None:
        return False
    if t.kind == "num":
        return True
    if t.kind == "id":
        return t.text not in _NOT_VALUE_IDS
    return t.text in (")", "]")


def _template_brackets(toks: list[Tok]) -> set[int]:
    """Indices of < and > that are template brackets: `name<...>` holding
    only names, numbers, :: , * and commas, or after `template`."""
    out: set[int] = set()
    for i, t in enumerate(toks):
        if t.text != "<" or i == 0 or toks[i - 1].kind != "id":
            continue
        j = i + 1
        while j < len(toks) and (toks[j].kind in ("id", "num") or toks[j].text in ("::", ",", "*")):
            j += 1
        if j < len(toks) and toks[j].text == ">" and j > i + 1:
            if toks[i - 1].text == "template" or toks[i - 1].text.endswith("_cast") or toks[i - 1].text[0].isupper():
                out.update((i, j))
    return out


def _matching(toks: list[Tok], i: int) -> int:
    """Index of the ) closing the ( at i."""
    depth = 0
    for j in range(i, len(toks)):
        if toks[j].text == "(":
            depth += 1
        elif toks[j].text == ")":
            depth -= 1
            if depth == 0:
                return j
    return -1


def _statements(toks: list[Tok]) -> list[tuple[int, int]]:
    """(first, last) token indices of simple statements ending in ';' at
    parenthesis depth 0, split also after `if (...)` / `while (...)`."""
    out = []
    start, depth, i = 0, 0, 0
    while i < len(toks):
        t = toks[i].text
        if t == "(":
            depth += 1
        elif t == ")":
            depth -= 1
        elif depth == 0 and t in ("{", "}"):
            start = i + 1
        elif depth == 0 and t == ":" and i > 0 and (toks[i - 1].text in ("default", "public", "private", "protected")
                                                     or (i >= 2 and toks[i - 2].text == "case")):
            start = i + 1
        elif depth == 0 and t == ";":
            if i > start:
                out.append((start, i))
            start = i + 1
        if depth == 0 and t in ("if", "while") and i + 1 < len(toks) and toks[i + 1].text == "(":
            close = _matching(toks, i + 1)
            if close > 0:
                start = close + 1
                i = close
        i += 1
    return out


def _is_declaration(seg: list[Tok]) -> bool:
    if not seg or seg[0].kind != "id" or seg[0].text in _DECL_START:
        return bool(seg) and seg[0].text in _DECL_START
    # Type name ...  /  ns::Type name ...  /  Type* name ...  /  Type<...> name
    j = 0
    while j + 2 < len(seg) and seg[j + 1].text == "::" and seg[j + 2].kind == "id":
        j += 2
    k = j + 1
    if k < len(seg) and seg[k].text == "<":
        depth = 0
        while k < len(seg):
            depth += seg[k].text == "<"
            depth -= seg[k].text == ">"
            k += 1
            if depth == 0:
                break
    while k < len(seg) and seg[k].text in ("*", "&"):
        k += 1
    return k < len(seg) and seg[k].kind == "id"


def mutants_of(rel: str, src: str, code_lines: set[int] | None = None) -> list[Mutant]:
    toks = lex(src)
    lines = src.splitlines()
    tmpl = _template_brackets(toks)
    raw: list[tuple[int, str, int, int, str, str]] = []   # (line, op, start, end, old, new)

    def add(op, t: Tok, new: str, start=None, end=None, old=None):
        s = t.start if start is None else start
        e = t.start + len(t.text) if end is None else end
        raw.append((t.line, op, s, e, src[s:e] if old is None else old, new))

    for i, t in enumerate(toks):
        prev = toks[i - 1] if i > 0 else None
        if t.kind == "op":
            if t.text in _ROR and i not in tmpl:
                for r in _ROR[t.text]:
                    add("ror", t, r)
            elif t.text in ("+", "-") and _is_value_end(prev):
                add("aor", t, "-" if t.text == "+" else "+")
            elif t.text in ("++", "--"):
                add("aor", t, "--" if t.text == "++" else "++")
            elif t.text in ("+=", "-="):
                add("aor", t, "-=" if t.text == "+=" else "+=")
            elif t.text in ("&", "|") and _is_value_end(prev):
                add("bit", t, "|" if t.text == "&" else "&")
            elif t.text in ("<<", ">>"):
                add("bit", t, ">>" if t.text == "<<" else "<<")
            elif t.text in ("&&", "||"):
                add("lcr", t, "||" if t.text == "&&" else "&&")
            elif t.text == "!":
                add("lcr", t, "")
        elif t.kind == "num":
            m = _NUM.fullmatch(t.text)
            digits, suffix = m.group(1), m.group(2)
            v = int(digits, 16) if digits[:2].lower() == "0x" else int(digits)
            fmt = (lambda x: f"0x{x:X}") if digits[:2].lower() == "0x" else str
            add("const", t, fmt(v + 1) + suffix)
            if v > 0:
                add("const", t, fmt(v - 1) + suffix)
        elif t.kind == "id" and t.text in ("true", "false"):
            add("bool", t, "false" if t.text == "true" else "true")
        elif t.kind == "id" and t.text in ("if", "while") and i + 1 < len(toks) and toks[i + 1].text == "(":
            close = _matching(toks, i + 1)
            if close > 0:
                s, e = toks[i + 1].start + 1, toks[close].start
                add("neg", t, "!(" + src[s:e] + ")", start=s, end=e)
    for a, b in _statements(toks):
        seg = toks[a:b + 1]
        if _is_declaration(seg[:-1]):
            continue
        s, e = seg[0].start, seg[-1].start + 1
        raw.append((seg[0].line, "sdl", s, e, src[s:e], ";"))

    out: list[Mutant] = []
    seen: dict[tuple, int] = {}
    for line, op, s, e, old, new in sorted(raw, key=lambda r: (r[2], r[1], r[5])):
        if code_lines is not None and line not in code_lines:
            continue
        ctx = lines[line - 1].strip() if line - 1 < len(lines) else ""
        k = (line, op, old, new)
        nth = seen.get(k, 0)
        seen[k] = nth + 1
        out.append(Mutant(rel, line, op, s, e, old, new, ctx, nth))
    return out


# ------------------------------------------------------------------ equivalents
def load_equivalents(path: Path = HERE / "equivalent.toml") -> dict[str, str]:
    """mutant id -> why it cannot change behaviour."""
    if not path.is_file():
        return {}
    data = tomllib.loads(path.read_text())
    out = {}
    for e in data.get("mutant", []):
        m = Mutant(e["file"], 0, e["op"], 0, 0, e["old"], e["new"], e["context"], e.get("nth", 0))
        out[m.id] = e["why"]
    return out


# ------------------------------------------------------------------ scratch tree
def copy_tree(src: Path, dst: Path) -> None:
    """The checkout's tracked and new (not ignored) files, copied over dst
    (files already equal are left alone, so the scratch build stays warm)."""
    r = subprocess.run(["git", "-C", str(src), "ls-files", "-co", "--exclude-standard", "-z"],
                       capture_output=True, check=True)
    for rel in filter(None, r.stdout.decode().split("\0")):
        a, b = src / rel, dst / rel
        if not a.is_file():
            continue
        if b.is_file() and b.read_bytes() == a.read_bytes():
            continue
        b.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(a, b)


def _native(scratch: Path, images: list[str], log) -> tuple[bool, str]:
    """Rebuild the stale ones of `images` in the scratch tree (a child
    process: this one never loads a mutant)."""
    env = dict(os.environ, RTOD_REPO=str(scratch))
    env.pop("RTOD_COVERAGE", None)
    r = subprocess.run([sys.executable, "-m", "rtod_emu.native", *images], capture_output=True, text=True, env=env)
    return r.returncode == 0, (r.stdout + r.stderr)[-3000:]


def images_with(file: str, scratch: Path) -> list[str]:
    """The native images (and the kernel) built from `file`, from their
    manifests (firmware/build_id.py names files sketch/..., rtod_link/...)."""
    out = []
    for m in sorted((scratch / "build" / "native").glob("_*.manifest.json")):
        man = json.loads(m.read_text())
        sketch = man.get("sketch_dir", "")
        if file.startswith("firmware/rtod_link/src/"):
            key = "rtod_link/" + file[len("firmware/rtod_link/src/"):]
        elif sketch and file.startswith(sketch + "/"):
            key = "sketch/" + file[len(sketch) + 1:]
        else:
            continue
        if key in man.get("files", {}):
            out.append(man.get("image") or m.name[1:].split(".")[0])
    return out


# ------------------------------------------------------------------ running
@dataclass
class Result:
    id: str
    unit: str
    file: str
    line: int
    op: str
    old: str
    new: str
    status: str       # killed, survived, timeout, invalid, uncovered, equivalent, error
    tests: int        # covering tests available
    ran_s: float
    killer: str = ""
    diff: str = ""
    note: str = ""


def _pytest(scratch: Path, tree: Path, nodeids: list[str], timeout: float) -> tuple[str, str, str]:
    env = dict(os.environ, RTOD_REPO=str(scratch), RTOD_WERROR="0", RTOD_STALE_FIRMWARE="error",
               PYTHONDONTWRITEBYTECODE="1")
    env.pop("RTOD_COVERAGE", None)
    env.pop("GCOV_PREFIX", None)
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-p", "no:randomly",
           "-o", "addopts=--import-mode=importlib", "--no-header", "-rN", *nodeids]
    try:
        r = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, timeout=timeout,
                           start_new_session=True)
    except subprocess.TimeoutExpired as e:
        return "timeout", "", (e.stdout or b"")[-2000:].decode(errors="replace") if isinstance(e.stdout, bytes) else ""
    out = r.stdout + r.stderr
    if r.returncode == 0:
        return "survived", "", out[-1500:]
    if r.returncode == 1:
        m = re.search(r"^FAILED (\S+)", out, re.M) or re.search(r"^ERROR (\S+)", out, re.M)
        if not m:
            m = re.search(r"_{3,} (\S+) _{3,}", out)
        return "killed", m.group(1) if m else "", out[-1500:]
    return "error", "", out[-3000:]


def select_tests(cov_map: dict, file: str, line: int) -> list[dict]:
    ids = cov_map["lines"].get(file, {}).get(str(line), [])
    tests = [cov_map["tests"][i] for i in ids]
    tests = [t for t in tests if t.get("outcome") == "passed"]
    return sorted(tests, key=lambda t: (t["duration_s"], t["nodeid"]))


def run(units: list[str], tree: Path, cov_map: dict, out: Path, ops: tuple[str, ...] = OPERATORS,
        limit: int | None = None, log=print) -> list[Result]:
    out.mkdir(parents=True, exist_ok=True)
    scratch = tree / "build" / "mutate" / "tree"
    scratch.mkdir(parents=True, exist_ok=True)
    copy_tree(tree, scratch)
    t0 = time.perf_counter()
    ok, msg = _native(scratch, [], log)
    if not ok:
        raise SystemExit(f"rtod coverage mutate: the unmutated scratch tree does not build:\n{msg}")
    log(f"mutate: scratch tree {scratch} built ({time.perf_counter() - t0:.0f} s)")
    equivalents = load_equivalents()
    results_file = out / "results.jsonl"
    done: dict[str, dict] = {}
    if results_file.is_file():
        for line in results_file.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                done[r["id"]] = r
    results: list[Result] = []
    with open(results_file, "a") as rf:
        for unit in units:
            for rel in UNITS[unit]:
                path = scratch / rel
                original = (tree / rel).read_text()
                code = set(cov_map.get("code_lines", {}).get(rel, []))
                muts = [m for m in mutants_of(rel, original, code) if m.op in ops]
                if limit:
                    muts = muts[:limit]
                images = images_with(rel, scratch)
                log(f"mutate: {unit} {rel}: {len(muts)} mutants, images {', '.join(images) or '-'}")
                try:
                    for k, m in enumerate(muts):
                        if m.id in done:
                            results.append(Result(**done[m.id]))
                            continue
                        res = _one(m, unit, original, path, scratch, tree, images, cov_map, equivalents)
                        results.append(res)
                        rf.write(json.dumps(asdict(res)) + "\n")
                        rf.flush()
                        log(f"  [{k + 1}/{len(muts)}] {m.file}:{m.line} {m.op} {m.old!r}->{m.new!r}: "
                            f"{res.status} ({res.tests} tests, {res.ran_s:.1f} s){' ' + res.killer if res.killer else ''}")
                finally:
                    path.write_text(original)
            _native(scratch, [], log)
    return results


def _one(m: Mutant, unit: str, original: str, path: Path, scratch: Path, tree: Path, images: list[str],
         cov_map: dict, equivalents: dict[str, str]) -> Result:
    base = dict(id=m.id, unit=unit, file=m.file, line=m.line, op=m.op, old=m.old, new=m.new)
    diff = m.diff(original)
    if m.id in equivalents:
        return Result(**base, status="equivalent", tests=0, ran_s=0.0, diff=diff, note=equivalents[m.id])
    tests = select_tests(cov_map, m.file, m.line)
    if not tests:
        return Result(**base, status="uncovered", tests=0, ran_s=0.0, diff=diff)
    t0 = time.perf_counter()
    path.write_text(m.apply(original))
    try:
        ok, msg = _native(scratch, images, None)
        if not ok:
            return Result(**base, status="invalid", tests=len(tests), ran_s=time.perf_counter() - t0, diff=diff,
                          note=msg[-600:])
        budget = 5 * sum(t["duration_s"] for t in tests) + 60
        status, killer, tail = _pytest(scratch, tree, [t["nodeid"] for t in tests], budget)
        note = tail[-1500:] if status in ("error", "survived") else ""
        return Result(**base, status=status, tests=len(tests), ran_s=time.perf_counter() - t0, killer=killer,
                      diff=diff if status != "killed" else "", note=note if status == "error" else "")
    finally:
        path.write_text(original)


# ------------------------------------------------------------------ report
STATUSES = ("killed", "timeout", "survived", "uncovered", "equivalent", "invalid", "error")


def summarize(results: list[Result]) -> dict[str, dict[str, int]]:
    per: dict[str, dict[str, int]] = {}
    for r in results:
        u = per.setdefault(r.unit, {s: 0 for s in STATUSES})
        u[r.status] += 1
    return per


def score(u: dict[str, int]) -> float | None:
    """(killed + timed out) / (every mutant that compiles, less the equivalent ones)."""
    n = u["killed"] + u["timeout"] + u["survived"] + u["uncovered"] + u["error"]
    return 100.0 * (u["killed"] + u["timeout"]) / n if n else None


def report_md(results: list[Result], cov_map: dict) -> str:
    per = summarize(results)
    rows = ["| unit | mutants | killed | timed out | survived | uncovered | equivalent | invalid | error | score |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for unit, u in per.items():
        s = score(u)
        rows.append(f"| {unit} | {sum(u.values())} | {u['killed']} | {u['timeout']} | {u['survived']} | "
                    f"{u['uncovered']} | {u['equivalent']} | {u['invalid']} | {u['error']} | "
                    f"{'-' if s is None else f'{s:.1f} %'} |")
    text = ["# Mutation report", "", "Score = (killed + timed out) / (mutants that compile - equivalent).", "",
            *rows, ""]
    surv = [r for r in results if r.status in ("survived", "uncovered", "error")]
    if surv:
        text += ["## Survivors", ""]
        for r in surv:
            tests = select_tests(cov_map, r.file, r.line)
            text += [f"### {r.unit}: {r.file}:{r.line} `{r.op}` {r.old!r} -> {r.new!r} ({r.status}, id {r.id})", "",
                     "```diff", r.diff.rstrip(), "```", ""]
            if tests:
                text.append(f"Ran by {len(tests)} tests, none failed: " +
                            ", ".join(f"`{t['nodeid']}`" for t in tests[:8]) + (" ..." if len(tests) > 8 else ""))
            else:
                text.append("No test runs this line.")
            if r.note:
                text += ["", "```", r.note.strip()[-800:], "```"]
            text.append("")
    eq = [r for r in results if r.status == "equivalent"]
    if eq:
        text += ["## Equivalent mutants (equivalent.toml)", ""]
        for r in eq:
            text.append(f"- {r.unit}: {r.file}:{r.line} `{r.old}` -> `{r.new}`: {r.note}")
        text.append("")
    return "\n".join(text)


def main(args) -> int:
    from .folders import dirs, load_map

    tree, _data, cov_out = dirs(args)
    units = args.units or list(UNITS)
    bad = [u for u in units if u not in UNITS]
    if bad:
        raise SystemExit(f"rtod coverage mutate: unknown unit(s) {', '.join(bad)}; known: {', '.join(UNITS)}")
    cov_map = load_map(cov_out)
    out = Path(args.mutate_out).resolve() if args.mutate_out else tree / "out" / "mutate"
    if args.fresh and (out / "results.jsonl").exists():
        (out / "results.jsonl").unlink()
    if args.list:
        for u in units:
            for rel in UNITS[u]:
                code = set(cov_map.get("code_lines", {}).get(rel, []))
                for m in mutants_of(rel, (tree / rel).read_text(), code):
                    print(f"{m.id} {u:14s} {rel}:{m.line} {m.op:5s} {m.old!r} -> {m.new!r}")
        return 0
    t0 = time.perf_counter()
    ops = tuple(args.ops.split(",")) if args.ops else OPERATORS
    results = run(units, tree, cov_map, out, ops, args.limit)
    md = report_md(results, cov_map)
    (out / "report.md").write_text(md)
    print(md.split("## Survivors")[0])
    print(f"mutate: {len(results)} mutants in {time.perf_counter() - t0:.0f} s; report {out / 'report.md'}")
    per = summarize(results)
    return 1 if any(per.get(u, {}).get("survived", 0) + per.get(u, {}).get("uncovered", 0) for u in ("maxhits", "drive")) else 0


def add_arguments(cs, common) -> None:
    q = cs.add_parser("mutate", help="mutation score of the firmware units (make mutate)")
    common(q)
    q.add_argument("units", nargs="*", help=f"units (default all: {', '.join(UNITS)})")
    q.add_argument("--ops", help=f"operators, comma-separated (default all: {','.join(OPERATORS)})")
    q.add_argument("--limit", type=int, help="at most N mutants per file (a quick look)")
    q.add_argument("--mutate-out", help="results folder (default out/mutate)")
    q.add_argument("--fresh", action="store_true", help="forget earlier results (default: resume)")
    q.add_argument("--list", action="store_true", help="list the mutants only")
    q.set_defaults(func=main)
