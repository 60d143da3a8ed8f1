"""What one sweep point measures: the standard columns of every result row,
and the extra metrics a spec may ask for (`metrics = [...]`).

Each metric is computed from the run's summary and the rig's surface
(host timelines, the robot, the arena), never from inside the kernel, so
they hold whatever the kernel does.
"""
from __future__ import annotations

import statistics
from typing import Callable

US_PER_CM = 58.83          # the design's ToF per cm (system.md), as the host's encoder uses it

# the columns every result row has (with `error`, `seed` and the swept keys)
STANDARD = ("collisions", "turns", "output_spikes", "tof_messages", "first_detection_cm",
            "sim_time_s", "wall_time_s")
INT_METRICS = {"collisions", "turns", "output_spikes", "tof_messages", "pings", "injected_spikes",
               "spike_pulses", "udp_lost", "host_late_datagrams", "first_output_ms"}


def _isis(rig) -> list[int]:
    out = list(rig.host.out_t)
    return [b - a for a, b in zip(out, out[1:])]


def _udp_lost(rig, s, scn) -> int:
    return sum(c.get("lost", 0) for c in s["drops"]["udp"].values())


def object_appears_ms(scn) -> float | None:
    """When the scenario first puts something in front of the sensor: the
    first profile step with a distance, the synthetic ToF's start, or None
    (an arena: always something there)."""
    if scn.sensor["source"] == "profile":
        for t, cm in scn.profile_points():
            if cm is not None:
                return t * 1000.0
        return None
    if scn.synth["mode"] != "sensor":
        return scn.synth["at_s"] * 1000.0
    return None


def reaction_ms(rig, s, scn) -> float | None:
    """First output spike after the object appears, in ms (None if it never
    appears or nothing fires after it)."""
    t0 = object_appears_ms(scn)
    if t0 is None:
        return None
    after = [t for t in rig.host.out_t if t >= t0]
    return float(after[0] - t0) if after else None


EXTRA: dict[str, Callable] = {
    "pings": lambda rig, s, scn: s["pings"],
    "injected_spikes": lambda rig, s, scn: s["injected_spikes"],
    "spike_pulses": lambda rig, s, scn: s["spike_pulses"],
    "udp_lost": _udp_lost,
    "host_late_datagrams": lambda rig, s, scn: s["drops"]["host_late_datagrams"],
    "first_output_ms": lambda rig, s, scn: int(rig.host.out_t[0]) if len(rig.host.out_t) else None,
    "reaction_ms": reaction_ms,
    "output_isi_ms_median": lambda rig, s, scn: float(statistics.median(_isis(rig))) if _isis(rig) else None,
    "output_isi_ms_min": lambda rig, s, scn: float(min(_isis(rig))) if _isis(rig) else None,
    "output_isi_ms_max": lambda rig, s, scn: float(max(_isis(rig))) if _isis(rig) else None,
    "final_x": lambda rig, s, scn: float(s["final_pose"][0]),
    "final_y": lambda rig, s, scn: float(s["final_pose"][1]),
}


def check_metric(name: str) -> None:
    if name in STANDARD or name in EXTRA:
        return
    if name.startswith("summary.") and len(name) > len("summary."):
        return
    raise ValueError(f"unknown metric {name!r}; known: {', '.join([*STANDARD, *EXTRA])}, "
                     f"or summary.<dotted path> into the run summary (e.g. summary.drops.host_link.lost)")


def metric(name: str, rig, summary: dict, scn):
    if name in EXTRA:
        return EXTRA[name](rig, summary, scn)
    cur = summary
    for seg in name[len("summary."):].split("."):
        if not isinstance(cur, dict) or seg not in cur:
            raise KeyError(f"metric {name!r}: the run summary has no {seg!r} there")
        cur = cur[seg]
    if isinstance(cur, (dict, list)):
        raise KeyError(f"metric {name!r} is a {type(cur).__name__}, not a number")
    return cur


class DetectionWatch:
    """Ground truth at the robot's first detection (the host's first output
    spike): how far the obstacle the sensor faces was, in cm. Arena: what
    the sonar cone sees from the sensor's pose at that instant; profile: the
    profile's distance then; synthetic ToF: the last ToF the host had, at
    58.83 us/cm. Call `poll` between chunks of the run (the robot keeps 1 s
    of pose history)."""

    def __init__(self, rig, scn):
        self.rig = rig
        self.cm: float | None = None
        self.done = False
        self._sonar = False
        self._profile = None
        if scn.sensor["source"] == "arena" and scn.synth["mode"] == "sensor":
            self._sonar = True          # the run's own ray cast (EmulatedRobot.sonar_echo_at)
        elif scn.sensor["source"] == "profile" and scn.synth["mode"] == "sensor":
            from rtod_emu.models import profiles

            self._profile = profiles.steps(scn.profile_points())

    def poll(self) -> None:
        host = self.rig.host
        if self.done or not len(host.out_t):
            return
        self.done = True
        t_ms = int(host.out_t[0])
        if self._sonar:
            echo = self.rig.robot.sonar_echo_at(t_ms * 1_000_000)
            self.cm = None if echo is None else round(echo.distance_m * 100.0, 2)
        elif self._profile is not None:
            cm = self._profile(t_ms / 1000.0)
            self.cm = None if cm is None else float(cm)
        else:
            tofs = [us for t, us in zip(host.tof_t, host.tof_us) if t <= t_ms]
            self.cm = round(tofs[-1] / US_PER_CM, 2) if tofs else None
