"""tools/tests: the docs-commands tally in the terminal summary."""
from __future__ import annotations


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    reports = [r for k in ("passed", "failed") for r in terminalreporter.stats.get(k, [])
               if getattr(r, "when", "") == "call" and "test_docs_commands.py::test_command_block_runs" in r.nodeid]
    if not reports:
        return
    from rtod_tools import docs_commands as dc

    t = dc.tally(dc.discover())
    failed = sum(1 for r in reports if r.failed)
    terminalreporter.write_line(
        f"docs commands: {len(reports)} of {t['run']} blocks ran in this session ({failed} failed; make test runs the "
        f"real-time ones in its realtime stage); not run: {t['hardware']} need hardware, "
        f"{t['skip']} skipped with a reason, {t['synopsis']} usage synopses (python -m rtod_tools.docs_commands "
        f"lists them)")
