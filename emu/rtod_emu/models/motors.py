"""Motor state from the Romeo's pins: forward / turn right / stopped / ...

Pure unit: the Romeo's motor pin events (direction levels, PWM duties) go
in; the robot's motor state comes out, once the pins have settled (writes
closer than MOTOR_SETTLE_NS form one command: applyMotors() sets four pins
one after the other). The C++ kernel's MotorTracker (emu/kernel/motors.h)
is an exact port, checked against this one (emu/tests/test_kernel_units.py).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from .world import MotorPins

__all__ = ["MotorTracker", "MOTOR_CODES", "MOTOR_SETTLE_NS"]

MOTOR_SETTLE_NS = 200_000            # pin writes closer than this form one motor command
# the MOTOR trace record's state byte
MOTOR_CODES = {"forward": 0, "turn_right": 1, "stopped": 2, "turn_left": 3, "backward": 4, "other": 5}


@dataclass
class MotorTracker:
    """Motor state (forward / turn right / other) from the Romeo's pins."""
    pins: MotorPins
    levels: dict = field(default_factory=dict)
    duty: dict = field(default_factory=dict)
    state: str = "stopped"
    changes: list = field(default_factory=list)   # (t_ns, state)
    _pending: tuple | None = None

    def feed(self, t: int, pin: int, kind: int, value: int) -> None:
        if self._pending is not None and t - self._pending[0] > MOTOR_SETTLE_NS:
            self._commit()
        if kind == 0:
            self.levels[pin] = value
        elif kind == 1:
            self.duty[pin] = value
        else:
            return
        self._pending = (t, self._classify())

    def flush(self, now: int) -> None:
        if self._pending is not None and now - self._pending[0] > MOTOR_SETTLE_NS:
            self._commit()

    def _commit(self) -> None:
        t, st = self._pending
        self._pending = None
        if st != self.state:
            self.state = st
            self.changes.append((t, st))

    def signed_duties(self) -> tuple[int, int]:
        p = self.pins
        l = self.duty.get(p.left_pwm, 0) * (1 if self.levels.get(p.left_dir, 0) == p.left_forward_level else -1)
        r = self.duty.get(p.right_pwm, 0) * (1 if self.levels.get(p.right_dir, 0) == p.right_forward_level else -1)
        return l, r

    def _classify(self) -> str:
        l, r = self.signed_duties()
        if l == 0 and r == 0:
            return "stopped"
        if l > 0 and r > 0:
            return "forward"
        if l > 0 and r < 0:
            return "turn_right"
        if l < 0 and r > 0:
            return "turn_left"
        return "backward" if l < 0 and r < 0 else "other"

    @property
    def turns(self) -> int:
        return sum(1 for _, s in self.changes if s == "turn_right")


MOTOR_CODES = {"forward": 0, "turn_right": 1, "stopped": 2, "turn_left": 3, "backward": 4, "other": 5}
