"""`rtod flash`: build (if needed) and flash the robot's boards.

    rtod flash romeo    [--port P] [--image romeo_ble|romeo_ble_test] [--dry-run]
    rtod flash huzzah32 [--port P] [--dry-run]
    rtod flash romeo --image IMAGE --emu SOCKET    (the emulated robot of `rtod emu --flash-socket SOCKET`)

The Romeo BLE image is built with `make -C firmware` (avr-gcc) and flashed
with avrdude through the board's bootloader. The HUZZAH32 sketch is compiled
and uploaded with arduino-cli and the esp32 core (not installable on CI/dev
machines here; see firmware/README.md). The serial port is found by USB
VID:PID unless --port is given. Every command is printed before it runs;
--dry-run prints only. Exit codes: 0 done, 2 setup problem (no board, no
tool, no firmware tree), else the failing tool's code.
"""
from __future__ import annotations

import argparse
import os
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

try:
    from serial.tools import list_ports
except ImportError:  # pragma: no cover - pyserial is a dependency
    list_ports = None

EXIT_SETUP = 2

# USB serial bridges of each board (VID, PID) -> description.
ROMEO_USB_IDS: dict[tuple[int, int], str] = {
    (0x2341, 0x0043): "Arduino Uno (ATmega16U2)",
    (0x2341, 0x0001): "Arduino Uno (ATmega8U2)",
    (0x2341, 0x0243): "Arduino Uno R3 (ATmega16U2)",
    (0x2A03, 0x0043): "Arduino Uno (ATmega16U2, arduino.org)",
    (0x3343, 0x0043): "DFRobot (ATmega16U2)",
    (0x1A86, 0x7523): "CH340",
    (0x1A86, 0x5523): "CH341",
    (0x0403, 0x6001): "FTDI FT232R",
    (0x0403, 0x6015): "FTDI FT231X",
}
HUZZAH32_USB_IDS: dict[tuple[int, int], str] = {
    (0x10C4, 0xEA60): "Silicon Labs CP2104 (HUZZAH32)",
}

ROMEO_IMAGES = ("romeo_ble", "romeo_ble_test")
HUZZAH32_FQBN = "esp32:esp32:featheresp32"


class FlashError(Exception):
    """A setup problem with a message for the user (exit code 2)."""


@dataclass(frozen=True)
class Port:
    device: str
    vid: int | None
    pid: int | None
    description: str

    def label(self) -> str:
        ids = f"{self.vid:04x}:{self.pid:04x}" if self.vid is not None and self.pid is not None else "no USB id"
        return f"{self.device} [{ids}] {self.description}"


def find_repo(start: Path | None = None) -> Path:
    """The checkout holding firmware/avr.mk: $RTOD_REPO, the current
    directory or one of its parents, or the tree this file lives in."""
    env = os.environ.get("RTOD_REPO")
    candidates: list[Path] = [Path(env)] if env else []
    here = (start or Path.cwd()).resolve()
    candidates += [here, *here.parents, *Path(__file__).resolve().parents]
    for c in candidates:
        if (c / "firmware" / "avr.mk").is_file():
            return c
    raise FlashError("cannot find the firmware tree (firmware/avr.mk): run from the repository or set RTOD_REPO")


def serial_ports() -> list[Port]:
    if list_ports is None:
        raise FlashError("pyserial is not installed (pip install pyserial)")
    return [Port(p.device, p.vid, p.pid, p.description or "") for p in list_ports.comports()]


def pick_port(board: str, ids: dict[tuple[int, int], str], explicit: str | None, dry_run: bool = False) -> str:
    if explicit:
        return explicit
    ports = serial_ports()
    found = [p for p in ports if p.vid is not None and (p.vid, p.pid) in ids]
    seen = "\n".join(f"  {p.label()}" for p in ports) or "  (none)"
    if not found and dry_run:
        print(f"note: no {board} found on USB; the commands below use <PORT> (pass --port)", file=sys.stderr)
        return "<PORT>"
    if not found:
        wanted = ", ".join(f"{v:04x}:{p:04x} {d}" for (v, p), d in ids.items())
        raise FlashError(f"no {board} found on USB (looked for {wanted}).\nSerial ports seen:\n{seen}\n"
                         f"Attach the board or pass --port.")
    if len(found) > 1:
        lst = "\n".join(f"  {p.label()}" for p in found)
        raise FlashError(f"several possible {board} ports:\n{lst}\nChoose one with --port.")
    p = found[0]
    print(f"{board}: using {p.label()}")
    return p.device


def need_tool(name: str, hint: str, dry_run: bool) -> str:
    path = shutil.which(name)
    if path:
        return name
    if dry_run:
        print(f"note: {name} not found on PATH ({hint})", file=sys.stderr)
        return name
    raise FlashError(f"{name} not found on PATH: {hint}")


def run(cmd: list[str], dry_run: bool, cwd: Path | None = None) -> int:
    print(("(dry run) " if dry_run else "$ ") + shlex.join(cmd), flush=True)
    if dry_run:
        return 0
    try:
        return subprocess.run(cmd, cwd=cwd).returncode
    except FileNotFoundError as e:
        raise FlashError(f"cannot run {cmd[0]}: {e}") from None


def _build_id(repo: Path):
    from rtod_link.native import build_id_module

    return build_id_module(repo)


def write_id_header(repo: Path, image: str, sketch: str, defines: list[str], out: Path, dry_run: bool) -> int:
    """rtod_build_id.h for a build outside the rig's own build files; returns the id."""
    bid = _build_id(repo)
    m = bid.identity(repo, image, sketch, defines, native=False)
    if not dry_run:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(bid.header_text(m))
    return m["firmware_id32"]


def avr_firmware_id(repo: Path, image: str) -> int:
    """The firmware id of the ELF `make` just built, checked against the
    tree (a stale ELF would make the bench check meaningless)."""
    import json

    manifest = repo / "firmware" / "build" / image / f"{image}.manifest.json"
    try:
        m = json.loads(manifest.read_text())
    except (OSError, ValueError) as e:
        raise FlashError(f"no manifest beside the ELF ({manifest}: {e}); run make -C firmware") from None
    now = _build_id(repo).identity(repo, image, m.get("sketch_dir", ""), m.get("defines", []), native=False)
    if m.get("firmware_id") != now["firmware_id"]:
        raise FlashError(f"{manifest} does not match the sources (firmware id {m.get('firmware_id32', 0):08x} vs "
                         f"{now['firmware_id32']:08x}): rebuild with make -C firmware {image}")
    return int(now["firmware_id32"])


def flash_romeo(args: argparse.Namespace) -> int:
    image = args.image
    if image not in ROMEO_IMAGES:
        raise FlashError(f"--image must be one of {', '.join(ROMEO_IMAGES)} for a real Romeo, got {image!r}")
    repo = find_repo()
    fw = repo / "firmware"
    port = pick_port("Romeo BLE", ROMEO_USB_IDS, args.port, args.dry_run)
    need_tool("make", "install make, gcc-avr, avr-libc and arduino-core-avr", args.dry_run)
    avrdude = need_tool("avrdude", "apt-get install avrdude", args.dry_run)
    rc = run(["make", "-C", str(fw), image], args.dry_run)
    if rc != 0:
        return rc
    hexfile = fw / "build" / image / f"{image}.hex"
    if not args.dry_run and not hexfile.is_file():
        raise FlashError(f"build produced no {hexfile}")
    if not args.dry_run:
        print(f"{image}: firmware id {avr_firmware_id(repo, image):08x} (the Romeo reports it in TLM_IDENT)")
    return run([avrdude, "-p", "atmega328p", "-c", "arduino", "-P", port, "-b", "115200",
                "-U", f"flash:w:{hexfile}:i"], args.dry_run)


def flash_huzzah32(args: argparse.Namespace) -> int:
    if getattr(args, "image", "huzzah32") != "huzzah32":
        raise FlashError(f"--image: the HUZZAH32's sketch is huzzah32 (firmware/huzzah32), got {args.image!r}")
    repo = find_repo()
    fw = repo / "firmware"
    port = pick_port("HUZZAH32", HUZZAH32_USB_IDS, args.port, args.dry_run)
    cli = need_tool("arduino-cli", "install arduino-cli and the esp32 core "
                    "(arduino-cli core install esp32:esp32); see firmware/README.md", args.dry_run)
    if not (fw / "huzzah32" / "secrets.h").exists():
        print("note: firmware/huzzah32/secrets.h not found: building with the defaults "
              "(open AP 'robot_control'; copy secrets.h.template to set a password)", file=sys.stderr)
    # the firmware id header (firmware/build_id.py) goes on the include path
    gen = fw / "build" / "huzzah32" / "gen"
    fid = write_id_header(repo, "huzzah32", "firmware/huzzah32", [], gen / "rtod_build_id.h", args.dry_run)
    print(f"huzzah32: firmware id {fid:08x} (the bridge reports it in BRIDGE_IDENT)")
    rc = run([cli, "compile", "--fqbn", HUZZAH32_FQBN, str(fw / "huzzah32"), "--library", str(fw / "rtod_link"),
              "--build-property", f"compiler.cpp.extra_flags=-I{gen}"], args.dry_run)
    if rc != 0:
        return rc
    return run([cli, "upload", "-p", port, "--fqbn", HUZZAH32_FQBN, str(fw / "huzzah32")], args.dry_run)


EMU_FLASH_WAIT_S = 10.0   # building a sketch folder's native module can take seconds


def flash_emulator(board: str, image: str, sock_path: str) -> int:
    """`--emu SOCKET`: ask a running `rtod emu --flash-socket SOCKET` to
    power its robot on again with `image` on the board."""
    import json
    import socket
    import tempfile

    if os.sep in image or image.startswith("."):
        image = str(Path(image).resolve())   # a sketch folder, as the emulator sees it
    with tempfile.TemporaryDirectory(prefix="rtod-flash-") as tmp:
        me = os.path.join(tmp, "answer")
        with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as s:
            s.bind(me)
            s.settimeout(EMU_FLASH_WAIT_S)
            try:
                s.sendto(json.dumps({"board": board, "image": image}).encode(), sock_path)
                answer = json.loads(s.recv(4096))
            except (FileNotFoundError, ConnectionRefusedError):
                raise FlashError(f"no rtod emu listens on {sock_path} (start it with --flash-socket)") from None
            except socket.timeout:
                raise FlashError(f"rtod emu at {sock_path} did not answer within {EMU_FLASH_WAIT_S:g} s") from None
            except OSError as e:
                raise FlashError(f"{sock_path}: {e.strerror or e}") from None
    if not answer.get("ok"):
        raise FlashError(f"rtod emu refused: {answer.get('error')}")
    print(f"{board}: flashed {answer['image']} into the emulated robot at {sock_path}, firmware id "
          f"{answer['firmware_id']} (it reports it in {'TLM' if board == 'romeo' else 'BRIDGE'}_IDENT)")
    return 0


def _main(args: argparse.Namespace) -> int:
    try:
        if getattr(args, "emu", None):
            return flash_emulator(args.board, getattr(args, "image", None) or "romeo_ble", args.emu)
        if args.board == "romeo":
            return flash_romeo(args)
        return flash_huzzah32(args)
    except FlashError as e:
        print(f"rtod flash: {e}", file=sys.stderr)
        return EXIT_SETUP


def register(subparsers) -> None:
    p = subparsers.add_parser("flash", help="build and flash the Romeo BLE or the HUZZAH32",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    boards = p.add_subparsers(dest="board", metavar="BOARD", required=True)
    r = boards.add_parser("romeo", help="Romeo BLE (ATmega328P) with avrdude")
    r.add_argument("--port", help="serial port (default: found by USB VID:PID)")
    r.add_argument("--image", default="romeo_ble",
                   help="production (romeo_ble, default) or test build (romeo_ble_test); with --emu also a "
                        "sketch folder")
    r.add_argument("--dry-run", action="store_true", help="print the commands, run nothing")
    r.add_argument("--emu", metavar="SOCKET", help="flash the emulated robot of `rtod emu --flash-socket SOCKET`")
    h = boards.add_parser("huzzah32", help="Adafruit HUZZAH32 (ESP32) with arduino-cli")
    h.add_argument("--port", help="serial port (default: the CP2104 found by USB VID:PID)")
    h.add_argument("--image", default="huzzah32", help="the bridge image (huzzah32: the sketch in firmware/huzzah32)")
    h.add_argument("--dry-run", action="store_true", help="print the commands, run nothing")
    h.add_argument("--emu", metavar="SOCKET", help="the emulated robot of `rtod emu --flash-socket SOCKET`")
    p.set_defaults(func=_main)
