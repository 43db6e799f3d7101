"""The code's shape: file and function lengths, private imports and import cycles of the
packages ``components``, ``recordings`` and ``harness``, read with :mod:`ast`."""

from __future__ import annotations

import ast
import dataclasses
import textwrap
from collections.abc import Iterator, Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("components", "recordings", "harness")
MAX_FILE_LINES = 500
MAX_FUNCTION_LINES = 80


@dataclasses.dataclass(frozen=True)
class Module:
    """One source file: its dotted name, its path and its parsed tree."""

    name: str
    path: Path
    is_package: bool
    text: str
    tree: ast.Module


def load_modules(root: Path, packages: Sequence[str]) -> dict[str, Module]:
    """Every module of ``packages`` under ``root``, by dotted name (a package's
    ``__init__`` is the package itself)."""
    out: dict[str, Module] = {}
    for pkg in packages:
        for path in sorted((root / pkg).rglob("*.py")):
            rel = path.relative_to(root).with_suffix("")
            parts = list(rel.parts)
            is_package = parts[-1] == "__init__"
            if is_package:
                parts = parts[:-1]
            text = path.read_text(encoding="utf-8")
            out[".".join(parts)] = Module(
                ".".join(parts), path, is_package, text, ast.parse(text, str(path))
            )
    return out


def _where(root: Path, mod: Module, line: int | None = None) -> str:
    rel = mod.path.relative_to(root).as_posix()
    return rel if line is None else f"{rel}:{line}"


# (a) file length


def long_files(root: Path, modules: dict[str, Module], limit: int = MAX_FILE_LINES) -> list[str]:
    return [
        f"{_where(root, m)}: {n} lines"
        for m in modules.values()
        if (n := len(m.text.splitlines())) > limit
    ]


# (b) function length


def long_functions(
    root: Path, modules: dict[str, Module], limit: int = MAX_FUNCTION_LINES
) -> list[str]:
    out = []
    for m in modules.values():
        for node in ast.walk(m.tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = (node.end_lineno or node.lineno) - node.lineno + 1
                if n > limit:
                    out.append(f"{_where(root, m, node.lineno)}: {node.name} is {n} lines")
    return out


# imports: where each import statement of a module points


def _is_private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _base_of(mod: Module, level: int, target: str | None) -> str:
    """The absolute module named by a (possibly relative) ``from`` import."""
    if level == 0:
        return target or ""
    parts = mod.name.split(".")
    package = parts if mod.is_package else parts[:-1]
    package = package[: len(package) - (level - 1)]
    return ".".join([*package, target] if target else package)


def _in_packages(name: str, packages: Sequence[str]) -> bool:
    return name.split(".")[0] in packages


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _module_level_imports(body: Sequence[ast.stmt]) -> Iterator[ast.Import | ast.ImportFrom]:
    """The imports run when the module is imported: at top level, in class bodies and in
    ``if``/``try``/``with`` blocks, not in functions nor under ``if TYPE_CHECKING:``."""
    for node in body:
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node
        elif isinstance(node, ast.If):
            if not _is_type_checking(node.test):
                yield from _module_level_imports(node.body)
            yield from _module_level_imports(node.orelse)
        elif isinstance(node, ast.Try):
            for block in (node.body, node.orelse, node.finalbody):
                yield from _module_level_imports(block)
            for handler in node.handlers:
                yield from _module_level_imports(handler.body)
        elif isinstance(node, ast.With | ast.ClassDef):
            yield from _module_level_imports(node.body)


# (c) private names imported across modules


def private_imports(
    root: Path, modules: dict[str, Module], packages: Sequence[str] = PACKAGES
) -> list[str]:
    """``from a.b import _x`` (``_x`` a name of another module, or a private module outside
    its own package) and ``import a.b`` followed by ``a.b._x`` / ``b._x``."""
    out = []
    for m in modules.values():
        own_package = m.name if m.is_package else m.name.rpartition(".")[0]
        aliases: dict[str, str] = {}  # a local name -> the module of ours it is bound to
        for node in ast.walk(m.tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if not _in_packages(a.name, packages):
                        continue
                    if a.asname:
                        aliases[a.asname] = a.name
                    else:
                        head = a.name.split(".")[0]
                        aliases[head] = head
            elif isinstance(node, ast.ImportFrom):
                base = _base_of(m, node.level, node.module)
                if not _in_packages(base, packages):
                    continue
                for a in node.names:
                    full = f"{base}.{a.name}"
                    if full in modules:
                        aliases[a.asname or a.name] = full
                        if _is_private(a.name) and base != own_package:
                            out.append(
                                f"{_where(root, m, node.lineno)}: imports the private module "
                                f"{full} from outside its package"
                            )
                    elif _is_private(a.name) and base != m.name:
                        out.append(
                            f"{_where(root, m, node.lineno)}: imports the private name "
                            f"{a.name} from {base}"
                        )
        for node in ast.walk(m.tree):
            if isinstance(node, ast.Attribute) and _is_private(node.attr):
                dotted = _dotted(node.value)
                if dotted is None:
                    continue
                head, _, rest = dotted.partition(".")
                if head not in aliases:
                    continue
                target = aliases[head] + ("." + rest if rest else "")
                if target in modules and target != m.name:
                    out.append(
                        f"{_where(root, m, node.lineno)}: uses the private name "
                        f"{node.attr} of {target}"
                    )
    return out


def _dotted(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        inner = _dotted(node.value)
        return None if inner is None else f"{inner}.{node.attr}"
    return None


# (d) circular imports


def import_graph(
    modules: dict[str, Module], packages: Sequence[str] = PACKAGES
) -> dict[str, set[str]]:
    """Module -> the modules of ours it imports when it is imported (``from a.b import c``
    is an edge to ``a.b.c`` if that is a module, else to ``a.b``)."""
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for m in modules.values():
        for node in _module_level_imports(m.tree.body):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                base = _base_of(m, node.level, node.module)
                for a in node.names:
                    full = f"{base}.{a.name}"
                    targets.append(full if full in modules else base)
            for t in targets:
                if _in_packages(t, packages) and t in modules and t != m.name:
                    graph[m.name].add(t)
    return graph


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components (iterative), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work: list[tuple[str, Iterator[str]]] = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            v, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[v] = min(low[v], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                out.append(sorted(comp))
    return out


def _cycle_in(graph: dict[str, set[str]], comp: list[str]) -> list[str]:
    """One cycle through the component's first module (a shortest one, by BFS)."""
    members = set(comp)
    start = comp[0]
    parent: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & members):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(parent[path[-1]])
                    return [*reversed(path), start]
                if w not in parent:
                    parent[w] = v
                    nxt.append(w)
        frontier = nxt
    return comp


def import_cycles(modules: dict[str, Module], packages: Sequence[str] = PACKAGES) -> list[str]:
    graph = import_graph(modules, packages)
    return [
        " -> ".join(_cycle_in(graph, comp)) for comp in strongly_connected(graph) if len(comp) > 1
    ]


# the tests


def _fail(what: str, offenders: list[str]) -> str:
    return f"{len(offenders)} {what}:\n  " + "\n  ".join(offenders)


def test_no_file_over_500_lines():
    offenders = long_files(ROOT, load_modules(ROOT, PACKAGES))
    assert not offenders, _fail(f"files over {MAX_FILE_LINES} lines", offenders)


def test_no_function_over_80_lines():
    offenders = long_functions(ROOT, load_modules(ROOT, PACKAGES))
    assert not offenders, _fail(f"functions over {MAX_FUNCTION_LINES} lines", offenders)


def test_no_private_name_imported_across_modules():
    offenders = private_imports(ROOT, load_modules(ROOT, PACKAGES))
    assert not offenders, _fail("private imports across modules", offenders)


def test_no_circular_import():
    cycles = import_cycles(load_modules(ROOT, PACKAGES))
    assert not cycles, _fail("import cycles (one per strongly connected component)", cycles)


def test_the_checkers_flag_bad_code(tmp_path: Path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text('"""A package."""\n')
    long_body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    (pkg / "a.py").write_text(
        textwrap.dedent(
            """\
            from typing import TYPE_CHECKING

            import pkg.b
            from pkg.b import _hidden

            if TYPE_CHECKING:
                from pkg import c


            def fine():
                return pkg.b._other + _hidden


            def too_long():
            """
        )
        + long_body
        + "\n"
    )
    (pkg / "b.py").write_text("from pkg.a import fine\n_hidden = 1\n_other = 2\n")
    (pkg / "c.py").write_text("import pkg.a\n" + "\n" * MAX_FILE_LINES)
    (pkg / "d.py").write_text(
        "def later():\n    from pkg import a\n    return a\n"
    )  # an import in a function: no edge
    modules = load_modules(tmp_path, ["pkg"])

    assert long_files(tmp_path, modules) == [f"pkg/c.py: {MAX_FILE_LINES + 1} lines"]
    (too_long,) = long_functions(tmp_path, modules)
    assert too_long.startswith("pkg/a.py:14: too_long is ")
    privates = private_imports(tmp_path, modules, ["pkg"])
    assert any("private name _hidden from pkg.b" in p for p in privates)
    assert any("private name _other of pkg.b" in p for p in privates)
    assert len(privates) == 2
    # a <-> b is a cycle; c -> a and a -> c (under TYPE_CHECKING only) is not; d imports
    # in a function
    assert import_cycles(modules, ["pkg"]) == ["pkg.a -> pkg.b -> pkg.a"]
    graph = import_graph(modules, ["pkg"])
    assert graph["pkg.d"] == set()
    assert graph["pkg.a"] == {"pkg.b"}
