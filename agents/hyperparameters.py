"""Hyperparameters in the rl-zoo3 YAML format.

One file per algorithm (``ppo.yml``, ``sac.yml``, ``td3.yml``), its top-level key the env id::

    MJS-ISM-v0:
      n_timesteps: !!float 3e5
      policy: 'MlpPolicy'
      n_envs: 8
      normalize: "{'norm_obs': True, 'norm_reward': True, 'gamma': 0.99}"
      learning_rate: lin_3e-4
      policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-2.0)"
      ...

so that ``rl_zoo3 train --algo ppo --env MJS-ISM-v0 --gym-packages mjs_env -conf
agents/hyperparams/ppo.yml`` reads the same file (checked with rl-zoo3 2.9.2; its ``-f`` is the log
folder, not the hyperparameters). The keys rl-zoo3 itself consumes (``n_timesteps``, ``policy``,
``n_envs``, ``normalize``, ``noise_type``, ``noise_std``) are split off here; everything else is passed to the
SB3 algorithm's constructor. ``policy_kwargs`` is a Python expression string, as in rl-zoo3,
evaluated with only ``dict``, ``nn`` (``torch.nn``), ``th`` (``torch``) and ``LayerNormReLU``
(:class:`agents.layers.LayerNormReLU`, ours: ``activation_fn=LayerNormReLU``) in scope.

Keys of ours, not rl-zoo3's: ``vec_env`` (``dummy``, ``subproc`` or ``batched``) names the training
VecEnv a recipe is meant for (``agents/hyperparams/ppo-fast.yml`` says ``batched``: its 256 envs are
stepped in one batched call, :mod:`agents.vec_env`). ``agents.train`` uses it unless its own
``vec_env`` is given; rl-zoo3 would pass it to the algorithm's constructor, which refuses it, so a file
with this key is for ``mjs-ism train`` only. So is ``reward_transform`` (``"log1p:1e4"``,
:mod:`agents.reward_transform`): the training reward the recipe is meant for, used unless
``agents.train``'s own ``reward_transform`` is given (``agents/hyperparams/sac-log.yml``, ``td3-log.yml``).
And ``expert_warmup`` (``"jump-lq:5000:0.1"``: expert, env steps, noise std; the algorithms of
:data:`OFF_POLICY` only): the first env steps act with that baseline plus Gaussian noise instead of
uniformly at random, and learning starts after them (:mod:`agents.expert_warmup`). And
``torch_threads`` (``ppo-fast.yml``: 2): torch's threads for the run, unless ``agents.train``'s own
``torch_threads`` is given.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.envs import VEC_ENVS
from mjs_env._checks import as_int
from mjs_env.yamlio import read_yaml

__all__ = [
    "ALGOS",
    "OFF_POLICY",
    "DEFAULT_HYPERPARAMS_DIR",
    "HyperParams",
    "linear_schedule",
    "load_hyperparams",
    "parse_env_kwargs",
    "parse_expert_warmup",
    "parse_normalize",
]

ALGOS = ("ppo", "sac", "td3", "tqc")
"""The algorithms of ``mjs-ism train``: SB3's PPO, SAC, TD3 and sb3-contrib's TQC (truncated quantile
critics: SAC with a distributional critic whose highest quantiles are dropped, against overestimation)."""
OFF_POLICY = ("sac", "td3", "tqc")
"""The algorithms of :data:`ALGOS` with a replay buffer."""
PRUNERS = ("median", "none")
"""The pruners of ``mjs-ism tune`` (:mod:`agents.tune`); here so that its parser needs no Optuna."""
DEFAULT_HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"

# Keys that rl-zoo3 consumes itself; every other key goes to the algorithm's constructor.
_ZOO_KEYS = {"n_timesteps", "policy", "n_envs", "normalize", "noise_type", "noise_std",
             "normalize_kwargs", "vec_env", "reward_transform", "expert_warmup", "torch_threads"}
# rl-zoo3 keys we do not implement: refuse them rather than ignore them silently.
_UNSUPPORTED = {"env_wrapper", "frame_stack", "callback", "vec_env_wrapper"}


@dataclass
class HyperParams:
    """Hyperparameters of one algorithm on one env, split the way the training code needs them.

    Attributes
    ----------
    algo : str
        One of :data:`ALGOS`.
    n_timesteps : int
        Default training budget (env steps, summed over the parallel envs).
    policy : str
        SB3 policy name (``"MlpPolicy"``).
    n_envs : int
        Number of parallel training envs.
    normalize : dict or None
        ``VecNormalize`` keyword arguments, or None for no normalization.
    algo_kwargs : dict
        Everything else, ready for the algorithm's constructor (``policy_kwargs`` evaluated,
        ``lin_*`` learning rates turned into schedules, action noise built for SAC/TD3).
    raw : dict
        The YAML entry as read, for the run record.
    vec_env : str or None
        The training VecEnv the file asks for (``vec_env`` key: dummy, subproc or batched); None when
        it names none (``agents.train`` then uses ``dummy``).
    reward_transform : str or None
        The training-reward transform the file asks for (``reward_transform`` key, e.g. ``"log1p:10000"``
        as :class:`agents.reward_transform.RewardTransform` writes it); None when it names none.
    expert_warmup : tuple of (str, int, float) or None
        ``(expert, steps, noise std)`` of the ``expert_warmup`` key (:func:`parse_expert_warmup`).
    torch_threads : int or None
        torch's intra-op threads for the run (``torch_threads`` key, >= 1; our key, not rl-zoo3's);
        None when the file names none (``agents.train`` then uses 1).
    """

    algo: str
    n_timesteps: int
    policy: str
    n_envs: int
    normalize: dict[str, Any] | None
    algo_kwargs: dict[str, Any]
    raw: dict[str, Any] = field(default_factory=dict)
    vec_env: str | None = None
    reward_transform: str | None = None
    expert_warmup: tuple[str, int, float] | None = None
    torch_threads: int | None = None


def parse_expert_warmup(value: Any, algo: str, where: str = "expert_warmup") -> tuple[str, int, float] | None:
    """``(expert, steps, noise std)`` of an ``expert_warmup`` spec ``"NAME:STEPS"`` or
    ``"NAME:STEPS:NOISE"`` (noise 0.1 when left out); None for None or ``"none"``.

    Raises
    ------
    ValueError
        A malformed spec, steps < 1, a negative noise, or an algorithm without a replay buffer.
    """
    if value is None or value == "none":
        return None
    parts = str(value).split(":") if isinstance(value, str) else []
    try:
        if len(parts) not in (2, 3) or not parts[0]:
            raise ValueError
        steps = int(parts[1])
        noise = float(parts[2]) if len(parts) == 3 else 0.1
    except ValueError:
        raise ValueError(f"{where}: expected 'EXPERT:STEPS' or 'EXPERT:STEPS:NOISE' (e.g. "
                         f"'jump-lq:5000:0.1'), got {value!r}") from None
    if steps < 1 or not noise >= 0:
        raise ValueError(f"{where}: expected steps >= 1 and a noise std >= 0, got {value!r}")
    if algo not in OFF_POLICY:
        raise ValueError(f"{where}: fills a replay buffer; expected algo one of {OFF_POLICY}, got {algo!r}")
    return parts[0], steps, noise


def linear_schedule(initial: float) -> Any:
    """A learning-rate schedule decaying linearly from ``initial`` to 0 (rl-zoo3's ``lin_<value>``)."""

    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    return schedule


def _eval_policy_kwargs(text: str) -> dict[str, Any]:
    import torch as th
    from torch import nn

    from agents.layers import LayerNormReLU

    scope = {"dict": dict, "nn": nn, "th": th, "LayerNormReLU": LayerNormReLU}
    try:
        value = eval(text, {"__builtins__": {}}, scope)  # noqa: S307
    except Exception as exc:  # a malformed string in a user's YAML file
        raise ValueError(f"policy_kwargs: could not evaluate {text!r}: {exc}") from exc
    if not isinstance(value, dict):
        raise TypeError(f"policy_kwargs: expected a dict expression, got {text!r}")
    return value


def parse_normalize(value: Any, extra: Any = None) -> dict[str, Any] | None:
    """``VecNormalize`` keywords from rl-zoo3's ``normalize`` (bool, dict or dict literal) and
    ``normalize_kwargs`` entries; None for no normalization."""
    if value is False or value is None:
        return None
    if value is True:
        kwargs: dict[str, Any] = {}
    elif isinstance(value, str):
        try:
            kwargs = ast.literal_eval(value)
        except (ValueError, SyntaxError) as exc:
            raise ValueError(f"normalize: expected a bool or a dict literal, got {value!r}") from exc
        if not isinstance(kwargs, dict):
            raise TypeError(f"normalize: expected a bool or a dict literal, got {value!r}")
    elif isinstance(value, dict):
        kwargs = dict(value)
    else:
        raise TypeError(f"normalize: expected a bool or a dict literal, got {value!r}")
    if extra:
        if not isinstance(extra, dict):
            raise TypeError(f"normalize_kwargs: expected a dict, got {extra!r}")
        kwargs.update(extra)
    return kwargs


def _hyperparams_file(source: str | Path | None, algo: str) -> Path:
    path = DEFAULT_HYPERPARAMS_DIR if source is None else Path(source)
    if path.is_dir():
        path = path / f"{algo}.yml"
    if not path.is_file():
        raise FileNotFoundError(f"hyperparameters: no file {path}")
    return path


def yaml_error(path: Any, exc: Any) -> str:
    """``"hyperparameters: PATH, line L, column C: not valid YAML (problem)"`` from a ``yaml.YAMLError``."""
    mark = getattr(exc, "problem_mark", None)
    where = f", line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    problem = getattr(exc, "problem", None) or str(exc)
    return f"hyperparameters: {path}{where}: not valid YAML ({problem})"


def load_hyperparams(algo: str, source: str | Path | None = None, env_id: str = "MJS-ISM-v0",
                     overrides: dict[str, Any] | None = None) -> HyperParams:
    """Read the hyperparameters of ``algo`` on ``env_id`` from an rl-zoo3 style YAML file.

    Parameters
    ----------
    algo : str
        One of :data:`ALGOS`.
    source : str, Path or None
        A YAML file, or a folder holding ``<algo>.yml`` (default: ``agents/hyperparams``).
    env_id : str
        The top-level key to read.
    overrides : dict, optional
        Entries replacing those of the file (same format as the file), applied before parsing.

    Returns
    -------
    HyperParams
    """
    if algo not in ALGOS:
        raise ValueError(f"algo: expected one of {ALGOS}, got {algo!r}")
    path = _hyperparams_file(source, algo)
    # the file and line of a syntax error, not a traceback
    data = read_yaml(path, lambda f: FileNotFoundError(f"hyperparameters: no file {f}"),
                     lambda f, exc: ValueError(yaml_error(f, exc)))
    if not isinstance(data, dict) or env_id not in data:
        keys = list(data) if isinstance(data, dict) else []
        raise ValueError(f"hyperparameters: {path} has no entry {env_id!r} (found {keys})")
    raw = dict(data[env_id] or {})
    raw.update(overrides or {})
    bad = sorted(set(raw) & _UNSUPPORTED)
    if bad:
        raise ValueError(f"hyperparameters: keys {bad} in {path} are not supported by agents.train")

    n_timesteps = int(float(raw.get("n_timesteps", 1e5)))
    n_envs = int(raw.get("n_envs", 1))
    if n_envs < 1:
        raise ValueError(f"n_envs: expected an int >= 1, got {n_envs}")
    normalize = parse_normalize(raw.get("normalize", False), raw.get("normalize_kwargs"))
    kwargs = {k: v for k, v in raw.items() if k not in _ZOO_KEYS}
    if isinstance(kwargs.get("policy_kwargs"), str):
        kwargs["policy_kwargs"] = _eval_policy_kwargs(kwargs["policy_kwargs"])
    for key in ("learning_rate", "clip_range"):
        value = kwargs.get(key)
        if isinstance(value, str):
            if not value.startswith("lin_"):
                raise ValueError(f"{key}: expected a float or 'lin_<float>', got {value!r}")
            kwargs[key] = linear_schedule(float(value[4:]))
    for key in ("learning_rate", "gamma", "gae_lambda", "ent_coef", "vf_coef", "max_grad_norm",
                "tau", "target_policy_noise", "target_noise_clip"):
        if isinstance(kwargs.get(key), int):
            kwargs[key] = float(kwargs[key])
    for key in ("buffer_size", "learning_starts", "batch_size", "n_steps", "n_epochs"):
        if key in kwargs:
            kwargs[key] = int(float(kwargs[key]))
    noise_type = raw.get("noise_type")
    if noise_type is not None:
        kwargs["action_noise"] = (noise_type, float(raw.get("noise_std", 0.1)))
    vec_env = raw.get("vec_env")
    if vec_env is not None and vec_env not in VEC_ENVS:
        raise ValueError(f"vec_env: expected one of {VEC_ENVS} in {path}, got {vec_env!r}")
    transform = raw.get("reward_transform")
    if transform is not None:
        from agents.reward_transform import RewardTransform

        try:
            transform = str(RewardTransform.parse(transform))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{exc} (in {path})") from exc
    warmup = parse_expert_warmup(raw.get("expert_warmup"), algo, f"expert_warmup (in {path})")
    threads = raw.get("torch_threads")
    if threads is not None:
        threads = as_int(f"torch_threads (in {path})", threads, 1)
    return HyperParams(algo, n_timesteps, str(raw.get("policy", "MlpPolicy")), n_envs, normalize,
                       kwargs, raw, vec_env, transform, warmup, threads)


def make_action_noise(spec: tuple[str, float] | None, n_actions: int) -> Any:
    """SB3 action noise for rl-zoo3's ``noise_type`` (normal, ornstein-uhlenbeck) and ``noise_std``."""
    if spec is None:
        return None
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    kind, std = spec
    mean, sigma = np.zeros(n_actions), std * np.ones(n_actions)
    if kind == "normal":
        return NormalActionNoise(mean, sigma)
    if kind == "ornstein-uhlenbeck":
        return OrnsteinUhlenbeckActionNoise(mean, sigma)
    raise ValueError(f"noise_type: expected 'normal' or 'ornstein-uhlenbeck', got {kind!r}")


def parse_env_kwargs(items: list[str] | None) -> dict[str, Any]:
    """Parse ``key=value`` strings (values as Python literals, else plain strings), as rl-zoo3 does.

    >>> parse_env_kwargs(["disturbance='sinusoid'", "x0_range=5", "y_h_range=(20, 40)", "observation=output"])
    {'disturbance': 'sinusoid', 'x0_range': 5, 'y_h_range': (20, 40), 'observation': 'output'}
    """
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise ValueError(f"--env-kwargs: expected key=value, got {item!r}")
        try:
            out[key] = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            out[key] = text  # a bare word such as observation=output
    return out
