"""pyarrow without its pandas integration, in a process that has not loaded
pandas.

pyarrow imports pandas the first time it converts a Python object
(`pa.array(list)`, `pa.scalar(...)`: its check for a pandas Series), which
rerun does when it saves a blueprint, `rerun.chunk` at import (datafusion)
and a sweep when it writes or reads results.parquet: ~0.2 s of CPU in every
`rtod demo`, `rtod view --check`, `rtod sweep` and test process that writes
or reads a recording or a sweep's results, for objects the rig never hands
pyarrow. `without_pandas()` makes that first check find no pandas;
pyarrow remembers the answer for its checks, and pandas stays importable
(pyarrow's own pandas functions, `to_pandas` and `from_pandas`, import it
when called).
"""
from __future__ import annotations

import sys

_done = False


class _NoPandas:
    """A meta path finder that refuses pandas (installed only for the check)."""

    @staticmethod
    def find_spec(name, path=None, target=None):
        if name == "pandas" or name.startswith("pandas."):
            raise ModuleNotFoundError("pandas left out for pyarrow's check (rtod_tools.arrow)", name=name)
        return None


def without_pandas() -> None:
    """Before rerun's first use in this process: pyarrow's pandas check made
    while pandas cannot be imported (nothing to do when pandas is loaded
    already, or pyarrow is not installed)."""
    global _done
    if _done or "pandas" in sys.modules:
        return
    _done = True
    try:
        import pyarrow
    except ImportError:
        return
    sys.meta_path.insert(0, _NoPandas)
    try:
        pyarrow.array([0])     # the first conversion: where pyarrow looks for pandas, once
    finally:
        sys.meta_path.remove(_NoPandas)
