"""What a simulated run gives: the sampled trajectory of one run, or of a batch of runs.

A batch (:class:`ControlBatch`) holds its runs side by side on a common sample axis: run b has
``samples[b]`` samples, and the rows after them are NaN (a run that came to rest early has fewer);
:meth:`ControlBatch.element` cuts run b out as a :class:`ControlResult`.
"""

from __future__ import annotations

import dataclasses
from enum import Enum

import torch


class Status(str, Enum):
    """How a run ended."""

    AT_GOAL = "at_goal"  #: at rest with the last subsystem's point within the goal tolerance
    AT_REST_ELSEWHERE = "at_rest_elsewhere"  #: at rest, the last point farther from its target
    TIME_CAP = "time_cap"  #: the final time came first

    def __str__(self) -> str:
        """The value (``at_goal``), as configs, sidecars and titles spell it."""
        return self.value

    def describe(self) -> str:
        """One line saying what the status means."""
        return {
            Status.AT_GOAL: "at rest (|θ̇|∞ and |δ| below the rest tolerances) at the goal",
            Status.AT_REST_ELSEWHERE: "at rest, but the end-effector is off its goal "
            "(δ = n μ ∂Q/∂θ or the subsystems' pulls balance there)",
            Status.TIME_CAP: "still moving at the final time t_final",
        }[self]


@dataclasses.dataclass(frozen=True)
class ControlResult:
    """A simulated run, sampled every ``record_dt`` (T samples).

    Attributes:
        t: (T,) time [s].
        theta: (T, m) joint angles [rad].
        dtheta: (T, m) joint velocities [rad/s].
        q: (T,) multiplier state.
        mu: (T,) μ = γ(q).
        tau: (T, m) total torque τ [N m].
        tau_i: (T, n, m) torque of each subsystem τ^i [N m].
        delta: (T, m) δ = Σ δ^i [N m].
        points: (T, n, l) virtual end-points [m].
        joints: (T, m + 1, p) base, joints and end-effector [m] (p = 2 planar, 3 spatial).
        targets: (n, l) desired virtual end-points [m].
        H: (T,) energy (34) [J]; K, U, E, Q: its parts (35), the stops' energy, (36) and the
            potential.
        dissipated: (T,) D(t) = ∫ (θ̇ᵀBθ̇ − n Q γ' q̇) dt [J]; H + D = H(0) by (39).
        displacement: (T,) ½ |θ(0) − θ|² (Fig. 13).
        manipulability: (T,) √det(J Jᵀ) of the end-effector (Fig. 13).
        status: How the run ended (:class:`Status`'s value).
        steps: Integrator steps taken (accepted).
        backend: What computed the steps: ``eager`` or ``compiled`` (a kernel).
    """

    t: torch.Tensor
    theta: torch.Tensor
    dtheta: torch.Tensor
    q: torch.Tensor
    mu: torch.Tensor
    tau: torch.Tensor
    tau_i: torch.Tensor
    delta: torch.Tensor
    points: torch.Tensor
    joints: torch.Tensor
    targets: torch.Tensor
    H: torch.Tensor
    K: torch.Tensor
    U: torch.Tensor
    E: torch.Tensor
    Q: torch.Tensor
    dissipated: torch.Tensor
    displacement: torch.Tensor
    manipulability: torch.Tensor
    status: str
    steps: int
    backend: str = "eager"

    def arrays(self) -> dict[str, torch.Tensor]:
        """The sampled arrays by name (what ``trajectory.npz`` holds)."""
        return {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if isinstance(getattr(self, f.name), torch.Tensor)
        }


#: The sampled fields, in :class:`ControlResult`'s order (``targets`` is per run, not per sample).
SAMPLED = tuple(
    f.name
    for f in dataclasses.fields(ControlResult)
    if f.name not in ("targets", "status", "steps", "backend")
)


@dataclasses.dataclass(frozen=True)
class ControlBatch:
    """B simulated runs side by side.

    Every sampled field of :class:`ControlResult` gets a leading batch axis, (B, T, ...), T the
    longest run's samples (NaN beyond ``samples[b]``).

    Attributes:
        fields: The sampled arrays by name (:data:`SAMPLED`), each (B, T, ...).
        targets: (B, n, l) desired virtual end-points [m].
        samples: (B,) samples of each run.
        status: How each run ended (:class:`Status`).
        steps: (B,) accepted integrator steps of each run.
        compile_seconds: CPU time [s] of the kernel's compile when this run compiled it, else
            None.
        backend: What computed the steps: ``eager`` or ``compiled`` (a kernel); with ``auto``
            a run may start eagerly and go on compiled.
        backend_note: Why (:class:`vanet.control.control_backend.Plan`), e.g. ``compiled (kernel from
            the cache)``.
    """

    fields: dict[str, torch.Tensor]
    targets: torch.Tensor
    samples: torch.Tensor
    status: tuple[Status, ...]
    steps: torch.Tensor
    compile_seconds: float | None = None
    backend: str = "eager"
    backend_note: str = ""

    def __len__(self) -> int:
        return len(self.status)

    def __getattr__(self, name: str) -> torch.Tensor:
        fields = self.__dict__.get("fields", {})
        if name in fields:
            return fields[name]
        raise AttributeError(name)

    def element(self, b: int) -> ControlResult:
        """Run b on its own (its ``samples[b]`` samples)."""
        n = int(self.samples[b])
        return ControlResult(
            **{k: v[b, :n] for k, v in self.fields.items()},
            targets=self.targets[b],
            status=self.status[b].value,
            steps=int(self.steps[b]),
            backend=self.backend,
        )

    def arrays(self) -> dict[str, torch.Tensor]:
        """The arrays by name, each with the batch axis first (what ``trajectory.npz`` holds)."""
        return {
            **self.fields,
            "targets": self.targets,
            "samples": self.samples,
            "steps": self.steps,
        }


__all__ = ["SAMPLED", "ControlBatch", "ControlResult", "Status"]
