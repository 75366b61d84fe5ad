"""Architecture checks: the import graph, read from the source (``ast``), not from a run.

Stack part (issue 10): the modules of ``lfsim/stack`` form a DAG (no import circle, counting
imports inside functions), and none imports another's private names.
"""

import ast
from pathlib import Path

import lfsim

STACK = Path(lfsim.__file__).resolve().parent / "stack"


def _stack_modules() -> dict:
    """``{dotted name: path}`` of every module in lfsim/stack (the package as ``lfsim.stack``)."""
    return {("lfsim.stack" if p.stem == "__init__" else f"lfsim.stack.{p.stem}"): p
            for p in sorted(STACK.glob("*.py"))}


def _imports(name: str, path: Path):
    """Every import in a module, anywhere in it: ``(target module, imported names, line)``.

    Relative imports are resolved against the module's package; ``from PKG import NAME`` where
    ``PKG.NAME`` is a module is reported as an import of ``PKG.NAME``.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name if path.stem == "__init__" else name.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                out.append((a.name, (), node.lineno))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            out.append((target, tuple(a.name for a in node.names), node.lineno))
    return out


def _stack_graph():
    """Edges ``{module: {imported stack module: line}}`` between lfsim/stack modules."""
    mods = _stack_modules()
    graph = {m: {} for m in mods}
    for m, path in mods.items():
        for target, names, line in _imports(m, path):
            hits = [f"{target}.{n}" for n in names if f"{target}.{n}" in mods]
            if not hits and target in mods:
                hits = [target]
            for h in hits:
                if h != m:
                    graph[m].setdefault(h, line)
    return graph


def _find_cycle(graph):
    """One import cycle as a list of modules (first = last), or None."""
    state, stack = {}, []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for n in graph[m]:
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state:
                cyc = visit(n)
                if cyc:
                    return cyc
        stack.pop()
        state[m] = 2
        return None

    for m in graph:
        if m not in state:
            cyc = visit(m)
            if cyc:
                return cyc
    return None


def test_cycle_finder_finds_a_planted_cycle():
    """The checker itself: a hand-made graph with a three-module circle is reported."""
    g = {"a": {"b": 1}, "b": {"c": 1}, "c": {"a": 1}, "d": {"a": 1}}
    cyc = _find_cycle(g)
    assert cyc is not None and cyc[0] == cyc[-1] and set(cyc) == {"a", "b", "c"}
    assert _find_cycle({"a": {"b": 1}, "b": {}, "c": {"a": 1, "b": 1}}) is None


def test_import_resolution_counts_function_level_and_package_imports(tmp_path):
    """``from .ladder import x`` inside a function and ``from . import jit`` are both edges."""
    src = tmp_path / "mod.py"
    src.write_text("from . import jit\n\ndef f():\n    from .ladder import simulate\n    from .. import geometry\n")
    got = {(t, n) for t, n, _ in _imports("lfsim.stack.mod", src)}
    assert ("lfsim.stack", ("jit",)) in got
    assert ("lfsim.stack.ladder", ("simulate",)) in got
    assert ("lfsim", ("geometry",)) in got


def test_stack_modules_import_no_circle():
    """lfsim/stack is layered: no module imports (directly or through others) one that imports it."""
    graph = _stack_graph()
    assert {"lfsim.stack.ladder", "lfsim.stack.jit", "lfsim.stack.compensation"} <= set(graph)
    cyc = _find_cycle(graph)
    assert cyc is None, "import circle in lfsim/stack: " + " -> ".join(
        f"{a.rsplit('.', 1)[-1]} (line {graph[a][b]})" for a, b in zip(cyc, cyc[1:])) + f" -> {cyc[-1]}"


def test_no_stack_module_imports_the_package_it_belongs_to():
    """Submodules import their siblings, not ``lfsim.stack`` itself (whose ``__init__`` imports them all)."""
    bad = [f"{m} line {line}" for m, edges in _stack_graph().items() if m != "lfsim.stack"
           for t, line in edges.items() if t == "lfsim.stack"]
    assert not bad, bad


def test_stack_modules_import_no_private_names_of_each_other():
    """No ``from .ladder import _something`` inside lfsim/stack (shared helpers are public)."""
    mods = _stack_modules()
    bad = []
    for m, path in mods.items():
        for target, names, line in _imports(m, path):
            if target in mods and target != m:
                bad += [f"{path.name}:{line} imports {target}.{n}" for n in names
                        if n.startswith("_") and not n.startswith("__")]
    assert not bad, bad


def test_stack_imports_no_private_module_of_the_core():
    """The stack uses the ground floor (``lfsim.backends``, ``lfsim.raymap``), not ``factorization._*``."""
    bad = []
    for m, path in _stack_modules().items():
        for target, names, line in _imports(m, path):
            parts = (target or "").split(".")
            if parts[:2] == ["lfsim", "factorization"] and (any(p.startswith("_") for p in parts[2:])
                                                             or any(n.startswith("_") for n in names)):
                bad.append(f"{path.name}:{line} imports {target} {names}")
    assert not bad, bad
