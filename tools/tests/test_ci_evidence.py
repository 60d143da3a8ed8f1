"""A failing rig test leaves its evidence (--rig-artifacts, what `make test`
passes as out/ci/<stage>): the emulator's files and the logs of each rig of
that test, and the JUnit file names it. A passing test leaves nothing."""
from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

TESTS = '''
def test_fails_on_purpose(make_rig):
    rig = make_rig("e3_appear", duration_s=2.0)
    rig.run_for(1.5)
    assert len(rig.output_spikes_ms()) > 10**6, "made to fail"


def test_passes(make_rig):
    rig = make_rig("e1_threshold", duration_s=1.0)
    rig.run_for(0.5)
'''


def _run(tmp: Path, *args: str) -> subprocess.CompletedProcess:
    (tmp / "test_scratch.py").write_text(TESTS)
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q", "test_scratch.py",
                           f"--junitxml={tmp / 'out/ci/junit.xml'}", f"--rig-artifacts={tmp / 'out/ci'}", *args],
                          cwd=tmp, capture_output=True, text=True, timeout=300)


def _junit_failures(path: Path) -> list[str]:
    return [tc.get("name") for tc in ET.parse(path).iter("testcase") if tc.find("failure") is not None]


def test_a_failing_lockstep_test_leaves_its_files_and_logs(tmp_path):
    r = _run(tmp_path)
    assert r.returncode == 1, r.stdout + r.stderr
    ev = tmp_path / "out/ci/test_scratch.py_test_fails_on_purpose"
    names = sorted(p.relative_to(ev).as_posix() for p in ev.rglob("*") if p.is_file())
    for f in ("events.tsv", "pins.vcd", "run.png", "summary.json", "console.log", "frames.log",
              "host/host_events.tsv"):
        assert f in names, names
    assert (ev / "events.tsv").read_text().count("\n") > 20
    assert "errors.txt" not in names
    assert _junit_failures(tmp_path / "out/ci/junit.xml") == ["test_fails_on_purpose"]
    assert not (tmp_path / "out/ci/test_scratch.py_test_passes").exists()


@pytest.mark.realtime
def test_a_failing_real_time_test_leaves_the_emulators_files(tmp_path):
    r = _run(tmp_path, "--rig-target", "emu-rt", "-k", "fails_on_purpose")
    assert r.returncode == 1, r.stdout + r.stderr
    ev = tmp_path / "out/ci/test_scratch.py_test_fails_on_purpose"
    names = sorted(p.relative_to(ev).as_posix() for p in ev.rglob("*") if p.is_file())
    for f in ("emu/events.tsv", "emu/pins.vcd", "emu/run.png", "console.log", "frames.log", "emu_stderr.log",
              "host/host_events.tsv"):
        assert f in names, names
    assert _junit_failures(tmp_path / "out/ci/junit.xml") == ["test_fails_on_purpose"]


def test_the_workflow_template_runs_the_readme_test_command_and_keeps_the_evidence():
    yaml = pytest.importorskip("yaml")
    root = Path(__file__).resolve().parents[2]
    wf = yaml.safe_load((root / ".github/workflows/ci.yml").read_text())
    steps = wf["jobs"]["test"]["steps"]
    assert any(s.get("run") == "make test" for s in steps)            # the README's test command
    keep = [s for s in steps if "upload-artifact" in s.get("uses", "")]
    assert keep and keep[0]["with"]["path"] == "out/ci" and keep[0]["if"] == "always()"
    assert "make test" in (root / "README.md").read_text()
