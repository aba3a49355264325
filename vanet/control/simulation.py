"""Simulation of the closed loop of Sec. IV from rest until the arm comes to rest (or a final time).

The state y = (θ, θ̇, q, D) is integrated by an ODE integrator of :mod:`vanet.integrators`; D is the
energy dissipated so far (Ḋ = −Ḣ as derived), so that H + D = H(0) checks the derivation along
every run. The result is sampled every ``record_dt``.

A batch of B runs (different starts, goals, gains or μ settings: the controller's batched gains)
is integrated side by side, each run with its own time, step size and error test: every iteration
tries one step of every running run, and each run accepts or rejects its own (as the generation
loop masks its elements), so run b of a batch takes exactly the steps it takes alone. A run ends
on its own, at rest or at ``t_final``; the loop goes on with the others.

The steps are computed by the eager loop below (torch operations: the reference) or by a
compiled kernel of the whole step (:mod:`vanet.control.compiled_loop`), as
:attr:`ControlOptions.backend` and :mod:`vanet.control.control_backend` decide; the result says which.
"""

from __future__ import annotations

import math
import time

import torch

from vanet.control.compiled_loop import run_kernel
from vanet.control.control_backend import PROBE_SECONDS, Plan
from vanet.control.control_result import SAMPLED, ControlBatch, ControlResult, Status
from vanet.control.law import Controller, ControlState
from vanet.control.options import ControlOptions
from vanet.control.potentials import joint_displacement, manipulability
from vanet.errors import VanetError
from vanet.integrators import ODEIntegrator
from vanet.progress import bar as progress_bar


def simulate(
    controller: Controller,
    theta0: torch.Tensor,
    q0: float,
    integrator: ODEIntegrator,
    options: ControlOptions | None = None,
    dtheta0: torch.Tensor | None = None,
) -> ControlResult:
    """Integrate the closed loop of one run from ``theta0`` until ``options.t_final`` or rest.

    Args:
        controller: The closed loop (unbatched gains).
        theta0: (m,) initial posture θ(0) [rad].
        q0: Initial multiplier state q(0).
        integrator: The ODE integrator (its ``dt`` is the first step).
        options: How long, how sampled, when at rest, which backend (:class:`ControlOptions`;
            None: its defaults).
        dtheta0: (m,) initial joint velocities [rad/s] (default zero).

    Returns:
        The sampled run.
    """
    batch = simulate_batch(
        controller,
        theta0.reshape(1, -1),
        torch.tensor([q0], dtype=torch.float64),
        integrator,
        options,
        None if dtheta0 is None else dtheta0.reshape(1, -1),
    )
    return batch.element(0)


def simulate_batch(
    controller: Controller,
    theta0: torch.Tensor,
    q0: torch.Tensor,
    integrator: ODEIntegrator,
    options: ControlOptions | None = None,
    dtheta0: torch.Tensor | None = None,
) -> ControlBatch:
    """Integrate B runs of the closed loop side by side, each until its own rest or ``t_final``.

    Args:
        controller: The closed loop; batched gains have one row per run.
        theta0: (B, m) initial postures [rad].
        q0: (B,) initial multiplier states.
        integrator: The ODE integrator (its ``dt`` is every run's first step).
        options: As in :func:`simulate`; the progress bar shows the slowest running run's time.
        dtheta0: (B, m) initial joint velocities [rad/s] (default zero).

    Returns:
        The B sampled runs, with the backend that computed them.

    Raises:
        VanetError: Gains for another number of runs, ``backend: compiled`` for a closed loop
            no kernel covers, or a run that diverged or whose step fell below ``dt_min``.
    """
    options = ControlOptions() if options is None else options
    _check_kinematics(controller)
    theta0 = theta0.to(torch.float64)
    b, m = theta0.shape
    if controller.batch not in (None, b):
        raise VanetError(f"the controller has gains for {controller.batch} runs, not {b}")
    plan = Plan(options, controller, integrator, theta0)
    return _simulate(controller, theta0, q0, integrator, options, dtheta0, plan)


def _simulate(controller, theta0, q0, integrator, options, dtheta0, plan: Plan) -> ControlBatch:
    """:func:`simulate_batch` with its backend chosen (``plan``)."""
    b = theta0.shape[0]
    dtheta0 = torch.zeros_like(theta0) if dtheta0 is None else dtheta0.to(theta0)
    t_final = options.t_final
    bar = progress_bar(
        desc="control", total=t_final, unit="s", decimals=2, enabled=options.progress
    )
    with torch.inference_mode(), bar:
        q = q0.to(theta0)[:, None]
        y = torch.cat((theta0, dtheta0, q, torch.zeros_like(q)), -1)
        loop = _Loop(controller, integrator, t_final, options.record_dt, y)
        loop.sample(torch.arange(b), *options.tests)
        if bool(loop.running.any()):
            if plan.kernel is None and plan.requested == "compiled":
                plan.compile("asked for")
            if plan.kernel is not None:
                run_kernel(loop, plan.kernel, options, bar)
            else:
                _run_eager(loop, plan, options, bar)
    return _result(controller, loop, theta0, plan)


def _check_kinematics(controller: Controller) -> None:
    """Refuse subsystems whose kinematics is a network object instead of its points_and_jacobian."""
    kin = controller.subsystems.kinematics
    if hasattr(kin, "points_and_jacobian"):
        raise VanetError(
            f"the subsystems' kinematics is a {type(kin).__name__}: pass its points_and_jacobian "
            "(θ -> (X_v, J_v)), not the network"
        )


def _run_eager(loop: _Loop, plan: Plan, options: ControlOptions, bar) -> None:
    """The eager loop until every run has ended; ``auto`` may hand over to a kernel on the way."""
    start = time.process_time()
    check = PROBE_SECONDS
    while True:
        due = loop.advance()
        if bool(due.any()):  # running changes only here
            loop.sample(due.nonzero()[:, 0], *options.tests)
            if not bool(loop.running.any()):
                return
            if options.progress:
                bar.update(float(loop.t[loop.running].min()) - bar.n)
        if plan.requested == "auto" and (spent := time.process_time() - start) >= check:
            check = spent + PROBE_SECONDS
            slowest = float(loop.t[loop.running].min())
            if plan.worth_compiling(spent, slowest, loop.t_final - slowest):
                run_kernel(loop, plan.kernel, options, bar)
                return


class _Loop:
    """The masked state of a batch of runs (see :func:`simulate_batch`)."""

    def __init__(self, controller, integrator, t_final, record_dt, y):
        b = y.shape[0]
        self.controller, self.integrator = controller, integrator
        self.t_final, self.record_dt = t_final, record_dt
        self.y, self.t = y, torch.zeros(b, dtype=y.dtype)
        self.h = torch.full((b,), integrator.dt, dtype=y.dtype)
        self.t_sample = torch.zeros(b, dtype=y.dtype)
        self.slope, self.fresh = torch.zeros_like(y), torch.zeros(b, dtype=torch.bool)
        self.steps = torch.zeros(b, dtype=torch.long)
        self.running = torch.ones(b, dtype=torch.bool)
        self.status: list[Status | None] = [None] * b
        self.samples: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = []
        self._active: tuple[int, torch.Tensor, Controller] | None = None

    def _where(self, b: int) -> str:
        return f" of run {b}" if self.y.shape[0] > 1 else ""

    def running_controller(self) -> tuple[torch.Tensor, Controller]:
        """The running runs' rows and their closed loop (selected anew when a run ends)."""
        rows = self.running.nonzero()[:, 0]
        if self._active is None or self._active[0] != len(rows):
            self._active = (len(rows), rows, self.controller.select(rows))
        return self._active[1], self._active[2]

    def advance(self) -> torch.Tensor:
        """Try one step of every running run; returns the runs (B,) that reached a sample.

        The bookkeeping is a few whole-batch tensor operations: the running rows are gathered
        (nothing to gather while every run runs), each run keeps its attempt where its error test
        passes (``torch.where``) and the rows are written back in one indexed copy per field.
        """
        rows, ctl = self.running_controller()
        integ = self.integrator
        full = rows.shape[0] == self.y.shape[0]
        pick = (lambda v: v) if full else (lambda v: v[rows])
        y, t, h, fresh = pick(self.y), pick(self.t), pick(self.h), pick(self.fresh)
        slope = pick(self.slope) if bool(fresh.all()) else ctl.rhs(t, y)
        h = torch.minimum(h, self.t_final - t)  # only the last step is cut, to end at t_final
        jac = ctl.jacobian(t, y, slope) if integ.needs_jacobian else None
        attempt = integ.attempt(ctl.rhs, t, y, h, slope, jac)
        error = attempt.error
        if bool(error.isnan().any()):
            k = int(error.isnan().nonzero()[0, 0])
            where = self._where(int(rows[k]))
            raise VanetError(f"integrator: non-finite state{where} at t = {float(t[k]):.6g} s")
        ok = error <= 1.0
        h_next = integ.resize(h, error)
        small = ~ok & (h_next < integ.dt_min)
        if bool(small.any()):
            k = int(small.nonzero()[0, 0])
            raise VanetError(
                f"integrator: step below {integ.dt_min:g} s{self._where(int(rows[k]))} "
                f"at t = {float(t[k]):.6g} s"
            )
        y = torch.where(ok[:, None], attempt.y, y)
        t = torch.where(ok, t + h, t)
        if attempt.slope is not None:  # FSAL: an accepted step's last stage is the next slope
            slope, fresh = torch.where(ok[:, None], attempt.slope, slope), torch.ones_like(ok)
        else:
            fresh = ~ok
        reached = ok & (t >= pick(self.t_sample) * (1 - 1e-12))
        if full:
            self.y, self.t, self.h, self.slope, self.fresh = y, t, h_next, slope, fresh
            self.steps += ok
            return reached
        self.y[rows], self.t[rows], self.h[rows] = y, t, h_next
        self.slope[rows], self.fresh[rows] = slope, fresh
        self.steps[rows] += ok
        due = torch.zeros_like(self.running)
        due[rows] = reached
        return due

    def sample(
        self, rows: torch.Tensor, rest_velocity: float, rest_delta: float, goal_tolerance: float
    ) -> None:
        """Record the runs ``rows`` at their current state; end those at rest or at t_final."""
        y, t = self.y[rows], self.t[rows]
        self.samples.append((rows, t, y))  # y[rows] is a copy
        ctl = self.controller
        theta, dtheta, _ = ctl.split(y)
        still = dtheta.abs().amax(-1) < rest_velocity
        capped = t >= self.t_final * (1 - 1e-12)
        finite = torch.isfinite(y).all(-1)
        # one host sync for the three questions (most samples: all finite, none still or capped)
        diverged, any_still, any_capped = torch.stack(
            (~finite.all(), still.any(), capped.any())
        ).tolist()
        if diverged:
            k = int((~finite).nonzero()[0, 0])
            raise VanetError(
                f"the simulation{self._where(int(rows[k]))} diverged at t = {float(t[k]):.6g} s "
                "(try a smaller dt)"
            )
        if not (any_still or any_capped):  # nothing ends: the next sample times only
            self.t_sample[rows] = self._next_sample(t)
            return
        rest = torch.zeros_like(still)
        if any_still:
            quiet = ctl.select(rows[still])
            theta_s = theta[still]
            rest[still] = torch.linalg.vector_norm(quiet.delta(theta_s), dim=-1) < rest_delta
            x = quiet.subsystems.kinematics(theta_s)[0][:, -1]  # (k, l): the last point
            near = torch.linalg.vector_norm(x - quiet.subsystems.targets[..., -1, :], dim=-1)
            at_goal = torch.zeros_like(still)
            at_goal[still] = near < goal_tolerance
        capped = ~rest & capped
        for k in (rest | capped).nonzero()[:, 0].tolist():
            if rest[k]:
                self.status[int(rows[k])] = (
                    Status.AT_GOAL if bool(at_goal[k]) else Status.AT_REST_ELSEWHERE
                )
            else:
                self.status[int(rows[k])] = Status.TIME_CAP
        self.running[rows[rest | capped]] = False
        go = ~(rest | capped)
        self.t_sample[rows[go]] = self._next_sample(t[go])

    def _next_sample(self, t: torch.Tensor) -> torch.Tensor:
        """The next sample time after ``t``: the next multiple of record_dt, at most t_final."""
        ahead = self.record_dt * (torch.floor(t / self.record_dt + 1e-9) + 1)
        return ahead.clamp_max(self.t_final)


#: The samples evaluated per call in :func:`_result`: large enough that torch's per-call cost is
#: small, small enough that the evaluation's temporaries stay in the CPU's cache.
RESULT_CHUNK = 8192


def _result(controller: Controller, loop: _Loop, theta0: torch.Tensor, plan: Plan) -> ControlBatch:
    """Evaluate the samples (:data:`RESULT_CHUNK` at a time) and lay the runs side by side."""
    b = theta0.shape[0]
    rows = torch.cat([r for r, _, _ in loop.samples])
    order = torch.sort(rows, stable=True).indices  # by run, in time within each run
    rows = rows[order]
    t = torch.cat([t for _, t, _ in loop.samples])[order]
    ys = torch.cat([y for _, _, y in loop.samples])[order]
    counts = torch.bincount(rows, minlength=b)
    slot = torch.arange(len(rows)) - (torch.cumsum(counts, 0) - counts)[rows]  # index in its run
    span = int(counts.max())
    fields: dict[str, torch.Tensor] = {}
    for start in range(0, len(rows), RESULT_CHUNK):
        part = slice(start, start + RESULT_CHUNK)
        values = _values(controller, rows[part], t[part], ys[part], theta0)
        for name in SAMPLED:
            v = values[name]
            if name not in fields:
                fields[name] = torch.full((b, span, *v.shape[1:]), math.nan, dtype=v.dtype)
            fields[name][rows[part], slot[part]] = v
    targets = controller.subsystems.targets.expand(b, -1, -1)
    status = tuple(s if s is not None else Status.TIME_CAP for s in loop.status)
    return ControlBatch(
        fields, targets, counts, status, loop.steps, plan.compile_seconds, plan.backend, plan.note
    )


def _values(
    controller: Controller,
    rows: torch.Tensor,
    t: torch.Tensor,
    ys: torch.Tensor,
    theta0: torch.Tensor,
) -> dict[str, torch.Tensor]:
    """The sampled fields (:data:`SAMPLED`) at the states ``ys`` (k, d) of the runs ``rows`` (k,)."""
    theta, dtheta, q = controller.split(ys)
    st: ControlState = controller.select(rows).evaluate(theta, dtheta, q)
    arm = controller.dynamics.arm
    return {
        "t": t,
        "theta": theta,
        "dtheta": dtheta,
        "q": q,
        "mu": st.mu,
        "tau": st.tau,
        "tau_i": st.tau_i,
        "delta": st.delta,
        "points": st.points,
        "joints": arm.joint_positions(theta),
        "H": st.energy,
        "K": st.kinetic,
        "U": st.stops,
        "E": st.error,
        "Q": st.potential,
        "dissipated": ys[:, -1],
        "displacement": joint_displacement(theta, theta0[rows]),
        "manipulability": manipulability(arm, theta),
    }


__all__ = ["simulate", "simulate_batch"]
