"""The package's layers (docs/architecture.md): every import between wetdem's modules, function-local ones
included, read from the source with ast; no cycle, no private name imported from another module, and the
one-way rules the architecture page states."""
import ast
import os

import pytest

PACKAGE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "wetdem")


def _modules():
    found = {}
    for folder, dirs, files in os.walk(PACKAGE):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        for name in files:
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                dotted = "wetdem." + os.path.relpath(path, PACKAGE)[:-3].replace(os.sep, ".")
                found[dotted.removesuffix(".__init__")] = path
    return found


MODULES = _modules()


def _imports(module, path):
    """(imported module, imported name or None) for every import statement of ``module``."""
    package = module if path.endswith("__init__.py") else module.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(ast.parse(open(path, encoding="utf-8").read())):
        if isinstance(node, ast.Import):
            out += [(a.name, None) for a in node.names if a.name.startswith("wetdem")]
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")[:len(package.split(".")) - node.level + 1] if node.level else []
            target = ".".join(base + ([node.module] if node.module else []))
            if target.startswith("wetdem"):
                for alias in node.names:
                    sub = f"{target}.{alias.name}"
                    out.append((sub, None) if sub in MODULES else (target, alias.name))
    return out


GRAPH = {m: {t for t, _ in _imports(m, p) if t in MODULES and t != m} for m, p in MODULES.items()}


def _reaches(start, goal):
    seen, todo = set(), [start]
    while todo:
        m = todo.pop()
        for n in GRAPH[m]:
            if n == goal:
                return True
            if n not in seen:
                seen.add(n)
                todo.append(n)
    return False


def test_no_import_cycle():
    # a package imports its own modules (wetdem/__init__.py exposes the API); below it, nothing goes round
    cycles = sorted(m for m in MODULES if not m.endswith(("wetdem", "study", "peers")) and _reaches(m, m)
                    and not any(n.startswith(m + ".") for n in GRAPH[m]))
    assert not cycles, cycles


def test_no_private_name_from_another_module():
    private = [(m, t, name) for m, p in MODULES.items() for t, name in _imports(m, p)
               if name and name.startswith("_") and t != m]
    assert not private, private


@pytest.mark.parametrize("lower, upper", [
    ("wetdem.capillary_laws", "wetdem.dialects"),        # the laws sit below the dialects ...
    ("wetdem.dialects", "wetdem.capillary"),             # ... and the public API above both
    ("wetdem.io.fields_file", "wetdem.fields"),          # the writer only writes
    ("wetdem.io.series", "wetdem.guard"),
    ("wetdem.analysis", "wetdem.fields"),
    ("wetdem.engine", "wetdem.simulation"),
    ("wetdem.liquid", "wetdem.scene"),
    ("wetdem.scene", "wetdem.simulation"),
])
def test_layer_imports_one_way(lower, upper):
    assert not _reaches(lower, upper), f"{lower} imports {upper} (directly or through another module)"
