"""The import rules of docs/architecture.md, checked by walking every import of the project's code.

Layers, bottom to top: ``mjs_env`` (protocol, model, simulator, envs) -> ``baselines`` (model-based
policies) -> ``agents`` (RL on SB3/torch) -> ``benchmarks`` (compare, sweep, speed, paper) ->
``mjs_ism`` (the CLI, which only wires). A module may import its own layer and the layers below it.
Imports inside functions count as much as top-level ones: a lazy import is still a dependency.

``python -m`` entry points may call the CLI: a ``__main__`` module, and the imports inside a module's
top-level ``if __name__ == "__main__":`` block (``python -m benchmarks.speed.throughput`` runs
``mjs_ism.commands.throughput.main``), are exempt from the layer rules; nothing imported as a library
runs them.

Command lines are parsed only in ``mjs_ism`` (``mjs_ism/commands/``, docs/architecture.md): the library
modules expose functions and config dataclasses, so no module outside ``mjs_ism`` imports
``argparse`` (outside a ``__main__`` block), and at most :data:`MAX_ADD_ARGUMENT_OUTSIDE_CLI`
``add_argument`` calls live outside it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ("mjs_env", "baselines", "agents", "benchmarks", "mjs_ism")
HEAVY_RL = ("torch", "stable_baselines3", "sb3_contrib")
MAX_ADD_ARGUMENT_OUTSIDE_CLI = 20


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in LAYERS for p in sorted((ROOT / pkg).rglob("*.py"))}


def _is_main_block(node: ast.stmt) -> bool:
    """``if __name__ == "__main__":`` (either order of the comparison)."""
    if not isinstance(node, ast.If) or not isinstance(node.test, ast.Compare) or len(node.test.ops) != 1:
        return False
    sides = [node.test.left, *node.test.comparators]
    names = {s.id for s in sides if isinstance(s, ast.Name)}
    consts = {s.value for s in sides if isinstance(s, ast.Constant)}
    return isinstance(node.test.ops[0], ast.Eq) and names == {"__name__"} and consts == {"__main__"}


def _library_tree(path: Path) -> ast.Module:
    """The module as a library import sees it: without its top-level ``if __name__ == "__main__":``
    blocks."""
    tree = ast.parse(path.read_text(), filename=str(path))
    tree.body = [node for node in tree.body if not _is_main_block(node)]
    return tree


def _imports(name: str, path: Path) -> set[str]:
    """Absolute names of every module ``path`` imports (relative imports resolved), outside its
    ``if __name__ == "__main__":`` blocks."""
    tree = _library_tree(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join([*base, node.module] if node.module else base)
            else:
                mod = node.module or ""
            # ``from pkg import sub`` names the submodule ``pkg.sub``; any other name is the module's own
            subs = {f"{mod}.{alias.name}" for alias in node.names}
            known = subs & set(_ALL_MODULES)
            found.update(known)
            if known != subs:
                found.add(mod)
    return found


MODULES = _modules()
_ALL_MODULES = tuple(MODULES)
GRAPH = {name: {m for m in _imports(name, path) if m in MODULES and m != name} for name, path in MODULES.items()}


def _layer(module: str) -> int:
    return LAYERS.index(module.split(".")[0])


def _is_entry_point(module: str) -> bool:
    return module.split(".")[-1] == "__main__"


def test_the_walk_sees_the_project():
    assert len(MODULES) > 40
    assert "mjs_env.env" in GRAPH and "mjs_env.plant" in GRAPH["mjs_env.env"]


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_down(module):
    if _is_entry_point(module):
        return  # ``python -m pkg`` entry points may call the CLI
    up = sorted(m for m in GRAPH[module] if _layer(m) > _layer(module))
    assert not up, f"{module} imports a higher layer: {up}"


def test_no_library_module_imports_the_cli():
    offenders = sorted(m for m, deps in GRAPH.items()
                       if not m.startswith("mjs_ism") and not _is_entry_point(m)
                       and any(d.startswith("mjs_ism") for d in deps))
    assert offenders == []


def _outside_cli() -> list[str]:
    return sorted(m for m in MODULES if m.split(".")[0] != "mjs_ism")


def test_argparse_only_in_the_cli_package():
    offenders = sorted(m for m in _outside_cli() if not _is_entry_point(m)
                       and "argparse" in _imports(m, MODULES[m]))
    assert offenders == [], f"parse command lines in mjs_ism/commands, not in {offenders}"


def _add_argument_calls(path: Path) -> int:
    return sum(isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
               and node.func.attr == "add_argument" for node in ast.walk(ast.parse(path.read_text())))


def test_few_add_argument_calls_outside_the_cli_package():
    counts = {m: n for m in _outside_cli() if (n := _add_argument_calls(MODULES[m]))}
    assert sum(counts.values()) <= MAX_ADD_ARGUMENT_OUTSIDE_CLI, counts
    assert counts == {}  # today none: keep it so


def test_the_argument_checks_see_a_planted_parser(tmp_path):
    """Anti-test: the two checks above find argparse and add_argument where they are."""
    planted = tmp_path / "planted.py"
    planted.write_text("import argparse\np = argparse.ArgumentParser()\np.add_argument('--x')\n"
                       "if __name__ == '__main__':\n    import mjs_ism\n")
    assert _imports("benchmarks.planted", planted) == {"argparse"}
    assert _add_argument_calls(planted) == 1


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m.split(".")[0] in ("mjs_env", "baselines")))
def test_model_and_baselines_know_no_torch_or_sb3(module):
    heavy = sorted(m for m in _imports(module, MODULES[module]) if m.split(".")[0] in HEAVY_RL)
    assert heavy == [], f"{module} imports {heavy}"


def test_no_import_cycle():
    # Tarjan's strongly connected components; any component of more than one module is a cycle.
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert cycles == []


def test_the_walk_finds_a_planted_cycle(tmp_path):
    """Anti-test: the cycle check fails on a graph that has one."""
    global GRAPH
    saved = GRAPH
    try:
        GRAPH = {**saved, "mjs_env.plant": saved["mjs_env.plant"] | {"mjs_env.env"}}
        with pytest.raises(AssertionError):
            test_no_import_cycle()
    finally:
        GRAPH = saved


MAX_MODULE_LINES = 700


def test_no_module_is_over_the_size_budget():
    """Every module of the project packages fits in ``MAX_MODULE_LINES`` lines (the file's lines)."""
    over = {str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path): n
            for path in MODULES.values() if (n := len(path.read_text().splitlines())) > MAX_MODULE_LINES}
    assert over == {}, "modules over {} lines (split them): {}".format(
        MAX_MODULE_LINES, ", ".join(f"{name} has {n}" for name, n in sorted(over.items())))


def test_the_size_budget_fails_on_a_long_module(tmp_path):
    """Anti-test: a module one line over the budget is reported by name and count."""
    global MODULES
    saved = MODULES
    long = tmp_path / "mjs_env" / "long.py"
    long.parent.mkdir()
    long.write_text("x = 1\n" * (MAX_MODULE_LINES + 1))
    try:
        MODULES = {**saved, "mjs_env.long": long}
        with pytest.raises(AssertionError, match=r"long\.py has 701"):
            test_no_module_is_over_the_size_budget()
    finally:
        MODULES = saved
