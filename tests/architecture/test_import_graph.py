"""The import graph of ErrP Lab's own code, read from the source (every ``import``, at the top
of a module or inside a function): the layers and the one allowed circle.

- the floors, ``science (games, eeg, rl) < rig and errp (CLI, supervisor) < the platform
  apps``: a lower floor never imports a higher one (the supervisor is told its queues by
  ``manage.py job_queues``; it imports nothing of the platform);
- ``games``, ``eeg``, ``rl`` and ``rig`` never import Django or the platform;
- the platform's foundation (``config``, ``config.settings``, ``config.celery``) imports no
  app; the apps import it. ``config``'s composition modules (urls, asgi, routing,
  participant_asgi) wire the apps together and sit on the apps' floor; no other ``config``
  module imports an app;
- within the platform an app reads another app through its selectors and services, never
  its models (``core``, the shared edge, has none); the imports of another app's models that
  are still there are listed in ``MODEL_IMPORTS_TO_REMOVE``, and no new one may appear;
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
FLOORS = (("games", "eeg", "rl"), ("rig", "errp"), PLATFORM_APPS)
"""Lowest first: a module may import its own floor and those below, never one above."""
CONFIG_FOUNDATION = ("config", "config.settings", "config.celery")
"""What every app imports (the settings, the Celery app): none of it imports an app."""
CONFIG_COMPOSITION = ("config.urls", "config.asgi", "config.routing", "config.participant_asgi")
"""The modules of ``config`` that wire the apps together: the only ones that import an app."""
MODEL_IMPORTS_TO_REMOVE: set[tuple[str, str]] = set()
"""Imports of another app's models written before the rule (issue 24): each should read
through the other app's selectors or services. The list only shrinks."""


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


def _floor(module: str) -> int:
    top = module.split(".")[0]
    return next(level for level, tops in enumerate(FLOORS) if top in tops)


def _upward(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    return sorted(
        (name, imported)
        for name, imports in graph.items()
        for imported in imports
        if _floor(imported) > _floor(name)
    )


def test_a_lower_floor_never_imports_a_higher_one():
    assert _upward(_graph()) == []


def test_the_platform_foundation_imports_no_app():
    graph = _graph()
    apps = {top for top in PLATFORM_APPS if top != "config"}
    found = sorted(
        (name, imported)
        for name in CONFIG_FOUNDATION
        for imported in graph[name]
        if imported.split(".")[0] in apps
    )
    assert found == []


def test_the_floor_checker_sees_an_upward_import():
    graph = {"eeg.io": {"games.sap"}, "errp.serve": {"jobs.broker"}, "jobs.workers": {"errp"}}
    assert _upward(graph) == [("errp.serve", "jobs.broker")]


def test_config_outside_its_composition_modules_imports_no_app():
    graph = _graph()
    apps = {top for top in PLATFORM_APPS if top != "config"}
    found = sorted(
        (name, imported)
        for name, imports in graph.items()
        if name.split(".")[0] == "config" and name not in CONFIG_COMPOSITION
        for imported in imports
        if imported.split(".")[0] in apps
    )
    assert found == []


def _other_apps_models(graph: dict[str, set[str]]) -> set[tuple[str, str]]:
    """``(module, models module)`` for each platform module importing another app's
    ``models`` (or a module below it)."""
    apps = set(PLATFORM_APPS)
    return {
        (name, imported)
        for name, imports in graph.items()
        if name.split(".")[0] in apps
        for imported in imports
        if imported.split(".")[0] in apps
        and imported.split(".")[0] != name.split(".")[0]
        and imported.split(".")[1:2] == ["models"]
    }


def test_an_app_never_imports_another_apps_models():
    new = _other_apps_models(_graph()) - MODEL_IMPORTS_TO_REMOVE
    assert sorted(new) == [], "read another app through its selectors or services"


def test_the_model_checker_sees_another_apps_models():
    graph = {
        "studies.selectors": {"jobs.selectors", "studies.models", "jobs.models"},
        "jobs.api": {"core.api_edge", "jobs.models"},
        "studies.views": {"recordings.models.fields"},
    }
    assert _other_apps_models(graph) == {
        ("studies.selectors", "jobs.models"),
        ("studies.views", "recordings.models.fields"),
    }


def _foreign_queries(tree: ast.Module, own_app: str) -> list[str]:
    """``Name.objects`` (or ``Name._default_manager``) where ``Name`` came from another
    app: a model reached through a re-export (``from jobs.selectors import Job``) is still
    another app's model queried by hand."""
    foreign = {
        alias.asname or alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0
        and node.module.split(".")[0] in PLATFORM_APPS
        and node.module.split(".")[0] not in (own_app, "config")
        for alias in node.names
    }  # fmt: skip
    return [
        f"line {node.lineno}: {ast.unparse(node)}"
        for node in ast.walk(tree)
        if isinstance(node, ast.Attribute)
        and node.attr in ("objects", "_default_manager", "_base_manager")
        and isinstance(node.value, ast.Name)
        and node.value.id in foreign
    ]


def test_no_app_queries_another_apps_models_through_a_re_export():
    found = {}
    for name, path in _modules().items():
        app = name.split(".")[0]
        if app in PLATFORM_APPS:
            hits = _foreign_queries(ast.parse(path.read_text(encoding="utf-8")), app)
            if hits:
                found[name] = hits
    assert found == {}, "ask the other app's selectors or services"


def test_the_query_checker_sees_a_re_exported_model():
    tree = ast.parse(
        "from jobs.selectors import Job, JobKind\n"
        "from studies.models import Study\n"
        "def f():\n"
        "    Study.objects.all()\n"
        "    return Job.objects.filter(kind=JobKind.RL)\n"
    )
    assert sorted(_foreign_queries(tree, "dashboards")) == [
        "line 4: Study.objects",
        "line 5: Job.objects",
    ]
    assert _foreign_queries(tree, "studies") == ["line 5: Job.objects"]
