"""The import graph of ErrP Lab's own code, read from the source (every ``import``, at the top
of a module or inside a function): the layers and the one allowed circle.

- ``games < eeg < rl < rig``: the science packages never import Django or the platform;
- the only circle is ``jobs.services <-> jobs.tasks`` (a service queues a task; a task calls
  services), which Celery's task registration makes hard to avoid.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCIENCE = ("games", "eeg", "rl", "rig")
PLATFORM_APPS = ("config", "core", "dashboards", "jobs", "recordings", "studies")
ALLOWED_CIRCLES = [{"jobs.services", "jobs.tasks"}]


def _modules() -> dict[str, Path]:
    out = {}
    for top in (*SCIENCE, "errp"):
        for path in (ROOT / top).rglob("*.py"):
            out[_name(path.relative_to(ROOT))] = path
    for path in (ROOT / "platform").rglob("*.py"):
        if "migrations" not in path.parts:
            out[_name(path.relative_to(ROOT / "platform"))] = path
    return out


def _name(relative: Path) -> str:
    parts = list(relative.with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, name: str, known: set[str]) -> set[str]:
    """The project modules ``name`` imports (``from x import y`` counts ``x.y`` when that is
    a module, else ``x``; the package ``__init__`` a submodule import runs is not counted)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            # "from pkg import name": the submodule pkg.name when there is one, else pkg
            targets = [
                f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base
                for alias in node.names
            ]
        else:
            continue
        for target in targets:
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    known = set(modules)
    return {name: _imports(path, name, known) for name, path in modules.items()}


def _circles(graph: dict[str, set[str]]) -> list[set[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[set[str]] = []
    counter = [0]

    def visit(node: str) -> None:
        index[node] = low[node] = counter[0]
        counter[0] += 1
        stack.append(node)
        on_stack.add(node)
        for nxt in graph.get(node, ()):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
                if member == node:
                    break
            if len(component) > 1:
                out.append(component)

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return out


def test_the_only_import_circle_is_services_and_tasks():
    circles = _circles(_graph())
    assert sorted(map(sorted, circles)) == sorted(map(sorted, ALLOWED_CIRCLES))


def test_the_science_packages_never_import_django_or_the_platform():
    modules = _modules()
    for name, path in modules.items():
        if name.split(".")[0] not in SCIENCE:
            continue
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            for imported in names:
                top = imported.split(".")[0]
                assert top not in ("django", "channels", "celery", *PLATFORM_APPS), (name, imported)


def test_the_checker_sees_a_circle_when_there_is_one():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _circles(graph) == [{"a", "b", "c"}]
