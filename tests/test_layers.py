"""``agents.layers.LayerNormReLU``: the textbook layer normalization then ReLU, on any input; a
hyperparameter file names it, TD3 and SAC build every hidden layer with it, and a saved model loads
back with it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

ROOT = Path(__file__).resolve().parents[1]


def _reference(x: np.ndarray, eps: float) -> np.ndarray:
    """relu((x - mean) / sqrt(var + eps)) over the last axis, var the biased (population) variance."""
    mean = x.mean(axis=-1, keepdims=True)
    var = ((x - mean) ** 2).mean(axis=-1, keepdims=True)
    return np.maximum((x - mean) / np.sqrt(var + eps), 0.0)


@settings(max_examples=60, deadline=None)
@given(x=arrays(np.float64, st.tuples(st.integers(1, 5), st.integers(2, 40)),
                elements=st.floats(-1e3, 1e3, allow_nan=False)),
       eps=st.sampled_from([1e-5, 1e-3, 1.0]))
def test_it_is_layer_norm_then_relu_on_any_input(x: np.ndarray, eps: float) -> None:
    torch = pytest.importorskip("torch")  # in the test, not at collection (tests/test_architecture.py)

    from agents.layers import LayerNormReLU

    out = LayerNormReLU(eps)(torch.from_numpy(x)).numpy()
    np.testing.assert_allclose(out, _reference(x, eps), rtol=1e-9, atol=1e-9)
    assert np.all(out >= 0)
    shifted = LayerNormReLU(eps)(torch.from_numpy(x + 7.0)).numpy()  # a shift of a row changes nothing
    np.testing.assert_allclose(shifted, out, atol=1e-8 * (1 + np.abs(x).max()))


def test_it_has_no_parameters_and_refuses_a_bad_eps() -> None:
    pytest.importorskip("torch")
    from agents.layers import LayerNormReLU

    assert list(LayerNormReLU().parameters()) == [] and "eps=1e-05" in repr(LayerNormReLU())
    for bad in (0.0, -1e-5, True, "1e-5"):
        with pytest.raises(ValueError, match="eps: expected a float > 0"):
            LayerNormReLU(bad)  # type: ignore[arg-type]


SAC_PROBE = {"policy_kwargs": "dict(net_arch=[64, 64], log_std_init=-2.0, activation_fn=LayerNormReLU)"}
"""SAC's probe (docs/offpolicy.md, "Layer norm"): sac-expert.yml's policy_kwargs plus the activation"""


@pytest.mark.parametrize("algo,name,params", [("td3", "td3-ln.yml", {}), ("sac", "sac-expert.yml", SAC_PROBE)])
def test_the_files_build_every_hidden_layer_with_it_and_the_model_loads_back(
        algo: str, name: str, params: dict[str, str], tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    import torch

    from agents.hyperparameters import load_hyperparams
    from agents.layers import LayerNormReLU
    from agents.load import algorithm_class, load_policy
    from agents.vec_env import MJSISMSB3VecEnv

    hp = load_hyperparams(algo, ROOT / "agents" / "hyperparams" / name, overrides=params)
    assert hp.algo_kwargs["policy_kwargs"]["activation_fn"] is LayerNormReLU
    kwargs = {k: v for k, v in hp.algo_kwargs.items() if k not in ("buffer_size", "learning_starts")}
    model = algorithm_class(algo)(hp.policy, MJSISMSB3VecEnv(2), buffer_size=1000, seed=0, device="cpu",
                                  **kwargs)
    norms = [m for m in model.policy.modules() if isinstance(m, LayerNormReLU)]
    relus = [m for m in model.policy.modules() if isinstance(m, torch.nn.ReLU)]
    # 2 hidden layers in the actor, each of 2 critics, and their targets: all normalized, no plain ReLU
    n_nets = {"td3": 2 + 2 * 2, "sac": 1 + 2 * 2}[algo]  # SAC has no actor target
    assert len(norms) == 2 * n_nets and relus == []
    model.save(tmp_path / "model.zip")
    obs = np.random.default_rng(0).normal(size=(4, model.observation_space.shape[0])).astype(np.float32)
    expected, _ = model.predict(obs, deterministic=True)
    loaded = load_policy(tmp_path / "model.zip", stats=None)  # trained on raw observations (normalize: False)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], expected)
