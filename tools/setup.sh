#!/usr/bin/env bash
# Installs what the rig needs on a Debian machine: the AVR toolchain and simavr
# (apt, when missing and we may use it) and the Python packages (pip, editable
# install that builds the native board modules). Safe to run repeatedly.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-python3}
EXTRAS=${EXTRAS:-test,nest,dev,sweep,coverage,view}

need_apt=()
command -v avr-gcc >/dev/null || need_apt+=(gcc-avr binutils-avr avr-libc)
[ -d /usr/share/arduino/hardware/arduino/avr/cores/arduino ] || need_apt+=(arduino-core-avr)
command -v simavr >/dev/null || need_apt+=(simavr)
# simavr's library + headers for the native-vs-simavr benchmark
[ -f /usr/include/simavr/sim_avr.h ] || need_apt+=(libsimavr-dev libelf-dev pkg-config)
command -v arduino-ctags >/dev/null || need_apt+=(arduino-ctags)   # the IDE's sketch preprocessing
command -v cmake >/dev/null || need_apt+=(cmake)
command -v g++ >/dev/null || need_apt+=(g++)
# the native builds' compiler cache (tools/compiler_cache.cmake: build/ccache)
command -v ccache >/dev/null || need_apt+=(ccache)
# `make fuzz` (libFuzzer) needs clang and its runtime; `make test-asan` gcc's libasan (with g++)
command -v clang++-14 >/dev/null || need_apt+=(clang-14)
compgen -G "/usr/lib/llvm-14/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a" >/dev/null || need_apt+=(libclang-rt-14-dev)
# the web viewer's headless screenshot test (tools/tests/test_view.py, docs/view.md)
command -v chromium >/dev/null || need_apt+=(chromium)
if [ ${#need_apt[@]} -gt 0 ]; then
  SUDO=""
  if [ "$(id -u)" != 0 ]; then
    if command -v sudo >/dev/null; then SUDO=sudo; else
      echo "setup: missing ${need_apt[*]} and not root: install them with apt-get (AVR tests will be skipped)" >&2
      need_apt=()
    fi
  fi
  if [ ${#need_apt[@]} -gt 0 ]; then
    echo "setup: apt-get install ${need_apt[*]}" >&2
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need_apt[@]}" >/dev/null
  fi
fi

# The Arduino IDE's examples (Debian's `arduino` package; the IDE needs Java,
# so the package is only unpacked) for the examples test and sweep
# (tools/rtod_tools/arduino_examples.py)
EX=build/arduino-examples
if [ ! -d "$EX/usr/share/doc/arduino/examples" ] && [ ! -d /usr/share/doc/arduino/examples ] &&
   command -v apt-get >/dev/null && command -v dpkg-deb >/dev/null; then
  echo "setup: unpacking the Arduino IDE's examples into $EX" >&2
  tmp=$(mktemp -d)
  # apt's package lists may be missing on a fresh machine: refresh once (as root)
  dl() { (cd "$tmp" && apt-get download -qq arduino >/dev/null 2>&1); }
  dl || { [ "$(id -u)" = 0 ] && apt-get update -qq >/dev/null 2>&1 && dl; } || true
  if ! { ls "$tmp"/arduino_*.deb >/dev/null 2>&1 && mkdir -p "$EX" &&
         dpkg-deb -x "$tmp"/arduino_*.deb "$EX"; }; then
    echo "setup: could not download Debian's arduino package; the IDE examples test will be skipped" >&2
  fi
  rm -rf "$tmp"
fi

# The build tools go into this environment (not only pip's isolated build):
# the rig rebuilds a changed firmware image itself (rtod_link.native)
echo "setup: pip install build tools (scikit-build-core, pybind11, ninja)" >&2
$PY -m pip install -q --disable-pip-version-check "scikit-build-core>=0.10" "pybind11>=2.12" "ninja>=1.11"
echo "setup: pip install -e .[$EXTRAS] (builds the native board modules in build/native)" >&2
# build/native is also the rig's build folder: hold its lock (rtod_link.native)
# while pip builds there; a failed build says its first compiler error first
mkdir -p build/native
log=build/native/logs/setup.log
mkdir -p "$(dirname "$log")"
lock=(); command -v flock >/dev/null && lock=(flock build/native/.rtod-build.lock)
set +e
"${lock[@]}" $PY -m pip install -v --disable-pip-version-check --no-build-isolation -e ".[$EXTRAS]" 2>&1 |
  $PY firmware/rtod_link/python/rtod_link/build_log.py --tee "$log" --label "setup build"
rc=${PIPESTATUS[0]}
set -e
if [ "$rc" != 0 ]; then
  echo "setup: the install failed:" >&2
  $PY firmware/rtod_link/python/rtod_link/build_log.py "$log" >&2
  exit 1
fi
# the editable finder module must not make pytest warn in every suite (rtod_tools/dev_install.py)
$PY -m rtod_tools.dev_install
# .pyc for the rig's sources and the suite's (pytest-rewritten) test modules,
# written whatever PYTHONDONTWRITEBYTECODE says: each process the suite
# starts reads them instead of compiling (tools/bytecode.sh, docs/ci.md)
echo "setup: byte-compiling the rig's sources and test modules (tools/bytecode.sh)" >&2
PY=$PY tools/bytecode.sh || echo "setup: could not write all of the bytecode (the suite runs without it, slower)" >&2

# sPyNNaker (optional extra, ~400 MB with its dependencies) in its own venv
# that sees the system site-packages, so its pins cannot disturb the rig's
# environment; the sPyNNaker virtual-board test runs with this interpreter
# (RTOD_SPYNNAKER_PYTHON, set by the Makefile). WITH_SPINNAKER=0 skips it.
if [ "${WITH_SPINNAKER:-1}" = 1 ]; then
  VENV=build/spinnaker-venv
  if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import spynnaker" 2>/dev/null; then
    echo "setup: sPyNNaker 1!7.4.1 into $VENV" >&2
    if ! { $PY -m venv --system-site-packages "$VENV" &&
           "$VENV/bin/pip" install -q --disable-pip-version-check "sPyNNaker==1!7.4.1"; }; then
      echo "setup: sPyNNaker could not be installed; its virtual-board test will be skipped" >&2
    fi
  fi
fi
