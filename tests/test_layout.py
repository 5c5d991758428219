"""The package's layout (issue 19): layers that import one way, no import circles, a handful of top-level
modules, modules and functions of a readable size."""

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "src" / "grainlab"
# bottom to top: a module may import its own layer and the layers below it, never one above
LAYERS = ["validate", "shapes", "engine", "io", "lab", "experiments", "studies", "cli"]
TOP_LEVEL = {"__init__", "__main__", "validate"}
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80
LONG_OK = "# long:"  # a comment that says why a module or function is longer


def _modules():
    for p in sorted(PKG.rglob("*.py")):
        rel = p.relative_to(PKG).with_suffix("")
        parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
        yield ".".join(("grainlab", *parts)), p


def _imports(name, path):
    """Absolute grainlab modules (or packages) imported by a module, anywhere in it (lazy imports count)."""
    pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join([*up, *([base] if base else [])])
            if base == "grainlab":
                out += [f"grainlab.{a.name}" for a in node.names if a.name != "__version__"]
            elif base.startswith("grainlab."):
                out.append(base)
        elif isinstance(node, ast.Import):
            out += [a.name for a in node.names if a.name.startswith("grainlab.")]
    return out


def _layer(module):
    head = module.split(".")[1]
    return LAYERS.index(head) if head in LAYERS else None


def test_top_level_holds_only_a_handful_of_modules():
    top = {p.stem for p in PKG.glob("*.py")}
    assert top == TOP_LEVEL and len(top) <= 6


def test_every_module_is_in_a_layer():
    for name, _ in _modules():
        assert name == "grainlab" or name == "grainlab.__main__" or _layer(name) is not None, name


def test_imports_run_one_way_down_the_layers():
    wrong = []
    for name, path in _modules():
        if name in ("grainlab", "grainlab.__main__"):  # the public API and the console entry sit above all
            continue
        for target in _imports(name, path):
            if _layer(target) is None or _layer(target) > _layer(name):
                wrong.append(f"{name} imports {target}")
    assert not wrong, "\n".join(wrong)


def test_no_import_circles_between_modules():
    known = dict(_modules())
    graph = {n: {t for t in _imports(n, p) if t in known and t != n} for n, p in known.items()}
    # Tarjan's strongly connected components; a component of more than one module is a circle
    index, low, stack, on, circles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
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
                circles.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    # a package's __init__ that re-exports its own modules is not a circle
    circles = [c for c in circles if not all(m.startswith(c[0].rsplit(".", 1)[0]) for m in c) or
               not any(known[m].name == "__init__.py" for m in c)]
    assert not circles, circles


def test_modules_and_functions_are_of_a_readable_size():
    long = []
    for name, path in _modules():
        text = path.read_text()
        lines = text.splitlines()
        if len(lines) > MAX_MODULE_LINES and LONG_OK not in "\n".join(lines[:40]):
            long.append(f"{name}: {len(lines)} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                size = node.end_lineno - node.lineno + 1
                head = "\n".join(lines[max(0, node.lineno - 3): node.lineno + 3])
                if size > MAX_FUNCTION_LINES and LONG_OK not in head:
                    long.append(f"{name}.{node.name}: {size} lines")
    assert not long, "\n".join(long)
