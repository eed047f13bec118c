#!/usr/bin/python3
"""scripts/bench_selection.py --list|--filter PGVAR_BENCH: see scripts/pgvar_tools/selection.py."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pgvar_tools.selection import *  # noqa: E402,F401,F403
from pgvar_tools.selection import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(sys.argv))
