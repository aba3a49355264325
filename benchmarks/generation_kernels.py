"""The compiled generation kernels (issue 27): cold compiles, a second process, warm runs beside
the eager loop, the tail, the cost growth and where a compiled solve's time goes.

Imported by ``benchmarks/generation.py`` (its sections ``## Compiled kernels ...``); ``python
benchmarks/generation.py --kernels`` runs only these. Every compile here goes to a temporary
cache directory of this run (``VANET_CACHE_DIR``), so the cold compiles are cold.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch
from _common import ROOT, emit

from vanet.app.config import load_config
from vanet.app.recipes.generate_recipe import GenerateConfig, build
from vanet.generation import Generator, flow_backend, kernel_loop
from vanet.kernels import cache

#: Structures and modes whose cold compile is measured: (label, config, overrides).
COLD = (
    ("planar 5-link, 1 point (fig8a), path", "fig8a", []),
    (
        "planar 5-link, 1 point (fig8a), equilibrium",
        "fig8a",
        ["generation.solver.mode=equilibrium"],
    ),
    ("planar 5-link, 10 points (fig8c), path", "fig8c", []),
    ("iiwa14, 1 point, positions (iiwa14_random), path", "iiwa14_random", []),
    ("iiwa14, 2 points, pose (iiwa14_pose), path", "iiwa14_pose", []),
    ("planar 5-link, 1 point (fig8a), path, a batch", "fig8a", ["generation.random_goals=4"]),
)
#: Warm runs, eager beside compiled: (label, config, overrides).
WARM = (
    ("one Fig. 8(a) solve, path, stop rest", "fig8a", []),
    ("one Fig. 8(a) solve, path, stop goal", "fig8a", ["generation.solver.stop=goal"]),
    ("one Fig. 8(a) solve, equilibrium, stop rest", "fig8a", ["generation.solver.mode=equilibrium"]),
    ("planar 5-link, 1024 goals, path", "fig8a", ["generation.random_goals=1024"]),
    ("iiwa14, 1024 goals, path", "iiwa14_random", ["generation.random_goals=1024"]),
    (
        "iiwa14, 1024 goals, equilibrium",
        "iiwa14_random",
        ["generation.random_goals=1024", "generation.solver.mode=equilibrium"],
    ),
)  # fmt: skip


def generator(name: str, overrides, backend: str) -> tuple[Generator, torch.Tensor]:
    cfg = load_config(
        ROOT / "configs" / f"{name}.yaml",
        GenerateConfig,
        [*overrides, f"generation.solver.backend={backend}"],
    )
    return build(cfg)


def use_temporary_cache() -> Path:
    """Point the kernel cache at a fresh directory of this run (cold compiles)."""
    path = Path(tempfile.mkdtemp(prefix="vanet-bench-kernels-"))
    os.environ[cache.ENV] = str(path)
    cache.clear()  # the process's memo too
    return path


def cold() -> list[str]:
    """CPU time of each structure's first compile (the C++ compiler included, from the sidecar)."""
    rows = [
        "| structure and mode | kernel | ops per iteration (traced) | compile CPU [s] "
        "| compile wall [s] |",
        "|---|---|---:|---:|---:|",
    ]
    use_temporary_cache()  # cold: nothing compiled before (the warm runs compiled theirs)
    for label, name, overrides in COLD:
        gen, theta0 = generator(name, overrides, "compiled")
        before = {e.path for e in cache.entries()}
        gen.run(theta0)  # the config's batch: one element's kernel, or a batch's
        new = [e for e in cache.entries() if e.path not in before]
        sidecar = json.loads(new[0].path.with_suffix(".json").read_text()) if new else {}
        kind = "one element" if theta0.shape[0] == 1 else "a batch (dynamic)"
        emit(
            rows,
            f"| {label} | {kind} | {operations(gen)} | "
            f"{sidecar.get('cpu_seconds', float('nan')):.0f} | "
            f"{sidecar.get('wall_seconds', float('nan')):.0f} |",
        )
    return rows


def operations(gen: Generator) -> int:
    """The torch operations one iteration of the generator's kernel traces to (W = 2)."""
    from torch.utils._python_dispatch import TorchDispatchMode

    from vanet.generation.kernel_spec import spec_of
    from vanet.generation.stop_rule import verdict
    from vanet.kernels.flow_kernel import build as build_kernel

    spec = spec_of(gen)
    assert not isinstance(spec, str)
    count = [0]

    class Count(TorchDispatchMode):
        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            count[0] += 1
            return func(*args, **(kwargs or {}))

    inputs = flow_backend.examples(spec, torch.zeros(2, dtype=torch.float64))
    with Count():
        build_kernel(spec, verdict)(*inputs)
    return count[0]


FIRST_STEP = """
import sys, time
import vanet.generation.kernel_loop as kl
drive = kl._drive
def first(*a, **k):
    print("FIRST", time.time(), time.process_time(), flush=True)
    kl._drive = drive
    return drive(*a, **k)
kl._drive = first
from vanet.app.cli import main
sys.exit(main(sys.argv[1:]))
"""


def second_process() -> list[str]:
    """A second process: from its start to its first kernel call, and the whole command."""
    rows = [
        "| command | first step after [s wall] | its CPU [s] | whole command [s wall] |",
        "|---|---:|---:|---:|",
    ]
    out = Path(tempfile.mkdtemp(prefix="vanet-bench-run-"))
    for name, extra in (("fig8a", []), ("iiwa14_pose", [])):
        cmd = [
            sys.executable, "-c", FIRST_STEP, "generate", str(ROOT / "configs" / f"{name}.yaml"),
            "--set", "generation.solver.backend=compiled", *extra, "--out", str(out / name),
            "--quiet",
        ]  # fmt: skip
        generator(name, [], "compiled")[0].run(generator(name, [], "compiled")[1])  # in the cache
        start = time.time()
        done = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ), cwd=ROOT)
        whole = time.time() - start
        first = [ln.split()[1:] for ln in done.stdout.splitlines() if ln.startswith("FIRST")]
        step = float(first[0][0]) - start if first else float("nan")
        cpu = float(first[0][1]) if first else float("nan")
        emit(
            rows,
            f"| `vanet generate configs/{name}.yaml` (compiled, cached) | {step:.2f} | {cpu:.2f} "
            f"| {whole:.1f} |",
        )
    return rows


def warm(repeats: int = 21) -> list[str]:
    """Warm runs: eager and compiled, interleaved, median CPU (one run of a batch, ``repeats`` of one
    goal: a sub-millisecond solve needs many on a shared machine)."""
    rows = [
        "| work | eager CPU [ms] | compiled CPU [ms] | speed-up | per goal eager / compiled [ms] "
        "| steps median / max | same statuses and steps |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for label, name, overrides in WARM:
        gens = {b: generator(name, overrides, b) for b in ("eager", "compiled")}
        results = {b: g.run(t) for b, (g, t) in gens.items()}  # warm-up (compiles)
        big = results["eager"].steps.numel() > 1
        times: dict[str, list[float]] = {"eager": [], "compiled": []}
        for _ in range(1 if big else repeats):
            for b, (g, t) in gens.items():
                c = time.process_time()
                results[b] = g.run(t)
                times[b].append(time.process_time() - c)
        e, c = (statistics.median(times[b]) for b in ("eager", "compiled"))
        n = results["eager"].steps.numel()
        same = results["eager"].status == results["compiled"].status and torch.equal(
            results["eager"].steps, results["compiled"].steps
        )
        st = results["compiled"].steps
        emit(
            rows,
            f"| {label} | {1e3 * e:.2f} | {1e3 * c:.3f} | {e / c:.0f}× | {1e3 * e / n:.3f} / "
            f"{1e3 * c / n:.4f} | {int(st.median())} / {int(st.max())} | {same} |",
        )
    return rows


def tail() -> list[str]:
    """The share of a batch's time spent with under 10 % of its goals still moving."""
    rows = [
        "| work | backend | CPU [s] | iterations | share of the time with < 10 % of the goals "
        "moving | iterations with < 10 % moving |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for label, name, overrides in WARM[3:5]:
        for backend in ("eager", "compiled"):
            gen, theta0 = generator(name, overrides, backend)
            gen.run(theta0)  # warm-up
            b = theta0.shape[0]
            log: list[tuple[int, float]] = []
            timed_run(gen, theta0, backend, log)
            total = sum(t for _, t in log)
            few = [(r, t) for r, t in log if r < 0.1 * b]
            emit(
                rows,
                f"| {label} | {backend} | {total:.3f} | {len(log)} | "
                f"{sum(t for _, t in few) / total:.0%} | {len(few)} |",
            )
    return rows


def timed_run(gen: Generator, theta0: torch.Tensor, backend: str, log: list) -> None:
    """One run, logging (elements running, CPU seconds) per iteration (eager) or chunk."""
    if backend == "eager":
        inner = gen._iterate

        def iterate(*a, **k):
            c = time.process_time()
            running = inner(*a, **k)
            log.append((running, time.process_time() - c))
            return running

        gen._iterate = iterate  # type: ignore[method-assign]
        gen.run(theta0)
        del gen._iterate
        return
    choice = gen.choice
    kernel = choice.kernel

    def call(*a):
        c = time.process_time()
        out = kernel(*a)
        log.append((int(out[8]), time.process_time() - c))
        return out

    call.reuses_outputs = getattr(kernel, "reuses_outputs", False)  # type: ignore[attr-defined]
    drive = kernel_loop._drive

    def wrapped(_, *rest):
        return drive(call, *rest)

    kernel_loop._drive = wrapped  # type: ignore[assignment]
    try:
        gen.run(theta0)
    finally:
        kernel_loop._drive = drive  # type: ignore[assignment]


#: Solves of :func:`where_time_goes` (each under a millisecond) back to back, and after other work.
REPEATS, AFTER = 201, 41


def where_time_goes() -> list[str]:
    """One compiled Fig. 8(a) solve: the kernel calls, the Python around them, start and end."""
    gen, theta0 = generator("fig8a", [], "compiled")
    gen.run(theta0)
    plain = []
    for _ in range(REPEATS):  # as a caller runs it: the solve and its final posture
        c = time.process_time()
        gen.run(theta0).final("theta")
        plain.append(time.process_time() - c)
    parts = split_solve(gen, theta0)
    eager, start = generator("fig8a", [], "eager")
    big = torch.randn(1000, 1000, dtype=torch.float64)
    after = {
        "after an eager solve of the same goal": lambda: eager.run(start),
        "after a 1000 × 1000 matrix product (24 MB through the caches)": lambda: big @ big,
    }
    batch_kernel = on_the_batch_kernel(theta0)
    cold = {}
    for label, work in after.items():
        times = []
        for _ in range(AFTER):
            work()
            c = time.process_time()
            gen.run(theta0).final("theta")
            times.append(time.process_time() - c)
        cold[label] = statistics.median(times)
    return [
        "Solves back to back, as a loop that asks for one solve at a time calls them (the solve and "
        "its final posture, `run(θ0).final('theta')`), and after other work (the warm table's "
        "one-goal rows alternate with eager runs). The parts: medians of a second set of solves "
        "with each part timed (the timers add to the whole).",
        "",
        "| part | CPU [ms] |",
        "|---|---:|",
        f"| the whole solve (median of {REPEATS}) | {1e3 * statistics.median(plain):.3f} |",
        *(f"| {k} | {1e3 * v:.3f} |" for k, v in parts.items()),
        *(f"| the whole solve {k} (median of {AFTER}) | {1e3 * v:.3f} |" for k, v in cold.items()),
        f"| the whole solve on the batch's kernel (a dynamic batch, its temporaries allocated "
        f"each call; median of {REPEATS}) | {1e3 * batch_kernel:.3f} |",
    ]


def split_solve(gen: Generator, theta0: torch.Tensor) -> dict[str, float]:
    """Median CPU time [s] of the parts of a compiled solve, each timed in the same solves."""
    log: list[tuple[int, float]] = []
    spent: dict[str, float] = {}

    def timed(name, f):
        def part(*a, **k):
            c = time.process_time()
            out = f(*a, **k)
            spent[name] = spent.get(name, 0.0) + time.process_time() - c
            return out

        return part

    names = {
        "θ(0) checked and y(0) (`Generator.initial`)": (gen, "initial"),
        "the planners' inputs (`kernel_spec.inputs`)": (kernel_loop, "inputs"),
        "the trajectory assembled (`Rows.trajectory`)": (kernel_loop.Rows, "trajectory"),
    }
    kept = {name: getattr(obj, attr) for name, (obj, attr) in names.items()}
    for name, (obj, attr) in names.items():
        setattr(obj, attr, timed(name, kept[name]))
    runs: list[dict[str, float]] = []
    try:
        for _ in range(REPEATS):
            log.clear()
            spent.clear()
            c = time.process_time()
            timed_run(gen, theta0, "compiled", log)
            whole = time.process_time() - c
            kernel = sum(t for _, t in log)
            chunk = gen.choice.spec.chunk if gen.choice.spec is not None else 1
            calls = (
                f"its {len(log)} kernel calls ({chunk} iteration{'s' * (chunk > 1)} each, "
                "the host sync included)"
            )
            row = {calls: kernel}
            row.update(spent)
            row["the rest: the loop's Python (a copy of each call's record row), the choice of "
                "kernel, the working set's start"] = whole - kernel - sum(spent.values())  # fmt: skip
            runs.append(row)
    finally:
        for name, (obj, attr) in names.items():
            if obj is gen:
                del gen.initial  # type: ignore[method-assign]
            else:
                setattr(obj, attr, kept[name])
    every = dict.fromkeys(k for r in runs for k in r)  # the calls' count: the same in every solve
    return {k: statistics.median(r[k] for r in runs if k in r) for k in every}


def on_the_batch_kernel(theta0: torch.Tensor) -> float:
    """Median CPU time [s] of the Fig. 8(a) solve on the batch's kernel instead of the single-row one."""
    gen, _ = generator("fig8a", [], "compiled")
    own = cache.for_rows
    cache.for_rows = lambda key, rows: key  # type: ignore[assignment]  # every run: the batch's
    try:
        gen.run(theta0)  # compiles it if the cache lacks it
        assert not gen.choice.kernel.reuses_outputs
        times = []
        for _ in range(REPEATS):
            c = time.process_time()
            gen.run(theta0).final("theta")
            times.append(time.process_time() - c)
    finally:
        cache.for_rows = own  # type: ignore[assignment]
    return statistics.median(times)


def growth_compiled(growth_run) -> list[str]:
    """The cost growth of ``benchmarks/generation.py`` with the compiled kernel (m <= 16)."""
    from generation import GROWTH_B, GROWTH_B_LINKS, GROWTH_LINKS

    head = "per goal [ms] | steps median / max | within 1 mm |"
    rows = [f"| B (5 links) | compiled CPU [s] | {head}", "|---:|---:|---:|---:|---:|"]
    for b in GROWTH_B:
        t, _, steps, ok = growth_run(5, b, 2027, backend="compiled")
        emit(rows, f"| {b} | {t:.3f} | {1e3 * t / b:.4f} | {int(steps.median())} / "
                   f"{int(steps.max())} | {ok:.1%} |")  # fmt: skip
    rows += ["", f"| links m (B = {GROWTH_B_LINKS}) | compiled CPU [s] | {head}"]
    rows.append("|---:|---:|---:|---:|---:|")
    for m in GROWTH_LINKS:
        if m > 16:
            rows.append(f"| {m} | – (kernels are generated for at most 16 joints: eager) | | | |")
            continue
        t, _, steps, ok = growth_run(m, GROWTH_B_LINKS, 2026 + m, backend="compiled")
        emit(rows, f"| {m} | {t:.3f} | {1e3 * t / GROWTH_B_LINKS:.4f} | {int(steps.median())} / "
                   f"{int(steps.max())} | {ok:.1%} |")  # fmt: skip
    return rows


def sections(growth_run, done=None) -> list[str]:
    """Every section of this module, measured now; ``done(lines)`` after each (partial results)."""
    use_temporary_cache()
    parts = [
        ("Compiled kernels: warm runs beside the eager loop", [], warm),
        (
            "Compiled kernels: cold compile per structure and mode",
            [
                "CPU time of this process and of the C++ compiler (the cache's record of the "
                "compile), one thread; 'ops per iteration': the torch operations one iteration "
                "traces to (what export and inductor process).",
                "",
            ],
            cold,
        ),
        (
            "Compiled kernels: a second process",
            [
                "A fresh `python` running the command with the kernel in the cache: seconds from "
                "the command's start to its first kernel call (interpreter, imports, config, "
                "loading the kernel), and the whole command (pictures and files included).",
                "",
            ],
            second_process,
        ),
        ("The tail: time with few goals still moving", [], tail),
        ("Where a compiled Fig. 8(a) solve's time goes", [], where_time_goes),
        ("Cost growth with the compiled kernel", [], lambda: growth_compiled(growth_run)),
    ]
    out: list[str] = []
    for title, intro, measure in parts:
        out += ["", f"## {title}", "", *intro, *measure()]
        if done is not None:
            done(out)
    return out
