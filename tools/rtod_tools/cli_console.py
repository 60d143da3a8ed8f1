"""`rtod console PORT`: watch a serial port of the robot, decoded live.

The Romeo's UART carries binary rtod_link frames (docs/protocol.md), which a
terminal shows as noise; this decodes them, one line per frame:

    rtod console /dev/pts/7                 # the emulated Romeo's UART (`rtod emu` prints the pty)
    rtod console /dev/ttyUSB1 --baud 38400  # a USB-serial adapter tapping the real Romeo's TX
    rtod console /dev/ttyUSB0 --text --baud 115200   # the HUZZAH32's console: lines with a time stamp

PORT is anything pyserial opens (a device, a pty, or a URL such as
rfc2217://host:port). Stops on Ctrl-C, SIGTERM or --duration, then prints
the decoder's counters (frames, bad CRC, bad header, bytes skipped).
"""
from __future__ import annotations

import argparse
import sys
import time


def register(sub) -> None:
    p = sub.add_parser("console", help="decode the Romeo's UART frames (or show console text) live from a serial port",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("port", help="serial device, pty or pyserial URL")
    p.add_argument("--baud", type=int, default=38400, help="baud rate [38400, the link UART]")
    p.add_argument("--text", action="store_true", help="show text lines instead of decoding frames")
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.set_defaults(func=run)


def format_message(t_s: float, m) -> str:
    from rtod_link.protocol import MsgType, ProtocolError, unpack_payload

    name = MsgType(m.type).name if m.type in MsgType._value2member_map_ else f"0x{m.type:02x}"
    try:
        values = unpack_payload(m.type, m.payload)
        body = " ".join(str(v) for v in values)
    except ProtocolError as e:
        body = f"payload {m.payload.hex()} ({e.reason})"
    return f"{t_s:10.3f}  {name:14s} seq {m.seq:3d}  {body}"


def run(args: argparse.Namespace) -> int:
    import serial  # pyserial

    from rtod_link.protocol import FrameDecoder
    from rtod_link.signals import stop_on_signals

    if args.duration is not None and not args.duration > 0:
        print("rtod console: --duration must be > 0", file=sys.stderr)
        return 2
    try:
        port = serial.serial_for_url(args.port, baudrate=args.baud, timeout=0.1)
    except (serial.SerialException, OSError, ValueError) as e:
        print(f"rtod console: cannot open {args.port}: {e}", file=sys.stderr)
        return 2
    dec = FrameDecoder()
    stop = {"flag": False}
    t0 = time.monotonic()
    end = None if args.duration is None else t0 + args.duration
    text = b""
    n = 0
    with stop_on_signals(lambda _s: stop.update(flag=True)):
        try:
            while not stop["flag"] and (end is None or time.monotonic() < end):
                try:
                    chunk = port.read(4096)
                except (serial.SerialException, OSError) as e:
                    print(f"rtod console: {args.port}: {e}", file=sys.stderr)
                    break
                if not chunk:
                    continue
                now = time.monotonic() - t0
                if args.text:
                    text += chunk
                    while b"\n" in text:
                        line, _, text = text.partition(b"\n")
                        print(f"{now:10.3f}  {line.decode(errors='replace').rstrip()}", flush=True)
                        n += 1
                    continue
                for m in dec.feed(chunk):
                    print(format_message(now, m), flush=True)
                    n += 1
        except KeyboardInterrupt:
            pass
        finally:
            port.close()
    if args.text:
        print(f"rtod console: {n} lines", file=sys.stderr)
    else:
        print(f"rtod console: {n} frames decoded (bad crc {dec.bad_crc}, bad header {dec.bad_header}, "
              f"bytes skipped {dec.skipped})", file=sys.stderr)
    return 0
