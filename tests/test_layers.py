"""The house rules of the package layout, checked on the source: the folders are layers in the
order the data flows, a module imports only from its own layer or below, and there is no import
cycle — counting the imports made inside functions, which are dependencies all the same."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "wmrsim"

#: The layers, lowest first (README: Layout). A module's layer is that of its longest prefix.
LAYERS = (
    ("wmrsim", "wmrsim.errors", "wmrsim.expr", "wmrsim.angles", "wmrsim._files",
     "wmrsim._float64"),
    ("wmrsim.kinematics",),
    ("wmrsim.friction", "wmrsim.models"),
    ("wmrsim.inputs",),
    ("wmrsim.control",),
    ("wmrsim.sim",),
    ("wmrsim.viz", "wmrsim.export"),
    ("wmrsim.scenario", "wmrsim.registry", "wmrsim.tune", "wmrsim.fit"),
    ("wmrsim.cli",),
)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """Every wmrsim module ``path`` imports, at the top or inside a function."""
    mod = module_name(path)
    pkg = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "wmrsim"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "wmrsim":
                continue
            if not (mod + ".").startswith(target + "."):  # own packages are imported anyway
                out.add(target)
            for a in node.names:  # `from pkg import module`
                if (SRC.parent / (f"{target}.{a.name}".replace(".", "/") + ".py")).exists():
                    out.add(f"{target}.{a.name}")
    out.discard(mod)
    return out


GRAPH = {module_name(p): imports_of(p) for p in sorted(SRC.rglob("*.py"))}


def layer(mod: str) -> int:
    best, rank = -1, None
    for i, names in enumerate(LAYERS):
        for n in names:
            if (mod == n or mod.startswith(n + ".")) and len(n) > best:
                best, rank = len(n), i
    assert rank is not None, f"{mod} is in no layer: add it to LAYERS"
    return rank


def test_every_module_has_a_layer():
    for mod in GRAPH:
        layer(mod)


@pytest.mark.parametrize("mod", sorted(GRAPH))
def test_no_upward_import(mod):
    up = sorted(t for t in GRAPH[mod] if t in GRAPH and layer(t) > layer(mod))
    assert not up, f"{mod} (layer {layer(mod)}) imports from higher layers: {up}"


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


def test_the_checker_sees_lazy_imports_and_package_modules(tmp_path):
    """The checks would fail on a hidden cycle: a lazy import inside a function counts."""
    assert "wmrsim.sim.stiffness" in GRAPH["wmrsim.sim.integrate"]    # lazy, for "auto"
    assert "wmrsim.kinematics.constraints" in GRAPH["wmrsim.kinematics.symbolic"]
