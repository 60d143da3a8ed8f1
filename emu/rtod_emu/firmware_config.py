"""Pins and constants of the firmware, read from the sketches' config.h.

The firmware's config headers are the one place where pins and timings are
defined; the emulator reads them instead of repeating the numbers. The
headers are found next to the sources in a checkout, or in the copies the
build installs beside the native modules (`rtod_emu/fwconfig/`).
"""
from __future__ import annotations

import functools
import re
from pathlib import Path

_CONST = re.compile(r"^\s*static\s+const\s+\w+\s+(\w+)\s*=\s*([0-9xXa-fA-F]+)[uUlL]*\s*;", re.M)

_HERE = Path(__file__).resolve().parent
_SKETCHES = ("romeo_ble", "huzzah32", "romeo_multi")
# a sketch whose config.h includes another's (romeo_multi: romeo_ble's): its constants over those
_BASE = {"romeo_multi": "romeo_ble"}


def _search(sketch: str) -> list[Path]:
    """The source tree's config.h (the one the native modules are built
    from, rtod_link.native), then the copy an installed wheel carries."""
    from rtod_link.native import source_tree

    tree = source_tree()
    out = [tree / "firmware" / sketch / "config.h"] if tree is not None else []
    return out + [_HERE / "fwconfig" / f"{sketch}.h"]


class FirmwareConfigError(RuntimeError):
    pass


@functools.lru_cache(maxsize=None)
def constants(sketch: str) -> dict[str, int]:
    """`static const` integer constants of `sketch`'s config.h, by name."""
    if sketch not in _SKETCHES:
        raise FirmwareConfigError(f"unknown sketch {sketch!r}; known: {sorted(_SKETCHES)}")
    candidates = _search(sketch)
    for path in candidates:
        if path.is_file():
            text = path.read_text()
            base = dict(constants(_BASE[sketch])) if sketch in _BASE else {}
            base.update({name: int(val, 0) for name, val in _CONST.findall(text)})
            return base
    raise FirmwareConfigError(
        f"config.h of {sketch} not found (looked in {', '.join(str(p) for p in candidates)}); "
        "reinstall with `make setup`")


def constants_of_folder(folder: str | Path, like: str = "romeo_ble") -> dict[str, int]:
    """The constants of a sketch folder's own config.h (a user's variant of
    one of the rig's sketches), over those of the sketch it is `like`."""
    path = Path(folder) / "config.h"
    base = dict(constants(like))
    if path.is_file():
        base.update({name: int(val, 0) for name, val in _CONST.findall(path.read_text())})
    return base


def get(sketch: str, name: str) -> int:
    c = constants(sketch)
    try:
        return c[name]
    except KeyError:
        raise FirmwareConfigError(f"{name} is not defined in {sketch}'s config.h") from None
