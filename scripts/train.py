"""Train the subsystem networks: ``python scripts/train.py [--config CONFIG] [--set k=v] [--resume]``.

With no arguments it trains the default, configs/train.yaml (Fig. 5(b), the paper's settings), into
runs/train/. Same as ``vanet train``.
"""

import sys

from vanet.app.cli import main

if __name__ == "__main__":
    sys.exit(main(["train", *sys.argv[1:]]))
