"""Where a controlled motion comes to rest: the equilibrium δ = 0 of (44) nearest its last sample.

A run that ends at the time cap still moves; where it would stop tells whether the cap or the
gains keep a point from its target. At the equilibrium of (38) with μ ∂Q/∂θ = 0 (Q1, or μ spent)
δ = J_vᵀ W (X* − X) = 0: a stationary point of E (36). It is found by Levenberg-Marquardt steps on
E from the last sampled posture (the motion's own basin), without the dynamics.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

#: Levenberg-Marquardt iterations (each halves or doubles the damping).
ITERATIONS = 200
#: Stop when the step moves no joint by more than this [rad] (far below the report's 3 digits).
STEP_TOL = 1e-12


def rest_point(
    arm, vpoints: Sequence, targets: torch.Tensor, weights: torch.Tensor, theta: torch.Tensor
) -> torch.Tensor:
    """(m,) the posture [rad] at which δ = 0 (a minimum of E) reached from ``theta``.

    Args:
        arm: The arm (``points`` and ``jacobian`` of a batch of postures).
        vpoints: The n virtual points.
        targets: (n, l) X* [m].
        weights: (n, l) the diagonals of W^k [N/m].
        theta: (m,) the start [rad].
    """
    th = theta.clone().to(torch.float64)
    w = weights.reshape(-1).to(th)
    x_star = targets.reshape(-1).to(th)
    damping = 1e-3

    def energy(t: torch.Tensor) -> float:
        e = x_star - arm.points(t[None], list(vpoints))[0].reshape(-1)
        return 0.5 * float((w * e * e).sum())

    current = energy(th)
    for _ in range(ITERATIONS):
        e = x_star - arm.points(th[None], list(vpoints))[0].reshape(-1)
        jac = arm.jacobian(th[None], list(vpoints))[0].reshape(len(e), -1)  # (n l, m)
        g = jac.T @ (w * e)  # δ
        h = jac.T @ (w[:, None] * jac)
        while True:
            step = torch.linalg.solve(h + damping * torch.eye(len(th), dtype=th.dtype), g)
            trial = energy(th + step)
            if trial <= current:
                th, current, damping = th + step, trial, max(damping / 2, 1e-12)
                break
            damping *= 4
            if damping > 1e12:
                return th
        if float(step.abs().max()) < STEP_TOL:
            break
    return th


def rest_errors(mo) -> torch.Tensor:
    """(n,) each point's distance [m] from its target at the rest point of a controlled motion."""
    assert mo.weights is not None, "a controlled motion carries its weights"
    theta = rest_point(mo.arm, mo.vpoints, mo.targets, mo.weights, mo.theta[-1])
    return (mo.targets - mo.arm.points(theta[None], list(mo.vpoints))[0]).norm(dim=-1)
