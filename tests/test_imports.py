"""The package's import graph, read from the source with `ast` (nothing is imported): no cycle among
jaxwheel's modules, counting imports inside functions too, and no private name taken from another
module (a name other modules need is public in the module that owns it)."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "jaxwheel"


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        parts = ("jaxwheel",) + path.relative_to(ROOT).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


MODULES = _modules()


def _package(name: str) -> str:
    return name if MODULES[name].name == "__init__.py" else name.rpartition(".")[0]


def _imports(name: str):
    """(imported module, imported names, line) of every import statement in module `name`; a
    `from package import submodule` counts as importing the submodule."""
    tree = ast.parse(MODULES[name].read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name in MODULES or a.name.startswith("jaxwheel."):
                    yield a.name, (), node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = _package(name)
                for _ in range(node.level - 1):
                    base = base.rpartition(".")[0]
                target = f"{base}.{node.module}" if node.module else base
            else:
                target = node.module or ""
            if not target.startswith("jaxwheel"):
                continue
            plain = []
            for a in node.names:
                if f"{target}.{a.name}" in MODULES:
                    yield f"{target}.{a.name}", (), node.lineno
                else:
                    plain.append(a.name)
            if plain:
                yield target, tuple(plain), node.lineno


def _graph() -> dict[str, set[str]]:
    return {m: {t for t, _, _ in _imports(m) if t in MODULES and t != m} for m in MODULES}


def _cycles(graph) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v), on.add(v)
        for w in graph[v]:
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


def test_the_graph_sees_relative_and_lazy_imports():
    g = _graph()
    assert "jaxwheel.identify.params" in g["jaxwheel.identify.problem"]  # from .params import ...
    assert "jaxwheel.config.fit" in g["jaxwheel.cli.fit"]  # inside a function
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycle_inside_jaxwheel():
    assert _cycles(_graph()) == []


def test_no_private_name_is_imported_from_another_module():
    bad = []
    for m in MODULES:
        for target, names, line in _imports(m):
            bad += [f"{MODULES[m].relative_to(ROOT.parent)}:{line}: {n} from {target}"
                    for n in names if n.startswith("_") and not n.startswith("__")]
    assert bad == []
