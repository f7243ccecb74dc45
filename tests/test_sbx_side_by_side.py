"""``benchmarks.speed.sbx_side_by_side``: the SBX keywords are SB3's translated, the scored policy is
the trained model behind its statistics (the same costs as the project's loader gives the saved
model), a missing SBX is refused before any training, and the command writes its rows."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow  # trains one rollout of ppo-fast.yml: the tier of the benchmarks' tests


@pytest.fixture(autouse=True)
def _sb3() -> None:
    pytest.importorskip("stable_baselines3")


def test_sbx_keywords_drop_torchs_optimizer_and_name_the_orthogonal_init() -> None:
    from agents.hyperparameters import DEFAULT_HYPERPARAMS_DIR, load_hyperparams
    from benchmarks.speed.sbx_side_by_side import sbx_kwargs

    hp = load_hyperparams("ppo", DEFAULT_HYPERPARAMS_DIR / "ppo-fast.yml")
    kwargs = sbx_kwargs(hp.algo_kwargs)
    assert kwargs["policy_kwargs"] == {"net_arch": {"pi": [32, 32], "vf": [32, 32]},
                                       "log_std_init": pytest.approx(-0.14609242971301195), "ortho_init": True}
    assert "optimizer_kwargs" in hp.algo_kwargs["policy_kwargs"]  # the file's own keywords are untouched
    assert {k: v for k, v in kwargs.items() if k != "policy_kwargs"} == {
        k: v for k, v in hp.algo_kwargs.items() if k != "policy_kwargs"}
    assert sbx_kwargs({"policy_kwargs": {"ortho_init": False}})["policy_kwargs"] == {"ortho_init": False}


def test_a_missing_sbx_or_an_unknown_library_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    from benchmarks.speed import sbx_side_by_side

    monkeypatch.setitem(sys.modules, "sbx", None)  # import sbx raises ImportError
    with pytest.raises(ValueError, match="pip install sbx-rl"):
        sbx_side_by_side.side_by_side(steps=1, libraries=("sb3", "sbx"))
    with pytest.raises(ValueError, match="'jax'"):
        sbx_side_by_side.train("jax", 1)


def test_the_scored_policy_is_the_saved_model_as_the_loader_reads_it(tmp_path: Path) -> None:
    from agents.evaluation import evaluate_cost
    from agents.load import load_policy
    from benchmarks.speed.sbx_side_by_side import train

    policy, row = train("sb3", 1, seed=3)
    assert row["steps"] == 256 * 32 and row["library"] == "sb3" and row["torch_threads"] == 2
    policy.model.save(tmp_path / "model.zip")
    policy.venv.save(str(tmp_path / "model_vecnormalize.pkl"))
    ours = evaluate_cost(policy, 3, 2_000_000)
    loaded = evaluate_cost(load_policy(tmp_path / "model.zip"), 3, 2_000_000)
    np.testing.assert_allclose(ours, loaded, rtol=1e-9)
    assert policy.venv.training is False  # scoring does not move the statistics


def test_command_writes_the_rows(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from mjs_ism.commands.sbx_side_by_side import main

    out = tmp_path / "s.json"
    assert main(["--steps", "1", "--episodes", "2", "--libraries", "sb3", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    (row,) = data["rows"]
    assert row["library"] == "sb3" and row["steps"] == 8192 and data["episodes"] == 2
    assert row["ratio_to_jump_lq"] == pytest.approx(row["validation_cost"] / data["jump_lq_cost"])
    assert np.isfinite(row["validation_cost"]) and row["env_steps_per_s"] > 0
    assert "/ jump-lq" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:
        main(["--libraries", "jax"])
    assert exc.value.code == 2  # the parser's error, not a traceback
    assert main(["--episodes", "0", "--libraries", "sb3"]) == 2  # a bad count: refused before training


def test_sbx_trains_when_installed() -> None:
    pytest.importorskip("sbx")
    from benchmarks.speed.sbx_side_by_side import train

    policy, row = train("sbx", 1, seed=0)
    action, _ = policy.predict(np.zeros((2, policy.venv.observation_space.shape[0]), np.float32))
    assert row["steps"] == 8192 and action.shape == (2, 1) and np.all(np.isfinite(action))
