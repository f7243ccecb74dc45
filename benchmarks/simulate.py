"""``mjs-ism simulate``: one seeded episode with a chosen policy; its metrics printed, its plot saved.

The policy spec is resolved as in ``mjs-ism compare`` (a baseline name, a saved agent, or
``module:callable``), the episode runs in a scenario of :data:`benchmarks.scenarios.SCENARIOS`, and
the metrics are those of :func:`benchmarks.metrics.episode_metrics` (see ``docs/compare.md``).
The plot shows the output against the reference, the mode, the input and, for policies with a
disturbance observer (``last_h_hat``), h against its estimate.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from benchmarks.compare.rollouts import rollout, rollout_each
from benchmarks.metrics import METRICS, MetricOptions, episode_metrics
from benchmarks.policies import build_policy, cwd_on_path, parse_policy_spec
from benchmarks.scenarios import SCENARIOS, Scenario, get_scenario
from mjs_env.jsonio import write_json
from mjs_env.protocol import TEST_SEED0

__all__ = ["add_arguments", "run", "simulate"]


def simulate(policy: str, seed: int = TEST_SEED0, scenario: str | Scenario = "default",
             max_steps: int | None = None, options: MetricOptions | None = None
             ) -> tuple[dict[str, float], Any]:
    """Run one episode; return its metrics and its :class:`~benchmarks.metrics.Trace`.

    ``scenario``: a built-in name or a :class:`~benchmarks.scenarios.Scenario` (used as given).

    Raises
    ------
    ValueError
        Unknown policy or scenario, or a policy that does not apply to the scenario.
    """
    spec = parse_policy_spec(policy)
    sc = scenario if isinstance(scenario, Scenario) else get_scenario(scenario)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed: expected an int >= 0, got {seed!r}")
    built = build_policy(spec, sc.policy_config())
    play = rollout_each if getattr(built, "needs_episode_seed", False) else rollout
    (trace,) = play(built, sc, [seed], max_steps, spec.label)
    return episode_metrics(trace, options), trace


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy", default="ism",
                        help="baseline name, saved agent (path or shipped name) or module:callable "
                             "(default: ism, the corrected expert)")
    parser.add_argument("--seed", type=int, default=TEST_SEED0, help=f"episode seed (default {TEST_SEED0})")
    parser.add_argument("--scenario", default="default", help=f"one of {', '.join(SCENARIOS)}")
    parser.add_argument("--max-steps", type=int, default=None,
                        help="episode length in steps (default: the env's 1000 = 10 s)")
    parser.add_argument("--transient", type=float, default=2.0, help="initial transient T_tr, s (default 2)")
    parser.add_argument("--band", type=float, default=0.05,
                        help="recovery band as a fraction of |y_h| (default 0.05)")
    parser.add_argument("--hold", type=float, default=0.2, help="recovery hold time, s (default 0.2)")
    parser.add_argument("--out", default=None,
                        help="plot file (default simulate-<policy>-<seed>.png; an existing file is only "
                             "replaced with --force)")


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Run the episode, print the metrics, save the plot; return the metrics and the run's identity."""
    from benchmarks.compare.report import fmt, plot_episode

    if args.seed < 0:
        raise ValueError(f"--seed: expected an int >= 0 (episode seeds are >= 0), got {args.seed}")
    if args.max_steps is not None and args.max_steps < 1:
        raise ValueError(f"--max-steps: expected an int >= 1, got {args.max_steps}")
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in args.policy)
    out = Path(args.out) if args.out else Path(f"simulate-{safe}-{args.seed}.png")
    if out.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise ValueError(f"--out: expected a .png, .pdf or .svg file, got {str(out)!r}")
    if out.exists() and not getattr(args, "force", False):
        raise FileExistsError(f"--out: {out} exists; pass --force to overwrite it")
    options = MetricOptions(transient=args.transient, band=args.band, hold=args.hold)
    cwd_on_path()  # module:callable from the current folder, as python -m would import it
    metrics, trace = simulate(args.policy, args.seed, args.scenario, args.max_steps, options)
    print(f"policy {args.policy!r}, scenario {args.scenario!r}, seed {args.seed}: {int(metrics['steps'])} "
          f"steps, ended by {trace.reason}, {int(trace.jumps.sum())} mode switches")
    width = max(len(k) for k in METRICS)
    for name, (unit, _) in METRICS.items():
        print(f"  {name.ljust(width)}  {fmt(metrics[name]):>10}  {unit}")
    out.parent.mkdir(parents=True, exist_ok=True)
    plot_episode(trace, out, f"{args.policy}, {args.scenario}, seed {args.seed}")
    print(f"plot: {out}")
    return {"policy": args.policy, "scenario": args.scenario, "seed": args.seed, "end": trace.reason,
            "metrics": metrics, "plot": str(out)}


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m benchmarks.simulate`` (no ``mjs_ism`` import: the library never imports the CLI)."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.simulate", description=__doc__.split("\n")[0])
    add_arguments(parser)
    parser.add_argument("--json", metavar="PATH", default=None, help="also write the result to PATH")
    parser.add_argument("--force", action="store_true", help="overwrite existing outputs")
    args = parser.parse_args(argv)
    try:
        if args.json and Path(args.json).exists() and not args.force:
            raise FileExistsError(f"--json: {args.json} exists; pass --force to overwrite it")
        result = run(args)
        if args.json:
            print(f"wrote {write_json(args.json, result, force=args.force, name='--json')}")
    except (ValueError, TypeError, OSError) as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
