"""The package's static import graph has no cycles: every arrow between smgym's modules points one way.

The graph is read with ``ast`` from the source, so it holds every import a module can make: at its top, inside
functions (lazy imports) and under ``if TYPE_CHECKING:``. A cycle through any of them is a loop between rooms even
when Python happens to tolerate it at run time.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "smgym"


def module_name(path: Path, root: Path) -> str:
    """``root/a/b.py`` -> "NAME.a.b", ``root/a/__init__.py`` -> "NAME.a" (NAME: the folder's name)."""
    parts = (root.name, *path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph(root: Path = PACKAGE) -> dict[str, dict[str, list[int]]]:
    """Module -> {module it imports: the lines}, for the modules of the package at ``root``.

    ``import a.b`` and ``from a.b import name`` import module a.b (a package's ``__init__``, named as the package);
    ``from a import b``, where b is a module of package a, imports a.b (and not a's ``__init__``, unless some other
    name of the same statement is a name of a's). Relative imports are resolved from the importing module.

    A module is not counted as importing the ``__init__`` of the packages above the module it names. Python runs
    them first, but while a package's ``__init__`` runs it is already in ``sys.modules``, so its submodules reach one
    another through it without a loop; counted, every ``from .. import x`` would close a trivial false cycle
    through ``smgym/__init__.py`` (which imports ``smgym.envs``) and every ``__init__`` that re-exports its
    submodules. An ``__init__``'s own imports of its submodules are counted (they are real arrows, the re-exports),
    so no edge needs excluding.
    """
    files = {module_name(p, root): p for p in sorted(root.rglob("*.py"))}
    graph: dict[str, dict[str, list[int]]] = {}
    for mod, path in files.items():
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        edges: dict[str, list[int]] = {}

        def add(target: str, line: int, edges=edges) -> None:
            if target in files:
                edges.setdefault(target, []).append(line)

        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    add(alias.name, node.lineno)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module
                for alias in node.names:
                    sub = f"{source}.{alias.name}"
                    add(sub if sub in files else source, node.lineno)
        graph[mod] = {target: sorted(set(lines)) for target, lines in edges.items()}
    return graph


def cycles(graph: dict[str, dict[str, list[int]]]) -> list[list[str]]:
    """The elementary cycles of ``graph``, each as its modules from its least (by name) back to it, sorted."""
    found = []
    names = sorted(graph)
    for i, start in enumerate(names):  # cycles whose least module is ``start``: search within names[i:] only
        allowed = set(names[i:])
        stack = [(start, [start])]
        while stack:
            node, path = stack.pop()
            for nxt in sorted(graph[node]):
                if nxt == start:
                    found.append(path + [start])
                elif nxt in allowed and nxt not in path:
                    stack.append((nxt, path + [nxt]))
    return sorted(found)


def describe(cycle: list[str], graph: dict[str, dict[str, list[int]]]) -> str:
    """A cycle as "a -> b (line 12) -> ... -> a"."""
    steps = [cycle[0]] + [f"{b} (line {', '.join(map(str, graph[a][b]))} of {a})" for a, b in zip(cycle, cycle[1:])]
    return " -> ".join(steps)


def test_the_package_has_no_import_cycle():
    graph = import_graph()
    found = cycles(graph)
    for c in found:
        print("import cycle:", describe(c, graph))
    assert not found, f"{len(found)} import cycles:\n" + "\n".join(describe(c, graph) for c in found)


def test_the_graph_sees_lazy_and_type_checking_imports_and_resolves_submodules(tmp_path):
    """The check itself, on a made-up package: an import inside a function and one under TYPE_CHECKING close a
    cycle b -> c -> b; ``from . import b`` in the ``__init__`` is an arrow to b, and a submodule's
    ``from pkg import name`` one to the ``__init__`` (a -> pkg -> a, a real loop: the ``__init__`` imports a)."""
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from . import b\nfrom .a import A\n")
    (pkg / "a.py").write_text("from pkg import VERSION\nA = 1\n")
    (pkg / "b.py").write_text("def f():\n    from .c import C\n    return C\n")
    (pkg / "c.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .sub.d import D\n"
                              "    import pkg.b\nimport os\nC = 1\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "d.py").write_text("from .. import leaf\nfrom ..sub import e\nD = 1\n")
    (pkg / "leaf.py").write_text("")
    graph = import_graph(pkg)
    assert graph == {"pkg": {"pkg.b": [1], "pkg.a": [2]}, "pkg.a": {"pkg": [1]}, "pkg.b": {"pkg.c": [2]},
                     "pkg.c": {"pkg.sub.d": [3], "pkg.b": [4]}, "pkg.leaf": {}, "pkg.sub": {},
                     "pkg.sub.d": {"pkg.leaf": [1], "pkg.sub": [2]}}
    assert cycles(graph) == [["pkg", "pkg.a", "pkg"], ["pkg.b", "pkg.c", "pkg.b"]]
    assert describe(["pkg.b", "pkg.c", "pkg.b"], graph) == "pkg.b -> pkg.c (line 2 of pkg.b) -> pkg.b (line 4 of pkg.c)"
