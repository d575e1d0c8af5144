"""Issue #23: loading a scenario imports no estimator, filterpy, scipy, MuJoCo or numba, and
the CLI's parser (``standoff-mj --help``) none of the simulation: they load when a run
starts. Before, ``import standoff_mj.config.scenario`` pulled filterpy -> scipy.stats
(1.1-3.4 s) for the ``EKFParams`` dataclass alone, and ``--help`` took 1.8 s."""

from __future__ import annotations

import subprocess
import sys

import pytest

_PROBE = """
import sys
import {module}
heavy = ("filterpy", "scipy", "mujoco", "numba", "matplotlib", "dm_control", "ray")
print(" ".join(sorted(m for m in heavy if m in sys.modules)))
"""


def _loaded(module: str) -> set[str]:
    p = subprocess.run([sys.executable, "-c", _PROBE.format(module=module)],
                       capture_output=True, text=True, timeout=120, check=True)  # fmt: skip
    return set(p.stdout.split())


def test_loading_a_scenario_imports_no_estimator_or_simulator():
    assert _loaded("standoff_mj.config.scenario") == set()


@pytest.mark.parametrize("module", ["standoff_mj.app.cli", "standoff_mj.app.entry"])
def test_the_cli_parser_imports_no_simulator(module):
    # scipy.special is still reached through the fleet metrics' ellipse arc (~0.25 s).
    assert _loaded(module) <= {"scipy"}


def test_no_block_imports_upward():
    """The blocks (world -> sensing -> estimation -> guidance -> control) import nothing from
    the layers that run or show them (sim, config, app, viz, envs, links), at module level
    or inside a function. The rendered camera imported viz/render until issue #23; both now
    share the off-screen layer below them (standoff_mj/offscreen)."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "standoff_mj"
    blocks = {"world", "sensing", "estimation", "guidance", "control"}
    above = {"sim", "config", "app", "viz", "envs", "links"}
    found = []
    for f in sorted(root.rglob("*.py")):
        parts = f.relative_to(root).parts
        if len(parts) < 2 or parts[0] not in blocks:
            continue
        for node in ast.walk(ast.parse(f.read_text())):
            names = [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            names += [a.name for a in node.names] if isinstance(node, ast.Import) else []
            for name in names:
                p = name.split(".")
                if p[0] == "standoff_mj" and len(p) > 1 and p[1] in above:
                    found.append(f"{f.relative_to(root)} imports {name}")
    assert not found, found


def _module_graph(function_level: bool) -> dict[str, set[str]]:
    """standoff_mj's import graph from the sources: module -> the modules it imports (at
    module level, or also inside functions). ``from pkg import sub`` is an edge to the
    submodule (the package's __init__ is already running), ``from pkg import name`` to pkg."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    mods = {}
    for f in (root / "standoff_mj").rglob("*.py"):
        m = ".".join(f.relative_to(root).with_suffix("").parts)
        mods[m.removesuffix(".__init__")] = f
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for m, f in mods.items():
        tree = ast.parse(f.read_text())
        nodes = ast.walk(tree) if function_level else tree.body
        for n in nodes:
            if isinstance(n, ast.ImportFrom) and n.module and n.level == 0:
                subs = {f"{n.module}.{a.name}" for a in n.names} & mods.keys()
                names = [a for a in n.names if f"{n.module}.{a.name}" not in mods]
                graph[m] |= subs | ({n.module} & mods.keys() if names else set())
            elif isinstance(n, ast.Import):
                graph[m] |= {a.name for a in n.names} & mods.keys()
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle():
    """No two modules import each other, directly or round a loop, at module level (the
    old guidance/fields <-> law, world/physics <-> scenes, a lazy import hiding the
    loop). Function-level imports are counted too below the config and the app, except
    the lazy ones listed: a light module that builds heavy things only when asked. (The
    config and the app keep their lazy imports for start-up: loading a scenario and
    ``--help`` import no simulator, the tests above.)"""
    assert _cycles(_module_graph(function_level=False)) == []
    lazy_ok = {
        # world.scenes is what the config reads (light); it builds worlds (MuJoCo, the
        # fleet's mjcf, the traffic's MjSpec) only when a run asks for one.
        "standoff_mj.world.scenes",
        # The package's run()/load_scenario() import the simulator when called.
        "standoff_mj",
        # The rollout's old import path serves build_rollout/run lazily (build imports it).
        "standoff_mj.sim.rollout",
    }
    g = _module_graph(function_level=True)
    flat = _module_graph(function_level=False)
    for m in g:
        if m in lazy_ok or m.startswith(("standoff_mj.config", "standoff_mj.app")):
            g[m] = flat[m]
    assert _cycles(g) == []
