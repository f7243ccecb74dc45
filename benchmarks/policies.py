"""Resolve the policies named on the command line.

A policy spec is one of (optionally prefixed by ``LABEL=`` to name it in tables):

* a built-in baseline name from :data:`baselines.registry.BASELINES` (``ism``, ``jump-lq``, ...);
* a saved agent: a path to a model zip or run folder, or a shipped name such as ``ppo-pretrained``,
  loaded by :func:`agents.load.load_policy` (the RL extra must be installed). A run folder of
  ``mjs-ism train`` is scored by its ``best_model.zip`` (best on the periodic validation
  evaluations) when it has one, else by its final ``model.zip``; name ``RUN/model.zip`` to score the
  final model. :func:`scored_model_note` says which, and ``mjs-ism compare`` prints it;
* ``module:callable`` (``pkg.mod:attr``, dotted attributes allowed) naming either a factory
  ``callable(config) -> policy`` that receives the env's nominal :class:`~mjs_env.EnvConfig`, or a
  ready policy object (anything with ``predict``), used as is;
* ``hindsight``: the information-limit reference :class:`benchmarks.hindsight.HindsightPolicy`
  (it knows each episode's future; never in a default policy list).

A policy has the SB3 predictor interface ``predict(obs, state, episode_start, deterministic) ->
(action, state)`` and must accept a batch of observations (n_envs, obs_dim). Resolution is lazy: the
baselines and the agents packages are imported only when a spec needs them, so a missing optional
part only affects the specs that use it.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mjs_env import EnvConfig
from mjs_env.plant import MJSPlant, paper_plant, plant_key

__all__ = ["build_policy", "cwd_on_path", "HINDSIGHT", "known_baselines", "parse_policy_spec",
           "PolicyFailure", "PolicyLoadError", "PolicyNotApplicable", "PolicySpec", "pretrained_available",
           "PRETRAINED_DEFAULT", "pretrained_dir", "scored_model_note", "shipped_agents", "shipped_task"]

PRETRAINED_DEFAULT = "ppo-pretrained"
HINDSIGHT = "hindsight"
_CALLABLE = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")
_LABEL = re.compile(r"^([A-Za-z0-9_.+-]+)=(.+)$")


@dataclass(frozen=True)
class PolicySpec:
    """A resolved policy spec: what to build, not yet built (picklable, for worker processes).

    Attributes
    ----------
    label : str
        Name in tables and files.
    kind : str
        ``"baseline"``, ``"agent"``, ``"callable"`` or ``"hindsight"``.
    target : str
        Baseline name, agent path or shipped name, ``module:attr``, or ``"hindsight"``.
    check_normalization : bool
        An agent only: False loads one whose VecNormalize statistics are missing on raw observations
        (with a warning) instead of refusing it (:func:`agents.load.load_policy`).
    """

    label: str
    kind: str
    target: str
    check_normalization: bool = True


class PolicyNotApplicable(ValueError):
    """The policy does not apply to the env it is asked to act in (reported as "n/a", not a failure).

    Attributes
    ----------
    label : str
        The policy's label.
    reason : str
        Why, in words.
    """

    def __init__(self, label: str, reason: str) -> None:
        super().__init__(f"policy {label!r}: {reason}")
        self.label, self.reason = label, reason


class PolicyFailure(RuntimeError):
    """A policy's own code raised (loading it, or its ``predict``): the message names the policy.

    Attributes
    ----------
    label : str
        The policy's label.
    cause : BaseException
        What the policy's code raised (also ``__cause__``).
    """

    def __init__(self, label: str, doing: str, cause: BaseException) -> None:
        super().__init__(f"policy {label!r}: {doing}{type(cause).__name__}: {cause}")
        self.label, self.cause = label, cause


class PolicyLoadError(PolicyFailure):
    """A saved agent could not be loaded (a failure: the comparison exits non-zero).

    Attributes
    ----------
    label, cause : str, BaseException
        As :class:`PolicyFailure`.
    target : str
        The path or shipped name that was loaded.
    """

    def __init__(self, label: str, target: str, cause: BaseException) -> None:
        super().__init__(label, f"cannot load {target!r}: ", cause)
        self.target = target


def cwd_on_path() -> None:
    """Put the current folder first on ``sys.path`` if it is not there, as ``python -m`` does.

    The ``mjs-ism`` console script does not, so ``mine=mypkg.policies:make`` would not import a
    package in the folder the command runs in. Called by the command line, not by the library.
    """
    cwd = os.getcwd()
    if not any(entry in ("", cwd) or os.path.abspath(entry) == cwd for entry in sys.path):
        sys.path.insert(0, cwd)


def known_baselines() -> dict[str, str]:
    """``baselines.registry.BASELINES`` (name -> description); ValueError if it cannot be imported."""
    try:
        registry = importlib.import_module("baselines.registry")
    except ImportError as exc:
        raise ValueError("the built-in baselines are unavailable: cannot import baselines.registry "
                         f"({exc})") from exc
    return dict(registry.BASELINES)


def pretrained_dir() -> Path | None:
    try:
        spec = importlib.util.find_spec("agents")
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(next(iter(spec.submodule_search_locations))) / "pretrained"


def shipped_agents() -> list[str]:
    """Names of the agents shipped under ``agents/pretrained/``."""
    folder = pretrained_dir()
    if folder is None or not folder.is_dir():
        return []
    # As agents.load.pretrained_names: the model zips (their VecNormalize .pkl sits next to them).
    return sorted(p.stem for p in folder.glob("*.zip") if not p.name.startswith((".", "_")))


def shipped_task(name: str) -> str | None:
    """The scenario a shipped agent was made for (its card's ``task``), None for a general agent
    (trained on the default task or on randomized episodes) or one without a readable card."""
    folder = pretrained_dir()
    card = None if folder is None else folder / f"{name}.json"
    if card is None or not card.is_file():
        return None
    try:
        data = json.loads(card.read_text())
    except ValueError:
        return None
    task = data.get("task") if isinstance(data, dict) else None
    return task if isinstance(task, str) and task != "default" else None


def pretrained_available(name: str = PRETRAINED_DEFAULT) -> tuple[bool, str]:
    """Whether the shipped agent ``name`` can be loaded, and why not if it cannot."""
    if name not in shipped_agents():
        return False, f"no shipped agent {name!r} under agents/pretrained/"
    try:  # find, do not import: importing the loader pulls in torch, which the workers load themselves
        found = importlib.util.find_spec("agents.load") is not None
    except ImportError as exc:
        return False, f"cannot find agents.load ({exc})"
    if not found:
        return False, "agents.load does not exist (yet)"
    # Loading needs the RL extra; without it the default run skips the agents with this note rather
    # than failing on them.
    missing = [m for m in ("torch", "stable_baselines3") if importlib.util.find_spec(m) is None]
    if missing:
        return False, f"{' and '.join(missing)} not installed (pip install -e '.[rl]')"
    return True, ""


def parse_policy_spec(text: str) -> PolicySpec:
    """Classify and check a policy spec without building it.

    Raises
    ------
    ValueError
        Unknown name, malformed ``module:callable``, or the baselines unavailable for a baseline name.
    FileNotFoundError
        A path that does not exist.
    TypeError
        ``module:attr`` that names neither a callable nor an object with ``predict``.
    """
    if not isinstance(text, str) or not text.strip():
        raise TypeError(f"policy spec: expected a non-empty string, got {text!r}")
    text = text.strip()
    label, target = text, text
    m = _LABEL.match(text)
    if m and not Path(text).exists():
        label, target = m.group(1), m.group(2)
    if ":" in target and not Path(target).exists():
        if not _CALLABLE.match(target):
            raise ValueError(f"policy {text!r}: expected module:callable such as 'mypkg.mymod:make_policy', "
                             f"got {target!r}")
        _import_target(target)  # fail now, with a clear message, rather than in a worker
        return PolicySpec(label, "callable", target)
    path = Path(target).expanduser()
    try:
        baselines = known_baselines()
    except ValueError:
        baselines = {}
    # A documented name (baseline, hindsight) wins over a folder of the same name in the current
    # directory (``mjs-ism compare ism`` run where a folder "ism" exists); spell a path ./ism.
    named = target in baselines or target == HINDSIGHT
    if path.exists() and not named:
        return PolicySpec(label, "agent", str(path.resolve()))
    if not named and ("/" in target or target.endswith(".zip")):
        raise FileNotFoundError(f"policy {text!r}: no such file or folder {str(path)!r}")
    if target in baselines:
        return PolicySpec(label, "baseline", target)
    if target == HINDSIGHT:
        if importlib.util.find_spec("benchmarks.hindsight") is None:
            raise ValueError(f"policy {text!r}: the hindsight reference is unavailable: no module "
                             "benchmarks.hindsight in this install")
        return PolicySpec(label, "hindsight", target)
    shipped = shipped_agents()
    if target in shipped:
        return PolicySpec(label, "agent", target)
    hint = ("" if baselines else " (the built-in baselines are unavailable: baselines.registry "
            "cannot be imported)")
    raise ValueError(
        f"unknown policy {text!r}: expected a baseline name (one of {sorted(baselines)}){hint}, a shipped "
        f"agent (one of {shipped}), a path to a saved agent, {HINDSIGHT!r}, or module:callable"
    )


def scored_model_note(spec: PolicySpec) -> str | None:
    """``"note: ..."`` naming the model file a run-folder agent is scored by; None for anything else.

    A folder holding ``best_model.zip`` is scored by it (chosen on the validation seeds), not by the
    final ``model.zip`` beside it: the two can differ a lot (the tuned PPO's seed 0: 1.31x and 1.44x
    jump-lq on the test seeds), so the comparison says which one it used.
    """
    if spec.kind != "agent" or not Path(spec.target).is_dir():
        return None
    try:
        load = importlib.import_module("agents.load")
        model_path, _ = load.resolve_model_files(spec.target)
    except (ImportError, FileNotFoundError):  # the loader's own error comes when the agent is built
        return None
    final = Path(spec.target) / "model.zip"
    if model_path.name == "best_model.zip":
        what = "its best model on the validation evaluations"
        if final.is_file():
            what += f", not its final model: name {final} to score that"
    elif model_path.name == "model.zip":
        what = "its final model; the run kept no best_model.zip"
    else:
        what = "the rl-zoo3 model of the folder"
    return f"note: policy {spec.label!r} is a run folder, scored by {model_path.name} ({what})"


def _import_target(target: str) -> Any:
    module_name, attr_path = target.split(":", 1)
    try:
        obj: Any = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"policy {target!r}: cannot import module {module_name!r} ({exc})") from exc
    for attr in attr_path.split("."):
        try:
            obj = getattr(obj, attr)
        except AttributeError:
            raise ValueError(f"policy {target!r}: module {module_name!r} has no attribute {attr_path!r}") \
                from None
    if not (callable(obj) or hasattr(obj, "predict")):
        raise TypeError(f"policy {target!r}: expected a callable(config) -> policy or an object with "
                        f"predict, got {type(obj).__name__}")
    return obj


def build_policy(spec: PolicySpec, config: EnvConfig) -> Any:
    """Build the policy of ``spec`` for an env with configuration ``config`` (the nominal one).

    Raises
    ------
    PolicyNotApplicable
        A saved agent whose observation or action size differs from the env's (e.g. trained with the
        mode, scored where it is hidden).
    ValueError, NotImplementedError
        Raised by a baseline or a factory: the policy does not apply to this config (e.g. it needs
        the mode and the mode is hidden); the comparison reports it as not applicable.
    PolicyLoadError
        A saved agent that cannot be loaded (corrupt zip, empty folder, missing RL extra).
    TypeError
        What was built has no ``predict``.
    """
    if spec.kind == "baseline":
        registry = importlib.import_module("baselines.registry")
        policy = registry.make_baseline(spec.target, config)
    elif spec.kind == "agent":
        policy = _load_agent(spec)
        # Checked here rather than by the loader, so that "does not apply" (sizes) and "cannot be
        # loaded" (a failure) are told apart by type.
        sizes = getattr(policy, "obs_dim", None), getattr(policy, "action_dim", None)
        expected = int(config.obs_dim), int(config.plant.n_inputs)
        if None not in sizes and tuple(int(v) for v in sizes) != expected:  # type: ignore[arg-type]
            raise PolicyNotApplicable(spec.label, f"{spec.target} expects observations of size {sizes[0]} "
                                      f"and actions of size {sizes[1]}; the env has {expected[0]} and "
                                      f"{expected[1]}")
    elif spec.kind == "callable":
        obj = _import_target(spec.target)
        policy = obj if hasattr(obj, "predict") else obj(config)
    elif spec.kind == "hindsight":
        hindsight = importlib.import_module("benchmarks.hindsight")
        policy = hindsight.HindsightPolicy(config)
    else:
        raise ValueError(f"policy kind: expected 'baseline', 'agent', 'callable' or 'hindsight', got "
                         f"{spec.kind!r}")
    if not hasattr(policy, "predict"):
        raise TypeError(f"policy {spec.label!r}: expected an object with predict(observation, state, "
                        f"episode_start, deterministic), got {type(policy).__name__}")
    return policy


# The fields that make two plants the same system (initial conditions and the reference do not).
DYNAMICS_FIELDS = ("A", "B", "C", "C_d", "D", "D_d", "E_d", "W", "V", "Pi")


def dynamics_key(plant: MJSPlant) -> str:
    """:func:`mjs_env.plant.plant_key` of the :data:`DYNAMICS_FIELDS` of ``plant``: equal for plants
    that are the same system, whatever their initial conditions and reference."""
    return plant_key(plant, DYNAMICS_FIELDS)


def _differing(a: MJSPlant, b: MJSPlant) -> list[str]:
    return [f for f in DYNAMICS_FIELDS if np.shape(getattr(a, f)) != np.shape(getattr(b, f))
            or not np.array_equal(getattr(a, f), getattr(b, f))]


def off_training_plant(spec: PolicySpec, plant: MJSPlant) -> str:
    """Why a trained agent scored on ``plant`` is off its training plant, or "" (also for any other
    kind of policy, and for an agent whose record says nothing comparable).

    The plant it was trained on is the one of its training record (``run.json`` or the shipped card,
    :func:`agents.load.training_record`): the paper plant unless ``env_kwargs`` names a plant. A
    plant given as an object is recorded as text and cannot be compared: "" then.
    """
    if spec.kind != "agent":
        return ""
    try:
        load = importlib.import_module("agents.load")
        model, _ = load.resolve_model_files(spec.target)
        found = load.training_record(model)
    except (ImportError, OSError, ValueError):
        return ""
    if found is None:
        return ""
    record, path = found
    scenario = (record.get("config") or {}).get("scenario") or record.get("scenario")
    if isinstance(scenario, dict) and scenario.get("dynamics_key"):
        if scenario["dynamics_key"] == dynamics_key(plant):
            return ""
        return (f"trained on scenario {scenario.get('name')!r} ({path}), scored on a plant with other "
                f"dynamics ({plant.n_modes} modes, {plant.n_states} states): its cost here measures "
                "transfer, not what it learned")
    env_kwargs = record.get("env_kwargs") or {}
    if not isinstance(env_kwargs, dict) or "plant" in env_kwargs:
        return ""
    differ = _differing(paper_plant(), plant)
    if not differ:
        return ""
    return (f"trained on the paper plant ({path} names no other), scored on a plant whose "
            f"{', '.join(differ)} differ ({plant.n_modes} modes, {plant.n_states} states): its cost here "
            "measures transfer, not what it learned")


def _load_agent(spec: PolicySpec) -> Any:
    try:
        load = importlib.import_module("agents.load")
    except ImportError as exc:
        raise PolicyLoadError(spec.label, spec.target, ImportError(
            f"cannot import agents.load ({exc}); install the RL extra: pip install -e '.[rl]'")) from exc
    try:
        return load.load_policy(spec.target, check_normalization=spec.check_normalization)
    except Exception as exc:  # noqa: BLE001 - whatever the loader raised, the agent cannot be scored
        raise PolicyLoadError(spec.label, spec.target, exc) from exc
