"""The benchmark protocol every package shares: the env id, the episode length and the seed split.

Each value is defined here once and imported everywhere else; nothing else spells them out.

Seeds
-----
Three disjoint, half-open ranges of episode seeds:

=============  =========================  ==========================================================
range          seeds                      who may use them
=============  =========================  ==========================================================
training       ``[0, 1_000_000)``         training envs (``seed + env index``), behaviour-cloning data
test           ``[1_000_000, 2_000_000)``  held-out scoring (``mjs-ism compare``, final evaluations)
validation     ``[2_000_000, 3_000_000)``  model selection and tuning (best checkpoint, Optuna,
                                           the design search of a model-based policy)
=============  =========================  ==========================================================

Seeds from ``3_000_000`` up belong to no range: free for experiments that claim none of the three.
No number the README reports is chosen on the test range: agents and model-based designs are
selected on validation seeds, scored on test seeds.
"""

from __future__ import annotations

from typing import Literal

__all__ = [
    "ENV_ID",
    "MAX_EPISODE_STEPS",
    "SEED_RANGES",
    "TEST_SEEDS",
    "TEST_SEED0",
    "TRAIN_SEEDS",
    "VALIDATION_SEEDS",
    "VALIDATION_SEED0",
    "SeedRange",
    "check_seed_block",
    "seed_range_of",
    "training_seed",
]

ENV_ID = "MJS-ISM-v0"
# 10 s at the default 10 ms control interval.
MAX_EPISODE_STEPS = 1000

TRAIN_SEEDS = range(0, 1_000_000)
TEST_SEEDS = range(1_000_000, 2_000_000)
VALIDATION_SEEDS = range(2_000_000, 3_000_000)
TEST_SEED0 = TEST_SEEDS.start
VALIDATION_SEED0 = VALIDATION_SEEDS.start

SeedRange = Literal["training", "test", "validation"]
SEED_RANGES: dict[SeedRange, range] = {
    "training": TRAIN_SEEDS,
    "test": TEST_SEEDS,
    "validation": VALIDATION_SEEDS,
}


def seed_range_of(seed: int) -> SeedRange | None:
    """The range ``seed`` lies in, or None for a seed outside all three (negative or >= 3_000_000)."""
    for name, r in SEED_RANGES.items():
        if seed in r:
            return name
    return None


def training_seed(k: int) -> int:
    """The ``k``-th training seed, wrapped into the training range: training code draws no other.

    Long runs draw more episodes than the range holds; they cycle through it instead of spilling
    into the test seeds.
    """
    if isinstance(k, bool) or not isinstance(k, int) or k < 0:
        raise ValueError(f"k: expected an int >= 0, got {k!r}")
    return TRAIN_SEEDS.start + k % len(TRAIN_SEEDS)


def check_seed_block(first: int, count: int, expected: SeedRange, name: str = "seed") -> range:
    """Return ``range(first, first + count)`` if it lies inside the ``expected`` range, else raise.

    Parameters
    ----------
    first, count : int
        First seed and number of seeds (``count >= 1``).
    expected : {"training", "test", "validation"}
        The range every seed of the block must lie in.
    name : str
        The parameter named in the error message.
    """
    if expected not in SEED_RANGES:
        raise ValueError(f"expected: expected one of {tuple(SEED_RANGES)}, got {expected!r}")
    for label, value in ((name, first), (f"{name} count", count)):
        if isinstance(value, bool) or not isinstance(value, int):
            raise TypeError(f"{label}: expected an int, got {value!r}")
    if count < 1:
        raise ValueError(f"{name} count: expected an int >= 1, got {count}")
    r, block = SEED_RANGES[expected], range(first, first + count)
    if block.start < r.start or block.stop > r.stop:
        where = {w for w in (seed_range_of(block.start), seed_range_of(block.stop - 1)) if w is not None}
        found = f"the {'/'.join(sorted(where))} range" if where else "no range"
        raise ValueError(f"{name}: seeds {block.start}..{block.stop - 1} must lie in the {expected} range "
                         f"[{r.start}, {r.stop}), they reach into {found}")
    return block
