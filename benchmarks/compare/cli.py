"""The ``compare`` subcommand's library side: its request, the checks made before any work, and the run.

``mjs-ism compare`` (and ``python -m benchmarks.compare``) parse the arguments in
:mod:`mjs_ism.commands.compare` and call :func:`run` with a :class:`CompareRequest`; :func:`exit_code`
says whether the run failed (a policy that could not be loaded or
whose ``predict`` raised: exit 1, after the table of the others and the files are written).

Checked before any episode runs (exit 2 at once): the seeds (none negative; agents and
``module:callable`` policies are never scored on training seeds without ``--allow-training-seeds``;
validation seeds get a warning), ``--out`` (exists without ``--force``, or cannot be created) and
``--json`` (exists without ``--force``), the policies, the scenarios and their env keywords (each
env is made once). An episode shorter than the transient gets a warning: every after-transient
metric is then nan.
"""

from __future__ import annotations

import dataclasses
import inspect
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from benchmarks.compare.gap import gap_policies
from benchmarks.compare.report import (
    console_table,
    console_width,
    metadata,
    output_files,
    remove_previous_outputs,
    wrap,
    write_outputs,
    write_results_json,
)
from benchmarks.compare.runner import compare
from benchmarks.compare.tasks import policy_config
from benchmarks.metrics import MetricOptions
from benchmarks.output_lock import LOCK_NAME, OutputLock
from benchmarks.policies import (
    PRETRAINED_DEFAULT,
    PolicySpec,
    cwd_on_path,
    known_baselines,
    parse_policy_spec,
    pretrained_available,
    scored_model_note,
    shipped_agents,
    shipped_task,
)
from benchmarks.scenarios import Scenario, load_scenario_file, resolve_scenarios
from benchmarks.yardsticks import yardstick_for
from mjs_env._checks import as_bool
from mjs_env.env import MJSISMEnv
from mjs_env.jsonio import STDOUT, check_json_target
from mjs_env.outputs import OutputWriteError
from mjs_env.protocol import MAX_EPISODE_STEPS, SEED_RANGES, TEST_SEED0, seed_range_of

__all__ = ["DEFAULT_BASELINES", "HIDDEN_MODE_BASELINES", "CompareRequest", "check_seeds", "exit_code", "run"]

DEFAULT_BASELINES = ("ism", "ism-printed", "ism-lq", "jump-lq", "jump-lqg", "lqr-per-mode")
# Added to the default run when a scenario hides the mode: the experts above need it, these estimate it
# causally from the observation (baselines.mode_estimation), so hidden-mode agents have a yardstick.
HIDDEN_MODE_BASELINES = ("ism-hidden", "ism-lq-hidden", "jump-lq-hidden")
# Policies that may have been trained (on the training seeds): scored there only on request.
_TRAINABLE_KINDS = ("agent", "callable")


@dataclass
class CompareRequest:
    """One ``mjs-ism compare`` run: the fields are its flags (``mjs-ism compare --help``), same defaults."""

    policies: Sequence[str] = ()
    reference: str | None = None
    also_vs: list[str] | None = None
    gap: bool = False
    scenario: list[str] | None = None
    scenario_file: list[str] | None = None
    env_kwargs: list[str] | None = None
    seeds: int = 20
    seed0: int = TEST_SEED0
    allow_training_seeds: bool = False
    max_steps: int | None = None
    transient: float = 2.0
    jump_window: float | None = None
    band: float = 0.05
    hold: float = 0.2
    workers: int = 2
    env: str = "single"
    batch_size: int = 10
    out: str | None = None
    plot_seed: int | None = None
    no_plots: bool = False
    no_progress: bool = False
    no_normalization_check: bool = False
    """Agents whose VecNormalize statistics are missing are scored on raw observations, not refused."""
    force: bool = False
    json: str | None = None
    """``--json``, checked here too (an existing file must not cost a whole run)."""
    argv: Sequence[str] | None = field(default=None, compare=False)
    """The command line as typed, for the run's metadata."""


def default_reference(reference: str | None, scenarios: Sequence[Scenario]) -> str:
    """``reference`` as given, or the default: ``ism``, except where every scenario hides the mode
    (``ism`` needs it): there the scenarios' causal yardstick (``jump-lqg-hidden``)."""
    if reference is not None:
        return reference
    configs = [s.policy_config() for s in scenarios]
    if configs and not any(c.observe_mode for c in configs):
        return yardstick_for(configs[0])
    return "ism"


def resolve_policies(names: Sequence[str], reference: str, scenarios: Sequence[Scenario] = ()
                      ) -> tuple[list[PolicySpec], str, list[str]]:
    notes: list[str] = []
    if names:
        specs = [parse_policy_spec(n) for n in names]
    else:
        baselines = known_baselines()  # the default run needs them; a clear error if they are missing
        default = list(DEFAULT_BASELINES)
        if any(not s.policy_config().observe_mode for s in scenarios):
            default += HIDDEN_MODE_BASELINES
        specs = [parse_policy_spec(n) for n in default if n in baselines]
        missing = [n for n in default if n not in baselines]
        if missing:
            notes.append(f"note: baselines {missing} are not in baselines.registry; skipped")
        ok, why = pretrained_available(PRETRAINED_DEFAULT)
        if ok:
            specs.append(parse_policy_spec(PRETRAINED_DEFAULT))
        else:
            notes.append(f"note: {PRETRAINED_DEFAULT} skipped: {why}")
        # The other shipped agents (bc-pretrained, ...) too: the default run shows all we ship.
        # An agent made for one scenario (its card's task) joins where that scenario is compared.
        chosen = {s.name for s in scenarios}
        for name in shipped_agents():
            if name == PRETRAINED_DEFAULT or not pretrained_available(name)[0]:
                continue
            task = shipped_task(name)
            if task is None or task in chosen:
                specs.append(parse_policy_spec(name))
            else:
                notes.append(f"note: {name} (an agent for scenario {task!r}) is in the default set only "
                             f"with --scenario {task}; name it to score it here")
    labels = [s.label for s in specs]
    ref_label = reference
    if reference not in labels:
        try:
            ref = parse_policy_spec(reference)
        except (ValueError, TypeError, FileNotFoundError) as exc:
            raise ValueError(f"--reference {reference!r}: {exc}") from exc
        if ref.label in labels:
            ref_label = ref.label
        else:
            specs.insert(0, ref)
            ref_label = ref.label
    # Which model of a run folder is scored (best_model.zip when there is one), in the output and its JSON.
    notes += [n for n in map(scored_model_note, specs) if n is not None]
    return specs, ref_label, notes


def _check_can_create(path: Path, name: str) -> None:
    """A file can be written at ``path`` (or into the folder ``path``): the folder that holds it, or
    its nearest existing ancestor, is a folder we may write into."""
    p = path.resolve()
    if p.is_file():
        p = p.parent
    while not p.exists():
        p = p.parent
    if not p.is_dir():
        raise ValueError(f"{name}: cannot create {path}: {p} is a file, not a folder")
    if not os.access(p, os.W_OK | os.X_OK):
        raise ValueError(f"{name}: cannot create {path}: no write permission in {p}")


def _out_dir(out: str | None, force: bool) -> Path:
    if out is None:
        stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
        out = str(Path("runs") / f"compare-{stamp}")
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise FileExistsError(f"--out: {path} exists and is not a folder")
    if path.exists() and not force:
        raise FileExistsError(f"--out: {path} exists; pass --force to write into it")
    _check_can_create(path, "--out")
    return path


def _check_json(json_path: str | None, force: bool) -> None:
    if not json_path or json_path == STDOUT:  # "-": standard output (mjs_ism.cli)
        return
    check_json_target(json_path, force)
    _check_can_create(Path(json_path), "--json")


def check_seeds(first: int, count: int, specs: Sequence[PolicySpec], allow_training: bool = False
                ) -> list[str]:
    """Check the evaluation seeds ``first .. first + count - 1``; return warnings to print.

    Raises
    ------
    ValueError
        A negative seed; or seeds in the training range with an agent or a ``module:callable``
        policy among ``specs`` (it may have trained on them) and ``allow_training`` false.
    """
    if first < 0:
        raise ValueError(f"--seed0: expected an int >= 0 (episode seeds are >= 0), got {first}")
    if count < 1:
        raise ValueError(f"--seeds: expected an int >= 1, got {count}")
    block = range(first, first + count)
    ranges = {name for name, r in SEED_RANGES.items() if block.start < r.stop and r.start < block.stop}
    where = f"seeds {block.start}..{block.stop - 1}"
    warnings = []
    trainable = [s.label for s in specs if s.kind in _TRAINABLE_KINDS]
    if "training" in ranges and trainable:
        train = SEED_RANGES["training"]
        if not allow_training:
            raise ValueError(
                f"--seed0: {where} reach into the training range [{train.start}, {train.stop}), where "
                f"{trainable} may have been trained: their scores would not be held-out. Use the test "
                f"seeds (--seed0 {TEST_SEED0}, the default), or pass --allow-training-seeds to score "
                "them there anyway")
        warnings.append(f"warning: {where} reach into the training range: {trainable} are scored on "
                        "seeds they may have trained on (--allow-training-seeds)")
    if "validation" in ranges:
        val = SEED_RANGES["validation"]
        warnings.append(f"warning: {where} reach into the validation range [{val.start}, {val.stop}), "
                        "where agents and designs are selected (best checkpoints, tuning): scores there "
                        f"are optimistic; held-out scores use the test range from {TEST_SEED0}")
    if seed_range_of(block.stop - 1) is None and block.stop - 1 >= SEED_RANGES["validation"].stop:
        warnings.append(f"note: {where} reach beyond the three protocol ranges (free seeds)")
    return warnings


def _metric_options(args: CompareRequest) -> MetricOptions:
    kwargs: dict[str, Any] = {"transient": args.transient, "band": args.band, "hold": args.hold}
    if args.jump_window is not None:
        if "jump_window" not in {f.name for f in dataclasses.fields(MetricOptions)}:
            raise ValueError("--jump-window: this install's benchmarks.metrics has no jump window")
        kwargs["jump_window"] = args.jump_window
    return MetricOptions(**kwargs)


def _parse_env_kwargs(items: list[str] | None) -> dict[str, Any]:
    if not items:
        return {}
    # One parser for train and compare: the same KEY=VALUE syntax (agents.hyperparameters needs no torch).
    from agents.hyperparameters import parse_env_kwargs

    kwargs = parse_env_kwargs(items)
    if "max_episode_steps" in kwargs:
        raise ValueError("--env-kwargs max_episode_steps: give the episode length with --max-steps")
    # Bool keywords strictly, whatever the env does with a string: observe_mode=no parses to the
    # string 'no', and bool('no') is True.
    params = inspect.signature(MJSISMEnv.__init__).parameters
    for key, value in kwargs.items():
        if key in params and isinstance(params[key].default, bool):
            as_bool(f"--env-kwargs {key}", value)
    return kwargs


def _with_env_kwargs(scenario: Scenario, extra: dict[str, Any]) -> Scenario:
    if not extra:
        return scenario
    clash = {k: scenario.env_kwargs[k] for k in extra if k in scenario.env_kwargs
             and scenario.env_kwargs[k] != extra[k]}
    if clash:
        raise ValueError(f"--env-kwargs {sorted(clash)}: scenario {scenario.name!r} sets them itself "
                         f"({clash}); drop them or pick another scenario")
    return dataclasses.replace(scenario, env_kwargs={**scenario.env_kwargs, **extra})


def _scenarios(args: CompareRequest, env_kwargs: dict[str, Any]) -> list[Scenario]:
    files = args.scenario_file or []
    scenarios = resolve_scenarios(args.scenario) if (args.scenario or not files) else []
    for f in files:
        if not Path(f).is_file():
            raise FileNotFoundError(f"--scenario-file: no such file {f!r}")
        scenarios.append(load_scenario_file(f))
    names = [s.name for s in scenarios]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"--scenario/--scenario-file: scenario names {dup} are given twice; the tables "
                         "and files are keyed by name")
    return [_with_env_kwargs(s, env_kwargs) for s in scenarios]


def run(args: CompareRequest) -> dict[str, Any]:
    """Run the comparison ``args`` describes; print the table; write the output folder."""
    t_start = time.perf_counter()
    force = bool(args.force)
    if args.seeds < 1:
        raise ValueError(f"--seeds: expected an int >= 1, got {args.seeds}")
    if args.seed0 < 0:
        raise ValueError(f"--seed0: expected an int >= 0 (episode seeds are >= 0), got {args.seed0}")
    if args.max_steps is not None and args.max_steps < 1:
        raise ValueError(f"--max-steps: expected an int >= 1, got {args.max_steps}")
    # The outputs first: an unwritable --out or an existing --json must not cost a whole run.
    out = _out_dir(args.out, force)
    _check_json(args.json, force)
    # Held for the whole run: two runs into one --out (both with --force) would each delete the other's
    # files. A folder this run created and wrote nothing into is removed again.
    created = not out.exists()
    lock = OutputLock(out)
    try:
        return _run_into(args, out, force, t_start)
    finally:
        lock.release()
        if created and [p.name for p in out.iterdir()] == [LOCK_NAME]:
            (out / LOCK_NAME).unlink()
            out.rmdir()


def _run_into(args: CompareRequest, out: Path, force: bool, t_start: float) -> dict[str, Any]:
    """The comparison itself, into the locked folder ``out`` (:func:`run`)."""
    options = _metric_options(args)
    scenarios = _scenarios(args, _parse_env_kwargs(args.env_kwargs))
    cwd_on_path()  # module:callable from the current folder, as python -m would import it
    specs, ref_label, notes = resolve_policies(args.policies, default_reference(args.reference, scenarios),
                                                scenarios)
    if args.no_normalization_check:
        specs = [dataclasses.replace(s, check_normalization=False) if s.kind == "agent" else s for s in specs]
        notes.append("note: --no-normalization-check: an agent whose VecNormalize statistics are missing is "
                     "scored on raw observations (a warning names it), not refused")
    labels = [p.label for p in specs]
    others = args.also_vs if args.also_vs is not None else [n for n in ("jump-lq", "jump-lqg") if n in labels]
    for other in others:
        if other not in labels:
            raise ValueError(f"--also-vs {other!r}: expected one of the compared policies {labels}")
    if args.gap:  # added here, so a clash fails before anything runs and is counted
        specs = gap_policies(specs, scenarios)[0]
    warnings = check_seeds(args.seed0, args.seeds, specs, args.allow_training_seeds)
    seeds = list(range(args.seed0, args.seed0 + args.seeds))
    plot_seed = seeds[0] if args.plot_seed is None else args.plot_seed
    if plot_seed not in seeds:
        raise ValueError(f"--plot-seed: expected one of the evaluation seeds {seeds[0]}..{seeds[-1]}, "
                         f"got {plot_seed}")
    steps = args.max_steps if args.max_steps is not None else MAX_EPISODE_STEPS
    for sc in scenarios:  # makes each scenario's env once: bad keywords fail here, not in a worker
        dt = float(policy_config(sc).dt)
        if steps * dt < options.transient:
            warnings.append(
                f"warning: scenario {sc.name!r}: episodes of {steps} steps ({steps * dt:g} s) end before "
                f"the transient T_tr = {options.transient:g} s: every after-transient metric (cost_steady, "
                "mean/max |e| after T_tr, recovery, h RMS after T_tr) is nan; lower --transient or raise "
                "--max-steps")
    width = console_width()  # the terminal's (or $COLUMNS); None into a file or a pipe
    for w in warnings:
        print("\n".join(wrap(w, console_width(sys.stderr))), file=sys.stderr)
    for note in notes:
        print("\n".join(wrap(note, width)))
    print("\n".join(wrap(f"comparing {len(specs)} policies x {len(scenarios)} scenarios x {len(seeds)} "
                         f"seeds ({seeds[0]}..{seeds[-1]}), reference {ref_label!r}, {args.workers} workers",
                         width)))
    comp = compare(specs, scenarios, seeds, ref_label, options, args.max_steps, args.workers,
                   args.batch_size, keep_traces=() if args.no_plots else (plot_seed,),
                   progress=not args.no_progress, env=args.env, also_vs=others,
                   gap=bool(args.gap))
    comp.notes.extend([*warnings, *notes])
    meta = metadata(comp, argv=args.argv)
    print(console_table(comp, width))
    try:
        if out.is_dir():  # --force into an older output folder: no stale figure of the last run stays
            remove_previous_outputs(out)
        files = write_outputs(comp, out, meta, plots=not args.no_plots, plot_seed=plot_seed)
        total = time.perf_counter() - t_start
        meta["elapsed_total_s"] = total
        n_ep = len(comp.episode_records)
        print("\n".join(wrap(f"elapsed: {comp.elapsed_s:.1f} s for {n_ep} episodes ({total:.1f} s in all, "
                             f"files included); results in {out}/", width)))
        write_results_json(out / "results.json", comp, meta)
    except OutputWriteError as exc:  # a full disk: the results still go to --json (mjs_ism.cli)
        exc.result = {"results": comp.results, "meta": meta,
                      "files": [str(f) for f in output_files(out, [s.name for s in comp.scenarios])
                                if f.is_file()]}
        if comp.gap_split is not None:
            exc.result["gap_split"] = comp.gaps
        raise
    for rec in comp.failed:
        print(f"error: policy {rec.policy!r} in scenario {rec.scenario!r} failed: {rec.reason}",
              file=sys.stderr)
    out_json: dict[str, Any] = {"results": comp.results, "meta": meta, "files": [str(f) for f in files]}
    if comp.gap_split is not None:
        out_json["gap_split"] = comp.gaps
    return out_json


def exit_code(result: dict[str, Any]) -> int:
    """1 if some policy could not be built or loaded, or its ``predict`` raised; else 0."""
    return 1 if any(r.get("status") == "error" for r in result.get("results", [])) else 0
