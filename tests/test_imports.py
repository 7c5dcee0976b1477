"""One-way imports: the package's import graph has no cycle; the CLI sits on top.

The graph is read from the source with ``ast``, so imports inside
functions count as much as those at the top of a module (a function-level
import only hides a cycle until the function runs).  Edges go to the
module named: ``from walkswap.io import atomic`` is an edge to
``walkswap.io.atomic`` where that is a module, else to ``walkswap.io``.
A package's ``__init__`` importing its own submodules is no cycle with a
submodule that imports a sibling, so parent packages are not edges.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "walkswap"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


@functools.lru_cache(maxsize=1)
def _modules() -> dict:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _imports(name: str, path: Path, known) -> list:
    """(target module, imported names, line, inside a function) of every import in a module."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_pkg = path.name == "__init__.py"
    out = []

    def visit(node, in_function):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "walkswap":
                    out.append((alias.name, (), node.lineno, in_function))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[:len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] == "walkswap":
                for alias in node.names:
                    sub = f"{mod}.{alias.name}"
                    target = sub if sub in known else mod
                    out.append((target, (alias.name,), node.lineno, in_function))
        inner = in_function or isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                 ast.Lambda))
        for child in ast.iter_child_nodes(node):
            visit(child, inner)

    visit(tree, False)
    return out


@functools.lru_cache(maxsize=1)
def import_graph() -> dict:
    """module -> {imported module: [(line, inside a function), ...]} within walkswap."""
    mods = _modules()
    graph = {m: {} for m in mods}
    for name, path in mods.items():
        for target, _names, line, in_fn in _imports(name, path, mods):
            if target in mods and target != name:
                graph[name].setdefault(target, []).append((line, in_fn))
    return graph


def find_cycles(graph) -> list:
    """Strongly connected components of more than one module, each as one cycle path."""
    index, low, on_stack, stack, sccs = {}, {}, set(), [], []
    counter = [0]

    def strong(v):     # Tarjan's algorithm; the package is small enough to recurse
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                sccs.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    cycles = []
    for comp in sccs:
        members = set(comp)
        # one concrete cycle through the component's first module (breadth first)
        start = comp[0]
        prev = {start: None}
        queue = [start]
        found = None
        while queue and found is None:
            v = queue.pop(0)
            for w in sorted(graph[v]):
                if w not in members:
                    continue
                if w == start:
                    found = v
                    break
                if w not in prev:
                    prev[w] = v
                    queue.append(w)
        path = [start]
        v = found
        while v is not None and v != start:
            path.insert(1, v)
            v = prev[v]
        cycles.append(path + [start])
    return cycles


def _describe(graph, cycle) -> str:
    hops = []
    for a, b in zip(cycle[:-1], cycle[1:]):
        line, in_fn = graph[a][b][0]
        hops.append(f"{a} -> {b} (line {line}{', in a function' if in_fn else ''})")
    return " ; ".join(hops)


def test_the_cycle_finder_finds_a_cycle_and_names_it():
    graph = {"a": {"b": [(3, False)]}, "b": {"c": [(7, True)]}, "c": {"a": [(1, False)]},
             "d": {"a": [(2, False)]}}
    cycles = find_cycles(graph)
    assert cycles == [["a", "b", "c", "a"]]
    assert "b -> c (line 7, in a function)" in _describe(graph, cycles[0])
    assert find_cycles({"a": {"b": [(1, False)]}, "b": {}}) == []


def test_the_graph_sees_function_level_and_relative_imports():
    graph = import_graph()
    # walkswap.pipeline imports the matte stage inside a function
    assert any(in_fn for _line, in_fn in graph["walkswap.pipeline"]["walkswap.matte"])
    # `from walkswap.tracks import bvh` is an edge to the submodule
    assert "walkswap.tracks.bvh" in graph["walkswap.tracks"]


def test_no_import_cycles_in_walkswap():
    graph = import_graph()
    cycles = find_cycles(graph)
    assert not cycles, "import cycles:\n" + "\n".join(_describe(graph, c) for c in cycles)


def test_nothing_imports_the_front_doors():
    graph = import_graph()
    for front in ("walkswap.cli", "walkswap.demo"):
        users = sorted(m for m, targets in graph.items() if front in targets
                       and m != "walkswap.cli")
        assert not users, f"{front} is imported by {', '.join(users)}"


#: Every stage function the CLI calls, and the domain module it must come from.
STAGE_HOMES = {
    "write_plate": {"walkswap.background", "walkswap.background.plate"},
    "write_mattes": {"walkswap.matte"},
    "read_mattes": {"walkswap.matte"},
    "compute_mattes": {"walkswap.matte"},
    "fit_walkers": {"walkswap.match.track"},
    "write_track_qc": {"walkswap.qc"},
    "render_sequence": {"walkswap.avatar", "walkswap.avatar.render"},
    "run_job": {"walkswap.pipeline"},
    "run_demo": {"walkswap.demo"},
}


def test_cli_imports_stage_functions_from_their_domain_modules():
    mods = _modules()
    seen = {}
    for target, names, line, _in_fn in _imports("walkswap.cli", mods["walkswap.cli"], mods):
        for n in names:
            seen.setdefault(n, set()).add(target)
    for fn, homes in STAGE_HOMES.items():
        assert fn in seen, f"walkswap.cli does not import {fn}"
        assert seen[fn] <= homes, f"walkswap.cli imports {fn} from {sorted(seen[fn])}"
    # and it defines no stage of its own
    tree = ast.parse(mods["walkswap.cli"].read_text(encoding="utf-8"))
    defined = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    legacy = {"run_plate", "run_matte", "load_mattes", "compute_mattes", "run_track",
              "write_track_qc", "_write_png_u8"}
    assert not defined & legacy, sorted(defined & legacy)


@pytest.mark.parametrize("module", ["walkswap.pipeline", "walkswap.jobfile"])
def test_library_modules_do_not_import_cli_or_demo(module):
    targets = import_graph()[module]
    assert "walkswap.cli" not in targets and "walkswap.demo" not in targets, sorted(targets)
