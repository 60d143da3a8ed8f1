"""`python -m rtod_tools.coverage ACTION ...` = `rtod coverage ACTION ...`."""
import sys

from rtod_tools.cli import main

sys.exit(main(["coverage", *sys.argv[1:]]))
