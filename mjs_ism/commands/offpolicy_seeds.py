"""``python -m benchmarks.offpolicy_seeds``: its arguments; the run is
:func:`benchmarks.offpolicy_seeds.seed_study`."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from agents.hyperparameters import ALGOS
from benchmarks import offpolicy_seeds
from mjs_ism.commands._common import add_output_flags, config_from, run_tool, tool_parser, write_json_result

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--algo", required=True, choices=ALGOS)
    parser.add_argument("--hyperparams", required=True, metavar="PATH", help="rl-zoo3 YAML file")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1000, 2000, 3000, 4000],
                        help="training seeds, one run each (default 0 1000 2000 3000 4000: their n_envs "
                        "training envs, seeded seed + i, share no episodes)")
    parser.add_argument("--out", default="runs/offpolicy", help="folder of the runs (OUT/seed<s>)")
    parser.add_argument("--timesteps", type=int, default=None,
                        help="env steps per run (default: the file's n_timesteps)")
    parser.add_argument("--params", nargs="*", default=None, metavar="KEY=VALUE",
                        help="entries replacing those of the file (Python literals), e.g. learning_rate=1e-3")
    parser.add_argument("--eval-freq", type=int, default=20_000,
                        help="env steps between validation evaluations (default 20000; 0: none)")
    parser.add_argument("--eval-episodes", type=int, default=5, help="validation episodes (default 5)")
    parser.add_argument("--test-episodes", type=int, default=20,
                        help="test episodes per final model, seeds 1000000.. (default 20)")
    parser.add_argument("--no-train", dest="train", action="store_false",
                        help="score the runs already in --out")
    parser.add_argument("--plot", default=None, metavar="PNG",
                        help="also draw the validation learning curves of the seeds into PNG")
    add_output_flags(parser, "also write the results to PATH",
                     "replace existing run folders, the --json file and the --plot file", json_metavar="PATH")


def _run(args: argparse.Namespace) -> int:
    if args.plot and Path(args.plot).exists() and not args.force:  # before minutes of training
        raise FileExistsError(f"--plot: {args.plot} exists; pass --force to replace it")
    from agents.hyperparameters import parse_env_kwargs

    params = parse_env_kwargs(args.params) if args.params else None
    result = config_from(offpolicy_seeds.seed_study, args, params=params)
    print(offpolicy_seeds.format_table(result))
    if args.plot:
        print(f"wrote {offpolicy_seeds.plot_curves([result], args.plot, force=args.force)}")
    write_json_result(args, result, announce=True)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = tool_parser("python -m benchmarks.offpolicy_seeds",
                         (offpolicy_seeds.__doc__ or "").splitlines()[0], add_arguments)
    return run_tool(parser, argv, _run)
