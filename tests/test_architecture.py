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

How imports are read: ``from pkg import name`` is an import of the submodule ``pkg.name`` when that is
a module, else of ``pkg`` itself; ``importlib.import_module("pkg.mod")`` with a constant name is an
import of ``pkg.mod``; a computed name is allowed only where :data:`DYNAMIC_IMPORTS` says why.

Private names stay in their module: no module of the project, and no test, imports or reads another
module's ``_name`` (a function, class or constant; private *modules* such as ``mjs_env._checks`` are
package internals whose names are public). A test reaches a module's pieces through its public names
(monkeypatching included), so a private name can be renamed without reading the tests.
"""

from __future__ import annotations

import ast
import functools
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


@functools.cache
def _parse(text: str, filename: str) -> ast.Module:
    """The syntax tree of a file's text (parsed once per text: several checks walk every module)."""
    return ast.parse(text, filename=filename)


def _tree(path: Path) -> ast.Module:
    return _parse(path.read_text(), str(path))


def _library_tree(path: Path) -> ast.Module:
    """The module as a library import sees it: without its top-level ``if __name__ == "__main__":``
    blocks."""
    return ast.Module(body=[node for node in _tree(path).body if not _is_main_block(node)], type_ignores=[])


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
        elif (target := _import_module_target(node, package)) is not None:
            found.add(target)
    return found


def _is_import_module_call(node: ast.AST) -> bool:
    """``importlib.import_module(...)`` or a bare ``import_module(...)``."""
    if not isinstance(node, ast.Call):
        return False
    func = node.func
    return ((isinstance(func, ast.Attribute) and func.attr == "import_module"
             and isinstance(func.value, ast.Name) and func.value.id == "importlib")
            or (isinstance(func, ast.Name) and func.id == "import_module"))


def _import_module_target(node: ast.AST, package: str) -> str | None:
    """The absolute module an ``import_module`` call with a constant name imports (``None`` when the
    call is not one, or its name is computed)."""
    if not _is_import_module_call(node):
        return None
    assert isinstance(node, ast.Call)
    if not node.args or not isinstance(node.args[0], ast.Constant) or not isinstance(node.args[0].value, str):
        return None
    name = node.args[0].value
    if name.startswith("."):
        level = len(name) - len(name.lstrip("."))
        base = package.split(".")
        base = base[: len(base) - (level - 1)]
        name = ".".join([*base, name.lstrip(".")] if name.lstrip(".") else base)
    return name


def _dynamic_imports(path: Path) -> list[int]:
    """Lines of the ``import_module`` calls in ``path`` whose module name is computed."""
    return [node.lineno for node in ast.walk(_library_tree(path))
            if _is_import_module_call(node) and _import_module_target(node, "") is None]


MODULES = _modules()
_ALL_MODULES = tuple(MODULES)


@functools.cache
def _graph() -> dict[str, frozenset[str]]:
    """Every project module and the project modules it imports (parsed once, when a test first asks)."""
    return {name: frozenset(m for m in _imports(name, path) if m in MODULES and m != name)
            for name, path in MODULES.items()}


def _layer(module: str) -> int:
    return LAYERS.index(module.split(".")[0])


def _is_entry_point(module: str) -> bool:
    return module.split(".")[-1] == "__main__"


def test_the_walk_sees_the_project():
    assert len(MODULES) > 40
    assert "mjs_env.env" in _graph() and "mjs_env.plant" in _graph()["mjs_env.env"]


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_down(module):
    if _is_entry_point(module):
        return  # ``python -m pkg`` entry points may call the CLI
    up = sorted(m for m in _graph()[module] if _layer(m) > _layer(module))
    assert not up, f"{module} imports a higher layer: {up}"


def test_no_library_module_imports_the_cli():
    offenders = sorted(m for m, deps in _graph().items()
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
               and node.func.attr == "add_argument" for node in ast.walk(_tree(path)))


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


def _cycles(graph: dict[str, frozenset[str]]) -> list[list[str]]:
    """The import cycles of ``graph``: its strongly connected components of more than one module."""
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
        for w in graph[v]:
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def test_no_import_cycle():
    assert _cycles(_graph()) == []


def test_the_walk_finds_a_planted_cycle():
    """Anti-test: the cycle check fails on a graph that has one."""
    graph = _graph()
    planted = {**graph, "mjs_env.plant": graph["mjs_env.plant"] | {"mjs_env.env"}}
    assert any({"mjs_env.plant", "mjs_env.env"} <= set(c) for c in _cycles(planted))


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


def test_from_package_import_submodule_is_the_submodule(tmp_path):
    """Anti-test: ``from pkg import sub`` (absolute or relative) is an edge to ``pkg.sub``, and
    ``from pkg import name`` of a non-module name is an edge to ``pkg``."""
    planted = tmp_path / "planted.py"
    planted.write_text("from mjs_env import plant\nfrom mjs_env import paper_plant\nfrom . import tables\n")
    assert _imports("mjs_env.planted", planted) == {"mjs_env.plant", "mjs_env", "mjs_env.tables"}
    planted.write_text("from benchmarks.compare import traces, compare\n")
    assert _imports("benchmarks.planted", planted) == {"benchmarks.compare.traces", "benchmarks.compare"}


# Every ``import_module`` call whose module name is computed, and why the name cannot be a constant.
DYNAMIC_IMPORTS = {
    "mjs_env": "PEP 562 lazy names; each module is also imported under TYPE_CHECKING, so the walk sees it",
    "benchmarks.bench.hindsight_cache": "digests the source of the modules in CODE_MODULES (imported anyway)",
    "benchmarks.policies": "a user's 'module:attribute' policy spec",
    "mjs_ism.cli": "the subcommand modules of mjs_ism.commands, named in mjs_ism.cli.COMMANDS",
}


def test_import_module_targets_are_followed(tmp_path):
    """Anti-test: a constant ``import_module`` name is an edge (relative names resolved against the
    package), a computed one is no edge and is reported by line."""
    planted = tmp_path / "planted.py"
    planted.write_text("import importlib\nfrom importlib import import_module\n"
                       "def f(name):\n    importlib.import_module('agents.load')\n"
                       "    import_module('.tasks')\n    return importlib.import_module(name)\n")
    assert _imports("benchmarks.compare.planted", planted) == {
        "importlib", "agents.load", "benchmarks.compare.tasks"}
    assert _dynamic_imports(planted) == [6]
    assert "agents.load" in _graph()["benchmarks.policies"]  # a real one: the walk sees lazy loads


def test_computed_imports_are_the_known_ones():
    dynamic = sorted(m for m, path in MODULES.items() if _dynamic_imports(path))
    assert dynamic == sorted(DYNAMIC_IMPORTS), (
        "a computed importlib.import_module name hides a dependency from these checks: import a "
        "constant name, or add the module to DYNAMIC_IMPORTS with the reason")


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _test_modules() -> dict[str, Path]:
    return {f"tests.{p.stem}": p for p in sorted((ROOT / "tests").glob("*.py"))}


def _private_uses(name: str, path: Path) -> set[str]:
    """``"target"`` for each private name of another project module that ``path`` imports or reads:
    ``from mod import _x``, ``mod._x`` (``mod`` bound by an import), ``getattr``/``setattr``/
    ``delattr``/``hasattr`` or ``monkeypatch.setattr`` of ``(mod, "_x")`` and of ``"mod._x"``."""
    tree = _tree(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    bound: dict[str, str] = {}  # local name -> project module it is bound to
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                mod = ".".join([*base[: len(base) - (node.level - 1)], *([node.module] if node.module else [])])
            else:
                mod = node.module or ""
            if mod.split(".")[0] not in LAYERS or mod == name:
                continue
            for alias in node.names:
                full = f"{mod}.{alias.name}"
                if full in MODULES:
                    bound[alias.asname or alias.name] = full
                elif _is_private(alias.name):
                    found.add(full)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] in LAYERS:
                    bound[alias.asname or alias.name.split(".")[0]] = alias.name if alias.asname else \
                        alias.name.split(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _is_private(node.attr):
            chain, value = [node.attr], node.value
            while isinstance(value, ast.Attribute):
                chain.append(value.attr)
                value = value.value
            if isinstance(value, ast.Name) and value.id in bound:
                found.add(".".join([bound[value.id], *reversed(chain)]))
        elif isinstance(node, ast.Call) and node.args:
            func = node.func
            attr = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else ""
            if attr not in ("getattr", "setattr", "delattr", "hasattr"):
                continue
            first = node.args[0]
            if isinstance(first, ast.Constant) and isinstance(first.value, str):  # monkeypatch.setattr("m._x", v)
                parts = first.value.split(".")
                if parts[0] in LAYERS and any(_is_private(p) for p in parts[1:]):
                    found.add(first.value)
            elif (len(node.args) >= 2 and isinstance(node.args[1], ast.Constant)
                  and isinstance(node.args[1].value, str) and _is_private(node.args[1].value)
                  and isinstance(first, ast.Name) and first.id in bound):
                found.add(f"{bound[first.id]}.{node.args[1].value}")
    # a module's own private names, and those of its private modules' internals, are its own
    return {f for f in found if f.rpartition(".")[0] != name}


def test_no_private_name_is_used_across_modules():
    files = {**MODULES, **_test_modules()}
    uses = sorted(f"{name}: {target}" for name, path in files.items() for target in _private_uses(name, path))
    assert uses == [], f"private names read from another module (make them public or keep them home): {uses}"


def test_the_private_check_sees_planted_uses(tmp_path):
    """Anti-test: each form of reaching into another module's privates is found, and a module's own
    private names and public names are not."""
    planted = tmp_path / "planted.py"
    planted.write_text(
        "import agents.train\nfrom agents import tune as tm\nfrom agents.load import _algo_of, load_policy\n"
        "from mjs_env import _checks\n"
        "def f(monkeypatch):\n    agents.train._build_model\n    monkeypatch.setattr(tm, '_validation_cost', 1)\n"
        "    monkeypatch.setattr('benchmarks.policies._pretrained_dir', 2)\n    getattr(tm, '_x', None)\n"
        "    _checks.as_int\n    tm.tune\n    _own = 1\n    return _own\n")
    assert _private_uses("tests.test_planted", planted) == {
        "agents.load._algo_of", "agents.train._build_model", "agents.tune._validation_cost",
        "benchmarks.policies._pretrained_dir", "agents.tune._x"}
    planted.write_text("from agents.tune import _validation_cost\n")
    assert _private_uses("agents.tune", planted) == set()  # its own name


def test_light_modules_stay_light():
    """The package ``__init__`` files load their names lazily: in a fresh interpreter, the protocol and
    the plant load no env, simulator or SciPy; ``agents.train`` no torch; the baselines' registry no
    cvxpy. And every public name of ``mjs_env`` still resolves."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "import mjs_env.plant, mjs_env.protocol\n"
        "assert not {'mjs_env.env', 'mjs_env.simulator', 'scipy'} & set(sys.modules), sorted(sys.modules)\n"
        "import agents.train\n"
        "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules\n"
        "import baselines.registry\n"
        "assert 'cvxpy' not in sys.modules\n"
        "import mjs_env\n"
        "assert all(getattr(mjs_env, n) is not None for n in mjs_env.__all__)\n"
        "assert 'mjs_env.env' in sys.modules\n"
    )
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]


# Modules that cost a second or more to import: no test module may load them at collection, so that
# `pytest -k ...` or one test file starts in seconds (the tests that need them import them inside).
HEAVY_AT_COLLECTION = ("torch", "stable_baselines3", "sb3_contrib", "cvxpy", "optuna", "scipy.stats",
                       "numba", "ray", "matplotlib.pyplot")


def _heavy_after(args: list[str]) -> list[str]:
    import subprocess
    import sys

    code = ("import sys, pytest\n"
            f"code = pytest.main(['--collect-only', '-q', '-p', 'no:cacheprovider', *{args!r}])\n"
            f"print('HEAVY', sorted(m for m in {HEAVY_AT_COLLECTION!r} if m in sys.modules), code)\n")
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    last = run.stdout.strip().splitlines()[-1]
    assert last.startswith("HEAVY") and last.endswith(" 0"), run.stdout[-2000:] + run.stderr[-2000:]
    return ast.literal_eval(last[len("HEAVY "):-2])


@pytest.mark.slow
def test_collecting_the_tests_imports_no_heavy_module():
    assert _heavy_after(["tests"]) == []


@pytest.mark.slow
def test_the_collection_check_sees_a_planted_heavy_import(tmp_path):
    (tmp_path / "test_planted_heavy.py").write_text("import scipy.stats\n\n\ndef test_x():\n    pass\n")
    assert _heavy_after([str(tmp_path)]) == ["scipy.stats"]
