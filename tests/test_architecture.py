"""Imports point one way: gui -> realtime -> glove_io; training -> realtime, glove_io.

glove_io and realtime never import Qt or torch (checked on the source, so a lazy import inside a
function is caught too).
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = {
    "glove_io": {"realtime", "gui", "training", "emoglove", "torch", "PySide6", "pyqtgraph", "OpenGL"},
    "realtime": {"gui", "training", "emoglove", "torch", "PySide6", "pyqtgraph", "OpenGL"},
    "training": {"gui", "emoglove", "PySide6", "pyqtgraph"},
    "gui": {"training", "torch"},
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
