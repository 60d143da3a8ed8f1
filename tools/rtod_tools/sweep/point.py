"""One sweep point on a worker: build the scenario, run one lockstep rig,
measure. Never raises for a point's own failure: the row carries the error,
so a bad point costs its row, not the sweep."""
from __future__ import annotations

import time
import traceback

from .metrics import INT_METRICS, STANDARD, DetectionWatch, metric

# Until the robot's first detection the run goes in chunks this long, the
# detection watch looking between them (within the robot's 1 s of pose
# history); from there on in one call. Where a run is cut does not change it
# (the same events.tsv, tools/tests/test_sweep_warm.py), but every cut costs:
# a summary, and a fast-forward window that ends at the cut (E4 30 s: 0.11 s
# of CPU in 0.1 s chunks, 0.03 s in one call).
CHUNK_S = 0.5


def task_for(spec, point) -> dict:
    """What travels to the worker: plain data only (the scenario's data, not
    its file, so workers need the rig installed but not the spec's folder;
    paths inside the scenario, e.g. links.udp.delay_csv, must be visible to
    them)."""
    return {"point_id": point.point_id, "base": spec.base, "source": spec.source, "overrides": point.overrides,
            "seed": point.seed, "values": point.values, "metrics": list(spec.metrics)}


def empty_row(task: dict) -> dict:
    row = {"point_id": task["point_id"], **task["values"], "seed": task["seed"]}
    for m in (*STANDARD, *task["metrics"]):
        row[m] = None
    row["error"] = None
    return row


def run_point(task: dict, base_scenario=None) -> dict:
    """`base_scenario`: Scenario.from_dict(task's base, source) built before
    (a sweep's template builds it once for all its runs)."""
    row = empty_row(task)
    t0 = time.perf_counter()
    try:
        from rtod_tools.cosim import LockstepRig
        from rtod_emu.scenario import Scenario

        base = base_scenario or Scenario.from_dict(task["base"], task["source"])
        scn = base.with_overrides(**task["overrides"], seed=task["seed"])
        # a task may ask for the run's event trace (task["events_tsv"]: where
        # it goes); a sweep's runs keep none
        events_tsv = task.get("events_tsv")
        rig = LockstepRig(scn, trace=bool(events_tsv))
        watch = DetectionWatch(rig, scn)
        end = scn.duration_s
        t = 0.0
        r0, c0 = time.perf_counter(), time.process_time()
        while t < end:
            t = end if watch.done else min(end, t + CHUNK_S)
            rig.run(duration_s=t)
            watch.poll()
        s = rig.run(duration_s=end)          # already there: returns the summary
        # the simulation alone (not the rig's building): what a run cannot
        # save; the journal keeps it, the results table does not (bench_sweep)
        row["run_s"], row["run_cpu_s"] = time.perf_counter() - r0, time.process_time() - c0
        for k in ("collisions", "turns", "output_spikes", "tof_messages", "sim_time_s"):
            row[k] = s[k]
        row["first_detection_cm"] = watch.cm
        for m in task["metrics"]:
            v = metric(m, rig, s, scn)
            row[m] = int(v) if (m in INT_METRICS and v is not None) else v
        if events_tsv:
            rig.trace.write_tsv(events_tsv)
    except Exception as e:  # noqa: BLE001 - a failed point is a row with its error
        # a scenario's own complaint names its key; anything else says where it broke
        tb = traceback.extract_tb(e.__traceback__)
        where = "" if isinstance(e, ValueError) or not tb else f" ({tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno})"
        row["error"] = f"{type(e).__name__}: {e}{where}"
    row["wall_time_s"] = round(time.perf_counter() - t0, 4)
    return row
