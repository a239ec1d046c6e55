"""A module of the package over 600 lines says why in its docstring ("Size: …")."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "itnn_mujoco"
LIMIT = 600


def test_a_long_module_says_why():
    unexplained = []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text()
        if len(text.splitlines()) > LIMIT:
            doc = ast.get_docstring(ast.parse(text)) or ""
            if "Size:" not in doc:
                unexplained.append(str(path.relative_to(PACKAGE)))
    assert not unexplained, f"over {LIMIT} lines without 'Size:' in the docstring: {unexplained}"
