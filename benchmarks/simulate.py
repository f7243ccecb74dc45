"""``mjs-ism simulate``: one seeded episode with a chosen policy; its metrics printed, its plot saved.

The policy spec is resolved as in ``mjs-ism compare`` (a baseline name, a saved agent, or
``module:callable``), the episode runs in a scenario of :data:`benchmarks.scenarios.SCENARIOS`, and
the metrics are those of :func:`benchmarks.metrics.episode_metrics` (see ``docs/compare.md``).
The plot shows the output against the reference, the mode, the input and, for policies with a
disturbance observer (``last_h_hat``), h against its estimate.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from benchmarks.compare.traces import rollout, rollout_each
from benchmarks.metrics import METRICS, MetricOptions, episode_metrics
from benchmarks.policies import build_policy, cwd_on_path, parse_policy_spec
from benchmarks.scenarios import Scenario, get_scenario
from mjs_env.protocol import TEST_SEED0

__all__ = ["run", "simulate"]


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


def run(policy: str = "ism", seed: int = TEST_SEED0, scenario: str = "default", max_steps: int | None = None,
        transient: float = 2.0, band: float = 0.05, hold: float = 0.2, out: str | None = None,
        force: bool = False) -> dict[str, Any]:
    """``mjs-ism simulate``: run the episode, print the metrics, save the plot (``out``, default
    ``simulate-<policy>-<seed>.png``; an existing file only with ``force``); return the metrics and
    the run's identity."""
    from benchmarks.compare.report import fmt, plot_episode

    if seed < 0:
        raise ValueError(f"--seed: expected an int >= 0 (episode seeds are >= 0), got {seed}")
    if max_steps is not None and max_steps < 1:
        raise ValueError(f"--max-steps: expected an int >= 1, got {max_steps}")
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in policy)
    path = Path(out) if out else Path(f"simulate-{safe}-{seed}.png")
    if path.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise ValueError(f"--out: expected a .png, .pdf or .svg file, got {str(path)!r}")
    if path.exists() and not force:
        raise FileExistsError(f"--out: {path} exists; pass --force to overwrite it")
    options = MetricOptions(transient=transient, band=band, hold=hold)
    cwd_on_path()  # module:callable from the current folder, as python -m would import it
    metrics, trace = simulate(policy, seed, scenario, max_steps, options)
    print(f"policy {policy!r}, scenario {scenario!r}, seed {seed}: {int(metrics['steps'])} "
          f"steps, ended by {trace.reason}, {int(trace.jumps.sum())} mode switches")
    width = max(len(k) for k in METRICS)
    for name, (unit, _) in METRICS.items():
        print(f"  {name.ljust(width)}  {fmt(metrics[name]):>10}  {unit}")
    path.parent.mkdir(parents=True, exist_ok=True)
    plot_episode(trace, path, f"{policy}, {scenario}, seed {seed}")
    print(f"plot: {path}")
    return {"policy": policy, "scenario": scenario, "seed": seed, "end": trace.reason,
            "metrics": metrics, "plot": str(path)}


if __name__ == "__main__":  # pragma: no cover
    from mjs_ism.commands.simulate import main

    raise SystemExit(main())
