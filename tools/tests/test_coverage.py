"""rtod coverage: the gcov build, per-test counts, the map and the mutants
(tools/rtod_tools/coverage)."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rtod_tools.coverage import mutate, report
from rtod_tools.coverage.cli import who_ran

REPO = Path(__file__).resolve().parents[2]

# ------------------------------------------------------------------ mutants
SRC = """#include <stdint.h>   // a < b here is not code
/* if (a < b) neither */
static const char* s = "x < y";
template <uint8_t N> class Ring { uint8_t a_[N]; };
static Ring<8> ring;
bool f(uint16_t m, uint16_t* out) {
  uint16_t diff = (m >= 3) ? (uint16_t)(m - 3) : 0;
  if (diff <= 120 && out) *out = diff;
  count++;
  return true;
}
"""


def _ops(muts):
    return {(m.line, m.op, m.old, m.new) for m in muts}


def test_mutants_skip_comments_strings_preprocessor_and_templates():
    muts = mutate.mutants_of("x.cpp", SRC)
    # nothing in the comment, string, #include or template brackets (a
    # template's numeric argument is a constant like any other)
    assert all(m.line >= 6 or (m.op == "const" and m.old == "8") for m in muts), [m for m in muts if m.line < 6]
    ops = _ops(muts)
    assert (7, "ror", ">=", ">") in ops and (7, "ror", ">=", "<") in ops
    assert (7, "aor", "-", "+") in ops
    assert (7, "const", "3", "4") in ops and (7, "const", "3", "2") in ops
    assert (8, "ror", "<=", "<") in ops and (8, "lcr", "&&", "||") in ops
    assert (8, "neg", "diff <= 120 && out", "!(diff <= 120 && out)") in ops
    assert (8, "sdl", "*out = diff;", ";") in ops      # the statement an if controls
    assert (9, "sdl", "count++;", ";") in ops and (9, "aor", "++", "--") in ops
    assert (10, "bool", "true", "false") in ops
    # declarations and returns are never deleted
    assert not any(m.op == "sdl" and m.old.startswith(("uint16_t", "return")) for m in muts)


def test_mutant_applies_and_its_id_survives_a_line_shift():
    muts = mutate.mutants_of("x.cpp", SRC)
    m = next(m for m in muts if m.op == "ror" and m.old == "<=")
    out = m.apply(SRC)
    assert "if (diff < 120 && out)" in out and out.count("\n") == SRC.count("\n")
    assert "-  if (diff <= 120" in m.diff(SRC) and "+  if (diff < 120" in m.diff(SRC)
    shifted = mutate.mutants_of("x.cpp", "// one more line\n" + SRC)
    assert {x.id for x in shifted} == {x.id for x in muts}
    assert len({x.id for x in muts}) == len(muts)


def test_mutants_only_on_instrumented_lines():
    assert {m.line for m in mutate.mutants_of("x.cpp", SRC, code_lines={8})} == {8}


def test_every_unit_has_mutants_and_equivalents_name_real_mutants():
    ids = set()
    for unit, files in mutate.UNITS.items():
        muts = [m for f in files for m in mutate.mutants_of(f, (REPO / f).read_text())]
        assert muts, unit
        ids.update(m.id for m in muts)
    eq = mutate.load_equivalents()
    assert eq and set(eq) <= ids, set(eq) - ids   # a stale entry (source changed) is an error
    assert all(len(why) > 20 for why in eq.values())


# ------------------------------------------------------------------ map queries
def test_tests_for_function_file_and_line():
    m = {"tests": [{"nodeid": "a"}, {"nodeid": "b"}],
         "lines": {"firmware/romeo_ble/maxhits.cpp": {"12": [0], "13": [0, 1]}},
         "functions": {"firmware/romeo_ble/maxhits.cpp": {
             "MaxHits::push(unsigned short, unsigned short*)": {"lines": [11, 30], "tests": [1]}}}}
    assert who_ran(m, "MaxHits::push")[1] == [1]
    assert who_ran(m, "push")[1] == [1]
    assert who_ran(m, "romeo_ble/maxhits.cpp:12")[1] == [0]
    assert who_ran(m, "maxhits.cpp")[1] == [0, 1]
    assert who_ran(m, "Drive::update") == ([], [])


def test_units_group_sources_and_headers():
    assert report.unit_of("firmware/romeo_ble/maxhits.h") == "romeo_ble/maxhits"
    assert report.unit_of("firmware/rtod_link/src/rtod_link.cpp") == "rtod_link"
    assert report.unit_of("firmware/huzzah32/huzzah32.ino") == "huzzah32/huzzah32.ino"
    s = {"files": [{"filename": "firmware/romeo_ble/maxhits.cpp", "line_covered": 9, "line_total": 10,
                    "branch_covered": 3, "branch_total": 4, "function_covered": 1, "function_total": 1},
                   {"filename": "firmware/romeo_ble/maxhits.h", "line_covered": 1, "line_total": 1,
                    "branch_covered": 0, "branch_total": 0, "function_covered": 1, "function_total": 1}],
         "line_covered": 10, "line_total": 11, "branch_covered": 3, "branch_total": 4}
    u = report.unit_figures(s)["romeo_ble/maxhits"]
    assert (u["line_covered"], u["line_total"], u["branch_covered"]) == (10, 11, 3)
    assert "romeo_ble/maxhits" in report.units_table(s)


# ------------------------------------------------------------------ the gcov build
GCOV = shutil.which("gcov") and shutil.which("gcov-tool")

BOARDS = r"""
import json, os, sys
from rtod_emu.board import Board
from rtod_tools.coverage import runtime
n, flush_to = int(sys.argv[1]), sys.argv[2]
boards = [Board("romeo_ble") for _ in range(n)]
for b in boards:
    b.run_until(1_500_000_000)
if flush_to != "-":
    print(json.dumps({"flushed": runtime.flush(flush_to)}))
    boards[0].run_until(3_000_000_000)      # more after the flush: goes to GCOV_PREFIX at exit
s = boards[0].stats()
print(json.dumps({"skipped": s["passes_skipped"], "run": s["passes_run"]}))
"""


def _boards(n: int, prefix: Path, flush_to: str = "-", tree: Path | None = None) -> list[dict]:
    """n romeo_ble boards in one process: on `tree`'s gcov build, or the
    normal build (tree None)."""
    env = dict(os.environ, GCOV_PREFIX=str(prefix), PYTHONDONTWRITEBYTECODE="1")
    if tree is not None:
        env.update(RTOD_COVERAGE="1", RTOD_REPO=str(tree))
    else:
        env.pop("RTOD_COVERAGE", None)
    r = subprocess.run([sys.executable, "-c", BOARDS, str(n), flush_to], env=env, capture_output=True, text=True,
                       timeout=900, cwd=REPO)
    assert r.returncode == 0, r.stderr[-3000:]
    return [json.loads(x) for x in r.stdout.splitlines() if x.startswith("{")]


def _push_count(prefix: Path) -> int:
    """Times MaxHits::push ran, from the counts under a GCOV_PREFIX folder."""
    gcda = [g for g in report.gcda_files(prefix) if g.name == "maxhits.cpp.gcda" and "_romeo_ble.dir" in str(g)]
    assert len(gcda) == 1, gcda
    report.link_notes(prefix)
    r = subprocess.run(["gcov", "--json-format", "--stdout", str(gcda[0])], capture_output=True, text=True,
                       cwd=prefix, check=True)
    for f in json.loads(r.stdout.splitlines()[0])["files"]:
        for fn in f["functions"]:
            if fn["demangled_name"].startswith("MaxHits::push"):
                return fn["execution_count"]
    raise AssertionError("MaxHits::push not in the counts")


@pytest.mark.skipif(not GCOV, reason="gcov / gcov-tool not installed")
def test_coverage_build_counts_every_board_copy_and_flushes_per_prefix(tmp_path, request):
    # the gcov romeo_ble of a small copy of the tree (the root conftest's
    # small_gcov_tree, built once per session and shared with the
    # build-isolation test): the same sources and coverage flags as the
    # checkout's build/coverage, without a second gcov build of the ROMEO
    # core; under `rtod coverage run` (RTOD_COVERAGE=1) the checkout's,
    # which that run has built
    t = REPO if os.environ.get("RTOD_COVERAGE", "") not in ("", "0") else request.getfixturevalue("small_gcov_tree")
    one = _boards(1, tmp_path / "one", tree=t)[0]
    c1 = _push_count(tmp_path / "one")
    assert c1 > 10
    # two private copies in one process: both land in the same .gcda (merged at exit)
    _boards(2, tmp_path / "two", tree=t)
    assert _push_count(tmp_path / "two") == 2 * c1
    # two processes writing the same files add up too
    _boards(1, tmp_path / "two", tree=t)
    assert _push_count(tmp_path / "two") == 3 * c1
    # a flush writes what ran so far under its prefix and zeroes it
    out = _boards(2, tmp_path / "rest", flush_to=str(tmp_path / "first"), tree=t)
    assert out[0]["flushed"] == 2
    assert _push_count(tmp_path / "first") == 2 * c1
    assert 0 < _push_count(tmp_path / "rest") < 2 * c1
    # the counters are no state of the sketch: idle passes are still skipped
    normal = _boards(1, tmp_path / "normal")[0]
    assert one == normal and one["skipped"] > 100 * one["run"]


TINY = "int f(int x) { return x > 2 ? x : 0; }\nint main(void) { int s = 0; for (int i = 0; i < 7; i++) s += f(i); return s == 0; }\n"


@pytest.mark.skipif(not GCOV, reason="gcov / gcov-tool not installed")
@pytest.mark.parametrize("n", [1, 2, 5, 6, 7])
def test_merge_total_adds_every_folder_once(tmp_path, n):
    """Pairwise merging over levels with an odd folder out at some level
    (6 -> 3 -> 2 -> 1 carries an intermediate up): every run counted once."""
    (tmp_path / "t.c").write_text(TINY)
    subprocess.run(["gcc", "--coverage", "-O0", "-o", "t", "t.c"], cwd=tmp_path, check=True)
    data = tmp_path / "data"
    base = {k: v for k, v in os.environ.items() if not k.startswith("GCOV_")}   # a coverage run sets its own
    for i in range(n):
        subprocess.run([str(tmp_path / "t")], env=dict(base, GCOV_PREFIX=str(data / "tests" / f"k{i}")),
                       check=False)
    total = report.merge_total(data, tmp_path / "out" / "total", jobs=2)
    gcda = report.gcda_files(total)
    assert len(gcda) == 1
    r = subprocess.run(["gcov", "--json-format", "--stdout", str(gcda[0])], capture_output=True, text=True,
                       cwd=tmp_path, check=True)
    counts = {fn["name"]: fn["execution_count"] for fl in json.loads(r.stdout.splitlines()[0])["files"]
              for fn in fl["functions"]}
    assert counts == {"f": 7 * n, "main": n}
    assert not (tmp_path / "out" / "total.work").exists()


# ------------------------------------------------------- gcov's branch tags
from rtod_tools.coverage import gcov_tags  # noqa: E402

_TEXT = """        -:    0:Source:s.cpp
        2:    3:  if (x > 0) {
branch  0 taken 1 (fallthrough)
branch  1 taken 1
    #####:    4:    g(x);
call    0 never executed
branch  1 never executed
branch  2 never executed
"""
_JSON = {3: [{"count": 1, "fallthrough": True, "throw": False}, {"count": 1, "fallthrough": False, "throw": False}],
         4: [{"count": 0, "fallthrough": True, "throw": False}, {"count": 0, "fallthrough": False, "throw": True}]}


def test_gcov_tags_fills_in_the_tags_of_branches_that_never_ran():
    assert gcov_tags.needs_tags(_TEXT)
    fixed, added = gcov_tags.add_tags(_TEXT, _JSON, "s.cpp")
    assert added == 2
    assert "branch  1 never executed (fallthrough)\nbranch  2 never executed (throw)\n" in fixed
    assert fixed.replace("executed (fallthrough)", "executed").replace("executed (throw)", "executed") == _TEXT
    assert not gcov_tags.needs_tags(fixed)
    assert gcov_tags.add_tags(fixed, _JSON, "s.cpp") == (fixed, 0)   # idempotent


@pytest.mark.parametrize("bad", [
    {**_JSON, 3: [dict(_JSON[3][0], count=2), _JSON[3][1]]},                 # another count
    {**_JSON, 3: [dict(_JSON[3][0], fallthrough=False), _JSON[3][1]]},       # another tag
    {**_JSON, 4: _JSON[4][:1]},                                               # fewer branches
    {**_JSON, 4: _JSON[4] + [_JSON[4][1]]},                                   # more branches
])
def test_gcov_tags_refuses_when_text_and_json_disagree(bad):
    with pytest.raises(gcov_tags.TagMismatch):
        gcov_tags.add_tags(_TEXT, bad, "s.cpp")


# like the bridge's calls: a local whose address escapes is cleaned up on the
# exception path too, so the call gets an exception edge (a "throw" branch)
SHARED = """void g(const int*);   // defined elsewhere: it may throw
int f(int x) {
  int buf[2] = {x, x};
  if (x > 0) {
    g(buf);
    return 1;
  }
  return 0;
}
"""


def _gcovr_branches(tmp_path, wrapper: bool) -> tuple[int, int]:
    cmd = [sys.executable, "-m", "gcovr", "--root", str(tmp_path), "--filter", str(tmp_path / "shared.cpp"),
           "--exclude-throw-branches", "--json-summary", str(tmp_path / f"s{int(wrapper)}.json")]
    if wrapper:
        cmd += ["--gcov-executable", f"{sys.executable} -m rtod_tools.coverage.gcov_tags"]
    subprocess.run(cmd + [str(tmp_path / "a"), str(tmp_path / "b")], cwd=tmp_path, check=True,
                   capture_output=True)
    f = json.loads((tmp_path / f"s{int(wrapper)}.json").read_text())["files"][0]
    return f["branch_covered"], f["branch_total"]


@pytest.mark.skipif(not GCOV or shutil.which("g++") is None, reason="g++ / gcov not installed")
def test_a_call_one_image_never_ran_adds_no_branch(tmp_path):
    """One source in two images (like bridge.cpp in huzzah32 and huzzah32_auth):
    image b never runs the call. Its exception edge is a throw branch in both,
    so the merged report has the if's 2 branches and the call's fallthrough."""
    pytest.importorskip("gcovr")
    (tmp_path / "shared.cpp").write_text(SHARED)
    (tmp_path / "g.cpp").write_text("void g(const int*) {}\n")
    for img, calls in (("a", "f(1) + f(0)"), ("b", "f(0)")):
        (tmp_path / img).mkdir()
        (tmp_path / f"main_{img}.cpp").write_text(f"int f(int);\nint main() {{ return {calls} > 1; }}\n")
        for src in ("shared.cpp", "g.cpp", f"main_{img}.cpp"):
            subprocess.run(["g++", "--coverage", "-O0", "-c", str(tmp_path / src), "-o",
                            str(tmp_path / img / (src[:-4] + ".o"))], cwd=tmp_path, check=True)
        subprocess.run(["g++", "--coverage", "-o", str(tmp_path / img / "t"), *map(str, (tmp_path / img).glob("*.o"))],
                       check=True)
        base = {k: v for k, v in os.environ.items() if not k.startswith("GCOV_")}
        subprocess.run([str(tmp_path / img / "t")], env=base, check=True)
    assert _gcovr_branches(tmp_path, wrapper=True) == (3, 3)
    # GCC 12's gcov does not tag the edge where the call never ran: without
    # the tags gcovr keeps it as a fourth branch nobody takes
    if gcov_tags.needs_tags(subprocess.run(
            ["gcov", "-b", "-c", "-a", "--stdout", "-o", str(tmp_path / "b"), str(tmp_path / "b" / "shared.gcda")],
            cwd=tmp_path, capture_output=True, text=True).stdout):
        assert _gcovr_branches(tmp_path, wrapper=False) == (3, 4)
