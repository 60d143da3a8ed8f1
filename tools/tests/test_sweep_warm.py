"""Sweep runs forked from a worker's warmed template (rtod_tools/sweep/warm.py)
give exactly what a rig built from scratch gives: the same events.tsv, byte
for byte, and the same row; after other runs of the template as well (the
"reset" between runs is the fork); a run whose process dies is its row's
error and the template goes on. And how a sweep cuts its runs into tasks."""
from __future__ import annotations

import os
import signal

import pytest

from rtod_tools.sweep import load_spec
from rtod_tools.sweep.point import run_point, task_for
from rtod_tools.sweep.runner import batch_size
from rtod_tools.sweep.warm import Template, fork_run

# e3_appear at three distances (the middle one at the threshold's edge) x 2
# seeds, with the link lossy so that the seed matters
SPEC = """
scenario = "e3_appear"
duration_s = 1.6
seeds = [1, 2]
metrics = ["reaction_ms", "output_isi_ms_median", "pings", "udp_lost"]
[overrides]
"links.udp.loss" = 0.1
[grid]
"sensor.profile.1.1" = [15.0, 30.0, 45.0]
"""
TIMING = ("wall_time_s", "run_s", "run_cpu_s", "fork_s", "proc_cpu_s", "pooled_modules", "minflt", "t_run", "run_pid",
          "template_pid")


def untimed(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in TIMING}


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    p = tmp_path_factory.mktemp("warm") / "spec.toml"
    p.write_text(SPEC)
    return load_spec(p)


def test_a_forked_run_is_the_run_on_a_fresh_rig_before_and_after_other_runs(spec, tmp_path):
    pts = spec.points()
    target = pts[2]                                       # 30 cm, seed 1
    assert (target.values, target.seed) == ({"sensor.profile.1.1": 30.0}, 1)

    def task(p, name=None):
        t = task_for(spec, p)
        if name:
            t["events_tsv"] = str(tmp_path / name)
        return t

    fresh = run_point(task(target, "fresh.tsv"))          # a rig and its modules built here, from scratch
    assert fresh["error"] is None and fresh["output_spikes"] > 0 and fresh["udp_lost"] > 0
    tpl = Template(spec.base, spec.source)
    try:
        assert tpl.info["error"] is None
        assert tpl.info["preloaded"] == {"romeo_ble": 1, "huzzah32": 1}    # what one E3 rig loads
        first = tpl.run(task(target, "first.tsv"))
        others = [tpl.run(task(p)) for p in pts if p is not target]    # other distances and seeds between
        again = tpl.run(task(target, "again.tsv"))
    finally:
        tpl.close()
    # every run took the template's pristine firmware copies (none loaded its own)
    assert [r["pooled_modules"] for r in (first, *others, again)] == [2] * 7
    assert all(r["error"] is None for r in others)
    fresh_tsv = (tmp_path / "fresh.tsv").read_bytes()
    assert fresh_tsv.count(b"\n") > 50 and b"HOST_INJECT" in fresh_tsv     # a run, with spikes
    assert (tmp_path / "first.tsv").read_bytes() == fresh_tsv
    assert (tmp_path / "again.tsv").read_bytes() == fresh_tsv
    assert untimed(first) == untimed(fresh) == untimed(again)
    # and the runs between differ from it (a run is its own point, not a replay of the last)
    assert all(untimed(r) != untimed(fresh) for r in others)


def test_runs_after_others_in_one_run_process_are_the_runs_on_fresh_rigs(spec, tmp_path):
    # a run process serving 7 runs (its template preloaded 7 sets): the target
    # first, the other points, the target again, all in the same process
    pts = spec.points()
    target = pts[2]
    first = {**task_for(spec, target), "events_tsv": str(tmp_path / "first.tsv")}
    again = {**task_for(spec, target), "events_tsv": str(tmp_path / "again.tsv")}
    fresh = run_point({**task_for(spec, target), "events_tsv": str(tmp_path / "fresh.tsv")})
    tpl = Template(spec.base, spec.source, runs_per_child=7)
    try:
        assert tpl.info["error"] is None and tpl.info["runs_per_child"] == 7
        assert tpl.info["preloaded"] == {"romeo_ble": 1, "huzzah32": 1}    # per run
        rows = tpl.run_many([first, *[task_for(spec, p) for p in pts if p is not target], again])
        more = tpl.run_many([task_for(spec, pts[0])])       # an eighth run: a new process, from the template
        # the spent run process (not waited for before its last row went
        # back) is reaped and counted: the template's CPU has every run's
        cpu = tpl.cpu_s()
    finally:
        tpl.close()
    assert [r["error"] for r in rows + more] == [None] * 8
    # one process: the fork's cost on its first run only; every run took pristine copies
    assert [r["fork_s"] > 0 for r in rows] == [True] + [False] * 6 and more[0]["fork_s"] > 0
    assert [r["pooled_modules"] for r in rows + more] == [2] * 8
    assert cpu > sum(r["proc_cpu_s"] for r in rows + more) + tpl.info["startup_cpu_s"]
    assert len({r["run_pid"] for r in rows}) == 1 and more[0]["run_pid"] != rows[0]["run_pid"]
    fresh_tsv = (tmp_path / "fresh.tsv").read_bytes()
    assert (tmp_path / "first.tsv").read_bytes() == fresh_tsv
    assert (tmp_path / "again.tsv").read_bytes() == fresh_tsv
    assert untimed(rows[0]) == untimed(fresh) == untimed(rows[-1])
    assert untimed(more[0]) == untimed(run_point(task_for(spec, pts[0])))


def test_a_run_in_chunks_is_the_run_in_one_call(spec, tmp_path):
    # a sweep run goes in chunks until the first detection (point.CHUNK_S);
    # where it is cut does not change it: the events.tsv of one rig.run()
    from rtod_emu.scenario import Scenario
    from rtod_tools.cosim import LockstepRig

    task = {**task_for(spec, spec.points()[3]), "events_tsv": str(tmp_path / "chunked.tsv")}
    row = run_point(task)
    scn = Scenario.from_dict(spec.base, spec.source).with_overrides(**task["overrides"], seed=task["seed"])
    rig = LockstepRig(scn, trace=True)
    s = rig.run()
    rig.trace.write_tsv(tmp_path / "whole.tsv")
    assert (tmp_path / "chunked.tsv").read_bytes() == (tmp_path / "whole.tsv").read_bytes()
    assert row["output_spikes"] == s["output_spikes"] > 0 and row["first_detection_cm"] is not None


def test_a_failed_run_ends_its_run_process_and_the_next_run_gets_a_new_one(spec):
    bad = {**task_for(spec, spec.points()[0]), "overrides": {"links.udp.loss": 1.5}}
    tpl = Template(spec.base, spec.source, runs_per_child=4)
    try:
        rows = tpl.run_many([task_for(spec, spec.points()[1]), bad, task_for(spec, spec.points()[1])])
    finally:
        tpl.close()
    assert rows[0]["error"] is None and "loss" in rows[1]["error"] and rows[2]["error"] is None
    assert rows[1]["fork_s"] == 0.0 and rows[2]["fork_s"] > 0     # the third run: a new process
    assert untimed(rows[2]) == untimed(rows[0])


def test_a_run_whose_process_dies_is_a_row_with_the_signal(spec):
    task = task_for(spec, spec.points()[0])

    def killed(_task):                                    # as by the OOM killer
        os.kill(os.getpid(), signal.SIGKILL)

    row = fork_run(task, point_fn=killed)
    assert row["error"] == "RunDied: the run's process ended without a result (killed by SIGKILL)"
    assert row["output_spikes"] is None and row["point_id"] == task["point_id"]
    ok = fork_run(task)                                   # this process goes on forking runs
    assert ok["error"] is None and ok["output_spikes"] > 0


def test_a_template_whose_scenario_does_not_build_leaves_each_run_its_own_error(spec):
    bad = {**spec.base, "links": {**spec.base["links"], "udp": {**spec.base["links"]["udp"], "loss": 1.5}}}
    tpl = Template(bad, spec.source)
    try:
        assert tpl.info["preloaded"] == {} and "loss" in tpl.info["error"]
        row = tpl.run({**task_for(spec, spec.points()[0]), "base": bad})
    finally:
        tpl.close()
    assert "loss" in row["error"] and row["output_spikes"] is None


@pytest.mark.parametrize("runs, duration, workers, batch", [
    (38, 3.0, 2, 5),        # e3_distance: short runs share tasks, 8 tasks for 2 workers
    (38, 3.0, 1, 10),       # one worker: up to 30 simulated s per task
    (16, 30.0, 2, 1),       # E4 runs are a task each
    (3, 0.5, 2, 1),         # fewer runs than workers x 4
    (1000, 0.1, 2, 125),     # 8 tasks, not 300 runs each
])
def test_runs_per_task(runs, duration, workers, batch):
    assert batch_size(runs, duration, workers) == batch
