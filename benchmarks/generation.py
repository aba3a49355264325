"""Trajectory-generation speed, steps and storage, before and after, in one run.

Run: ``python benchmarks/generation.py`` (about half an hour on 2 shared cores, the kernels'
compiles included; ``--kernels``: only the compiled kernels' sections, into
``benchmarks/results/generation_kernels.md``). Writes ``--out`` (the committed table:
``benchmarks/results/generation.md``).

1. Headline: the planar 5-link arm (configs/fig8a.yaml, ``random_goals=1024``), the iiwa 14
   (configs/iiwa14_random.yaml, ``random_goals=1024``) and one Fig. 8(a) solve, each from its
   config's θ(0) and with its config's solver: the generator of revision ``--before`` (default:
   this branch's base, loaded from git), the current one (default path mode, and equilibrium mode)
   and pytorch-kinematics' ``PseudoInverseIK`` (defaults, position only, the config's tolerance,
   the same start), interleaved, CPU time of one thread (median of 3).
2. Per-iteration cost against a minimal eager implementation of the same flow (the floor below:
   one goal planner, linearly implicit Euler, the same acceptance rule and stopping tests).
3. Modes and tolerances: steps, time and the final posture's difference from the default path
   and from a tight path (atol = rtol = 1e-6), on the figure configs and the planar batch.
4. Storage of 10,000 goals: rows kept, bytes of the trajectory, peak memory of the process.
5. Cost growth: time per goal against the batch size (1 … 16,384; 5 links) and against the
   links (5 … 50; B = 256) on random planar goals (``--growth``: only these tables, to stdout,
   about a minute).
6. The compiled kernels (``solver.backend: compiled``, ``benchmarks/generation_kernels.py``):
   cold compiles per structure and mode, a second process's start, warm runs beside the eager
   loop, the tail (time with under 10 % of the goals moving), where a compiled solve's time goes,
   the cost growth with the kernel.
"""

from __future__ import annotations

import dataclasses
import math
import os
import statistics
import subprocess
import sys
import time
import types

import generation_kernels
import torch
from _common import ROOT, emit, machine, parser, write_results

from vanet.app.config import load_config
from vanet.app.recipes.generate_recipe import GenerateConfig, build
from vanet.generation import Generator
from vanet.networks import ExactNetwork

BASE = "64bbaa8"  # the base this branch merged onto: vanet/generation.py as one module
WORK = {
    "planar 5-link, 1024 goals": ("fig8a", ["generation.random_goals=1024"]),
    "iiwa14, 1024 goals": ("iiwa14_random", ["generation.random_goals=1024"]),
    "one Fig. 8(a) solve": ("fig8a", []),
}
FIGURES = ("fig8a", "fig8b", "fig8c", "fig8d", "fig9", "iiwa14_generate")


def cpu_time(fn, repeats: int = 3):
    """(result, median CPU seconds) of ``repeats`` calls after one warm-up call."""
    result = fn()
    times = []
    for _ in range(repeats):
        t = time.process_time()
        result = fn()
        times.append(time.process_time() - t)
    return result, statistics.median(times)


def config(name: str, overrides=()) -> tuple[GenerateConfig, Generator, torch.Tensor]:
    """The config's run, on the eager loop unless ``overrides`` say otherwise (``auto`` would take
    a kernel another section put into the cache)."""
    every = ["generation.solver.backend=eager", *overrides]
    cfg = load_config(ROOT / "configs" / f"{name}.yaml", GenerateConfig, every)
    gen, theta0 = build(cfg)
    return cfg, gen, theta0


def variant(gen: Generator, **solver) -> Generator:
    """The same subsystems with other solver options."""
    opt = dataclasses.replace(gen.solver, **solver)
    return Generator(gen.groups, gen.limits, opt, gen.fixed, None, gen.failures)


def load_before(rev: str):
    """``vanet/generation.py`` of revision ``rev`` as a module (None if it has no such file, or if
    it no longer imports against today's package: the package was re-laid out since 64bbaa8)."""
    shown = subprocess.run(
        ["git", "show", f"{rev}:vanet/generation.py"], cwd=ROOT, capture_output=True, text=True
    )
    if shown.returncode:
        return None
    module = types.ModuleType("vanet_generation_before")
    sys.modules[module.__name__] = module
    try:
        exec(compile(shown.stdout, f"{rev}:vanet/generation.py", "exec"), module.__dict__)
    except ImportError as exc:
        print(f"--before {rev}: left out, it does not import today ({exc})", file=sys.stderr)
        return None
    return module


def before_generator(module, gen: Generator):
    """The ``--before`` revision's generator of the same subsystems and options."""
    names = {f.name for f in dataclasses.fields(module.SolverConfig)}
    opt = module.SolverConfig(
        **{k: v for k, v in dataclasses.asdict(gen.solver).items() if k in names}
    )
    groups = [module.SubsystemGroup(g.network, g.planners) for g in gen.groups]
    return module.Generator(groups, gen.limits, opt, gen.fixed, None, gen.failures)


def counting(gen) -> list[int]:
    """Count the iterations of a generator's runs (the current or the old loop)."""
    count = [0]
    for name in ("_iterate", "_verdict"):  # current: _iterate; the old loop: one _verdict each
        if hasattr(gen, name):
            inner = getattr(gen, name)

            def wrapped(*a, inner=inner, **k):
                count[0] += 1
                return inner(*a, **k)

            setattr(gen, name, wrapped)
            return count
    raise AttributeError("no iteration to count")


def success(cfg: GenerateConfig, theta: torch.Tensor) -> tuple[float, int]:
    """Fraction of elements whose end-effector is within 1 mm of its goal (by the arm's own
    kinematics), and postures outside the joint limits."""
    from vanet.app.recipes.generate_recipe import batch_goals

    arm = cfg.arm.build()
    goals = batch_goals(cfg, arm)
    if goals is None:
        goals = torch.tensor(cfg.generation.planners[-1].goal, dtype=torch.float64)[None]
    end = cfg.virtual_points()[-1]
    err = (arm.points(theta, [end])[:, 0] - goals).norm(dim=-1)
    lim = arm.limits()
    outside = int(((theta < lim[:, 0]) | (theta > lim[:, 1])).any(-1).sum())
    return float((err <= 1e-3).double().mean()), outside


def pk_solver(cfg: GenerateConfig):
    """pytorch-kinematics' PseudoInverseIK on the config's goals, or None if not installed."""
    try:
        import pytorch_kinematics as pk
    except ImportError:
        return None
    from vanet.app.recipes.generate_recipe import batch_goals
    from vanet.arms.chain import ChainArm

    arm = cfg.arm.build()
    links = [lk.to_link() for lk in cfg.arm.links]
    chain = ChainArm.from_urdf(cfg.arm.urdf, links=links or None).chain
    goals = batch_goals(cfg, arm)
    if goals is None:
        goals = torch.tensor(cfg.generation.planners[-1].goal, dtype=torch.float64)[None]
    goals3 = goals if goals.shape[-1] == 3 else torch.nn.functional.pad(goals, (0, 1))
    ik = pk.PseudoInverseIK(
        chain,
        pos_tolerance=cfg.generation.solver.tol,
        rot_tolerance=math.inf,
        retry_configs=cfg.initial_posture()[None],
        joint_limits=arm.limits(),
        orientation_weight=0.0,
    )
    target = pk.Transform3d(pos=goals3, dtype=torch.float64)
    return lambda: ik.solve(target)


def headline(before) -> list[str]:
    rows = [
        "| work | solver | CPU time [s] | per goal [ms] | iterations | per iteration [ms] | "
        "steps median / max | within 1 mm | outside limits |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    ratios = []
    for work, (name, overrides) in WORK.items():
        cfg, gen, theta0 = config(name, overrides)
        b = theta0.shape[0]
        solvers = {
            "this branch (path, default, eager)": gen,
            "equilibrium mode": variant(gen, mode="equilibrium"),
            "path, compiled": variant(gen, backend="compiled"),
            "equilibrium, compiled": variant(gen, mode="equilibrium", backend="compiled"),
        }
        if before is not None:
            solvers = {f"before ({BASE})": before_generator(before, gen), **solvers}
        counts = {label: counting(g) for label, g in solvers.items()}
        times: dict[str, list[float]] = {label: [] for label in solvers}
        results = {}
        peer = pk_solver(cfg)
        if peer is not None:
            times["PseudoInverseIK"] = []
            peer()
        for g in solvers.values():
            g.run(theta0)  # warm-up
        for _ in range(3):  # interleaved
            for label, g in solvers.items():
                counts[label][0] = 0
                t = time.process_time()
                results[label] = g.run(theta0)
                times[label].append(time.process_time() - t)
            if peer is not None:
                t = time.process_time()
                results["PseudoInverseIK"] = peer()
                times["PseudoInverseIK"].append(time.process_time() - t)
        med = {label: statistics.median(ts) for label, ts in times.items()}
        for label, seconds in med.items():
            res = results[label]
            if label == "PseudoInverseIK":
                theta, its, steps = res.solutions[:, 0], res.iterations, "-"
            else:
                theta = res.theta[:, -1]
                its = counts[label][0]  # 0 for the compiled loop (no eager iteration)
                steps = f"{int(res.steps.median())} / {int(res.steps.max())}"
            ok, outside = success(cfg, theta)
            per = f"{1e3 * seconds / its:.2f}" if its else "–"
            emit(
                rows,
                f"| {work} | {label} | {seconds:.3f} | {1e3 * seconds / b:.3f} | {its or '–'} | "
                f"{per} | {steps} | {ok:.1%} | {outside} |",
            )
        line = f"- {work}: this branch / PseudoInverseIK "
        line += (
            f"{med['this branch (path, default, eager)'] / med['PseudoInverseIK']:.2f}x"
            if peer
            else "-"
        )
        if before is not None:
            line += f"; this branch / before {med['this branch (path, default, eager)'] / med[f'before ({BASE})']:.2f}x"
        line += (
            f"; equilibrium mode / PseudoInverseIK {med['equilibrium mode'] / med['PseudoInverseIK']:.2f}x"
            if peer
            else ""
        )
        ratios.append(line)
    return rows + [""] + ratios


# -- the floor: a minimal eager implementation of the same flow ----------------------------------


def floor_run(net, goal, theta0, limits, solver) -> tuple[torch.Tensor, int]:
    """One end-effector goal planner (W = w/|G - X|, w = 1), linearly implicit Euler with the
    filtered error estimate, the V test, the convergence/stationary/trap/step-limit tests, and
    the running set compacted below half; no records. Returns θ at the end and the iterations.
    In inference mode, as the generator's loop runs."""
    with torch.inference_mode():
        return _floor_loop(net, goal, theta0, limits, solver)


def _floor_loop(net, goal, theta0, limits, solver) -> tuple[torch.Tensor, int]:
    """:func:`floor_run`'s loop."""
    b, m = theta0.shape
    lo, hi = limits[:, 0], limits[:, 1]
    half = 0.5 * (hi - lo)
    top = half.max()
    u = torch.asin((2.0 * (theta0 - lo) / (hi - lo) - 1.0).clamp(-1, 1))
    lam = torch.full((b,), float(solver.lambda0), dtype=theta0.dtype)
    h = torch.zeros(b, dtype=theta0.dtype)
    steps = torch.zeros(b, dtype=torch.long)
    idx = torch.arange(b)
    eye = torch.eye(m, dtype=theta0.dtype)
    final = torch.empty_like(theta0)
    x, jac = net.points_and_jacobian(half * torch.sin(u) + half + lo)
    g0, t0 = goal, theta0

    def flow(u, lam, x, jac, w, full):
        e = g0 - x[:, 0]
        we = w * e
        energy = 0.5 * (we * e).sum(-1)
        j = jac[:, 0]  # (B, l, m)
        delta = (j.transpose(1, 2) @ we[..., None])[..., 0]
        pull = lam[:, None] * delta
        d = t0 - (half * torch.sin(u) + half + lo)
        p = pull + d
        slope = half * torch.cos(u)
        gp = slope * p
        n_pull, n_delta, n_d = torch.linalg.vector_norm(torch.stack((pull, delta, d)), dim=-1)
        gp2 = (gp * gp).sum(-1)
        gain = (0.5 * n_pull**2 + n_delta * n_d) / gp2
        udot, ldot = gain[:, None] * gp, n_delta * n_d / energy
        v = lam * energy + 0.5 * (d * d).sum(-1)
        if not full:
            return udot, ldot, v
        gn = lam[:, None, None] * (j.transpose(1, 2) @ (w[..., None] * j))
        stiff = -gain[:, None, None] * (slope[:, :, None] * (gn + eye) * slope[:, None, :])
        rest = gp2 * solver.trap_gain <= (top * (n_pull + n_d)) ** 2
        return udot, ldot, v, stiff, -slope * p, energy, e.norm(dim=-1), n_delta, rest

    its = 0
    while True:
        its += 1
        w = 1.0 / (g0 - x[:, 0]).norm(dim=-1, keepdim=True).clamp_min(1e-5)
        udot, ldot, v, stiff, grad, energy, err, n_delta, rest = flow(u, lam, x, jac, w, True)
        done = (err <= solver.tol) | (n_delta <= solver.stationary_tol * energy) | rest
        done |= steps >= solver.max_steps
        final[idx] = half * torch.sin(u) + half + lo
        keep = ~done
        n = int(keep.sum())
        if n == 0:
            return final, its
        if n < 0.5 * len(idx):
            u, lam, x, jac, h, steps, idx = (t[keep] for t in (u, lam, x, jac, h, steps, idx))
            g0, t0, w = goal[idx], theta0[idx], w[keep]
            udot, ldot, v, stiff, grad, energy = (
                t[keep] for t in (udot, ldot, v, stiff, grad, energy)
            )
            keep = keep[keep]
        hh = torch.where(h > 0, h, solver.first_step / udot.abs().amax(-1))
        hh = torch.where(keep, hh, 0.0)
        lu = torch.linalg.lu_factor_ex(eye - hh[:, None, None] * stiff)[:2]
        du = torch.linalg.lu_solve(*lu, (hh[:, None] * udot)[..., None])[..., 0]
        un, ln = u + du, lam + hh * ldot
        xn, jn = net.points_and_jacobian(half * torch.sin(un) + half + lo)
        udn, _, vn = flow(un, ln, xn, jn, w, False)
        local = torch.linalg.lu_solve(*lu, (0.5 * hh[:, None] * (udn - udot))[..., None])[..., 0]
        scale = solver.atol + solver.rtol * torch.maximum(u.abs(), un.abs())
        er = (local.abs() / scale).amax(-1)
        ok = keep & (er <= 1) & (vn <= v)
        u, lam = torch.where(ok[:, None], un, u), torch.where(ok, ln, lam)
        x, jac = (
            torch.where(ok[:, None, None], xn, x),
            torch.where(ok[:, None, None, None], jn, jac),
        )
        steps = steps + ok
        fac = (0.9 * er.clamp_min(1e-10) ** -0.5).clamp(0.2, 5.0)
        fac = torch.where(~ok & (er <= 1), fac.clamp_max(0.5), fac)
        h = torch.where(keep, hh * fac, h)


def floor() -> list[str]:
    rows = [
        "| work | floor [ms] | floor iterations | floor per iteration [ms] | this branch [ms] | "
        "iterations | per iteration [ms] | ratio per iteration | max \\|Δθ_end\\| [rad] |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for work, (name, overrides) in list(WORK.items())[::2]:  # planar 1024 and one Fig. 8(a)
        cfg, gen, theta0 = config(name, overrides)
        net = gen.groups[0].network
        goal = torch.as_tensor(gen.groups[0].planners[0].goal, dtype=torch.float64)
        goal = goal.expand(theta0.shape[0], -1)
        count = counting(gen)
        (theta, its), t_floor = cpu_time(
            lambda net=net, goal=goal, theta0=theta0, gen=gen: floor_run(
                net, goal, theta0, gen.limits, gen.solver
            )
        )
        traj, t_gen = cpu_time(lambda gen=gen, theta0=theta0: gen.run(theta0))
        count[0] = 0
        gen.run(theta0)
        mine = count[0]
        diff = float((traj.final("theta") - theta).abs().max())
        ratio = (t_gen / mine) / (t_floor / its)
        emit(
            rows,
            f"| {work} | {1e3 * t_floor:.1f} | {its} | {1e3 * t_floor / its:.3f} | "
            f"{1e3 * t_gen:.1f} | {mine} | {1e3 * t_gen / mine:.3f} | {ratio:.2f} | {diff:.1e} |",
        )
    return rows


# -- modes and tolerances ------------------------------------------------------------------------

MODES = {
    "path (default: implicit-euler, atol = rtol = 1e-3)": {},
    "path, atol = rtol = 1e-2": {"atol": 1e-2, "rtol": 1e-2},
    "path, ros34pw2": {"integrator": "ros34pw2"},
    "path, ros34pw2, atol = rtol = 1e-2": {"integrator": "ros34pw2", "atol": 1e-2, "rtol": 1e-2},
    "equilibrium": {"mode": "equilibrium"},
}


def modes() -> list[str]:
    rows = [
        "| config | solver | CPU time [s] | steps median / max | converged | "
        "\\|Δθ_end\\| from the default path, median / max [rad] | "
        "\\|Δθ_end\\| from a tight path (1e-6), median [rad] |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    cases = [(n, []) for n in FIGURES] + [("fig8a", ["generation.random_goals=1024"])]
    for name, overrides in cases:
        cfg, gen, theta0 = config(name, overrides)
        tight = variant(gen, atol=1e-6, rtol=1e-6).run(theta0).final("theta")
        default = None
        label = name + (" (1024 goals)" if overrides else "")
        for solver_label, options in MODES.items():
            g = variant(gen, **options) if options else gen
            traj, seconds = cpu_time(lambda g=g, t=theta0: g.run(t), 1 if overrides else 3)
            end = traj.final("theta")
            default = end if default is None else default
            d_default = (end - default).norm(dim=-1)
            d_tight = (end - tight).norm(dim=-1)
            conv = sum(st.value == "converged" for st in traj.status) / len(traj.status)
            emit(
                rows,
                f"| {label} | {solver_label} | {seconds:.3f} | {int(traj.steps.median())} / "
                f"{int(traj.steps.max())} | {conv:.1%} | {float(d_default.median()):.2e} / "
                f"{float(d_default.max()):.2e} | {float(d_tight.median()):.2e} |",
            )
    return rows


# -- storage -------------------------------------------------------------------------------------

STORAGE = """
import json, sys, torch
torch.set_num_threads(1)
from vanet.app.recipes.generate_recipe import GenerateConfig, build
from vanet.app.config import load_config
cfg = load_config(sys.argv[1], GenerateConfig, ["generation.random_goals=10000",
                  "generation.solver.record=" + sys.argv[2], "generation.solver.backend=eager"])
gen, theta0 = build(cfg)
def kb(key):
    with open("/proc/self/status") as status:
        return int(next(ln for ln in status if ln.startswith(key)).split()[1])
open("/proc/self/clear_refs", "w").write("5")  # the peak from here on (not the imports')
before = kb("VmRSS")
traj = gen.run(theta0)
peak = kb("VmHWM")
row = sum(v[0].numel() * v.element_size() for v in traj.data.values())
print(json.dumps({"rows": int(traj.counts.sum()), "longest": int(traj.counts.max()),
                  "nbytes": traj.nbytes, "row": row, "rss_before": before * 1024,
                  "rss_peak": peak * 1024, "steps_max": int(traj.steps.max())}))
"""


def storage() -> list[str]:
    import json

    rows = [
        "| record | rows kept | trajectory [MB] | padded (B, T) layout of before [MB] | "
        "process peak [MB] | of which the run [MB] |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    for record in ("full", "final"):
        out = subprocess.run(
            [sys.executable, "-c", STORAGE, str(ROOT / "configs" / "fig8a.yaml"), record],
            capture_output=True, text=True, env=env, check=True,
        ).stdout  # fmt: skip
        r = json.loads(out.strip().splitlines()[-1])
        padded = 10_000 * (r["steps_max"] + 1) * r["row"]
        mb = 2.0**20
        emit(
            rows,
            f"| {record} | {r['rows']} | {r['nbytes'] / mb:.1f} | {padded / mb:.0f} | "
            f"{r['rss_peak'] / mb:.0f} | {(r['rss_peak'] - r['rss_before']) / mb:.0f} |",
        )
    return rows


# -- cost growth ---------------------------------------------------------------------------------

GROWTH_B = (1, 16, 256, 1024, 4096, 16384)
GROWTH_LINKS = (5, 10, 20, 50)
GROWTH_B_LINKS = 256


def growth_run(
    m: int, b: int, seed: int, backend: str = "eager"
) -> tuple[float, int, torch.Tensor, float]:
    """(CPU seconds, iterations, accepted steps (b,), fraction within 1 mm) of b random goals of
    a planar m-link arm of 2 m reach from θ(0) = 1.5/m rad at every joint (the 0.3-rad arc of
    configs/fig8a.yaml for m = 5), with fig8a's solver (λ(0) = 10, the end-effector's subsystem,
    W ∝ 1/distance)."""
    from vanet.arms import PlanarArm
    from vanet.arms.virtual import VirtualPoint
    from vanet.generation import SolverConfig
    from vanet.planning.fixed_targets import GoalPlanner

    arm = PlanarArm.uniform(m, 2.0 / m)
    end = VirtualPoint(m)
    gen = torch.Generator().manual_seed(seed)
    lim = arm.limits()
    draw = lim[:, 0] + torch.rand(b, m, generator=gen, dtype=torch.float64) * (
        lim[:, 1] - lim[:, 0]
    )
    goals = arm.points(draw, [end])[:, 0]
    theta0 = torch.full((b, m), 1.5 / m, dtype=torch.float64)
    solver = SolverConfig(lambda0=10.0, tol=1e-3, backend=backend)
    network = ExactNetwork(arm, [end])
    make = lambda x: Generator.from_network(  # noqa: E731
        network, [GoalPlanner(x, schedule="inverse-distance")], lim, solver
    )
    w = min(b, 2)  # warm-up: one goal takes the single-row kernel, a batch the batch's
    make(goals[:w]).run(theta0[:w])
    gen_ = make(goals)
    count = counting(gen_)
    repeats = 5 if b == 1 else 1
    times = []
    for _ in range(repeats):
        count[0] = 0
        t = time.process_time()
        traj = gen_.run(theta0)
        times.append(time.process_time() - t)
    err = (arm.points(traj.final("theta"), [end])[:, 0] - goals).norm(dim=-1)
    return statistics.median(times), count[0], traj.steps, float((err <= 1e-3).double().mean())


def growth() -> list[str]:
    """Time per goal against the batch size (5 links) and against the links (B = 256)."""
    head = "per goal [ms] | iterations | per iteration [ms] | steps median / max | within 1 mm |"
    rows = [f"| B (5 links) | CPU time [s] | {head}", "|---:|---:|---:|---:|---:|---:|---:|"]

    def row(label, m, b, seed):
        t, its, steps, ok = growth_run(m, b, seed)
        emit(
            rows,
            f"| {label} | {t:.3f} | {1e3 * t / b:.3f} | {its} | {1e3 * t / max(its, 1):.2f} | "
            f"{int(steps.median())} / {int(steps.max())} | {ok:.1%} |",
        )

    for b in GROWTH_B:
        row(b, 5, b, 2027)
    rows += ["", f"| links m (B = {GROWTH_B_LINKS}) | CPU time [s] | {head}"]
    rows.append("|---:|---:|---:|---:|---:|---:|---:|")
    for m in GROWTH_LINKS:
        row(m, m, GROWTH_B_LINKS, 2026 + m)
    return rows


def main() -> None:
    args_parser = parser("generation", __doc__)
    args_parser.add_argument(
        "--before", default=BASE, help="git revision of the 'before' generator"
    )
    args_parser.add_argument(
        "--kernels", action="store_true", help="only the compiled kernels' sections"
    )
    args_parser.add_argument(
        "--growth", action="store_true", help="only the cost-growth tables (a minute), to stdout"
    )
    args = args_parser.parse_args()
    torch.set_num_threads(1)
    if args.growth:
        growth()
        return
    if args.kernels:
        head = [
            "# Generation benchmarks: the compiled kernels",
            "",
            f"`python benchmarks/generation.py --kernels` on {machine()}, {os.cpu_count()} cores "
            f"shared with other work (load average {os.getloadavg()[0]:.1f} at the start), torch "
            f"{torch.__version__}, one thread, float64, CPU; CPU time of this process unless "
            "said. Every run ends at the flow's rest (solver.stop: rest, the default) unless its "
            "label says stop goal.",
        ]
        generation_kernels.sections(
            growth_run, lambda lines: write_results("generation_kernels", head + lines, args.out)
        )
        return
    before = load_before(args.before) if args.before != "none" else None
    load = os.getloadavg()[0]
    head = [
        "# Generation benchmarks",
        "",
        f"`python benchmarks/generation.py` on "
        f"{machine()}, {os.cpu_count()} cores shared with other "
        f"work (load average {load:.1f} at the start; wall times inflate with it), torch {torch.__version__}, one thread, "
        "float64, CPU (no GPU was available: the code is device-agnostic, CUDA is untested). CPU "
        "time of this process; ratios are of runs interleaved in this one run. The kinematics "
        "are the exact network's closed-form `points_and_jacobian` (the before generator: its "
        "own autograd Jacobian).",
        "",
        "## Headline: time per goal, iterations, cost per iteration",
        "",
        f"Before: `vanet/generation.py` of {args.before}. Equilibrium mode: `solver.mode: "
        "equilibrium`. PseudoInverseIK: pytorch-kinematics' defaults, position only, the config's "
        "tolerance, the same θ(0).",
        "",
    ]
    body = headline(before)
    body += ["", "## Per-iteration cost against a minimal eager implementation (the floor)", ""]
    body += floor()
    body += ["", "## Modes and path tolerances", ""]
    body += modes()
    body += ["", "## Storage of 10,000 goals (fig8a, random goals)", ""]
    body += storage()
    body += ["", "## Cost growth: time per goal against the batch and the links", ""]
    body += [
        "Random goals (end-effector positions of postures uniform within the limits), a planar "
        "arm of 2 m reach with m equal links from θ(0) = 1.5/m rad at every joint (Fig. 8(a)'s "
        "0.3-rad arc for m = 5), Fig. 8(a)'s solver (λ(0) = 10, tol 1 mm, the defaults "
        "otherwise). One run each (B = 1: the median of 5), after a warm-up.",
        "",
    ]
    body += growth()
    body += generation_kernels.sections(growth_run)
    write_results("generation", head + body, args.out)


if __name__ == "__main__":
    main()
