"""What machine a benchmark ran on (shared by the scripts in tools/bench/)."""
from __future__ import annotations

import os
import platform
from pathlib import Path


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> dict:
    info = {"platform": platform.platform(), "cpu": cpu_model(), "cpus": os.cpu_count(),
            "python": platform.python_version()}
    try:
        import numpy
        info["numpy"] = numpy.__version__
    except ImportError:
        pass
    return info


def machine_line() -> str:
    m = machine()
    extra = f", numpy {m['numpy']}" if "numpy" in m else ""
    return f"{m['platform']}; CPU {m['cpu']} x{m['cpus']}; Python {m['python']}{extra}"
