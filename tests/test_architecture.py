"""Imports point one way: gui -> realtime -> glove_io; training -> realtime, glove_io.

glove_io and realtime never import Qt or torch (checked on the source, so a lazy import inside a
function is caught too); no package imports the test or benchmark tools, and the runtime packages do not
know where the repository's neighbours (a ``shared`` data folder) are.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOLS = {"tests", "benchmarks"}
QT_TORCH = {"torch", "PySide6", "pyqtgraph", "OpenGL"}
FORBIDDEN = {
    "glove_io": {"realtime", "gui", "training", "emoglove"} | QT_TORCH | TOOLS,
    "realtime": {"gui", "training", "emoglove"} | QT_TORCH | TOOLS,
    "training": {"gui", "emoglove", "PySide6", "pyqtgraph"} | TOOLS,
    "gui": {"training", "torch"} | TOOLS,
    "emoglove": TOOLS,
}


def _imports(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.lineno, node.module.split(".")[0]


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_imports_point_one_way(package):
    files = sorted((ROOT / package).rglob("*.py"))
    assert files, f"{package}/ has no modules"
    bad = [f"{f.relative_to(ROOT)}:{line} imports {mod}"
           for f in files for line, mod in _imports(f) if mod in FORBIDDEN[package]]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("package", ["glove_io", "realtime"])
def test_runtime_packages_name_no_path_outside_the_repository(package):
    bad = [f"{f.relative_to(ROOT)}:{node.lineno} {node.value!r}"
           for f in sorted((ROOT / package).rglob("*.py"))
           for node in ast.walk(ast.parse(f.read_text(), filename=str(f)))
           if isinstance(node, ast.Constant) and node.value == "shared"]
    assert not bad, "\n".join(bad)
