"""The package's shape (docs/architecture.md): layers, no import cycles, small modules, registries,
and objects that check their own arguments once (the config layer only names the key)."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys

import pytest
import torch
from conftest import CONFIGS, ROOT

from vanet.app.commands.flags import flag_message
from vanet.app.config import load_config
from vanet.app.recipes.control_recipe import ControlConfig
from vanet.arms import Link, PlanarArm
from vanet.control import Multiplier
from vanet.dynamics.planar_dynamics import JointStops, PlanarDynamics
from vanet.errors import ArgumentError, ConfigError, OptionError, OutputError, OverrideError
from vanet.integrators import Dopri5

PACKAGE = ROOT / "vanet"
#: No module of the package is longer than this (the developers' guide: "no library file over
#: ~500 lines").
MAX_LINES = 500


def _name(path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


#: The calls that import the module their first argument names.
IMPORTERS = {"import_module", "__import__"}


def _name_of(func: ast.expr) -> str:
    return func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")


def _strings(node: ast.expr) -> list[str]:
    """The string constants in ``node`` (a name, or a tuple of names)."""
    return [
        n.value for n in ast.walk(node) if isinstance(n, ast.Constant) and isinstance(n.value, str)
    ]


def _imported(module: str, annotations: bool = False) -> set[str]:
    """The package's modules ``module`` imports, at any depth (functions included).

    Counted: ``import`` statements, ``importlib.import_module("...")``, and the module names
    in a module-level table (a lazy ``__getattr__``'s map, the command registry), which are
    imported by name. With ``annotations``, also the imports under ``if TYPE_CHECKING:``.
    """
    tree = ast.parse(MODULES[module].read_text())
    package = module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()
    tables = {n.value for n in tree.body if isinstance(n, (ast.Assign, ast.AnnAssign))}

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _type_checking(node) and not annotations:
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.add(sub if sub in MODULES else base)
        elif isinstance(node, ast.Call) and _name_of(node.func) in IMPORTERS and node.args:
            found.update(_strings(node.args[0]))
        elif isinstance(node, ast.Dict) and node in tables:
            found.update(s for v in node.values if v is not None for s in _strings(v))
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return {m for m in found if m in MODULES and m != module}


#: What runs: the graph that must have no cycle.
GRAPH = {m: _imported(m) for m in MODULES}
#: What a module depends on, annotations included: the graph whose arrows must point down.
DEPENDS = {m: _imported(m, annotations=True) for m in MODULES}


def _layer(module: str) -> str:
    """Every module of ``vanet.app`` is in one of its three layers; the rest is the library."""
    if module != "vanet.app" and not module.startswith("vanet.app."):
        return "library"
    if module in ("vanet.app", "vanet.app.cli") or module.startswith("vanet.app.commands"):
        return "interface"
    if module.startswith(("vanet.app.recipes", "vanet.app.reproduce")):
        return "composition"
    return "config"  # the application's base: configs, where values come from, run directories


def test_the_import_graph_has_no_cycle():
    state: dict[str, int] = {}  # 1: on the path, 2: done
    path: list[str] = []

    def walk(m: str) -> list[str] | None:
        state[m] = 1
        path.append(m)
        for n in sorted(GRAPH[m]):
            if state.get(n) == 1:
                return [*path[path.index(n) :], n]
            if n not in state and (cycle := walk(n)) is not None:
                return cycle
        path.pop()
        state[m] = 2
        return None

    for m in sorted(GRAPH):
        if m not in state:
            cycle = walk(m)
            assert cycle is None, " -> ".join(cycle)


def test_imports_point_down_the_layers():
    allowed = {
        "interface": {"interface", "composition", "config", "library"},
        "composition": {"composition", "config", "library"},
        "config": {"config", "library"},
        "library": {"library"},
    }
    wrong = [
        f"{m} ({_layer(m)}) imports {n} ({_layer(n)})"
        for m, deps in sorted(DEPENDS.items())
        for n in sorted(deps)
        if _layer(n) not in allowed[_layer(m)]
    ]
    assert wrong == []


def test_the_layers_exist_as_described():
    # The test above would pass vacuously if the walk found nothing: the composition layer
    # imports the config layer and the library, and the commands import the composition layer.
    assert "vanet.app.config" in GRAPH["vanet.app.recipes.generate_recipe"]
    assert "vanet.generation" in GRAPH["vanet.app.recipes.generate_recipe"]
    assert "vanet.app.recipes.generate_recipe" in GRAPH["vanet.app.commands.generate_command"]
    assert "vanet.networks.base" in GRAPH["vanet.networks.exact"]  # `from a.b import c` resolved
    assert "vanet.training.trainer" in GRAPH["vanet"]  # a lazy name, imported by importlib
    assert "vanet.app.commands.train_command" in GRAPH["vanet.app.cli"]  # the command registry
    assert (
        "vanet.generation" in DEPENDS["vanet.viz.tb_events"] - GRAPH["vanet.viz.tb_events"]
    )  # typing


def test_a_library_module_that_imports_the_application_is_caught(tmp_path, monkeypatch):
    """The walk sees an application import hidden in a string or under ``TYPE_CHECKING``."""
    fake = tmp_path / "vanet" / "arms" / "hidden.py"
    fake.parent.mkdir(parents=True)
    fake.write_text(
        "import importlib\nfrom typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from vanet.app.config import ArmConfig\n"
        "def later():\n    return importlib.import_module('vanet.app.cli')\n"
    )
    monkeypatch.setitem(MODULES, "vanet.arms.hidden", fake)
    assert _imported("vanet.arms.hidden") == {"vanet.app.cli"}
    assert _imported("vanet.arms.hidden", annotations=True) == {"vanet.app.cli", "vanet.app.config"}
    assert _layer("vanet.arms.hidden") == "library" and _layer("vanet.app.cli") == "interface"


def test_no_module_is_longer_than_the_limit():
    long = {m: n for m, p in MODULES.items() if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert long == {}


def _messages(tree: ast.AST):
    """The string pieces of every raised error and ``print`` call of a module: (line, text)."""
    for node in ast.walk(tree):
        calls = []
        if isinstance(node, ast.Raise) and node.exc is not None:
            calls.append(node.exc)
        elif isinstance(node, ast.Call):
            name = getattr(node.func, "id", getattr(node.func, "attr", ""))
            if name == "print" or name.endswith("Error"):
                calls.append(node)
        for call in calls:
            for sub in ast.walk(call):
                if isinstance(sub, ast.Constant) and isinstance(sub.value, str):
                    yield sub.lineno, sub.value


FLAG = re.compile(r"(?<![\w-])--[a-z][a-z-]*")


def test_flag_words_live_in_the_interface_layer_only():
    """Below the interface an error names the option as the library calls it (OptionError's
    ``option``); vanet.app.commands.flags turns it into the flag."""
    found = {
        f"{m}:{line}": text
        for m, path in MODULES.items()
        if _layer(m) != "interface"
        for line, text in _messages(ast.parse(path.read_text()))
        if FLAG.search(text)
    }
    assert found == {}


@pytest.mark.parametrize(
    "error, library, command_line",
    [
        (OutputError("runs/x", "is a file"), "out runs/x: is a file", "--out runs/x: is a file"),
        (OutputError("", "empty path"), "out: empty path", "--out: empty path"),
        (
            OverrideError("a", "expected key=value"),
            "override a: expected key=value",
            "--set a: expected key=value",
        ),  # fmt: skip
        (OptionError("nproc", "2", "no"), "nproc 2: no", "--nproc 2: no"),
        (OptionError("WORLD_SIZE", "2", "no"), "WORLD_SIZE 2: no", "WORLD_SIZE 2: no"),
    ],
)
def test_an_option_error_names_the_option_and_the_command_line_its_flag(
    error, library, command_line
):
    assert str(error) == library and flag_message(error) == command_line


SCRIPT = """
import json, sys

import vanet

cheap = "pytorch_kinematics" not in sys.modules

from vanet.app.config import parse_config
from vanet.planning.planners import PLANNERS, PlannerConfig, build_planner

registered = sorted(PLANNERS)
built = {}
for kind in registered:
    data = {"kind": kind, "goal": [0.1, 0.2]} if kind in ("goal", "potential-field") else {"kind": kind}
    if kind == "pose":  # pose coordinates (l = 6): a position goal, weights (w_p, w_R)
        data = {"kind": kind, "goal": [0.1, 0.2, 0.3], "weight": [1.0, 0.0]}
    dim = 6 if kind == "pose" else 2
    built[kind] = type(build_planner(parse_config(data, PlannerConfig), dim)).__name__
print(json.dumps({"cheap": cheap, "registered": registered, "built": built}))
"""


@pytest.mark.slow
def test_planner_kinds_parse_in_a_fresh_interpreter_and_import_vanet_is_cheap():
    import vanet.app.recipes.generate_recipe  # noqa: F401 - everything that could register a planner
    from vanet.planning.planners import PLANNERS

    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, check=True, cwd=ROOT
    )
    fresh = json.loads(out.stdout)
    assert fresh["registered"] == sorted(PLANNERS)
    assert fresh["built"] == {k: cls.__name__ for k, cls in PLANNERS.items()}
    assert fresh["cheap"]  # `import vanet` leaves pytorch-kinematics unimported


@pytest.mark.parametrize(
    ("override", "message", "build"),
    [
        (
            "control.stops.stiffness=0",
            "control.stops.stiffness: must be > 0, got 0.0",
            lambda: JointStops(torch.zeros(3, 2), 0.0, 1.0),
        ),
        (
            "control.stops.damping=-1",
            "control.stops.damping: must be >= 0, got -1.0",
            lambda: JointStops(torch.zeros(3, 2), 1.0, -1.0),
        ),
        (
            "control.integrator.dt=-1",
            "control.integrator.dt: must be > 0, got -1.0",
            lambda: Dopri5(-1.0),
        ),
        (
            "control.integrator.atol=0",
            "control.integrator.atol: must be > 0, got 0.0",
            lambda: Dopri5(1e-3, atol=0.0),
        ),
        (
            "control.multiplier.gamma_max=0",
            "control.multiplier.gamma_max: must be > 0, got 0.0",
            lambda: Multiplier(0.0),
        ),
        (
            "control.gravity=-1",
            "control.gravity: must be >= 0 (it acts along -y), got -1.0",
            lambda: PlanarDynamics(PlanarArm([Link(1.0)]), -1.0),
        ),
        (
            "arm.links.0.com=5",
            "arm.links[0].com: must lie on the link, in [0, 0.8], got 5.0",
            lambda: Link(0.8, com=5.0),
        ),
    ],
    ids=["stiffness", "stop-damping", "dt", "atol", "gamma_max", "gravity", "com"],
)
def test_objects_check_their_arguments_and_the_config_names_the_key(override, message, build):
    with pytest.raises(ConfigError) as refused:
        # fig12a has no stops (the paper's plant): switch vanet's option on for the stops' keys
        load_config(CONFIGS / "fig12a.yaml", ControlConfig, ["control.stops={}", override])
    text = str(refused.value)
    assert text.startswith(f"{CONFIGS / 'fig12a.yaml'}: ") and text.endswith(message)
    with pytest.raises(ArgumentError) as direct:  # the same check, made by the object itself
        build()
    assert message.endswith(f"{direct.value.argument}: {direct.value.reason}")
    assert "\n" not in text and "\n" not in str(direct.value)
