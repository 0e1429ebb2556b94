"""The package's shape: no import cycles, a cheap ``import ocl``, the public API."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _modules(root: Path = ROOT, packages: tuple[tuple[str, str], ...] = (
        ("ocl", "ocl"), ("backends", "ocl.backends"))) -> dict[str, Path]:
    """Every module of the package (backends/ as ocl.backends), by dotted name."""
    out = {}
    for folder, prefix in packages:
        for path in (root / folder).rglob("*.py"):
            parts = list(path.relative_to(root / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([prefix, *parts])] = path
    return out


def _imports(module: str, path: Path, known: set[str]) -> set[str]:
    """The modules ``module`` depends on: every import, at module level or inside
    functions, type-only ones (under ``if TYPE_CHECKING:``) included, and every module a
    string constant names (``"ocl.tasks.reach:TASK_TYPE"``, ``"ocl.backend"``): what a
    registry or ``importlib`` loads by name is as much a dependency as an import."""
    tree = ast.parse(path.read_text())
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = set()
    for node in ast.walk(tree):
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
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            text = node.value.split(":")[0].strip()
            if text in known and "." in text:  # a submodule's name, not the word "ocl"
                names = [text]
        out |= {n for n in names if n in known and n != module}
    return out


def _entry_point_edges(pyproject: Path, mods: dict[str, Path],
                       graph: dict[str, set[str]]) -> None:
    """Entry points a package declares are loaded by the module that reads their group
    (the one whose ``ENTRY_POINT_GROUP`` constant names it): an edge from that registry to
    each target module."""
    import tomllib

    groups = tomllib.loads(pyproject.read_text()).get("project", {}).get("entry-points", {})
    readers: dict[str, str] = {}
    for m, path in mods.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Assign) and any(
                    isinstance(t, ast.Name) and t.id == "ENTRY_POINT_GROUP"
                    for t in node.targets) and isinstance(node.value, ast.Constant):
                readers[str(node.value.value)] = m
    for group, entries in groups.items():
        for target in entries.values():
            mod = str(target).split(":")[0]
            if group in readers and mod in mods:
                graph[readers[group]].add(mod)


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    mods = _modules(root)
    graph = {m: _imports(m, p, set(mods)) for m, p in mods.items()}
    _entry_point_edges(root / "pyproject.toml", mods, graph)
    return graph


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


def test_a_loop_through_a_registry_is_a_cycle(tmp_path: Path) -> None:
    """A registry that names its plug-in by string, and a plug-in that imports the registry
    back (only for a type hint), is the loop the graph must see."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "registry.py").write_text('BUILTIN = {"mine": "pkg.plugin:THING"}\n')
    (pkg / "plugin.py").write_text("from typing import TYPE_CHECKING\n"
                                   "if TYPE_CHECKING:\n    from pkg.registry import BUILTIN\n"
                                   "THING = 1\n")
    mods = _modules(tmp_path, (("pkg", "pkg"),))
    graph = {m: _imports(m, p, set(mods)) for m, p in mods.items()}
    assert _cycle(graph) == ["pkg.plugin", "pkg.registry", "pkg.plugin"]
    (pkg / "plugin.py").write_text("THING = 1\n")
    graph = {m: _imports(m, p, set(mods)) for m, p in mods.items()}
    assert _cycle(graph) is None


def test_a_loop_through_an_entry_point_is_a_cycle() -> None:
    graph = import_graph()
    assert "ocl.backends.mujoco" in graph["ocl.engines"]  # the registry loads the adapter
    planted = {m: set(v) for m, v in graph.items()}
    planted["ocl.backends.mujoco"].add("ocl.engines")
    assert _cycle(planted) is not None


LAYERS: tuple[tuple[str, ...], ...] = (
    ("ocl.errors", "ocl.geometry", "ocl.methods", "ocl.mujoco_log", "ocl.physics_cost",
     "ocl.outputs", "ocl.registry", "ocl.video"),
    ("ocl.fields",),
    ("ocl.risk", "ocl.optimizers"),
    ("ocl.params",),
    ("ocl.scene",),
    ("ocl.backend",),
    ("ocl.robots",),
    ("ocl.meshes",),
    ("ocl.backends",),
    ("ocl.engines",),
    ("ocl.tasks",),
    ("ocl.config", "ocl.catalog", "ocl.plugins"),
    ("ocl.planning",),
    ("ocl.execution",),
    ("ocl.conformance", "ocl.mjcf", "ocl.meshes.importer", "ocl.experiment", "ocl.bench",
     "ocl.bench_search", "ocl.viz", "ocl.progress", "ocl.view", "ocl.gym"),
    ("ocl.workbench",),
    ("ocl.cli", "ocl"),
)
"""The layers of ``docs/design.md``, bottom first: a module may import its own layer and
the ones below, never one above."""


def _layer(module: str) -> int:
    best, found = -1, -1
    for i, layer in enumerate(LAYERS):
        for prefix in layer:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best:
                best, found = len(prefix), i
    return found


def test_imports_go_down_the_layers() -> None:
    graph = import_graph()
    unplaced = sorted(m for m in graph if _layer(m) < 0)
    assert not unplaced, unplaced
    up = sorted(f"{m} -> {n}" for m, deps in graph.items() for n in deps
                if _layer(n) > _layer(m))
    assert not up, up


ENGINES = ("ocl.backends", "mujoco", "pybullet")


@pytest.mark.parametrize("module", ["ocl.planning.metrics", "ocl.planning.graph",
                                    "ocl.risk"])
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


def test_every_package_is_installed() -> None:
    """``pip install .`` ships only the packages pyproject.toml names: a new subpackage left
    out of that list imports from a checkout and fails from the wheel."""
    import tomllib

    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    folders = {prefix: ROOT / folder for prefix, folder in
               {"ocl": "ocl", **tool["package-dir"]}.items()}
    found = set()
    for prefix, folder in folders.items():
        for init in folder.rglob("__init__.py"):
            parts = init.parent.relative_to(folder).parts
            found.add(".".join([prefix, *parts]))
    assert found - set(tool["packages"]) == set(), "add these to [tool.setuptools] packages"
