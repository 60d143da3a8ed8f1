"""The chip's own exp routines, run from sPyNNaker 7.4.1's released
IF_curr_exp.aplx in an ARM emulator (unicorn), against the replica's
`fixed.expk` / `fixed.expulr` (issue 24: the constants at dt = 0.01 ms,
e.g. expk(-16) = 32751, are the routine's at an argument the spec's table
does not cover). Skips without sPyNNaker's binaries or unicorn."""
from __future__ import annotations

import glob
import hashlib
import importlib.util
import os
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

from rtod_host.snn import fixed as F

TREE = Path(__file__).resolve().parents[2]
# the 7.4.1 wheel's IF_curr_exp.aplx; the entry points below are this file's
APLX_SHA256 = "acd257c9da6fa23c8995a080aeadd591182716cc0f8b6f2b26a1fbbdc15bc556"
EXPK_AT = 0x4DD8  # saturates at n > 363408 / n < -340695, calls the 64-bit exp, returns bits [48:17]
EXPULR_AT = 0x4E1C  # the same with the low word of the result (u0.32)
APLX_RCOPY = 2


def _model_binaries():
    py = os.environ.get("RTOD_SPYNNAKER_PYTHON")
    if py:
        r = subprocess.run([py, "-c", "import spynnaker, os; print(os.path.dirname(spynnaker.__file__))"],
                           capture_output=True, text=True, timeout=120)
        if r.returncode == 0:
            return Path(r.stdout.strip()) / "pyNN" / "model_binaries"
    spec = importlib.util.find_spec("spynnaker")
    if spec is not None and spec.origin:
        return Path(spec.origin).parent / "pyNN" / "model_binaries"
    found = glob.glob(str(TREE / "build/spinnaker-venv/lib/python*/site-packages/spynnaker/pyNN/model_binaries"))
    return Path(found[0]) if found else None


def _itcm_image(aplx: bytes) -> bytes:
    """The APLX header is a list of 16-byte commands; the first copies the
    code (relative offset, size) to ITCM address 0."""
    op, addr, offset, size = struct.unpack_from("<4I", aplx, 0)
    assert (op, addr) == (APLX_RCOPY, 0)
    return aplx[offset:offset + size]


@pytest.fixture(scope="module")
def chip():
    unicorn = pytest.importorskip("unicorn")
    from unicorn import arm_const as R

    d = _model_binaries()
    f = d / "IF_curr_exp.aplx" if d else None
    if f is None or not f.exists():
        pytest.skip("sPyNNaker 7.4.1's model binaries not found (tools/setup.sh with WITH_SPINNAKER=1)")
    data = f.read_bytes()
    assert hashlib.sha256(data).hexdigest() == APLX_SHA256, "not sPyNNaker 7.4.1's IF_curr_exp.aplx"
    img = _itcm_image(data)
    # the saturation bounds in expk's literal pool identify the routine
    assert struct.unpack_from("<Ii", img, EXPK_AT + 0x3C) == (363408, -340695)
    mu = unicorn.Uc(unicorn.UC_ARCH_ARM, unicorn.UC_MODE_ARM)
    mu.mem_map(0, 0x10000)
    mu.mem_write(0, img)
    mu.mem_map(0x400000, 0x10000)  # DTCM: the stack
    ret = 0xFFF0

    def call(entry: int, n: int) -> int:
        mu.reg_write(R.UC_ARM_REG_R0, n & 0xFFFFFFFF)
        mu.reg_write(R.UC_ARM_REG_SP, 0x408000)
        mu.reg_write(R.UC_ARM_REG_LR, ret)
        mu.emu_start(entry, ret)
        return mu.reg_read(R.UC_ARM_REG_R0)

    return call


def test_chip_constants_of_the_spec_and_of_dt_0_01(chip):
    s32 = lambda r: r - (1 << 32) if r & 0x80000000 else r  # noqa: E731
    assert s32(chip(EXPK_AT, -327)) == F.expk(-327) == 32442  # the spec's exp_TC (tau_m 100, dt 1)
    assert chip(EXPULR_AT, -6553) == F.expulr(-6553) == 3516490311  # the spec's decay (tau_syn 5, dt 1)
    assert s32(chip(EXPK_AT, -16)) == F.expk(-16) == 32751  # scenario2: dt 0.01, tau_m 20


def test_expk_and_expulr_equal_the_chips(chip):
    s32 = lambda r: r - (1 << 32) if r & 0x80000000 else r  # noqa: E731
    rng = np.random.default_rng(24)
    # every argument of dt/tau <= 1 (expk(-kdivk(dt, tau))), and random ones over the whole range
    ns = list(range(-33000, 1)) + [int(x) for x in rng.integers(-340700, 363413, 20000)]
    bad = [n for n in ns if s32(chip(EXPK_AT, n)) != F.expk(n)]
    assert bad == []
    bad = [n for n in range(-33000, 0, 3) if chip(EXPULR_AT, n) != F.expulr(n)]
    assert bad == []
