"""The layers: ornurse -> or_env, controllers -> ttsnet; no import runs back up.

Read from the source (every ``import`` and ``from ... import`` anywhere in a module, function-level
ones included), so a lazy import inside a function cannot hide a cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("ttsnet", "controllers", "or_env", "ornurse")
# What each package must never import.
FORBIDDEN = {
    "ttsnet": {"or_env", "controllers", "ornurse"},
    "controllers": {"or_env", "ornurse"},
    "or_env": {"ornurse"},
    "ornurse": set(),
}


def imported_packages(path: Path) -> set[tuple[str, int]]:
    """(top-level package, line) for every absolute import in the file."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found |= {(alias.name.split(".")[0], node.lineno) for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add((node.module.split(".")[0], node.lineno))
    return found


def test_the_import_reader_sees_function_level_imports(tmp_path):
    source = tmp_path / "m.py"
    source.write_text("import os\n\ndef f():\n    from or_env.env import X\n    return X\n")
    assert imported_packages(source) == {("os", 1), ("or_env", 4)}


@pytest.mark.parametrize("package", PACKAGES)
def test_no_import_runs_back_up_the_layers(package):
    offences = [f"{path.relative_to(ROOT)}:{line} imports {name}"
                for path in sorted((ROOT / package).rglob("*.py"))
                for name, line in sorted(imported_packages(path)) if name in FORBIDDEN[package]]
    assert offences == []
