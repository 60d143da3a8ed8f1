"""The layout (docs/architecture.md, "Packages and layers"): the import-linter
contracts of pyproject.toml hold, no package has an import cycle (but the one
allowed there), emu imports nothing of the host, pyflakes' checks (ruff)
pass, and the cycle check and ruff do fail on what they are for."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rtod_tools import import_cycles

ROOT = Path(__file__).resolve().parents[2]
PYPROJECT = ROOT / "pyproject.toml"


def _lint_imports() -> list[str]:
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or shutil.which("lint-imports")
    if exe is None:
        pytest.fail("lint-imports is missing: pip install -e '.[test]' (import-linter)")
    return [exe]


def _ruff() -> list[str]:
    try:
        import ruff  # noqa: F401  (the wheel that holds the binary)
    except ImportError:
        pytest.fail("ruff is missing: pip install -e '.[test]'")
    return [sys.executable, "-m", "ruff", "check", "--no-cache"]


def test_pyflakes_checks_pass_on_the_tree():
    r = subprocess.run([*_ruff(), str(ROOT)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]


def test_pyflakes_checks_fail_on_an_undefined_name_and_name_it(tmp_path):
    """What landed once: an import removed as unused (its `noqa: F401` hid
    that the module used it) left a NameError for the first call."""
    (tmp_path / "m.py").write_text("def f(args):\n    return check_args(args)\n")
    (tmp_path / "n.py").write_text("import os  # noqa: F401\n\nHERE = os.getcwd()\n")
    r = subprocess.run([*_ruff(), "--config", str(PYPROJECT), "--output-format", "concise", str(tmp_path)],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 1, r.stdout + r.stderr
    assert re.search(r"m\.py:2:\d+: F821 Undefined name `check_args`", r.stdout), r.stdout
    # the noqa that hid it: on an import the module uses, it suppresses nothing
    assert re.search(r"n\.py:1:\d+: RUF100", r.stdout), r.stdout


def test_the_import_linter_contracts_are_kept():
    r = subprocess.run([*_lint_imports(), "--config", str(PYPROJECT), "--no-cache"], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    kept = re.findall(r"^(.+) KEPT$", out, flags=re.M)
    assert sorted(kept) == ["emu and host are independent", "tools -> emu -> link", "tools -> host -> link"], out
    assert "Contracts: 3 kept, 0 broken." in out


def test_no_import_cycle_but_the_pynn_backends_own(capsys):
    assert import_cycles.main(["--config", str(PYPROJECT)]) == 0
    out = capsys.readouterr().out
    assert "import cycles: 0 in rtod_link, rtod_host, rtod_emu, rtod_tools (1 allowed)" in out
    cycles = import_cycles.find_cycles(["rtod_link", "rtod_host", "rtod_emu", "rtod_tools"], ["rtod_host.pynn"])
    assert [c.allowed_by for c in cycles] == ["rtod_host.pynn"]
    assert "rtod_host.pynn.simulator" in cycles[0].modules


def test_emu_has_no_import_of_the_host():
    hits = [f"{p.relative_to(ROOT)}:{i}" for p in sorted((ROOT / "emu").rglob("*.py"))
            for i, line in enumerate(p.read_text().splitlines(), 1)
            if re.search(r"^\s*(from\s+rtod_host\b|import\s+rtod_host\b)", line)]
    assert hits == []


def _package(root: Path, name: str, modules: dict[str, str]) -> None:
    d = root / name
    d.mkdir()
    (d / "__init__.py").write_text("")
    for mod, body in modules.items():
        (d / f"{mod}.py").write_text(body)


@pytest.fixture
def tiny(tmp_path, monkeypatch):
    """A place for tiny packages, importable (grimp finds them on sys.path)."""
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    for name in [m for m in sys.modules if m.startswith("tiny_")]:
        del sys.modules[name]


def test_the_cycle_check_fails_on_a_cycle_and_names_its_modules_and_lines(tiny, capsys):
    # a -> b at module level, b -> c, c -> a inside a function (a late import is still a cycle)
    _package(tiny, "tiny_cyclic", {
        "a": "from . import b\n",
        "b": "import os\n\nfrom tiny_cyclic import c\n",
        "c": "def f():\n    from .a import g\n    return g\n",
        "d": "from . import a\n",   # imports the cycle, not on it
    })
    cfg = tiny / "cfg.toml"
    cfg.write_text('[tool.rtod.import-cycles]\npackages = ["tiny_cyclic"]\n')
    assert import_cycles.main(["--config", str(cfg)]) == 1
    out = capsys.readouterr().out
    assert "import cycle among 3 modules: tiny_cyclic.a, tiny_cyclic.b, tiny_cyclic.c" in out
    assert ("e.g. tiny_cyclic.a (line 1) -> tiny_cyclic.b (line 3) -> tiny_cyclic.c (line 2) -> tiny_cyclic.a"
            in out)
    assert "import cycles: 1 in tiny_cyclic" in out


def test_the_cycle_check_passes_an_acyclic_package_and_an_allowed_cycle(tiny, capsys):
    _package(tiny, "tiny_layered", {"low": "X = 1\n", "mid": "from .low import X\n", "top": "from . import mid, low\n"})
    _package(tiny, "tiny_backend", {"sim": "from . import pop\n", "pop": "from . import sim\n"})
    cfg = tiny / "cfg.toml"
    cfg.write_text('[tool.rtod.import-cycles]\npackages = ["tiny_layered", "tiny_backend"]\n'
                   'allow_within = ["tiny_backend"]\n')
    assert import_cycles.main(["--config", str(cfg)]) == 0
    assert "import cycles: 0 in tiny_layered, tiny_backend (1 allowed)" in capsys.readouterr().out
    # the same cycle, not allowed
    cfg.write_text('[tool.rtod.import-cycles]\npackages = ["tiny_layered", "tiny_backend"]\n')
    assert import_cycles.main(["--config", str(cfg)]) == 1
    assert "tiny_backend.pop, tiny_backend.sim" in capsys.readouterr().out


def test_the_cycle_check_on_bad_input_is_one_line_exit_2(tiny, capsys):
    cfg = tiny / "cfg.toml"
    cfg.write_text('[tool.rtod.import-cycles]\npackages = ["tiny_no_such_package"]\n')
    assert import_cycles.main(["--config", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "tiny_no_such_package" in err
    assert import_cycles.main(["--config", str(tiny / "missing.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_lint_imports_fails_when_emu_imports_the_host(tiny):
    """The contracts as CI runs them, on a copy of the layering in miniature:
    an emulator module that imports the host breaks both contracts."""
    _package(tiny, "tiny_link", {"codec": "X = 1\n"})
    _package(tiny, "tiny_host", {"stack": "from tiny_link.codec import X\n"})
    _package(tiny, "tiny_emu", {"robot": "from tiny_link.codec import X\n\ndef f():\n    from tiny_host import stack\n"})
    cfg = tiny / "cfg.toml"
    text = PYPROJECT.read_text()
    contracts = text[text.index("[tool.importlinter]"):text.index("[tool.rtod.import-cycles]")]
    for old, new in (("rtod_link", "tiny_link"), ("rtod_host", "tiny_host"), ("rtod_emu", "tiny_emu"),
                     ("rtod_tools", "tiny_emu")):
        contracts = contracts.replace(old, new)
    contracts = contracts.replace('layers = ["tiny_emu", "tiny_emu", "tiny_link"]', 'layers = ["tiny_emu", "tiny_link"]')
    contracts = contracts.replace('layers = ["tiny_emu", "tiny_host", "tiny_link"]', 'layers = ["tiny_host", "tiny_link"]')
    contracts = contracts.replace('root_packages = ["tiny_link", "tiny_host", "tiny_emu", "tiny_emu"]',
                                  'root_packages = ["tiny_link", "tiny_host", "tiny_emu"]')
    cfg.write_text(contracts)
    r = subprocess.run([*_lint_imports(), "--config", str(cfg), "--no-cache"], cwd=tiny,
                       capture_output=True, text=True, timeout=300, env={"PYTHONPATH": str(tiny), "PATH": "/usr/bin:/bin"})
    out = r.stdout + r.stderr
    assert r.returncode == 1, out
    assert "emu and host are independent BROKEN" in out
    assert "tiny_emu.robot -> tiny_host.stack" in out


def _rewriter():
    import importlib.util

    spec = importlib.util.spec_from_file_location("rewrite_imports", ROOT / "tools" / "layout" / "rewrite_imports.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_merge_rewriter_moves_modules_and_symbols_and_keeps_what_stays():
    rw = _rewriter().rewrite
    assert rw("from rtod_host import protocol as P\n", "emu/tests/x.py") == "from rtod_link import protocol as P\n"
    # names split per new home, in order; relative imports stay relative within their package
    assert (rw("from rtod_emu.cosim import HOST_ADDR, LockstepRig  # why\n", "hil_tests/t.py")
            == "from rtod_emu.robot import HOST_ADDR  # why\nfrom rtod_tools.cosim import LockstepRig\n")
    assert rw("    from .board import IMAGES, Board\n", "emu/rtod_emu/x.py") == (
        "    from .images import IMAGES\n    from .board import Board\n")
    assert rw("from ..snn.network import NetworkSpec, load_network\n", "host/rtod_host/pynn/x.py") == (
        "from ..snn.network import NetworkSpec\nfrom ..snn.registry import load_network\n")
    assert rw("from .protocol import MsgType\n", "host/rtod_host/x.py") == "from rtod_link.protocol import MsgType\n"
    # a moved file's relative imports name its old package; a layout kept when only the module changes
    assert rw("from .robot import (A,\n    B)  # noqa\n", "tools/rtod_tools/cosim.py") == (
        "from rtod_emu.robot import (A,\n    B)  # noqa\n")
    assert rw("see host/rtod_host/trace.py and rtod_host.runtime.stop_on_signals\n", "docs/x.md") == (
        "see firmware/rtod_link/python/rtod_link/trace.py and rtod_link.signals.stop_on_signals\n")
    same = "from rtod_host.link import RobotLink\nfrom .scenario import Scenario\n"
    assert rw(same, "emu/rtod_emu/x.py") == same


def test_the_merge_rewriter_points_at_modules_loaded_by_name():
    """A module loaded by a string is not rewritten (its names are used
    later, on a variable); the rewriter says where it is instead."""
    mod = _rewriter()
    text = 'import pytest\nn = pytest.importorskip("rtod_emu.native")\nk = n.load_rig_module("kernel")\n'
    assert mod.rewrite(text, "host/tests/x.py") == text
    ((line, name, names),) = mod.loaded_by_name(text)
    assert (line, name) == (2, "rtod_emu.native") and "load_rig_module" in names
    assert mod.loaded_by_name('importorskip("rtod_link.native")\n') == []
    # a command line naming it is not a load
    assert mod.loaded_by_name('cmd = [sys.executable, "-m", "rtod_emu.native"]\n') == []
