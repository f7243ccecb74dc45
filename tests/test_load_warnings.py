"""Loading a model trained with n-step returns: SB3's "n_steps is ignored" warning (false: the
model's own NStepReplayBuffer carries them) is silenced, and only that one."""

from __future__ import annotations

import warnings
from importlib.util import find_spec
from pathlib import Path
from typing import Any

import pytest

if find_spec("stable_baselines3") is None:  # find_spec: collection does not import torch
    pytest.skip("needs the rl extra (stable_baselines3)", allow_module_level=True)

from agents.load import load_model, load_policy  # noqa: E402


@pytest.fixture(scope="module")
def sac() -> Any:
    """SB3's SAC, imported by the tests rather than at collection (torch takes seconds)."""
    from stable_baselines3 import SAC

    return SAC


@pytest.fixture(scope="module")
def nstep_model(tmp_path_factory: pytest.TempPathFactory, sac: Any) -> Path:
    import gymnasium as gym

    import mjs_env  # noqa: F401 (registers the env)

    env = gym.make("MJS-ISM-v0")
    model = sac("MlpPolicy", env, n_steps=3, learning_starts=10, buffer_size=200, batch_size=8,
                policy_kwargs={"net_arch": [8]}, seed=0, device="cpu")
    model.learn(20)
    path = tmp_path_factory.mktemp("nstep") / "sac.zip"
    model.save(path)
    return path


def _nstep_warnings(caught: list[warnings.WarningMessage]) -> list[str]:
    return [str(w.message) for w in caught if "n_steps" in str(w.message) and "ignored" in str(w.message)]


def test_sb3_itself_warns_on_loading_it(nstep_model: Path, sac: Any) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sac.load(nstep_model, device="cpu")
    assert _nstep_warnings(caught)  # the warning this module silences is real


def test_load_model_and_load_policy_do_not_warn_of_it(nstep_model: Path, sac: Any) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = load_model(sac, nstep_model, device="cpu")
        load_policy(nstep_model, stats=None)
    assert _nstep_warnings(caught) == []
    assert model.n_steps == 3 and type(model.replay_buffer).__name__ == "NStepReplayBuffer"


def test_other_warnings_of_a_load_still_show(monkeypatch: pytest.MonkeyPatch, nstep_model: Path,
                                             sac: Any) -> None:
    def load(path: str, **kwargs: object) -> None:
        warnings.warn("`n_steps=3` is ignored because a custom `replay_buffer_class` (`MyBuffer`) was passed",
                      UserWarning, stacklevel=2)
        warnings.warn("something else", UserWarning, stacklevel=2)

    monkeypatch.setattr(sac, "load", staticmethod(load))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_model(sac, nstep_model)
    assert [str(w.message) for w in caught] == [
        "`n_steps=3` is ignored because a custom `replay_buffer_class` (`MyBuffer`) was passed",  # a real one
        "something else"]
