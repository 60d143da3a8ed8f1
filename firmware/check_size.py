#!/usr/bin/env python3
"""Size check of an AVR image: flash = .text + .data, static RAM = .data + .bss.

Prints e.g. `romeo_ble: flash 5234/32256 B (16%), RAM 412/1536 B (27%)` and
exits 1 when either limit is exceeded (32256 B = 32 KiB minus the 512 B
bootloader; 1536 B of the 2 KiB SRAM leaves 512 B for the stack).
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys


def section_sizes(elf: str, size_tool: str = "avr-size") -> dict[str, int]:
    out = subprocess.run([size_tool, "-A", elf], check=True, capture_output=True, text=True).stdout
    sizes: dict[str, int] = {}
    for line in out.splitlines():
        m = re.match(r"^(\.\S+)\s+(\d+)\s+\d+", line)
        if m:
            sizes[m.group(1)] = int(m.group(2))
    return sizes


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("elf")
    ap.add_argument("--name", default=None)
    ap.add_argument("--flash-max", type=int, default=32256)
    ap.add_argument("--ram-max", type=int, default=1536)
    ap.add_argument("--size-tool", default="avr-size")
    args = ap.parse_args(argv)
    s = section_sizes(args.elf, args.size_tool)
    text, data, bss = s.get(".text", 0), s.get(".data", 0), s.get(".bss", 0)
    flash, ram = text + data, data + bss
    name = args.name or args.elf
    # one write(2) of the whole line: a parallel make runs one check per
    # image on the same pipe, and print's text and newline as two writes (an
    # unbuffered stdout) interleaved two images' lines
    line = (f"{name}: flash {flash}/{args.flash_max} B ({100 * flash // args.flash_max}%), "
            f"RAM {ram}/{args.ram_max} B ({100 * ram // args.ram_max}%)\n")
    sys.stdout.flush()
    os.write(sys.stdout.fileno(), line.encode())
    ok = True
    if flash > args.flash_max:
        print(f"{name}: FAIL flash {flash} B exceeds {args.flash_max} B", file=sys.stderr)
        ok = False
    if ram > args.ram_max:
        print(f"{name}: FAIL static RAM {ram} B exceeds {args.ram_max} B", file=sys.stderr)
        ok = False
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
