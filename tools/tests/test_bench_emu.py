"""tools/bench/bench_emu.py as `make bench` runs it, reduced to one short
scenario: it runs, its figures hang together and its goal lines say what
they measured (a benchmark nobody runs breaks unseen)."""
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "tools" / "bench" / "bench_emu.py"


def _bench(*args):
    return subprocess.run([sys.executable, str(BENCH), "--quick", "--scenario", "e1_threshold", *args],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)


def test_bench_emu_json_figures_hang_together():
    r = _bench("--json")
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout)
    (row,) = out["rows"]
    assert row["scenario"] == "e1_threshold" and row["same_outcome"]
    on, off = row["on"], row["off"]
    assert on["sim_s"] == off["sim_s"] == 4.0
    assert on["x_cpu"] == on["sim_s"] / on["cpu_s"]
    # fast-forward skips loop() passes; without it every pass runs
    assert on["passes_skipped"] > 0 and off["passes_skipped"] == 0
    assert off["quanta_stepped"] == 2000 and on["quanta_stepped"] < off["quanta_stepped"]
    prof = out["profile"]["on"]
    # the parts are all wall-clock timers: they add up to the profiled run's wall time
    assert abs(sum(prof["parts_s"].values()) - prof["wall_s"]) < 1e-6 + 0.02 * prof["wall_s"]


def test_bench_emu_table_says_which_goal_it_checked():
    r = _bench()
    assert r.returncode == 0, r.stderr[-2000:]
    # one scenario without e4_arena: no E4 verdict, the every-scenario one names its figure
    assert "e4_arena >=" not in r.stdout
    line = next(x for x in r.stdout.splitlines() if "goal: every scenario run >= 400x" in x)
    assert line.endswith("met") or "MISSED: e1_threshold " in line
    assert "wall ms per simulated second" in r.stdout
