"""Bench states and the transitions between them, as labgrid's strategies:

    off      the robot unpowered (power method "shell": the bench file's
             `power.off` command; with no power method it cannot be reached)
    flashed  powered, both boards run the images under test: checked by
             CMD_HELLO (BRIDGE_IDENT, TLM_IDENT); a mismatch stops the session
             with one error and the flash command, or with
             flash_if_mismatch=True is flashed and checked again
    booted   flashed, and just reset to the boot state (the bench file's
             reset method; the link reset checks it: a fresh TLM_HELLO, a
             zero ROMEO_STATUS, a new session)
    session  booted, and a test's host session open on it (what make_rig
             returns on bench: the reset runs in the test's own session, so
             t = 0 of the rig is the Romeo's fresh hello)

`transition(state)` goes there from wherever the bench is, through the
states below it; `prepare(rig)` takes a test's new rig to `session`.
Every failure is a StrategyError with one message for the user.
"""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from .benchfile import BenchEnv
from .reset import ResetError, link_reset, modem_line_reset

STATES = ("off", "flashed", "booted", "session")
FLASH_FILE_SUFFIXES = (".elf", ".hex", ".bin")


class StrategyError(RuntimeError):
    pass


def is_image_file(image: str) -> bool:
    return Path(image).suffix in FLASH_FILE_SUFFIXES


def expected_id(board: str, image: str) -> int | None:
    """The firmware id a board flashed with `image` reports: a shipped
    image or a sketch folder from the tree's builds; an ELF/hex/bin from
    the manifest the rig's build writes beside it (None: unknown, not
    checked)."""
    import json

    from rtod_tools import rig as rigmod

    if is_image_file(image):
        p = Path(image)
        for m in (p.with_suffix(".manifest.json"), p.parent / f"{p.stem}.manifest.json"):
            try:
                return int(json.loads(m.read_text())["firmware_id32"])
            except (OSError, ValueError, KeyError):
                continue
        return None
    if board == "romeo":
        if Path(image).is_dir():
            from rtod_emu.sketch import SketchError, build_sketch

            try:
                return int(build_sketch(image, "romeo")["firmware_id"], 16)
            except (SketchError, RuntimeError) as e:
                raise StrategyError(f"cannot build the sketch {image} to learn its firmware id: {e}") from None
        return rigmod.expected_firmware_ids(image)["romeo"][1]
    from rtod_link import native

    try:
        _, manifest = native.locate(image)
    except (native.NativeModuleMissing, native.StaleFirmware, native.FirmwareBuildError) as e:
        raise StrategyError(f"cannot tell which firmware {image} the tree builds: {e}") from None
    return int((manifest or {}).get("firmware_id32", 0))


class BenchStrategy:
    """States of one bench (`env`: the bench file, with the command line's
    overrides applied). `open_rig(**kw)` makes a BenchRig on it."""

    def __init__(self, env: BenchEnv, open_rig, images: dict[str, str], flash_if_mismatch: bool = False,
                 confirm_firmware: bool = True, log=None, run=subprocess.run):
        self.env = env
        self.open_rig = open_rig
        self.images = dict(images)          # board -> image under test
        self.flash_if_mismatch = flash_if_mismatch
        self.confirm_firmware = confirm_firmware
        self.state = "unknown"
        self.ids: dict[str, str] = {}       # board -> firmware id (hex) checked
        self.flashed: list[str] = []        # what the strategy flashed (commands)
        self.log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
        self._run = run

    # ---- transitions
    def transition(self, state: str) -> None:
        if state not in STATES:
            raise StrategyError(f"unknown bench state {state!r} (known: {', '.join(STATES)})")
        if state == "off":
            self._power("off")
            self.state = "off"
            return
        if self.state in ("unknown", "off") or state == "flashed":
            if self.state == "off":
                self._power("on")
            self._check_images()
            self.state = "flashed"
        if state in ("booted", "session"):
            r = self.open_rig()
            try:
                self.prepare(r)
            finally:
                r.close()
            self.state = "booted"   # the session that checked it is gone

    def prepare(self, rig) -> int:
        """Take a test's new rig (its host session just started, its start
        commands held) to `session`: images checked once, the reset, the
        fresh-state check; sets the rig's origin and lets its start commands
        go. Returns the origin (host tick)."""
        if self.state in ("unknown", "off"):
            if self.state == "off":
                self._power("on")
            self._check_images()
            self.state = "flashed"
        try:
            if self.env.reset == "modem-lines":
                self._modem_reset()
            if self.env.reset == "none":
                origin = self._wait_session(rig)
            else:
                origin = link_reset(rig)
        except ResetError as e:
            raise StrategyError(f"reset ({self.env.reset}): {e}") from None
        # what the host saw before t = 0 is the previous state's: not shown
        rig._frame_cursor = len(rig._messages)
        rig._console_cursor = len(rig.console_lines)
        if hasattr(rig, "start_schedule"):
            rig.start_schedule(origin)
        else:
            rig.origin_ms = origin
        self.state = "session"
        return origin

    def ensure_image(self, board: str, image: str) -> None:
        """A test wants `image` on `board`: checked (and flashed) once."""
        if self.images.get(board) == image:
            return
        self.images[board] = image
        if self.state not in ("unknown", "off"):
            self._check_images()

    # ---- the steps
    def _power(self, which: str) -> None:
        if self.env.power == "none":
            if which == "off":
                raise StrategyError(f"bench state 'off' needs a power method (the bench file {self.env.source} "
                                    f"has [power] method = \"none\")")
            return   # powered by hand: assumed on
        cmd = self.env.power_commands[which]
        self.log(f"rtod rig: power {which}: $ {cmd}")
        rc = self._run(cmd, shell=True).returncode
        if rc != 0:
            raise StrategyError(f"power {which} failed: `{cmd}` exited with {rc}")
        if which == "on":
            time.sleep(self.env.power_settle_s)

    def _modem_reset(self) -> None:
        for board in ("huzzah32", "romeo"):   # the bridge first: the Romeo's hello needs it up
            if board in self.env.consoles:
                port, baud = self.env.consoles[board]
                modem_line_reset(port, board, baud)
        time.sleep(self.env.reset_settle_s)

    def _wait_session(self, rig, timeout_s: float = 5.0) -> int:
        waited = 0.0
        link = rig._stack().link
        while not link.session_open:
            if waited >= timeout_s:
                raise ResetError(f"no session with the robot within {timeout_s:g} s")
            rig.run_for(0.05)
            waited += 0.05
        return rig._stack().t_ms

    def _identify(self) -> dict:
        from rtod_tools import rig as rigmod

        r = self.open_rig()
        try:
            got = r.identify()
        finally:
            r.close()
        if not got:
            robot, bind = self.env.robot, self.env.bind
            raise StrategyError(f"no answer from the robot at {robot[0]}:{robot[1]} within {rigmod.IDENT_WAIT_S:g} s "
                                f"(listening on {bind[0]}:{bind[1]}; is this PC on the robot's WiFi and the bridge "
                                f"powered?)")
        if "romeo" not in got:
            raise StrategyError("the HUZZAH32 answered but the Romeo did not (UART wiring, or the Romeo is not "
                                "running the rig's firmware)")
        return got

    def _mismatches(self, got: dict) -> list[tuple[str, str, int, int]]:
        out = []
        for board in ("romeo", "huzzah32"):
            image = self.images.get(board)
            if image is None:
                continue
            want = expected_id(board, image)
            have = got.get(board, {}).get("firmware_id")
            if have is None:
                raise StrategyError(f"the {board} did not say who it is (no "
                                    f"{'TLM' if board == 'romeo' else 'BRIDGE'}_IDENT)")
            self.ids[board] = f"{have:08x}"
            if want is not None and have != want:
                out.append((board, image, want, have))
        return out

    def _check_images(self) -> None:
        got = self._identify()
        bad = self._mismatches(got)
        if not bad:
            return
        if not self.confirm_firmware:
            self.log("rtod rig: " + self._describe(bad) + " (not checked: --rig-no-confirm-firmware)")
            return
        if not self.flash_if_mismatch:
            raise StrategyError("firmware under test is not what the robot runs: " + self._describe(bad) +
                                "; or pass --rig-flash-if-mismatch (or --rig-no-confirm-firmware)")
        for board, image, _, _ in bad:
            cmd = self.env.flash_command_for(board, image)
            self.log(f"rtod rig: flashing the {board}: $ {cmd}")
            p = self._run(cmd, shell=True)
            if p.returncode != 0:
                raise StrategyError(f"flashing the {board} failed: `{cmd}` exited with {p.returncode}")
            self.flashed.append(cmd)
        still = self._mismatches(self._identify())
        if still:
            raise StrategyError("after flashing, the robot still does not run the firmware under test: " +
                                self._describe(still))

    def _describe(self, bad) -> str:
        return "; ".join(f"the {board} runs firmware {'unknown (built outside the rig)' if have == 0 else f'{have:08x}'}"
                         f", {image} is {want:08x}: flash it with `{self.env.flash_command_for(board, image)}`"
                         for board, image, want, have in bad)


