"""A row of a sweep's ``train.agents``: :class:`AgentRun`, its keys and the checks of their combinations.

A row's keys are of two kinds.

* **Training keys** (:func:`train_keys`) are :class:`agents.train.TrainConfig`'s own fields, those whose
  metadata gives them a ``sweep`` role: one field list for the dataclass, ``mjs-ism train``'s options
  and the sweep. A row spells each as the command line does without its dashes (``eval_freq`` is
  ``--eval-freq``, the field ``validation_freq``), and reads it as the field's type, with the field's
  lower bound (``low``) and default. The role says how the grid uses it: ``spec``, always in the
  training task's spec (``algo``, ``timesteps``, ``n_envs``, ``params``); ``train``, also a key of the
  sweep's ``train`` section, whose value is then the rows' default (``expert``, ``bc_episodes``,
  ``bc_epochs``, ``eval_freq``); ``extra``, in the spec only where it is not the default, so that the
  specs, keys and digests of older configs stay as they were (``hyperparams``, ``frame_stack``,
  ``residual``, ``bc_value_warmup``, ``bc_log_std``, ``freeze_obs_stats``).
* **The sweep's own keys** (:data:`SWEEP_KEYS`): ``label``, ``start`` (``scratch``, ``bc``,
  ``dagger``), ``randomize``, ``observe_mode`` and ``dagger_iterations``, which training takes in other
  forms (env keywords, a DAgger run).
"""

from __future__ import annotations

import dataclasses
import inspect
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmarks.sweep.fields import check_fields, read_int, read_label, read_mapping, read_str
from benchmarks.sweep.starts import SPEC_STARTS
from mjs_env._checks import as_bool, as_float

__all__ = ["RESERVED_PARAMS", "SWEEP_KEYS", "TRAIN_SECTION_DEFAULTS", "AgentRun", "TrainKey", "check_params",
           "parse_agent", "read_train_key", "train_keys"]

SWEEP_KEYS = ("label", "start", "randomize", "observe_mode", "dagger_iterations")
"""the keys of an agent row that are no :class:`agents.train.TrainConfig` field"""
ROLES = ("spec", "train", "extra")
# Keyword arguments of the SB3 constructor that the training code sets itself: not hyperparameters.
RESERVED_PARAMS = ("env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model")
TRAIN_SECTION_DEFAULTS = {"eval_freq": 10_000}
"""defaults of the ``train`` section that differ from ``TrainConfig``'s: a sweep draws learning curves,
so it validates twice as often as a single ``mjs-ism train`` run"""


@dataclass(frozen=True)
class TrainKey:
    """One training key of an agent row: a :class:`agents.train.TrainConfig` field as a sweep spells it.

    Attributes
    ----------
    key : str
        The row's key, the training spec's key and the option's name (``eval_freq``).
    name : str
        The ``TrainConfig`` field (``validation_freq``).
    role : str
        ``spec``, ``train`` or ``extra`` (see the module docstring).
    default : Any
        The field's default.
    kind : type
        The field's plain type (``int`` of ``int | None``; ``str`` for an expert object).
    optional : bool
        None is a value of the field.
    low : int or None
        An int field's lower bound.
    """

    key: str
    name: str
    role: str
    default: Any
    kind: type
    optional: bool
    low: int | None


def _plain(annotation: Any) -> tuple[Any, bool]:
    """``(int, True)`` of ``int | None``, ``(annotation, False)`` of anything else."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        return (args[0] if len(args) == 1 else object), True
    return annotation, False


def train_keys() -> tuple[TrainKey, ...]:
    """The training keys of an agent row, in ``TrainConfig``'s field order (one list: its metadata)."""
    from agents.train import TrainConfig  # numpy and yaml only: no torch at import

    hints = typing.get_type_hints(TrainConfig)
    out = []
    for f in dataclasses.fields(TrainConfig):
        role = f.metadata.get("sweep")
        if role is None:
            continue
        if role not in ROLES:
            raise TypeError(f"TrainConfig.{f.name}: metadata 'sweep': expected one of {ROLES}, got {role!r}")
        kind, optional = _plain(hints[f.name])
        key = str(f.metadata.get("flag", f"--{f.name}")).removeprefix("--").replace("-", "_")
        out.append(TrainKey(key, f.name, role, f.default, str if kind is Any else kind, optional,
                            f.metadata.get("low")))
    return tuple(out)


def _hyperparams_path(value: Any, path: str, base: Path | None) -> str | None:
    """An agent's ``hyperparams`` file, relative to the config's folder, as an absolute path."""
    if value is None:
        return None
    p = Path(read_str(value, path))
    if not p.is_absolute():
        p = (base or Path.cwd()) / p
    if not p.is_file():
        raise FileNotFoundError(f"{path}: no file {str(p)!r} (paths are relative to the config file)")
    return str(p.resolve())


def _frame_stack(value: Any, path: str, base: Path | None) -> int:
    """The stack size as training checks it (one validator: :func:`agents.frame_stack.check_frame_stack`)."""
    from agents.frame_stack import check_frame_stack  # numpy only: no torch at import

    return check_frame_stack(value, path)


def _params(value: Any, path: str, base: Path | None) -> dict[str, Any]:
    return read_mapping(value, path)


# Keys read otherwise than by their type: a path relative to the config file, the one frame-stack check,
# a mapping of hyperparameters.
_READERS: dict[str, Callable[[Any, str, Path | None], Any]] = {
    "hyperparams": _hyperparams_path, "frame_stack": _frame_stack, "params": _params}


def read_train_key(k: TrainKey, value: Any, path: str, base: Path | None = None) -> Any:
    """``value`` of the training key ``k`` (at ``path`` of the config), checked as its field's type."""
    if k.key in _READERS:
        return _READERS[k.key](value, path, base)
    if value is None and k.optional:
        return None
    if k.kind is int:
        return read_int(value, path, k.low)
    if k.kind is float:
        return as_float(path, value)
    if k.kind is bool:
        return as_bool(path, value)
    if k.kind is str:
        return read_str(value, path)
    raise TypeError(f"{path}: the sweep cannot read a {k.kind.__name__} key")


@dataclass(frozen=True)
class AgentRun:
    """One row of ``train.agents``: an algorithm, how it starts, its budget and its training keys.

    Attributes
    ----------
    label : str
        Name in tables and folders (letters, digits, ``_ . + -``).
    start : str
        ``scratch`` (random initialization; with ``residual``, a residual on that baseline, PPO only),
        ``bc`` (behaviour cloning from ``expert`` first; PPO only) or ``dagger`` (a DAgger student of
        ``expert``, :mod:`agents.dagger`, then PPO from it if ``timesteps`` > 0; ``observe_mode: false``).
    train : mapping
        Every training key (:func:`train_keys`) by its key: the row's value, else the ``train``
        section's (role ``train``), else ``TrainConfig``'s default. ``timesteps`` may be 0 here:
        imitation only (``start: bc`` or ``dagger``); ``hyperparams`` is an absolute path; ``params``
        the hyperparameter overrides, in the format of ``agents/hyperparams/<algo>.yml``.
    given : frozenset of str
        The keys the row itself set.
    randomize : bool
        Train on randomized episodes (:data:`benchmarks.ship.RANDOMIZED_ENV_KWARGS` on top of the
        training scenario); the learning curve stays on the training scenario itself.
    observe_mode : bool
        False: the run's envs hide the mode (training, learning curve); such an agent is evaluated
        on the scenarios that hide it (``mode-hidden``) and is n/a on the others.
    dagger_iterations : int
        DAgger rounds after the first cloning (``start: dagger``).
    """

    label: str
    start: str
    train: Mapping[str, Any] = field(default_factory=dict)
    given: frozenset[str] = frozenset()
    randomize: bool = False
    observe_mode: bool = True
    dagger_iterations: int = 6

    @property
    def algo(self) -> str:
        return str(self.train["algo"])

    @property
    def timesteps(self) -> int:
        return int(self.train["timesteps"])


def check_params(algo: str, params: dict[str, Any], path: str, hyperparams: str | None = None) -> None:
    """Refuse hyperparameters that ``algo`` does not take, before any training starts.

    The overrides go through ``agents.hyperparameters.load_hyperparams`` (as in training), which splits off
    rl-zoo3's own keys and checks their values; what remains is passed to the SB3 constructor, so
    each remaining key must be one of its parameters. Needs torch and SB3 (imported here, lazily);
    without them no agent can train, and the check is left to the run.
    """
    if not params and hyperparams is None:
        return
    for key in RESERVED_PARAMS:
        if key in params:
            raise ValueError(f"{path}.{key}: set by the sweep (training seeds, envs, device), "
                             "not a hyperparameter; remove it")
    if "n_timesteps" in params:  # rl-zoo3's budget key would be silently overridden by timesteps
        raise ValueError(f"{path}.n_timesteps: the budget of a sweep's agent is its timesteps key, "
                         "not a hyperparameter; remove it")
    try:
        import stable_baselines3  # noqa: F401  # the RL extra, or no check

        from agents.hyperparameters import load_hyperparams
        from agents.load import algorithm_class
    except ImportError:  # the RL extra is missing: no training can run, the check is moot
        return
    try:
        hp = load_hyperparams(algo, hyperparams, overrides=params)
    except (ValueError, TypeError) as exc:
        raise (TypeError if isinstance(exc, TypeError) else ValueError)(f"{path}: {exc}") from exc
    cls = algorithm_class(algo)
    accepted = set(inspect.signature(cls.__init__).parameters) - {"self", "policy", *RESERVED_PARAMS}
    unknown = sorted(k for k in hp.algo_kwargs if k not in accepted and k in params)
    if unknown:
        raise ValueError(
            f"{path}: unknown hyperparameter(s) {unknown} for {algo} ({cls.__name__} takes "
            f"{sorted(accepted)}, plus rl-zoo3's n_timesteps, policy, n_envs, normalize, noise_type, "
            "noise_std)"
        )


def _check_start(run: AgentRun, path: str) -> None:
    """The combinations of start, algorithm, budget and agent keys that a run can carry out."""
    t, given = run.train, run.given
    if run.start in ("bc", "dagger") and run.algo != "ppo":
        what = "bc warm start" if run.start == "bc" else "dagger start"
        raise ValueError(f"{path}.start: the {what} is implemented for ppo only, got algo {run.algo!r}")
    if run.timesteps == 0 and run.start == "scratch":
        raise ValueError(f"{path}.timesteps: 0 is only meaningful with start: bc or dagger (imitation "
                         "only); got start 'scratch'")
    if run.start == "dagger" and run.observe_mode:
        raise ValueError(f"{path}.observe_mode: DAgger trains a student that does not see the mode; "
                         "expected observe_mode: false")
    for key in ("expert", "bc_episodes", "bc_epochs"):
        if key in given and run.start == "scratch":
            raise ValueError(f"{path}.{key}: only meaningful with start: bc or dagger, got start 'scratch'")
    if "dagger_iterations" in given and run.start != "dagger":
        raise ValueError(f"{path}.dagger_iterations: only meaningful with start: dagger, got start "
                         f"{run.start!r}")
    imitated_then_ppo = run.start in ("bc", "dagger") and run.timesteps > 0
    if "bc_log_std" in given and not imitated_then_ppo:
        raise ValueError(f"{path}.bc_log_std: PPO's log_std after cloning; only meaningful with start: bc "
                         "or dagger and timesteps > 0")
    if t["bc_value_warmup"] and not (imitated_then_ppo or (run.timesteps > 0 and t["residual"])):
        raise ValueError(f"{path}.bc_value_warmup: the critic's warm-up before PPO; only meaningful with "
                         "timesteps > 0 and start: bc or dagger, or a residual")
    if t["freeze_obs_stats"] and not (run.start == "dagger" and run.timesteps > 0):
        raise ValueError(f"{path}.freeze_obs_stats: keeps the DAgger student's statistics during PPO; "
                         "only meaningful with start: dagger and timesteps > 0")
    if t["bc_value_warmup"] >= max(run.timesteps, 1):
        raise ValueError(f"{path}.bc_value_warmup: expected fewer steps than timesteps "
                         f"({run.timesteps}), got {t['bc_value_warmup']}")
    if t["residual"] is not None:
        if run.algo != "ppo" or run.start != "scratch":
            raise ValueError(f"{path}.residual: a residual agent is a PPO agent that starts from its "
                             f"expert itself; expected algo ppo and start scratch, got {run.algo!r} "
                             f"and {run.start!r}")
        if t["frame_stack"] != 1:
            raise ValueError(f"{path}.residual: not with frame stacking; expected frame_stack 1, got "
                             f"{t['frame_stack']}")
    if run.start == "dagger" and run.randomize:
        raise ValueError(f"{path}.randomize: not implemented for a dagger start")


def parse_agent(data: Any, path: str, algos: tuple[str, ...], section: Mapping[str, Any],
                base: Path | None = None) -> AgentRun:
    """The :class:`AgentRun` of the row ``data`` at ``path`` (``train.agents[1]``).

    Parameters
    ----------
    data : mapping
        The row.
    path : str
        Its place in the config, for the messages.
    algos : tuple of str
        The algorithms training knows.
    section : mapping
        The ``train`` section's values of the keys of role ``train``, by key: the row's defaults.
    base : Path, optional
        The config file's folder (``hyperparams`` paths are relative to it).
    """
    keys = train_keys()
    d = read_mapping(data, path)
    check_fields(d, {*SWEEP_KEYS, *(k.key for k in keys)}, path)
    # null for a key the train section sets means the section's value: as if the row left it out
    d = {key: v for key, v in d.items() if v is not None or key not in section}
    algo = read_str(d.get("algo"), f"{path}.algo").lower()
    if algo not in algos:
        raise ValueError(f"{path}.algo: unknown algorithm {algo!r}; expected one of {list(algos)}")
    start = read_str(d.get("start", "scratch"), f"{path}.start")
    if start not in SPEC_STARTS:
        raise ValueError(f"{path}.start: expected one of {list(SPEC_STARTS)}, got {start!r}")
    if "timesteps" not in d:
        raise ValueError(f"{path}.timesteps: missing (env steps of RL training, an int >= 0)")
    train: dict[str, Any] = {"algo": algo, "timesteps": read_int(d["timesteps"], f"{path}.timesteps", 0)}
    for k in keys:
        if k.key in train:
            continue
        if k.key in d:
            train[k.key] = read_train_key(k, d[k.key], f"{path}.{k.key}", base)
        else:
            train[k.key] = section[k.key] if k.role == "train" else read_train_key(k, k.default, path, base)
    default_label = f"{'bc+' if start == 'bc' and train['timesteps'] else ''}{algo}"
    run = AgentRun(
        read_label(d.get("label", default_label), f"{path}.label"), start, train,
        given=frozenset(d),
        randomize=as_bool(f"{path}.randomize", d.get("randomize", False)),
        observe_mode=as_bool(f"{path}.observe_mode", d.get("observe_mode", True)),
        dagger_iterations=read_int(d.get("dagger_iterations", 6), f"{path}.dagger_iterations", 0),
    )
    _check_start(run, path)
    check_params(algo, train["params"], f"{path}.params", train["hyperparams"])
    return run
