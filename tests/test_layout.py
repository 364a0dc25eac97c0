"""Package layout: imports run one way, and modules and functions stay readable.

``identification`` (recorded data in, estimates out) <- ``mlid_env`` (the task) <- ``agents``
(the pilots) <- ``mlid`` (study, report, compare, CLI). Checked twice: statically, every
``import`` statement in every module (also those inside functions, which a plain import test
would miss), and dynamically, by importing every module of a package in a fresh interpreter
and looking at what landed in ``sys.modules``.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: For each package, the project packages it must not import.
FORBIDDEN: dict[str, tuple[str, ...]] = {
    "identification": ("mlid_env", "agents", "mlid"),
    "mlid_env": ("agents", "mlid"),
    "agents": ("mlid",),
    "mlid": (),
}

#: A module longer than this carries a ``Long module:`` reason in its docstring.
MAX_MODULE_LINES = 600
#: A function with more lines than this, docstring aside, carries a ``# Long function:`` comment
#: (or docstring line) saying why.
MAX_FUNCTION_LINES = 80


def _modules(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


def _imported_roots(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    roots: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            roots.add(node.module.split(".")[0])
    return roots


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_module_imports_a_higher_layer(package: str) -> None:
    bad = {
        str(p.relative_to(ROOT)): sorted(_imported_roots(p) & set(FORBIDDEN[package]))
        for p in _modules(package)
    }
    assert {k: v for k, v in bad.items() if v} == {}


@pytest.mark.parametrize(
    ("package", "forbidden"),
    [
        ("identification", ("mlid_env", "agents", "mlid", "gymnasium", "torch")),
        ("mlid_env", ("agents", "mlid")),
    ],
)
def test_importing_every_module_pulls_in_no_higher_layer(
    package: str, forbidden: tuple[str, ...]
) -> None:
    code = (
        "import importlib, pkgutil, sys\n"
        f"pkg = importlib.import_module({package!r})\n"
        "for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + '.'):\n"
        "    importlib.import_module(m.name)\n"
        f"bad = sorted({{m for m in sys.modules if m.split('.')[0] in {forbidden!r}}})\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    )
    assert out.stdout.strip() == ""


def test_the_layer_check_would_catch_a_violation(tmp_path: Path) -> None:
    # The static check reads lazy imports inside functions too.
    mod = tmp_path / "lazy.py"
    mod.write_text("def f():\n    from agents.simulation import record\n    import mlid.cli\n")
    assert _imported_roots(mod) == {"agents", "mlid"}


def _all_modules() -> list[Path]:
    return [p for pkg in FORBIDDEN for p in _modules(pkg)]


def test_long_modules_say_why() -> None:
    long = {}
    for p in _all_modules():
        n = len(p.read_text().splitlines())
        doc = ast.get_docstring(ast.parse(p.read_text())) or ""
        if n > MAX_MODULE_LINES and "Long module:" not in doc:
            long[str(p.relative_to(ROOT))] = n
    assert long == {}


def _code_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines of a function without its docstring (a long docstring is documentation, not code)."""
    body = node.body
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        if isinstance(body[0].value.value, str):
            doc_lines = body[0].end_lineno - body[0].lineno + 1
            return node.end_lineno - node.lineno + 1 - doc_lines
    return node.end_lineno - node.lineno + 1


def test_long_functions_say_why() -> None:
    long = {}
    for p in _all_modules():
        lines = p.read_text().splitlines()
        for node in ast.walk(ast.parse("\n".join(lines))):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            n = _code_lines(node)
            head = "\n".join(lines[node.lineno - 1 : node.lineno + 15])
            if n > MAX_FUNCTION_LINES and "Long function:" not in head:
                long[f"{p.relative_to(ROOT)}:{node.lineno} {node.name}"] = n
    assert long == {}
