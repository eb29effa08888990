"""The package layout is layered (docs/architecture.md): every import, at module level or inside a
function, goes to the same layer or a lower one, and no circle of imports exists between modules.

    vehicle_sim  <  mission.planner  <  mission.link  <  mission.lab, mission.env  <  mission.bench  <  mission.cli
    vehicle_sim  <  gcs  <  mission.bench, mission.cli        (gcs knows nothing of mission)

And no function in vehicle_sim/ or mission/ is over 80 lines (an allow-list aside, below).
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("vehicle_sim", "mission", "gcs")

# Layer rank of a module, by its longest matching prefix.
RANK = {"vehicle_sim": 0, "mission.planner": 1, "gcs": 2, "mission.link": 2, "mission.lab": 3,
        "mission.env": 3, "mission.bench": 4, "mission.cli": 5}
MAY_NOT_IMPORT = {"vehicle_sim": ("mission", "gcs"), "gcs": ("mission",),
                  "mission.link": ("gcs",), "mission.lab": ("gcs",), "mission.env": ("gcs",),
                  "mission.planner": ("gcs",)}


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            if "_generated" not in path.parts:
                out[_module_name(path)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """Every project module ``name`` imports, anywhere in its file (lazy imports included)."""
    found = set()
    is_pkg = path.name == "__init__.py"
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = name.split(".") if is_pkg else name.split(".")[:-1]
                anchor = anchor[:len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            subs = {f"{base}.{a.name}" for a in node.names} & MODULES.keys()
            found.update(subs if len(subs) == len(node.names) else subs | {base})
    # Importing a.b.c first runs the packages a.b and a: a package's __init__ that imports back
    # is a circle at run time, though no line names it (the importer's own packages are already
    # loaded when it runs, so they are no edge).
    own = {".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1 + is_pkg)}
    for m in list(found):
        parts = m.split(".")
        found.update(".".join(parts[:i]) for i in range(1, len(parts)))
    return {m for m in found if m in MODULES and m != name and m not in own}


def _rank(name: str) -> tuple[str, int]:
    best = max((p for p in RANK if name == p or name.startswith(p + ".")), key=len, default=None)
    return best, RANK.get(best, -1)


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


@pytest.mark.parametrize("name", sorted(MODULES))
def test_imports_go_down_the_layers(name):
    layer, rank = _rank(name)
    if rank < 0:
        return                              # mission/__init__.py and the like: no layer of its own
    for dep in GRAPH[name]:
        dep_layer, dep_rank = _rank(dep)
        assert dep_rank <= rank, f"{name} ({layer}) imports {dep} ({dep_layer}), a higher layer"
        for banned in MAY_NOT_IMPORT.get(layer, ()):
            assert not (dep == banned or dep.startswith(banned + ".")), f"{name} imports {dep}"


def test_no_import_cycles():
    """Tarjan's strongly connected components over the module graph: none larger than one."""
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v, counter=[0]):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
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
                cycles.append(sorted(comp))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert not cycles, f"import cycles: {cycles}"


def test_the_layers_exist():
    """The test means something only if it sees the layers it checks."""
    for prefix in RANK:
        assert any(_rank(m)[0] == prefix for m in MODULES), prefix


# -- short functions (docs/architecture.md; issue 18 item 5) --------------------------------------
MAX_FUNCTION_LINES = 80          # lines from `def` to the last line of the body, decorators aside


def _long_in(path: Path) -> list[tuple[str, int]]:
    """(function, lines) of every function of ``path`` over MAX_FUNCTION_LINES lines."""
    return [(node.name, node.end_lineno - node.lineno + 1)
            for node in ast.walk(ast.parse(path.read_text(), str(path)))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES]


def test_no_function_over_80_lines():
    """Every function of vehicle_sim/ and mission/ (the generated MAVLink dialect aside:
    pymavlink's generator writes it) is 80 lines or less: no exception."""
    long = {(path.relative_to(ROOT).as_posix(), fn): lines
            for name, path in sorted(MODULES.items()) if name.startswith(("vehicle_sim", "mission"))
            for fn, lines in _long_in(path)}
    assert not long, long


def test_the_function_length_check_sees_a_long_function(tmp_path):
    """81 lines (a def and 80 of body) fail the check, 80 pass it."""
    for n_body, found in ((79, []), (80, [("f", 81)])):
        path = tmp_path / f"f{n_body}.py"
        path.write_text("def f():\n" + "".join(f"    x{i} = {i}\n" for i in range(n_body)))
        assert _long_in(path) == found
