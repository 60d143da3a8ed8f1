"""Python wrapper of one native board (see docs/architecture.md, "Native boards").

Every ``Board`` loads a *fresh private copy* of its image's extension module:
the shared object is copied to a temporary file, loaded under the module's
real name with importlib, and the file is unlinked. A module holds exactly one
board as C++ globals (the sketch's globals are the board's state), so two
boards -- or two runs -- in one process never share firmware state.
"""

from __future__ import annotations

import collections
import importlib.machinery
import importlib.util
import itertools
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Iterable, NamedTuple

from rtod_link import native
from rtod_link.native import NativeModuleMissing, StaleFirmware

from . import native as _sketch_list  # noqa: F401  (its build-failure hook: a listed sketch that fails leaves the list)
from .images import IMAGES, is_sketch_image

__all__ = [
    "BUILD_COMMAND",
    "Board",
    "PinEvent",
    "PinState",
    "Step",
    "TxByte",
    "Datagram",
    "NativeModuleMissing",
    "StaleFirmware",
    "KIND_LEVEL",
    "KIND_PWM",
    "KIND_MODE",
    "MODE_INPUT",
    "MODE_OUTPUT",
    "MODE_INPUT_PULLUP",
    "MODE_INPUT_PULLDOWN",
    "WL_IDLE_STATUS",
    "WL_NO_SSID_AVAIL",
    "WL_CONNECTED",
    "WL_CONNECT_FAILED",
    "WL_CONNECTION_LOST",
    "WL_DISCONNECTED",
    "WL_NO_SHIELD",
]

BUILD_COMMAND = native.REBUILD_HINT

# pin event kinds
KIND_LEVEL = 0
KIND_PWM = 1
KIND_MODE = 2
# rig pin-mode codes (board independent)
MODE_INPUT = 0
MODE_OUTPUT = 1
MODE_INPUT_PULLUP = 2
MODE_INPUT_PULLDOWN = 3
# wl_status_t (arduino-esp32)
WL_IDLE_STATUS = 0
WL_NO_SSID_AVAIL = 1
WL_CONNECTED = 3
WL_CONNECT_FAILED = 4
WL_CONNECTION_LOST = 5
WL_DISCONNECTED = 6
WL_NO_SHIELD = 255


class PinEvent(NamedTuple):
    t_ns: int
    pin: int
    kind: int  # KIND_LEVEL, KIND_PWM, KIND_MODE
    value: int


class PinState(NamedTuple):
    mode: int  # MODE_*
    out_level: int
    pwm: int  # duty 0..255 while PWM is on, else 0
    in_level: int  # external level (pull-up level when undriven)


class Step(NamedTuple):
    """What `Board.step` returns: the board's clock, whether it stopped early
    on a watched pin, and what it put out meanwhile."""

    now_ns: int
    stopped: bool  # a watched pin changed (at now_ns); else now_ns is the target
    pin_events: list  # [PinEvent] since the last take
    uart_tx: bytes  # the port's TX bytes since the last take (b"" without a port)


class TxByte(NamedTuple):
    t_ns: int  # end of the stop bit
    byte: int


class Datagram(NamedTuple):
    t_ns: int
    src_port: int
    dst_ip: str
    dst_port: int
    payload: bytes


_counter = itertools.count()

# Copies loaded ahead and never run (`preload`): a sweep's warmed template
# process (tools/rtod_tools/sweep/warm.py) loads them once and forks a process
# per run, whose Boards take them from here: a copy as fresh as a new load,
# without copying and linking the shared object again for every run.
_preloaded: dict[tuple, list] = {}
#: (image, module_file) -> copies this process has asked for: what a rig loads
loads: collections.Counter = collections.Counter()


def _pool_key(image: str, module_file) -> tuple:
    return (image, None if module_file is None else os.fspath(Path(module_file).resolve()))


def preload(image: str, module_file: str | os.PathLike | None = None, n: int = 1) -> None:
    """Load `n` private copies now, for the next `load_module` calls of the
    same image (and module file) to take instead of loading their own (the
    built module checked against the sources once for all n)."""
    pool = _preloaded.setdefault(_pool_key(image, module_file), [])
    if n <= 0:
        return
    name, origin, manifest = _origin(image, module_file)
    for _ in range(n):
        pool.append(_load_copy(name, origin, manifest))


def preloaded() -> int:
    """How many preloaded copies are left to take."""
    return sum(len(v) for v in _preloaded.values())


def load_module(image: str, module_file: str | os.PathLike | None = None):
    """Load a fresh private copy of the image's native module, after checking
    that it was built from the current sources (rtod_link.native); or, with
    `module_file`, of that built module (a firmware variant built from
    another sketch folder: rtod_emu.native.build_variant), under the image
    name its manifest gives. A copy `preload`ed before is taken first."""
    key = _pool_key(image, module_file)
    loads[key] += 1
    pool = _preloaded.get(key)
    if pool:
        return pool.pop()
    return _load_module_now(image, module_file)


def _load_module_now(image: str, module_file: str | os.PathLike | None = None):
    return _load_copy(*_origin(image, module_file))


def _origin(image: str, module_file: str | os.PathLike | None = None) -> tuple[str, Path, dict | None]:
    """(image name, built module, its manifest) to load a copy of, checked
    fresh against the tree (rtod_emu.native), or the given module file."""
    if module_file is not None:
        origin = Path(module_file)
        manifest = native.read_manifest(origin)
        if not origin.is_file() or manifest is None:
            raise NativeModuleMissing(f"{origin}: not a native board module with a manifest beside it")
        return manifest["image"], origin, manifest
    if image not in IMAGES and not is_sketch_image(image):
        raise ValueError(f"unknown image {image!r}; known: {', '.join(IMAGES)} "
                         "(or a sketch folder's image: rtod_emu.sketch)")
    origin, manifest = native.locate(image)
    return image, origin, manifest


def _load_copy(image: str, origin: Path | None = None, manifest: dict | None = None):
    """A private copy of module rtod_emu._<image> (a firmware image, or the
    simavr board), checked fresh against the tree first (or the given
    module file and its manifest)."""
    if origin is None:
        origin, manifest = native.locate(image)
    fullname = f"rtod_emu._{image}"
    suffix = next((s for s in importlib.machinery.EXTENSION_SUFFIXES if str(origin).endswith(s)), ".so")
    fd, tmp = tempfile.mkstemp(prefix=f"rtod_{image}_{os.getpid()}_{next(_counter)}_", suffix=suffix)
    os.close(fd)
    try:
        shutil.copyfile(origin, tmp)
        loader = importlib.machinery.ExtensionFileLoader(fullname, tmp)
        spec = importlib.util.spec_from_file_location(fullname, tmp, loader=loader)
        mod = importlib.util.module_from_spec(spec)
        loader.exec_module(mod)
    finally:
        try:
            os.unlink(tmp)
        except OSError:
            pass
    embedded = getattr(mod, "MODULE_HASH", None)
    if manifest and embedded is not None and manifest.get("module_hash") != embedded:
        raise native.StaleFirmware(image, [], f"{origin} does not match the manifest beside it")
    return mod


class Board:
    """One emulated board running one firmware image in virtual time (ns).

    core="native" (default): the image compiled with the rig's Arduino core;
    core="simavr": a Romeo image's AVR ELF (the file that gets flashed) on
    libsimavr (rtod_emu.simavr, emu/simavr), with the same methods. The
    simavr board has no call costs (it runs instructions), no fast-forward
    and no WiFi."""

    def __init__(self, image: str, *, name: str | None = None, costs: dict | None = None, core: str = "native",
                 module_file: str | os.PathLike | None = None):
        from . import simavr

        if core not in simavr.CORES:
            raise ValueError(f"unknown core {core!r}; cores: {', '.join(simavr.CORES)}")
        self.core = core
        self.elf = None
        if core == "simavr":
            if module_file is not None:
                raise ValueError("module_file is a native build; the simavr core runs an image's AVR ELF")
            self.image = image
            self.elf, self._elf_manifest = simavr.ensure_elf(image)
            self._m = _load_copy("simavr")
            self._m.load(str(self.elf), image)
            push = simavr.symbol_address(self.elf, simavr.MAXHITS_PUSH)
            if push is not None:   # the decision-margin probe (take_observations)
                self._m.set_obs_probes([push])
            self.firmware_id = int(self._elf_manifest.get("firmware_id32", 0))
        else:
            self._m = load_module(image, module_file)
            self.image = self._m.IMAGE if module_file is not None else image
            self.firmware_id = int(getattr(self._m, "FIRMWARE_ID", 0))   # what the firmware reports
        self.name = name or self.image
        # the driving loop's records built as these types in the module (emu/core/drive_calls.h)
        self._m.set_result_types(PinEvent, Step)
        self.board = self._m.BOARD  # "ROMEO" or "HUZZAH32"
        self.num_pins = self._m.NUM_PINS
        self.num_uarts = self._m.NUM_UARTS
        if costs:
            self.set_costs(costs)

    def __repr__(self) -> str:
        return f"<Board {self.name!r} image={self.image} {self.board} core={self.core} t={self.now_ns} ns>"

    @property
    def module(self):
        """The private native module (free functions)."""
        return self._m

    @property
    def manifest(self) -> dict:
        """What this module was built from (firmware/build_id.py)."""
        import json

        if self.core == "simavr":
            return dict(self._elf_manifest)
        return json.loads(getattr(self._m, "MANIFEST", "{}") or "{}")

    @property
    def link_key(self) -> bytes | None:
        """The datagram key this image was built with (its RTOD_LINK_KEY
        define, as a secrets.h would set it), or None."""
        for d in self.manifest.get("defines", []):
            name, _, value = d.partition("=")
            if name == "RTOD_LINK_KEY" and len(value) >= 2 and value[0] == value[-1] == '"':
                return value[1:-1].encode() or None
        return None

    # -- time -------------------------------------------------------------
    @property
    def now_ns(self) -> int:
        return self._m.now_ns()

    def run_until(self, t_ns: int) -> bool:
        """Run until the clock reaches t_ns; True if stopped early on a watched pin."""
        return bool(self._m.run_until(int(t_ns)))

    def run_for(self, dt_ns: int) -> bool:
        return self.run_until(self.now_ns + int(dt_ns))

    def step(self, t_ns: int, uart_port: int = -1) -> Step:
        """One step of a driving loop, in one native call: `run_until(t_ns)`,
        then `take_pin_events()` and (uart_port >= 0) that port's TX bytes as
        `uart_take_tx_bytes(uart_port)` gives them. A loop to the next watched edge::

            now, stopped, events, tx = board.step(target, 0)
        """
        return self._m.step(t_ns, uart_port)

    # -- pins -------------------------------------------------------------
    def set_watch(self, pin: int, on: bool = True) -> None:
        self._m.set_watch(pin, on)

    def drive_pin(self, pin: int, t_ns: int, level: int) -> None:
        """An external edge at t_ns (level: truthy = HIGH)."""
        self._m.drive_pin(pin, t_ns, level)

    def drive_pulse(self, pin: int, t_ns: int, width_ns: int, level: int = 1) -> None:
        """Two edges: to `level` at t_ns, back at t_ns + width_ns."""
        self._m.drive_pulse(pin, t_ns, width_ns, level)

    def drive_analog(self, pin: int, value: int) -> None:
        self._m.drive_analog(pin, int(value))

    # bits of pending_outputs()
    OUT_PINS = 0x1
    OUT_UDP = 0x100

    @staticmethod
    def out_uart(port: int) -> int:
        return 2 << port

    def pending_outputs(self) -> int:
        """Which take_* calls have something: bit 0 pin events, bit 1+port
        UART TX on that port, bit 8 UDP datagrams (one cheap call)."""
        return self._m.pending_outputs()

    def uart_baud(self, port: int) -> int:
        return self._m.uart_baud(port)

    def take_pin_events(self) -> list[PinEvent]:
        return self._m.take_pin_events()

    def take_observations(self) -> list[tuple[int, int, int, int, int]]:
        """(t_ns, point, a, b, c) of the firmware's decision inputs since the
        last call (rtod_emu.decisions): native, from the sketch's observation
        hook (firmware/romeo_ble/observe.h); simavr, from the probe at
        MaxHits::push's entry (m in r22:r23, this in r24:r25: hits_ at
        this+3, first_ at this+4), the same three values."""
        from .decisions import OBS_MAXHITS

        if self.core == "simavr":
            out = []
            for cycle, _, regs, mem in self._m.take_obs_hits():
                out.append((cycle * 125 // 2, OBS_MAXHITS, regs[4] | regs[5] << 8, mem[4] | mem[5] << 8, mem[3]))
            return out
        take = getattr(self._m, "take_observations", None)   # a module built before the hook: none
        return [tuple(o) for o in take()] if take is not None else []

    def pin_state(self, pin: int) -> PinState:
        return PinState(*self._m.pin_state(pin))

    # -- uart -------------------------------------------------------------
    def uart_inject(self, port: int, items: Iterable[tuple[int, int]]) -> None:
        self._m.uart_inject(port, [(int(t), int(b)) for t, b in items])

    def uart_inject_bytes(self, port: int, t0_ns: int, data: bytes, byte_ns: int) -> None:
        """Bytes back to back: the first stop bit ends at t0_ns, then every byte_ns."""
        self.uart_inject(port, [(t0_ns + i * byte_ns, b) for i, b in enumerate(data)])

    def uart_take_tx(self, port: int, until_ns: int = -1) -> list[TxByte]:
        return [TxByte(*x) for x in self._m.uart_take_tx(port, int(until_ns))]

    def uart_take_tx_bytes(self, port: int, until_ns: int = -1) -> bytes:
        return bytes(b for _, b in self._m.uart_take_tx(port, int(until_ns)))

    def uart_info(self, port: int) -> dict[str, Any]:
        return self._m.uart_info(port)

    # -- wifi / udp -------------------------------------------------------
    def udp_inject(self, t_ns: int, src_ip: str, src_port: int, dst_port: int, payload: bytes) -> None:
        self._m.udp_inject(int(t_ns), src_ip, src_port, dst_port, bytes(payload))

    def udp_take_tx(self) -> list[Datagram]:
        return [Datagram(*d) for d in self._m.udp_take_tx()]

    def wifi_set_link(self, up: bool, ip: str = "", status: int = -1) -> None:
        self._m.wifi_set_link(bool(up), ip, int(status))

    def wifi_info(self) -> dict[str, Any]:
        return self._m.wifi_info()

    # -- core -------------------------------------------------------------
    # -- the libraries' board-side models (ROMEO; emu/core/libraries/README.md)
    def eeprom_get(self) -> bytes:
        """The EEPROM cells (1024 bytes, erased cells 0xFF)."""
        return self._m.eeprom_get()

    def eeprom_set(self, data: bytes) -> None:
        """Set the EEPROM cells (shorter data: the rest erased)."""
        self._m.eeprom_set(bytes(data))

    def i2c_attach(self, addr: int, regs: bytes) -> None:
        """A register-map I2C device at ``addr`` with these initial registers."""
        self._m.i2c_attach(int(addr), bytes(regs))

    def i2c_regs(self, addr: int) -> bytes:
        return self._m.i2c_regs(int(addr))

    def i2c_set_regs(self, addr: int, offset: int, data: bytes) -> None:
        self._m.i2c_set_regs(int(addr), int(offset), bytes(data))

    def i2c_info(self) -> dict[str, Any]:
        return self._m.i2c_info()

    def spi_queue_miso(self, data: bytes) -> None:
        """The SPI device's next answers (none queued: MISO = MOSI)."""
        self._m.spi_queue_miso(bytes(data))

    def spi_take_mosi(self) -> bytes:
        return self._m.spi_take_mosi()

    def stats(self) -> dict[str, Any]:
        return self._m.stats()

    def set_costs(self, costs: dict[str, int] | None = None, **kw: int) -> None:
        d = dict(costs or {})
        d.update(kw)
        self._m.set_costs({k: int(v) for k, v in d.items()})

    def get_costs(self) -> dict[str, int]:
        return self._m.get_costs()

    def set_config(self, config: dict[str, int] | None = None, **kw: int) -> None:
        d = dict(config or {})
        d.update(kw)
        self._m.set_config({k: int(v) for k, v in d.items()})
