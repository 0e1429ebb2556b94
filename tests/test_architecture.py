"""The package's shape: no import cycles, a cheap ``import ocl``, the public API."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _modules() -> dict[str, Path]:
    """Every module of the ocl package (backends/ as ocl.backends), by dotted name."""
    out = {}
    for base, prefix in ((ROOT / "ocl", "ocl"), (ROOT / "backends", "ocl.backends")):
        for path in base.rglob("*.py"):
            parts = list(path.relative_to(base).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([prefix, *parts])] = path
    return out


def _type_checking_only(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def _imports(module: str, path: Path, known: set[str]) -> set[str]:
    """The ocl modules ``module`` imports, at module level or inside functions alike;
    imports under ``if TYPE_CHECKING:`` are left out (they never run)."""
    tree = ast.parse(path.read_text())
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and _type_checking_only(node):
            skip |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    out = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1]
                                + ([base] if base else []))
            # "from pkg import sub" imports the submodule pkg.sub when there is one
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base
                     for a in node.names]
        out |= {n for n in names if n in known and n != module}
    return out


def import_graph() -> dict[str, set[str]]:
    mods = _modules()
    return {m: _imports(m, p, set(mods)) for m, p in mods.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state and (found := visit(n)):
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m)):
            return found
    return None


def test_no_import_cycles() -> None:
    graph = import_graph()
    assert len(graph) > 40
    cycle = _cycle(graph)
    assert cycle is None, " -> ".join(cycle or [])


def test_the_cycle_finder_finds_cycles() -> None:
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


ENGINES = ("ocl.backends", "mujoco", "pybullet")


@pytest.mark.parametrize("module", ["ocl.planning.metrics", "ocl.planning.graph",
                                    "ocl.planning.risk"])
def test_the_robust_planning_core_imports_no_engine(module: str) -> None:
    graph = import_graph()
    seen, todo = set(), [module]
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo += graph[m]
    assert not [m for m in seen if m.startswith(("ocl.backends", "ocl.backend"))], seen
    for m in seen:
        tree = ast.parse(_modules()[m].read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                         else [node.module or ""])
                assert not any(n.split(".")[0] in ENGINES[1:] for n in names), (m, names)


def _fresh(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, cwd=ROOT).stdout


def test_import_ocl_is_cheap() -> None:
    heavy = ["numpy", "mujoco", "pybullet", "matplotlib", "yaml", "ocl.planning.planner",
             "ocl.backend", "ocl.scene"]
    out = _fresh(f"import sys, ocl; print([m for m in {heavy!r} if m in sys.modules])")
    assert out.strip() == "[]"


def test_public_api() -> None:
    import ocl

    for name in ocl.__all__:
        assert getattr(ocl, name) is not None, name
    assert ocl.load_scene("default").name == "default"
    from ocl.backend import PhysicsBackend

    assert ocl.PhysicsBackend is PhysicsBackend
    with pytest.raises(AttributeError):
        ocl.no_such_name  # noqa: B018


def test_methods_module_is_numpy_free() -> None:
    out = _fresh("import sys, ocl.methods; print('numpy' in sys.modules)")
    assert out.strip() == "False"


def test_the_readme_table_matches_the_tree() -> None:
    """Every module is in README's "Concepts and where they live" table, and every module
    the table links exists."""
    import re

    readme = (ROOT / "README.md").read_text()
    table = readme[readme.index("## Concepts and where they live"):]
    table = table[:table.index("\n## ", 5)]
    linked = set(re.findall(r"\]\(((?:ocl|backends)/[\w/]*\.py)\)", table))
    assert all((ROOT / p).is_file() for p in linked), sorted(p for p in linked
                                                              if not (ROOT / p).is_file())
    files = {p.relative_to(ROOT).as_posix() for d in ("ocl", "backends")
             for p in (ROOT / d).rglob("*.py") if p.name not in ("__init__.py", "__main__.py")}
    missing = sorted(files - linked)
    assert not missing, missing
