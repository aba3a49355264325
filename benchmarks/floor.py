"""The floor: a minimal eager torch implementation of vanet's generation flow, for timing against.

The same motion as :class:`vanet.generation.Generator` with goal planners (W = w / |G − X|, the
inverse-distance schedule of Fig. 8), no fixed or failing joints and the ``quadratic`` gain: the
same flow (4)-(9), the same linearly implicit Euler step with Shampine's filtered error estimate,
the same acceptance rule (error <= 1, finite, V not increased), step-size controller and stopping
verdicts. What it leaves out is the generator's generality (holders, exchanges, planners of any
kind, per-step records of every quantity): it keeps the running elements in one working set that
is masked while most of it runs and compacted when fewer than half run, and it records only the
joint path (θ at every accepted step). The points and Jacobians come from the network's
``points_and_jacobian``, as the generator's should.

Use it to measure the per-iteration cost that the generator could reach::

    from floor import solve
    result = solve(network, goals, theta0, limits, SolverConfig(tol=1e-3))
    result.iterations  # loop passes: one step attempt of every running element each

It ends at the generator's final postures (``benchmarks/peers.py`` reports the largest difference).
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from vanet.generation import BLOCKED, SolverConfig, Status, output_inverse
from vanet.networks.base import KinematicsNetwork

#: Status codes, in :class:`vanet.generation.Status` order.
CODES = tuple(Status)
_MAX, _LOCAL, _STATIONARY, _CONVERGED = (
    CODES.index(s)
    for s in (Status.MAX_STEPS, Status.LOCAL_MINIMUM, Status.STATIONARY, Status.CONVERGED)
)


class FloorResult(NamedTuple):
    """What :func:`solve` returns for B goals.

    Attributes:
        theta: (B, m) final postures [rad].
        steps: (B,) accepted steps.
        status: (B,) indices into :data:`CODES`.
        iterations: Loop passes (each one step attempt of every running element).
        path: (R, m) every element's joint path (θ(0) and each accepted step's θ), element after
            element, or None without ``record``.
        offsets: (B + 1,) element b's rows of ``path`` are ``offsets[b] : offsets[b + 1]``.
    """

    theta: torch.Tensor
    steps: torch.Tensor
    status: torch.Tensor
    iterations: int
    path: torch.Tensor | None
    offsets: torch.Tensor | None

    def largest_step(self) -> torch.Tensor:
        """(B,) largest max_j |Δθ_j| between consecutive rows of each element's path [rad]."""
        if self.path is None:
            raise ValueError("solve(..., record=False) keeps no path")
        jump = (self.path[1:] - self.path[:-1]).abs().amax(-1)  # (R - 1,)
        same = torch.ones_like(jump, dtype=torch.bool)
        same[self.offsets[1:-1] - 1] = False  # a row and the next element's first row
        jump = torch.where(same, jump, 0.0)
        out = torch.zeros(self.theta.shape[0], dtype=jump.dtype)
        owner = torch.repeat_interleave(torch.arange(len(out)), self.offsets.diff())[1:]
        return out.scatter_reduce(0, owner, jump, "amax")


class _Flow(NamedTuple):
    ydot: torch.Tensor  # (W, m) du/ds
    dlam: torch.Tensor  # (W,) dλ/ds, the same for every λ^k
    stiff: torch.Tensor  # (W, m, m)
    V: torch.Tensor  # (W,)
    at_rest: torch.Tensor  # (W,)
    blocked: torch.Tensor  # (W,)
    zero: torch.Tensor  # (W,) δ ≈ 0
    converged: torch.Tensor  # (W,)


def _flow(opt, u, lam, x, jac, goals, weight, theta0, lo, half, half_r) -> _Flow:
    """Eqs. (4)-(9) at (u, Λ) with the points x, Jacobians jac and the step's weights."""
    w, m = u.shape
    e = goals - x  # (W, n, l)
    we = weight * e
    energy = 0.5 * (we * e).sum(-1)  # (W, n)
    lam_w = lam[..., None] * weight  # (W, n, l)
    flat = jac.flatten(1, 2)  # (W, n l, m)
    right = torch.cat(
        (
            (lam_w * e).flatten(1)[..., None],
            we.flatten(1)[..., None],
            lam_w.flatten(1)[..., None] * flat,
        ),
        -1,
    )
    prod = flat.transpose(1, 2) @ right  # (W, m, 2 + m)
    lam_delta, delta, gauss_newton = prod[..., 0], prod[..., 1], prod[..., 2:]
    sum_e, lam_e = energy.sum(-1), (lam * energy).sum(-1)
    d = theta0 - (half * torch.sin(u) + half + lo)
    p = lam_delta + d
    slope = half * torch.cos(u)
    gp = slope * p
    n_ld, n_delta, n_d = torch.linalg.vector_norm(torch.stack((lam_delta, delta, d)), dim=-1)
    num = 0.5 * n_ld**2 + n_delta * n_d
    gp2 = (gp * gp).sum(-1)
    gain = torch.where(gp2 > 0, num / torch.where(gp2 > 0, gp2, 1.0), 0.0)
    dlam = torch.where(sum_e > 0, n_delta * n_d / torch.where(sum_e > 0, sum_e, 1.0), 0.0)
    eye = torch.eye(m, dtype=u.dtype, device=u.device)
    stiff = (-opt.eta * gain)[:, None, None] * (
        slope[:, :, None] * (gauss_newton + eye) * slope[:, None, :]
    )
    forces = n_ld + n_d
    error = torch.linalg.vector_norm(e, dim=-1)  # (W, n); every weight is > 0
    return _Flow(
        ydot=opt.eta * gain[:, None] * gp,
        dlam=opt.eta * dlam,
        stiff=stiff,
        V=lam_e + 0.5 * (d * d).sum(-1),
        at_rest=(forces > 0) & (gp2 * opt.trap_gain <= (half_r * forces) ** 2),
        blocked=torch.linalg.vector_norm(p, dim=-1) > BLOCKED * forces,
        zero=n_delta <= opt.stationary_tol * sum_e,
        converged=(error <= opt.tol).all(-1),
    )


def solve(
    network: KinematicsNetwork,
    goals: torch.Tensor,
    theta0: torch.Tensor,
    limits: torch.Tensor,
    solver: SolverConfig | None = None,
    weight: float = 1.0,
    min_distance: float = 1e-5,
    record: bool = True,
) -> FloorResult:
    """Drive every element from θ(0) to its goals as vanet's generator does (module docstring).

    Args:
        network: The (frozen) network of the n points.
        goals: (B, n, l) or (B, l) (n = 1) desired points [m].
        theta0: (B, m) or (m,) start postures [rad], strictly inside ``limits``.
        limits: (m, 2) joint limits [rad].
        solver: vanet's solver options (default: its defaults); ``integrator`` must be ``implicit-euler``, ``gain``
            ``quadratic`` and ``lambda0`` one number.
        weight: w of the goal planners' W = w / max(|G − X|, min_distance).
        min_distance: The planners' distance floor [m].
        record: Keep the joint path.

    Returns:
        The :class:`FloorResult`.
    """
    with torch.inference_mode():  # as the generator's loop runs: no autograd bookkeeping
        return _solve(network, goals, theta0, limits, solver, weight, min_distance, record)


def _solve(network, goals, theta0, limits, solver, weight, min_distance, record) -> FloorResult:
    """:func:`solve`'s loop."""
    solver = solver or SolverConfig()
    if solver.integrator != "implicit-euler" or solver.gain != "quadratic":
        raise ValueError("the floor implements the implicit-euler integrator and quadratic gain")
    goals = goals if goals.ndim == 3 else goals[:, None]
    b, n = goals.shape[:2]
    theta0 = theta0.expand(b, -1).to(goals)
    m = theta0.shape[-1]
    limits = limits.to(goals)
    lo, half = limits[:, 0], 0.5 * (limits[:, 1] - limits[:, 0])
    half_r = half.max()
    opt = solver
    dev = goals.device
    out_theta, out_steps = theta0.clone(), torch.zeros(b, dtype=torch.long, device=dev)
    out_status = torch.full((b,), CODES.index(Status.RUNNING), device=dev)

    ids = torch.arange(b, device=dev)
    u = output_inverse(theta0, limits)
    lam = torch.full((b, n), float(opt.lambda0), dtype=goals.dtype, device=dev)
    s = torch.zeros(b, dtype=goals.dtype, device=dev)
    h = torch.zeros_like(s)
    steps = torch.zeros(b, dtype=torch.long, device=dev)
    alive = torch.ones(b, dtype=torch.bool, device=dev)
    th0, gl = theta0, goals
    x, jac = network.points_and_jacobian(theta0)
    eye = torch.eye(m, dtype=goals.dtype, device=dev)
    rows = [(ids, theta0)] if record else []
    iterations = 0
    while True:
        dist = torch.linalg.vector_norm(gl - x, dim=-1, keepdim=True).clamp_min(min_distance)
        wgt = (weight / dist).expand_as(x)  # the step's plan (7), held during the step
        fl = _flow(opt, u, lam, x, jac, gl, wgt, th0, lo, half, half_r)
        # The verdict: later rules win, as in Generator._verdict.
        stuck = (h > 0) & (opt.eta * h < opt.min_step * (1 + opt.eta * s))
        rest = fl.at_rest | stuck
        code = torch.where(steps >= opt.max_steps, _MAX, -1)
        code = torch.where(rest & fl.blocked, _LOCAL, code)
        code = torch.where((rest & ~fl.blocked) | fl.zero, _STATIONARY, code)
        code = torch.where(fl.converged, _CONVERGED, code)
        ending = alive & (code >= 0)
        if bool(ending.any()):
            done = ids[ending]
            out_status[done] = code[ending]
            out_theta[done] = half * torch.sin(u[ending]) + half + lo
            out_steps[done] = steps[ending]
            alive = alive & ~ending
            left = int(alive.sum())
            if left == 0:
                break
            if 2 * left < len(ids):  # compact the working set
                keep = alive.nonzero()[:, 0]
                ids, u, lam, s, h, steps, th0, gl, x, jac, wgt, alive = (
                    t[keep] for t in (ids, u, lam, s, h, steps, th0, gl, x, jac, wgt, alive)
                )
                fl = _Flow(*(f[keep] for f in fl))
        iterations += 1
        speed = fl.ydot.abs().amax(-1)
        hs = torch.where(h > 0, h, opt.first_step / torch.where(speed > 0, speed, 1.0))
        ha = torch.where(alive, hs, 0.0)
        lu = torch.linalg.lu_factor_ex(eye - ha[:, None, None] * fl.stiff)[:2]
        du = torch.linalg.lu_solve(*lu, (ha[:, None] * fl.ydot)[..., None])[..., 0]
        u_new, lam_new = u + du, lam + (ha * fl.dlam)[:, None]
        theta_new = half * torch.sin(u_new) + half + lo
        x_new, jac_new = network.points_and_jacobian(theta_new)
        new = _flow(opt, u_new, lam_new, x_new, jac_new, gl, wgt, th0, lo, half, half_r)
        local = 0.5 * ha[:, None] * (new.ydot - fl.ydot)
        diff = torch.linalg.lu_solve(*lu, local[..., None])[..., 0]
        scale = opt.atol + opt.rtol * torch.maximum(u.abs(), u_new.abs())
        err = torch.nan_to_num((diff.abs() / scale).amax(-1), nan=torch.inf)
        finite = torch.isfinite(u_new).all(-1) & torch.isfinite(lam_new).all(-1)
        ok = alive & (err <= 1.0) & finite & torch.isfinite(new.V) & (new.V <= fl.V)
        u = torch.where(ok[:, None], u_new, u)
        lam = torch.where(ok[:, None], lam_new, lam)
        x = torch.where(ok[:, None, None], x_new, x)
        jac = torch.where(ok[:, None, None, None], jac_new, jac)
        s = torch.where(ok, s + ha, s)
        steps = steps + ok
        factor = (0.9 * err.clamp_min(1e-10) ** -0.5).clamp(0.2, 5.0)
        factor = torch.where(~ok & (err <= 1.0), factor.clamp_max(0.5), factor)
        h = torch.where(alive, hs * factor, hs)
        if record:
            rows.append((ids[ok], theta_new[ok]))
    path = offsets = None
    if record:
        owner = torch.cat([i for i, _ in rows])
        order = torch.sort(owner, stable=True).indices
        path = torch.cat([t for _, t in rows])[order]
        offsets = torch.cat((owner.new_zeros(1), torch.bincount(owner, minlength=b).cumsum(0)))
    return FloorResult(out_theta, out_steps, out_status, iterations, path, offsets)


__all__ = ["CODES", "FloorResult", "solve"]
