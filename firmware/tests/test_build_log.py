"""Native builds that talk while they work and put the first error first
(firmware/rtod_link/python/rtod_link/build_log.py)."""
from __future__ import annotations

import sys
from pathlib import Path

from rtod_link import build_log

NINJA_FAILURE = """[0/4] Re-checking globbed directories...
[1/10] rtod: identity of sketch_romeo_c7b28a7dc8f6
FAILED: [code=1] _sketch_romeo_c7b28a7dc8f6/wifi.ino.cpp
cd /b && /v/bin/python /t/firmware/sketch_prep.py --out /b/wifi.ino.cpp --cxx /usr/bin/c++ /s/wifi/wifi.ino
sketch_prep: preprocessing wifi.ino failed:
In file included from /s/wifi/wifi.ino:1:
/t/emu/core/WiFi.h:11:2: error: #error "WiFi.h: only the HUZZAH32 (ESP32) board has WiFi"
   11 | #error "WiFi.h: only the HUZZAH32 (ESP32) board has WiFi"
/t/emu/core/WiFiUdp.h:8:2: error: #error "WiFiUdp.h: only the HUZZAH32 (ESP32) board has WiFi"
ninja: build stopped: subcommand failed.
"""

LINK_FAILURE = """[5/6] Linking CXX shared module _sketch_romeo_1.cpython-311-x86_64-linux-gnu.so
FAILED: _sketch_romeo_1.cpython-311-x86_64-linux-gnu.so
/usr/bin/ld: CMakeFiles/_sketch_romeo_1.dir/_sketch_romeo_1/x.ino.cpp.o: in function `setup':
/s/x/x.ino:3: undefined reference to `helper()'
collect2: error: ld returned 1 exit status
ninja: build stopped: subcommand failed.
"""

CMAKE_FAILURE = """CMake Error at CMakeLists.txt:57 (message):
  rtod: the AVR Arduino core is not installed at '/nowhere'


-- Configuring incomplete, errors occurred!
"""


def test_first_error_is_the_first_compiler_line():
    assert build_log.first_error(NINJA_FAILURE) == (
        '/t/emu/core/WiFi.h:11:2: error: #error "WiFi.h: only the HUZZAH32 (ESP32) board has WiFi"')
    assert build_log.first_error("x.cpp:4:1: fatal error: nope.h: No such file or directory\n") == (
        "x.cpp:4:1: error: nope.h: No such file or directory")


def test_first_error_of_a_link_and_of_a_configure():
    assert build_log.first_error(LINK_FAILURE) == "/s/x/x.ino:3: undefined reference to `helper()'"
    assert build_log.first_error(CMAKE_FAILURE) == (
        "CMakeLists.txt:57: CMake Error: rtod: the AVR Arduino core is not installed at '/nowhere'")
    assert build_log.first_error("[1/2] ok\nninja: build stopped: subcommand failed.\n") is None


def test_failure_message_is_the_first_error_then_the_log(tmp_path):
    msg = build_log.failure_message(NINJA_FAILURE, tmp_path / "x.log").splitlines()
    assert msg == ['/t/emu/core/WiFi.h:11:2: error: #error "WiFi.h: only the HUZZAH32 (ESP32) board has WiFi"',
                   f"full build log: {tmp_path / 'x.log'}"]
    # no error line at all: the last line of the output says what happened
    assert build_log.failure_message("[1/2] a\nKilled\n", "l", "the build").splitlines()[0] == (
        "the build failed: Killed")


FAKE_BUILD = r"""
import sys, time
for k, what in enumerate(["Building CXX object CMakeFiles/rtod_core_ROMEO.dir/emu/core/core.cpp.o",
                          "Building CXX object CMakeFiles/rtod_core_ROMEO.dir/emu/core/module.cpp.o",
                          "Linking CXX shared module _romeo_ble.cpython-311-x86_64-linux-gnu.so"], 1):
    time.sleep(0.6 if k == 2 else 0.05)
    print(f"[{k}/3] {what}", flush=True)
    print("  some compiler chatter", flush=True)
sys.exit(int(sys.argv[1]))
"""


def test_run_prints_progress_as_it_goes_and_keeps_the_whole_output(tmp_path, capsys):
    log = tmp_path / "logs" / "b.log"
    rc, out = build_log.run([sys.executable, "-c", FAKE_BUILD, "0"], tmp_path, log, "building romeo_ble",
                            heartbeat_s=0.3)
    assert rc == 0
    err = capsys.readouterr().err.splitlines()
    # the first step at once, the core's slow file announced while it ran,
    # the last step always; each with what and the seconds since the start
    assert err[0].startswith("rtod: building romeo_ble: [1/3] rtod_core_ROMEO: core.cpp, ")
    assert any(x.startswith("rtod: building romeo_ble: still building (last done: rtod_core_ROMEO: core.cpp), ")
               for x in err), err
    assert err[-1].startswith("rtod: building romeo_ble: [3/3] linking _romeo_ble, ") and err[-1].endswith(" s")
    assert out.count("some compiler chatter") == 3 and "[2/3]" in log.read_text()
    rc, _ = build_log.run([sys.executable, "-c", FAKE_BUILD, "3"], tmp_path, log, "x", quiet=True)
    assert rc == 3 and capsys.readouterr().err == ""


def test_the_script_prints_a_logs_first_error(tmp_path, capsys):
    log = tmp_path / "setup.log"
    log.write_text(LINK_FAILURE)
    assert build_log.main([str(log)]) == 0
    assert capsys.readouterr().out.splitlines() == ["/s/x/x.ino:3: undefined reference to `helper()'",
                                                    f"full build log: {log}"]
    assert build_log.main([str(tmp_path / "missing.log")]) == 2


def test_tee_copies_the_output_with_progress(tmp_path, capsys, monkeypatch):
    import io

    log = tmp_path / "setup.log"
    build_log.tee(io.StringIO("[1/2] Building C object CMakeFiles/k.dir/a.c.o\nnoise\n[2/2] done\n"), log, "setup")
    assert log.read_text().count("\n") == 3
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("rtod: setup: [1/2] k: a.c, ") and err[-1].startswith("rtod: setup: [2/2] done, ")
    assert Path(log).is_file()
