"""Simulate the distributed PTP control: ``python scripts/control.py --config CONFIG [--set k=v]``.

Same as ``vanet control CONFIG``: writes trajectory.npz, config.yaml, stick_figure.png and
curves.png into runs/<name>/ (e.g. ``--config configs/fig12a.yaml``).
"""

import sys

from vanet.app.cli import main

if __name__ == "__main__":
    sys.exit(main(["control", *sys.argv[1:]]))
