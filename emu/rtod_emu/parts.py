"""Python part models of a robot file (robot_file.py): the IR ranger, the
bumper switch and the wheel encoder.

Each is a kernel Python part (emu/kernel/robot.h PyPart): the kernel calls
`take_drives()` at the start of every quantum and after a board's pin
events, and `next_activity()` when it looks for the next instant at which
something happens. `attach(robot)` hands a part the EmulatedRobot it sits
on: the arena world (the DiffDrive: pose, contact, wheel travel) and the
boards. The world moves in steps of at most robot.WORLD_STEP_NS (20 ms) after the
boards have run, so a bumper's or an encoder's edge reaches its board at
the edge's instant when the board has not passed it, or else at the
board's present (counted in the board's late_edges): the level and the
count are exact, an edge's instant is within one world step. An IR
reading changes what analogRead returns from the start of the quantum that
holds its instant (within one quantum, 2 ms). docs/emulator.md, "Parts and
nets".
"""
from __future__ import annotations

import bisect
import math
import random
from typing import Any

# Sharp GP2Y0A21YK0F output voltage (V) against the distance to a white
# reflector (cm), read off the datasheet's "distance measuring
# characteristics (output)" figure (Vcc = 5 V, 25 degC; its table gives
# 0.4 V typical at 80 cm and 1.9 V typical between 10 and 80 cm, which these
# points hold exactly). Below ~7 cm the output folds back (the triangulation
# spot leaves the detector): those points are approximate. Beyond 150 cm and
# with nothing in the beam the output rests at its floor.
GP2Y0A21_CURVE_CM_V = ((0.0, 0.30), (2.0, 1.50), (4.0, 2.60), (6.0, 3.10), (7.0, 3.12), (8.0, 2.85),
                       (9.0, 2.55), (10.0, 2.30), (12.0, 2.00), (15.0, 1.65), (20.0, 1.30), (25.0, 1.08),
                       (30.0, 0.92), (35.0, 0.82), (40.0, 0.74), (50.0, 0.60), (60.0, 0.50), (70.0, 0.44),
                       (80.0, 0.40), (100.0, 0.35), (150.0, 0.30))
GP2Y0A21_FLOOR_V = 0.30


def gp2y0a21_volts(distance_m: float | None) -> float:
    """The sensor's noiseless output (V) for a reflector at distance_m (None:
    nothing in the beam): linear between the curve's points."""
    if distance_m is None:
        return GP2Y0A21_FLOOR_V
    cm = distance_m * 100.0
    xs = [p[0] for p in GP2Y0A21_CURVE_CM_V]
    if cm >= xs[-1]:
        return GP2Y0A21_FLOOR_V
    i = max(1, bisect.bisect_right(xs, cm))
    (x0, v0), (x1, v1) = GP2Y0A21_CURVE_CM_V[i - 1], GP2Y0A21_CURVE_CM_V[i]
    return v0 + (v1 - v0) * (cm - x0) / (x1 - x0)


def adc_counts(volts: float, vref_v: float, bits: int) -> int:
    """What analogRead returns for `volts` (an ideal ADC, clamped)."""
    top = (1 << bits) - 1
    return max(0, min(top, int(round(volts / vref_v * top))))


class _Part:
    """Shared by the models: the board pin it drives, the robot it sits on."""

    def __init__(self, name: str, p: dict):
        self.name = name
        self.board, self.pin, self.world_name = p["board"], int(p["pin"]), p["world"]
        self.robot = None
        self.world = None
        self.counters: dict[str, Any] = {}

    def attach(self, robot) -> None:
        self.robot = robot
        self.world = robot.kernel.world(self.world_name)
        self.world_step_ns = int(robot.world_step_ns)

    def on_pin(self, board, pin, t_ns, value) -> None:   # listens to nothing
        pass

    def _moving(self) -> bool:
        vl, vr = self.world.wheel_speeds()
        return vl != 0.0 or vr != 0.0

    def _next_world_step(self):
        """The next instant the world can have changed (it moves only while a wheel turns)."""
        return self.world.t_ns + self.world_step_ns if self._moving() else None


class Bumper(_Part):
    """A switch closed while the robot's footprint touches a box of the arena
    (the world's contact): `closed_level` on the pin then (0: a switch to
    ground on an INPUT_PULLUP pin), the other level while open."""

    def __init__(self, name: str, p: dict):
        super().__init__(name, p)
        self.closed_level = int(p.get("closed_level", 0))
        self.closed: bool | None = None
        self.counters = {"closures": 0}

    def take_drives(self):
        contact = bool(self.world.in_contact)
        if contact == self.closed:
            return []
        if self.closed is None:
            t = 0
        elif contact:   # the instant of the collision that closed it
            t = int(self.world.collisions[-1][0])
        else:
            t = int(self.world.t_ns)
        self.closed = contact
        if contact:
            self.counters["closures"] += 1
        return [(self.board, self.pin, t, self.closed_level if contact else 1 - self.closed_level)]

    def next_activity(self):
        return 0 if self.closed is None else self._next_world_step()


class WheelEncoder(_Part):
    """An incremental encoder on one wheel: `pulses_per_rev` pulses (50 %
    duty: high at rest, low after half a pulse's travel, rising again at a
    whole one) per turn of a wheel of `wheel_diameter_m`, from the distance
    the wheel's rim has rolled (the world's wheel_travel: it counts while
    the wheel slips against a wall, as a real encoder does): after a travel
    d, floor(d / (pi * diameter / pulses_per_rev)) rising edges. Edges
    between two world states at linearly interpolated instants."""

    def __init__(self, name: str, p: dict):
        super().__init__(name, p)
        self.side = 0 if p["wheel"] == "left" else 1
        self.edge_m = math.pi * float(p.get("wheel_diameter_m", 0.065)) / (2 * int(p.get("pulses_per_rev", 20)))
        self.edges = 0
        self.t_last = 0
        self.d_last = 0.0
        self.started = False
        self.counters = {"pulses": 0, "travel_m": 0.0}   # travel_m: the wheel's, at the latest pulse count

    def take_drives(self):
        out = []
        if not self.started:
            self.started = True
            out.append((self.board, self.pin, 0, 1))
        t, d = int(self.world.t_ns), float(self.world.wheel_travel[self.side])
        if t <= self.t_last or d <= self.d_last:
            self.t_last = max(self.t_last, t)
            return out
        while (self.edges + 1) * self.edge_m <= d:
            self.edges += 1
            frac = ((self.edges * self.edge_m) - self.d_last) / (d - self.d_last)
            te = self.t_last + int(round(frac * (t - self.t_last)))
            level = 1 - self.edges % 2   # even edges rise: a whole pulse's travel
            if level:
                self.counters["pulses"] += 1
            out.append((self.board, self.pin, te, level))
        self.t_last, self.d_last = t, d
        self.counters["travel_m"] = d
        return out

    def next_activity(self):
        return 0 if not self.started else self._next_world_step()


class IrRanger(_Part):
    """A Sharp GP2Y0A21YK0F on an ADC pin: every `period_ms` (the sensor's
    38.3 ms measuring cycle) the distance along its beam (one ray from its
    pose on the robot, the arena's ray cast) becomes a voltage on the
    datasheet curve, plus Gaussian noise (noise_std_v), and that is what
    analogRead(pin) returns (vref_v, adc_bits: the ADC's reference and
    width; the Romeo's is 5 V, 10 bits)."""

    def __init__(self, name: str, p: dict):
        super().__init__(name, p)
        self.mount = (float(p.get("x", 0.0)), float(p.get("y", 0.0)), math.radians(float(p.get("heading_deg", 0.0))))
        self.noise_std_v = float(p.get("noise_std_v", 0.0))
        self.period_ns = int(round(float(p.get("period_ms", 38.3)) * 1e6))
        self.vref_v = float(p.get("vref_v", 5.0))
        self.bits = int(p.get("adc_bits", 10))
        self.max_range_m = float(p.get("max_range_m", 1.5))
        self.rng = random.Random(int(p.get("seed", 0)))
        self.next_t = 0
        self.beam = None
        self.counters = {"readings": 0}
        self.last = (None, 0.0, 0)   # (distance_m, volts, counts) of the latest reading

    def attach(self, robot) -> None:
        from rtod_link.native import load_rig_module

        super().attach(robot)
        K = load_rig_module("kernel")
        self.beam = K.SonarArenaSource(robot.kernel.arena(self.world_name), self.world, cone_half_deg=0.0, rays=1,
                                       max_incidence_deg=90.0, max_range_m=self.max_range_m)
        self.beam.set_mount(*self.mount)
        self.quantum_ns = int(robot.quantum_ns)

    def reading(self, t_ns: int) -> tuple[float | None, float, int]:
        echo = self.beam.at(int(t_ns))
        dist = None if echo is None else float(echo.distance_m)
        v = gp2y0a21_volts(dist)
        if self.noise_std_v > 0:
            v += self.rng.gauss(0.0, self.noise_std_v)
        return dist, v, adc_counts(v, self.vref_v, self.bits)

    def take_drives(self):
        # due in the quantum that starts now: analogRead sees it from here on
        while self.robot.kernel.t_ns + self.quantum_ns > self.next_t:
            self.last = self.reading(self.next_t)
            self.robot.boards[self.board].drive_analog(self.pin, self.last[2])
            self.counters["readings"] += 1
            self.next_t += self.period_ns
        return []

    def next_activity(self):
        return self.next_t


MODELS = {"bumper": Bumper, "wheel_encoder": WheelEncoder, "ir_gp2y0a21": IrRanger}


def make(typ: str, name: str, params: dict):
    return MODELS[typ](name, params)
