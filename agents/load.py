"""Load a trained agent as a policy with the project's predict interface.

:func:`load_policy` turns a training run folder, a model zip or a shipped name (``ppo-pretrained``)
into an :class:`SB3Policy`: ``predict(observation, state=None, episode_start=None,
deterministic=True) -> (action, state)`` on raw env observations, the run's ``VecNormalize``
observation statistics applied inside, so that the comparison code treats RL agents exactly like
the model-based baselines.

File conventions (written by :mod:`agents.train` and :mod:`agents.bc`): next to every ``X.zip`` the
observation statistics are ``X_vecnormalize.pkl``; SB3 checkpoints ``rl_model_<N>_steps.zip`` use
``rl_model_vecnormalize_<N>_steps.pkl``. A run folder holds ``best_model.zip`` (best on the
validation seeds) and ``model.zip`` (the last one); the folder loads ``best_model.zip`` if present.
"""

from __future__ import annotations

import json
import pickle
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["PRETRAINED_DIR", "SB3Policy", "load_policy", "pretrained_names", "resolve_model_files"]

PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"
_CKPT = re.compile(r"^(?P<prefix>.+)_(?P<steps>\d+)_steps$")


def pretrained_names() -> list[str]:
    """Names of the models shipped in ``agents/pretrained`` (usable as ``load_policy(name)``)."""
    return sorted(p.stem for p in PRETRAINED_DIR.glob("*.zip"))


def stats_path_for(model_path: Path) -> Path:
    """Where the ``VecNormalize`` statistics of ``model_path`` live (they may not exist)."""
    m = _CKPT.match(model_path.stem)
    if m:
        return model_path.with_name(f"{m['prefix']}_vecnormalize_{m['steps']}_steps.pkl")
    return model_path.with_name(f"{model_path.stem}_vecnormalize.pkl")


def resolve_model_files(path_or_name: str | Path) -> tuple[Path, Path | None]:
    """The model zip and its ``VecNormalize`` statistics (None if the run used none).

    Raises
    ------
    FileNotFoundError
        If nothing loadable is found; the message lists the shipped names.
    """
    p = Path(path_or_name)
    shipped = PRETRAINED_DIR / f"{path_or_name}.zip"
    if not p.exists() and isinstance(path_or_name, str) and shipped.is_file():
        p = shipped
    if p.is_dir():
        for stem in ("best_model", "model"):
            if (p / f"{stem}.zip").is_file():
                p = p / f"{stem}.zip"
                break
        else:
            raise FileNotFoundError(f"load_policy: no best_model.zip or model.zip in folder {p}")
    elif not p.is_file() and p.with_suffix(".zip").is_file():
        p = p.with_suffix(".zip")
    if not p.is_file():
        raise FileNotFoundError(
            f"load_policy: no model at {str(path_or_name)!r}: expected a run folder, a .zip file or "
            f"one of the shipped names {pretrained_names()}"
        )
    stats = stats_path_for(p)
    return p, (stats if stats.is_file() else None)


def _algo_of(model_path: Path) -> Any:
    """The SB3 class that saved ``model_path``, read from the zip's metadata (no trial loading)."""
    from stable_baselines3 import PPO, SAC, TD3

    try:
        with zipfile.ZipFile(model_path) as zf:
            data = json.loads(zf.read("data"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError) as exc:
        raise ValueError(f"load_policy: {model_path} is not a stable-baselines3 model zip") from exc
    module = str(data.get("policy_class", {}).get("__module__", ""))
    for name, cls in (("ppo", PPO), ("sac", SAC), ("td3", TD3), ("common.policies", PPO)):
        if f"stable_baselines3.{name}" in module:
            return cls
    raise ValueError(f"load_policy: {model_path} was saved by an unsupported algorithm ({module!r})")


class SB3Policy:
    """A trained SB3 model behind the project's policy interface (memoryless: ``state`` is None).

    Parameters
    ----------
    model : stable_baselines3 BaseAlgorithm
        The trained agent.
    obs_mean, obs_var : ndarray or None
        ``VecNormalize`` observation statistics; None if the agent saw raw observations.
    clip_obs, epsilon : float
        ``VecNormalize``'s clipping bound and variance offset.
    source : str
        Where the model came from (for reports).

    Notes
    -----
    It reads only the observation. Actions are in the env's normalized units, clipped to [-1, 1].
    """

    def __init__(self, model: Any, obs_mean: NDArray[Any] | None = None,
                 obs_var: NDArray[Any] | None = None, clip_obs: float = 10.0, epsilon: float = 1e-8,
                 source: str = "") -> None:
        self.model = model
        self.obs_mean = None if obs_mean is None else np.asarray(obs_mean, dtype=np.float64)
        self.obs_var = None if obs_var is None else np.asarray(obs_var, dtype=np.float64)
        self.clip_obs = float(clip_obs)
        self.epsilon = float(epsilon)
        self.source = source
        self.obs_dim = int(np.prod(model.observation_space.shape))
        self.action_dim = int(np.prod(model.action_space.shape))

    def normalize(self, observation: NDArray[Any]) -> NDArray[np.float32]:
        """The observation as the network saw it in training (``VecNormalize.normalize_obs``)."""
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim not in (1, 2) or obs.shape[-1] != self.obs_dim:
            raise ValueError(f"observation: expected ({self.obs_dim},) or (n_envs, {self.obs_dim}), "
                             f"got {obs.shape}")
        if self.obs_mean is not None and self.obs_var is not None:
            obs = np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon),
                          -self.clip_obs, self.clip_obs)
        return obs.astype(np.float32)

    def predict(self, observation: NDArray[Any], state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[NDArray[np.float32], None]:
        """Action(s) for raw observation(s): shape (p,) for one observation, (n_envs, p) for a batch."""
        action, _ = self.model.predict(self.normalize(observation), deterministic=deterministic)
        return np.asarray(action, dtype=np.float32), None

    def __repr__(self) -> str:
        return f"SB3Policy({type(self.model).__name__}, source={self.source!r})"


def load_obs_stats(stats_path: Path) -> tuple[NDArray[Any], NDArray[Any], float, float] | None:
    """``(mean, var, clip_obs, epsilon)`` from a saved ``VecNormalize``, None if it did not normalize obs."""
    with open(stats_path, "rb") as fh:
        vn = pickle.load(fh)  # the VecNormalize object without its venv (SB3's own format)
    if not getattr(vn, "norm_obs", False):
        return None
    return (np.asarray(vn.obs_rms.mean), np.asarray(vn.obs_rms.var), float(vn.clip_obs),
            float(vn.epsilon))


def load_policy(path_or_name: str | Path, config: Any = None, device: str = "cpu") -> SB3Policy:
    """Load a saved agent as a policy with the SB3 predict interface, normalization applied.

    Parameters
    ----------
    path_or_name : str or Path
        A run folder written by ``agents.train`` (loads ``best_model.zip``, else ``model.zip``), a
        model ``.zip`` (its ``*_vecnormalize.pkl`` is picked up next to it), or a shipped name from
        :func:`pretrained_names` such as ``"ppo-pretrained"``.
    config : mjs_env.EnvConfig, optional
        If given, the model's observation and action sizes are checked against it.
    device : str
        Torch device (``"cpu"``).

    Returns
    -------
    SB3Policy
        ``predict(observation, state=None, episode_start=None, deterministic=True)``.
    """
    import torch

    torch.set_num_threads(1)
    model_path, stats_path = resolve_model_files(path_or_name)
    cls = _algo_of(model_path)
    model = cls.load(model_path, device=device)
    stats = load_obs_stats(stats_path) if stats_path is not None else None
    mean, var, clip_obs, eps = stats if stats is not None else (None, None, 10.0, 1e-8)
    policy = SB3Policy(model, mean, var, clip_obs, eps, source=str(model_path))
    if config is not None:
        obs_dim, p = int(config.obs_dim), int(config.plant.n_inputs)
        if (policy.obs_dim, policy.action_dim) != (obs_dim, p):
            raise ValueError(
                f"load_policy: {model_path} expects observations of size {policy.obs_dim} and actions "
                f"of size {policy.action_dim}; the env config has {obs_dim} and {p}"
            )
    return policy
