"""The figures with learned kinematics: the networks of Figs. 5(a), 5(b) and 3 instead of the exact.

The paper's generation figures use the exact kinematics "to avoid computational error caused by the
training mode" (Sec. III-C.2); the method's point is that the subsystems' networks are learned. The
report therefore also runs every generation figure and Fig. 14 with networks vanet trains: Fig. 5(a)
and 5(b) with Fig. 6's settings (``configs/fig6.yaml``) and Fig. 3's multilayer network
(``configs/fig3.yaml``), all on the ten points of Fig. 8(c) (each figure selects its own), and
reports the true end-effector error (the exact kinematics of the final posture, not what the network
believes), the steps, and how far the motion ends from the exact run's.

The networks learned the postures of the teaching grid, [0, 2] rad at every joint: there the Fig. 5
networks, which have the kinematics' own form, are exact to their weights' error, while Fig. 3's
network only approximates; outside it, Fig. 3's network extrapolates freely.
"""

from __future__ import annotations

import dataclasses
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch

from vanet.app.config import load_config
from vanet.app.reproduce.figure_runs import Motion
from vanet.app.reproduce.results import Table, fmt

#: The learned networks: label -> (config, network kind or None for the config's).
NETWORKS: dict[str, tuple[str, Any]] = {
    "Fig. 5(a)": ("fig6.yaml", "cumulative"),
    "Fig. 5(b)": ("fig6.yaml", "recursive"),
    "Fig. 3 MLP": ("fig3.yaml", None),
}
#: Simulated time of the learned runs of Fig. 14 [s]: a second costs about five times the exact
#: run's with three networks' Jacobians, and by 3 s Fig. 14's postures are set (tests/test_control.py).
HORIZON = 3.0


@dataclasses.dataclass(frozen=True)
class Trained:
    """The trained networks' checkpoints and the postures they learned.

    Attributes:
        paths: Label -> checkpoint file.
        lower: (m,) the smallest teaching posture of every joint [rad].
        upper: (m,) the largest [rad].
    """

    paths: dict[str, Path]
    lower: torch.Tensor
    upper: torch.Tensor


def train_networks(configs: Path, out: Path, overrides: Sequence[str] = ()) -> Trained:
    """Train the networks of :data:`NETWORKS` on the ten points of ``fig3.yaml`` into ``out``.

    Args:
        configs: The configs directory.
        out: Where the runs (and their checkpoints) go.
        overrides: ``key=value`` overrides of every training config (a test trains briefly).
    """
    from vanet.app.recipes.train_recipe import TrainConfig, train

    points = load_config(configs / "fig3.yaml", TrainConfig).points
    paths = {}
    for label, (name, kind) in NETWORKS.items():
        cfg = load_config(configs / name, TrainConfig, overrides)
        cfg = dataclasses.replace(cfg, points=points, compare=())
        if kind is not None:
            cfg = dataclasses.replace(cfg, network=dataclasses.replace(cfg.network, kind=kind))
        train(cfg, out / (kind or "mlp"), progress=False)
        paths[label] = out / (kind or "mlp") / "checkpoint.pt"
    grid = torch.tensor(cfg.data.grid, dtype=torch.float64)
    m = cfg.arm.n_joints
    return Trained(paths, grid.min().expand(m), grid.max().expand(m))


class TrainedNetworks:
    """Trains the networks once, when a figure first needs them, into a temporary directory."""

    def __init__(self, configs: Path):
        self.configs = configs
        self._dir: tempfile.TemporaryDirectory | None = None
        self._trained: Trained | None = None

    def get(self) -> Trained:
        """The trained networks."""
        if self._trained is None:
            self._dir = tempfile.TemporaryDirectory(prefix="vanet-reproduce-")
            self._trained = train_networks(self.configs, Path(self._dir.name))
        return self._trained

    def close(self) -> None:
        """Delete the checkpoints."""
        if self._dir is not None:
            self._dir.cleanup()


def learned_motions(kind: str, cfg: Any, trained: Trained) -> dict[str, Motion]:
    """The figure's config run with each learned network (label -> motion).

    A control figure runs its exact kinematics and then each network, to :data:`HORIZON`.
    """
    from vanet.app.reproduce.figure_runs import run_control, run_generation

    if kind == "generate":
        return {
            label: run_generation(
                dataclasses.replace(
                    cfg, generation=dataclasses.replace(cfg.generation, network=str(path))
                )
            )
            for label, path in trained.paths.items()
        }
    short = dataclasses.replace(cfg, control=dataclasses.replace(cfg.control, t_final=HORIZON))
    sources = {"exact": "exact", **{label: str(path) for label, path in trained.paths.items()}}
    return {
        label: run_control(
            dataclasses.replace(short, control=dataclasses.replace(short.control, kinematics=k))
        )
        for label, k in sources.items()
    }


def learned_table(exact: Motion, runs: dict[str, Motion], trained: Trained) -> Table:
    """True end-effector error, steps and distance from the exact run, per learned network."""
    ee = exact.vpoints[-1]
    goal = exact.targets[-1]
    rows = []
    for label, mo in {"exact": exact, **runs}.items():
        final = mo.theta[-1:]
        true = mo.arm.points(final, [ee])[0, 0]
        believed = mo.points[-1, -1]
        theta = mo.theta
        inside = bool(((theta >= trained.lower) & (theta <= trained.upper)).all())
        rows.append(
            (
                label,
                mo.where(),
                str(mo.steps),
                fmt(1000 * float((true - goal).norm()), "mm"),
                fmt(1000 * float((believed - true).norm()), "mm"),
                fmt(float((mo.theta[-1] - exact.theta[-1]).abs().max()), "rad"),
                fmt(1000 * float((mo.joints[-1, -1] - exact.joints[-1, -1]).norm()), "mm"),
                "yes" if inside else _outside(theta, trained),
            )
        )
    return Table(
        "With learned kinematics (beyond the paper, which generates with the exact ones): the "
        "same config with each trained network",
        (
            "kinematics",
            "end",
            "steps",
            "true end-effector error",
            "network's own end-effector error",
            "max |θ_j − θ_j(exact)| at the end",
            "end-effector from the exact run's",
            "inside the training range [0, 2] rad",
        ),
        tuple(rows),
        "The networks learned the teaching postures θ_j ∈ {0, 0.5, …, 2} rad (Sec. III-C.1): their "
        "training range ends at [0, 2] rad for every joint. A motion that leaves it asks them for "
        "postures they never saw: the Fig. 5 networks have the kinematics' own form and stay exact "
        "to their weights' error there, Fig. 3's multilayer network does not (its own end-effector "
        "error, the network's output against the exact kinematics at the final posture). "
        + (
            f"The control runs end at t = {fmt(HORIZON, 's')} and are compared with the exact "
            "kinematics run beside them in one batch."
            if exact.method == "control"
            else "The exact row is the figure's run above."
        ),
    )


def _outside(theta: torch.Tensor, trained: Trained) -> str:
    """Which joints leave the training range, and how far."""
    below = (trained.lower - theta).clamp_min(0).amax(0)
    above = (theta - trained.upper).clamp_min(0).amax(0)
    out = [
        f"θ_{j + 1} by {fmt(float(max(lo, hi)), 'rad')}"
        for j, (lo, hi) in enumerate(zip(below.tolist(), above.tolist()))
        if max(lo, hi) > 0
    ]
    return "no: " + ", ".join(out)
