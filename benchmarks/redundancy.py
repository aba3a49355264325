"""Redundancy resolution: vanet beside the classic methods on the same tasks, tuned, then held out.

    python benchmarks/redundancy.py                      # every task; writes runs/benchmarks/redundancy.md
    python benchmarks/redundancy.py --tasks hold-planar --goals 40 --tune-goals 20 --out /tmp/r.md

Tasks, goal sets and the best achievable answers: ``benchmarks/redundancy_tasks.py``; the classic
methods: ``benchmarks/classic_ik.py`` (gradient projection, task priority, singularity-robust task
priority, weighted damped least squares with Chan-Dubey weights, a differential-IK QP) and
``benchmarks/mink_ik.py`` (mink). Extras: the ``[bench]`` extra (mink, with qpsolvers and DAQP) and
scipy (the ``[test]`` extra: SLSQP for the best achievable).

vanet's tuned rows ask for the goal tolerance ``tol`` = 10 µm (the classic loop runs until its steps
fall below 1e-5 rad, see ``classic_ik.LoopConfig``); its defaults row keeps ``SolverConfig()``'s.

Every method, vanet included, is tuned on one goal set (``--tune-goals``, seed ``--seed``) over
the small grid written next to it (:data:`GRIDS`) by one rule: the highest success; among the
settings within one percentage point of it, the smallest mean final secondary error (hold tasks)
or the largest smallest clearance (clutter). The chosen setting is then frozen and run on a held-out
set (``--goals``, seed ``--seed + 1``), which is what the table reports, every row.

Measures (held-out set): success (end-effector within 1 mm of its goal at the end; in clutter
also no link ever inside an obstacle, exact distances at every row and certified between rows);
the secondary error [mm] (the held point's distance from its start on the held coordinates) at the
end, on the *exact* goals (which allow 0) and on all goals, also minus the best achievable (an
SLSQP optimum with the goal as a constraint); along the path (arc-length weighted mean in joint
space, and the largest), over the reached goals; the joint-limit margin (smallest distance of any
joint from a limit along the path [rad]); the joint-space path length Σ|Δθ| [rad]; the largest
step max_j |Δθ_j| between consecutive rows [rad]; CPU time per goal [ms] (the batch's CPU time /
B: vanet and the torch methods solve the batch at once, QP and mink one goal after another).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import classic_ik  # noqa: E402
import redundancy_tasks as rt  # noqa: E402
from _common import machine, need, parser, write_results  # noqa: E402

from vanet.arms.virtual import VirtualPoint  # noqa: E402
from vanet.generation import Generator, SolverConfig  # noqa: E402
from vanet.networks.exact import ExactNetwork  # noqa: E402
from vanet.planning.field import FieldConfig, chord_clearance  # noqa: E402
from vanet.planning.obstacles import clearance  # noqa: E402
from vanet.planning.planners import GoalPlanner, HoldPlanner, PotentialFieldPlanner  # noqa: E402

TOL = 1e-3  # [m] success: the end-effector within 1 mm of its goal
HOLD_LOOP = classic_ik.LoopConfig(step=0.05, reach=0.1, max_iterations=1000)
CLUTTER_LOOP = classic_ik.LoopConfig(step=0.02, reach=0.05, max_iterations=800)
SAFETY = 0.005  # [m] the QP's d_s


def _grid(**axes) -> list[dict]:
    keys = list(axes)
    return [dict(zip(keys, v)) for v in itertools.product(*(axes[k] for k in keys))]


#: Per method and task kind: the settings tried on the tuning set.
GRIDS: dict[str, dict[str, list[dict]]] = {
    "hold": {
        "vanet (paper)": _grid(
            hold=[0.1, 0.3, 1.0], lambda0=[10.0, 100.0], required=[False, True], tol=[1e-5]
        ),
        "vanet (priority)": _grid(
            hold=[1.0, 3.0, 10.0, 30.0],
            schedule=["constant", "inverse-distance"],
            composition=["priority"],
            required_direction=["gradient", "least-squares"],
            tol=[1e-5],
        ),
        "GP": _grid(k1=[1.0], k2=[0.1, 0.3, 1.0], eps=[1e-3, 1e-2, 5e-2]),
        "TP": _grid(k1=[1.0], k2=[0.1, 0.3, 1.0], eps=[1e-3, 1e-2, 5e-2]),
        "SR-TP": _grid(k1=[1.0], k2=[0.1, 0.3, 1.0], eps=[1e-3, 1e-2, 5e-2]),
        "WDLS": _grid(k1=[1.0], k2=[1.0], beta=[0.1, 0.3, 1.0], eps=[1e-2, 5e-2]),
        "QP": _grid(k1=[1.0], k2=[1.0], w2=[0.01, 0.1, 1.0], eps=[1e-3, 1e-2]),
        "mink": _grid(cost=[0.03, 0.1, 0.3], damping=[1e-3, 1e-2]),
    },
    "clutter": {
        "vanet (paper)": _grid(influence=[0.1, 0.15, 0.2], gain=[1.0, 3.0], circulation=[0.0, 1.0]),
        "vanet (priority)": _grid(
            influence=[0.1, 0.15, 0.2],
            gain=[1.0, 3.0],
            circulation=[0.0, 1.0],
            composition=["priority"],
            required_direction=["gradient", "least-squares"],
        ),
        "GP": _grid(k1=[1.0], k2=[1.0], eps=[1e-2], influence=[0.1, 0.2], escape=[0.01, 0.03]),
        "TP": _grid(
            k1=[1.0],
            k2=[1.0],
            eps=[1e-2],
            influence=[0.1, 0.2],
            escape=[0.01, 0.03],
            first=["goal", "avoidance"],
        ),
        "SR-TP": _grid(
            k1=[1.0],
            k2=[1.0],
            eps=[1e-2],
            influence=[0.1, 0.2],
            escape=[0.01, 0.03],
            first=["goal", "avoidance"],
        ),
        "WDLS": _grid(
            k1=[1.0], k2=[1.0], beta=[1.0], eps=[1e-2], influence=[0.1, 0.2], escape=[0.01, 0.03]
        ),
        "QP": _grid(k1=[1.0], k2=[0.0], eps=[1e-2], xi=[0.1, 0.3, 0.6], span=[0.1, 0.2]),
    },
}
#: The untuned rows: vanet as the shipped configs set it (Fig. 8(c)'s hold weight, λ(0) = 10, the
#: hold a preference; the Fig. 10 field).
DEFAULTS = {
    "hold": ("vanet (defaults)", {"hold": 0.1, "lambda0": 10.0, "required": False}),
    "clutter": ("vanet (defaults)", {"influence": 0.15, "gain": 3.0}),
}
#: The nine virtual end-points of Fig. 8(c) (planar) and scenes3d.py's eight (iiwa).
PLANAR_POINTS = [VirtualPoint.midpoint(1)] + [
    p for j in range(2, 6) for p in (VirtualPoint.joint(j), VirtualPoint.midpoint(j))
]
IIWA_POINTS = [p for j in range(3, 7) for p in (VirtualPoint.joint(j), VirtualPoint.midpoint(j))]


@dataclasses.dataclass
class Result:
    """One method with one setting on one goal set: the path and what it cost."""

    path: torch.Tensor  # (B, T, m) [rad], each element padded with its last row
    cpu: float  # [s] for the whole batch


def vanet_hold(s: rt.Setup, gs: rt.GoalSet, p: dict) -> Result:
    """The paper's composition: the held point's hold planner, the end-effector's goal planner."""
    hold = HoldPlanner(
        weight=tuple((p["hold"] * s.axes).tolist()),
        schedule=p.get("schedule", "constant"),
        required=p.get("required"),
    )
    goal = GoalPlanner(gs.goals, weight=1.0, schedule="inverse-distance")
    solver = SolverConfig(
        lambda0=p.get("lambda0", 10.0),
        composition=p.get("composition", "sum"),
        required_direction=p.get("required_direction", "gradient"),
        tol=p.get("tol", SolverConfig.tol),
    )
    net = ExactNetwork(s.arm, [s.secondary, s.end])
    gen = Generator.from_network(net, [hold, goal], s.limits, solver)
    start = time.process_time()
    traj = gen.run(gs.theta0.clone())
    return Result(traj.theta, time.process_time() - start)


def vanet_clutter(s: rt.Setup, gs: rt.GoalSet, p: dict) -> Result:
    """Fig. 10's potential field: virtual end-points along the arm and the end-effector's goal."""
    from vanet.planning.field import CircleBatch

    field = FieldConfig(
        influence=p["influence"],
        gain=p["gain"],
        step=0.05,
        circulation=p.get("circulation", 0.0),
    )
    obs = [
        CircleBatch(gs.centers[:, j], gs.radii[:, j] + s.link_radius)
        for j in range(gs.centers.shape[1])
    ]
    points = PLANAR_POINTS if s.clutter == "planar" else IIWA_POINTS
    planners = [PotentialFieldPlanner(obs, None, field) for _ in points]
    planners.append(PotentialFieldPlanner(obs, gs.goals, field))
    lam = 10.0 if s.clutter == "planar" else 100.0
    solver = SolverConfig(
        lambda0=lam,
        max_steps=2000,
        composition=p.get("composition", "sum"),
        required_direction=p.get("required_direction", "gradient"),
    )
    gen = Generator.from_network(ExactNetwork(s.arm, [*points, s.end]), planners, s.limits, solver)
    start = time.process_time()
    traj = gen.run(gs.theta0.clone())
    return Result(traj.theta, time.process_time() - start)


def clutter_task(s: rt.Setup, gs: rt.GoalSet, p: dict, rows_per_pair: bool):
    """The classic methods' task function among obstacles (module docstring of classic_ik)."""
    present = gs.radii > 0  # (B, O)

    def f(theta: torch.Tensor):
        joints, jac = s.chain(theta)
        d, rows, _ = classic_ik.escape_rows(joints, jac, gs.centers, gs.radii, s.link_radius)
        d = torch.where(present[:, None], d, torch.inf)
        e1, J1 = gs.goals - joints[:, -1], jac[:, -1]
        if rows_per_pair:  # the QP: every link and obstacle, with its gap d − d_s
            gap = (d - SAFETY).flatten(1)
            J2 = rows.flatten(1, 2)
            return e1, J1, torch.zeros_like(gap), J2, torch.nan_to_num(gap, posinf=1e9)
        dd, rr = classic_ik.closest_per_obstacle(d, rows)
        v = classic_ik.escape_rate(dd, p["influence"], p["escape"])
        active = (v > 0).to(rr.dtype)[..., None]
        return e1, J1, v, rr * active, None

    return f


def classic(s: rt.Setup, gs: rt.GoalSet, method: str, p: dict) -> Result:
    """A classic method (``classic_ik.METHODS``) or mink with setting ``p``."""
    if method == "mink":
        import mink_ik

        run = mink_ik.solve(
            s.urdf, s.arm, (s.secondary, s.end), s.axes_world(), gs.theta0, gs.goals,
            p["cost"], p["damping"], HOLD_LOOP,
        )  # fmt: skip
        return Result(run.path, run.cpu)
    loop = CLUTTER_LOOP if s.clutter else HOLD_LOOP
    direction = classic_ik.METHODS[method](step=loop.step)
    if s.clutter:
        task = clutter_task(s, gs, p, method == "QP")
    else:
        task = s.task(gs.goals, s.held(gs.theta0))
    if p.get("first") == "avoidance":
        direction = classic_ik.avoidance_first(direction)
    gains = {k: v for k, v in p.items() if k not in ("influence", "escape", "first")}
    run = classic_ik.solve(direction, task, gs.theta0, s.limits, loop, gains)
    return Result(run.path, run.cpu)


def solve(s: rt.Setup, gs: rt.GoalSet, method: str, p: dict) -> Result:
    """Any method by its label."""
    if method.startswith("vanet"):
        return (vanet_clutter if s.clutter else vanet_hold)(s, gs, p)  # the grid says which
    return classic(s, gs, method, p)


def measure(s: rt.Setup, gs: rt.GoalSet, r: Result) -> dict[str, torch.Tensor]:
    """Per-element measures of a result (module docstring)."""
    path = r.path
    b, t, m = path.shape
    flat = path.reshape(b * t, m)
    lims = s.limits
    out: dict[str, torch.Tensor] = {}
    out["goal_error"] = (s.ends(path[:, -1]) - gs.goals).norm(dim=-1)
    steps = path.diff(dim=1)
    seg = steps.norm(dim=-1)  # (B, T - 1)
    out["length"] = seg.sum(-1)
    out["step"] = steps.abs().amax(-1).amax(-1) if t > 1 else torch.zeros(b, dtype=path.dtype)
    out["margin"] = torch.minimum(path - lims[:, 0], lims[:, 1] - path).amin(-1).amin(-1)
    ok = out["goal_error"] <= TOL
    if s.clutter is None:
        held = s.held(flat).reshape(b, t, -1)
        err = (held - s.held(gs.theta0)[:, None]).norm(dim=-1)  # (B, T)
        out["final"] = err[:, -1]
        mid = 0.5 * (err[:, 1:] + err[:, :-1])
        total = seg.sum(-1)
        out["along"] = torch.where(
            total > 0, (mid * seg).sum(-1) / total.clamp_min(1e-300), err[:, 0]
        )
        out["along_max"] = err.amax(-1)
    else:
        joints = s.arm.joint_positions(flat).reshape(b, t, m + 1, -1)
        reach = s.arm.lengths().to(path.dtype).flip(0).cumsum(0).flip(0)
        low = torch.empty(b, dtype=path.dtype)
        for i in range(b):
            obs = gs.obstacles(i)
            rows = clearance(joints[i], obs, s.link_radius).amin()
            chords = chord_clearance(
                path[i : i + 1], s.arm.joint_positions, reach, obs, s.link_radius
            )
            low[i] = torch.minimum(rows, chords.amin()) if chords.numel() else rows
        out["clearance"] = low
        out["collision"] = low <= 0
        ok = ok & ~out["collision"]
    out["success"] = ok
    return out


def score(s: rt.Setup, meas: dict[str, torch.Tensor]) -> tuple[float, float]:
    """(success, the tie-break's value, smaller is better) of the tuning rule."""
    if s.clutter is None:
        return float(meas["success"].double().mean()), float(meas["final"].mean())
    return float(meas["success"].double().mean()), -float(meas["clearance"].min())


def tune(s: rt.Setup, gs: rt.GoalSet, method: str, grid: list[dict], log) -> dict:
    """The setting the rule picks on the tuning set."""
    scored = []
    for p in grid:
        meas = measure(s, gs, solve(s, gs, method, p))
        scored.append((score(s, meas), p))
        log(f"  tune {s.name} {method} {p}: success {scored[-1][0][0]:.1%}, {scored[-1][0][1]:.4g}")
    top = max(sc[0] for sc, _ in scored)
    near = [(sc, p) for sc, p in scored if sc[0] >= top - 0.01]
    return min(near, key=lambda x: x[0][1])[1]


def _mm(x: torch.Tensor) -> str:
    return "-" if x.numel() == 0 or not bool(torch.isfinite(x).all()) else f"{1000 * float(x):.1f}"


def hold_row(label: str, p: dict, gs: rt.GoalSet, meas, best: torch.Tensor, cpu: float) -> str:
    """One table row of a hold task."""
    ok, ex = meas["success"], gs.exact
    fin = meas["final"]
    gap = (fin - best)[torch.isfinite(best)]
    setting = ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}" for k, v in p.items())
    return (
        f"| {label} | {setting} | {ok.double().mean():.1%} | {_mm(fin[ex].mean())} / "
        f"{_mm(fin[ex].median())} / {_mm(fin[ex].max())} | {_mm(fin.median())} | "
        f"{_mm(fin.mean())} | {_mm(gap.mean())} | {_mm(meas['along'][ok].mean())} / "
        f"{_mm(meas['along_max'][ok].mean())} | {float(meas['margin'].min()):.3f} | "
        f"{float(meas['length'].median()):.2f} | {float(meas['step'].max()):.3f} | "
        f"{1000 * cpu / len(ok):.1f} |"
    )


def clutter_row(label: str, p: dict, meas, cpu: float) -> str:
    """One table row of a clutter task."""
    ok, hit = meas["success"], meas["collision"]
    miss = ~ok & ~hit
    setting = ", ".join(
        f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
        for k, v in p.items()
        if k not in ("k1", "k2", "eps", "beta")
    )
    low = meas["clearance"]
    return (
        f"| {label} | {setting} | {ok.double().mean():.1%} | {hit.double().mean():.1%} | "
        f"{miss.double().mean():.1%} | {_mm(low[ok].min()) if ok.any() else '-'} | "
        f"{float(meas['length'][ok].median()) if ok.any() else math.nan:.2f} | "
        f"{float(meas['step'].max()):.3f} | {1000 * cpu / len(ok):.1f} |"
    )


HOLD_HEAD = [
    "| method | setting (tuned) | success | secondary final, exact goals: mean / median / max [mm] "
    "| final, all: median [mm] | final, all: mean [mm] | all: mean above the best achievable [mm] "
    "| along the path (reached): mean / max [mm] | limit margin, min [rad] | path length, median "
    "[rad] | largest step [rad] | CPU per goal [ms] |",
    "|---|---|---|---|---|---|---|---|---|---|---|---|",
]
CLUTTER_HEAD = [
    "| method | setting (tuned) | reached, no collision | collision | not reached, no collision "
    "| min clearance, reached [mm] | path length, median (reached) [rad] | largest step [rad] "
    "| CPU per goal [ms] |",
    "|---|---|---|---|---|---|---|---|---|",
]


def run_task(name: str, args, log) -> list[str]:
    """Tune every method on the tuning set, then the table of the held-out set."""
    s = rt.setup(name)
    kind = "clutter" if s.clutter else "hold"
    tune_set = rt.goal_set(s, args.tune_goals, args.seed)
    test_set = rt.goal_set(s, args.goals, args.seed + 1)
    methods = [m for m in GRIDS[kind] if not args.methods or m in args.methods]
    chosen = {m: tune(s, tune_set, m, GRIDS[kind][m], log) for m in methods}
    label, default = DEFAULTS[kind]
    rows = [(label, default)] + list(chosen.items())
    if kind == "hold":
        best = rt.best_achievable(s, test_set)
        log(f"  {name}: best achievable on {int((~test_set.exact).sum())} free goals computed")
    lines = [f"## {name}", "", *(HOLD_HEAD if kind == "hold" else CLUTTER_HEAD)]
    for method, p in rows:
        r = solve(s, test_set, method, p)
        meas = measure(s, test_set, r)
        line = (
            hold_row(method, p, test_set, meas, best, r.cpu)
            if kind == "hold"
            else clutter_row(method, p, meas, r.cpu)
        )
        lines.append(line)
        log(line)
    if kind == "hold":
        lines += [
            "",
            f"Best achievable (SLSQP): mean {_mm(best.mean())} mm over all goals "
            f"({int(test_set.exact.sum())} exact goals at 0 by construction).",
        ]
    return [*lines, ""]


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and write the table."""
    p = parser("redundancy", __doc__, extra="bench")
    p.add_argument("--tasks", nargs="+", choices=rt.TASKS, default=list(rt.TASKS))
    p.add_argument("--methods", nargs="+", help="only these methods (labels of GRIDS)")
    p.add_argument("--goals", type=int, default=120, help="held-out goals per task")
    p.add_argument("--tune-goals", type=int, default=40, help="tuning goals per task")
    p.add_argument("--seed", type=int, default=2024, help="the tuning set's seed (+1: held out)")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    need("scipy", "test", "redundancy")  # SLSQP: the best achievable
    if "mink" in (args.methods or GRIDS["hold"]) and any(
        not t.startswith("clutter") for t in args.tasks
    ):
        need("mink", "bench", "redundancy")

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    load = os.getloadavg()
    chosen = (
        "".join(f" '{m}'" if " " in m else f" {m}" for m in ["--methods", *args.methods])
        if args.methods
        else ""
    )
    lines = [
        "# Redundancy resolution: vanet beside the classic methods",
        "",
        f"`python benchmarks/redundancy.py --tasks {' '.join(args.tasks)}{chosen} --goals "
        f"{args.goals} --tune-goals {args.tune_goals} --seed {args.seed}` on {machine()}, torch "
        f"{torch.__version__}, 1 thread, float64; load average at the start {load[0]:.1f}.",
        "",
    ]
    for name in args.tasks:  # written after every task: a stopped run keeps the tasks it did
        lines += run_task(name, args, log)
        write_results("redundancy", lines, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
