"""The operator scripts use the public API only: every import of the project's packages in
``scripts/*.py`` is ``from cranifsm.api import ...`` of names that ``cranifsm.api`` exports.

(import-linter checks the same for the ``scripts`` package in CI; this test names the offending line.)
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import cranifsm.api

REPO = Path(__file__).resolve().parents[2]
SCRIPTS = sorted(p for p in (REPO / "scripts").glob("*.py") if p.name != "__init__.py")
PROJECT_PACKAGES = ("cranifsm", "drivers", "safety")
PUBLIC_API = "cranifsm.api"


def _project_imports(path: Path) -> list[tuple[int, str, list[str]]]:
    """(line, module, names) of each import of a project package in ``path``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] in PROJECT_PACKAGES:
                    found.append((node.lineno, alias.name, []))
        elif (
            isinstance(node, ast.ImportFrom)
            and node.level == 0
            and (node.module or "").split(".")[0] in PROJECT_PACKAGES
        ):
            found.append((node.lineno, str(node.module), [a.name for a in node.names]))
    return found


def test_there_are_scripts_to_check() -> None:
    assert {p.name for p in SCRIPTS} >= {"guided_procedure.py", "self_test.py", "tare_check.py"}


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_a_script_imports_the_public_api_only(script: Path) -> None:
    imports = _project_imports(script)
    assert imports, f"{script.name} imports nothing from cranifsm"
    for line, module, names in imports:
        assert module == PUBLIC_API, f"{script.name}:{line}: imports {module}, not {PUBLIC_API}"
        unknown = sorted(set(names) - set(cranifsm.api.__all__))
        assert not unknown, f"{script.name}:{line}: {', '.join(unknown)} not in {PUBLIC_API}.__all__"


def test_every_public_name_exists() -> None:
    missing = [name for name in cranifsm.api.__all__ if not hasattr(cranifsm.api, name)]
    assert missing == []
    assert len(set(cranifsm.api.__all__)) == len(cranifsm.api.__all__)
