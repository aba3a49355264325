"""Generate a trajectory: ``python scripts/generate.py --config CONFIG [--set k=v] [--out DIR]``.

Same as ``vanet generate CONFIG``: writes trajectory.npz, config.yaml, stick_figure.png and
curves.png into runs/<name>/ (e.g. ``--config configs/fig8a.yaml``).
"""

import sys

from vanet.app.cli import main

if __name__ == "__main__":
    sys.exit(main(["generate", *sys.argv[1:]]))
