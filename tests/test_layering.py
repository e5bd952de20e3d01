"""The layout's rules, checked on the source: the framework never imports a plugin; a plugin
imports the framework only through its public API (mimika.pipeline.api) and never another
plugin (two plugins cooperate through the registry); no modules import each other in a circle
(counting imports inside functions too: a lazy import hides a cycle, it does not remove it).
Imports under `if TYPE_CHECKING:` are for annotations only and do not count, except for the
API rule, which holds for them too."""

from __future__ import annotations

import ast
from pathlib import Path

from conftest import ROOT

PACKAGES = ("pipeline", "plugins")

API = "mimika.pipeline.api"


def module_name(path: Path) -> str:
    """The installed name: pipeline/x.py of the checkout is mimika.pipeline.x."""
    parts = ["mimika", *path.relative_to(ROOT).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def imported_modules(source: str, module: str, is_package: bool, known: set[str]) -> set[str]:
    """The project modules a module's source imports at run time (a `from x import y` of a
    submodule y counts as importing x.y)."""
    package = module if is_package else module.rpartition(".")[0]
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                origin = ".".join([*base, node.module] if node.module else base)
            else:
                origin = node.module or ""
            found.add(origin)
            found.update(f"{origin}.{alias.name}" for alias in node.names)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(source))
    # a module's own packages are imported before it whatever it says: not an edge
    ancestors = {".".join(module.split(".")[:i]) for i in range(1, module.count(".") + 1)}
    return {name for name in found if name in known and name != module and name not in ancestors}


def import_graph() -> dict[str, set[str]]:
    files = [p for package in PACKAGES for p in (ROOT / package).rglob("*.py")]
    known = {module_name(p) for p in files}
    return {
        module_name(p): imported_modules(p.read_text(), module_name(p), p.name == "__init__.py", known)
        for p in files
    }


def plugin_of(module: str) -> str | None:
    parts = module.split(".")
    return ".".join(parts[:3]) if parts[:2] == ["mimika", "plugins"] and len(parts) > 2 else None


def test_the_framework_never_imports_a_plugin() -> None:
    leaks = sorted(
        f"{module} imports {target}"
        for module, targets in import_graph().items()
        if module.startswith("mimika.pipeline")
        for target in targets
        if target.startswith("mimika.plugins")
    )
    assert not leaks, leaks


def test_a_plugin_never_imports_another_plugin() -> None:
    leaks = []
    for module, targets in import_graph().items():
        mine = plugin_of(module)
        leaks += [f"{module} imports {t}" for t in targets if mine and plugin_of(t) not in (None, mine)]
    assert not leaks, sorted(leaks)


def test_a_plugin_reaches_the_framework_only_through_the_api() -> None:
    """Annotation-only imports count too: a plugin's types are the API's types."""
    files = [p for p in (ROOT / "plugins").rglob("*.py")]
    known = {module_name(p) for package in PACKAGES for p in (ROOT / package).rglob("*.py")}
    leaks = []
    for path in files:
        module = module_name(path)
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = (
                [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level
                else [a.name for a in node.names] if isinstance(node, ast.Import) else []
            )  # fmt: skip
            for name in names:
                framework = name == "mimika.pipeline" or name.startswith("mimika.pipeline.")
                if framework and name != API and (name in known or name == "mimika.pipeline"):
                    leaks.append(f"{module}:{node.lineno} imports {name}")
    assert not leaks, sorted(leaks)


def test_the_api_names_what_it_exports_each_with_a_docstring() -> None:
    import inspect

    from mimika.pipeline import api

    missing = [name for name in api.__all__ if not hasattr(api, name)]
    assert missing == []
    undocumented = [
        name
        for name in api.__all__
        if (inspect.isclass(getattr(api, name)) or inspect.isfunction(getattr(api, name)))
        and not inspect.getdoc(getattr(api, name))
    ]
    assert undocumented == []


def test_no_import_cycles() -> None:
    graph = import_graph()
    cycles: list[list[str]] = []
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    stack: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for target in sorted(graph.get(node, ())):
            if state.get(target) == 1:
                cycles.append([*stack[stack.index(target) :], target])
            elif target not in state:
                visit(target)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)
    assert not cycles, [" -> ".join(c) for c in cycles]


def test_the_checker_counts_lazy_and_relative_imports_but_not_type_checking_ones() -> None:
    """The rules above are only as good as the graph: made-up modules prove what it sees."""
    known = {"pkg", "pkg.a", "pkg.b", "pkg.c"}
    lazy = "def f():\n    from .b import g\n"
    assert imported_modules(lazy, "pkg.a", False, known) == {"pkg.b"}
    typed = "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from . import c\nimport pkg.a\n"
    assert imported_modules(typed, "pkg.b", False, known) == {"pkg.a"}
    submodule = "from . import a, c\n"
    assert imported_modules(submodule, "pkg", True, known) == {"pkg.a", "pkg.c"}
