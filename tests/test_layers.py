"""The house rules of the package layout, checked on the source.

* One layer per folder, in the order the data flows (README: Layout), the modules at the top
  of ``src/wmrsim`` below them all; a module imports only from its own folder or a lower one,
  so no two folders import each other, and there is no import cycle — counting the imports
  made inside functions, which are dependencies all the same.
* No module imports its own package through that package's ``__init__`` (``from . import
  name`` of something that is not a submodule): the package's public face is for its users.
* At most :data:`MAX_TOP_MODULES` modules at the top of ``src/wmrsim``: everything else has
  a folder, and so a layer.
* Every third-party package the code imports is declared in ``pyproject.toml`` (a dependency
  or an extra).
"""

from __future__ import annotations

import ast
import re
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "wmrsim"

#: The layers, lowest first (README: Layout): ``wmrsim`` is the modules at the top of
#: ``src/wmrsim``; each other layer is one folder.
LAYERS = ("wmrsim", "wmrsim.kinematics", "wmrsim.friction", "wmrsim.models", "wmrsim.inputs",
          "wmrsim.control", "wmrsim.sim", "wmrsim.sensors", "wmrsim.estimation", "wmrsim.viz",
          "wmrsim.export", "wmrsim.registry", "wmrsim.scenario", "wmrsim.fit", "wmrsim.tune",
          "wmrsim.cli")

#: The modules at the top of ``src/wmrsim`` at most (``__init__`` included).
MAX_TOP_MODULES = 8

#: Imports that go against the layers today, each with why it is still there. A pair leaves
#: this table when it is fixed (a test fails while a listed pair is no longer imported).
KNOWN_UPWARD: dict[tuple[str, str], str] = {}

#: Modules that import their own package's ``__init__`` today, each with why. Likewise, a
#: module leaves this table when it is fixed.
KNOWN_SELF_IMPORTS: dict[str, str] = {}

#: Import names that are not their distribution's name.
DISTRIBUTION = {"PIL": "pillow", "distributed": "dask"}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _targets(tree: ast.AST, mod: str, is_package: bool):
    """``(node, target module, names)`` of every wmrsim import in ``tree``: relative imports
    resolved against ``mod`` (``is_package``: ``mod`` is a package's ``__init__``)."""
    pkg = mod if is_package else mod.rsplit(".", 1)[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "wmrsim":
                    yield node, a.name, ()
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] == "wmrsim":
                yield node, target, tuple(a.name for a in node.names)


def _is_module(name: str) -> bool:
    p = SRC.parent / name.replace(".", "/")
    return p.with_suffix(".py").exists() or (p / "__init__.py").exists()


def imports_of(path: Path) -> set[str]:
    """Every wmrsim module ``path`` imports, at the top or inside a function."""
    mod = module_name(path)
    out = set()
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for _, target, names in _targets(tree, mod, path.name == "__init__.py"):
        if not (mod + ".").startswith(target + "."):  # own packages are imported anyway
            out.add(target)
        for n in names:  # `from pkg import module`
            if _is_module(f"{target}.{n}"):
                out.add(f"{target}.{n}")
    out.discard(mod)
    return out


def self_imports(source: str, mod: str, is_package: bool = False) -> list[str]:
    """The imports in ``source`` (module ``mod``) of a name from its own package, or a package
    above it, through that package's ``__init__`` — ``from . import name`` where ``name`` is
    no submodule, ``from wmrsim.export import name`` inside ``wmrsim.export``. The top package
    ``wmrsim`` (its version, its lazy names) is everyone's and not counted."""
    out = []
    for node, target, names in _targets(ast.parse(source), mod, is_package):
        own = target != "wmrsim" and (mod + ".").startswith(target + ".")
        if is_package and target == mod:
            own = True
        if not own:
            continue
        if not names:  # `import wmrsim.export` inside wmrsim.export
            out.append(f"line {node.lineno}: import {target}")
            continue
        through = [n for n in names if not _is_module(f"{target}.{n}")]
        if through:
            out.append(f"line {node.lineno}: from {target} import {', '.join(through)}")
    return out


GRAPH = {module_name(p): imports_of(p) for p in sorted(SRC.rglob("*.py"))}


def layer_of(mod: str) -> str:
    """The layer of a module: its folder, or ``wmrsim`` for the modules at the top."""
    parts = mod.split(".")
    if len(parts) > 1 and (SRC / parts[1]).is_dir():
        return "wmrsim." + parts[1]
    return "wmrsim"


def upward(graph: dict[str, set[str]]) -> dict[tuple[str, str], int]:
    """Every import ``(module, target)`` in ``graph`` from a lower layer to a higher one, with
    the two layers' distance."""
    out = {}
    for mod, targets in graph.items():
        a = LAYERS.index(layer_of(mod))
        for t in targets:
            if t in graph and LAYERS.index(layer_of(t)) > a:
                out[(mod, t)] = LAYERS.index(layer_of(t)) - a
    return out


def mutual(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """The pairs of folders (layers) that import each other in ``graph``, each as
    ``(lower, higher)``."""
    edges = {(layer_of(m), layer_of(t)) for m, ts in graph.items() for t in ts if t in graph}
    return sorted((a, b) for a, b in edges
                  if a != b and (b, a) in edges and LAYERS.index(a) < LAYERS.index(b))


def test_every_folder_is_one_layer():
    folders = {"wmrsim." + p.parent.name for p in SRC.glob("*/__init__.py")}
    assert folders == set(LAYERS[1:]), (f"folders without a layer: {sorted(folders - set(LAYERS))}"
                                        f"; layers without a folder: "
                                        f"{sorted(set(LAYERS[1:]) - folders)}")
    assert len(set(LAYERS)) == len(LAYERS)


def test_at_most_eight_modules_at_the_top():
    top = sorted(p.stem for p in SRC.glob("*.py"))
    assert len(top) <= MAX_TOP_MODULES, (f"{len(top)} modules at the top of src/wmrsim: {top}; "
                                         f"at most {MAX_TOP_MODULES} (give the others a folder)")


UPWARD = upward(GRAPH)


@pytest.mark.parametrize("mod", sorted(GRAPH))
def test_no_upward_import(mod):
    up = sorted(t for (m, t) in UPWARD if m == mod and (m, t) not in KNOWN_UPWARD)
    assert not up, f"{mod} (layer {layer_of(mod)}) imports from higher layers: {up}"


def test_no_two_folders_import_each_other():
    known = {(layer_of(m), layer_of(t)) for m, t in KNOWN_UPWARD}
    pairs = [(a, b) for a, b in mutual(GRAPH) if (a, b) not in known]
    assert not pairs, "folders importing each other: " + ", ".join(f"{a} ↔ {b}" for a, b in pairs)


def test_the_known_upward_imports_are_still_there():
    """A fixed exception leaves :data:`KNOWN_UPWARD`, so that the table never hides a new one."""
    gone = [pair for pair in KNOWN_UPWARD if pair[1] not in GRAPH.get(pair[0], ())]
    assert not gone, f"no longer imported, remove from KNOWN_UPWARD: {gone}"


def test_the_known_self_imports_are_still_there():
    gone = [m for m in KNOWN_SELF_IMPORTS
            if not self_imports((SRC.parent / (m.replace(".", "/") + ".py")).read_text(
                encoding="utf-8"), m)]
    assert not gone, f"no longer importing their package's __init__, remove: {gone}"


@pytest.mark.parametrize("path", sorted(SRC.rglob("*.py")), ids=lambda p: module_name(p))
def test_no_package_imports_itself_through_its_init(path):
    if path.name == "__main__.py" or module_name(path) in KNOWN_SELF_IMPORTS:
        return  # `python -m wmrsim.cli`: the package's script; a known exception
    bad = self_imports(path.read_text(encoding="utf-8"), module_name(path),
                       path.name == "__init__.py")
    assert not bad, f"{module_name(path)} imports its own package's __init__: {bad}"


def test_no_import_cycle():
    """Depth-first search over the graph (package __init__ modules included)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t in sorted(GRAPH.get(m, ())):
            if t not in GRAPH:
                continue
            if state.get(t) == 1:
                cycle = stack[stack.index(t):] + [t]
                raise AssertionError("import cycle: " + " → ".join(cycle))
            if t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)


def _declared() -> set[str]:
    """The distributions ``pyproject.toml`` names: dependencies and every extra's."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    reqs = list(project["dependencies"])
    for extra in project.get("optional-dependencies", {}).values():
        reqs += extra
    return {re.match(r"[A-Za-z0-9_.-]+", r).group(0).lower().replace("_", "-") for r in reqs}


def third_party_imports() -> dict[str, str]:
    """Every package outside the standard library and wmrsim that ``src`` imports (its import
    name) → one module importing it."""
    out: dict[str, str] = {}
    for p in sorted(SRC.rglob("*.py")):
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level:
                names = [node.module or ""]
            else:
                continue
            for n in names:
                top = n.split(".")[0]
                if top and top != "wmrsim" and top not in sys.stdlib_module_names:
                    out.setdefault(top, module_name(p))
    return out


def test_every_imported_package_is_declared():
    declared = _declared()
    missing = {name: mod for name, mod in third_party_imports().items()
               if DISTRIBUTION.get(name, name).lower().replace("_", "-") not in declared}
    assert not missing, ("imported but not declared in pyproject.toml (dependencies or an "
                         f"extra): {missing}")


# -- the checker itself ---------------------------------------------------------------------
def test_the_checker_sees_lazy_imports_and_package_modules():
    """The checks would fail on a hidden cycle: a lazy import inside a function counts."""
    assert "wmrsim.sim.stiffness" in GRAPH["wmrsim.sim.integrate"]    # lazy, for "auto"
    assert "wmrsim.kinematics.constraints" in GRAPH["wmrsim.kinematics.symbolic"]
    assert "wmrsim.scenario.sweep_run" in GRAPH["wmrsim.cli.run"]    # inside a function


def test_the_checker_refuses_the_back_edges_this_layout_removed():
    """What the source held before the one-layer-per-folder rule fails each check: scenario
    and registry importing each other (they shared a layer), the fit's run loading its
    scenario while the loader checks the [fit] table, export/folder.py importing its own
    package, eleven modules at the top."""
    old = {"wmrsim.scenario.load": {"wmrsim.registry"},
           "wmrsim.registry": {"wmrsim.scenario.readers", "wmrsim.scenario"},
           "wmrsim.scenario.readers": set(), "wmrsim.scenario": set(),
           "wmrsim.fit.run": {"wmrsim.scenario.load"}, "wmrsim.fit.spec": set()}
    assert ("wmrsim.registry", "wmrsim.scenario.readers") in upward(old)
    assert ("wmrsim.registry", "wmrsim.scenario") in mutual(old)
    old["wmrsim.scenario.load"].add("wmrsim.fit.spec")
    assert ("wmrsim.scenario.load", "wmrsim.fit.spec") in upward(old)
    assert ("wmrsim.scenario", "wmrsim.fit") in mutual(old)
    folder_py = "from . import to_mcap, to_netcdf\nfrom .mcap_file import need\n"
    assert self_imports(folder_py, "wmrsim.export.folder") == [
        "line 1: from wmrsim.export import to_mcap, to_netcdf"]
    assert self_imports("from wmrsim.export import frames\n", "wmrsim.export.folder") == []
    assert self_imports("import wmrsim.export\n", "wmrsim.export.folder") == [
        "line 1: import wmrsim.export"]
    assert self_imports("from .. import __version__\n", "wmrsim.cli.files") == []
    assert DISTRIBUTION.get("zarr", "zarr") in _declared()


def test_the_loader_reads_the_fit_table_without_importing_the_fit():
    """The ``[fit]`` table, its logs and free parameters are read in the scenario layer
    (``scenario/fit_*.py``): the loader checks them without importing the fit."""
    assert not any(t.startswith("wmrsim.fit") for t in GRAPH["wmrsim.scenario.load"])
    assert "wmrsim.scenario.fit_table" in GRAPH["wmrsim.scenario.load"]
