"""``vanet info CONFIG``: the arm, the virtual points and the case analysis of Fig. 2."""

from __future__ import annotations

import argparse

from vanet.app.config import SceneConfig, load_config
from vanet.app.recipes.info_recipe import schema_for, virtual_arm_set

HELP = "print the arm, the virtual points and the case analysis (Fig. 2) at θ(0)"
#: Shown at the end of ``vanet info --help`` (and run by tests/test_readme.py).
EXAMPLES = (
    "vanet info configs/planar5.yaml",
    "vanet info configs/planar5.yaml --set points=[end-effector]",
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """CONFIG and ``--set`` (info writes nothing)."""
    from vanet.app.commands.flags import add_config_arguments

    add_config_arguments(p, out=False, example="theta0=[0.1,0.2,0.3,0.4,0.5]")


def describe(cfg) -> str:
    """A few lines on the arm, the virtual points and the case at θ(0)."""
    arm = cfg.arm.build()
    vset = virtual_arm_set(cfg)
    theta0 = SceneConfig.initial_posture(cfg)
    report = vset.analyse(theta0)
    lines = [f"arm      {arm!r}  ({cfg.arm.backend} backend)"]
    for k, lk in enumerate(cfg.arm.links, start=1):  # planar arms list their links
        lines.append(
            f"  link {k}: {lk.length:g} m, {lk.mass:g} kg, limits [{lk.limits[0]:.4f}, "
            f"{lk.limits[1]:.4f}] rad"
        )
    lines.append(f"points   n = {vset.n}")
    x0 = vset.forward(theta0[None])[0]
    for i, p in enumerate(vset.points, start=1):
        xs = ", ".join(f"{v:.4f}" for v in x0[i - 1].tolist())
        lines.append(f"  {i:2d}: {p.label(arm.n_joints):16s} X(0) = ({xs})")
    lines.append(f"theta0   [{', '.join(f'{t:.6f}' for t in theta0.tolist())}] rad")
    lines.append(
        f"case     {report.case.value} (rank J_v = {report.rank}, l n = {report.rows}, m = {report.joints})"
    )
    lines.append(f"         {report.reason}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Load the config with its command's schema and print :func:`describe`."""
    from vanet.app.commands.flags import config_path

    path = config_path(args)
    cfg = load_config(path, schema_for(path), args.overrides)
    print(describe(cfg))
    return 0
