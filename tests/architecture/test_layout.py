"""The repository layout has one home: ``errp.paths`` (``REPO_ROOT``, ``PLATFORM_DIR``,
``put_on_path``). At most three modules outside the tests edit ``sys.path``: ``errp.paths``
itself, the benchmark that loads another checkout to compare with (``bench_records_path``),
and the long round-3 script (``scripts/authors_round3.py``, running while this was written).
Everything else is installed (the science packages, ``errp``) or goes through ``put_on_path``.
"""

from __future__ import annotations

import ast

from tests.architecture.sources import ROOT, python_sources

ALLOWED = {"errp/paths.py", "benchmarks/bench_records_path.py", "scripts/authors_round3.py"}


MUTATORS = {"insert", "append", "extend", "remove", "pop", "clear", "__setitem__"}


def _is_sys_path(node: ast.AST) -> bool:
    return (
        isinstance(node, ast.Attribute)
        and node.attr == "path"
        and isinstance(node.value, ast.Name)
        and node.value.id == "sys"
    )


def edits_sys_path(source: str) -> bool:
    """True when the module changes ``sys.path`` (a call of a mutating method, an assignment
    to it or to a slice of it); text inside strings is not code and does not count."""
    for node in ast.walk(ast.parse(source)):
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr in MUTATORS
            and _is_sys_path(node.func.value)
        ):
            return True
        if isinstance(node, ast.Assign | ast.AugAssign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                if _is_sys_path(target) or (
                    isinstance(target, ast.Subscript) and _is_sys_path(target.value)
                ):
                    return True
    return False


def _editors() -> set[str]:
    found = set()
    for path in python_sources():
        relative = path.relative_to(ROOT)
        if edits_sys_path(path.read_text()):
            found.add(relative.as_posix())
    return found


def test_at_most_three_modules_outside_the_tests_edit_sys_path():
    editors = _editors()
    assert editors <= ALLOWED, sorted(editors - ALLOWED)
    assert len(editors) <= 3


def test_the_checker_sees_every_kind_of_edit_and_ignores_strings():
    assert edits_sys_path("import sys\nsys.path.insert(0, 'x')")
    assert edits_sys_path("import sys\nsys.path[:0] = ['x']")
    assert edits_sys_path("import sys\nsys.path += ['x']")
    assert edits_sys_path("import sys\ndef f():\n    sys.path.append('x')")
    assert not edits_sys_path("code = 'import sys; sys.path.insert(0, 1)'")
    assert not edits_sys_path("import sys\nprint(sys.path)")
