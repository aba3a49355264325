"""Simulation of the closed loop of Sec. IV from rest until the arm comes to rest (or a final time).

The state y = (θ, θ̇, q, D) is integrated by an ODE integrator of :mod:`vanet.integrators`; D is the
energy dissipated so far (Ḋ = −Ḣ as derived), so that H + D = H(0) checks the derivation along
every run. The result is sampled every ``record_dt``.
"""

from __future__ import annotations

import dataclasses
import math

import torch

from vanet.control.law import Controller, ControlState
from vanet.errors import VanetError
from vanet.integrators import ODEIntegrator
from vanet.potentials import joint_displacement, manipulability
from vanet.progress import bar as progress_bar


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
        joints: (T, m + 1, 2) base, joints and end-effector [m] (for stick figures).
        targets: (n, l) desired virtual end-points [m].
        H: (T,) energy (34) [J]; K, U, E, Q: its parts (35), the stops' energy, (36) and the
            potential.
        dissipated: (T,) D(t) = ∫ (θ̇ᵀBθ̇ − n Q γ' q̇) dt [J]; H + D = H(0) by (39).
        displacement: (T,) ½ |θ(0) − θ|² (Fig. 13).
        manipulability: (T,) √det(J Jᵀ) of the end-effector (Fig. 13).
        status: ``rest`` (|θ̇|∞ and |δ| below the tolerances) or ``final_time``.
        steps: Integrator steps taken.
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

    def arrays(self) -> dict[str, torch.Tensor]:
        """The sampled arrays by name (what ``trajectory.npz`` holds)."""
        return {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if isinstance(getattr(self, f.name), torch.Tensor)
        }


def simulate(
    controller: Controller,
    theta0: torch.Tensor,
    q0: float,
    integrator: ODEIntegrator,
    t_final: float,
    record_dt: float = 0.01,
    rest_velocity: float = 1e-4,
    rest_delta: float = 1e-4,
    dtheta0: torch.Tensor | None = None,
    progress: bool = False,
) -> ControlResult:
    """Integrate the closed loop from rest at ``theta0`` until ``t_final`` or rest.

    Args:
        controller: The closed loop.
        theta0: (m,) initial posture θ(0) [rad].
        q0: Initial multiplier state q(0).
        integrator: The ODE integrator (its ``dt`` is the first step).
        t_final: Final time [s].
        record_dt: Sampling interval of the result [s]: a sample is taken at the end of the first
            step at or past each multiple of it (steps are not cut to land on samples, only on
            ``t_final``), and rest is checked at every sample.
        rest_velocity: Rest when max |θ̇_j| < this [rad/s] ...
        rest_delta: ... and |δ| < this [N m].
        dtheta0: (m,) initial joint velocities [rad/s] (default zero).
        progress: Show a tqdm bar of simulated time on stderr.

    Returns:
        The sampled run.
    """
    dyn = controller.dynamics
    theta0 = theta0.reshape(1, -1).to(torch.float64)
    dtheta0 = torch.zeros_like(theta0) if dtheta0 is None else dtheta0.reshape(1, -1).to(theta0)
    y = torch.cat((theta0, dtheta0, theta0.new_tensor([[q0, 0.0]])), dim=-1)
    samples: list[tuple[float, torch.Tensor, ControlState]] = []
    t, dt, steps, status = 0.0, integrator.dt, 0, "final_time"
    bar = progress_bar(desc="control", total=t_final, unit="s", decimals=2, enabled=progress)
    with torch.inference_mode(), bar:
        while True:
            state = controller.evaluate(*controller.split(y))
            samples.append((t, y, state))
            if not bool(torch.isfinite(y).all()):
                raise VanetError(f"the simulation diverged at t = {t:.6g} s (try a smaller dt)")
            bar.update(t - bar.n)
            at_rest = float(y[0, dyn.n_joints : 2 * dyn.n_joints].abs().max()) < rest_velocity
            if at_rest and float(torch.linalg.vector_norm(state.delta)) < rest_delta:
                status = "rest"
                break
            if t >= t_final * (1 - 1e-12):
                break
            t_sample = min(record_dt * (math.floor(t / record_dt + 1e-9) + 1), t_final)
            while t < t_sample * (1 - 1e-12):
                step = integrator.step(controller.rhs, t, y, min(dt, t_final - t))
                y, t, steps, dt = step.y, t + step.dt, steps + 1, step.dt_next
    return _result(controller, samples, theta0[0], status, steps)


def _result(controller, samples, theta0, status, steps) -> ControlResult:
    arm = controller.dynamics.arm
    ys = torch.cat([y for _, y, _ in samples])  # (T, 2m + 2)
    theta, dtheta, q = controller.split(ys)
    st = ControlState(*(torch.cat(parts) for parts in zip(*(s for _, _, s in samples))))
    return ControlResult(
        t=torch.tensor([t for t, _, _ in samples], dtype=torch.float64),
        theta=theta,
        dtheta=dtheta,
        q=q,
        mu=st.mu,
        tau=st.tau,
        tau_i=st.tau_i,
        delta=st.delta,
        points=st.points,
        joints=arm.joint_positions(theta),
        targets=controller.subsystems.targets,
        H=st.energy,
        K=st.kinetic,
        U=st.stops,
        E=st.error,
        Q=st.potential,
        dissipated=ys[:, -1],
        displacement=joint_displacement(theta, theta0),
        manipulability=manipulability(arm, theta),
        status=status,
        steps=steps,
    )
