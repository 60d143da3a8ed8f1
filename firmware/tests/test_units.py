"""Native unit tests of MaxHits, Drive, Synth, SpikeRing, Bridge and the
console: each TEST(...) in native/unit_tests.cpp is one pytest case."""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

NATIVE = Path(__file__).resolve().parent / "native"
NAMES = re.findall(r"^TEST\((\w+)\)", (NATIVE / "unit_tests.cpp").read_text(), re.M)


def test_names_found():
    assert len(NAMES) > 30


@pytest.mark.parametrize("name", NAMES)
def test_native(unit_tests_exe, name):
    r = subprocess.run([str(unit_tests_exe), name], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"ok {name}" in r.stdout


def test_list_matches_sources(unit_tests_exe):
    r = subprocess.run([str(unit_tests_exe), "--list"], capture_output=True, text=True, check=True)
    assert r.stdout.split() == NAMES


# The console line grammar documented in firmware/huzzah32/README.md.
LINE_RE = re.compile(r"^(BOOT|STATUS|EVENT)( [a-z_]+=\S+)+$")


def parse_console_line(line: str) -> tuple[str, dict[str, str]]:
    tag, *rest = line.split()
    return tag, dict(kv.split("=", 1) for kv in rest)


def test_console_lines_parse_as_documented(unit_tests_exe):
    r = subprocess.run([str(unit_tests_exe), "--console-samples"], capture_output=True, text=True, check=True)
    lines = r.stdout.splitlines()
    assert lines
    tags = set()
    for line in lines:
        assert LINE_RE.match(line), line
        tag, kv = parse_console_line(line)
        tags.add(tag)
        assert kv["t"].isdigit()
        if tag == "EVENT":
            assert re.fullmatch(r"[a-z_]+", kv["ev"])
        if tag == "STATUS":
            assert kv["wifi"] in ("up", "down")
            for k, v in kv.items():
                if k not in ("wifi", "ip"):
                    assert v.isdigit(), (k, v)
    assert tags == {"BOOT", "STATUS", "EVENT"}
    readme = (NATIVE.parents[1] / "huzzah32" / "README.md").read_text()
    for line in lines:   # every event name is documented
        tag, kv = parse_console_line(line)
        if tag == "EVENT":
            assert f"`{kv['ev']}`" in readme, kv["ev"]
