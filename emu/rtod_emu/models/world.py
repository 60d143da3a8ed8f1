"""2-D world: an arena of boxes, a differential-drive robot, and the sonar.

Units: metres, radians inside (degrees where a parameter says ``_deg``),
integer ns of virtual time.  Frame: x right, y up, heading 0 along +x,
counter-clockwise positive (a right turn decreases the heading).

Pure units:
* ``Arena`` answers geometric questions (ray casts, footprint overlap).
* ``DiffDrive`` takes the Romeo's motor pin events and integrates the pose
  exactly (straight line or circular arc for piecewise-constant wheel speeds),
  in sub-steps of at most ``max_substep_ns`` for collision checks.
* ``SonarArenaSource`` is an HC-SR04 ``distance_source`` for a robot in an arena.
"""
from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass, replace
from typing import Iterable, NamedTuple

from ._util import check_nonneg, check_pos
from .hcsr04 import Echo

__all__ = ["Box", "Arena", "RayHit", "Pose", "Collision", "MotorPins", "DiffDrive",
           "SonarArenaSource"]

_EPS = 1e-12


# ---------------------------------------------------------------- geometry
class RayHit(NamedTuple):
    distance: float
    incidence_deg: float   # angle between the ray and the surface normal (0 = head on)
    box: "Box"


@dataclass(frozen=True)
class Box:
    """Rectangle centred at (cx, cy), ``w`` along its own x axis, ``h`` along
    its own y axis, rotated by ``angle_deg`` counter-clockwise."""
    cx: float
    cy: float
    w: float
    h: float
    angle_deg: float = 0.0
    name: str = ""

    def __post_init__(self):
        for k in ("cx", "cy", "angle_deg"):
            if not math.isfinite(float(getattr(self, k))):
                raise ValueError(f"Box {self.name!r}: {k} must be finite")
        if not (self.w > 0 and self.h > 0 and math.isfinite(self.w) and math.isfinite(self.h)):
            raise ValueError(f"Box {self.name!r}: width and height must be > 0, got w={self.w}, h={self.h}")
        a = math.radians(self.angle_deg)
        object.__setattr__(self, "_c", math.cos(a))
        object.__setattr__(self, "_s", math.sin(a))

    def to_local(self, x: float, y: float) -> tuple[float, float]:
        dx, dy = x - self.cx, y - self.cy
        return dx * self._c + dy * self._s, -dx * self._s + dy * self._c

    def corners(self) -> list[tuple[float, float]]:
        hx, hy = self.w / 2, self.h / 2
        out = []
        for lx, ly in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)):
            out.append((self.cx + lx * self._c - ly * self._s, self.cy + lx * self._s + ly * self._c))
        return out

    def signed_distance(self, x: float, y: float) -> float:
        """Distance from a point to the box (negative inside)."""
        lx, ly = self.to_local(x, y)
        hx, hy = self.w / 2, self.h / 2
        qx, qy = abs(lx) - hx, abs(ly) - hy
        if qx <= 0 and qy <= 0:
            return max(qx, qy)
        return math.hypot(max(qx, 0.0), max(qy, 0.0))

    def raycast(self, ox: float, oy: float, angle_rad: float) -> tuple[float, float] | None:
        """(distance, incidence_deg) of the first hit from outside, or None
        (miss, or origin inside the box: a sensor inside an obstacle hears nothing)."""
        dxw, dyw = math.cos(angle_rad), math.sin(angle_rad)
        lox, loy = self.to_local(ox, oy)
        ldx = dxw * self._c + dyw * self._s
        ldy = -dxw * self._s + dyw * self._c
        t_near, t_far, normal = -math.inf, math.inf, None
        for o, d, half, axis in ((lox, ldx, self.w / 2, 0), (loy, ldy, self.h / 2, 1)):
            if abs(d) < _EPS:
                if abs(o) > half:
                    return None
                continue
            t1, t2 = (-half - o) / d, (half - o) / d
            n = -1.0 if d > 0 else 1.0      # face hit first faces against the ray
            if t1 > t2:
                t1, t2 = t2, t1
            if t1 > t_near:
                t_near, normal = t1, (n, 0.0) if axis == 0 else (0.0, n)
            t_far = min(t_far, t2)
        if t_near > t_far or t_far < 0 or t_near < 0 or normal is None:
            return None
        lnx, lny = normal
        cos_inc = abs(ldx * lnx + ldy * lny)
        return t_near, math.degrees(math.acos(min(1.0, cos_inc)))


class Arena:
    def __init__(self, boxes: Iterable[Box] = ()):
        self.boxes: list[Box] = []
        for b in boxes:
            self.add(b)

    def add(self, box: Box) -> Box:
        if not isinstance(box, Box):
            raise ValueError(f"Arena takes Box objects, got {box!r}")
        self.boxes.append(box)
        return box

    @classmethod
    def walled(cls, width: float, height: float, thickness: float = 0.05,
               origin: tuple[float, float] = (0.0, 0.0), boxes: Iterable[Box] = ()) -> "Arena":
        """Free interior [ox, ox+width] x [oy, oy+height] closed by four walls
        of ``thickness`` outside it (names wall_south/north/west/east)."""
        W, H, T = check_pos("width", width), check_pos("height", height), check_pos("thickness", thickness)
        ox, oy = origin
        walls = [
            Box(ox + W / 2, oy - T / 2, W + 2 * T, T, 0.0, "wall_south"),
            Box(ox + W / 2, oy + H + T / 2, W + 2 * T, T, 0.0, "wall_north"),
            Box(ox - T / 2, oy + H / 2, T, H, 0.0, "wall_west"),
            Box(ox + W + T / 2, oy + H / 2, T, H, 0.0, "wall_east"),
        ]
        return cls(walls + list(boxes))

    def raycast(self, origin_xy: tuple[float, float], angle_rad: float,
                max_range: float = math.inf) -> RayHit | None:
        best = None
        ox, oy = origin_xy
        for b in self.boxes:
            h = b.raycast(ox, oy, angle_rad)
            if h is not None and h[0] <= max_range and (best is None or h[0] < best.distance):
                best = RayHit(h[0], h[1], b)
        return best

    def clearance(self, x: float, y: float, radius: float) -> tuple[float, Box | None]:
        """(smallest gap between a circle and any box, that box); gap < 0 = overlap."""
        best, which = math.inf, None
        for b in self.boxes:
            g = b.signed_distance(x, y) - radius
            if g < best:
                best, which = g, b
        return best, which

    def overlapping(self, x: float, y: float, radius: float) -> Box | None:
        for b in self.boxes:
            if b.signed_distance(x, y) < radius:
                return b
        return None


# ------------------------------------------------------------------- robot
class Pose(NamedTuple):
    x: float
    y: float
    heading: float   # rad


class Collision(NamedTuple):
    t_ns: int
    x: float
    y: float
    box: str


@dataclass(frozen=True)
class MotorPins:
    """Romeo BLE wiring (M1 = left wheel, M2 = right wheel).  A wheel turns
    forward when its direction pin is at ``*_forward_level``."""
    left_dir: int = 4
    left_pwm: int = 5
    right_dir: int = 7
    right_pwm: int = 6
    left_forward_level: int = 1
    right_forward_level: int = 1


@dataclass
class _State:
    t: int
    x: float
    y: float
    h: float
    ldir: int = 0
    lpwm: int = 0
    rdir: int = 0
    rpwm: int = 0
    contact: bool = False


class DiffDrive:
    """Differential-drive robot driven by the Romeo's motor pins.

    Wheel speed = ``max_wheel_speed_mps`` x duty / 255, sign from the direction
    pin.  The footprint is a circle of ``radius_m``; the sonar sits
    ``sensor_offset_m`` ahead of the centre on the heading.

    Collisions: when the footprint would overlap a box, the robot stops at the
    last free pose (found by bisection within the sub-step), a ``Collision`` is
    recorded (once per contact: a new one only after the gap has grown beyond
    ``release_m`` again), and any translation that would overlap stays blocked;
    the heading still follows the wheels (it can turn away) and any motion that
    moves it free is allowed.
    """

    def __init__(self, arena: Arena | None = None, pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 wheel_base_m: float = 0.15, max_wheel_speed_mps: float = 0.5,
                 radius_m: float = 0.09, sensor_offset_m: float = 0.08,
                 pins: MotorPins = MotorPins(), max_substep_ns: int = 5_000_000,
                 release_m: float = 0.001, history_ns: int = 1_000_000_000, t0_ns: int = 0):
        self.arena = arena if arena is not None else Arena()
        self.wheel_base_m = check_pos("wheel_base_m", wheel_base_m)
        self.max_wheel_speed_mps = check_nonneg("max_wheel_speed_mps", max_wheel_speed_mps)
        self.radius_m = check_nonneg("radius_m", radius_m)
        self.sensor_offset_m = float(sensor_offset_m)
        self.pins = pins
        self.max_substep_ns = check_nonneg("max_substep_ns", max_substep_ns, integer=True)
        if self.max_substep_ns == 0:
            raise ValueError("max_substep_ns must be > 0")
        self.release_m = check_nonneg("release_m", release_m)
        self.history_ns = check_nonneg("history_ns", history_ns, integer=True)
        x, y, h = (float(v) for v in pose)
        b = self.arena.overlapping(x, y, self.radius_m)
        if b is not None:
            raise ValueError(f"initial pose ({x}, {y}) overlaps box {b.name!r}")
        self._st = _State(int(t0_ns), x, y, h)
        self._pending: list[tuple[int, int, int, int, int]] = []  # (t, order, pin, kind, value)
        self._order = 0
        self._hist: deque[tuple[int, float, float, float]] = deque([(self._st.t, x, y, h)])
        self.collisions: list[Collision] = []
        self.late_events = 0

    # ---------------------------------------------------------------- state
    @property
    def t_ns(self) -> int:
        return self._st.t

    @property
    def pose(self) -> Pose:
        return Pose(self._st.x, self._st.y, self._st.h)

    @property
    def in_contact(self) -> bool:
        return self._st.contact

    def wheel_speeds(self, st: _State | None = None) -> tuple[float, float]:
        """(left, right) m/s from the current pin state."""
        st = st or self._st
        p, m = self.pins, self.max_wheel_speed_mps / 255.0
        vl = m * st.lpwm * (1 if st.ldir == p.left_forward_level else -1)
        vr = m * st.rpwm * (1 if st.rdir == p.right_forward_level else -1)
        return vl, vr

    # ------------------------------------------------------------------ API
    def on_pin_events(self, events: Iterable[tuple[int, int, int, int]]) -> None:
        """Queue the Romeo's ``take_pin_events()`` output; each takes effect at
        its instant during ``advance``.  Events in the robot's past apply at
        its present (counted in ``late_events``)."""
        for t, pin, kind, value in events:
            t = int(t)
            if t < self._st.t:
                self.late_events += 1
                t = self._st.t
            bisect.insort(self._pending, (t, self._order, int(pin), int(kind), int(value)))
            self._order += 1

    def advance(self, t_ns: int) -> None:
        """Move the world to ``t_ns`` (events at or before ``t_ns`` applied)."""
        if t_ns < self._st.t:
            raise ValueError(f"advance({t_ns}) is before the robot's time {self._st.t}")
        n = self._run(self._st, int(t_ns), self._pending, commit=True)
        del self._pending[:n]
        # trim history (keep at least one sample before the window)
        lim = self._st.t - self.history_ns
        while len(self._hist) > 2 and self._hist[1][0] <= lim:
            self._hist.popleft()

    def pose_at(self, t_ns: int) -> Pose:
        """Pose at ``t_ns``: interpolated from recent history when in the past,
        predicted from the current wheel commands and the queued events (with
        collisions, nothing committed) when in the future."""
        t_ns = int(t_ns)
        st = self._st
        if t_ns == st.t:
            return self.pose
        if t_ns > st.t:
            tmp = replace(st)
            self._run(tmp, t_ns, self._pending, commit=False)
            return Pose(tmp.x, tmp.y, tmp.h)
        hist = self._hist
        if t_ns < hist[0][0]:
            raise ValueError(f"pose_at({t_ns}): older than the kept history (from {hist[0][0]} ns)")
        times = [s[0] for s in hist]
        i = bisect.bisect_right(times, t_ns) - 1
        t0, x0, y0, h0 = hist[i]
        if i + 1 >= len(hist):
            return Pose(x0, y0, h0)
        t1, x1, y1, h1 = hist[i + 1]
        f = (t_ns - t0) / (t1 - t0) if t1 > t0 else 0.0
        return Pose(x0 + (x1 - x0) * f, y0 + (y1 - y0) * f, h0 + (h1 - h0) * f)

    def sensor_at(self, t_ns: int) -> tuple[float, float, float]:
        """(x, y, heading) of the sonar at ``t_ns``."""
        p = self.pose_at(t_ns)
        return (p.x + self.sensor_offset_m * math.cos(p.heading),
                p.y + self.sensor_offset_m * math.sin(p.heading), p.heading)

    # ------------------------------------------------------------ internals
    def _apply(self, st: _State, pin: int, kind: int, value: int) -> None:
        p = self.pins
        if kind == 2:
            return
        if pin in (p.left_dir, p.right_dir):
            level = (1 if value else 0) if kind == 0 else (1 if value >= 128 else 0)
            if pin == p.left_dir:
                st.ldir = level
            else:
                st.rdir = level
        if pin in (p.left_pwm, p.right_pwm):
            duty = (255 if value else 0) if kind == 0 else max(0, min(255, value))
            if pin == p.left_pwm:
                st.lpwm = duty
            else:
                st.rpwm = duty

    def _run(self, st: _State, t_target: int, events, commit: bool) -> int:
        i = 0
        n = len(events)
        while True:
            while i < n and events[i][0] <= st.t:
                self._apply(st, *events[i][2:])
                i += 1
            if st.t >= t_target:
                break
            t_next = min(t_target, events[i][0]) if i < n else t_target
            self._move(st, t_next, commit)
        return i

    @staticmethod
    def _integrate(x, y, h, v, w, dt):
        if abs(w) < 1e-12:
            return x + v * dt * math.cos(h), y + v * dt * math.sin(h), h
        h1 = h + w * dt
        r = v / w
        return x + r * (math.sin(h1) - math.sin(h)), y - r * (math.cos(h1) - math.cos(h)), h1

    def _move(self, st: _State, t_end: int, commit: bool) -> None:
        vl, vr = self.wheel_speeds(st)
        v, w = (vl + vr) / 2.0, (vr - vl) / self.wheel_base_m
        arena, r = self.arena, self.radius_m
        if v == 0.0 and w == 0.0:
            st.t = t_end
            if commit:
                self._hist.append((st.t, st.x, st.y, st.h))
            return
        # Free room around the footprint: while the distance moved stays
        # below it, no box can be reached and the overlap test is skipped
        # (the centre moves at most |v| dt per sub-step, straight or on an arc).
        free = -1.0 if st.contact else arena.clearance(st.x, st.y, r)[0]
        speed = abs(v)
        while st.t < t_end:
            dt_ns = min(self.max_substep_ns, t_end - st.t)
            dt = dt_ns * 1e-9
            nx, ny, nh = self._integrate(st.x, st.y, st.h, v, w, dt)
            step = speed * dt
            if free > step:
                free -= step
                hit = None
            else:
                hit = arena.overlapping(nx, ny, r)
                if hit is None and not st.contact:
                    free = arena.clearance(nx, ny, r)[0]
            if hit is None:
                st.x, st.y, st.h = nx, ny, nh
                if st.contact and arena.clearance(nx, ny, r)[0] > self.release_m:
                    st.contact = False
            elif st.contact:
                st.h = nh                      # blocked: turn on the spot only
            else:
                lo, hi = 0.0, 1.0              # bisect the free fraction of the sub-step
                for _ in range(30):
                    mid = (lo + hi) / 2
                    mx, my, _mh = self._integrate(st.x, st.y, st.h, v, w, dt * mid)
                    if arena.overlapping(mx, my, r) is None:
                        lo = mid
                    else:
                        hi = mid
                fx, fy, _fh = self._integrate(st.x, st.y, st.h, v, w, dt * lo)
                tc = st.t + int(round(dt_ns * lo))
                if commit:
                    self._hist.append((tc, fx, fy, st.h + w * dt * lo))
                    self.collisions.append(Collision(tc, fx, fy, hit.name))
                st.x, st.y, st.h = fx, fy, nh
                st.contact = True
            st.t += dt_ns
            if commit:
                self._hist.append((st.t, st.x, st.y, st.h))


# ------------------------------------------------------------------- sonar
class SonarArenaSource:
    """HC-SR04 ``distance_source`` for a robot in an arena.

    Casts ``rays`` rays spread evenly over +-``cone_half_deg`` around the
    heading from the sensor position; a ray whose hit has an incidence (angle
    between the ray and the surface normal) of ``max_incidence_deg`` or more
    reflects away and gives no echo.  Returns the nearest remaining hit as
    ``Echo(distance_m, incidence_deg)``, or None.
    """

    def __init__(self, arena: Arena, robot: DiffDrive, cone_half_deg: float = 15.0,
                 rays: int = 7, max_incidence_deg: float = 60.0, max_range_m: float = 10.0):
        self.arena = arena
        self.robot = robot
        self.cone_half_deg = check_nonneg("cone_half_deg", cone_half_deg)
        if self.cone_half_deg >= 90:
            raise ValueError("cone_half_deg must be < 90")
        if isinstance(rays, bool) or not isinstance(rays, int) or rays < 1:
            raise ValueError(f"rays must be an int >= 1, got {rays!r}")
        self.rays = rays
        self.max_incidence_deg = check_nonneg("max_incidence_deg", max_incidence_deg)
        if self.max_incidence_deg > 90:
            raise ValueError("max_incidence_deg must be <= 90")
        self.max_range_m = check_pos("max_range_m", max_range_m)
        if rays == 1:
            self._offsets = [0.0]
        else:
            c = math.radians(self.cone_half_deg)
            self._offsets = [-c + 2 * c * k / (rays - 1) for k in range(rays)]

    def echo_from(self, x: float, y: float, heading: float) -> Echo | None:
        best = None
        for off in self._offsets:
            hit = self.arena.raycast((x, y), heading + off, self.max_range_m)
            if hit is None or hit.incidence_deg >= self.max_incidence_deg:
                continue
            if best is None or hit.distance < best.distance_m:
                best = Echo(hit.distance, hit.incidence_deg)
        return best

    def __call__(self, t_ns: int) -> Echo | None:
        return self.echo_from(*self.robot.sensor_at(t_ns))
