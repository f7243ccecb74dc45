"""``mjs-ism compare`` (also ``python -m benchmarks.compare``): its arguments; the run is
:func:`benchmarks.compare.cli.run` (the checks made before any work, the table, the files)."""

from __future__ import annotations

import argparse
from typing import Any

from benchmarks.compare.cli import DEFAULT_BASELINES, CompareRequest, exit_code
from benchmarks.compare.cli import run as run_compare
from benchmarks.compare.tasks import ENV_BACKENDS
from benchmarks.policies import PRETRAINED_DEFAULT
from benchmarks.scenarios import SCENARIOS
from mjs_env.protocol import MAX_EPISODE_STEPS, TEST_SEED0
from mjs_ism.commands._common import config_from

__all__ = ["add_arguments", "exit_code", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "policies", nargs="*", metavar="POLICY",
        help="policies to compare: a baseline name (ism, jump-lq, ...), a saved agent (path or shipped "
             "name such as ppo-pretrained), 'hindsight' (the information limit), or module:callable; "
             f"LABEL=SPEC names one. Default: {', '.join(DEFAULT_BASELINES)} and {PRETRAINED_DEFAULT} "
             "where present")
    parser.add_argument("--reference", default=None,
                        help="policy the others are compared with (cost ratios, paired differences); "
                             "added if not listed (default: ism, the corrected expert; where every "
                             "scenario hides the mode, which ism needs, the yardstick jump-lqg-hidden)")
    parser.add_argument("--also-vs", action="append", default=None, metavar="POLICY",
                        help="a listed policy to report cost ratios against as well, repeatable "
                             "(JSON key cost_ratio_vs; default: jump-lq and jump-lqg where listed)")
    parser.add_argument("--gap", action=argparse.BooleanOptionalAction, default=False,
                        help="split each policy's distance to hindsight into its design gap (cost / the "
                             "scenario's causal yardstick) and the information gap (yardstick / hindsight); "
                             "adds the yardstick and hindsight where not named (JSON keys "
                             "ratio_to_yardstick, ratio_to_hindsight, gap_split). Off by default: hindsight "
                             "solves one QP per episode, which roughly doubles the default run")
    parser.add_argument("--scenario", action="append", default=None, metavar="NAME",
                        help=f"scenario, repeatable, or 'all': {', '.join(SCENARIOS)} (default: default, "
                             "or only the --scenario-file ones when files are given)")
    parser.add_argument("--scenario-file", action="append", default=None, metavar="FILE.yaml",
                        help="a scenario defined in a YAML file (name, description, env, plant, "
                             "perturbation, perturbation_seed), repeatable; see docs/compare.md")
    parser.add_argument("--env-kwargs", nargs="*", default=None, metavar="KEY=VALUE",
                        help="gym.make keywords for every scenario, as `mjs-ism train --env-kwargs` takes "
                             "them (values as Python literals), e.g. x0_range=5 observe_mode=False")
    parser.add_argument("--seeds", type=int, default=20, help="number of evaluation seeds (default 20)")
    parser.add_argument("--seed0", type=int, default=TEST_SEED0,
                        help=f"first evaluation seed (default {TEST_SEED0}, the test range; agents train "
                             "below it)")
    parser.add_argument("--allow-training-seeds", action="store_true",
                        help="score agents and module:callable policies on training seeds (< "
                             f"{TEST_SEED0}) anyway; refused without it")
    parser.add_argument("--max-steps", type=int, default=None,
                        help=f"episode length in steps (default: the env's {MAX_EPISODE_STEPS} = 10 s); "
                             "shorter than the transient: a warning, after-transient metrics are nan")
    parser.add_argument("--transient", type=float, default=2.0,
                        help="initial transient T_tr in s, excluded from the steady-state metrics "
                             "(default 2)")
    parser.add_argument("--jump-window", type=float, default=None, metavar="SECONDS",
                        help="window after each mode jump whose cost is cost_after_jumps (default 0.5)")
    parser.add_argument("--band", type=float, default=0.05,
                        help="recovery band as a fraction of |y_h| (default 0.05)")
    parser.add_argument("--hold", type=float, default=0.2,
                        help="time |e| must stay in the band to count as recovered, s (default 0.2)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--env", choices=ENV_BACKENDS, default="single",
                        help="episodes on single gym.make envs (default), or one batched MJSISMVectorEnv "
                             "per batch: 'vector' (equal to rounding; faster with a large --batch-size) "
                             "or 'vector-bitwise' (identical results); hindsight always runs on single envs")
    parser.add_argument("--batch-size", type=int, default=10,
                        help="seeds run in lockstep per predict call (default 10)")
    parser.add_argument("--out", default=None,
                        help="output folder (default runs/compare-<UTC timestamp>); an existing one is "
                             "only reused with --force, which first removes the files of the previous "
                             "comparison there (and no other file)")
    parser.add_argument("--plot-seed", type=int, default=None,
                        help="seed whose trajectories are plotted (default: the first)")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--no-normalization-check", action="store_true",
                        help="score an agent whose VecNormalize statistics are missing on raw "
                             "observations (with a warning) instead of refusing it; for a model whose "
                             "run record wrongly says it was trained with normalization")


def run(args: argparse.Namespace) -> dict[str, Any]:
    return run_compare(config_from(CompareRequest, args))
