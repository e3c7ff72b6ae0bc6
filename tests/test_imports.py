"""The package's import graph has no cycle and its folders import only downwards (imports
inside functions included); importing it changes no global JAX setting and does not import
matplotlib."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "jaxfatigue"


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path, name: str, modules: set[str]) -> set[str]:
    """Modules of the package that `path` imports, anywhere in its body."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # `from pkg import submodule` imports the submodule; anything else, the module.
            subs = [f"{mod}.{a.name}" for a in node.names]
            targets = [t if t in modules else mod for t in subs]
        for t in targets:
            # The deepest package module named by the import.
            while t and t not in modules:
                t = t.rpartition(".")[0]
            if t and t != name:
                out.add(t)
    return out


def import_graph() -> dict[str, set[str]]:
    files = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    modules = set(files)
    return {name: _imports(path, name, modules) for name, path in files.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state, stack = {}, []

    def visit(n):
        state[n] = "open"
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == "open":
                return [*stack[stack.index(m) :], m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = "done"
        return None

    for n in sorted(graph):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


#: The layers, lowest first (ARCHITECTURE.md): a module may import from its own folder and
#: from lower layers only, so data flows one way, body → task → model → engines → fit and
#: design → figures, report, CLI. Top-level modules are their own "folder".
LAYERS = [
    {"_validation", "_io", "_csv", "_repr"},
    {"_programs"},
    {"_task"},
    {"_body"},
    {"_fatigue"},
    {"_solve"},
    {"_batch", "_fit", "_rest"},
    {"_hierarchical"},
    {"_population"},
    {"_sweep", "_layout"},
    {"_plotting"},
    # the front ends, on the public API: "" is jaxfatigue/__init__.py; the report is built
    # from the public functions, as a user would
    {"", "body", "task", "fatigue", "io", "plotting", "reporting", "_report", "cli", "__main__"},
]


def _folder(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_layers_import_only_downwards():
    level = {folder: i for i, layer in enumerate(LAYERS) for folder in layer}
    graph = import_graph()
    assert {_folder(m) for m in graph} <= set(level), "a new folder needs its layer"
    upward = [
        f"{m} imports {t}"
        for m, targets in graph.items()
        for t in targets
        if _folder(t) != _folder(m) and level[_folder(t)] >= level[_folder(m)]
        and level[_folder(m)] != len(LAYERS) - 1  # the top layer may use the public API
    ]  # fmt: skip
    assert not upward, upward


#: The engines inside `_solve/`, lowest first: what they share, then each engine above the
#: ones it dispatches to (the periodic path hands a 3CC model to the piecewise engine; the
#: ODE engine takes the periodic path's answer where it is exact).
ENGINES = [{"_summary", "_engine"}, {"samples"}, {"piecewise"}, {"periodic"}, {"ode"}]


def _engine(module: str) -> str | None:
    parts = module.split(".")
    return parts[2] if len(parts) > 2 and parts[1] == "_solve" else None


def _imported_names(path: Path, name: str):
    """`(module, name)` for every `from module import name` in `path`, relative ones
    resolved."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            for a in node.names:
                yield mod, a.name


def test_engines_import_only_downwards_and_others_use_their_internal_api():
    level = {e: i for i, layer in enumerate(ENGINES) for e in layer}
    graph = import_graph()
    assert {_engine(m) for m in graph} - {None} <= set(level), "a new engine needs its level"
    upward = [
        f"{m} imports {t}"
        for m, targets in graph.items()
        if _engine(m)
        for t in targets
        if _engine(t) and _engine(t) != _engine(m) and level[_engine(t)] >= level[_engine(m)]
    ]
    assert not upward, upward
    # Outside `_solve/`, the engines are reached through `jaxfatigue._solve` only.
    reaching_in = [
        f"{m} imports {t}"
        for m, targets in graph.items()
        if _folder(m) != "_solve"
        for t in targets
        if _engine(t)
    ]
    assert not reaching_in, reaching_in


def test_no_private_name_crosses_a_folder():
    """What another folder needs has a name without a leading underscore (a private module,
    `_programs` say, may be imported; a private function or class may not)."""
    files = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    crossing = [
        f"{m} imports {mod}.{n}"
        for m, path in files.items()
        for mod, n in _imported_names(path, m)
        if n.startswith("_") and not n.startswith("__") and f"{mod}.{n}" not in files
        and mod.startswith("jaxfatigue") and _folder(mod) != _folder(m)
    ]  # fmt: skip
    assert not crossing, crossing


def test_cycle_detector_finds_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle():
    graph = import_graph()
    assert "jaxfatigue.cli._main" in graph and "jaxfatigue._solve.ode._simulate" in graph
    # The package's __init__ imports every private module, so a private module importing
    # the package itself closes a cycle too.
    cycle = find_cycle(graph)
    assert cycle is None, " -> ".join(cycle)


def test_import_changes_no_jax_config_and_loads_no_matplotlib():
    code = (
        "import sys, jax\n"
        "before = (jax.config.jax_enable_x64, jax.config.jax_compilation_cache_dir)\n"
        "import jaxfatigue, jaxfatigue.cli\n"
        "after = (jax.config.jax_enable_x64, jax.config.jax_compilation_cache_dir)\n"
        "assert before == after, (before, after)\n"
        "assert 'matplotlib' not in sys.modules\n"
        # The sampler and the file formats load when a hierarchical fit needs them.
        "assert not {'numpyro', 'xarray', 'scipy.stats'} & set(sys.modules), sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_every_subpackage_is_installed():
    # A subpackage missing from pyproject's list works from the source tree and is absent
    # from an installed copy (what CI and users get).
    import tomllib

    root = PACKAGE.parent
    listed = set(
        tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    found = {
        ".".join(p.parent.relative_to(root).parts)
        for p in PACKAGE.rglob("__init__.py")
        if "__pycache__" not in p.parts
    }
    assert found == listed, f"in the source tree but not in pyproject: {found - listed}"


@pytest.mark.parametrize("argv", [["--help"], ["report", "--help"], ["sweep", "-h"]])
def test_help_does_not_import_jax(argv):
    code = (
        "import sys, jaxfatigue_launcher\n"
        "try:\n"
        f"    jaxfatigue_launcher.main({argv!r})\n"
        "except SystemExit as e:\n"
        "    assert e.code == 0, e.code\n"
        "print('jax' in sys.modules, 'jaxfatigue' in sys.modules)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "usage: jaxfatigue" in run.stdout
    assert run.stdout.strip().splitlines()[-1] == "False False"
