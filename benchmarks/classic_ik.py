"""The classic redundancy resolutions of ``benchmarks/redundancy.py``, batched in torch (float64).

Every method is a differential inverse kinematics: at each iteration it turns the primary task's
error e1 (the end-effector to its goal, Jacobian J1) and a secondary task's (J2, e2) into a joint
step dθ, which the common loop (:func:`solve`) limits and applies. The secondary task is a held
point (e2 = its start minus where it is, on the selected coordinates) or, among obstacles, one
row per obstacle: the closest point of the arm to it moving away at the escape rate
v = k_o (ρ/d − 1)_+ (Maciejewski & Klein 1985), row a = nᵀ J_q.

- ``GP``, gradient projection (Liégeois 1977): dθ = J1⁺ k1 e1 + k2 (I − J1⁺J1) J2ᵀ e2;
- ``TP``, task priority (Nakamura, Hanafusa & Yoshikawa 1987):
  dθ = J1⁺ k1 e1 + (J2 P1)⁺ (k2 e2 − J2 J1⁺ k1 e1), P1 = I − J1⁺J1;
- ``SR-TP``, singularity-robust task priority (Chiaverini 1997): dθ = J1# k1 e1 + P1 J2# k2 e2
  with damped least-squares inverses J# = Jᵀ(JJᵀ + ε²I)⁻¹;
- ``WDLS``, weighted damped least squares (Wampler 1986; Nakamura & Hanafusa 1986) of the stacked
  task [J1; β J2] with Chan & Dubey's (1995) joint-limit weights W = diag(1 + |∂H/∂θ_j|) (only
  while joint j moves toward its limit), H = Σ_j r_j² / (4 (θ_max,j − θ_j)(θ_j − θ_min,j));
- ``QP``, a differential-IK quadratic programme written here and solved by DAQP (qpsolvers):
  min ½ |J1 dθ − k1 e1|² + ½ w2 |J2 dθ − k2 e2|² + ½ μ |dθ|² within the joint limits and the step
  bound; among obstacles the secondary term is replaced by the velocity dampers of Faverjon &
  Tournassoud (1987) in discrete time, nᵀ J_q dθ ≥ −ξ (d − d_s) (ξ in (0, 1]: the fraction of
  the gap an iteration may close) for every link and obstacle closer than d_s + ρ.

Among obstacles TP and SR-TP are run with either priority order (``first``: the goal, as
Maciejewski & Klein, or the avoidance, as in later inequality-task hierarchies); GP projects the
avoidance gradient into the goal's null space (it cannot move the end-effector off its line).

``⁺`` is the pseudo-inverse with a small damping ε (given per method) so that no method divides by
a vanishing singular value. Joint limits, for the torch methods: a step is clipped to the limits,
and a joint at a limit whose step points outward is clamped (its columns of J1 and J2 zeroed and
the step computed again, up to twice: Jacobian clamping, as in Baerlocher & Boulic 2004), so that
the other joints take over its share; without the clamping a clipped joint leaves the arm stuck at
the limit short of the goal (9 of 64 tuning goals of ``hold-planar`` for GP).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import torch


class Step(NamedTuple):
    """What a method sees at one iteration (B elements, m joints).

    Attributes:
        theta: (B, m) joint angles [rad].
        limits: (m, 2) joint limits [rad].
        J1: (B, l1, m) primary Jacobian; e1: (B, l1) primary error (clamped) [m].
        J2: (B, l2, m) secondary rows; e2: (B, l2) secondary error or escape rates.
        gap: (B, l2) among obstacles: the rows' clearances d − d_s [m] (None otherwise).
    """

    theta: torch.Tensor
    limits: torch.Tensor
    J1: torch.Tensor
    e1: torch.Tensor
    J2: torch.Tensor
    e2: torch.Tensor
    gap: torch.Tensor | None = None


def damped_inverse(J: torch.Tensor, eps: float) -> torch.Tensor:
    """Jᵀ (J Jᵀ + ε² I)⁻¹, (B, r, m) -> (B, m, r); zero rows give zero columns."""
    r = J.shape[-2]
    gram = J @ J.mT + eps**2 * torch.eye(r, dtype=J.dtype, device=J.device)
    return J.mT @ torch.linalg.inv(gram)


def _mv(A: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    return (A @ x[..., None])[..., 0]


def gradient_projection(s: Step, k1: float, k2: float, eps: float, **_) -> torch.Tensor:
    """Liégeois (1977): the primary's minimum-norm step plus a projected secondary gradient."""
    p1 = damped_inverse(s.J1, eps)
    proj = torch.eye(s.theta.shape[-1], dtype=s.theta.dtype) - p1 @ s.J1
    return _mv(p1, k1 * s.e1) + k2 * _mv(proj, _mv(s.J2.mT, s.e2))


def task_priority(s: Step, k1: float, k2: float, eps: float, **_) -> torch.Tensor:
    """Nakamura et al. (1987): the secondary task solved in the primary's null space."""
    p1 = damped_inverse(s.J1, eps)
    proj = torch.eye(s.theta.shape[-1], dtype=s.theta.dtype) - p1 @ s.J1
    first = _mv(p1, k1 * s.e1)
    rest = k2 * s.e2 - _mv(s.J2, first)
    return first + _mv(damped_inverse(s.J2 @ proj, eps), rest)


def singularity_robust(s: Step, k1: float, k2: float, eps: float, **_) -> torch.Tensor:
    """Chiaverini (1997): the secondary's own damped step, projected into the primary's null space."""
    p1 = damped_inverse(s.J1, eps)
    proj = torch.eye(s.theta.shape[-1], dtype=s.theta.dtype) - p1 @ s.J1
    return _mv(p1, k1 * s.e1) + _mv(proj, _mv(damped_inverse(s.J2, eps), k2 * s.e2))


def limit_gradient(theta: torch.Tensor, limits: torch.Tensor) -> torch.Tensor:
    """∂H/∂θ of Chan & Dubey's joint-limit criterion, (B, m)."""
    lo, hi = limits[:, 0], limits[:, 1]
    return (hi - lo) ** 2 * (2 * theta - hi - lo) / (4 * (hi - theta) ** 2 * (theta - lo) ** 2)


class WeightedDLS:
    """Weighted damped least squares of the stacked tasks with Chan & Dubey's weights (stateful)."""

    def __init__(self) -> None:
        self.last: torch.Tensor | None = None
        self.seen: tuple[torch.Tensor, torch.Tensor] | None = None

    def __call__(self, s: Step, k1: float, k2: float, eps: float, beta: float, **_) -> torch.Tensor:
        """dθ = W⁻¹ Jᵀ (J W⁻¹ Jᵀ + ε² I)⁻¹ e for J = [J1; β J2], e = [k1 e1; β k2 e2]."""
        if self.seen is not None and self.seen[0] is s.theta:  # again at the same iterate
            growing = self.seen[1]
            grad = limit_gradient(s.theta, s.limits).abs()
        else:
            grad = limit_gradient(s.theta, s.limits).abs()
            growing = torch.ones_like(grad, dtype=torch.bool)
            if self.last is not None:
                growing = grad >= self.last
            self.last, self.seen = grad, (s.theta, growing)
        w_inv = 1.0 / torch.where(growing, 1.0 + grad, torch.ones_like(grad))  # (B, m)
        J = torch.cat((s.J1, beta * s.J2), -2)
        e = torch.cat((k1 * s.e1, beta * k2 * s.e2), -1)
        jw = J * w_inv[:, None, :]  # J W⁻¹
        gram = jw @ J.mT + eps**2 * torch.eye(J.shape[-2], dtype=J.dtype)
        return _mv(jw.mT, torch.linalg.solve(gram, e))


class QuadraticProgramme:
    """The differential-IK QP of the module docstring, one DAQP solve per element (stateless).

    Args:
        step: The bound on every |dθ_j| [rad] (the loop's step bound, also a QP bound).
        margin: Distance [rad] kept from the joint limits.
    """

    def __init__(self, step: float, margin: float = 1e-3):
        import qpsolvers  # the [bench] extra: qpsolvers with DAQP (mink's dependencies)

        self.solve_qp = qpsolvers.solve_qp
        self.step, self.margin = step, margin

    def __call__(
        self, s: Step, k1: float, k2: float, eps: float, w2: float = 1.0, xi: float = 0.5,
        span: float = 0.1, **_,
    ) -> torch.Tensor:  # fmt: skip
        """dθ per element; among obstacles (``s.gap`` given) the dampers replace the w2 term."""
        th = s.theta.numpy()
        lo = np.maximum(s.limits[:, 0].numpy() + self.margin - th, -self.step)
        hi = np.minimum(s.limits[:, 1].numpy() - self.margin - th, self.step)
        lo = np.minimum(lo, 0.0)  # an element already within the margin may stay where it is
        hi = np.maximum(hi, 0.0)
        J1, e1, J2, e2 = (t.numpy() for t in (s.J1, k1 * s.e1, s.J2, k2 * s.e2))
        m = th.shape[-1]
        out = np.zeros_like(th)
        for b in range(th.shape[0]):
            P = J1[b].T @ J1[b] + eps**2 * np.eye(m)
            q = -J1[b].T @ e1[b]
            G = h = None
            if s.gap is None:
                P = P + w2 * J2[b].T @ J2[b]
                q = q - w2 * J2[b].T @ e2[b]
            else:
                gap = s.gap[b].numpy()
                near = gap < span
                if near.any():  # -a dθ <= ξ (d - d_s), for the rows within ρ
                    G = -J2[b][near]
                    h = xi * gap[near]  # negative: the gap must open again
            x = self.solve_qp(P, q, G, h, lb=lo[b], ub=hi[b], solver="daqp")
            out[b] = 0.0 if x is None else x
        return torch.from_numpy(out)


def avoidance_first(direction: Callable) -> Callable:
    """``direction`` with the tasks' priorities swapped: (J2, e2) first, then the goal."""

    def swapped(s: Step, k1: float, k2: float, **kw) -> torch.Tensor:
        return direction(s._replace(J1=s.J2, e1=s.e2, J2=s.J1, e2=s.e1), k1=k2, k2=k1, **kw)

    return swapped


#: The methods by name: each makes its direction function (a new one per run: WDLS keeps state).
METHODS: dict[str, Callable[..., Callable]] = {
    "GP": lambda **_: gradient_projection,
    "TP": lambda **_: task_priority,
    "SR-TP": lambda **_: singularity_robust,
    "WDLS": lambda **_: WeightedDLS(),
    "QP": lambda step, **_: QuadraticProgramme(step),
}


@dataclasses.dataclass(frozen=True)
class LoopConfig:
    """The common loop of every method.

    Attributes:
        step: Largest |dθ_j| of one iteration [rad] (a larger step is scaled down as a whole).
        reach: Largest primary error handed to a method [m] (a farther goal is approached at
            this distance per iteration).
        max_iterations: Iterations per element at most.
        tol: The end-effector is at its goal within ``tol`` [m].
        settle: An element at its goal stops when its step is below this [rad] (the secondary
            task has settled).
    """

    step: float = 0.05
    reach: float = 0.1
    max_iterations: int = 400
    tol: float = 1e-3
    settle: float = 1e-5


class Run(NamedTuple):
    """One method on a batch: the path (B, T, m) [rad], CPU time [s], iterations of the longest."""

    path: torch.Tensor
    cpu: float
    iterations: int


def clamp_norm(e: torch.Tensor, size: float) -> torch.Tensor:
    """``e`` (B, l) scaled down to norm ``size`` where longer."""
    n = e.norm(dim=-1, keepdim=True)
    return e * torch.where(n > size, size / n.clamp_min(1e-300), torch.ones_like(n))


def solve(
    direction: Callable,
    task: Callable[[torch.Tensor], tuple],
    theta0: torch.Tensor,
    limits: torch.Tensor,
    loop: LoopConfig,
    params: dict,
) -> Run:
    """Iterate ``direction`` from θ(0) until every element is at its goal and settled.

    Args:
        direction: A method's direction function (:data:`METHODS`).
        task: θ (B, m) -> (e1 (B, l1) [m], J1, e2 (B, l2), J2, gap or None): the tasks' errors
            and Jacobians at θ (e1 unclamped).
        theta0: (B, m) starts [rad].
        limits: (m, 2) joint limits [rad].
        loop: The loop's bounds and stopping rule.
        params: The method's gains (k1, k2, eps, ...).
    """
    start = time.process_time()
    theta = theta0.clone()
    rows = [theta.clone()]
    running = torch.ones(theta.shape[0], dtype=torch.bool)
    lo, hi = limits[:, 0], limits[:, 1]
    iterations = 0
    while iterations < loop.max_iterations:
        iterations += 1
        e1, J1, e2, J2, gap = task(theta)
        at_goal = e1.norm(dim=-1) <= loop.tol
        step = Step(theta, limits, J1, clamp_norm(e1, loop.reach), J2, e2, gap)
        d = torch.nan_to_num(direction(step, **params), nan=0.0, posinf=0.0, neginf=0.0)
        free = torch.ones_like(theta)
        for _ in range(2):  # Jacobian clamping of the joints at a limit that step outward
            out = ((theta <= lo) & (d < 0)) | ((theta >= hi) & (d > 0))
            if not out.any():
                break
            free = free * ~out
            cut = step._replace(J1=J1 * free[:, None], J2=J2 * free[:, None])
            d = torch.nan_to_num(direction(cut, **params), nan=0.0, posinf=0.0, neginf=0.0)
            d = d * free
        big = d.abs().amax(-1, keepdim=True)
        d = d * torch.where(big > loop.step, loop.step / big.clamp_min(1e-300), 1.0)
        new = torch.minimum(torch.maximum(theta + d, lo), hi)
        moved = (new - theta).abs().amax(-1)
        running = running & ~(at_goal & (moved <= loop.settle))
        theta = torch.where(running[:, None], new, theta)
        rows.append(theta.clone())
        if not running.any():
            break
    return Run(torch.stack(rows, 1), time.process_time() - start, iterations)


def escape_rows(
    joints: torch.Tensor,
    jac: torch.Tensor,
    centers: torch.Tensor,
    radii: torch.Tensor,
    link_radius: float,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per link and obstacle: clearance, unit normal and the row nᵀ J_q of the closest point q.

    Args:
        joints: (B, m + 1, p) joint positions [m] (link k is joints[k-1] - joints[k]).
        jac: (B, m + 1, p, m) their Jacobians.
        centers: (B, O, p) obstacle centres [m]; radii: (B, O) [m] (circles or balls).
        link_radius: The links' radius [m].

    Returns:
        d (B, m, O) [m], rows (B, m, O, m) with d's gradient ∂d/∂θ = nᵀ J_q, and t (B, m, O).
    """
    a, b = joints[:, :-1, None], joints[:, 1:, None]  # (B, m, 1, p)
    ja, jb = jac[:, :-1, None], jac[:, 1:, None]  # (B, m, 1, p, m)
    c = centers[:, None]  # (B, 1, O, p)
    ab = b - a
    t = (((c - a) * ab).sum(-1) / (ab * ab).sum(-1).clamp_min(1e-300)).clamp(0.0, 1.0)
    q = a + t[..., None] * ab  # (B, m, O, p)
    rel = q - c
    dist = rel.norm(dim=-1).clamp_min(1e-12)
    n = rel / dist[..., None]
    jq = (1 - t)[..., None, None] * ja + t[..., None, None] * jb  # (B, m, O, p, m)
    rows = (n[..., None] * jq).sum(-2)
    return dist - radii[:, None] - link_radius, rows, t


def closest_per_obstacle(d: torch.Tensor, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Each obstacle's closest link: (B, m, O), (B, m, O, m) -> d (B, O), rows (B, O, m)."""
    k = d.argmin(1)  # (B, O)
    dd = d.gather(1, k[:, None]).squeeze(1)
    rr = rows.gather(1, k[:, None, :, None].expand(-1, 1, -1, rows.shape[-1])).squeeze(1)
    return dd, rr


def escape_rate(d: torch.Tensor, influence: float, gain: float) -> torch.Tensor:
    """v = k_o (ρ/d − 1)_+ [m per iteration], zero beyond ρ; d clamped at 1 mm."""
    return gain * (influence / d.clamp_min(1e-3) - 1.0).clamp_min(0.0)


__all__ = [
    "METHODS",
    "LoopConfig",
    "Run",
    "Step",
    "closest_per_obstacle",
    "escape_rate",
    "escape_rows",
    "solve",
]
