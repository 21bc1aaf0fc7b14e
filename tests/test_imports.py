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
        yield from _imports_of(name, node)


def _imports_of(name: str, node):
    """The (module, names, line) triples of one node of module `name` (none unless it imports jaxwheel)."""
    if isinstance(node, ast.Import):
        for a in node.names:
            if a.name in MODULES or a.name.startswith("jaxwheel."):
                yield a.name, (), node.lineno
        return
    if not isinstance(node, ast.ImportFrom):
        return
    if node.level:
        base = _package(name)
        for _ in range(node.level - 1):
            base = base.rpartition(".")[0]
        target = f"{base}.{node.module}" if node.module else base
    else:
        target = node.module or ""
    if not target.startswith("jaxwheel"):
        return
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


def test_tire_imports_no_layer_above_it():
    """`jaxwheel.tire` holds the slip laws and the .tir files: none of its modules imports the fits
    (identify/), the configs (config/) or the storage (storage/), which sit above it (inside functions
    neither)."""
    above = ("jaxwheel.identify", "jaxwheel.config", "jaxwheel.storage")
    tire = [m for m in MODULES if m == "jaxwheel.tire" or m.startswith("jaxwheel.tire.")]
    assert "jaxwheel.tire.magic_formula" in tire
    bad = [
        f"{m} imports {t} (line {line})"
        for m in tire
        for t, _, line in _imports(m)
        if any(t == a or t.startswith(a + ".") for a in above)
    ]
    assert bad == []


def test_no_private_name_is_imported_from_another_module():
    bad = []
    for m in MODULES:
        for target, names, line in _imports(m):
            bad += [
                f"{MODULES[m].relative_to(ROOT.parent)}:{line}: {n} from {target}"
                for n in names
                if n.startswith("_") and not n.startswith("__")
            ]
    assert bad == []


def test_no_private_attribute_of_another_module_is_used():
    """`module._name` where `module` is a jaxwheel module imported by name (`from . import simulate`,
    `import jaxwheel.road as road`): the same rule for a private name reached through its module."""
    bad = []
    for m, path in MODULES.items():
        tree = ast.parse(path.read_text())
        aliases = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                for target, _, _ in _imports_of(m, node):
                    for a in node.names:
                        if target.endswith("." + a.name) and target in MODULES:
                            aliases[a.asname or a.name] = target
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name in MODULES and a.asname:
                        aliases[a.asname] = a.name
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in aliases
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
            ):
                bad.append(f"{path.relative_to(ROOT.parent)}:{node.lineno}: {node.value.id}.{node.attr}")
    assert bad == []
