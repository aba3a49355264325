"""The eager generator as the kernels' reference: runs, probes of its rounding sensitivity, the
comparison (the tolerances are explained in test_flow_kernel's docstring).

Not a test module: shared by test_flow_kernel and test_flow_compiled (test modules never import
one another).
"""

from __future__ import annotations

import dataclasses

import torch
from conftest import CONFIGS

from vanet.app.config import load_config
from vanet.app.recipes.generate_recipe import GenerateConfig, build
from vanet.generation import (
    FIELDS,
    Generator,
    Trajectory,
    kernel_loop,
)
from vanet.generation.generator import COMPACT
from vanet.generation.kernel_spec import spec_of
from vanet.generation.stop_rule import verdict
from vanet.kernels.flow_kernel import build as build_kernel


def generator(name: str, overrides=(), backend: str = "eager") -> tuple[Generator, torch.Tensor]:
    cfg = load_config(
        CONFIGS / f"{name.split('-')[0]}.yaml",
        GenerateConfig,
        [*overrides, f"generation.solver.backend={backend}"],
    )
    gen, theta0 = build(cfg)
    return gen, theta0.reshape(-1, theta0.shape[-1])


def kernel_run(gen: Generator, theta0: torch.Tensor, chunk: int = 1) -> Trajectory:
    """The generator's motion with its kernel, uncompiled (op by op)."""
    spec = spec_of(gen, chunk)
    assert not isinstance(spec, str), spec
    with torch.inference_mode():
        rows, steps, codes, arrival = kernel_loop.run(
            gen, build_kernel(spec, verdict), spec, theta0, gen.solver.lambda0, False, COMPACT
        )
    return rows.trajectory(steps, codes, arrival, "kernel")


#: The relative change of θ(0) that probes the flow's conditioning: a few roundings (the machine
#: epsilon of float64 is 2.2e-16; the kernel rounds a few times in every quantity of every step).
PROBE = 1e-15


def moved(theta0: torch.Tensor, up: bool) -> torch.Tensor:
    """θ(0) changed by the relative :data:`PROBE` (in float32, by the same number of roundings)."""
    eps = PROBE * torch.finfo(theta0.dtype).eps / torch.finfo(torch.float64).eps
    return theta0 * (1 + (eps if up else -eps))


@dataclasses.dataclass
class Probe:
    """What rounding-sized changes do to an eager motion (module docstring).

    Attributes:
        rows: Per field, the bound on a row-by-row difference.
        stable: The probes kept every status and step count: compare row by row.
        steps: (2, B) the fewest and the most steps of the eager motion and its probes.
        statuses: The statuses the eager motion and its probes ended with, per element.
        final: The bound on the final posture's difference (also where the steps moved).
        arrival: The bound on the arrival's difference.
    """

    rows: dict[str, float]
    stable: bool = True
    steps: torch.Tensor | None = None
    statuses: list | None = None
    final: float = 0.0
    arrival: float = 0.0


def bounds(name: str, overrides, ref: Trajectory) -> Probe:
    """The :class:`Probe` of a config's eager motion ``ref``."""
    return spread(lambda: generator(name, overrides), ref)


def spread(make, ref: Trajectory) -> Probe:
    """The :class:`Probe` of ``ref``: ``make()`` gives a fresh (generator, θ(0))."""

    def run(up: bool) -> Trajectory:
        gen, theta0 = make()
        return gen.run(moved(theta0, up))

    return spread_of(run, ref)


def spread_of(run, ref: Trajectory) -> Probe:
    """The :class:`Probe` of ``ref``: ``run(up)`` gives the motion from θ(0) :func:`moved`."""
    out = dict.fromkeys(FIELDS, 0.0)
    stable, final, arrival = True, 0.0, 0.0
    steps = [ref.steps]
    statuses = [{st} for st in ref.status]
    for up in (True, False):
        other = run(up)
        steps.append(other.steps)
        for seen, st in zip(statuses, other.status):
            seen.add(st)
        final = max(final, relative(ref.final("theta"), other.final("theta")))
        arrival = max(arrival, relative(ref.arrival, other.arrival))
        if other.status != ref.status or not torch.equal(other.steps, ref.steps):
            stable = False  # the step count moved too: no row-by-row comparison
            continue
        for k in FIELDS:
            out[k] = max(out[k], relative(ref.data[k], other.data[k]))
    counts = torch.stack(steps)
    return Probe(
        {k: 10 * v + 1e-12 for k, v in out.items()},
        stable,
        torch.stack((counts.amin(0), counts.amax(0))),
        statuses,
        10 * final + 1e-12,
        10 * arrival + 1e-12,
    )


def exact() -> Probe:
    """No difference at all (the same arithmetic)."""
    return Probe(dict.fromkeys(FIELDS, 0.0))


def relative(a: torch.Tensor, b: torch.Tensor) -> float:
    """max |a − b| / max(1, |a|), infinities and nans equal where both are."""
    same = (a == b) | (torch.isnan(a) & torch.isnan(b))
    diff = torch.where(same, 0.0, (a - b).abs() / a.abs().clamp_min(1.0))
    return float(diff.max()) if diff.numel() else 0.0


def assert_same_motion(ref: Trajectory, got: Trajectory, probe: Probe) -> None:
    """The same motion, or where rounding-sized changes move the eager one's step count too,
    an end within what they move it (:class:`Probe`)."""
    for k in FIELDS:
        assert got.data[k].dtype == ref.data[k].dtype
    if not probe.stable:
        assert probe.steps is not None and probe.statuses is not None
        assert all(st in seen for st, seen in zip(got.status, probe.statuses))
        assert bool(((probe.steps[0] <= got.steps) & (got.steps <= probe.steps[1])).all())
        assert relative(ref.final("theta"), got.final("theta")) <= probe.final
        assert relative(ref.arrival, got.arrival) <= probe.arrival
        return
    assert got.status == ref.status
    assert torch.equal(got.steps, ref.steps)
    assert torch.equal(got.counts, ref.counts)
    assert relative(ref.arrival, got.arrival) <= probe.rows["s"]
    for k in FIELDS:
        assert relative(ref.data[k], got.data[k]) <= probe.rows[k], k
