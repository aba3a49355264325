"""TensorBoard events of a generation or control run, written from its typed result afterwards.

Every value is an ordinary scalar (a float32 ``simple_value``), which TensorBoard shows with its
default loader and which the classic ``EventAccumulator.Scalars`` reads; the exact float64 values
are in the run's ``trajectory.npz``. Tags name the subsystem k (1-based, as the paper's k) and its
point as the training logs do (``E/5_end-effector``).

* Generation (Sec. III-A.2), against the accepted step: ``V`` (9), ``A`` (the gain factor), ``s``,
  ``delta`` (|δ|), and per subsystem ``E/<k>_<point>`` (7), ``lambda/<k>_<point>`` and
  ``error_mm/<k>_<point>`` (|X_v^{k*} − X_v^k|). A batch logs its first :data:`ELEMENTS` elements,
  one TensorBoard run each (``tb/element<b>``).
* Control (Sec. IV), against t in milliseconds: ``energy/H`` (34) and its parts ``energy/K``,
  ``energy/U``, ``energy/E``, ``energy/Q`` (35, 36), ``energy/dissipated`` (D of (39)),
  ``mu`` (μ = γ(q)), ``displacement`` and ``manipulability`` (Fig. 13) and ``error_mm/<k>_<point>``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import torch
from tensorboard.compat.proto.summary_pb2 import Summary
from torch.utils.tensorboard.summary import custom_scalars
from torch.utils.tensorboard.writer import FileWriter

from vanet.arms.virtual import VirtualPoint
from vanet.networks.cumulative import point_tag

if TYPE_CHECKING:
    from vanet.control import ControlResult
    from vanet.generation import Trajectory

#: A batch's first elements that get a TensorBoard run of their own.
ELEMENTS = 16


def tags(points: Sequence[VirtualPoint], n_joints: int) -> list[str]:
    """``<k>_<point>`` per subsystem (k 1-based): ``1_joint2``, ``5_end-effector``."""
    return [f"{k}_{point_tag(p, n_joints)}" for k, p in enumerate(points, start=1)]


def write(
    directory: str | Path,
    steps: Sequence[int],
    series: Mapping[str, torch.Tensor],
    layout: dict | None = None,
) -> None:
    """Write each series (one value per step) as ordinary scalars into ``directory``.

    One event per step holds every tag's value (what ``SummaryWriter.add_scalar`` writes one
    event each for, ~10x slower over a long run).

    Args:
        directory: The events directory (created).
        steps: (T,) increasing integer steps.
        series: Tag -> (T,) values.
        layout: TensorBoard custom-scalar charts, or None.
    """
    columns = {tag: v.detach().to("cpu", torch.float64).tolist() for tag, v in series.items()}
    writer = FileWriter(str(directory))
    try:
        if layout is not None:
            writer.add_summary(custom_scalars(layout))
        for i, step in enumerate(steps):
            values = [Summary.Value(tag=tag, simple_value=v[i]) for tag, v in columns.items()]
            writer.add_summary(Summary(value=values), step)
    finally:
        writer.close()


def _per_subsystem(name: str, labels: Sequence[str], values: torch.Tensor) -> dict:
    """``name/<label>`` -> column k of (T, n) ``values``."""
    return {f"{name}/{label}": values[:, k] for k, label in enumerate(labels)}


#: Custom-scalar charts: every subsystem's E^k, λ^k and error on one chart each.
LAYOUT = {
    "subsystems": {
        name: ["Multiline", [f"{tag}/.*"]]
        for name, tag in (("E^k", "E"), ("λ^k", "lambda"), ("error [mm]", "error_mm"))
    }
}


def generation(
    directory: str | Path, traj: Trajectory, points: Sequence[VirtualPoint], n_joints: int
) -> list[Path]:
    """Log a :class:`~vanet.generation.Trajectory` against the accepted step.

    Args:
        directory: The run's ``tb/`` directory.
        traj: The trajectory (B elements).
        points: The virtual end-points, one per subsystem, in order.
        n_joints: m, for the points' names.

    Returns:
        The events directories written: ``directory`` for one element, else one per element
        ``directory/element<b>`` for the first :data:`ELEMENTS`.
    """
    labels = tags(points, n_joints)
    batch = len(traj.status)
    width = len(str(min(batch, ELEMENTS) - 1))
    written = []
    for b in range(min(batch, ELEMENTS)):
        one = traj.element(b)
        error = (one.targets[0] - one.points[0]).norm(dim=-1)  # (T, n) [m]
        series = {"V": one.V[0], "A": one.A[0], "s": one.s[0], "delta": one.delta[0]}
        series |= _per_subsystem("E", labels, one.E[0])
        series |= _per_subsystem("lambda", labels, one.lam[0])
        series |= _per_subsystem("error_mm", labels, 1000 * error)
        where = Path(directory) if batch == 1 else Path(directory) / f"element{b:0{width}d}"
        write(where, range(one.s.shape[1]), series, LAYOUT if b == 0 else None)
        written.append(where)
    return written


def milliseconds(t: torch.Tensor) -> list[int]:
    """Steps for sample times ``t`` (T,) [s]: t in ms, rounded, moved apart where two round alike."""
    steps: list[int] = []
    for v in (1000 * t.detach().to(torch.float64)).round().long().tolist():
        steps.append(v if not steps or v > steps[-1] else steps[-1] + 1)
    return steps


def control(
    directory: str | Path, result: ControlResult, points: Sequence[VirtualPoint], n_joints: int
) -> Path:
    """Log a :class:`~vanet.control.ControlResult` against t in milliseconds.

    Args:
        directory: The run's ``tb/`` directory.
        result: The simulated run (T samples).
        points: The virtual end-points, one per subsystem, in order.
        n_joints: m, for the points' names.

    Returns:
        ``directory``.
    """
    r = result
    series = {f"energy/{name}": getattr(r, name) for name in ("H", "K", "U", "E", "Q")}
    series["energy/dissipated"] = r.dissipated
    series |= {"mu": r.mu, "displacement": r.displacement, "manipulability": r.manipulability}
    error = (r.targets[None] - r.points).norm(dim=-1)  # (T, n) [m]
    series |= _per_subsystem("error_mm", tags(points, n_joints), 1000 * error)
    layout = {"subsystems": {"error [mm]": LAYOUT["subsystems"]["error [mm]"]}}
    write(directory, milliseconds(r.t), series, layout)
    return Path(directory)


__all__ = ["ELEMENTS", "LAYOUT", "control", "generation", "milliseconds", "tags", "write"]
