"""``mjs-ism train`` (also ``python -m agents.train``): its arguments; the run is
:func:`agents.train.train` with a :class:`agents.train.TrainConfig`."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from agents import train as library
from agents.hyperparameters import parse_env_kwargs
from agents.train import TrainConfig, exit_code
from mjs_ism.commands._common import json_tool
from mjs_ism.config_flags import add_config_arguments, config_values

__all__ = ["add_arguments", "add_scenario_flags", "exit_code", "main", "run"]


def add_scenario_flags(parser: argparse.ArgumentParser) -> None:
    """``--scenario NAME`` or ``--scenario-file PATH``: the command turns either into the config's
    ``env_kwargs``, ``scenario`` record and ``residual_plant``."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--scenario", default=None, metavar="NAME",
                       help="train (and validate) on this scenario's env, its own or perturbed plant "
                       "included (mjs-ism compare --help lists them); --env-kwargs go on top")
    where.add_argument("--scenario-file", default=None, metavar="PATH",
                       help="the same for a scenario YAML file (docs/scenarios.md)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of the ``train`` subcommand (``--json`` and ``--force`` are added by the CLI): one per
    field of :class:`agents.train.TrainConfig` that has a help text (:mod:`mjs_ism.config_flags`)."""
    add_config_arguments(parser, TrainConfig, own={"scenario": add_scenario_flags})


def _log_std_arg(text: str) -> float | None:
    if text == "auto":
        return None
    if text == "keep":
        return float("nan")
    try:
        return float(text)
    except ValueError as exc:
        raise ValueError(f"bc_log_std: expected 'auto', 'keep' or a float, got {text!r}") from exc


def _scenario_env(args: argparse.Namespace) -> tuple[dict[str, Any] | None, dict[str, Any] | None, Any]:
    """``--env-kwargs`` on top of the ``--scenario``/``--scenario-file`` env's keywords, the record
    of the scenario (name, file, plant keys, its content and content key) and, where the scenario
    perturbs its env's plant, its nominal plant (a ``--residual`` expert is designed for it); or the
    ``--env-kwargs`` alone and None."""
    env_kwargs = parse_env_kwargs(args.env_kwargs)
    name, path = getattr(args, "scenario", None), getattr(args, "scenario_file", None)
    if name is None and path is None:
        return env_kwargs, None, None
    from benchmarks.policies import dynamics_key
    from benchmarks.scenarios import get_scenario, load_scenario_file

    sc = get_scenario(name) if name is not None else load_scenario_file(str(path))
    record = {"name": sc.name, "file": None if path is None else str(path), "plant_key": sc.plant_key(),
              "dynamics_key": dynamics_key(sc.policy_config().plant), "content_key": sc.content_key(),
              "value": sc.to_dict()}
    nominal = sc.nominal() if sc.perturbation > 0 else None
    return {**sc.env_keywords(), **(env_kwargs or {})}, record, nominal


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Entry point of ``mjs-ism train``: the flags named like a field go as they are; these convert.
    ``TrainConfig`` and ``train`` are looked up when the command runs (tests replace the config)."""
    env_kwargs, scenario, nominal = _scenario_env(args)
    given = config_values(library.TrainConfig, args)
    return library.train(library.TrainConfig(**{
        **given, "env_kwargs": env_kwargs, "scenario": scenario,
        "residual_plant": nominal if given["residual"] is not None else None,
        "eval_env_kwargs": (None if given["eval_env_kwargs"] is None
                            else parse_env_kwargs(given["eval_env_kwargs"])),
        "params": parse_env_kwargs(given["params"]) if given["params"] else None,
        "bc_log_std": _log_std_arg(given["bc_log_std"]), "force": bool(getattr(args, "force", False)),
        "command": " ".join(getattr(args, "argv", None) or sys.argv),
    }))


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m agents.train``: the same arguments as ``mjs-ism train``."""
    return json_tool("python -m agents.train", (library.__doc__ or "").splitlines()[0], add_arguments, run,
                     argv, json_help="also write the result to PATH", force_help="replace existing outputs",
                     exit_code=exit_code)
