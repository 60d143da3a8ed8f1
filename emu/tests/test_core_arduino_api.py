"""The Arduino API of the native core as the chips behave: String, Print,
Stream parsing, WCharacter and WMath (the AVR core's own portable sources,
emu/core/README.md), through the sketch folders in emu/tests/sketches built
and run with rtod_emu.sketch (IDE preprocessing, serialEvent included)."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from rtod_emu import native as emu_native
from rtod_link import native
from rtod_emu.sketch import build_sketch, run_sketch, sketch_image

SKETCHES = Path(__file__).resolve().parent / "sketches"
STREAM_IN = b"abc 12 -7 3.25 x,y;tail end\nK5,000;xyzabc\n"

# name -> value on both boards, AVR semantics (32-bit long, lower-case
# digits from itoa/ltoa, Print in upper case, 2 decimals by default)
COMMON = {
    "s_hex": "ff",
    "s_long_neg_hex": "ffffffff",
    "s_bin": "101",
    "s_float": "3.142",
    "s_float_default": "1.50",
    "s_char": "a",
    "s_neg": "-42",
    "s_ulong": "4000000000",
    "s_concat": "Hello, world!7",
    "s_plus": "a1b2.50",
    "s_len": "14",
    "s_index": "4,8,-1",
    "s_sub": "world",
    "s_replace": "HeLLo, worLd!7",
    "s_remove": "He, worLd!7",
    "s_upper": "HE, WORLD!7",
    "s_trim": "pad me",
    "s_cmp": "11111",
    "s_toint": "123",
    "s_tofloat": "2.50",
    "s_charat": "tbata",
    "s_flash": "from flash",
    # print(-1, HEX) is the 32-bit pattern; 1e10 > 2^32 prints "ovf" (AVR printFloat)
    "p_num": "FFFFFFFF 1.2346 ovf nan -0.50 377 flash",
    # isWhitespace is isblank: '\n' is not whitespace there
    "w_class": "111110001",
    "w_toascii": "65,81",
    "m_map": "50,258,772,10",
    "m_random": "11",
    # parseInt skips "abc ", parseFloat, readStringUntil drops the ';', find
    # consumes through "end", then '\n' = 10
    "t_parse": "12,-7,3.25,[ x,y],1,10",
    # SKIP_NONE stops at 'K' (not consumed); ',' ignored inside 5,000
    "t_more": "0,K,5000,;,3xyz,3abc",
}
PER_BOARD = {
    "romeo": {"s_int_neg_hex": "ffff"},      # AVR int is 16 bits
    "huzzah32": {"s_int_neg_hex": "ffffffff"},
}


def _lines(text: str) -> dict[str, str]:
    out = {}
    for line in text.splitlines():
        k, sep, v = line.partition("=")
        if sep:
            out[k] = v
    return out


@pytest.mark.parametrize("board", ["romeo", "huzzah32"])
def test_string_print_stream_wcharacter_as_on_the_chip(board):
    r = run_sketch(SKETCHES / "arduino_api", board, 2.0, serial_in=STREAM_IN)
    assert r["firmware_error"] is None
    got = _lines(r["serial_out"])
    want = {**COMMON, **PER_BOARD[board]}
    assert {k: got.get(k) for k in want} == want
    # parseInt with nothing left waits for its whole timeout (200 ms) in
    # virtual time, then returns 0
    z, dt = got["t_timeout"].split(",")
    assert z == "0" and 200 <= int(dt) <= 201


def test_string_heap_use_is_seen_by_the_fast_forward():
    # the sketch builds Strings (heap) in setup() only: a run with fast-forward
    # off gives the same bytes at the same instants
    on = run_sketch(SKETCHES / "arduino_api", "romeo", 1.0, serial_in=STREAM_IN)
    off = run_sketch(SKETCHES / "arduino_api", "romeo", 1.0, serial_in=STREAM_IN, fast_forward=False)
    assert on["serial_out"] == off["serial_out"]
    assert on["stats"]["api_calls"] == off["stats"]["api_calls"]


def test_ide_prototypes_and_serial_event():
    # makeGreeting() is called in setup() before its definition: this builds
    # only with the IDE's prototypes; serialEvent() runs after loop() while
    # Serial has bytes (parseInt then times out on the bare '\n': 0)
    r = run_sketch(SKETCHES / "ide_prototypes", "romeo", 3.0, serial_in=b"21\n")
    assert r["firmware_error"] is None
    assert r["serial_out"] == "hello rig#3\r\nff ffff 3.142\r\nflash digit\r\ngot 42\r\ngot 0\r\n"


def test_sketch_build_is_cached_by_source_hash(tmp_path):
    d = tmp_path / "cached"
    d.mkdir()
    (d / "cached.ino").write_text("void setup() { Serial.begin(9600); Serial.print(1); }\nvoid loop() {}\n")
    first = build_sketch(d, "romeo")
    again = build_sketch(d, "romeo")
    assert again["rebuilt"] is False and again["module"] == first["module"]
    (d / "cached.ino").write_text("void setup() { Serial.begin(9600); Serial.print(2); }\nvoid loop() {}\n")
    changed = build_sketch(d, "romeo")
    assert changed["rebuilt"] is True and changed["firmware_id"] != first["firmware_id"]
    assert run_sketch(d, "romeo", 0.1)["serial_out"] == "2"
    assert first["image"] == sketch_image(d, "romeo") != sketch_image(d, "huzzah32")


def test_not_a_sketch_folder_is_a_clear_error(tmp_path):
    from rtod_emu.sketch import SketchError

    (tmp_path / "other.ino").write_text("void setup(){}\nvoid loop(){}\n")
    with pytest.raises(SketchError, match=r"holds .*\.ino"):
        build_sketch(tmp_path, "romeo")


def test_a_compile_error_names_the_ino_line(tmp_path):
    from rtod_link.native import FirmwareBuildError

    d = tmp_path / "broken"
    d.mkdir()
    (d / "broken.ino").write_text("void setup() {\n  undefined_call();\n}\nvoid loop() {}\n")
    with pytest.raises(FirmwareBuildError) as e:
        build_sketch(d, "romeo")
    first, log = str(e.value).splitlines()[:2]
    assert re.fullmatch(rf"{re.escape(str(d))}/broken\.ino:2:\d+: error: .undefined_call. was not declared in this "
                        r"scope.*", first), first
    assert log.startswith("full build log: ") and "ninja: build stopped" in Path(log.split(": ", 1)[1]).read_text()
    # it left the build's sketch list: it cannot break a later build
    listed = (native.native_build_dir(native.source_tree()) / emu_native.SKETCH_LIST).read_text()
    assert str(d) not in listed


def test_a_sketch_with_a_compile_error_says_its_first_compiler_line_first(tmp_path, capsys):
    """`rtod sketch build`: the compiler's first error is the first line of
    the error, then the path of the full log (not 30 lines of ninja)."""
    from rtod_tools.cli import main

    d = tmp_path / "wifi_on_romeo"
    d.mkdir()
    (d / "wifi_on_romeo.ino").write_text("#include <WiFi.h>\nvoid setup() {}\nvoid loop() {}\n")
    assert main(["sketch", "build", str(d), "--board", "romeo"]) == 1
    err = capsys.readouterr().err.splitlines()
    i = next(i for i, ln in enumerate(err) if ln.startswith("rtod sketch build: "))
    wifi_h = native.source_tree() / "emu" / "core" / "WiFi.h"
    line = next(n for n, x in enumerate(wifi_h.read_text().splitlines(), 1) if x.startswith("#error"))
    assert err[i] == (f'rtod sketch build: {wifi_h}:{line}:2: error: #error "WiFi.h: only the HUZZAH32 (ESP32) '
                      'board has WiFi"')
    assert err[i + 1].startswith("full build log: ") and Path(err[i + 1].split(": ", 1)[1]).is_file()
    assert len(err) == i + 2
    # the same folder builds for the board that has WiFi
    assert main(["sketch", "build", str(d), "--board", "huzzah32"]) == 0
