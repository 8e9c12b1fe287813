"""The package's layering: no import cycle, counting imports inside functions."""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "ftsmc"


def _modules() -> dict[str, Path]:
    out = {}
    for p in SRC.rglob("*.py"):
        parts = p.relative_to(SRC.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = p
    return out


def _edges(mods: dict[str, Path]) -> dict[str, set[str]]:
    edges: dict[str, set[str]] = {m: set() for m in mods}
    for m, p in mods.items():
        pkg = m.split(".") if p.name == "__init__.py" else m.split(".")[:-1]
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = ".".join(pkg[: len(pkg) - node.level + 1] + ([node.module] if node.module else []))
                else:
                    base = node.module or ""
                for a in node.names:
                    target = f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base
                    if target in mods and target != m:
                        edges[m].add(target)
            elif isinstance(node, ast.Import):
                edges[m].update(a.name for a in node.names if a.name in mods and a.name != m)
    return edges


def test_no_import_cycles():
    mods = _modules()
    edges = _edges(mods)
    assert {"ftsmc.simulate", "ftsmc.results", "ftsmc.controllers.base"} <= set(mods)
    assert "ftsmc.results" in edges["ftsmc.simulate"] and "ftsmc.robots" in edges["ftsmc.simulate"]
    # a module may import its own package's __init__ only through the parents above it
    cycles = []
    for start in mods:
        stack, seen = [(start, [start])], set()
        while stack:
            node, path = stack.pop()
            for nxt in edges[node]:
                if nxt == start and not start.startswith(nxt + "."):
                    cycles.append(" -> ".join(path + [nxt]))
                elif nxt not in seen and not start.startswith(nxt + ".") and nxt != "ftsmc":
                    seen.add(nxt)
                    stack.append((nxt, path + [nxt]))
    assert not cycles, "import cycles:\n" + "\n".join(sorted(set(cycles)))


#: the layers, lowest first: a module imports only from its own layer or below (data flows one way:
#: robot → controller → simulate → Result → metrics / plots / replay → the studies → the CLI)
LAYERS = [
    [
        "ftsmc.errors",
        "ftsmc._version",
        "ftsmc._validate",
        "ftsmc._io",
        "ftsmc._pool",
        "ftsmc.functions",
        "ftsmc.controllers._jit",
        "ftsmc.viz._loopback_server",
        "ftsmc.tomlfiles",
    ],
    [
        "ftsmc.surfaces",
        "ftsmc.bounds",
        "ftsmc.references",
        "ftsmc.disturbances",
        "ftsmc.options",
        "ftsmc.sensing",
        "ftsmc.robots",
        "ftsmc.metrics",
    ],
    ["ftsmc._compiled", "ftsmc.controllers"],
    ["ftsmc.verdict", "ftsmc.results", "ftsmc.plants", "ftsmc.export"],
    ["ftsmc.simulate"],
    ["ftsmc.scenarios", "ftsmc.identification"],
    ["ftsmc.viz"],
    ["ftsmc.sweep"],
    ["ftsmc.compare", "ftsmc.paper"],
    ["ftsmc.tune", "ftsmc.bench"],
    ["ftsmc.cli"],
]


def _layer(module: str) -> int:
    """The layer of a module: that of the longest prefix listed (a package's modules share its layer)."""
    best, at = "", -1
    for i, names in enumerate(LAYERS):
        for n in names:
            if (module == n or module.startswith(n + ".")) and len(n) > len(best):
                best, at = n, i
    return at


def test_no_arrow_up_the_layers():
    mods = _modules()
    edges = _edges(mods)
    unplaced = sorted(m for m in mods if m != "ftsmc" and _layer(m) < 0)
    assert not unplaced, f"modules in no layer (add them to LAYERS): {unplaced}"
    up = sorted(
        f"{m} (layer {_layer(m)}) -> {n} (layer {_layer(n)})"
        for m in mods
        if m != "ftsmc"
        for n in edges[m]
        if n != "ftsmc" and _layer(n) > _layer(m)
    )
    assert not up, "imports up the layers:\n" + "\n".join(up)


def test_every_relative_import_names_a_module_of_the_package():
    """Imports inside functions too: a module moved into a subpackage keeps no import of a sibling
    that is not there (which only fails when the function runs)."""
    mods = _modules()
    bad = []
    for m, p in mods.items():
        pkg = m.split(".") if p.name == "__init__.py" else m.split(".")[:-1]
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = ".".join(pkg[: len(pkg) - node.level + 1] + ([node.module] if node.module else []))
                if base not in mods:
                    bad.append(f"{m}:{node.lineno} imports {base}")
    assert not bad, "\n".join(bad)


def test_the_compiled_code_includes_nothing_from_above_it():
    """Issue 44: src/cpp (the loop, its plants, the law at one instant, the export's runtime and C side) is the
    lowest layer: every quoted ``#include`` of a file there names a file there, found beside the including file
    (no include path into the Python package); system headers (``<…>``) are the dependencies'."""
    import re

    cpp = SRC.parent / "cpp"
    files = [p for p in cpp.rglob("*") if p.suffix in (".cpp", ".hpp", ".h", ".c")]
    assert {"loop.cpp", "law.hpp", "flexible.hpp", "runtime.cpp", "ftsmc_law.h"} <= {p.name for p in files}
    bad = []
    for p in files:
        for name in re.findall(r'^\s*#\s*include\s+"([^"]+)"', p.read_text(encoding="utf-8"), flags=re.M):
            target = (p.parent / name).resolve()
            if not target.is_file() or cpp.resolve() not in target.parents:
                bad.append(f"{p.relative_to(cpp)} includes {name!r}")
    assert not bad, "\n".join(bad)
