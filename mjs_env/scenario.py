"""A scenario: one setting of ``MJS-ISM-v0`` (env keywords, own plant, perturbation) as an immutable value.

A :class:`Scenario` is what a policy is evaluated (or an agent trained) on: ``gym.make`` keywords plus,
optionally, its own nominal plant and a seeded perturbation of the plant the env runs. The policies are
always built from the *nominal* :class:`~mjs_env.settings.EnvConfig` (:meth:`Scenario.policy_config`,
the env without the perturbation), so a model-based policy keeps the model it was designed for while the
env runs the true, perturbed plant.

A scenario is a value: :meth:`Scenario.to_dict` and :meth:`Scenario.from_dict` carry it through JSON
(worker processes, run records) unchanged, and two scenarios are equal when their content is
(:meth:`Scenario.content_key`). :meth:`Scenario.plant_key` is the content key of the plant the designs
are made for (:func:`mjs_env.plant.plant_key`): "same plant" for every cache.

:func:`load_scenario_file` is the one reader of scenario YAML files (format: ``docs/scenarios.md``);
its errors name the file and the key.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import inspect
import json
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mjs_env._checks import as_float, as_int
from mjs_env.env import MJSISMEnv
from mjs_env.outputs import check_file_name
from mjs_env.plant import MJSPlant, paper_plant, plant_key
from mjs_env.registration import make
from mjs_env.settings import EnvConfig
from mjs_env.yamlio import read_yaml

__all__ = [
    "ENV_FILE_KEYS",
    "FILE_KEYS",
    "PLANT_FILE_KEYS",
    "Scenario",
    "ScenarioFileError",
    "ScenarioFileTypeError",
    "load_scenario_file",
    "nominal_plant",
    "perturbed_plant",
]

DICT_KEYS = ("name", "description", "env_kwargs", "perturbation", "perturbation_seed", "plant", "plant_key")
"""keys of :meth:`Scenario.to_dict` (``plant_key`` is derived: :meth:`Scenario.from_dict` checks it)"""


@functools.lru_cache(maxsize=1)
def nominal_plant() -> MJSPlant:
    """The paper plant, one object per process (the plant of a scenario without its own)."""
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


def _env_value(name: str, key: str, value: Any) -> Any:
    """An env keyword's value as a scenario holds it: a JSON scalar, or a tuple of them (for pairs)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, (list, tuple)):
        return tuple(_env_value(name, key, v) for v in value)
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"scenario {name!r}: env_kwargs[{key!r}]: expected a number, bool, string, None or a "
                    f"list of those, got {type(value).__name__}")


def _plant_dict(plant: MJSPlant) -> dict[str, Any]:
    return {f.name: np.asarray(getattr(plant, f.name)).tolist() for f in dataclasses.fields(MJSPlant)}


@dataclass(frozen=True, eq=False)
class Scenario:
    """One evaluation or training setting (immutable; equal when the content is).

    Attributes
    ----------
    name : str
        Identifier (``--scenario``, tables, run records).
    description : str
        One line for tables and docs.
    env_kwargs : dict
        Keywords for ``gym.make("MJS-ISM-v0", ...)``, not ``plant``: numbers, bools, strings, None, and
        pairs as tuples (lists are stored as tuples).
    perturbation : float
        Relative size of the seeded perturbation of ``A``, ``B`` in the env's plant (0: none).
    perturbation_seed : int
        Seed of that perturbation (fixed per scenario, so every run perturbs the same way).
    plant : MJSPlant or None
        The scenario's own (nominal) plant: the env runs it (perturbed by ``perturbation``) and the
        policies are built for it. None: the paper plant (:func:`nominal_plant`).
    """

    name: str
    description: str = ""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    perturbation: float = 0.0
    perturbation_seed: int = 0
    plant: MJSPlant | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise TypeError(f"name: expected a non-empty string, got {self.name!r}")
        if not isinstance(self.description, str):
            raise TypeError(f"scenario {self.name!r}: description: expected a string, "
                            f"got {self.description!r}")
        if not isinstance(self.env_kwargs, Mapping):
            raise TypeError(f"scenario {self.name!r}: env_kwargs: expected a mapping of gym.make keywords, "
                            f"got {type(self.env_kwargs).__name__}")
        if "plant" in self.env_kwargs:
            raise ValueError(f"scenario {self.name!r}: env_kwargs: 'plant' is not an env keyword here; "
                             "pass the plant as Scenario(plant=...)")
        kwargs = {str(k): _env_value(self.name, str(k), v) for k, v in self.env_kwargs.items()}
        object.__setattr__(self, "env_kwargs", kwargs)
        f = as_float("perturbation", self.perturbation, low=0.0)
        if not f < 1.0:
            raise ValueError(f"scenario {self.name!r}: perturbation: expected a float in [0, 1), got {f!r}")
        object.__setattr__(self, "perturbation", f)
        seed = as_int("perturbation_seed", self.perturbation_seed, low=0)
        object.__setattr__(self, "perturbation_seed", seed)
        if self.plant is not None and not isinstance(self.plant, MJSPlant):
            raise TypeError(f"scenario {self.name!r}: plant: expected an MJSPlant or None, "
                            f"got {type(self.plant).__name__}")

    # ------------------------------------------------------------------------- the envs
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

    def make_env(self, max_steps: int | None = None) -> Any:
        """The env of this scenario (perturbed plant included), with ``max_steps`` as time limit."""
        kwargs = self.env_keywords()
        if max_steps is not None:
            kwargs["max_episode_steps"] = int(max_steps)
        return make(**kwargs)

    def policy_config(self) -> EnvConfig:
        """The nominal config a policy is built from: the scenario's env without the perturbation
        (built once per scenario object; this is also what checks the env keywords)."""
        cached = self.__dict__.get("_policy_config")
        if cached is None:
            cached = MJSISMEnv(plant=self.nominal(), **self.env_kwargs).config
            object.__setattr__(self, "_policy_config", cached)
        return cached

    # ------------------------------------------------------------------------- the keys
    def plant_key(self) -> str:
        """:func:`mjs_env.plant.plant_key` of the plant in :meth:`policy_config` (the nominal plant with
        the env keywords that change it, such as ``y_h``, applied): the plant the designs are made for."""
        return plant_key(self.policy_config().plant)

    def content_key(self) -> str:
        """sha256 (hex) of everything the scenario defines (name, description, env keywords, plant,
        perturbation): equal for equal scenarios in any process (a file named like a built-in differs)."""
        cached = self.__dict__.get("_content_key")
        if cached is None:
            text = json.dumps(self._value_dict(), sort_keys=True)
            cached = hashlib.sha256(text.encode()).hexdigest()
            object.__setattr__(self, "_content_key", cached)
        return cached

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scenario):
            return NotImplemented
        return self.content_key() == other.content_key()

    def __hash__(self) -> int:
        return hash(self.content_key())

    def __getstate__(self) -> dict[str, Any]:
        # The fields only: a copy rebuilds its config where it is used.
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for k, v in state.items():
            object.__setattr__(self, k, v)

    # ------------------------------------------------------------------------- JSON
    def _value_dict(self) -> dict[str, Any]:
        return {"name": self.name, "description": self.description,
                "env_kwargs": {k: list(v) if isinstance(v, tuple) else v for k, v in self.env_kwargs.items()},
                "perturbation": self.perturbation, "perturbation_seed": self.perturbation_seed,
                "plant": None if self.plant is None else _plant_dict(self.plant)}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the fields (``plant`` None for the paper plant, else its fields as nested lists)
        and the derived ``plant_key``; :meth:`from_dict` gives back an equal scenario."""
        return {**self._value_dict(), "plant_key": self.plant_key()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Scenario:
        """The scenario of :meth:`to_dict`'s ``data`` (``plant_key``, when given, must match).

        Raises
        ------
        ValueError
            An unknown or missing key, a bad value, or a ``plant_key`` other than the rebuilt plant's.
        TypeError
            A value of the wrong type (``data`` not a mapping, a plant field not numbers).
        """
        if not isinstance(data, Mapping):
            raise TypeError(f"scenario: expected a mapping with keys {list(DICT_KEYS)}, "
                            f"got {type(data).__name__}")
        unknown = sorted(str(k) for k in set(data) - set(DICT_KEYS))
        if unknown:
            raise ValueError(f"scenario: unknown key(s) {unknown}; expected some of {list(DICT_KEYS)}")
        if "name" not in data:
            raise ValueError("scenario: name: missing")
        plant = data.get("plant")
        if plant is not None:
            if not isinstance(plant, Mapping):
                raise TypeError(f"scenario {data['name']!r}: plant: expected None or a mapping of "
                                f"MJSPlant fields, got {type(plant).__name__}")
            fields: dict[str, Any] = {k: v if k == "mode0" else np.asarray(v, dtype=np.float64)
                                      for k, v in plant.items()}
            plant = MJSPlant(**fields)
        sc = cls(data["name"], data.get("description", ""), dict(data.get("env_kwargs") or {}),
                 data.get("perturbation", 0.0), data.get("perturbation_seed", 0), plant)
        key = data.get("plant_key")
        if key is not None and key != sc.plant_key():
            raise ValueError(f"scenario {sc.name!r}: plant_key: recorded {key}, the rebuilt plant's is "
                             f"{sc.plant_key()}: the data was changed")
        return sc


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


def _file_error(path: Path, key: str, exc: Exception, message: str) -> ScenarioFileError:
    cls = ScenarioFileTypeError if isinstance(exc, TypeError) else ScenarioFileError
    return cls(path, key, message)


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
        raise _file_error(path, "plant", exc, f"plant: {exc} (keys not in the file come from the paper "
                                              f"plant: {missing})") from exc


def _env_from_file(path: Path, spec: Any) -> dict[str, Any]:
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
    kwargs: dict[str, Any] = {}
    for k, v in spec.items():
        try:
            kwargs[str(k)] = _env_value(path.name, str(k), v)
        except TypeError as exc:
            raise ScenarioFileTypeError(path, f"env.{k}", f"env.{k}: {exc}") from exc
    return kwargs


def _check_env(path: Path, scenario: Scenario) -> None:
    """Build the scenario's nominal env once (it is :meth:`Scenario.policy_config`, kept); on failure
    one keyword at a time, so that the error names the key."""
    try:
        scenario.policy_config()
        return
    except (ValueError, TypeError) as exc:
        error = exc
    plant = scenario.nominal()
    for k, v in scenario.env_kwargs.items():
        try:
            MJSISMEnv(plant=plant, **{k: v})
        except (ValueError, TypeError) as exc:
            raise _file_error(path, f"env.{k}", exc, f"env.{k}: {exc}") from exc
    raise _file_error(path, "env", error, f"env: {error}") from error


def load_scenario_file(path: str | Path, reserved: Collection[str] = ()) -> Scenario:
    """A :class:`Scenario` from a YAML file (format: ``docs/scenarios.md``).

    Keys: ``name`` (required, not one of ``reserved``), ``description``, ``env`` (keywords of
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
    data = read_yaml(p, lambda f: FileNotFoundError(f"scenario file {str(f)!r}: no such file"),
                     lambda f, exc: ScenarioFileError(f, "", f"not valid YAML: {exc}"))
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
    if name in reserved:
        raise ScenarioFileError(p, "name", f"name: {name!r} is a built-in scenario's name; expected "
                                           f"another (built-in: {sorted(reserved)})")
    description = data.get("description", f"scenario file {p.name}")
    if not isinstance(description, str):
        raise ScenarioFileTypeError(p, "description", f"description: expected a string, got {description!r}")
    try:
        perturbation = as_float("perturbation", data.get("perturbation", 0.0), low=0.0)
        if not perturbation < 1.0:
            raise ValueError(f"perturbation: expected a float in [0, 1), got {perturbation!r}")
    except (ValueError, TypeError) as exc:
        raise _file_error(p, "perturbation", exc, str(exc)) from exc
    try:
        perturbation_seed = as_int("perturbation_seed", data.get("perturbation_seed", 0), low=0)
    except (ValueError, TypeError) as exc:
        raise _file_error(p, "perturbation_seed", exc, str(exc)) from exc
    plant = _plant_from_file(p, data["plant"]) if data.get("plant") is not None else None
    env_kwargs = _env_from_file(p, data.get("env") or {})
    try:
        scenario = Scenario(name, description, env_kwargs, perturbation, perturbation_seed, plant)
    except (ValueError, TypeError) as exc:
        raise _file_error(p, "env", exc, f"env: {exc}") from exc
    _check_env(p, scenario)
    return scenario
