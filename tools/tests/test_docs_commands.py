"""Every command block of the README, docs/, the READMEs below the top level
and the examples' usage lines runs here as a user would type it (reduced
where its marker says so), or is marked with why it cannot run on this
machine (rtod_tools.docs_commands). The terminal summary prints the tally."""
from __future__ import annotations

from pathlib import Path

import pytest

from rtod_tools import docs_commands as dc

BLOCKS = dc.discover()
RUN = [b for b in BLOCKS if b.kind == "run"]


@pytest.fixture(scope="module")
def scratch():
    with dc.scratch_folder() as d:
        yield Path(d)


def test_every_command_block_is_run_or_says_why_not():
    assert len(RUN) >= 10
    for b in BLOCKS:
        assert b.kind in ("run", "hardware", "synopsis", "skip"), b.id
        assert b.kind != "skip" or b.reason, b.id
    # the README's own two commands: the demo runs, the suite is the suite
    readme = [b for b in BLOCKS if b.file == "README.md"]
    assert any("make demo" in b.text and b.kind == "run" for b in readme)


# a block paced by the wall clock runs in make test's realtime stage (docs/ci.md)
@pytest.mark.parametrize("block", [pytest.param(b, marks=pytest.mark.realtime) if b.paced else b for b in RUN],
                         ids=[b.id for b in RUN])
def test_command_block_runs(block, scratch):
    o = dc.run_block(block, scratch)
    assert o.ok, (f"{block.id}: exit {o.rc} (documented: {block.rc})\n--- script\n{block.script()}"
                  f"--- output (last 4000 characters)\n{o.output[-4000:]}")


def test_markers_are_checked(tmp_path):
    md = tmp_path / "x.md"
    md.write_text("text\n\n<!-- ci: frobnicate -->\n    rtod demo\n")
    with pytest.raises(dc.DocsError, match="unknown ci directive 'frobnicate'"):
        dc.blocks_of_markdown(md, "x.md")
    md.write_text("text\n\n<!-- ci: reduce: rtod demo => --duration 2; rc 1 -->\n    rtod demo --json   # note\n"
                  "\n```toml\nrtod = 1\n```\n\n    rtod::Frame f;\n")
    (b,) = dc.blocks_of_markdown(md, "x.md")
    assert b.rc == 1 and b.script() == "rtod demo --json --duration 2  # note\n"


def test_a_failing_block_is_reported_with_its_exit_code(tmp_path):
    b = dc.Block("x.md", 1, "rtod demo --scenario no_such_scenario\n")
    o = dc.run_block(b, tmp_path)
    assert not o.ok and o.rc == 2 and "no_such_scenario" in o.output


def test_a_block_that_starts_the_real_time_emulator_is_paced():
    """Such a block runs for its wall-clock seconds: make test runs it in its
    realtime stage (the `realtime` marker), not on the emu stage's workers."""
    assert dc.Block("x.md", 1, "rtod emu --scenario e1_threshold &   # robot\nrtod host --duration 10\n").paced
    assert dc.Block("x.md", 1, "rtod emu &\npython examples/two_neuron.py --duration 10\n").paced
    assert not dc.Block("x.md", 1, "rtod demo --scenario e1_threshold\n").paced
    assert not dc.Block("x.md", 1, "rtod emu --help\n").paced          # not left running
    assert {b.id for b in RUN if b.paced} >= {"examples/two_neuron.py:10"}
