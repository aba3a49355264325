"""`vanet reproduce`: every figure reported with numbers, and a report nobody typed by hand."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import pytest
import torch
from conftest import CONFIGS, ROOT

from vanet import reproduce as rp
from vanet.cli import main
from vanet.config import load_config
from vanet.errors import ConfigError

DOCS = ROOT / "docs"
PAPER = ROOT.parent / "shared" / "paper" / "virtual-arms-paper.md"  # beside the repository


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """The quick run of every figure, as the command writes it."""
    out = tmp_path_factory.mktemp("reproduce")
    args = ["reproduce", "--quick", "--quiet", "--out", str(out), "--configs", str(CONFIGS)]
    assert main(args) == 0
    return out


def sections(text: str) -> dict[str, str]:
    """The report's sections by heading (``## Fig. 8(a)`` -> its text)."""
    parts = re.split(r"^## ", text, flags=re.M)[1:]
    return {p.split("\n", 1)[0]: p for p in parts}


def test_the_quick_report_has_every_figure_each_with_numbers(quick):
    results, is_quick = rp.read_results(quick / rp.IMAGES / rp.RESULTS)
    assert is_quick
    assert [r.key for r in results] == [f.key for f in rp.FIGURES]
    text = (quick / rp.REPORT).read_text()
    found = sections(text)
    for fig, r in zip(rp.FIGURES, results):
        assert r.label in found
        if fig.config is not None and not (CONFIGS / fig.config).exists():
            # a figure without a config says so, and nothing is invented for it
            assert r.verdict == f"not run: configs/{fig.config} does not exist yet"
            assert r.numbers == () and r.checks == () and r.image is None
            continue
        assert r.missing is None
        assert r.numbers and r.checks
        assert (quick / r.image).is_file()
        assert f"]({r.image})" in found[r.label]
        for n in r.numbers:
            assert rp.fmt(n.value, n.unit) in found[r.label]
        assert r.verdict.split(":")[0] in ("reproduced", "differs")


def test_every_verdict_that_differs_names_the_unmet_checks(quick):
    results, _ = rp.read_results(quick / rp.IMAGES / rp.RESULTS)
    for r in results:
        failed = [c for c in r.checks if not c.passed]
        assert r.verdict.startswith("differs") == bool(failed)
        for c in failed:
            assert c.claim in r.verdict and c.measured in r.verdict


def test_the_quick_report_is_the_rendering_of_its_results(quick):
    results, is_quick = rp.read_results(quick / rp.IMAGES / rp.RESULTS)
    assert rp.render(results, is_quick) == (quick / rp.REPORT).read_text()


def test_the_committed_report_is_the_rendering_of_the_committed_full_run():
    results, is_quick = rp.read_results(DOCS / rp.IMAGES / rp.RESULTS)
    assert not is_quick
    assert [r.key for r in results] == [f.key for f in rp.FIGURES]
    assert rp.render(results, is_quick) == (DOCS / rp.REPORT).read_text()
    for fig, r in zip(rp.FIGURES, results):
        assert r.image is None or (DOCS / r.image).is_file()
        # not stale: the registry's quotes and commands are the report's
        assert (r.setting, r.claim, (r.full, r.quick)) == (fig.setting, fig.claim, fig.commands())


def test_figures_that_run_alike_in_both_modes_equal_the_committed_report(quick):
    """Regenerated, the sections of every figure whose quick run is its full run (generation) equal
    the committed report's to the report's precision (:data:`vanet.reproduce.DIGITS` digits)."""
    figures = {f.key: f for f in rp.FIGURES}

    def alike(fig: rp.Figure) -> bool:  # no quick overrides, for it and what it compares
        ok = fig.config is None or (CONFIGS / fig.config).exists()
        return ok and not rp.KINDS[fig.kind].quick and all(alike(figures[k]) for k in fig.uses)

    same = [f.label for f in rp.FIGURES if alike(f)]
    assert "Fig. 8(a)" in same and "Fig. 9" in same and "Fig. 13" not in same
    fresh = sections((quick / rp.REPORT).read_text())
    committed = sections((DOCS / rp.REPORT).read_text())
    for label in same:
        assert fresh[label] == committed[label], label


@pytest.mark.skipif(not PAPER.is_file(), reason="the paper's text is not beside the repository")
def test_the_quotes_are_verbatim_from_the_paper():
    paper = re.sub(r"\s+", " ", PAPER.read_text())
    for fig in rp.FIGURES:
        for quote in (fig.setting, fig.claim):
            for fragment in quote.split(" … "):
                assert re.sub(r"\s+", " ", fragment).strip() in paper, (fig.key, fragment)


def test_select_by_prefix_with_what_a_figure_uses():
    assert [f.key for f in rp.select(["fig8"])] == ["fig8a", "fig8b", "fig8c", "fig8d"]
    assert [f.key for f in rp.select(["fig13,fig6"])] == [
        "fig6",
        "fig12a",
        "fig12b",
        "fig12c",
        "fig13",
    ]
    assert rp.select([]) == rp.FIGURES
    with pytest.raises(ConfigError, match="--only: no figure 'fig7'"):
        rp.select(["fig7"])


def test_only_the_full_run_of_every_figure_writes_into_docs_by_default():
    from vanet.commands.reproduce import default_out

    assert default_out(quick=False, partial=False) == Path("docs")
    assert default_out(quick=True, partial=False) == Path("runs/reproduce-quick")
    assert default_out(quick=False, partial=True) == Path("runs/reproduce")


def test_an_unknown_figure_is_one_line_and_writes_nothing(tmp_path, capsys):
    assert main(["reproduce", "--only", "fig7", "--out", str(tmp_path / "r")]) == 2
    assert "vanet: error: --only: no figure 'fig7'" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_a_configs_directory_that_does_not_exist_is_one_line(tmp_path, capsys):
    args = ["reproduce", "--configs", str(tmp_path / "none"), "--out", str(tmp_path / "r")]
    assert main(args) == 2
    assert f"--configs {tmp_path / 'none'}: not a directory" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_a_missing_config_is_reported_not_run(tmp_path):
    (result,) = rp.reproduce(rp.select(["fig8a"]), configs=tmp_path, progress=False)
    assert result.verdict == "not run: configs/fig8a.yaml does not exist yet"
    section = sections(rp.render([result], quick=False))["Fig. 8(a)"]
    assert "**Verdict: not run** — configs/fig8a.yaml does not exist yet." in section
    assert "| measured |" not in section


def test_a_failed_run_leaves_the_previous_report(tmp_path):
    (tmp_path / rp.REPORT).write_text("previous")
    with pytest.raises(RuntimeError), rp.staged_report(tmp_path) as stage:
        (stage / rp.REPORT).write_text("half")
        raise RuntimeError
    assert (tmp_path / rp.REPORT).read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == [rp.REPORT]  # no staging left behind


@pytest.fixture(scope="module")
def fig8c():
    """Fig. 8(c)'s motion (0.2 s)."""
    cfg = load_config(CONFIGS / "fig8c.yaml", rp.KINDS["generate"].schema())
    return rp.KINDS["generate"].run(cfg)


def reversed_motion(mo: rp.Motion) -> rp.Motion:
    """The same motion run backwards: from G back to the start."""
    return dataclasses.replace(
        mo,
        theta=mo.theta.flip(0),
        joints=mo.joints.flip(0),
        points=mo.points.flip(0),
        energy=mo.energy.flip(0),
    )


def test_the_checks_pass_on_the_motion_and_fail_on_it_reversed(fig8c):
    back = reversed_motion(fig8c)
    ee = rp.reaches("end-effector")
    assert ee(fig8c).passed and not ee(back).passed
    # 7 of the 9 virtual points are dragged toward G (measured; the 2 on link 1 turn back with
    # joint 1): reversed, those 7 move away
    assert "7 of 9 move toward G" in rp.virtual_points_toward_goal(fig8c).measured
    assert not rp.virtual_points_toward_goal(back).passed
    assert rp.virtual_points_toward_base(fig8c).passed  # pulled by the end-effector, inward
    assert not rp.virtual_points_toward_base(back).passed
    assert rp.every_joint_turns(fig8c).passed


def test_limit_fixed_joint_and_energy_checks_fail_when_violated(fig8c):
    assert rp.limits_hold(fig8c).passed
    tight = fig8c.limits.clone()
    tight[3] = torch.tensor([-0.5, 0.5])  # θ4 ends near 1.07 rad
    assert not rp.limits_hold(dataclasses.replace(fig8c, limits=tight)).passed
    assert not rp.fixed_joints_hold(dataclasses.replace(fig8c, fixed=(2,))).passed  # it turns
    rising = dataclasses.replace(fig8c, energy=torch.linspace(1.0, 2.0, 5, dtype=torch.float64))
    assert not rp.h_never_rises(rising).passed
    falling = dataclasses.replace(fig8c, energy=torch.linspace(2.0, 1.0, 5, dtype=torch.float64))
    assert rp.h_never_rises(falling).passed


def test_links_overlap_when_joint_3_ends_at_pi(fig8c):
    theta = fig8c.theta.clone()
    theta[-1, 2] = -math.pi + 0.01
    folded = dataclasses.replace(fig8c, theta=theta)
    assert rp.links_overlap(folded).passed and not rp.links_never_overlap(folded).passed
    assert not rp.links_overlap(fig8c).passed and rp.links_never_overlap(fig8c).passed


@pytest.mark.parametrize(
    ("value", "unit", "text"),
    [
        (0.0070476, "mm", "0.00705 mm"),
        (1924.2286, "m²", "1.92e+03 m²"),
        (-1e-20, "", "-1e-20"),
        (-0.0, "rad", "0 rad"),
        ((0.2141, -0.66614, 1.0176), "rad", "[0.214, -0.666, 1.02] rad"),
        (23, "", "23"),
        ("converged", "", "converged"),
    ],
)
def test_numbers_have_the_stated_significant_digits(value, unit, text):
    assert rp.DIGITS == 3
    assert rp.fmt(value, unit) == text
