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


@pytest.fixture(autouse=True, scope="session")
def sb3_logdir(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    """SB3 makes a folder in the temp dir (``SB3-<date>``) for every model that learns without a logger
    of its own; the suite trains hundreds. ``SB3_LOGDIR`` (which SB3 reads first, and subprocesses
    inherit) points them all at one folder of pytest's own temp tree, which pytest prunes."""
    folder, before = tmp_path_factory.mktemp("sb3-logs"), os.environ.get("SB3_LOGDIR")
    os.environ["SB3_LOGDIR"] = str(folder)
    yield folder
    if before is None:
        os.environ.pop("SB3_LOGDIR", None)
    else:
        os.environ["SB3_LOGDIR"] = before


@pytest.fixture
def plant() -> mjs_env.MJSPlant:
    return mjs_env.paper_plant()


@pytest.fixture
def exact_paths():  # type: ignore[no-untyped-def]
    """``exact_paths(A_cl, Pi, x0, mode0, T, n_paths, rng)``: the states ``x(T)`` (n_paths, n) and modes
    ``r(T)`` (n_paths,) of sample paths of ``x' = A_cl[r(t)] x``, propagated exactly (``expm``) over each
    holding interval of the mode chain."""
    import numpy as np
    from scipy.linalg import expm

    def run(A_cl, Pi, x0, mode0, T, n_paths, rng):  # type: ignore[no-untyped-def]
        states, modes = np.empty((n_paths, len(x0))), np.empty(n_paths, dtype=np.int64)
        for k in range(n_paths):
            chain = mjs_env.ModeChain(Pi, rng, mode0)
            x, t = np.array(x0, dtype=np.float64), 0.0
            while chain.next_time < T:
                x = expm(A_cl[chain.mode] * (chain.next_time - t)) @ x
                t = chain.next_time
                chain.jump()
            states[k], modes[k] = expm(A_cl[chain.mode] * (T - t)) @ x, chain.mode
        return states, modes

    return run


@pytest.fixture
def serial_sweep():  # type: ignore[no-untyped-def]
    """``serial_sweep(raw)``: the sweep of the config mapping ``raw`` run to completion in this process:
    its parsed config, output folder and ``report.json``."""
    import json
    from pathlib import Path

    from benchmarks.sweep import run_sweep
    from benchmarks.sweep.config import parse_config

    def run(raw):  # type: ignore[no-untyped-def]
        config = parse_config(raw)
        # serial: no worker start-up (torch import) in the test; the local pool runs in the kill test
        res = run_sweep(config, backend="serial", quiet=True)
        assert res["status"] == "complete", res
        out = Path(raw["output"])
        return config, out, json.loads((out / "report.json").read_text())

    return run


@pytest.fixture
def full_disk(monkeypatch: pytest.MonkeyPatch):  # type: ignore[no-untyped-def]
    """``full_disk(name)``: from then on every ``Path.write_text``/``write_bytes`` of ``<name>.tmp``
    (the temporary file of :func:`mjs_env.outputs.atomic_write`) fails as on a full disk."""
    import errno
    from pathlib import Path

    real_text, real_bytes = Path.write_text, Path.write_bytes

    def arm(target: str) -> None:
        def check(path: Path) -> None:
            if path.name == target + ".tmp":
                raise OSError(errno.ENOSPC, "No space left on device", str(path))

        def write_text(self, *a, **k):  # type: ignore[no-untyped-def]
            check(self)
            return real_text(self, *a, **k)

        def write_bytes(self, *a, **k):  # type: ignore[no-untyped-def]
            check(self)
            return real_bytes(self, *a, **k)

        monkeypatch.setattr(Path, "write_text", write_text)
        monkeypatch.setattr(Path, "write_bytes", write_bytes)

    return arm
