"""Reproduce the paper: ``python scripts/reproduce.py [--quick] [--only fig8] [--out DIR]``.

Runs every figure's config and writes docs/reproduction.md with its images (a quick or partial run:
runs/reproduce[-quick]/). Same as ``vanet reproduce``.
"""

import sys

from vanet.app.cli import main

if __name__ == "__main__":
    sys.exit(main(["reproduce", *sys.argv[1:]]))
