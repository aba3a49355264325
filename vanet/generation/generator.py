"""The generator: steps a batch of motions of the flow (4)-(9) until each element stops.

Each batch element has its own step size and stops on its own. The elements are stepped together
as one working set; an element that has stopped stays in it (masked: it takes steps of size 0)
until fewer than :data:`COMPACT` of the working set still run, when the set is compacted to the
running ones. So the loop gathers and scatters the set O(log B) times, not every step.

One iteration: plan (each subsystem's X^{k*}, W^k from its own point), the flow at the current
state with that plan, a record of the state if it is new, the verdict
(:func:`vanet.generation.stop_rule.verdict`: the flow's rest, or with ``solver.stop: goal`` the
first arrival), and one try of a step (accepted where V (9) does not increase and the local error
is within the path tolerance).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import torch

from vanet.errors import ArmError, ConfigError
from vanet.generation import kernel_loop
from vanet.generation.equilibrium import EquilibriumSteps
from vanet.generation.exchange import Exchange, InProcessExchange
from vanet.generation.flow import Flow, Motion, Problem
from vanet.generation.flow_backend import SWITCH_AFTER, Choice, choose, remember, switched
from vanet.generation.solver import RUNNING, SolverConfig
from vanet.generation.stop_rule import verdict
from vanet.generation.subsystems import Kinematics, SubsystemGroup
from vanet.generation.trajectory import Recorder, Trajectory
from vanet.generation.working_set import Batch, Planning, Run
from vanet.integrators import INTEGRATORS
from vanet.networks.base import KinematicsNetwork
from vanet.planning.base_planner import Planner
from vanet.progress import bar as progress_bar

#: The default solver options.
DEFAULT = SolverConfig()
#: The working set is compacted to its running elements when fewer than this fraction still run.
COMPACT = 0.5


class Generator:
    """The trajectory-generation mode of a set of subsystems.

    Args:
        groups: The holders (frozen networks with their subsystems' planners), in subsystem order.
        limits: (m, 2) joint limits [rad] of the output function (24).
        solver: Integration and stopping options.
        fixed: Joints whose input units are clamped (26): (m,) or (B, m) booleans, or None.
        exchange: How holders' partial sums are added (default: in-process).
        failures: (m,) or (B, m) time variable s at which each joint fails during the motion
            (inf: never); from then on (26) clamps it. Steps are shortened to end exactly there.
    """

    def __init__(
        self,
        groups: Sequence[SubsystemGroup],
        limits: torch.Tensor,
        solver: SolverConfig = DEFAULT,
        fixed: torch.Tensor | None = None,
        exchange: Exchange | None = None,
        failures: torch.Tensor | None = None,
    ):
        try:
            solver.check()
        except ValueError as exc:
            raise ConfigError(f"solver.{exc}") from exc
        self.groups = tuple(groups)
        self.limits = limits
        self.solver = solver
        self.fixed = fixed
        self.failures = failures
        self.exchange = exchange or InProcessExchange()
        self.motion = Motion(self.groups, limits, solver, self.exchange)
        self._failing = failures is not None and bool(torch.isfinite(failures).any())
        steps = EquilibriumSteps if solver.mode == "equilibrium" else INTEGRATORS[solver.integrator]
        self.integrator = steps(atol=solver.atol, rtol=solver.rtol)
        #: The loop the last run took (:func:`vanet.generation.flow_backend.choose`).
        self.choice = Choice("eager")
        #: The whole system's number of subsystems and the index of the first one held here.
        self.n, self.first = self.exchange.layout(self.motion.slices[-1].stop)

    @classmethod
    def from_network(
        cls,
        network: KinematicsNetwork,
        planners: Sequence[Planner],
        limits: torch.Tensor,
        solver: SolverConfig = DEFAULT,
        fixed: torch.Tensor | None = None,
        split: bool = False,
    ) -> Generator:
        """One holder for all subsystems or, with ``split``, one per subsystem (``select``)."""
        if not split:
            groups = [SubsystemGroup(network, planners)]
        else:
            groups = [SubsystemGroup(network.select([k]), [pl]) for k, pl in enumerate(planners)]
        return cls(groups, limits, solver, fixed)

    def kinematics(self, u: torch.Tensor) -> list[Kinematics]:
        """Every holder's points and Jacobians at θ = ḡ(u) (24)."""
        return self.motion.kinematics(u)

    def flow(self, y, kins, theta0, free, plans) -> Flow:
        """Eqs. (4)-(9) at state y = (u, Λ) for the holders' plans (:meth:`Motion.flow`)."""
        return self.motion.flow(y, kins, theta0, free, plans)

    # -- the run -------------------------------------------------------------------------------

    def run(self, theta0: torch.Tensor, lambda0=None, progress: bool = False) -> Trajectory:
        """Drive the networks' inputs from θ(0) to an equilibrium.

        Args:
            theta0: (B, m) or (m,) initial postures [rad], within the limits; a joint exactly at a
                limit has ḡ' = 0 and is refused unless fixed.
            lambda0: λ^i(0) of the whole system as a scalar, (n,) or (B, n) (default:
                ``solver.lambda0``); a holder of some subsystems keeps theirs.
            progress: Show a progress bar on stderr.

        Returns:
            The :class:`Trajectory`, with a :class:`Status` per batch element. An exception raised
            during the run (e.g. a lost rank) carries the trajectory so far as ``partial``
            (elements still running have the status ``running``).
        """
        # The loop runs in inference mode (no autograd bookkeeping per op: a quarter of a small
        # batch's time); the trajectory is built outside it, as ordinary tensors.
        theta0 = theta0.reshape(-1, theta0.shape[-1])
        lambda0 = self.solver.lambda0 if lambda0 is None else lambda0
        self.choice = choose(self, theta0)
        with torch.inference_mode():
            if self.choice.kernel is None:
                record, steps, codes, arrival = self._eager(theta0, lambda0, progress)
            else:
                assert self.choice.spec is not None
                record, steps, codes, arrival = kernel_loop.run(
                    self, self.choice.kernel, self.choice.spec, theta0, lambda0, progress, COMPACT
                )
        return record.trajectory(steps, codes, arrival, self.choice.backend, self.choice.reason)

    def _eager(self, theta0: torch.Tensor, lambda0, progress: bool):
        """The eager loop, handing the rest over to a kernel where ``auto`` says so."""
        run = self._begin(theta0, lambda0)
        due = time.process_time() + SWITCH_AFTER if self.choice.switch else None
        if self._loop(run, progress, due):  # the eager loop ran long: compile, go on compiled
            self.choice = switched(self.choice, theta0)
            if self.choice.kernel is not None:
                remember(self, self.choice, theta0)
                assert self.choice.spec is not None
                return kernel_loop.resume(
                    self, self.choice.kernel, self.choice.spec, run, progress, COMPACT
                )
            self._loop(run, progress, None)
        return run.record, run.steps, run.codes, run.arrival

    def _begin(self, theta0: torch.Tensor, lambda0) -> Run:
        """An eager run at s = 0."""
        batch = self._start(theta0, lambda0)
        required = self.exchange.gather([g.required[None] for g in self.groups])[0]
        optional = ~(required if required.any() else ~required).to(theta0.device)
        return Run(
            batch,
            Planning(self.groups, batch),
            optional,
            Recorder(self.solver.record, theta0.shape[0]),
            batch.code.clone(),
            batch.steps.clone(),
            batch.arrival.clone(),
        )

    def _loop(self, run: Run, progress: bool, due: float | None) -> bool:
        """:meth:`run`'s eager loop on ``run``; whether it stopped to hand the run over.

        It runs until every element has stopped (False) or, with ``due``, the process's CPU time
        has passed it (True: the run is handed over).
        """
        b = run.codes.shape[0]
        # A batch counts its goals done (a total, hence the time left); one motion its steps.
        bar = progress_bar(
            desc="generation", total=b if b > 1 else None, unit="goal" if b > 1 else "it",
            enabled=progress,
        )  # fmt: skip
        try:
            while True:
                running = self._iterate(run.batch, run.planning, run.optional, run.record)
                bar.update(1 if b == 1 else b - running - bar.n)
                if progress:
                    bar.set_postfix(running=running)
                if running == 0:
                    break
                if running < COMPACT * len(run.batch.ids):
                    run.keep()
                    run.batch = run.batch.select((run.batch.code == RUNNING).nonzero()[:, 0])
                    run.planning.compacted = True
                if due is not None and time.process_time() > due:
                    run.keep()
                    return True
        except Exception as exc:  # the motion up to the failure, e.g. for a lost rank's file
            run.keep()
            if run.record.shapes:
                with torch.inference_mode(False):
                    partial = run.record.trajectory(run.steps, run.codes, run.arrival)
                exc.partial = partial  # type: ignore[attr-defined]
            raise
        finally:
            bar.close()
        run.keep()
        return False

    def initial(self, theta0: torch.Tensor, lambda0) -> tuple[torch.Tensor, torch.Tensor]:
        """y(0) = (u(0), Λ(0)) (B, m + n_local) and the fixed joints (B, m) of θ(0) (B, m).

        Raises:
            ArmError: θ(0) outside the limits, a free joint exactly at one, or a bad λ(0).
        """
        b, m = theta0.shape
        lo, hi, fixed, some_fixed = self._bounds(theta0)
        fixed = fixed.expand(b, m)
        inside = (theta0 > lo) & (theta0 < hi)
        if some_fixed:  # a fixed joint may sit at a limit (26)
            inside = inside | (fixed & (theta0 >= lo) & (theta0 <= hi))
        if not bool(inside.all()):
            self._refuse(theta0, lo, hi, fixed)
        if isinstance(lambda0, (int, float)):  # one value: made at its shape (one operation)
            lam = theta0.new_full((b, self.n), float(lambda0))
        else:
            lam = torch.as_tensor(lambda0, dtype=theta0.dtype, device=theta0.device)
        if lam.ndim == 1 and lam.numel() not in (1, self.n):
            each = "" if self.n == 1 else f", or one per subsystem ({self.n})"
            raise ArmError(f"lambda0: expected one value{each}, got {lam.numel()}")
        lam = lam.expand(b, self.n) if lam.ndim < 2 else lam
        held = self.motion.slices[-1].stop
        if (self.first, held) != (0, self.n):  # the held ones' (a holder of some subsystems)
            lam = lam[:, self.first : self.first + held]
        return torch.cat((self.motion.output.inverse(theta0), lam), -1), fixed

    def _bounds(self, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, bool]:
        """θ_min and θ_max (m,), the fixed joints ((m,) or (B, m) bool) and whether any is fixed.

        In ``like``'s dtype and device, kept (a loop that asks for one motion at a time pays for
        the conversions once) while :attr:`limits` and :attr:`fixed` are the same objects.
        """
        kept = self.__dict__.setdefault("_kept_bounds", {})
        key = (like.dtype, like.device)
        entry = kept.get(key)
        if entry is None or entry[0] is not self.limits or entry[1] is not self.fixed:
            with torch.inference_mode(False):  # ordinary tensors, also when first asked inside
                limits = self.limits.to(like)
                m = limits.shape[0]
                fixed = torch.zeros(m, dtype=torch.bool) if self.fixed is None else self.fixed
                fixed = fixed.to(like.device)
                bounds = (limits[:, 0], limits[:, 1], fixed, bool(fixed.any()))
            entry = kept[key] = (self.limits, self.fixed, bounds)
        return entry[2]

    @staticmethod
    def _refuse(theta0, lo, hi, fixed) -> None:
        """Raise for the first element of θ(0) outside the limits or at one of a free joint."""
        outside = (theta0 < lo) | (theta0 > hi)
        at_limit = ((theta0 == lo) | (theta0 == hi)) & ~fixed
        for bad, why in ((outside, "outside"), (at_limit, "exactly at")):
            if bad.any():
                i, j = (int(v) for v in bad.nonzero()[0])
                hint = ": ḡ' = 0 there (24), the joint could never move" if why != "outside" else ""
                raise ArmError(
                    f"theta0[{i}][{j}] = {float(theta0[i, j]):g} rad is {why} joint {j + 1}'s "
                    f"limits [{float(lo[j]):g}, {float(hi[j]):g}]{hint}"
                )

    def _start(self, theta0: torch.Tensor, lambda0) -> Batch:
        """The whole batch at s = 0: y(0) = (u(0), Λ(0)), the kinematics there, planners reset."""
        b, m = theta0.shape
        y, fixed = self.initial(theta0, lambda0)
        kins = self.kinematics(y[:, :m])
        for g, kin in zip(self.groups, kins):
            g.reset(kin.points)
        fail = torch.full_like(theta0, torch.inf)
        if self.failures is not None:
            fail = fail.minimum(self.failures.to(theta0))
        s = torch.zeros(b, dtype=theta0.dtype, device=theta0.device)
        steps = torch.zeros(b, dtype=torch.long, device=theta0.device)
        return Batch(
            ids=torch.arange(b, device=theta0.device),
            y=y,
            kins=kins,
            s=s,
            h=torch.zeros_like(s),
            steps=steps,
            code=torch.full_like(steps, RUNNING),
            arrival=torch.full_like(s, torch.nan),
            fresh=torch.ones(b, dtype=torch.bool, device=theta0.device),
            theta0=theta0,
            free=(~fixed).to(theta0.dtype),
            fail=fail,
        )

    def _iterate(self, batch: Batch, planning: Planning, optional, record: Recorder) -> int:
        """One iteration on the working set, updated in place; returns how many still run."""
        opt = self.solver
        plans = planning.plans(batch)
        if not self._failing:
            pending, free = None, batch.free
        else:
            pending = batch.fail > batch.s[:, None] * (1 + 1e-12)  # joints not failed yet
            free = batch.free * pending
        fl, row, act = self._assess(batch, free, plans, optional)
        record.add(batch.ids, batch.fresh, row)
        count = int(act.sum())
        if not count:
            return 0
        h = batch.h
        if not batch.started:  # the first step moves u by first_step; later ones have h > 0
            speed = fl.ydot[:, : batch.theta0.shape[-1]].abs().amax(-1)
            h = torch.where(h > 0, h, opt.first_step / torch.where(speed > 0, speed, 1.0))
            batch.started = True
        if pending is not None:  # a step ends where a joint fails
            h = h.minimum(torch.where(pending, batch.fail - batch.s[:, None], torch.inf).amin(-1))
        self._advance(batch, h, act, free, plans, fl)
        return count

    def _assess(self, batch: Batch, free, plans, optional) -> tuple[Flow, dict, torch.Tensor]:
        """The flow at the working set's state, its record row, and the elements that step.

        The set's status codes and arrivals (the first s at which every required point is within
        ``tol``) are updated.
        """
        y, kins, s = batch.y, batch.kins, batch.s
        fl = self.motion.flow(y, kins, batch.theta0, free, plans)
        points, targets, weights, lam = self.exchange.gather_many(
            [k.points for k in kins],
            [t for t, _ in plans],
            [w for _, w in plans],
            [y[:, batch.theta0.shape[-1] :]],
        )
        row = {
            "s": s,
            "theta": fl.theta,
            "points": points,
            "V": fl.V,
            "E": fl.E,
            "lam": lam,
            "A": fl.A,
            "delta": fl.delta,
            "targets": targets,
            "weights": weights,
        }
        running = batch.code == RUNNING
        done, arrived = self._verdict(fl, optional, batch.steps, batch.h, s)
        batch.arrival = torch.where(running & arrived & batch.arrival.isnan(), s, batch.arrival)
        batch.code = torch.where(running & (done >= 0), done, batch.code)
        return fl, row, running & (done < 0)

    def _advance(self, batch: Batch, h, act, free, plans, fl: Flow) -> None:
        """One try of a step of size ``h`` (W,) for the elements ``act``, on the working set.

        Accepted where V and the error allow: the set's state, kinematics, s, steps, next step
        sizes and ``fresh`` (the accepted ones) are updated.
        """
        y, kins, s = batch.y, batch.kins, batch.s
        m = batch.theta0.shape[-1]
        problem = Problem(self.motion, batch.theta0, free, plans)
        prop = self.integrator.step(problem, y, fl, torch.where(act, h, 0.0))
        err = torch.nan_to_num(prop.error, nan=torch.inf)
        change = prop.y - y  # every λ^k changes by the same amount (6)
        bound = fl.V
        if self.integrator.decrease:  # V must fall by that fraction of its predicted decrease
            model = (fl.grad * change[:, :m]).sum(-1) + fl.sum_e * change[:, m]  # ~ΔV
            bound = bound + self.integrator.decrease * model
        ok = (
            act
            & (err <= 1.0)
            & torch.isfinite(prop.y).all(-1)
            & torch.isfinite(prop.at.V)
            & (prop.at.V <= bound)
            # dλ/ds >= 0 (6): a combination of stages with negative weights (rkf45, ros34pw2)
            # can lower λ where a stage's slope is large; that is not a step of the flow.
            & (change[:, m:] >= 0).all(-1)
        )
        kins = [
            Kinematics(
                torch.where(ok[:, None, None], new.points, old.points),
                torch.where(ok[:, None, None, None], new.jacobian, old.jacobian),
            )
            for new, old in zip(prop.at.kins, kins)
        ]
        batch.y = torch.where(ok[:, None], prop.y, y)
        batch.kins = kins
        batch.s = torch.where(ok, s + h, s)
        batch.steps = batch.steps + ok
        batch.h = torch.where(act, self.integrator.resize(h, err, ok), h)
        batch.fresh = ok

    def _verdict(self, fl: Flow, optional, steps, h, s) -> tuple[torch.Tensor, torch.Tensor]:
        """:func:`vanet.generation.stop_rule.verdict` on the flow: (codes, arrived) (B,) each.

        ``optional`` (n,) marks the points that need not reach their targets for convergence.
        """
        opt = self.solver
        return verdict(
            fl.error, optional, fl.delta, fl.sum_e, fl.at_rest, fl.blocked, steps, h, s,
            stop=opt.stop, tol=opt.tol, stationary_tol=opt.stationary_tol,
            min_step=opt.min_step, eta=opt.eta, max_steps=opt.max_steps,
        )  # fmt: skip
