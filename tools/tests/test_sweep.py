"""`rtod sweep` on this machine (2 local workers, no Dask) and on a real
Dask LocalCluster: results (the same rows whichever executor and however
many workers), resume, progress, a failing point, a worker that dies, plots;
and the spec's errors, before anything runs."""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

pytest.importorskip("distributed")
pq = pytest.importorskip("pyarrow.parquet")

from rtod_tools.cli import main  # noqa: E402
from rtod_tools.sweep import load_spec  # noqa: E402
from rtod_tools.sweep.runner import run_sweep  # noqa: E402
from rtod_tools.sweep.spec import SpecError, overrides_for  # noqa: E402

COLUMNS = ["point_id", "sensor.profile.1.1", "links.udp.loss", "seed", "collisions", "turns", "output_spikes",
           "tof_messages", "first_detection_cm", "sim_time_s", "wall_time_s", "reaction_ms", "error", "retries"]

# 4 distances x 2 losses = 8 points x 2 seeds; -5 cm is a distance the
# scenario rejects: those 2 x 2 runs fail, the rest complete
SPEC = """
scenario = "e3_appear"
duration_s = 1.6
seeds = [1, 2]
metrics = ["reaction_ms"]
[grid]
"sensor.profile.1.1" = [15.0, 30.0, 45.0, -5.0]
"links.udp.loss" = [0.0, 0.2]
[[plot]]
metric = "output_spikes"
x = "sensor.profile.1.1"
y = "links.udp.loss"
"""


def write(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def rows_of(out: Path) -> list[dict]:
    return pq.read_table(out / "results.parquet").to_pylist()


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    spec = write(d, SPEC)
    res = run_sweep(load_spec(spec), d / "out", workers=2, progress=False)
    return spec, d / "out", res


def test_sweep_on_a_local_cluster_one_row_per_run(swept):
    spec, out, res = swept
    assert (res.points, res.seeds, res.runs_total, res.runs_run, res.workers) == (8, 2, 16, 16, 2)
    assert (res.executor, res.scheduler, res.batch, res.worker_deaths) == ("local", "", 1, 0)
    assert 0 < res.runs_wall_s < res.wall_s and res.startup_s > 0
    assert len(res.worker_cpu_s) == 2 and all(c > 0 for c in res.worker_cpu_s)    # both workers ran runs
    t = pq.read_table(out / "results.parquet")
    assert t.column_names == COLUMNS
    rows = t.to_pylist()
    assert len(rows) == 16 and len({r["point_id"] for r in rows}) == 16
    good = [r for r in rows if r["sensor.profile.1.1"] != -5.0]
    assert all(r["error"] is None and r["sim_time_s"] == pytest.approx(1.6) for r in good)
    by = {(r["sensor.profile.1.1"], r["links.udp.loss"], r["seed"]): r for r in good}
    for loss in (0.0, 0.2):
        for seed in (1, 2):
            near, mid, far = (by[(d, loss, seed)] for d in (15.0, 30.0, 45.0))
            assert near["output_spikes"] > mid["output_spikes"] > 0 == far["output_spikes"]
            # detected at the distance the object was put at (ground truth from the profile)
            assert near["first_detection_cm"] == 15.0 and mid["first_detection_cm"] == 30.0
            assert far["first_detection_cm"] is None and far["reaction_ms"] is None
            assert 0 < near["reaction_ms"] < mid["reaction_ms"] < 600
            assert near["turns"] == 1 and near["collisions"] == 0 and near["tof_messages"] > 0
    assert res.sim_s == pytest.approx(12 * 1.6)


TIMING = ("wall_time_s",)


def untimed(rows: list[dict]) -> list[dict]:
    return sorted(({k: v for k, v in r.items() if k not in TIMING} for r in rows), key=lambda r: r["point_id"])


def test_the_rows_are_the_same_whichever_executor_and_however_many_workers(swept, tmp_path):
    spec, out, _ = swept
    local2 = untimed(rows_of(out))
    one = run_sweep(load_spec(spec), tmp_path / "local1", workers=1, progress=False)
    dask2 = run_sweep(load_spec(spec), tmp_path / "dask2", workers=2, progress=False, executor="dask")
    assert (one.executor, one.workers, dask2.executor, dask2.workers) == ("local", 1, "dask", 2)
    assert dask2.scheduler.startswith("tcp://127.0.0.1:") and dask2.batch == 2        # 8 Dask tasks of 2 runs
    assert untimed(rows_of(tmp_path / "local1")) == local2 == untimed(rows_of(tmp_path / "dask2"))
    assert sum(1 for r in local2 if r["error"] is None and r["output_spikes"] > 0) == 8


def test_progress_on_a_terminal_counts_every_run(tmp_path, monkeypatch):
    import io

    class Tty(io.StringIO):
        def isatty(self):
            return True

    err = Tty()
    monkeypatch.setattr(sys, "stderr", err)
    spec = write(tmp_path, SPEC.replace("duration_s = 1.6", "duration_s = 0.3"))
    res = run_sweep(load_spec(spec), tmp_path / "out", workers=2, progress=True)
    shown = err.getvalue().split("\r")
    assert shown[1].startswith("sweep spec [") and " 0/16 runs, 0 failed, 0 retried" in shown[1]
    assert [f" {i}/16 runs" in line for i, line in enumerate(shown[1:])] == [True] * 17     # every run, in order
    assert shown[-1].startswith("sweep spec [" + "#" * 30 + "] 16/16 runs, 4 failed, 0 retried, ETA 0:00")
    assert shown[-1].endswith("\n") and res.failed == 4


def test_a_point_that_raises_is_a_row_with_its_error(swept):
    _, out, res = swept
    bad = [r for r in rows_of(out) if r["sensor.profile.1.1"] == -5.0]
    assert len(bad) == 4 and res.failed == 4
    for r in bad:
        assert "sensor.profile[1] distance (cm) must be >= 0" in r["error"]
        assert r["output_spikes"] is None and r["retries"] == 0


def test_rerun_does_no_work_and_resumes_an_interrupted_sweep(swept, tmp_path):
    spec, out, _ = swept
    before = rows_of(out)
    again = run_sweep(load_spec(spec), out, workers=2, progress=False)
    assert (again.runs_run, again.runs_skipped, again.workers) == (0, 16, 0)      # no cluster even
    assert rows_of(out) == before
    # an interrupted sweep: the journal has only some runs; the rest run now
    part = tmp_path / "part"
    part.mkdir()
    lines = (out / "journal.jsonl").read_text().splitlines()
    (part / "journal.jsonl").write_text("\n".join(lines[:11]) + "\n" + lines[11][:20])   # + a torn line
    res = run_sweep(load_spec(spec), part, workers=1, progress=False)
    assert (res.runs_run, res.runs_skipped) == (5, 11)
    strip = lambda rows: sorted((r["point_id"], r["output_spikes"], r["error"]) for r in rows)  # noqa: E731
    assert strip(rows_of(part)) == strip(before)
    # --retry-failed runs the failed rows again, nothing else
    res = run_sweep(load_spec(spec), part, workers=1, progress=False, retry_failed=True)
    assert (res.runs_run, res.failed_this_run) == (4, 4)


def test_plots_heatmap_and_curve(swept):
    _, out, _ = swept
    assert main(["sweep", "plot", str(out), "--json"]) == 0          # the spec's [[plot]]: a heatmap
    assert main(["sweep", "plot", str(out), "--metric", "reaction_ms", "--x", "sensor.profile.1.1"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert len(s["plots"]) == 2
    md = (out / "summary.md").read_text()
    for name in s["plots"]:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"]({name})" in md
    assert "Failed points" in md and "sensor.profile[1]" in md


def crash_once_then_always(task):
    """A worker that dies: under the 15 cm / loss 0 / seed 1 run once (then
    that run works), under every 45 cm / loss 0 / seed 2 attempt."""
    from rtod_tools.sweep.point import run_point

    v = task["values"]
    marker = Path(os.environ["RTOD_TEST_CRASH_DIR"]) / task["point_id"]
    if v["sensor.profile.1.1"] == 15.0 and v["links.udp.loss"] == 0.0 and task["seed"] == 1:
        if not marker.exists():
            marker.touch()
            os._exit(3)
    if v["sensor.profile.1.1"] == 45.0 and v["links.udp.loss"] == 0.0 and task["seed"] == 2:
        os._exit(3)
    return run_point(task)


@pytest.mark.parametrize("executor", ["local", "dask"])
def test_a_worker_that_dies_mid_point_is_retried_and_counted(tmp_path, monkeypatch, executor):
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])     # the workers cannot import this file
    monkeypatch.setenv("RTOD_TEST_CRASH_DIR", str(tmp_path))         # workers inherit it
    spec = write(tmp_path, SPEC.replace('seeds = [1, 2]', 'seeds = [1, 2]\nretries = 1')
                 .replace("-5.0]", "]").replace("duration_s = 1.6", "duration_s = 0.5"))
    try:
        # a task per run (batch=1): the retry counts are per run; in a batched
        # sweep a task's runs share its count (runner.py). Locally the point
        # function runs in the worker's template process: it is what dies
        res = run_sweep(load_spec(spec), tmp_path / "out", workers=2, progress=False,
                        point_fn=crash_once_then_always, batch=1, executor=executor)
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    rows = {(r["sensor.profile.1.1"], r["links.udp.loss"], r["seed"]): r for r in rows_of(tmp_path / "out")}
    assert len(rows) == 12
    once, always = rows[(15.0, 0.0, 1)], rows[(45.0, 0.0, 2)]
    assert once["error"] is None and once["retries"] == 1 and once["sim_time_s"] == pytest.approx(0.5)
    assert always["error"].startswith("KilledWorker") and always["retries"] == 2
    bad = {k: r["error"] for k, r in rows.items() if k != (45.0, 0.0, 2) and r["error"] is not None}
    assert not bad, bad
    # a run that was next in line on a dying worker is rescheduled (and counted) too
    assert res.failed == 1 and res.retried >= 2 and res.reschedules == sum(r["retries"] for r in rows.values())
    assert all(r["retries"] <= 1 for k, r in rows.items() if k != (45.0, 0.0, 2))
    if executor == "local":          # three worker processes died, each was replaced
        assert res.worker_deaths == 3 and "died 2 times" in always["error"] and "exit status 3" in always["error"]


def slow_first_point(task):
    """One run that takes 2 s of wall clock, the others none: which worker
    process ran each (locally a point function runs in the worker)."""
    import time

    from rtod_tools.sweep.point import empty_row

    if task["values"]["sensor.profile.1.1"] == 15.0 and task["values"]["links.udp.loss"] == 0.0 and task["seed"] == 1:
        time.sleep(2.0)
    row = empty_row(task)
    row["turns"] = os.getpid()
    return row


def test_local_runs_go_to_whichever_worker_is_free(tmp_path):
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    spec = write(tmp_path, SPEC.replace("-5.0]", "]"))
    try:
        run_sweep(load_spec(spec), tmp_path / "out", workers=2, progress=False, point_fn=slow_first_point)
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    by_worker: dict = {}
    for r in rows_of(tmp_path / "out"):
        by_worker.setdefault(r["turns"], []).append(r)
    assert len(by_worker) == 2
    slow, fast = sorted(by_worker.values(), key=len)
    # the slow run's worker ran it and at most the one run it held next; the
    # other worker ran the other 10 or 11 of the 12 meanwhile
    assert len(slow) <= 2 and any(r["sensor.profile.1.1"] == 15.0 and r["seed"] == 1 and
                                  r["links.udp.loss"] == 0.0 for r in slow)
    assert len(fast) >= 10


def test_the_dispatch_model_gives_every_worker_a_run_before_a_second_and_keeps_the_last_runs_free():
    from rtod_tools.sweep.local import model_makespan

    # longest first: the 3 s run on one worker, the three 1 s runs on the
    # other (holding the second 1 s run behind the 3 s one would end at 4 s)
    assert model_makespan([3.0, 1.0, 1.0, 1.0], 2) == (3.0, [3.0, 3.0])
    # the long run last: it starts when the first worker is free (at 1 s), not
    # behind a run held on a busy worker
    assert model_makespan([1.0, 1.0, 1.0, 3.0], 2) == (4.0, [2.0, 4.0])
    # one worker: the runs and the gaps between them, one after the other
    assert model_makespan([1.0, 2.0, 0.5], 1, gap_s=0.25) == (4.0, [3.5])
    # a held run starts a gap after the one before it, on its worker
    assert model_makespan([2.0, 2.0, 2.0, 2.0, 2.0], 2, gap_s=0.5) == (7.0, [6.0, 4.0])


def test_local_runs_are_handed_out_longest_first(tmp_path):
    from rtod_tools.sweep.local import longest_first

    spec = write(tmp_path, 'scenario = "e3_appear"\nseeds = [1]\n[grid]\n"duration_s" = [0.2, 0.6, 0.4]\n')
    tasks = [{"base": {"duration_s": 1.0}, "overrides": {"duration_s": d}, "n": i} for i, d in enumerate((0.2, 0.6, 0.4))]
    assert [t["n"] for t in longest_first(tasks)] == [1, 2, 0]
    assert [t["n"] for t in longest_first([{"base": {"duration_s": 1.0}, "overrides": {}, "n": i} for i in range(3)])] \
        == [0, 1, 2]                                                   # equal: the spec's order
    res = run_sweep(load_spec(spec), tmp_path / "out", workers=1, progress=False)
    assert res.failed == 0 and res.runs_run == 3
    done = [json.loads(line) for line in (tmp_path / "out" / "journal.jsonl").read_text().splitlines()]
    assert [r["sim_time_s"] for r in done] == pytest.approx([0.6, 0.4, 0.2])    # one worker: in the order handed out


def test_bench_sweep_timeline_and_model_of_a_local_sweep(tmp_path):
    """bench_sweep.py's figures from a real local sweep's rows: the runs per
    worker, the run processes forked in the runs phase, the per-run costs
    the schedule model takes."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
    try:
        import bench_sweep
    finally:
        sys.path.pop(0)
    spec = load_spec(write(tmp_path, SPEC.replace("-5.0]", "]").replace("duration_s = 1.6", "duration_s = 0.3")))
    one, two = bench_sweep.cluster(spec, 1), bench_sweep.cluster(spec, 2)
    assert one["rows"] == two["rows"]
    t1, t2 = one["timeline"], two["timeline"]
    assert t1["runs_per_worker"] == [12] and sum(t2["runs_per_worker"]) == 12 and len(t2["runs_per_worker"]) == 2
    # a run process serves its worker's share and a quarter more (12 on 1
    # worker: warm.RUNS_PER_CHILD; 8 on 2, whose shares are 6), so the run
    # process each worker warmed in the start-up serves all its runs (unless
    # the load gives one worker more than 8 of the 12: then it forks again)
    assert (one["runs_per_child"], two["runs_per_child"]) == (12, 8)
    assert t1["forks"] == 0 and t2["forks"] == sum(-(-k // 8) - 1 for k in t2["runs_per_worker"])
    assert sorted(t1["order"]) == sorted(t2["order"]) == sorted(t1["cost_s"]) and len(set(t1["order"])) == 12
    assert all(c > 0 for c in t1["cost_s"].values()) and t1["faults_first"] > 0 and t2["faults_later"] >= 0
    assert 0 <= t2["start_s"] < two["wall_s"] and 0 <= t2["tail_s"] <= two["wall_s"] and t1["tail_s"] == 0.0
    m = bench_sweep.schedule_model(one, two)
    assert m["one_s"] == pytest.approx(m["sum_s"]) == pytest.approx(sum(t1["cost_s"].values()) + 12 * t1["gap_s"])
    assert m["ideal_s"] <= m["dispatch_s"] < m["one_s"] and 1.0 < m["dispatch_x"] <= m["ideal_x"] <= 2.0 + 1e-9
    assert m["longest_s"] == pytest.approx(max(t1["cost_s"].values()) + t1["gap_s"]) and m["ideal_s"] >= m["longest_s"]
    assert "2 workers ideally" in bench_sweep.model_line({"model": m, "rows": [one, two]})


def test_local_workers_that_die_before_any_run_fail_the_runs_not_hang(tmp_path, monkeypatch):
    import types

    # a point function from a module only this process has (pickled by
    # reference): every worker process dies loading it, before any run
    mod = types.ModuleType("rtod_test_only_in_this_process")
    exec("from rtod_tools.sweep.point import run_point as point", mod.__dict__)
    monkeypatch.setitem(sys.modules, mod.__name__, mod)
    exec("def point(task):\n    return run_point(task)\n", mod.__dict__)
    mod.point.__module__ = mod.__name__
    spec = write(tmp_path, SPEC.replace("-5.0]", "]").replace("duration_s = 1.6", "duration_s = 0.3"))
    res = run_sweep(load_spec(spec), tmp_path / "out", workers=2, progress=False, point_fn=mod.point)
    rows = rows_of(tmp_path / "out")
    assert len(rows) == 12 and res.failed == 12 and res.worker_deaths >= 3     # 3 in a row, and those started
    assert all(r["error"].startswith("TemplateError: the sweep's worker processes die before any run (exit status 1)")
               for r in rows), rows[0]["error"]


@pytest.mark.parametrize("text, words", [
    ("seeds = [1]\n[grid]\n\"links.udp.los\" = [0.1]", "unknown scenario key 'links.udp.los' (known under links.udp:"),
    ("seeds = [1]\n[grid]\n\"links.udp.loss\" = [\"high\"]", "'links.udp.loss' must be a number"),
    ("seeds = [1]\n[grid]\n\"links.udp\" = [1]", "'links.udp' is a table"),
    ("seeds = [1]\n[grid]\n\"links.udp.loss\" = []", "'links.udp.loss' is empty"),
    ("seeds = [1]\n[grid]\n\"links.udp.loss\" = 0.1", "'links.udp.loss' must be a list"),
    ("seeds = [1]\n[grid]\n", "[grid] is empty"),
    ("seeds = []\n[grid]\n\"links.udp.loss\" = [0.1]", "seeds must be a non-empty list"),
    ("seeds = [1, 1]\n[grid]\n\"links.udp.loss\" = [0.1]", "seeds repeat"),
    ("seeds = [1]\nmetrics = [\"speed\"]\n[grid]\n\"links.udp.loss\" = [0.1]", "unknown metric 'speed'"),
    ("seeds = [1]\nbogus = 1\n[grid]\n\"links.udp.loss\" = [0.1]", "unknown key 'bogus'"),
    ("seeds = [1]\n[grid]\n\"sensor.profile.9.1\" = [20.0]", "'sensor.profile.9.1': sensor.profile is a list of 5"),
    ("seeds = [1]\n[random]\ncount = 3\n\"sensor.noise_std_us\" = { gauss = [1, 2] }", "[random] 'sensor.noise_std_us'"),
    ("seeds = [1]\n[random]\ncount = 0\n\"sensor.noise_std_us\" = { uniform = [1, 2] }", "count must be an integer >= 1"),
    ("seeds = [1]\n[overrides]\n\"robot.speed\" = 1\n[grid]\n\"links.udp.loss\" = [0.1]", "[overrides]: unknown scenario key"),
    ("seeds = [1]\n[grid]\n\"links.udp.loss\" = [0.1]\n[[plot]]\nmetric = \"turns\"\nx = \"seed\"", "x must be a swept key"),
])
def test_bad_specs_name_the_key_before_anything_runs(tmp_path, text, words):
    p = write(tmp_path, f'scenario = "e3_appear"\n{text}\n')
    with pytest.raises(SpecError) as e:
        load_spec(p)
    assert words in str(e.value)


def test_bad_spec_files_and_scenarios(tmp_path, capsys):
    with pytest.raises(SpecError, match="not found"):
        load_spec(tmp_path / "none.toml")
    with pytest.raises(SpecError, match="not a valid TOML"):
        load_spec(write(tmp_path, "scenario = [", "b.toml"))
    with pytest.raises(SpecError, match="scenario: scenario 'nope' not found"):
        load_spec(write(tmp_path, 'scenario = "nope"\nseeds = [1]\n[grid]\n"seed" = [1]', "c.toml"))
    # the CLI: exit 2 and the message, nothing started
    bad = write(tmp_path, 'scenario = "e3_appear"\nseeds = [1]\n[grid]\n"links.udp.los" = [0.1]', "d.toml")
    assert main(["sweep", str(bad), "--out", str(tmp_path / "o"), "--json"]) == 2
    assert "links.udp.los" in capsys.readouterr().err
    assert main(["sweep", str(bad)]) == 2 and "--out DIR is required" in capsys.readouterr().err
    assert main(["sweep", "plot", str(tmp_path / "nothing")]) == 2
    assert "no results.parquet" in capsys.readouterr().err


def test_points_dotted_keys_through_lists_and_random_samples(tmp_path):
    spec = load_spec(write(tmp_path, 'scenario = "e4_arena"\nseeds = [3, 4]\n[grid]\n"arena.boxes.1.cx" = [0.8, 1.0]\n'
                                     '"robot.max_wheel_speed_mps" = [0.1, 0.2]\n[random]\ncount = 3\nseed = 5\n'
                                     '"sensor.noise_std_us" = { uniform = [0.0, 40.0] }\n'))
    pts = spec.points()
    assert len(pts) == 2 * 2 * 3 * 2 and len({p.point_id for p in pts}) == len(pts)
    assert [p.point_id for p in spec.points()] == [p.point_id for p in pts]      # stable ids
    assert len({p.values["sensor.noise_std_us"] for p in pts}) == 3
    over = pts[0].overrides
    boxes = over["arena"]["boxes"]
    assert boxes[1]["cx"] == 0.8 and boxes[0] == spec.base["arena"]["boxes"][0]   # the whole list, one element set
    assert over["robot"] == {"max_wheel_speed_mps": 0.1}
    assert overrides_for(spec.base, {"sensor.profile": []}) == {"sensor": {"profile": []}}


def _free_tcp_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_against_a_scheduler_and_worker_started_by_hand(tmp_path, capsys):
    """`dask scheduler` + `dask worker` on loopback, as a user would start
    them on a cluster, and `rtod sweep --scheduler tcp://127.0.0.1:PORT`."""
    import subprocess

    port = _free_tcp_port()
    addr = f"tcp://127.0.0.1:{port}"
    logs = [(tmp_path / f"{n}.log").open("w") for n in ("scheduler", "worker")]
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], stdout=logs[0], stderr=subprocess.STDOUT)]
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", addr, "--nworkers", "1",
                                       "--nthreads", "1", "--no-dashboard", "--local-directory", str(tmp_path / "w")],
                                      stdout=logs[1], stderr=subprocess.STDOUT))
        spec = write(tmp_path, SPEC.replace("-5.0]", "]").replace("duration_s = 1.6", "duration_s = 0.5"))
        # bounded without a clock: 15 s to reach the scheduler, 60 s for a worker (runner.py)
        rc = main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--scheduler", addr, "--json"])
        res = json.loads(capsys.readouterr().out)
        assert rc == 0
        assert res["scheduler"] == addr and res["workers"] == 1 and res["runs_run"] == 12 and res["failed"] == 0
        assert len(rows_of(tmp_path / "out")) == 12
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)
        for f in logs:
            f.close()


def test_unreachable_scheduler_is_a_clear_error_not_a_hang(tmp_path):
    from rtod_tools.sweep.runner import SweepError

    port = _free_tcp_port()                     # nothing listens there
    with pytest.raises(SweepError, match=f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port} within 2 s"):
        run_sweep(load_spec(write(tmp_path, SPEC)), tmp_path / "o", scheduler=f"tcp://127.0.0.1:{port}",
                  connect_timeout_s=2)
