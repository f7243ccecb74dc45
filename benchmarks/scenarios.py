"""Named evaluation scenarios: the paper's task and stress tests.

A scenario is a set of ``gym.make("MJS-ISM-v0", ...)`` keywords plus, for the robustness test, a
perturbed plant. The policies are always built from the *nominal* :class:`~mjs_env.EnvConfig` of the
scenario (the env made without the plant perturbation), so a model-based policy keeps the model it
was designed for while the env runs the true, perturbed plant: that is what makes it a robustness test.
The same holds for the switching rates: ``fast-switching`` multiplies the env's generator by 5 through
``rate_scale_range``, and the policies' config still carries the nominal ``Pi``.

A scenario may carry its own plant (:attr:`Scenario.plant`, e.g. from a scenario file, see
:func:`load_scenario_file` and ``docs/scenarios.md``): the env runs it and the policies are designed for
it. :meth:`Scenario.plant_key` is a content key of that plant, for caching designs per plant.

The disturbance-dominant scenarios make the disturbances, not the mode switches, decide the cost
(DESIGN-NOTES 7): :func:`disturbance_share` measures that, paired, against the same scenario with the
disturbances off (:func:`without_disturbances`).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import inspect
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

import mjs_env
from mjs_env import ENV_ID, EnvConfig, MJSPlant, paper_plant
from mjs_env._checks import as_float, as_int
from mjs_env.env import MJSISMEnv
from mjs_env.outputs import check_file_name

__all__ = [
    "ENV_FILE_KEYS",
    "FILE_KEYS",
    "PLANT_FILE_KEYS",
    "SCENARIOS",
    "Scenario",
    "ScenarioFileError",
    "ScenarioFileTypeError",
    "disturbance_share",
    "episode_cost",
    "get_scenario",
    "load_scenario_file",
    "nominal_plant",
    "perturbed_plant",
    "plant_key",
    "print_disturbance_shares",
    "resolve_scenarios",
    "without_disturbances",
]


@functools.lru_cache(maxsize=1)
def nominal_plant() -> MJSPlant:
    """The paper plant, one object per process: designs cached per plant object are then shared by
    every scenario that keeps the nominal model."""
    return paper_plant()


def perturbed_plant(plant: MJSPlant, fraction: float, seed: int) -> MJSPlant:
    """``A_i`` and ``B_i`` with every entry scaled by ``1 + fraction * U(-1, 1)``, drawn from ``seed``.

    Multiplicative, so the structural zeros of the model stay zero. Deterministic per ``seed``.
    """
    if not (np.isfinite(fraction) and 0 <= fraction < 1):
        raise ValueError(f"fraction: expected a float in [0, 1), got {fraction!r}")
    rng = np.random.default_rng(seed)
    A = plant.A * (1.0 + fraction * rng.uniform(-1.0, 1.0, plant.A.shape))
    B = plant.B * (1.0 + fraction * rng.uniform(-1.0, 1.0, plant.B.shape))
    return plant.replace(A=A, B=B)


def plant_key(plant: MJSPlant) -> str:
    """Content key of ``plant``: the sha256 (hex) of every field's name, shape and float64 bytes.

    Two plants with equal matrices, initial conditions, reference and ``mode0`` get the same key, in
    any process: a design cache keyed on it is shared by every scenario with that plant.
    """
    if not isinstance(plant, MJSPlant):
        raise TypeError(f"plant: expected an MJSPlant, got {type(plant).__name__}")
    digest = hashlib.sha256()
    for f in dataclasses.fields(MJSPlant):
        value = np.ascontiguousarray(np.asarray(getattr(plant, f.name), dtype=np.float64))
        digest.update(f"{f.name}{value.shape}".encode())
        digest.update(value.tobytes())
    return digest.hexdigest()


@dataclass(frozen=True)
class Scenario:
    """One evaluation setting.

    Attributes
    ----------
    name : str
        Identifier used by ``--scenario``.
    description : str
        One line for tables and docs.
    env_kwargs : dict
        Keywords for ``gym.make("MJS-ISM-v0", ...)``.
    perturbation : float
        Relative size of the seeded perturbation of ``A``, ``B`` in the env's plant (0: none).
    perturbation_seed : int
        Seed of that perturbation (fixed per scenario, so every run perturbs the same way).
    plant : MJSPlant or None
        The scenario's own (nominal) plant: the env runs it (perturbed by ``perturbation``) and the
        policies are built for it. None: the paper plant (:func:`nominal_plant`).
    """

    name: str
    description: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    perturbation: float = 0.0
    perturbation_seed: int = 0
    plant: MJSPlant | None = None

    def __post_init__(self) -> None:
        if "plant" in self.env_kwargs:
            raise ValueError(f"scenario {self.name!r}: env_kwargs: 'plant' is not an env keyword here; "
                             "pass the plant as Scenario(plant=...)")
        if self.plant is not None and not isinstance(self.plant, MJSPlant):
            raise TypeError(f"scenario {self.name!r}: plant: expected an MJSPlant or None, "
                            f"got {type(self.plant).__name__}")

    def nominal(self) -> MJSPlant:
        """The plant the policies are designed for: :attr:`plant`, or the paper plant."""
        return self.plant if self.plant is not None else nominal_plant()

    def env_plant(self) -> MJSPlant | None:
        """The plant the env runs (None: the env's default, the paper plant)."""
        if self.perturbation == 0.0:
            return self.plant
        return perturbed_plant(self.nominal(), self.perturbation, self.perturbation_seed)

    def env_keywords(self) -> dict[str, Any]:
        """The ``gym.make`` keywords of this scenario's env: its env keywords and, where it has one,
        the plant the env runs (its own or the perturbed one), e.g. to train an agent on it."""
        kwargs = dict(self.env_kwargs)
        plant = self.env_plant()
        if plant is not None:
            kwargs["plant"] = plant
        return kwargs

    def make_env(self, max_steps: int | None = None) -> gym.Env[Any, Any]:
        """The env of this scenario (perturbed plant included), with ``max_steps`` as time limit."""
        kwargs = self.env_keywords()
        if max_steps is not None:
            kwargs["max_episode_steps"] = int(max_steps)
        mjs_env.register_envs()
        return gym.make(ENV_ID, disable_env_checker=True, **kwargs)

    def policy_config(self) -> EnvConfig:
        """The nominal config a policy is built from: the scenario's env without the perturbation."""
        mjs_env.register_envs()
        env = gym.make(ENV_ID, disable_env_checker=True, plant=self.nominal(), **self.env_kwargs)
        config: EnvConfig = env.unwrapped.config  # type: ignore[attr-defined]
        env.close()
        return dataclasses.replace(config)

    def plant_key(self) -> str:
        """:func:`plant_key` of the plant in :meth:`policy_config` (the nominal plant with the env
        keywords that change it, such as ``y_h``, applied): the plant the designs are made for."""
        return plant_key(self.policy_config().plant)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready description; ``plant`` is None for the paper plant, else its fields as lists."""
        plant = None
        if self.plant is not None:
            plant = {f.name: np.asarray(getattr(self.plant, f.name)).tolist()
                     for f in dataclasses.fields(MJSPlant)}
        return {"name": self.name, "description": self.description, "env_kwargs": dict(self.env_kwargs),
                "perturbation": self.perturbation, "perturbation_seed": self.perturbation_seed,
                "plant": plant, "plant_key": self.plant_key()}


# Disturbance-dominant settings (DESIGN-NOTES 7): the exosystem starts 10x farther out (h = V_i sigma
# up to ~30 in mode 1 instead of ~3) and the bounded d is 5x larger, while switching is (almost) absent.
# A rate factor of 1e-6 leaves the 10 s episode without a jump with probability exp(-2e-5 * 10)
# (1 - 2e-5); the env refuses a factor of 0, and the policies keep the nominal Pi either way.
DISTURBANCE_SIGMA0_SCALE = 10.0
DISTURBANCE_AMPLITUDE = 5.0
NO_SWITCHING_RATE_SCALE = 1e-6
SLOW_SWITCHING_RATE_SCALE = 0.1


@functools.lru_cache(maxsize=1)
def _large_exosystem_plant() -> MJSPlant:
    base = nominal_plant()
    return base.replace(sigma0=DISTURBANCE_SIGMA0_SCALE * base.sigma0)


SCENARIOS: dict[str, Scenario] = {s.name: s for s in (
    Scenario("default", "the paper's task: y_h = 30, piecewise-constant |d| <= 1, Pi as printed"),
    Scenario("fast-switching", "switching rates Pi x 5 in the env (policies keep the nominal Pi)",
             {"rate_scale_range": (5.0, 5.0)}),
    Scenario("large-disturbance", "bounded disturbance amplitude 3 instead of 1",
             {"disturbance_amplitude": 3.0}),
    Scenario("y_h-10", "reference y_h = 10", {"y_h": 10.0}),
    Scenario("y_h-50", "reference y_h = 50", {"y_h": 50.0}),
    Scenario("y_h-range", "reference drawn per episode from U(10, 50) (config keeps y_h = 30)",
             {"y_h_range": (10.0, 50.0)}),
    Scenario("random-x0", "x(0) = paper x(0) + U(-10, 10) per entry, initial mode from the stationary law",
             {"x0_range": 10.0, "random_mode0": True}),
    Scenario("perturbed-plant", "env's A_i, B_i scaled entrywise by 1 + 0.05 U(-1, 1) (seed 2021); "
             "policies keep the nominal model", perturbation=0.05, perturbation_seed=2021),
    Scenario("mode-hidden", "mode not observed (observe_mode=False)", {"observe_mode": False}),
    Scenario("disturbance-dominant",
             f"no switching (rates x {NO_SWITCHING_RATE_SCALE:g}), sigma(0) x {DISTURBANCE_SIGMA0_SCALE:g}, "
             f"|d| <= {DISTURBANCE_AMPLITUDE:g}: the disturbances decide the cost",
             {"disturbance_amplitude": DISTURBANCE_AMPLITUDE,
              "rate_scale_range": (NO_SWITCHING_RATE_SCALE, NO_SWITCHING_RATE_SCALE)},
             plant=_large_exosystem_plant()),
    Scenario("disturbance-switching",
             f"slow switching (rates x {SLOW_SWITCHING_RATE_SCALE:g}), sigma(0) x "
             f"{DISTURBANCE_SIGMA0_SCALE:g}, |d| <= {DISTURBANCE_AMPLITUDE:g}",
             {"disturbance_amplitude": DISTURBANCE_AMPLITUDE,
              "rate_scale_range": (SLOW_SWITCHING_RATE_SCALE, SLOW_SWITCHING_RATE_SCALE)},
             plant=_large_exosystem_plant()),
)}


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name`` (ValueError listing the known names otherwise)."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}: expected one of {sorted(SCENARIOS)} or 'all'") from None


def resolve_scenarios(names: list[str] | None) -> list[Scenario]:
    """Scenarios named on the command line (``all`` expands; duplicates dropped; default: default)."""
    if not names:
        return [SCENARIOS["default"]]
    out: list[Scenario] = []
    for name in names:
        chosen = list(SCENARIOS.values()) if name == "all" else [get_scenario(name)]
        out.extend(s for s in chosen if s not in out)
    return out


# ------------------------------------------------------------------------------ scenario files
FILE_KEYS = ("name", "description", "env", "plant", "perturbation", "perturbation_seed")
PLANT_FILE_KEYS = ("A", "B", "C", "C_d", "D", "D_d", "E_d", "W", "V", "Pi", "x0", "sigma0", "y_h")
# gym.make keywords of MJS-ISM-v0 a file may set: the env's own parameters, except the plant (the file's
# ``plant`` key) and rendering. The episode length is the caller's (compare's ``max_steps``).
ENV_FILE_KEYS = tuple(k for k in inspect.signature(MJSISMEnv.__init__).parameters
                      if k not in ("self", "plant", "render_mode"))
_PER_MODE = ("A", "B", "C", "C_d", "D", "D_d", "E_d", "W", "V")
_VECTORS = ("x0", "sigma0", "y_h")


class ScenarioFileError(ValueError):
    """A scenario file that cannot be used.

    Attributes
    ----------
    path : str
        The file.
    key : str
        The offending key (dotted: ``"plant.A"``, ``"env.dt"``), or ``""`` for the file as a whole.
    """

    def __init__(self, path: str | Path, key: str, message: str) -> None:
        super().__init__(f"scenario file {str(path)!r}: {message}")
        self.path = str(path)
        self.key = key


class ScenarioFileTypeError(ScenarioFileError, TypeError):
    """A :class:`ScenarioFileError` for a value of the wrong type (also a ``TypeError``)."""


def _numbers(path: Path, key: str, value: Any) -> np.ndarray:
    """A nested list of numbers (no bools, no strings) as a rectangular float64 array."""
    def walk(v: Any) -> None:
        if isinstance(v, (list, tuple)):
            for item in v:
                walk(item)
        elif isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ScenarioFileTypeError(path, key, f"{key}: expected numbers in nested lists, found "
                                                   f"{v!r} ({type(v).__name__})")
    walk(value)
    try:
        arr = np.array(value, dtype=np.float64)
    except ValueError:
        raise ScenarioFileError(path, key, f"{key}: expected a rectangular nested list (equal lengths "
                                           f"at every level), got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise ScenarioFileError(path, key, f"{key}: every entry must be finite, got {value!r}")
    return arr


def _plant_from_file(path: Path, spec: Any) -> MJSPlant:
    """The file's ``plant`` mapping over the paper plant (see docs/scenarios.md for the rules)."""
    if not isinstance(spec, Mapping):
        raise ScenarioFileTypeError(path, "plant", f"plant: expected a mapping of matrix names to nested "
                                                   f"lists, got {type(spec).__name__}")
    unknown = sorted(str(k) for k in set(spec) - set(PLANT_FILE_KEYS))
    if unknown:
        raise ScenarioFileError(path, f"plant.{unknown[0]}", f"plant: unknown key(s) {unknown}; expected "
                                                             f"some of {list(PLANT_FILE_KEYS)}")
    given = {k: _numbers(path, f"plant.{k}", v) for k, v in spec.items()}
    for k, arr in given.items():
        want = (2, 3) if k in _PER_MODE else (2,) if k == "Pi" else (0, 1)
        if arr.ndim not in want:
            what = {(2, 3): "a matrix (the same in every mode) or a list of per-mode matrices",
                    (2,): "an (N, N) generator", (0, 1): "a vector"}[want]
            raise ScenarioFileError(path, f"plant.{k}", f"plant.{k}: expected {what}, got an array of "
                                                        f"shape {arr.shape}")
    paper = nominal_plant()
    # The number of modes: from the file (A, then Pi, then any per-mode stack), else the paper's.
    stacks = [given[k].shape[0] for k in _PER_MODE if k in given and given[k].ndim == 3]
    if "A" in given and given["A"].ndim == 3:
        N = given["A"].shape[0]
    elif "Pi" in given:
        N = given["Pi"].shape[0]
    elif stacks:
        N = stacks[0]
    else:
        N = paper.n_modes
    fields: dict[str, Any] = {}
    for k in _PER_MODE:
        if k in given:
            arr = given[k]
            fields[k] = np.broadcast_to(arr, (N, *arr.shape)).copy() if arr.ndim == 2 else arr
        elif N == paper.n_modes:
            fields[k] = getattr(paper, k)
        else:
            ref = getattr(paper, k)
            if not np.all(ref == ref[0]):
                raise ScenarioFileError(path, f"plant.{k}", f"plant.{k}: missing, and the paper plant's {k} "
                                                            f"differs between its {paper.n_modes} modes, so "
                                                            f"it does not extend to the file's {N} modes: "
                                                            f"give plant.{k}")
            fields[k] = np.broadcast_to(ref[0], (N, *ref[0].shape)).copy()
    if "Pi" in given:
        fields["Pi"] = given["Pi"]
    elif N == paper.n_modes:
        fields["Pi"] = paper.Pi
    else:
        raise ScenarioFileError(path, "plant.Pi", f"plant.Pi: missing; the file's plant has {N} modes, "
                                                  f"so it needs its own ({N}, {N}) generator")
    for k in _VECTORS:
        fields[k] = given[k].reshape(-1) if k in given else getattr(paper, k)
    try:
        return MJSPlant(**fields, mode0=0)
    except (ValueError, TypeError) as exc:
        # MJSPlant names the field first ("C: expected shape ..."); the message says which came from
        # the paper plant, since a mismatch is often an omitted key.
        missing = [k for k in PLANT_FILE_KEYS if k not in given]
        cls = ScenarioFileTypeError if isinstance(exc, TypeError) else ScenarioFileError
        raise cls(path, "plant", f"plant: {exc} (keys not in the file come from the paper plant: "
                                 f"{missing})") from exc


def _env_from_file(path: Path, spec: Any, plant: MJSPlant) -> dict[str, Any]:
    if not isinstance(spec, Mapping):
        raise ScenarioFileTypeError(path, "env", f"env: expected a mapping of gym.make keywords, "
                                                 f"got {type(spec).__name__}")
    unknown = sorted(str(k) for k in set(spec) - set(ENV_FILE_KEYS))
    if unknown:
        hint = ""
        if "plant" in unknown:
            hint = " (the plant goes under the top-level key 'plant')"
        elif "max_episode_steps" in unknown:
            hint = " (the episode length is set by the caller, e.g. compare's max_steps)"
        raise ScenarioFileError(path, f"env.{unknown[0]}", f"env: unknown key(s) {unknown}{hint}; "
                                                           f"expected some of {list(ENV_FILE_KEYS)}")
    kwargs: dict[str, Any] = {str(k): tuple(v) if isinstance(v, list) else v for k, v in spec.items()}
    mjs_env.register_envs()
    # One keyword at a time first, so the error names the key; then all together.
    for k, v in kwargs.items():
        try:
            gym.make(ENV_ID, disable_env_checker=True, plant=plant, **{k: v}).close()
        except (ValueError, TypeError) as exc:
            cls = ScenarioFileTypeError if isinstance(exc, TypeError) else ScenarioFileError
            raise cls(path, f"env.{k}", f"env.{k}: {exc}") from exc
    try:
        gym.make(ENV_ID, disable_env_checker=True, plant=plant, **kwargs).close()
    except (ValueError, TypeError) as exc:
        cls = ScenarioFileTypeError if isinstance(exc, TypeError) else ScenarioFileError
        raise cls(path, "env", f"env: {exc}") from exc
    return kwargs


def load_scenario_file(path: str | Path) -> Scenario:
    """A :class:`Scenario` from a YAML file (format: ``docs/scenarios.md``).

    Keys: ``name`` (required, not a built-in scenario's name), ``description``, ``env`` (keywords of
    ``gym.make("MJS-ISM-v0")``, see :data:`ENV_FILE_KEYS`), ``plant`` (any of :data:`PLANT_FILE_KEYS`
    as nested lists; the rest from the paper plant), ``perturbation`` (in [0, 1)) and
    ``perturbation_seed`` (int >= 0).

    Raises
    ------
    FileNotFoundError
        No such file.
    ScenarioFileError
        (a ValueError) a bad value, an unknown or missing key, a wrong shape; its ``key`` attribute
        names the key. :class:`ScenarioFileTypeError` (also a TypeError) for a value of the wrong type.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"scenario file {str(p)!r}: no such file")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise ScenarioFileError(p, "", f"not valid YAML: {exc}") from exc
    if not isinstance(data, Mapping):
        raise ScenarioFileTypeError(p, "", f"expected a mapping with keys {list(FILE_KEYS)}, "
                                           f"got {type(data).__name__}")
    unknown = sorted(str(k) for k in set(data) - set(FILE_KEYS))
    if unknown:
        raise ScenarioFileError(p, unknown[0],
                                f"unknown key(s) {unknown}; expected some of {list(FILE_KEYS)}")
    if "name" not in data:
        raise ScenarioFileError(p, "name", "name: missing; expected a scenario name (a string)")
    name = data["name"]
    if not isinstance(name, str) or not name.strip():
        raise ScenarioFileTypeError(p, "name", f"name: expected a non-empty string, got {name!r}")
    try:  # it names the figures of compare and the rows of the reports: refused before any episode
        check_file_name(name, "name")
    except ValueError as exc:
        raise ScenarioFileError(p, "name", str(exc)) from None
    if name in SCENARIOS or name == "all":
        raise ScenarioFileError(p, "name", f"name: {name!r} is a built-in scenario's name; expected "
                                           f"another (built-in: {sorted(SCENARIOS)})")
    description = data.get("description", f"scenario file {p.name}")
    if not isinstance(description, str):
        raise ScenarioFileTypeError(p, "description", f"description: expected a string, got {description!r}")
    try:
        perturbation = as_float("perturbation", data.get("perturbation", 0.0), low=0.0)
        if not perturbation < 1.0:
            raise ValueError(f"perturbation: expected a float in [0, 1), got {perturbation!r}")
    except (ValueError, TypeError) as exc:
        cls = ScenarioFileTypeError if isinstance(exc, TypeError) else ScenarioFileError
        raise cls(p, "perturbation", str(exc)) from exc
    try:
        perturbation_seed = as_int("perturbation_seed", data.get("perturbation_seed", 0), low=0)
    except (ValueError, TypeError) as exc:
        cls = ScenarioFileTypeError if isinstance(exc, TypeError) else ScenarioFileError
        raise cls(p, "perturbation_seed", str(exc)) from exc
    plant = _plant_from_file(p, data["plant"]) if data.get("plant") is not None else None
    env_kwargs = _env_from_file(p, data.get("env") or {}, plant if plant is not None else nominal_plant())
    return Scenario(name, description, env_kwargs, perturbation, perturbation_seed, plant)


# --------------------------------------------------------------------- disturbance measurements
def without_disturbances(scenario: Scenario) -> Scenario:
    """The same scenario with both disturbances off: ``disturbance="none"`` and ``sigma(0) = 0``
    (``sigma0_range`` 0 too), so ``h = 0`` and ``d = 0``. Same modes, x(0) and reference per seed (the
    env draws them from streams that do not depend on the disturbance)."""
    base = scenario.nominal()
    kwargs = {**scenario.env_kwargs, "disturbance": "none", "sigma0_range": 0.0}
    return dataclasses.replace(scenario, name=f"{scenario.name}/no-disturbance",
                               description=f"{scenario.description}; disturbances off",
                               env_kwargs=kwargs, plant=base.replace(sigma0=np.zeros(base.n_exo)))


def episode_cost(policy: Any, scenario: Scenario, seed: int, max_steps: int | None = None) -> float:
    """Cost (``-return``) of one seeded episode of ``policy`` (an SB3-style predictor) in ``scenario``."""
    env = scenario.make_env(max_steps)
    obs, _ = env.reset(seed=int(seed))
    cost, done, state, start = 0.0, False, None, True
    while not done:
        action, state = policy.predict(obs, state=state, episode_start=np.array([start]), deterministic=True)
        start = False
        obs, reward, terminated, truncated, _ = env.step(action)
        cost -= float(reward)
        done = terminated or truncated
    env.close()
    return cost


def disturbance_share(scenario: Scenario, seeds: Sequence[int], policy: str = "jump-lq",
                      max_steps: int | None = None) -> dict[str, Any]:
    """Paired disturbance-induced cost of a baseline: ``cost - cost with the disturbances off``.

    The policy is ``baselines.registry.make_baseline(policy, scenario.policy_config())``, one object
    for both runs of every seed (it is reset by ``episode_start``), so only the disturbances differ.

    Returns
    -------
    dict
        ``cost``, ``cost_quiet`` (per seed), ``fraction`` = ``(cost - cost_quiet) / cost`` per seed,
        and ``mean_fraction`` = ``(mean cost - mean cost_quiet) / mean cost``.
    """
    from baselines.registry import make_baseline

    built = make_baseline(policy, scenario.policy_config())
    quiet = without_disturbances(scenario)
    cost = np.array([episode_cost(built, scenario, s, max_steps) for s in seeds])
    cost_quiet = np.array([episode_cost(built, quiet, s, max_steps) for s in seeds])
    with np.errstate(divide="ignore", invalid="ignore"):
        fraction = (cost - cost_quiet) / cost
    mean = float(np.mean(cost)) if len(cost) else math.nan
    return {"policy": policy, "scenario": scenario.name, "seeds": [int(s) for s in seeds],
            "cost": cost.tolist(), "cost_quiet": cost_quiet.tolist(), "fraction": fraction.tolist(),
            "mean_fraction": (mean - float(np.mean(cost_quiet))) / mean if len(cost) else math.nan}


def print_disturbance_shares(scenario: str, policies: Sequence[str] = ("jump-lq", "ism-lq"), seeds: int = 20,
                             max_steps: int | None = None) -> dict[str, dict[str, Any]]:
    """:func:`disturbance_share` of each of ``policies`` in ``scenario`` (a name or a ``.yaml``
    scenario file) on the first ``seeds`` validation seeds, printed, with the paired difference of
    the first two policies' costs; the shares by policy."""
    from mjs_env.protocol import VALIDATION_SEED0

    sc = (load_scenario_file(scenario) if scenario.endswith((".yaml", ".yml"))
          else get_scenario(scenario))
    seed_list = list(range(VALIDATION_SEED0, VALIDATION_SEED0 + seeds))
    results = {}
    for name in policies:
        r = disturbance_share(sc, seed_list, name, max_steps)
        results[name] = r
        f = np.asarray(r["fraction"])
        print(f"{sc.name} {name}: cost {np.mean(r['cost']):.6g}, with disturbances off "
              f"{np.mean(r['cost_quiet']):.6g}, disturbance share {r['mean_fraction']:.4f} "
              f"(per seed min {np.min(f):.4f}, max {np.max(f):.4f}; {len(seed_list)} validation seeds)")
    names = list(results)
    if len(names) >= 2:
        a, b = np.asarray(results[names[1]]["cost"]), np.asarray(results[names[0]]["cost"])
        from benchmarks.metrics import paired_difference

        d = paired_difference(a, b)
        print(f"paired {names[1]} - {names[0]}: mean {d['mean']:.4g}, 95% CI [{d['ci95'][0]:.4g}, "
              f"{d['ci95'][1]:.4g}]; ratio of means {np.mean(a) / np.mean(b):.4f}")
    return results


if __name__ == "__main__":  # pragma: no cover
    from mjs_ism.commands.scenarios import main

    raise SystemExit(main())
