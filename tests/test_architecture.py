"""The layers of docs/architecture.md hold: no module imports a layer above its own.

Every import counts, at the top of a module, inside a function or under ``TYPE_CHECKING``: an
import hidden in a function to dodge a cycle is still an arrow pointing up.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "bridge"

# Bottom to top. A module may import its own layer and the ones below it.
LAYERS = ("core", "protocols", "net", "estimator", "calibration", "sources", "sinks", "config",
          "runtime", "offline", "devtools", "ui")
# modules directly in bridge/: the package's version is at the bottom, ``python -m bridge`` at
# the top
ROOT_MODULES = {"bridge": "core", "bridge.__main__": "ui"}


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def layer_of(module: str) -> str:
    if module in ROOT_MODULES:
        return ROOT_MODULES[module]
    parts = module.split(".")
    if len(parts) >= 2 and parts[1] in LAYERS:
        return parts[1]
    raise AssertionError(f"{module} is in no layer: put it in one of bridge/{{{','.join(LAYERS)}}}/"
                         " or name it in ROOT_MODULES")


def bridge_imports(path: Path) -> list[tuple[int, str]]:
    """(line, imported module) for every import of a bridge module in ``path``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "bridge"]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.split(".")[0] == "bridge":
                out.append((node.lineno, node.module))
        elif isinstance(node, ast.ImportFrom):
            raise AssertionError(f"{path}:{node.lineno}: a relative import; name the module")
    return out


def test_every_module_is_in_a_layer():
    for path in sorted(PACKAGE.rglob("*.py")):
        layer_of(_module_name(path))


def test_no_module_imports_a_layer_above_its_own():
    rank = {name: k for k, name in enumerate(LAYERS)}
    upward = []
    for path in sorted(PACKAGE.rglob("*.py")):
        mine = layer_of(_module_name(path))
        for line, imported in bridge_imports(path):
            theirs = layer_of(imported)
            if rank[theirs] > rank[mine]:
                upward.append(f"{path.relative_to(ROOT)}:{line} ({mine}) imports {imported} "
                              f"({theirs})")
    assert not upward, "imports that point up a layer:\n  " + "\n  ".join(upward)


def test_the_check_sees_an_import_that_points_up(tmp_path):
    # the check itself: an estimator module importing the runtime, inside a function
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from bridge.runtime.service import Service\n    return Service\n",
                   encoding="utf-8")
    (line, imported), = bridge_imports(bad)
    assert (line, imported) == (2, "bridge.runtime.service")
    assert LAYERS.index(layer_of(imported)) > LAYERS.index(layer_of("bridge.estimator.paper"))
