"""``mjs_env.scenario.Scenario`` as a value: JSON round trip, content keys, the file loader's errors
and env builds, and the sweep's evaluation tasks carrying the value instead of the file."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mjs_env.scenario as scenario_module
from mjs_env.plant import paper_plant, plant_key
from mjs_env.scenario import (
    Scenario,
    ScenarioFileError,
    ScenarioFileTypeError,
    load_scenario_file,
    nominal_plant,
    perturbed_plant,
)

THREE_STATE = Path(__file__).parent / "data" / "user-3state-unstable.yaml"

ENV_CHOICES = {
    "y_h": st.floats(5.0, 60.0),
    "u_max": st.floats(1.0, 200.0),
    "disturbance_amplitude": st.floats(0.0, 5.0),
    "observe_mode": st.booleans(),
    "rate_scale_range": st.tuples(st.floats(0.5, 1.0), st.floats(1.0, 3.0)),
    "disturbance": st.sampled_from(["piecewise", "none"]),
}


@st.composite
def scenarios(draw: st.DrawFn) -> Scenario:
    keys = draw(st.lists(st.sampled_from(sorted(ENV_CHOICES)), unique=True, max_size=4))
    env = {k: draw(ENV_CHOICES[k]) for k in keys}
    plant = None
    if draw(st.booleans()):
        plant = perturbed_plant(paper_plant(), draw(st.floats(0.0, 0.5)), draw(st.integers(0, 2**31)))
    return Scenario(draw(st.text(min_size=1, max_size=12)), draw(st.text(max_size=20)), env,
                    draw(st.floats(0.0, 0.9)), draw(st.integers(0, 10_000)), plant)


def _same_arrays(a: Scenario, b: Scenario) -> None:
    assert (a.plant is None) == (b.plant is None)
    if a.plant is not None and b.plant is not None:
        for name in ("A", "B", "C", "Pi", "x0", "sigma0", "y_h"):
            np.testing.assert_array_equal(getattr(a.plant, name), getattr(b.plant, name))


@settings(max_examples=25, deadline=None)
@given(scenarios())
def test_to_dict_from_dict_round_trips_through_json(sc: Scenario) -> None:
    data = json.loads(json.dumps(sc.to_dict()))
    back = Scenario.from_dict(data)
    assert back == sc and back.content_key() == sc.content_key() and back.plant_key() == sc.plant_key()
    assert back.env_kwargs == sc.env_kwargs and back.perturbation == sc.perturbation
    _same_arrays(back, sc)
    assert pickle.loads(pickle.dumps(sc)) == sc


def test_builtins_and_a_file_round_trip(tmp_path: Path) -> None:
    from benchmarks.scenarios import SCENARIOS

    for sc in [*SCENARIOS.values(), load_scenario_file(THREE_STATE)]:
        back = Scenario.from_dict(json.loads(json.dumps(sc.to_dict())))
        assert back == sc and back.plant_key() == sc.plant_key()
        _same_arrays(back, sc)
        # the env the copy makes is the same env: the same first observation
        a, b = sc.make_env(5), back.make_env(5)
        np.testing.assert_array_equal(a.reset(seed=3)[0], b.reset(seed=3)[0])


def test_content_key_follows_content_not_identity() -> None:
    p = paper_plant()
    a = Scenario("s", "d", {"y_h": 20.0}, plant=p.replace(A=p.A * 1.01))
    b = Scenario("s", "d", {"y_h": 20.0}, plant=p.replace(A=p.A * 1.01))  # another, equal plant object
    assert a.plant is not b.plant and a == b and hash(a) == hash(b)
    assert a.content_key() == b.content_key() and a.plant_key() == b.plant_key()
    A = np.array(a.plant.A)
    A[1, 2, 3] = np.nextafter(A[1, 2, 3], np.inf)  # one entry, one ulp
    c = Scenario("s", "d", {"y_h": 20.0}, plant=p.replace(A=A))
    assert c != a and c.content_key() != a.content_key() and c.plant_key() != a.plant_key()
    # the plant key is the plant's design key: the env keywords that change the plant (y_h) count,
    # the name and the perturbation of the env's plant do not
    d = Scenario("other", "", {"y_h": 20.0}, perturbation=0.1, plant=p.replace(A=p.A * 1.01))
    assert d.plant_key() == a.plant_key() and d.content_key() != a.content_key()
    assert Scenario("e").plant_key() == plant_key(nominal_plant())
    assert Scenario("e", env_kwargs={"y_h": 10.0}).plant_key() != plant_key(nominal_plant())


def test_from_dict_refuses_bad_data() -> None:
    data = Scenario("x", env_kwargs={"y_h": 10.0}).to_dict()
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['colour'\]"):
        Scenario.from_dict({**data, "colour": 1})
    with pytest.raises(ValueError, match="name: missing"):
        Scenario.from_dict({k: v for k, v in data.items() if k != "name"})
    with pytest.raises(ValueError, match="plant_key: recorded 0+, the rebuilt plant's"):
        Scenario.from_dict({**data, "plant_key": "0" * 64})
    with pytest.raises(TypeError, match="expected a mapping"):
        Scenario.from_dict([1, 2])  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"env_kwargs\['disturbance'\]: expected a number"):
        Scenario("x", env_kwargs={"disturbance": object()})
    with pytest.raises(ValueError, match="perturbation: expected a float in"):
        Scenario("x", perturbation=1.0)


@pytest.mark.parametrize(("text", "cls", "key", "message"), [
    ("name: a\nenv:\n  dt: -1.0\n", ScenarioFileError, "env.dt", "env.dt: dt"),
    ("name: a\nenv:\n  observe_mode: 'no'\n", ScenarioFileTypeError, "env.observe_mode", "observe_mode"),
    ("name: a\nenv:\n  dt: {a: 1}\n", ScenarioFileTypeError, "env.dt", "expected a number"),
    ("name: a\nenv:\n  colour: 1\n", ScenarioFileError, "env.colour", "unknown key"),
    ("name: a\nplant:\n  A: [[1, 2], [3]]\n", ScenarioFileError, "plant.A", "rectangular"),
    ("name: a\nperturbation: 1.5\n", ScenarioFileError, "perturbation", "[0, 1)"),
    ("description: no name\n", ScenarioFileError, "name", "name: missing"),
    ("name: default\n", ScenarioFileError, "name", "built-in scenario's name"),
])
def test_loader_errors_name_file_and_key(tmp_path: Path, text: str, cls: type, key: str, message: str) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(cls) as info:
        load_scenario_file(f, reserved=("default", "all"))
    assert info.value.key == key and message in str(info.value) and str(f) in str(info.value)


def test_loader_builds_the_env_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Validating a file with k env keys builds one env (kept as the scenario's policy config), not
    k + 2; the keys are tried one by one only to name a bad one."""
    builds = []
    real = scenario_module.MJSISMEnv

    class Counting(real):  # type: ignore[misc, valid-type]
        def __init__(self, **kwargs: object) -> None:
            builds.append(sorted(kwargs))
            super().__init__(**kwargs)

    monkeypatch.setattr(scenario_module, "MJSISMEnv", Counting)
    f = tmp_path / "ok.yaml"
    f.write_text("name: ok\nenv:\n  y_h: 20.0\n  u_max: 50.0\n  disturbance_amplitude: 2.0\n")
    sc = load_scenario_file(f)
    assert len(builds) == 1
    sc.policy_config(), sc.plant_key(), sc.to_dict()
    assert len(builds) == 1  # the config is the one built to check the file
    assert sc.policy_config().u_max == 50.0 and sc.policy_config().plant.y_h[0] == 20.0


def test_sweep_evaluation_tasks_carry_the_scenario_value(tmp_path: Path) -> None:
    """The grid puts the file's scenario in the task spec; the worker rebuilds it from there, so it
    reads no file (the file may be gone on the worker's machine)."""
    import yaml

    from benchmarks.sweep.config import parse_config
    from benchmarks.sweep.grid import expand
    from benchmarks.sweep.worker import scenario_of_spec

    f = tmp_path / "mine.yaml"
    f.write_text("name: mine\nenv:\n  y_h: 15.0\n")
    raw = {"name": "t", "output": str(tmp_path / "out"),
           "train": {"scenario": "default", "seeds": [0], "agents": []},
           "evaluate": {"baselines": ["zero"], "scenarios": [], "scenario_files": [str(f)],
                        "seeds": {"first": 1_000_000, "count": 2}, "max_episode_steps": 300}}
    config = parse_config(yaml.safe_load(yaml.safe_dump(raw)), tmp_path)
    evals = [t for t in expand(config) if t.kind == "eval"]
    assert evals and all(t.spec["scenario_value"] == load_scenario_file(f).to_dict() for t in evals)
    assert all("scenario_digest" not in t.spec for t in evals)
    f.unlink()
    got = scenario_of_spec(json.loads(evals[0].spec_json()))
    assert isinstance(got, Scenario) and got.name == "mine" and got.policy_config().plant.y_h[0] == 15.0
    assert scenario_of_spec({"scenario": "default"}) == "default"
