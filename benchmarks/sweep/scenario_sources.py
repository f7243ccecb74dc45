"""Where a sweep's evaluation scenarios come from: scenario files and an MJS-Bench suite.

Named scenarios (``evaluate.scenarios``) are :data:`benchmarks.scenarios.SCENARIOS` entries, checked in
:mod:`benchmarks.sweep.config`. This module reads the two other sources:

* ``evaluate.scenario_files``: scenario YAML files (:func:`load_scenario_files`), each carried as a
  :class:`~mjs_env.scenario.Scenario` value in the task specs;
* ``evaluate.suite``: a version of :data:`benchmarks.bench.suite.SUITES` (:func:`parse_suite`). The
  evaluation scenarios are then the suite's tasks, by task name (``evaluate.scenarios``, if given,
  picks some of them), on the suite's test seeds unless ``evaluate.seeds`` says otherwise. A task
  whose plant is drawn per episode seed (``plant-family``) is evaluated seed by seed with that seed's
  scenario (:meth:`benchmarks.bench.suite.BenchTask.scenario_for`) and summarized as one scenario named
  by the task. The policies a task leaves out of its default run (``default_skip``) are left out
  with their reason unless ``evaluate.run_skipped`` names them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from benchmarks.sweep.fields import read_label, read_str_list
from mjs_env.scenario import Scenario

if TYPE_CHECKING:  # benchmarks.bench loads compare and the policies: imported where used
    from benchmarks.bench.suite import BenchTask, Suite

__all__ = ["VALIDATION", "SuiteEvaluation", "load_scenario_files", "parse_suite"]

VALIDATION = "validation"  # results-scenario name of the references' runs on the validation seeds


@dataclass(frozen=True)
class SuiteEvaluation:
    """The MJS-Bench suite a sweep evaluates on (``evaluate.suite``).

    Attributes
    ----------
    version : str
        The suite version, a key of :data:`benchmarks.bench.suite.SUITES`.
    tasks : tuple of str
        The evaluated tasks, by name, in the order of the tables (all of the suite's by default).
    skipped : tuple of (str, str, str)
        ``(task, baseline label, reason)``: the baselines left out of a task, as its default run
        leaves them out (``BenchTask.default_skip``), unless ``evaluate.run_skipped`` names them.
    """

    version: str
    tasks: tuple[str, ...]
    skipped: tuple[tuple[str, str, str], ...] = ()

    def suite(self) -> Suite:
        """The :class:`benchmarks.bench.suite.Suite` of this version, restricted to :attr:`tasks`."""
        from benchmarks.bench.suite import Suite, get_suite

        full = get_suite(self.version)
        return Suite(full.name, full.version, tuple(full.task(n) for n in self.tasks), full.seeds)

    @property
    def title(self) -> str:
        """``MJS-Bench v1`` (the suite's name and version)."""
        from benchmarks.bench.suite import get_suite

        return f"{get_suite(self.version).name} v{self.version}"

    def task(self, name: str) -> BenchTask:
        """The :class:`benchmarks.bench.suite.BenchTask` called ``name``."""
        from benchmarks.bench.suite import get_suite

        return get_suite(self.version).task(name)

    def skip_reason(self, label: str, task: str) -> str | None:
        """Why baseline ``label`` is left out of ``task`` (None: it runs there)."""
        return next((why for t, lab, why in self.skipped if t == task and lab == label), None)

    def scenario_value(self, name: str, seed: int | None = None) -> Scenario | None:
        """The scenario a task's evaluation carries as a value: None where it is the built-in scenario
        of that name (its tasks then name it, as ``evaluate.scenarios`` does); for a plant per seed,
        the scenario of episode ``seed``."""
        from benchmarks.scenarios import SCENARIOS

        task = self.task(name)
        if task.per_seed:
            if seed is None:
                raise ValueError(f"suite task {name!r} draws its plant per seed: expected a seed, got None")
            return task.scenario_for(seed)
        if SCENARIOS.get(name) == task.scenario:
            return None
        return task.scenario

    def to_dict(self) -> dict[str, Any]:
        """The suite's part of ``report.json``."""
        from benchmarks.bench.suite import get_suite

        full = get_suite(self.version)
        skipped: dict[str, dict[str, str]] = {}
        for t, lab, why in self.skipped:
            skipped.setdefault(t, {})[lab] = why
        return {"name": full.name, "version": self.version, "tasks": list(self.tasks),
                "all_tasks": [t.name for t in full.tasks], "suite_seeds": list(full.seeds),
                "per_seed_tasks": [n for n in self.tasks if full.task(n).per_seed], "skipped": skipped}


def parse_suite(ev: Mapping[str, Any], baseline_labels: list[str]) -> SuiteEvaluation | None:
    """The ``evaluate.suite`` entry of the ``evaluate`` mapping ``ev`` (None where it is absent).

    Raises
    ------
    ValueError
        An unknown version (the message lists the versions), ``evaluate.scenarios`` naming something
        that is not a task of the suite, ``evaluate.scenario_files`` beside a suite, or
        ``evaluate.run_skipped`` naming a policy that is not an evaluated baseline (or given
        without a suite).
    TypeError
        A version that is neither a string nor an int.
    """
    from benchmarks.bench.suite import SUITES

    raw = ev.get("suite")
    if raw is None:
        if ev.get("run_skipped"):
            raise ValueError("evaluate.run_skipped: only meaningful with evaluate.suite (the baselines a "
                             "suite task leaves out by default)")
        return None
    if isinstance(raw, bool) or not isinstance(raw, (str, int)):
        raise TypeError(f"evaluate.suite: expected a suite version as a string (e.g. \"1\"), got {raw!r}")
    version = str(raw).strip()
    if version not in SUITES:
        raise ValueError(f"evaluate.suite: unknown suite version {raw!r}; expected one of "
                         f"{sorted(SUITES, key=int)} (benchmarks.bench.suite.SUITES)")
    suite = SUITES[version]
    if ev.get("scenario_files"):
        raise ValueError("evaluate.scenario_files: not with evaluate.suite: the suite's tasks are the "
                         "evaluation scenarios; drop one of the two keys")
    all_names = [t.name for t in suite.tasks]
    names = read_str_list(ev.get("scenarios", all_names), "evaluate.scenarios")
    for i, name in enumerate(names):
        if name not in all_names:
            raise ValueError(f"evaluate.scenarios[{i}]: {name!r} is not a task of {suite.name} v{version} "
                             f"(with evaluate.suite, evaluate.scenarios picks tasks); expected some of "
                             f"{all_names}")
    if not names:
        raise ValueError(f"evaluate.scenarios: expected at least one task of {suite.name} v{version}, "
                         "got []")
    run_skipped = read_str_list(ev.get("run_skipped", []), "evaluate.run_skipped")
    for i, label in enumerate(run_skipped):
        if label not in baseline_labels:
            raise ValueError(f"evaluate.run_skipped[{i}]: {label!r} is not an evaluated baseline; "
                             f"expected one of {baseline_labels}")
    skipped = tuple((t.name, label, why) for t in (suite.task(n) for n in names)
                    for label, why in t.default_skip if label in baseline_labels and label not in run_skipped)
    return SuiteEvaluation(version, tuple(names), skipped)


def load_scenario_files(value: Any, base: Path | None, taken: list[str]) -> list[tuple[str, str, Scenario]]:
    """``(name, absolute path, Scenario)`` of every ``evaluate.scenario_files`` entry.

    Paths are relative to ``base`` (the config's folder; None: the working directory); a name in
    ``taken`` (the named scenarios, an earlier file) or :data:`VALIDATION` is refused, and ``taken``
    grows by each file's name.
    """
    where = "evaluate.scenario_files"
    paths = read_str_list(value, where)
    if not paths:
        return []
    resolved: list[Path] = []
    for i, text in enumerate(paths):
        p = Path(text).expanduser()
        if not p.is_absolute():
            p = (base if base is not None else Path.cwd()) / p
        p = p.resolve()
        if not p.is_file():
            raise FileNotFoundError(
                f"{where}[{i}]: no file {str(p)!r} (paths are relative to the config file)"
            )
        resolved.append(p)
    from benchmarks.scenarios import load_scenario_file

    out: list[tuple[str, str, Scenario]] = []
    for i, p in enumerate(resolved):
        try:
            scenario = load_scenario_file(str(p))
        except (ValueError, TypeError) as exc:
            kind = TypeError if isinstance(exc, TypeError) else ValueError
            raise kind(f"{where}[{i}] ({p}): {exc}") from exc
        name = read_label(scenario.name, f"{where}[{i}]: scenario name")
        if name == VALIDATION or name in taken:
            raise ValueError(
                f"{where}[{i}]: scenario name {name!r} ({p}) is already taken (by a named scenario, "
                f"an earlier file, or the reserved {VALIDATION!r}); rename it in the file"
            )
        taken.append(name)
        out.append((name, str(p), scenario))
    return out
