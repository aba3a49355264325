"""Closed-form points and Jacobians against the generic autograd path, per network kind.

``network.points_and_jacobian(θ)`` is the one kinematics call of generation and control. The
structured networks answer it in closed form (one matrix product for the sinusoidal forms of the
planar arm and Fig. 5, a product of rotations for URDF chains and the spatial network, forward
mode for the Fig. 3 MLP); :meth:`KinematicsNetwork.points_and_jacobian` is the generic path (one
backward pass through ``forward`` on n·l copies of θ). Both give the same numbers to 1e-12
(``tests/test_network_jacobians.py``); this measures their cost.

    python benchmarks/jacobians.py     # writes runs/benchmarks/jacobians.md (--out)
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from pathlib import Path

import torch
from _common import parser, write_results

from vanet.app.config import ArmConfig, load_config
from vanet.arms import PlanarArm
from vanet.arms.chain import ChainArm
from vanet.arms.virtual import VirtualPoint
from vanet.networks import (
    CumulativeNetwork,
    ExactNetwork,
    KinematicsNetwork,
    MLPNetwork,
    RecursiveNetwork,
    SpatialNetwork,
)

ROOT = Path(__file__).resolve().parents[1]
BATCHES = (1, 1024)


def networks() -> dict[str, KinematicsNetwork]:
    """Every kind, with the end-effector alone (n = 1) and with every joint and the end."""
    planar_cfg = load_config(ROOT / "configs" / "arms" / "planar5.yaml", ArmConfig)
    planar: PlanarArm = planar_cfg.build()
    chain = ChainArm.from_urdf(planar_cfg.urdf, links=[lk.to_link() for lk in planar_cfg.links])
    iiwa: ChainArm = load_config(ROOT / "configs" / "arms" / "iiwa14.yaml", ArmConfig).build()
    out: dict[str, KinematicsNetwork] = {}
    for n in (1, 5):
        pts = [VirtualPoint(5 - n + k + 1) for k in range(n)]
        out[f"exact, planar arm, n = {n}"] = ExactNetwork(planar, pts)
        out[f"exact, planar URDF chain, n = {n}"] = ExactNetwork(chain, pts)
        out[f"Fig. 5(a) cumulative, n = {n}"] = CumulativeNetwork(pts, 5)
        out[f"Fig. 5(b) recursive, n = {n}"] = RecursiveNetwork(pts, 5)
        out[f"Fig. 3 MLP (64, 64), n = {n}"] = MLPNetwork(pts, 5, 2)
    for n in (1, 7):
        pts = [VirtualPoint(7 - n + k + 1) for k in range(n)]
        out[f"exact, iiwa 14, n = {n}"] = ExactNetwork(iiwa, pts)
        out[f"spatial, iiwa 14, n = {n}"] = SpatialNetwork.exact(iiwa, pts)
    return out


def paired(first, second, budget: float = 0.4) -> tuple[float, float]:
    """Median CPU time of one call of each [s], calls alternating (the same machine load)."""
    first(), second()
    times: tuple[list[float], list[float]] = ([], [])
    start = time.process_time()
    while time.process_time() - start < budget or len(times[0]) < 7:
        for fn, out in zip((first, second), times):
            t = time.process_time()
            fn()
            out.append(time.process_time() - t)
    return statistics.median(times[0]), statistics.median(times[1])


def main() -> int:
    args = parser("jacobians", __doc__).parse_args()
    torch.set_num_threads(1)
    load = os.getloadavg()[0]
    rows = [
        "| network | B | closed form [µs] | autograd [µs] | autograd / closed form |",
        "|---|---:|---:|---:|---:|",
    ]
    gen = torch.Generator().manual_seed(0)
    for label, net in networks().items():
        net.requires_grad_(False).eval()
        for b in BATCHES:
            theta = (2 * torch.rand(b, net.n_joints, generator=gen, dtype=torch.float64) - 1) * 2
            closed, generic = paired(
                lambda n=net, t=theta: n.points_and_jacobian(t),
                lambda n=net, t=theta: KinematicsNetwork.points_and_jacobian(n, t),
            )
            rows.append(
                f"| {label} | {b} | {1e6 * closed:.0f} | {1e6 * generic:.0f} | "
                f"{generic / closed:.1f}× |"
            )
            print(rows[-1], flush=True)
    head = [
        "# Closed-form network Jacobians vs autograd",
        "",
        f"`python benchmarks/jacobians.py` on {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores shared with other work (load average {load:.1f} at the start), "
        f"torch {torch.__version__}, one thread, float64. Median CPU time of one "
        "`points_and_jacobian` call (points and Jacobians of every held point), the network's "
        "closed form against the generic autograd path of `KinematicsNetwork` on the same "
        "network, the two alternating; "
        "n points on the chain's end (joints 2 .. m and the end-effector when n = m).",
        "",
    ]
    write_results("jacobians", head + rows, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
