"""Firmware coverage (gcov + gcovr) and mutation score from the rig's own tests.

`rtod coverage ...` (cli.py); how it works: README.md in this folder.
"""
