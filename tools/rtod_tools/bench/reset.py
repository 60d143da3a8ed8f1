"""Bringing the robot to a known state before a test, and checking it.

- `link_reset(rig)`: CMD_RESET over the link in the rig's own host session
  (docs/protocol.md, "Reset"): the Romeo answers a fresh TLM_HELLO and a
  ROMEO_STATUS of zeros, the bridge closes the session and the host opens
  a new one. Those three are the check that the state is fresh; the host
  tick of the hello is the rig's time origin.
- `modem_line_reset(port, board)`: a real reboot through the board's USB
  serial port, where the hardware has it: the Romeo's auto-reset (a DTR
  pulse, as avrdude's `arduino` programmer does), the ESP32's EN through
  RTS with IO0 (DTR) released, as esptool's hard reset does. A pty (the
  emulator's ports) has no modem lines: the error says so.
"""
from __future__ import annotations

import time

RESET_WAIT_S = 3.0     # the whole link reset: command, answer, new session (rig choice: ~10x the emulator's)
# waiting steps with no host tick in between: the host stopped (a guard, not
# a deadline: a loaded machine's host runs late but catches up)
STALLED_STEPS = 100
DTR_PULSE_S = 0.1      # Romeo: DTR low -> high; the 100 nF cap turns the edge into a RESET pulse
EN_LOW_S = 0.1         # ESP32: EN held low this long (esptool uses 0.1 s)


class ResetError(RuntimeError):
    pass


def link_reset(rig, timeout_s: float = RESET_WAIT_S) -> int:
    """CMD_RESET through `rig` and wait for the fresh state; returns the
    host tick (of the rig's own stack, not shifted) of the Romeo's hello.
    `timeout_s` is rig time: the host's ticks (on a real-time rig they run
    late when the machine is loaded, and the deadline with them). Raises
    ResetError naming what did not come."""
    from rtod_link.protocol import MsgType

    stack = rig._stack()
    link = stack.link
    # the hello's place among the rig's messages and the sessions opened by
    # then, noted where it is handled (the host's thread on a real-time
    # rig): read later, here, the host may have opened the new session
    # already (on a loaded machine it had, and the wait for one more timed out)
    hello = []
    forward = stack.on_message

    def note_hello(T, m):
        if not hello and m.type == MsgType.TLM_HELLO:
            hello.append((len(rig._messages), T, link.sessions_opened))
        if forward is not None:
            forward(T, m)

    stack.on_message = note_hello
    try:
        rig._send_command("send_reset")
        deadline = stack.t_ms + round(timeout_s * 1000)
        status = None
        step = rig._wait_step_s()
        i = None
        t_last, still = stack.t_ms, 0
        while True:
            if hello and status is None:
                msgs = rig._messages
                i = hello[0][0] + 1 if i is None else i
                while i < len(msgs):
                    if msgs[i][1].type == MsgType.ROMEO_STATUS:
                        status = tuple(msgs[i][1].values)
                        break
                    i += 1
            if status is not None and link.session_open and link.sessions_opened > hello[0][2]:
                break
            if stack.t_ms >= deadline:
                if not hello:
                    raise ResetError(f"no TLM_HELLO from the Romeo within {timeout_s:g} s of CMD_RESET (is the "
                                     f"robot running firmware with CMD_RESET? host link: {_brief(link)})")
                if status is None:
                    raise ResetError(f"the Romeo said hello after CMD_RESET but sent no ROMEO_STATUS within "
                                     f"{timeout_s:g} s")
                raise ResetError(f"the bridge did not close its session after CMD_RESET within {timeout_s:g} s "
                                 f"(no new session: {_brief(link)})")
            rig.run_for(step)
            rig._stack()   # raises when the host (or the emulator) failed
            t_last, still = stack.t_ms, (still + 1 if stack.t_ms == t_last else 0)
            if still >= STALLED_STEPS:
                raise ResetError(f"the host's ticks stopped at {t_last} while waiting for the reset")
    finally:
        stack.on_message = forward
    hello_t = hello[0][1]
    if any(status):
        from rtod_link.protocol import ROMEO_STATUS_FIELDS

        nz = ", ".join(f"{k}={v}" for k, v in zip(ROMEO_STATUS_FIELDS, status) if v)
        raise ResetError(f"the Romeo's state is not fresh after CMD_RESET: ROMEO_STATUS {nz} (all must be 0)")
    return hello_t


def _brief(link) -> str:
    c = link.counters()
    return (f"session_open={c['session_open']} sessions_opened={c['sessions_opened']} "
            f"rx_datagrams={c['rx_datagrams']} accepted={c['accepted']}")


def modem_line_reset(port: str, board: str, baud: int = 115200, serial_factory=None) -> None:
    """Reboot `board` ("romeo" or "huzzah32") through the modem lines of its
    USB serial port. `serial_factory(port, baud)` -> a pyserial-like object
    (tests pass a recorder)."""
    if serial_factory is None:
        import serial

        def serial_factory(p, b):
            return serial.Serial(p, b, timeout=0.1)

    try:
        s = serial_factory(port, baud)
    except Exception as e:  # noqa: BLE001 - pyserial raises SerialException or OSError
        raise ResetError(f"cannot open the {board}'s port {port} for a modem-line reset: {e}") from None
    try:
        if board == "romeo":
            s.dtr = False
            time.sleep(DTR_PULSE_S)
            s.dtr = True            # the edge resets the ATmega328P (Arduino auto-reset)
            time.sleep(DTR_PULSE_S)
            s.dtr = False
        elif board == "huzzah32":
            s.dtr = False           # IO0 high: boot the application, not the ROM loader
            s.rts = True            # EN low
            time.sleep(EN_LOW_S)
            s.rts = False           # EN high: the ESP32 boots
        else:
            raise ResetError(f"no modem-line reset for board {board!r}")
    except ResetError:
        raise
    except Exception as e:  # noqa: BLE001 - ENOTTY / EINVAL on a pty
        raise ResetError(f"cannot set the modem lines of {port} ({board}): {e} (a pseudo-terminal, e.g. `rtod "
                         f"emu`'s, has none: use reset method \"link\")") from None
    finally:
        s.close()
