"""`--rig-env bench.toml`: the bench in one file, validated.

    [robot]
    address = "192.168.4.1:8888"     # the HUZZAH32's UDP address
    bind = "0.0.0.0:8889"            # where the host listens

    [console.huzzah32]               # the HUZZAH32's USB console (optional)
    port = "/dev/ttyUSB0"
    baud = 115200
    [console.romeo]                  # the Romeo's USB port (optional: modem-line reset, flashing)
    port = "/dev/ttyACM0"
    baud = 115200

    [reset]
    method = "link"                  # link | modem-lines | none
    settle_s = 2.0                   # modem-lines: boot time before the link check

    [power]
    method = "none"                  # none | shell
    off = "usbrelay BENCH_1=0"       # shell: the command that reaches each state
    on = "usbrelay BENCH_1=1"
    settle_s = 3.0                   # after `on`, before the boards are asked anything

    [images]                         # the firmware under test on each board
    romeo = "romeo_ble_test"         # an image name, a sketch folder, or an ELF/hex/bin to flash
    huzzah32 = "huzzah32"

    [flash]
    command = "rtod flash {board} --image {image} --port {port}"

Every key is checked: an unknown key, a wrong type or a bad value is one
error naming the key (`BenchFileError`, shown by pytest as a usage error).
Relative paths (images, the file itself) are resolved against the bench
file's folder.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

RESET_METHODS = ("link", "modem-lines", "none")
POWER_METHODS = ("none", "shell")
BOARDS = ("romeo", "huzzah32")
DEFAULT_FLASH = "rtod flash {board} --image {image}{port_arg}"

# key -> type (or a nested table); what the file may hold, nothing else
_CONSOLE = {"port": str, "baud": int}
SCHEMA: dict = {
    "robot": {"address": str, "bind": str},
    "console": {"huzzah32": _CONSOLE, "romeo": _CONSOLE},
    "reset": {"method": str, "settle_s": (int, float)},
    "power": {"method": str, "off": str, "on": str, "settle_s": (int, float)},
    "images": {"romeo": str, "huzzah32": str},
    "flash": {"command": str},
}


class BenchFileError(ValueError):
    pass


@dataclass
class BenchEnv:
    """The bench file's content (defaults where it is silent)."""
    source: str = "<defaults>"
    robot: tuple[str, int] | None = None
    bind: tuple[str, int] | None = None
    consoles: dict[str, tuple[str, int]] = field(default_factory=dict)   # board -> (port, baud)
    reset: str = "link"
    reset_settle_s: float = 2.0
    power: str = "none"
    power_commands: dict[str, str] = field(default_factory=dict)         # "off" / "on" -> shell command
    power_settle_s: float = 3.0
    images: dict[str, str] = field(default_factory=dict)                 # board -> image
    flash_command: str | None = None

    def flash_command_for(self, board: str, image: str) -> str:
        """The shell command that flashes `image` into `board`."""
        port = self.consoles.get(board, (None, 0))[0]
        tmpl = self.flash_command or DEFAULT_FLASH
        return tmpl.format(board=board, image=image, port=port or "", port_arg=f" --port {port}" if port else "")


def _check(table: dict, schema: dict, where: str, src: str) -> None:
    for k, v in table.items():
        key = f"{where}{k}"
        if k not in schema:
            known = ", ".join(sorted(schema))
            raise BenchFileError(f"{src}: unknown key {key!r} (known{' in ' + where.rstrip('.') if where else ''}: "
                                 f"{known})")
        want = schema[k]
        if isinstance(want, dict):
            if not isinstance(v, dict):
                raise BenchFileError(f"{src}: {key} must be a table ([{key}])")
            _check(v, want, key + ".", src)
        elif isinstance(v, bool) or not isinstance(v, want):
            names = want.__name__ if isinstance(want, type) else "number"
            raise BenchFileError(f"{src}: {key} must be a {'string' if want is str else names}, got {v!r}")


def _addr(v: str, key: str, src: str, allow_zero_port: bool = False) -> tuple[str, int]:
    from rtod_host.config import ConfigError, parse_addr

    try:
        return parse_addr(v, key, allow_zero_port=allow_zero_port)
    except ConfigError as e:
        raise BenchFileError(f"{src}: {e}") from None


def _image(v: str, base: Path) -> str:
    """An image name stays a name; a path (has a slash or a suffix) is made absolute."""
    if "/" in v or v.startswith(".") or Path(v).suffix in (".elf", ".hex", ".bin"):
        return str((base / Path(v).expanduser()).resolve())
    return v


def load(path: str | Path) -> BenchEnv:
    p = Path(path).expanduser()
    src = str(path)
    try:
        data = tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise BenchFileError(f"--rig-env {src}: no such file") from None
    except OSError as e:
        raise BenchFileError(f"--rig-env {src}: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise BenchFileError(f"{src}: not valid TOML: {e}") from None
    _check(data, SCHEMA, "", src)
    base = p.resolve().parent
    env = BenchEnv(source=str(p.resolve()))
    r = data.get("robot", {})
    if "address" in r:
        env.robot = _addr(r["address"], "robot.address", src)
    if "bind" in r:
        env.bind = _addr(r["bind"], "robot.bind", src, allow_zero_port=True)
    for board, c in data.get("console", {}).items():
        if "port" not in c:
            raise BenchFileError(f"{src}: console.{board} needs a port")
        baud = c.get("baud", 115200)
        if baud <= 0:
            raise BenchFileError(f"{src}: console.{board}.baud must be > 0, got {baud}")
        env.consoles[board] = (c["port"], baud)
    rs = data.get("reset", {})
    env.reset = rs.get("method", env.reset)
    if env.reset not in RESET_METHODS:
        raise BenchFileError(f"{src}: reset.method must be one of {', '.join(RESET_METHODS)}, got {env.reset!r}")
    if env.reset == "modem-lines" and not env.consoles:
        raise BenchFileError(f"{src}: reset.method = \"modem-lines\" needs a [console.romeo] or [console.huzzah32] "
                             f"port (the lines are on the boards' USB ports)")
    env.reset_settle_s = float(rs.get("settle_s", env.reset_settle_s))
    pw = data.get("power", {})
    env.power = pw.get("method", env.power)
    if env.power not in POWER_METHODS:
        raise BenchFileError(f"{src}: power.method must be one of {', '.join(POWER_METHODS)}, got {env.power!r}")
    env.power_commands = {k: pw[k] for k in ("off", "on") if k in pw}
    if env.power == "shell" and set(env.power_commands) != {"off", "on"}:
        missing = sorted({"off", "on"} - set(env.power_commands))
        raise BenchFileError(f"{src}: power.method = \"shell\" needs power.{' and power.'.join(missing)}")
    if env.power == "none" and env.power_commands:
        raise BenchFileError(f"{src}: power.{sorted(env.power_commands)[0]} is given but power.method is \"none\"")
    env.power_settle_s = float(pw.get("settle_s", env.power_settle_s))
    for k in ("reset", "power"):
        s = data.get(k, {}).get("settle_s")
        if s is not None and s < 0:
            raise BenchFileError(f"{src}: {k}.settle_s must be >= 0, got {s}")
    env.images = {b: _image(v, base) for b, v in data.get("images", {}).items()}
    env.flash_command = data.get("flash", {}).get("command")
    if env.flash_command is not None:
        try:
            env.flash_command.format(board="romeo", image="x", port="p", port_arg="")
        except (KeyError, IndexError, ValueError) as e:
            raise BenchFileError(f"{src}: flash.command: unknown placeholder {e} (known: {{board}}, {{image}}, "
                                 f"{{port}}, {{port_arg}})") from None
    return env
