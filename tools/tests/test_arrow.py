"""rtod_tools.arrow: pyarrow used without loading pandas."""
from __future__ import annotations

import subprocess
import sys

import pytest

pytest.importorskip("pyarrow", reason="pyarrow (the view and sweep extras) is not installed")


def test_pyarrow_converts_without_loading_pandas_and_pandas_still_works():
    """After without_pandas() (the recordings' and the sweeps' code calls
    it before rerun or pyarrow), pyarrow's pandas check (its first
    conversion of a Python object: rerun's blueprint, datafusion's import, a
    sweep's columns) has found no pandas, so the process does not load it;
    pandas stays importable and pyarrow's pandas functions work after."""
    script = (
        "import sys\n"
        "from rtod_tools.arrow import without_pandas\n"
        "without_pandas()\n"
        "import pyarrow\n"
        "pyarrow.array(['a']); pyarrow.scalar(0, type=pyarrow.int32())\n"
        "print('pandas' in sys.modules)\n"
        "import pandas\n"
        "print(pyarrow.table({'a': [1, 2]}).to_pandas()['a'].sum(), pyarrow.array(pandas.Series([3, 4])).to_pylist())\n")
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["False", "3", "[3,", "4]"], r.stdout
