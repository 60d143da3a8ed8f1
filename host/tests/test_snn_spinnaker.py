"""sPyNNaker on a virtual board: the network builds, maps and the run
completes (nothing executes). Runs in a subprocess with HOME pointing at a
temporary ~/.spynnaker.cfg; the interpreter comes from $RTOD_SPYNNAKER_PYTHON
(e.g. a separate venv) or the current one."""
import importlib.util
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

HOST = Path(__file__).resolve().parents[1]


def _python():
    env_py = os.environ.get("RTOD_SPYNNAKER_PYTHON")
    if env_py:
        return env_py
    if importlib.util.find_spec("spynnaker") is not None:
        return sys.executable
    return None


PY = _python()


def test_missing_config_message(tmp_path, monkeypatch):
    from rtod_host.snn.spinnaker_backend import SpinnakerConfigError, check_config
    monkeypatch.setenv("HOME", str(tmp_path))
    with pytest.raises(SpinnakerConfigError, match=r"\[Machine\]"):
        check_config()


@pytest.mark.skipif(PY is None, reason="sPyNNaker not installed (pip install 'sPyNNaker==1!7.4.1'; "
                                        "or set RTOD_SPYNNAKER_PYTHON to an interpreter that has it)")
def test_virtual_board_run(tmp_path):
    (tmp_path / ".spynnaker.cfg").write_text("[Machine]\nmachine_name = None\nversion = 3\nvirtual_board = True\n")
    script = textwrap.dedent(f"""
        import sys, faulthandler
        sys.path.insert(0, {str(HOST)!r})
        faulthandler.dump_traceback_later(240, exit=True)
        from rtod_host.snn.spinnaker_backend import SpinnakerBackend
        b = SpinnakerBackend(duration_ms=200, virtual_board=True)
        b.inject()
        out = [b.step() for _ in range(5)]
        assert b.virtual and b.run_done(), "virtual run did not complete"
        b.close()
        r = b.recording()
        print("RESULT", out, r.input_spikes_ms.tolist(), r.spikes_ms.tolist())
    """)
    env = dict(os.environ, HOME=str(tmp_path))
    p = subprocess.run([PY, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert "RESULT [[], [], [], [], []] [0] []" in p.stdout
