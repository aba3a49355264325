"""`vanet reproduce`: every figure reported with numbers, and a report nobody typed by hand."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
from pathlib import Path

import pytest
import torch
from conftest import CONFIGS, ROOT

from vanet.app import reproduce as rp
from vanet.app.cli import main
from vanet.app.config import load_config
from vanet.errors import OptionError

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


@pytest.mark.slow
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


@pytest.mark.slow
def test_every_verdict_that_differs_names_the_unmet_checks(quick):
    results, _ = rp.read_results(quick / rp.IMAGES / rp.RESULTS)
    for r in results:
        failed = [c for c in r.checks if c.paper and not c.passed]
        assert r.verdict.startswith("differs") == bool(failed)
        for c in failed:
            assert c.claim in r.verdict and c.measured in r.verdict
        for c in r.checks:  # a check beyond the paper never enters the verdict
            assert c.paper or c.claim not in r.verdict


def test_a_check_beyond_the_paper_is_reported_but_not_judged():
    extra = rp.Check("something the paper does not say", False, "not met", paper=False)
    r = rp.Result("x", "Fig. X", "", "", "", "", checks=(extra,))
    assert r.verdict == "reproduced"
    section = sections(rp.render([r], quick=False))["Fig. X"]
    assert "| beyond the paper | measured | |" in section and "not met" in section


@pytest.mark.slow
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


@pytest.mark.slow
def test_figures_that_run_alike_in_both_modes_equal_the_committed_report(quick):
    """Regenerated, the sections of every figure whose quick run is its full run (generation) equal
    the committed report's to the report's precision (:data:`vanet.app.reproduce.DIGITS` digits)."""
    figures = {f.key: f for f in rp.FIGURES}

    def alike(fig: rp.Figure) -> bool:  # no quick overrides, for it and what it needs
        ok = fig.config is None or (CONFIGS / fig.config).exists()
        return ok and not rp.KINDS[fig.kind].quick and all(alike(figures[k]) for k in fig.needs)

    same = [f.label for f in rp.FIGURES if alike(f)]
    assert "Fig. 8(a)" in same and "Fig. 8" in same and "Fig. 9" in same
    assert "Fig. 13" not in same
    fresh = sections((quick / rp.REPORT).read_text())
    committed = sections((DOCS / rp.REPORT).read_text())
    for label in same:  # up to the verdict: the tables below it have more scenes in full
        assert rp.main_part(fresh[label]) == rp.main_part(committed[label]), label


def _fragments() -> list[str]:
    """Every quoted fragment of the registry, whitespace normalised."""
    return [
        re.sub(r"\s+", " ", fragment).strip()
        for fig in rp.FIGURES
        for quote in (fig.setting, fig.claim)
        for fragment in quote.split(" … ")
    ]


#: SHA-256 of the quotes (one fragment a line) as last checked against the paper's text. A clone
#: without the paper still detects an edited quote; with the paper beside the repository, the test
#: also finds every fragment in it. After changing a quote, check it there and update this.
QUOTES_SHA256 = "f7dd65561e61f21b96db9ede869d49527fd6f9d8dcc6212cdadf9b448f296567"


def test_the_quotes_are_the_checked_ones_and_verbatim_from_the_paper():
    digest = hashlib.sha256("\n".join(_fragments()).encode()).hexdigest()
    assert digest == QUOTES_SHA256, "a quote changed: check it against the paper, update the sum"
    if PAPER.is_file():  # beside the repository in the development checkout
        paper = re.sub(r"\s+", " ", PAPER.read_text())
        for fragment in _fragments():
            assert fragment in paper, fragment


def test_select_by_prefix_with_what_a_figure_uses():
    assert [f.key for f in rp.select(["fig8"])] == ["fig8a", "fig8b", "fig8c", "fig8d", "fig8"]
    assert [f.key for f in rp.select(["fig8d"])] == ["fig8a", "fig8d"]  # its reference
    assert [f.key for f in rp.select(["fig14c"])] == ["fig14b", "fig14c"]
    assert [f.key for f in rp.select(["fig13,fig6"])] == [
        "fig6",
        "fig12a",
        "fig12b",
        "fig12c",
        "fig13",
    ]
    assert rp.select([]) == rp.FIGURES
    with pytest.raises(OptionError, match="^only: no figure 'fig7'") as err:
        rp.select(["fig7"])
    assert err.value.option == "only"  # the command line says --only (the next tests)


def test_only_the_full_run_of_every_figure_writes_into_docs_by_default():
    from vanet.app.commands.reproduce_command import default_out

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
    previous = f"# Reproducing the paper\n\n{rp.report.GENERATED} ... -->\nprevious\n"
    (tmp_path / rp.REPORT).write_text(previous)
    with pytest.raises(RuntimeError), rp.staged_report(tmp_path) as stage:
        stage.report.write_text("half")
        (stage.images / "fig8a.png").write_text("half")
        raise RuntimeError
    assert (tmp_path / rp.REPORT).read_text() == previous
    assert sorted(p.name for p in tmp_path.iterdir()) == [rp.REPORT]  # no staging left behind


def test_the_report_goes_only_where_vanet_wrote_before(tmp_path, capsys):
    """`--out` follows vanet.io's rule: images/reproduction/ is a vanet run directory, and a
    reproduction.md that vanet did not write is never overwritten; both refused up front."""
    (tmp_path / rp.REPORT).write_text("my own notes\n")
    args = ["reproduce", "--only", "fig8a", "--quick", "--quiet", "--out", str(tmp_path)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"--out {tmp_path}: {rp.REPORT} there was not written by vanet reproduce" in err
    (tmp_path / rp.REPORT).unlink()
    (tmp_path / rp.IMAGES).mkdir(parents=True)
    (tmp_path / rp.IMAGES / "mine.png").write_text("not vanet's")
    assert main(args) == 2
    assert "directory is not empty and not a vanet run" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["images"]  # nothing written


@pytest.fixture(scope="module")
def fig8c():
    """Fig. 8(c)'s motion."""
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
    ee = rp.checks.reaches("end-effector")
    assert ee(fig8c).passed and not ee(back).passed
    # 6 of the 9 virtual points are dragged toward G at the flow's rest (measured; the 3 nearest
    # the base turn back with joints 1 and 2): reversed, those 6 move away
    assert "6 of 9 move toward G" in rp.checks.virtual_points_toward_goal(fig8c).measured
    assert not rp.checks.virtual_points_toward_goal(back).passed
    assert rp.checks.virtual_points_toward_base(fig8c).passed  # pulled by the end-effector, inward
    assert not rp.checks.virtual_points_toward_base(back).passed
    assert rp.checks.every_joint_turns(fig8c).passed
    toward = rp.checks.moves_toward_goal("end-effector")
    assert toward(fig8c).passed and not toward(back).passed


def test_postures_and_paths_differ_only_when_they_do(fig8c):
    same = rp.Comparison({"a": fig8c, "b": fig8c})
    assert (
        not rp.checks.postures_differ(same).passed
        and not rp.checks.trajectories_differ(same).passed
    )
    back = reversed_motion(fig8c)  # same path, but it ends where fig8c started
    other = rp.Comparison({"a": fig8c, "b": back})
    assert (
        rp.checks.postures_differ(other).passed and not rp.checks.trajectories_differ(other).passed
    )


def test_limit_fixed_joint_and_energy_checks_fail_when_violated(fig8c):
    assert rp.checks.limits_hold(fig8c).passed
    tight = fig8c.limits.clone()
    tight[3] = torch.tensor([-0.5, 0.5])  # θ4 ends near 1.07 rad
    assert not rp.checks.limits_hold(dataclasses.replace(fig8c, limits=tight)).passed
    assert not rp.checks.fixed_joints_hold(
        dataclasses.replace(fig8c, fixed=(2,))
    ).passed  # it turns
    rising = dataclasses.replace(fig8c, energy=torch.linspace(1.0, 2.0, 5, dtype=torch.float64))
    assert not rp.checks.h_never_rises(rising).passed
    falling = dataclasses.replace(fig8c, energy=torch.linspace(2.0, 1.0, 5, dtype=torch.float64))
    assert rp.checks.h_never_rises(falling).passed


def test_joint_3_passing_minus_pi_is_an_overlap(fig8c):
    theta = fig8c.theta.clone()
    theta[len(theta) // 2, 2] = -math.pi - 0.01  # once, on the way
    through = dataclasses.replace(fig8c, theta=theta)
    assert (
        rp.checks.joint3_passes_minus_pi(through).passed
        and not rp.checks.links_never_overlap(through).passed
    )
    assert (
        not rp.checks.joint3_passes_minus_pi(fig8c).passed
        and rp.checks.links_never_overlap(fig8c).passed
    )


def test_nearer_the_base_compares_with_the_reference_scene(fig8c):
    assert not rp.checks.nearer_base_than_reference(
        dataclasses.replace(fig8c, reference=fig8c)
    ).passed
    start = dataclasses.replace(fig8c, theta=fig8c.theta[:1], joints=fig8c.joints[:1])
    # against the start (the arm stretched out), the motion ends nearer the base
    assert rp.checks.nearer_base_than_reference(dataclasses.replace(fig8c, reference=start)).passed


# ----------------------------------------------------------------------------------------------
# Thresholds: declared constants, the same whatever the run


def test_every_threshold_is_declared_with_its_reason():
    for name, t in rp.THRESHOLDS.items():
        assert t.name == name and t.value > 0 and len(t.why) > 40, name


def _threshold_use(results) -> None:
    for r in results:
        for c in r.checks:
            for name in c.thresholds:
                assert name in rp.THRESHOLDS, (r.key, name)
                assert rp.THRESHOLDS[name].text in c.claim, (r.key, c.claim)


@pytest.mark.slow
def test_every_check_states_the_declared_thresholds_it_uses(quick):
    _threshold_use(rp.read_results(quick / rp.IMAGES / rp.RESULTS)[0])
    _threshold_use(rp.read_results(DOCS / rp.IMAGES / rp.RESULTS)[0])


@pytest.mark.slow
def test_no_threshold_comes_from_the_run_it_checks(quick):
    """A check's claim (which states its thresholds) is the same on different runs: the quick run
    (shortened training and simulations) and the committed full run, and any two motions."""
    fresh = {r.key: r for r in rp.read_results(quick / rp.IMAGES / rp.RESULTS)[0]}
    committed = rp.read_results(DOCS / rp.IMAGES / rp.RESULTS)[0]
    compared = 0
    for r in committed:
        if r.key in fresh and fresh[r.key].checks:
            assert [c.claim for c in r.checks] == [c.claim for c in fresh[r.key].checks], r.key
            compared += 1
    assert compared == len(rp.FIGURES)


def test_motion_checks_claim_the_same_on_any_motion(fig8c):
    back = dataclasses.replace(reversed_motion(fig8c), reference=fig8c, fixed=(1,))
    ahead = dataclasses.replace(fig8c, reference=back, fixed=(1,))
    for fig in rp.FIGURES:
        if fig.kind != "generate":
            continue
        for check in fig.checks:
            assert check(ahead).claim == check(back).claim, (fig.key, check.__name__)


# ----------------------------------------------------------------------------------------------
# Scene families, sweeps, learned networks


def test_the_scene_family_fractions_are_in_the_report_with_their_seeds():
    text = sections((DOCS / rp.REPORT).read_text())
    for fig in rp.FIGURES:
        if fig.family is None:
            continue
        section = text[fig.label]
        n = fig.family.size
        assert f"on {n} random scenes of the same kind" in section, fig.key
        assert f"seeds 0–{n - 1}" in section, fig.key
        assert "| **all of the paper's claims** | " in section, fig.key
        assert re.search(rf"\| \d+ of {n} \|", section), fig.key


def test_a_scene_is_rebuilt_from_its_seed():
    from vanet.app.reproduce import scenes

    cfg = load_config(CONFIGS / "fig10a.yaml", rp.KINDS["generate"].schema())
    a, b = scenes.scene("fig10", cfg, 7), scenes.scene("fig10", cfg, 7)
    assert a == b and a != scenes.scene("fig10", cfg, 8)
    arm = cfg.arm.build()
    # the goal is the end-effector of a posture clear of the obstacles, and the start is clear too
    from vanet.planning.obstacles import link_distances

    start = arm.joint_positions(cfg.initial_posture()[None])
    assert float(link_distances(start, a.obstacles).min()) > scenes.MARGIN


@pytest.mark.slow
def test_a_batch_element_is_the_run_of_its_own_config():
    """The batched families and sweeps (vanet.app.reproduce.batch) give each variant its own run."""
    from vanet.app.reproduce import scenes
    from vanet.app.reproduce.batch import run_control_batch, run_generation_batch

    for stop in ("goal", "rest"):
        gen = load_config(
            CONFIGS / "fig8c.yaml",
            rp.KINDS["generate"].schema(),
            [f"generation.solver.stop={stop}"],
        )
        variants = [scenes.apply(gen, scenes.scene("fig8", gen, s)) for s in (0, 1)]
        for alone, batched in zip(
            map(rp.KINDS["generate"].run, variants), run_generation_batch(variants)
        ):
            # every element has its own steps (Generator.run), so the same status and steps
            assert (batched.status, batched.steps) == (alone.status, alone.steps)
            if stop == "goal":
                # up to the arrival the batch changes rounding only; the run on to the rest,
                # into the singular end A → ∞, amplifies it (4e-9 rad seen after 300 steps)
                torch.testing.assert_close(batched.theta, alone.theta, atol=1e-9, rtol=0)
    ctl = load_config(
        CONFIGS / "fig14c.yaml", rp.KINDS["control"].schema(), ["control.t_final=0.3"]
    )
    variants = [
        ctl,
        scenes.apply(rp.figures.virtual_weight(ctl, 3.0), scenes.scene("fig14", ctl, 0)),
    ]
    for alone, batched in zip(map(rp.KINDS["control"].run, variants), run_control_batch(variants)):
        # one shared adaptive step for both at rtol 1e-6/√2: the two runs differ by their
        # integration errors, each within the tolerance of 1e-6 of the state
        torch.testing.assert_close(batched.theta[-1], alone.theta[-1], atol=1e-6, rtol=0)
        torch.testing.assert_close(batched.points[-1], alone.points[-1], atol=1e-6, rtol=0)


@pytest.mark.slow
def test_learned_kinematics_are_reported_by_their_true_error(tmp_path):
    from vanet.app.reproduce import learned

    trained = learned.train_networks(CONFIGS, tmp_path, ["training.iterations=3"])
    cfg = load_config(CONFIGS / "fig8a.yaml", rp.KINDS["generate"].schema())
    exact = rp.KINDS["generate"].run(cfg)
    runs = learned.learned_motions("generate", cfg, trained)
    table = learned.learned_table(exact, runs, trained)
    assert [row[0] for row in table.rows] == ["exact", *learned.NETWORKS]
    arm = cfg.arm.build()
    goal = torch.tensor(cfg.generation.planners[-1].goal, dtype=torch.float64)
    for row, mo in zip(table.rows[1:], runs.values()):
        true = arm.points(mo.theta[-1:], [cfg.virtual_points()[-1]])[0, 0]  # not the network's
        assert row[3] == rp.fmt(1000 * float((true - goal).norm()), "mm")
    # three iterations leave the weights centimetres off: the learned runs end elsewhere
    assert all(row[5] != "0 rad" for row in table.rows[1:])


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
