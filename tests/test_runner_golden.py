"""Every scoring path reproduces, bit for bit, the episodes recorded from its own episode loop.

The digests in ``tests/data/runner_golden.json`` (see :mod:`runner_golden`) hold the episodes of
compare (single envs and the batched env), the paper's figures, the ``jump-lqg`` horizon study, the
hidden-mode study, ``episode_cost`` and the training side's rollouts, as each path's own loop ran them.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from runner_golden import GOLDEN, digest, outputs


@pytest.fixture(scope="module")
def now() -> dict[str, np.ndarray]:
    return outputs()


def test_every_scoring_path_reproduces_its_recorded_episodes(now: dict[str, np.ndarray]) -> None:
    recorded = json.loads(GOLDEN.read_text())
    assert sorted(now) == sorted(recorded)
    changed = [key for key in recorded if digest(now[key]) != recorded[key]]
    assert not changed, f"{len(changed)} of {len(recorded)} arrays changed, e.g. {changed[:5]}"


def test_the_digest_sees_one_bit() -> None:
    a = np.linspace(0.0, 1.0, 7)
    b = a.copy()
    b[3] = np.nextafter(b[3], 2.0)
    assert digest(a) == digest(a.copy()) and digest(a) != digest(b)
    assert digest(a) != digest(a.astype(np.float32)) and digest(a) != digest(a.reshape(7, 1))


def test_the_batched_env_in_bitwise_mode_is_the_single_env(now: dict[str, np.ndarray]) -> None:
    keys = [k for k in now if k.startswith("compare/")]
    assert keys
    for key in keys:
        assert np.array_equal(now[key], now[key.replace("compare/", "compare-vector-True/", 1)]), key
