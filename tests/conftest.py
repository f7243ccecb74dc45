"""Shared fixtures for the test-suite."""

from __future__ import annotations

import os

# One thread for BLAS and torch: on 2 cores this is faster and steadier, and tests stay reproducible.
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import matplotlib  # noqa: E402

matplotlib.use("Agg")

import pytest  # noqa: E402

import mjs_env  # noqa: E402


@pytest.fixture
def plant() -> mjs_env.MJSPlant:
    return mjs_env.paper_plant()
