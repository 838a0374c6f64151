"""The Python layers import one way: physics <- workflow <- analysis <- report <- studies, and no module
imports itself back through another (every import statement counts, the lazy ones inside
functions too). Reads the sources with ast; no module is imported."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
#: the layers, lowest first: a package may import only those at or below it
LAYERS = ("physics", "workflow", "analysis", "report", "studies")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """The project modules a file imports, by any import statement anywhere in it."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                root = ".".join(base + ([node.module] if node.module else []))
            else:
                root = node.module or ""
            targets = [root] + [f"{root}.{a.name}" for a in node.names]
        else:
            continue
        out.update(t for t in targets if t.split(".")[0] in LAYERS)
    return out


def graph() -> dict[str, set[str]]:
    files = [p for layer in LAYERS for p in (REPO / layer).rglob("*.py")]
    modules = {module_name(p): p for p in files}
    edges = {}
    for name, path in modules.items():
        # "from .x import y" names y, a module or an attribute: keep the modules
        edges[name] = {t for t in imports_of(path) if t in modules and t != name}
    return edges


def test_no_package_imports_one_above_it():
    rank = {layer: i for i, layer in enumerate(LAYERS)}
    edges = graph()
    assert len(edges) > 30  # the whole project was read
    upward = sorted((a, b) for a, targets in edges.items() for b in targets
                    if rank[b.split(".")[0]] > rank[a.split(".")[0]])
    assert not upward, upward


def cycles_of(edges: dict[str, set[str]]) -> list[list[str]]:
    """Every cycle a depth-first walk of ``edges`` closes (module -> modules it imports)."""
    state, cycles = {}, []

    def visit(node, path):
        state[node] = "open"
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == "open":
                cycles.append(path[path.index(nxt):] + [nxt] if nxt in path else [node, nxt])
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = "done"
    for node in sorted(edges):
        if node not in state:
            visit(node, [node])
    return cycles


def test_no_import_cycle_between_modules():
    edges = graph()
    # a package's __init__ re-exports its modules: an edge into the package itself is not a
    # cycle of modules
    edges = {a: {b for b in targets if b not in LAYERS} for a, targets in edges.items()}
    assert not cycles_of(edges), cycles_of(edges)


def test_the_cycle_walk_finds_a_planted_cycle_synthetic():
    """The walk on a made-up graph: the two-module cycle of analysis.eos <-> analysis.findings
    and a longer one are found, an acyclic graph passes."""
    assert cycles_of({"a.eos": {"a.findings"}, "a.findings": {"a.eos", "a.stats"},
                      "a.stats": set()}) == [["a.eos", "a.findings", "a.eos"]]
    assert cycles_of({"x": {"y"}, "y": {"z"}, "z": {"x"}}) == [["x", "y", "z", "x"]]
    assert cycles_of({"x": {"y", "z"}, "y": {"z"}, "z": set()}) == []


#: the common I/O and CLI leaf of workflow: below everything else, importing nothing above it
LEAF = ("workflow.files", "workflow.cli_base", "workflow.lammpstrj")


def test_the_common_leaf_imports_only_physics_and_itself():
    edges = graph()
    for name in LEAF:
        assert edges[name] <= set(LEAF) | {"physics"}, (name, edges[name])
    # analysis reaches workflow only through the leaf and the scene's schema (read-only)
    into_workflow = {b for a, targets in edges.items() if a.startswith("analysis")
                     for b in targets if b.startswith("workflow")}
    assert into_workflow and into_workflow <= set(LEAF) | {"workflow.schema"}, into_workflow


def test_one_lammpstrj_reader():
    """Only workflow/lammpstrj.py parses the dump's ITEM lines (others name them in docs)."""
    readers = sorted(str(p.relative_to(REPO)) for layer in LAYERS
                     for p in (REPO / layer).rglob("*.py")
                     if any(f'{kind}"ITEM: {item}' in p.read_text()
                            for kind in ("", "b") for item in ("TIMESTEP", "ATOMS", "NUMBER")))
    assert readers == ["workflow/lammpstrj.py"], readers


def test_the_walk_sees_a_lazy_import():
    # analysis.findings imports analysis.transients inside a function: the walk counts it
    assert "analysis.transients" in graph()["analysis.findings"]
