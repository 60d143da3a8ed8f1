"""After an editable install (tools/setup.sh): keep pytest quiet about it.

scikit-build-core's editable install puts a finder module,
`_editable_skbc_<dist>.py`, in site-packages and imports it at start-up
(a .pth). Because the distribution has a pytest11 entry point (the rig's
plugin), pytest marks its top-level modules for assertion rewriting,
finds that one already imported and prints a PytestAssertRewriteWarning
in every run of every test suite in the environment, the repository's
and any other. A module whose docstring says PYTEST_DONT_REWRITE is left
alone (pytest's documented opt-out): this gives the finder one.
`python -m rtod_tools.dev_install` does it; a wheel install has no finder
and needs nothing.
"""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

MARK = "PYTEST_DONT_REWRITE"
DOC = f'"""scikit-build-core editable finder ({MARK}: imported at start-up, before pytest)."""\n'


def finder_files(dist: str = "spiking_rtod_rig") -> list[Path]:
    spec = importlib.util.find_spec(f"_editable_skbc_{dist}")
    return [Path(spec.origin)] if spec is not None and spec.origin else []


def mark(path: Path) -> bool:
    """Give the finder module the opt-out docstring; False if it had one."""
    text = path.read_text()
    if MARK in text.split("\n", 3)[0]:
        return False
    path.write_text(DOC + text)
    return True


def main() -> int:
    for p in finder_files():
        try:
            done = mark(p)
        except OSError as e:
            print(f"dev_install: cannot mark {p}: {e}", file=sys.stderr)
            return 1
        print(f"dev_install: {p.name}: {'marked ' + MARK if done else 'already marked'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
