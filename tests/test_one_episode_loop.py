"""One episode loop: no library module but :mod:`mjs_env.rollout` steps an env in a loop.

Every scoring path runs its episodes with :func:`mjs_env.rollout.run_episodes` (docs/architecture.md),
so they all share one definition of an episode (seeding, ``episode_start``, a finished row's handling,
the cost). An *episode loop* is a ``for`` or ``while`` loop whose body calls ``X.step(a)`` with one
argument on an ``X`` whose source names an env (``env``, ``envs[k]``, ``self.venv``), or calls both
a ``.predict(`` and a ``.step(``. An optimizer's ``opt.step()`` or a plot's ``ax.step(t, y)`` is not one.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ("mjs_env", "baselines", "agents", "benchmarks", "mjs_ism")
THE_LOOP = "mjs_env/rollout.py"
# Loops that step an env but run no episode of a policy, and why.
NOT_EPISODES = {
    "benchmarks/speed/vector_throughput.py": "times the batched env's step on fixed random actions (the "
                                             "figure is the env's own cost, no policy involved)",
}


def _calls(node: ast.AST) -> list[ast.Call]:
    return [c for c in ast.walk(node) if isinstance(c, ast.Call) and isinstance(c.func, ast.Attribute)]


def _is_env_step(call: ast.Call) -> bool:
    assert isinstance(call.func, ast.Attribute)
    return (call.func.attr == "step" and len(call.args) == 1 and not call.keywords
            and "env" in ast.unparse(call.func.value).lower())


def episode_loops(source: str, filename: str = "<planted>") -> list[int]:
    """Line numbers of the episode loops (see the module docstring) in ``source``, outermost only."""
    found: list[int] = []
    inner: set[int] = set()
    for node in ast.walk(ast.parse(source, filename)):
        if not isinstance(node, (ast.For, ast.While, ast.AsyncFor)) or id(node) in inner:
            continue
        calls = _calls(node)
        names = {c.func.attr for c in calls if isinstance(c.func, ast.Attribute)}
        if any(_is_env_step(c) for c in calls) or {"predict", "step"} <= names:
            found.append(node.lineno)
            inner |= {id(n) for n in ast.walk(node) if n is not node}
    return found


def _library_files() -> list[Path]:
    return [p for pkg in LAYERS for p in sorted((ROOT / pkg).rglob("*.py"))]


def test_the_only_episode_loop_is_the_runner() -> None:
    loops = {p.relative_to(ROOT).as_posix(): episode_loops(p.read_text(), str(p)) for p in _library_files()}
    assert loops[THE_LOOP], "the check no longer sees the runner's own loop"
    outside = {path: lines for path, lines in loops.items()
               if lines and path != THE_LOOP and path not in NOT_EPISODES}
    assert not outside, f"episode loops outside {THE_LOOP} (use mjs_env.rollout.run_episodes): {outside}"
    stale = [path for path in NOT_EPISODES if not loops.get(path)]
    assert not stale, f"NOT_EPISODES lists files with no env-stepping loop left: {stale}"


def test_the_check_sees_a_planted_episode_loop() -> None:
    planted = '''
def cost(policy, env, seed):
    obs, _ = env.reset(seed=seed)
    done, total = False, 0.0
    while not done:
        action, _ = policy.predict(obs)
        obs, reward, terminated, truncated, _ = env.step(action)
        total -= reward
        done = terminated or truncated
    return total


def steps(envs, actions):
    for k in range(len(envs)):
        for t in range(10):
            envs[k].step(actions[t])


def scripted(sim, policy, obs):
    for _ in range(5):
        sim.step(policy.predict(obs)[0])
'''
    assert episode_loops(planted) == [5, 14, 20]


def test_the_check_lets_optimizers_and_plots_be() -> None:
    fine = '''
def fit(opt, sched, ax, t, y, batches):
    for batch in batches:
        opt.step()
    sched.step()
    for k in range(3):
        ax.step(t, y, where="post")
    while True:
        break
'''
    assert episode_loops(fine) == []
