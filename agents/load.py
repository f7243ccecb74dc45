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

rl-zoo3 runs (``logs/<algo>/<env>_<k>/``: ``<env>.zip``, ``best_model.zip``, checkpoints, and the
statistics in ``<env>/vecnormalize.pkl`` beside ``<env>/config.yml``) load as they are: a folder
loads ``best_model.zip``, else ``model.zip``, else the one ``X.zip`` that has an ``X/`` folder, and the
statistics are looked for, in order, at ``X_vecnormalize.pkl`` (also the checkpoint name),
``vecnormalize.pkl`` beside the zip, ``X/vecnormalize.pkl`` and ``*/vecnormalize.pkl`` (one only).

Never scored on the wrong inputs. When no statistics are found, the run's record decides: our
``run.json`` (its hyperparameters' ``normalize``; behaviour-cloning runs always normalize) or
rl-zoo3's ``config.yml``; without a record, the model's own saved state (SB3 keeps the last
observation the network saw and the raw one: they differ under normalization). A model trained
with normalization whose statistics are missing is refused (:class:`MissingNormalizationError`);
one trained without loads on raw observations; one about which nothing tells (``learn`` never ran
and no record) loads on raw observations with a warning. ``stats=PATH`` / ``stats=None`` choose
explicitly. Models saved by
sb3-contrib load with the matching class when ``sb3_contrib`` is importable (``RecurrentPPO``'s
hidden state is threaded through ``predict``'s ``state`` / ``episode_start``, as
:func:`agents.evaluation.rollout` and ``benchmarks.compare`` pass them); without it, or for an
algorithm whose actions are not continuous, they are refused with the reason.

Frame-stacked agents (trained with ``frame_stack`` k > 1, :mod:`agents.frame_stack`) load as a
:class:`agents.frame_stack.FrameStackPolicy` around the :class:`SB3Policy`: it takes the env's plain
observations and rebuilds the stack in ``predict``'s ``state``. The stack size is read from the run
record (``run.json``'s ``frame_stack``) or from a shipped model's card (``NAME.json`` beside
``NAME.zip``); absent from both, it is 1.
"""

from __future__ import annotations

import json
import pickle
import re
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

__all__ = ["algo_of", "algorithm_class", "CHECKPOINT_STEM", "current_policy", "find_stats", "frame_stack_of",
           "load_model", "load_policy", "MissingNormalizationError", "PRETRAINED_DIR", "pretrained_names",
           "residual_of", "resolve_model_files", "SB3Policy", "trained_with_normalization", "training_record"]

PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"

# SB3 2.x, loading an off-policy model trained with n-step returns: the saved model's replay buffer
# class is the NStepReplayBuffer SB3 chose itself (n_steps in its kwargs), yet _setup_model warns that
# n_steps "is ignored because a custom replay_buffer_class was passed". It is not ignored.
_NSTEP_ON_LOAD = r"`n_steps=\d+` is ignored because a custom `replay_buffer_class` \(`NStepReplayBuffer`\)"


def load_model(cls: Any, path: str | Path, **kwargs: Any) -> Any:
    """``cls.load(path, **kwargs)`` without SB3's misleading "n_steps is ignored" warning for a model
    that was trained with n-step returns (every other warning passes)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=_NSTEP_ON_LOAD, category=UserWarning)
        return cls.load(str(path), **kwargs)


CHECKPOINT_STEM = re.compile(r"^(?P<prefix>.+)_(?P<steps>\d+)_steps$")
"""The stem of an SB3 ``CheckpointCallback`` file, ``<prefix>_<steps>_steps`` (groups: prefix, steps)."""


def pretrained_names() -> list[str]:
    """Names of the models shipped in ``agents/pretrained`` (usable as ``load_policy(name)``)."""
    return sorted(p.stem for p in PRETRAINED_DIR.glob("*.zip"))


def stats_path_for(model_path: Path) -> Path:
    """Where the ``VecNormalize`` statistics of ``model_path`` live (they may not exist)."""
    m = CHECKPOINT_STEM.match(model_path.stem)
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
            zoo = sorted(z for z in p.glob("*.zip") if (p / z.stem).is_dir())  # rl-zoo3: <env>.zip + <env>/
            if len(zoo) != 1:
                raise FileNotFoundError(f"load_policy: no best_model.zip or model.zip in folder {p} (nor "
                                        "one rl-zoo3 <env>.zip beside its <env>/ folder)")
            p = zoo[0]
    elif not p.is_file() and p.with_suffix(".zip").is_file():
        p = p.with_suffix(".zip")
    if not p.is_file():
        raise FileNotFoundError(
            f"load_policy: no model at {str(path_or_name)!r}: expected a run folder, a .zip file or "
            f"one of the shipped names {pretrained_names()}"
        )
    return p, find_stats(p)


def _stats_candidates(model_path: Path) -> list[Path]:
    d = model_path.parent
    return [stats_path_for(model_path), d / "vecnormalize.pkl", d / model_path.stem / "vecnormalize.pkl"]


def find_stats(model_path: Path) -> Path | None:
    """The ``VecNormalize`` statistics of ``model_path`` (our layout, then rl-zoo3's), None if none.

    Raises ValueError if several subfolders hold a ``vecnormalize.pkl`` and none is the model's own.
    """
    for c in _stats_candidates(model_path):
        if c.is_file():
            return c
    found = sorted(model_path.parent.glob("*/vecnormalize.pkl"))
    if len(found) > 1:
        raise ValueError(f"load_policy: several statistics beside {model_path} ({[str(f) for f in found]}); "
                         "pass stats=PATH to choose")
    return found[0] if found else None


class _ZooLoader(yaml.SafeLoader):
    """Safe YAML loader that also reads rl-zoo3's ``config.yml`` (an OrderedDict of (key, value) pairs)."""


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict[str, Any]:
    # The tag's argument list holds one list of [key, value] pairs.
    if not isinstance(node, yaml.SequenceNode) or not node.value:
        return {}
    pairs = loader.construct_sequence(node.value[0], deep=True)
    return {str(k): v for k, v in pairs}


_ZooLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict)


def _normalizes(value: Any, extra: Any = None) -> bool:
    from agents.hyperparameters import parse_normalize

    kwargs = parse_normalize(value, extra)
    return kwargs is not None and bool(kwargs.get("norm_obs", True))


def _normalization_from_sb3_data(model_path: Path) -> bool | None:
    """What the model's own saved state says: SB3 keeps the last observation the network saw
    (``_last_obs``) and, when it has it, the raw one (``_last_original_obs``). Equal: raw
    observations; different: normalized ones; ``_last_obs`` unset (``learn`` never ran): unknown.

    Off-policy algorithms (SAC, TD3, DDPG, TQC: they save a ``replay_buffer_class``) without
    ``VecNormalize`` keep ``_last_original_obs`` one step behind ``_last_obs``, so there "different"
    says nothing: raw observations when one exceeds ``VecNormalize``'s default clip (10), else unknown."""
    from stable_baselines3.common.save_util import json_to_data

    try:
        with zipfile.ZipFile(model_path) as zf:
            raw = json.loads(zf.read("data"))
        data = json_to_data(json.dumps({k: raw.get(k) for k in ("_last_obs", "_last_original_obs")}))
        off_policy = "replay_buffer_class" in raw
    except Exception:  # noqa: BLE001 - unreadable state says nothing either way
        return None
    seen, original = data.get("_last_obs"), data.get("_last_original_obs")
    if not isinstance(seen, np.ndarray):
        return None
    if original is None:  # on-policy algorithms keep the raw observation only under VecNormalize
        return False
    if not isinstance(original, np.ndarray) or seen.shape != original.shape:
        return None
    if np.array_equal(seen.astype(np.float64), original.astype(np.float64)):
        return False
    if off_policy:  # one step behind without VecNormalize (see above)
        return False if float(np.max(np.abs(seen))) > 10.0 else None
    return True


def trained_with_normalization(model_path: Path) -> tuple[bool | None, str]:
    """Whether the run of ``model_path`` normalized observations, and what says so.

    The run record first (our ``run.json``, rl-zoo3's ``config.yml``), then the model's own saved
    last observations; ``(None, "")`` when nothing tells (a model whose ``learn`` never ran, without
    a record).
    """
    model_path = Path(model_path)
    for d in (model_path.parent, model_path.parent.parent):  # the run folder, or checkpoints/ within it
        run = d / "run.json"
        if run.is_file():
            try:
                record = json.loads(run.read_text())
                if record.get("algo") == "bc":
                    return True, str(run)
                hp = record.get("hyperparams") or {}
                return _normalizes(hp.get("normalize", False), hp.get("normalize_kwargs")), str(run)
            except (ValueError, TypeError, AttributeError):
                continue
    for config_yml in [model_path.parent / model_path.stem / "config.yml",
                       *sorted(model_path.parent.glob("*/config.yml"))]:
        if config_yml.is_file():
            try:
                hp = yaml.load(config_yml.read_text(), Loader=_ZooLoader)  # noqa: S506 - safe subclass
                return _normalizes(hp.get("normalize", False), hp.get("normalize_kwargs")), str(config_yml)
            except (yaml.YAMLError, ValueError, TypeError, AttributeError):
                continue
    normalized = _normalization_from_sb3_data(model_path)
    if normalized is not None:
        return normalized, f"the model's saved last observations ({model_path.name})"
    return None, ""


class MissingNormalizationError(FileNotFoundError):
    """A model whose ``VecNormalize`` statistics are missing and may not be scored without them.

    Attributes
    ----------
    model_path : Path
    looked_for : list of Path
        The places searched for the statistics.
    record : str
        What says the model was trained with normalization (a run record, or the model's own data).
    """

    def __init__(self, model_path: Path, looked_for: list[Path], record: str) -> None:
        self.model_path, self.looked_for, self.record = model_path, looked_for, record
        where = ", ".join(str(p) for p in looked_for)
        super().__init__(f"load_policy: {model_path}: it was trained with VecNormalize (per {record}) but "
                         f"its statistics are missing (looked for {where}); on raw observations its scores "
                         "would be wrong. Pass stats=PATH (or stats=None to override; on the command line "
                         "--no-normalization-check)")


# sb3-contrib policy modules -> (class name, memoryless?). Discrete-action algorithms are refused.
_CONTRIB = (("sb3_contrib.common.recurrent", "RecurrentPPO"), ("sb3_contrib.tqc", "TQC"),
            ("sb3_contrib.ars", "ARS"), ("sb3_contrib.crossq", "CrossQ"), ("sb3_contrib.trpo", "TRPO"))


def algorithm_class(algo: str) -> Any:
    """The class that trains ``algo`` (one of :data:`agents.hyperparameters.ALGOS`): SB3's PPO, SAC or
    TD3, or sb3-contrib's TQC."""
    from stable_baselines3 import PPO, SAC, TD3

    from agents.hyperparameters import ALGOS

    if algo == "tqc":
        from sb3_contrib import TQC

        return TQC
    classes = {"ppo": PPO, "sac": SAC, "td3": TD3}
    if algo not in classes:
        raise ValueError(f"algo: expected one of {ALGOS}, got {algo!r}")
    return classes[algo]


def algo_of(model_path: Path) -> Any:
    """The SB3 (or sb3-contrib) class that saved ``model_path``, read from the zip's metadata."""
    try:
        with zipfile.ZipFile(model_path) as zf:
            data = json.loads(zf.read("data"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError) as exc:
        raise ValueError(f"load_policy: {model_path} is not a stable-baselines3 model zip") from exc
    module = str(data.get("policy_class", {}).get("__module__", ""))
    if module.startswith("sb3_contrib"):
        for prefix, name in _CONTRIB:
            if module.startswith(prefix):
                try:
                    import sb3_contrib
                except ImportError as exc:
                    raise ValueError(f"load_policy: {model_path} was saved by sb3-contrib's {name} "
                                     f"({module!r}); install sb3-contrib to load it") from exc
                return getattr(sb3_contrib, name)
        raise ValueError(f"load_policy: {model_path} was saved by an sb3-contrib algorithm this env cannot "
                         f"run ({module!r}: discrete actions or unknown); MJS-ISM-v0 has continuous actions")
    for name, algo in (("ppo", "ppo"), ("sac", "sac"), ("td3", "td3"), ("common.policies", "ppo")):
        if f"stable_baselines3.{name}" in module:
            return algorithm_class(algo)
    raise ValueError(f"load_policy: {model_path} was saved by an unsupported algorithm ({module!r})")


class SB3Policy:
    """A trained SB3 model behind the project's policy interface.

    Memoryless models return ``state`` None. A recurrent one (sb3-contrib's ``RecurrentPPO``:
    ``stateful`` True) receives and returns its hidden state; callers pass ``state`` back and
    ``episode_start`` True on each episode's first step, as SB3's ``evaluate_policy`` does.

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
        self.stateful = type(model).__name__ == "RecurrentPPO"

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
                deterministic: bool = True) -> tuple[NDArray[np.float32], Any]:
        """Action(s) for raw observation(s): shape (p,) for one observation, (n_envs, p) for a batch."""
        if self.stateful:
            action, state = self.model.predict(self.normalize(observation), state=state,
                                               episode_start=episode_start, deterministic=deterministic)
            return np.asarray(action, dtype=np.float32), state
        action, _ = self.model.predict(self.normalize(observation), deterministic=deterministic)
        return np.asarray(action, dtype=np.float32), None

    def __repr__(self) -> str:
        return f"SB3Policy({type(self.model).__name__}, source={self.source!r})"


def current_policy(model: Any, frame_stack: int = 1, residual_expert: Any = None) -> Any:
    """The model being trained behind the project's ``predict`` interface, as it acts in its envs now.

    Its training env's current ``VecNormalize`` observation statistics (copied), then the env stack's
    other layers on the policy's side: a frame stack of ``frame_stack`` observations
    (:class:`agents.frame_stack.FrameStackPolicy`) and a residual on ``residual_expert`` (an expert
    policy object: :class:`agents.residual.ResidualPolicy`), so that episodes of the plain env score it
    as the training stack would (:class:`agents.callbacks.ValidationCallback`, ``mjs-ism tune``).
    """
    from agents.frame_stack import FrameStackPolicy, check_frame_stack

    k = check_frame_stack(frame_stack)
    if k > 1 and residual_expert is not None:
        raise ValueError(f"frame_stack: a residual agent acts on single observations, got frame_stack {k}")
    vn = model.get_vec_normalize_env()
    policy: Any = (SB3Policy(model) if vn is None or not vn.norm_obs else
                   SB3Policy(model, vn.obs_rms.mean.copy(), vn.obs_rms.var.copy(), vn.clip_obs, vn.epsilon))
    if k > 1:
        policy = FrameStackPolicy(policy, k, policy.obs_dim // k)
    if residual_expert is not None:
        from agents.residual import ResidualPolicy

        policy = ResidualPolicy(residual_expert, policy)
    return policy


def load_obs_stats(stats_path: Path) -> tuple[NDArray[Any], NDArray[Any], float, float] | None:
    """``(mean, var, clip_obs, epsilon)`` from a saved ``VecNormalize``, None if it did not normalize obs."""
    with open(stats_path, "rb") as fh:
        vn = pickle.load(fh)  # the VecNormalize object without its venv (SB3's own format)
    if not getattr(vn, "norm_obs", False):
        return None
    return (np.asarray(vn.obs_rms.mean), np.asarray(vn.obs_rms.var), float(vn.clip_obs),
            float(vn.epsilon))


def training_record(model_path: str | Path) -> tuple[dict[str, Any], Path] | None:
    """The record of how ``model_path`` was trained, and the file it came from (None if none is found).

    Looked for in the run record (``run.json`` of the model's folder or the one above, for
    checkpoints) and then in a shipped model's card (``X.json`` beside ``X.zip``). A file that is not
    a JSON object is skipped.
    """
    model_path = Path(model_path)
    candidates = [model_path.parent / "run.json", model_path.parent.parent / "run.json",
                  model_path.with_suffix(".json")]
    for path in candidates:
        if not path.is_file():
            continue
        try:
            record = json.loads(path.read_text())
        except ValueError:
            continue
        if isinstance(record, dict):
            return record, path
    return None


def frame_stack_of(model_path: Path) -> tuple[int, str]:
    """The stack size ``model_path`` was trained with and what says so (``(1, "")`` if nothing does):
    the ``frame_stack`` of its :func:`training_record` (1 where a ``run.json`` does not name one)."""
    from agents.frame_stack import check_frame_stack

    found = training_record(model_path)
    if found is None:
        return 1, ""
    record, path = found
    if "frame_stack" in record or path.name == "run.json":
        return check_frame_stack(record.get("frame_stack", 1), f"{path}: frame_stack"), str(path)
    return 1, ""


def _with_frame_stack(policy: SB3Policy, model_path: Path, frame_stack: int | str) -> Any:
    """``policy`` itself, or a :class:`agents.frame_stack.FrameStackPolicy` around it (k > 1)."""
    from agents.frame_stack import FrameStackPolicy, check_frame_stack

    k, record = frame_stack_of(model_path) if frame_stack == "auto" else (check_frame_stack(frame_stack), "")
    if k == 1:
        return policy
    said = record or "the caller"
    if policy.stateful:
        raise ValueError(f"load_policy: {model_path} is recurrent; frame_stack {k} (per {said}) applies to "
                         "memoryless models only")
    if policy.obs_dim % k:
        raise ValueError(f"load_policy: {model_path} takes observations of size {policy.obs_dim}, not a "
                         f"multiple of frame_stack {k} (per {said})")
    return FrameStackPolicy(policy, k, policy.obs_dim // k)


def load_policy(path_or_name: str | Path, config: Any = None, device: str = "cpu",
                stats: str | Path | None = "auto", frame_stack: int | str = "auto",
                check_normalization: bool = True) -> Any:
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
    stats : "auto", path or None
        ``"auto"``: the saved ``VecNormalize`` statistics found next to the model (see the module
        notes; a model trained with normalization, or of unknown training, without them raises
        :class:`MissingNormalizationError`). A path: those statistics. None: raw observations.
    check_normalization : bool
        False: with ``stats="auto"``, a model said to be trained with normalization whose statistics
        are missing is loaded on raw observations with a ``UserWarning`` instead of refused (the
        override for a record that is wrong; ``mjs-ism compare --no-normalization-check``).

    Returns
    -------
    SB3Policy or agents.residual.ResidualPolicy
        ``predict(observation, state=None, episode_start=None, deterministic=True)``. A residual run
        (its ``run.json`` names an expert under ``"residual"``) gives the expert plus the residual
        (:func:`residual_of`).
    """
    import torch

    torch.set_num_threads(1)
    model_path, stats_path = resolve_model_files(path_or_name)
    if stats is None:
        stats_path = None
    elif not (isinstance(stats, str) and stats == "auto"):
        stats_path = Path(stats)
        if not stats_path.is_file():
            raise FileNotFoundError(f"stats: no file {stats_path}")
    elif stats_path is None:
        normalized, record = trained_with_normalization(model_path)
        if normalized and check_normalization:
            looked = [*_stats_candidates(model_path), model_path.parent / "*" / "vecnormalize.pkl"]
            raise MissingNormalizationError(model_path, looked, record)
        if normalized:
            warnings.warn(f"load_policy: {model_path}: trained with VecNormalize per {record}, but its "
                          "statistics are missing; scored on raw observations as asked "
                          "(check_normalization=False, --no-normalization-check)", UserWarning, stacklevel=2)
        if normalized is None:
            warnings.warn(f"load_policy: {model_path} has no VecNormalize statistics and nothing says how it "
                          "was trained (no run.json or rl-zoo3 config.yml; its learn() never ran, e.g. a "
                          "behaviour-cloned model, which needs its statistics): using raw observations. "
                          "Pass stats=PATH or stats=None to choose", UserWarning, stacklevel=2)
    model = load_model(algo_of(model_path), model_path, device=device)
    obs_stats = load_obs_stats(stats_path) if stats_path is not None else None
    mean, var, clip_obs, eps = obs_stats if obs_stats is not None else (None, None, 10.0, 1e-8)
    policy = _with_frame_stack(SB3Policy(model, mean, var, clip_obs, eps, source=str(model_path)),
                               model_path, frame_stack)
    if config is not None:
        obs_dim, p = int(config.obs_dim), int(config.plant.n_inputs)
        if (policy.obs_dim, policy.action_dim) != (obs_dim, p):
            raise ValueError(
                f"load_policy: {model_path} expects observations of size {policy.obs_dim} and actions "
                f"of size {policy.action_dim}; the env config has {obs_dim} and {p}"
            )
    return residual_of(policy, model_path, config)


def residual_of(policy: SB3Policy, model_path: Path, config: Any = None) -> Any:
    """``policy`` itself, or, if its run record names a residual expert, that expert plus ``policy``.

    The record is the ``run.json`` of the model's run folder (or of the folder above, for a
    checkpoint). The expert is built for ``config`` if given, else for the nominal configuration of the
    env the run trained on (``gym.make(ENV_ID, **record["env_kwargs"])``).
    """
    record: dict[str, Any] = {}
    for d in (model_path.parent, model_path.parent.parent):  # the run folder, or checkpoints/ within it
        if (d / "run.json").is_file():
            try:
                record = json.loads((d / "run.json").read_text())
            except ValueError:
                record = {}
            break
    name = record.get("residual") if isinstance(record, dict) else None
    if name is None:
        return policy
    from agents.residual import ResidualPolicy, make_expert_for

    if config is None:
        import gymnasium as gym

        import mjs_env  # noqa: F401  (registers the env)
        from mjs_env.protocol import ENV_ID

        env = gym.make(ENV_ID, **(record.get("env_kwargs") or {}))
        config = env.unwrapped.config  # type: ignore[attr-defined]
        env.close()
    return ResidualPolicy(make_expert_for(name, config), policy, expert_name=name)
