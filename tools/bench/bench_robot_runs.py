#!/usr/bin/env python3
"""How the lockstep scheduler cuts each shipped scenario into moves: the
scheduler's moves (LockstepRig._advance), the robot runs among them (one
Robot.run_quanta call each), the quanta Python stepped itself, the quanta
stepped inside the kernel, and why each robot run ended. Counts, no timing:
the figures are deterministic, the same on any machine and at any load.

    python3 tools/bench/bench_robot_runs.py [--scenario NAME ...] [--duration S] [--json]

Why a run ended (what the run's kernel call stopped at):
  scenario end             the run reached the end of the scenario
  host command             ... the host's next scheduled command (it sends one of its own)
  host plan horizon        ... the end of the host's sends planned ahead (heartbeats, predicted
                           spikes) or an arrival at the host it does not follow
  host diverges            the kernel stopped following the host (HostBeats.diverge_tick: a receipt
                           or a send it does not follow) and the robot a network latency later
  robot datagram TYPE      a quantum in which the robot sent a datagram the kernel's up leg does not
                           carry or go on past (its type)
  sink bytes               console or UART-sink bytes left the robot

It counts by wrapping the rig's methods, so it measures any checkout the
same way (run it with that checkout's interpreter, e.g. a base tree's venv).
"""
from __future__ import annotations

import argparse
import collections
import json
import sys


def counted_run(name: str, duration: float | None) -> dict:
    from rtod_emu.scenario import Scenario
    from rtod_link.protocol import MsgType
    from rtod_tools.cosim import LockstepRig

    scn = Scenario.load(name)
    if duration is not None:
        scn = scn.with_overrides(duration_s=min(duration, scn.duration_s))
    rig = LockstepRig(scn, trace=True, fast_forward=True)
    end = int(round(scn.duration_s * 1e9))
    Q = rig.quantum_ns
    counts = collections.Counter()
    ends: collections.Counter = collections.Counter()
    last: dict = {}

    run_quanta = rig.robot.run_quanta

    def kernel_call(t_end, to_robot, beats=None, up=None):
        res = run_quanta(t_end, to_robot, beats, up)
        last.update(beats=beats, up=up, sent=list(res[0]), up_sent=up.sent if up is not None else 0)
        return res

    rig.robot.run_quanta = kernel_call
    advance, robot_run, quantum = rig._advance, rig._robot_run, rig._quantum

    def moved(e):
        counts["moves"] += 1
        return advance(e)

    def stepped(t1):
        counts["python_quanta"] += 1
        return quantum(t1)

    def ran(R):
        counts["robot_runs"] += 1
        last.clear()
        robot_run(R)
        t1 = rig.robot.t_ns
        up = last.get("up")
        if t1 >= R:
            cmd = rig._commands[0][0] if rig._commands else None
            if R >= (end // Q) * Q:
                why = "scenario end"
            elif cmd is not None and cmd <= rig._quiet_ms:
                why = "host command"
            else:
                why = "host plan horizon"
        elif (up is not None and getattr(up, "receipts", False) and up.diverge_tick < 2 ** 62
              and t1 >= (up.diverge_tick * 1_000_000 + rig.net.min_latency_ns) // Q * Q):
            why = "host diverges"
        else:
            # the last quantum's datagrams (the up leg may have sent them into the network already)
            final = [d for d in last.get("sent", []) if d[0] >= t1 - Q]
            if final:
                t = final[-1][3][3] if len(final[-1][3]) > 3 else -1
                try:
                    why = f"robot datagram {MsgType(t).name}"
                except ValueError:
                    why = f"robot datagram 0x{t:02x}"
            else:
                why = "sink bytes"
        ends[why] += 1

    rig._advance, rig._robot_run, rig._quantum = moved, ran, stepped
    s = rig.run()
    return {"scenario": name, "sim_s": s["sim_time_s"], "moves": counts["moves"], "robot_runs": counts["robot_runs"],
            "python_quanta": counts["python_quanta"], "kernel_quanta": s["quanta_stepped"],
            "tofs": s["tof_messages"], "output_spikes": s["output_spikes"],
            "host_sends_by_kernel": getattr(rig, "kernel_sends", 0),
            "run_ends": dict(ends.most_common())}


def main(argv=None) -> int:
    from rtod_emu.scenario import shipped

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", action="append", help="only these scenarios (default: every shipped one)")
    ap.add_argument("--duration", type=float, help="cap every run at this many simulated seconds")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    rows = [counted_run(n, a.duration) for n in (a.scenario or shipped())]
    if a.json:
        print(json.dumps(rows, indent=2))
        return 0
    print("bench_robot_runs: the scheduler's moves per scenario (fast-forward on; counts, deterministic)")
    print(f"  {'scenario':14s} {'sim s':>6s} {'moves':>7s} {'runs':>6s} {'py q':>6s} {'kernel q':>8s} "
          f"{'ToFs':>6s} {'spikes':>6s}  why the runs ended")
    for r in rows:
        why = ", ".join(f"{k} {v}" for k, v in r["run_ends"].items())
        print(f"  {r['scenario']:14s} {r['sim_s']:6.1f} {r['moves']:7d} {r['robot_runs']:6d} {r['python_quanta']:6d} "
              f"{r['kernel_quanta']:8d} {r['tofs']:6d} {r['output_spikes']:6d}  {why}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
