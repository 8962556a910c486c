"""docs/model.md's table of equations is one hop from the code: every function it names exists, every law
the one-scenario model calls is in it, and every test it names exists."""

import ast
import fnmatch
import importlib
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TABLE = (ROOT / "docs" / "model.md").read_text().split("## Equations → code → tests", 1)[1]
ROWS = [line.split("|")[1:-1] for line in TABLE.splitlines()
        if line.startswith("| ") and "`" in line and not line.startswith("| equation")]


def _names(cell: str) -> list[str]:
    return re.findall(r"`([^`]+)`", cell)


def _resolve(dotted: str):
    for prefix in ("ema_env.physics.", "ema_env.", ""):
        module_name, _, attr = (prefix + dotted).rpartition(".")
        try:
            return getattr(importlib.import_module(module_name), attr)
        except (ImportError, AttributeError, ValueError):
            continue
    raise AssertionError(f"docs/model.md names {dotted!r}, which does not exist")


def test_every_function_of_the_table_exists():
    assert len(ROWS) > 20
    for row in ROWS:
        for name in _names(row[2]):
            _resolve(name)


def test_every_physics_law_the_model_calls_is_in_the_table():
    source = (ROOT / "ema_env" / "kernel" / "model.py").read_text()
    imported = {alias.name for node in ast.walk(ast.parse(source)) if isinstance(node, ast.ImportFrom)
                and (node.module or "").startswith("ema_env.physics") for alias in node.names}
    listed = {name.rpartition(".")[2] for row in ROWS for name in _names(row[2])}
    assert imported - {"sign"} <= listed, sorted(imported - listed)


def test_every_test_of_the_table_exists():
    tests = {}
    for path in (ROOT / "tests").glob("test_*.py"):
        tests[path.name] = {n.name for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.FunctionDef)
                            and n.name.startswith("test")}
    for row in ROWS:
        current_file = None
        for name in _names(row[3]):
            file_name, _, test = name.partition("::")
            if file_name.endswith(".py"):
                current_file = file_name
                assert current_file in tests, name
            else:                                   # a test of the file named before it in the cell
                test = file_name
            if test:
                assert current_file is not None, name
                assert fnmatch.filter(tests[current_file], test), f"{current_file}::{test} does not exist"
