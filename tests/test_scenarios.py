"""Disturbance-dominant scenarios, scenario files and the plant key."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from benchmarks.scenarios import (
    SCENARIOS,
    ScenarioFileError,
    ScenarioFileTypeError,
    disturbance_share,
    get_scenario,
    load_scenario_file,
    nominal_plant,
    plant_key,
    without_disturbances,
)
from mjs_env.protocol import VALIDATION_SEED0


def test_disturbance_dominant_share_of_jump_lq() -> None:
    # Floor 0.5 (issue 12); measured 0.943 on 20 validation seeds (per seed 0.943-0.945), so 0.8 on
    # each of 3 seeds leaves a margin of 0.14 below the measurement and 0.3 above the floor.
    r = disturbance_share(get_scenario("disturbance-dominant"), [VALIDATION_SEED0 + k for k in range(3)])
    assert min(r["fraction"]) >= 0.8
    assert r["mean_fraction"] >= 0.8


def test_disturbance_dominant_has_no_switching_and_the_other_has_some() -> None:
    dom, sw = get_scenario("disturbance-dominant"), get_scenario("disturbance-switching")
    env_d, env_s = dom.make_env(), sw.make_env()
    seen = 0
    for k in range(20):
        env_d.reset(seed=VALIDATION_SEED0 + k)
        assert env_d.unwrapped.chain.next_time > 10.0  # no jump in the 10 s episode
        env_s.reset(seed=VALIDATION_SEED0 + k)
        seen += env_s.unwrapped.chain.next_time <= 10.0
    assert seen >= 5
    # Larger exosystem state and bounded disturbance than the default, the policies keep nominal Pi.
    assert np.allclose(dom.nominal().sigma0, 10 * nominal_plant().sigma0)
    assert env_d.unwrapped.disturbance.amplitude == 5.0
    assert np.array_equal(dom.policy_config().plant.Pi, nominal_plant().Pi)


def test_without_disturbances_keeps_modes_and_state() -> None:
    sc = get_scenario("disturbance-switching")
    quiet = without_disturbances(sc)
    a, b = sc.make_env(200), quiet.make_env(200)
    _, ia = a.reset(seed=VALIDATION_SEED0 + 3)
    _, ib = b.reset(seed=VALIDATION_SEED0 + 3)
    assert np.array_equal(ia["x_bar"], ib["x_bar"]) and not np.any(ib["sigma"])
    for _ in range(200):
        ia, ib = a.step(np.zeros(1))[4], b.step(np.zeros(1))[4]
        assert ia["mode"] == ib["mode"] and not np.any(ib["h"]) and not np.any(ib["d"])
    assert np.any(ia["d"])


THREE_MODES = """
name: three-modes
description: a third mode halfway between the paper's two
env:
  disturbance_amplitude: 2.0
  rate_scale_range: [1.0, 1.0]
plant:
  A: {A}
  B: {B}
  C: {C}
  D: {D}
  W: {W}
  V: {V}
  Pi: [[-2.0, 1.0, 1.0], [0.5, -1.0, 0.5], [0.3, 0.3, -0.6]]
perturbation: 0.02
perturbation_seed: 7
"""


def _three_mode_text() -> str:
    p = nominal_plant()

    def three(M: np.ndarray) -> str:
        return str([M[0].tolist(), M[1].tolist(), (0.5 * (M[0] + M[1])).tolist()])

    return THREE_MODES.format(A=three(p.A), B=three(p.B), C=three(p.C), D=three(p.D), W=three(p.W),
                              V=three(p.V))


def test_three_mode_plant_file(tmp_path: Path) -> None:
    f = tmp_path / "three.yaml"
    f.write_text(_three_mode_text())
    sc = load_scenario_file(f)
    paper = nominal_plant()
    assert sc.name == "three-modes" and sc.plant is not None and sc.plant.n_modes == 3
    assert np.allclose(sc.plant.A[2], 0.5 * (paper.A[0] + paper.A[1]))
    # Omitted keys come from the paper plant, broadcast to three modes where it is mode-independent.
    assert np.array_equal(sc.plant.C_d, np.broadcast_to(paper.C_d[0], (3, 4, 1)))
    assert np.array_equal(sc.plant.x0, paper.x0) and np.array_equal(sc.plant.y_h, paper.y_h)
    assert sc.env_kwargs == {"disturbance_amplitude": 2.0, "rate_scale_range": (1.0, 1.0)}
    assert sc.perturbation == 0.02 and sc.perturbation_seed == 7
    # The policies get the file's plant, the env runs its perturbation.
    config = sc.policy_config()
    assert np.array_equal(config.plant.A, sc.plant.A) and config.obs_dim == 4 + 3 + 3
    env = sc.make_env(300)
    assert np.allclose(env.unwrapped.plant.A, sc.plant.A, rtol=0.021) and not np.array_equal(
        env.unwrapped.plant.A, sc.plant.A)
    env.reset(seed=VALIDATION_SEED0)
    modes = {env.step(np.zeros(1))[4]["mode"] for _ in range(300)}
    assert modes <= {0, 1, 2} and len(modes) >= 2
    # A stable content key: equal for equal content, different when one entry changes.
    again = load_scenario_file(f)
    assert sc.plant_key() == again.plant_key() and len(sc.plant_key()) == 64
    f.write_text(_three_mode_text().replace("[[-2.0, 1.0, 1.0]", "[[-2.5, 1.5, 1.0]"))
    assert load_scenario_file(f).plant_key() != sc.plant_key()
    assert plant_key(nominal_plant()) == get_scenario("default").plant_key()
    assert get_scenario("y_h-10").plant_key() != get_scenario("default").plant_key()
    assert sc.to_dict()["plant"]["A"][2] == sc.plant.A[2].tolist()


def test_model_based_policy_for_a_file_plant(tmp_path: Path) -> None:
    from baselines.registry import make_baseline
    from benchmarks.scenarios import episode_cost

    f = tmp_path / "three.yaml"
    f.write_text(_three_mode_text())
    sc = load_scenario_file(f)
    policy = make_baseline("jump-lq", sc.policy_config())
    assert np.isfinite(episode_cost(policy, sc, VALIDATION_SEED0, max_steps=200))


BAD = [
    ("name: x\ncolour: red\n", ScenarioFileError, "colour", "unknown key"),
    ("description: no name\n", ScenarioFileError, "name", "missing"),
    ("name: default\n", ScenarioFileError, "name", "built-in"),
    ("name: 3\n", ScenarioFileTypeError, "name", "non-empty string"),
    ("- name: x\n", ScenarioFileTypeError, "", "expected a mapping"),
    ("name: x\nplant: {F: [[1.0]]}\n", ScenarioFileError, "plant.F", "unknown key"),
    ("name: x\nplant: {A: [[1, 'a'], [0, 1]]}\n", ScenarioFileTypeError, "plant.A", "numbers"),
    ("name: x\nplant: {A: [[1, 2], [0]]}\n", ScenarioFileError, "plant.A", "rectangular"),
    ("name: x\nplant: {x0: [[1, 2], [3, 4]]}\n", ScenarioFileError, "plant.x0", "a vector"),
    ("name: x\nplant: {B: [[1.0], [0.0]]}\n", ScenarioFileError, "plant", "B: expected shape"),
    ("name: x\nplant: {Pi: [[-1.0, 0.5], [1.0, -1.0]]}\n", ScenarioFileError, "plant", "sum to zero"),
    ("name: x\nplant: {Pi: [[-1, 0.5, 0.5], [1, -1, 0], [0, 1, -1]]}\n", ScenarioFileError, "plant.A",
     "differs between its 2 modes"),
    ("name: x\nplant: {x0: [true, 1, 2, 3]}\n", ScenarioFileTypeError, "plant.x0", "numbers"),
    ("name: x\nenv: {dt: -0.1}\n", ScenarioFileError, "env.dt", "dt"),
    ("name: x\nenv: {dt: fast}\n", ScenarioFileTypeError, "env.dt", "dt"),
    ("name: x\nenv: {max_episode_steps: 10}\n", ScenarioFileError, "env.max_episode_steps", "caller"),
    ("name: x\nenv: {plant: paper}\n", ScenarioFileError, "env.plant", "top-level key 'plant'"),
    ("name: x\nenv: {observation: pixels}\n", ScenarioFileError, "env.observation", "observation"),
    ("name: x\nperturbation: 1.5\n", ScenarioFileError, "perturbation", "[0, 1)"),
    ("name: x\nperturbation_seed: 1.0\n", ScenarioFileTypeError, "perturbation_seed", "an int"),
    ("name: x\nenv: [dt, 0.1]\n", ScenarioFileTypeError, "env", "mapping"),
]


@pytest.mark.parametrize(("text", "error", "key", "words"), BAD)
def test_bad_scenario_files(tmp_path: Path, text: str, error: type, key: str, words: str) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(textwrap.dedent(text))
    with pytest.raises(error) as info:
        load_scenario_file(f)
    assert info.value.key == key and info.value.path == str(f)
    assert words in str(info.value) and str(f) in str(info.value)


def test_missing_and_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        load_scenario_file(tmp_path / "none.yaml")
    f = tmp_path / "broken.yaml"
    f.write_text("name: [unclosed\n")
    with pytest.raises(ScenarioFileError, match="not valid YAML"):
        load_scenario_file(f)


def test_named_scenarios_are_listed() -> None:
    assert {"disturbance-dominant", "disturbance-switching"} <= set(SCENARIOS)
