#!/usr/bin/env bash
# Bytecode for the rig's own Python sources and the suite's test modules
# (tools/setup.sh runs it last; safe to run again at any time, a few seconds).
#
# Why: with PYTHONDONTWRITEBYTECODE=1 (set on some machines, this one among
# them, and by the tests for the processes they start) no Python process
# writes a .pyc, so every `rtod` command, docs block and pytest session the
# suite starts compiles the rig's sources again, and every pytest session
# rewrites (pytest's assertion rewriting) and compiles every test module it
# collects. An interpreter still *reads* a .pyc whatever that variable says,
# so writing them once here saves that in each process (docs/ci.md, "The
# suite's time"). Both kinds are checked against their source before use, so
# an edited file is compiled again from its source, as without them:
#
# - compileall, checked-hash: every module of the four packages, the tests'
#   helpers, the examples (build/ and out/ left out); the interpreter hashes
#   the source at each import (no mtime race: an edit in the second of the
#   compile, same size, still counts). An rtod command that fails on a bad
#   scenario: 0.52-0.59 s of CPU without them, 0.31-0.35 s with them;
# - a collection of the whole suite with bytecode writing on: pytest's
#   rewritten test modules and conftest files
#   (__pycache__/*.cpython-3X-pytest-*.pyc, checked by the source's mtime
#   and size), which compileall cannot write: collecting the suite takes
#   ~4 s of CPU with them, ~9 s without.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-python3}
srcs=(firmware host emu tools hil_tests examples conftest.py)
$PY -m compileall -q -j 0 --invalidation-mode checked-hash -x '/(build|out)/' "${srcs[@]}" >/dev/null
# a test module that cannot be collected here is the suite's to report, not setup's
env -u PYTHONDONTWRITEBYTECODE $PY -m pytest --collect-only -q -p no:cacheprovider >/dev/null 2>&1 || true
