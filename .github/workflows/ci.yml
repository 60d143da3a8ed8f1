# CI of this repository, and the template for a firmware repository that
# uses the rig's pytest plugin (docs/ci.md, "A firmware repository's CI").
# It runs the README's test command on a fresh Debian machine and keeps the
# evidence of a failing run (out/ci: JUnit XML per stage, and per failing rig
# test its events.tsv, pins.vcd, run.png and logs) as an artefact.
name: ci
on:
  push:
  pull_request:
jobs:
  test:
    runs-on: ubuntu-latest
    container: debian:12          # what the rig is set up for (tools/setup.sh: apt + pip)
    timeout-minutes: 60
    steps:
      - name: tools the checkout needs
        run: apt-get update -qq && apt-get install -y -qq git make python3 python3-venv python3-pip
      - uses: actions/checkout@v4
      - name: a virtual environment (Debian's Python refuses a system-wide pip install)
        run: python3 -m venv /opt/venv && echo /opt/venv/bin >> "$GITHUB_PATH"
      - name: the layout (import-linter's layer contracts, no import cycle in a package; docs/architecture.md)
        run: make lint
      - name: the README's test command (sets up, then runs the whole suite)
        run: make test
      - name: keep the evidence
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: rig-evidence
          path: out/ci
          if-no-files-found: ignore
