"""LMI synthesis: certificates re-checked independently, Monte Carlo of the certified decay, closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines.errors import SynthesisError
from baselines.stability import closed_loop_continuous, ms_stability_continuous
from mjs_env import MJSPlant, paper_plant


def coupled_lyapunov_max_eig(A_cl: np.ndarray, P: np.ndarray, Pi: np.ndarray, decay: float) -> float:
    """max_i lambda_max(sym(P_i A_i) + sum_j pi_ij P_j + decay P_i): < 0 certifies L V <= -decay V."""
    N = A_cl.shape[0]
    out = -np.inf
    for i in range(N):
        M = P[i] @ A_cl[i]
        X = M + M.T + sum(Pi[i, j] * P[j] for j in range(N)) + decay * P[i]
        out = max(out, float(np.linalg.eigvalsh(X).max()))
    return out


def test_default_controller_certificate(plant: MJSPlant) -> None:
    from baselines.lmi.controller import synthesize_controller

    res = synthesize_controller(plant)
    assert res.recheck_ok and res.solver == "CLARABEL" and res.params["decay"] == 0.25
    assert all(m < -res.params["margin"] for m in res.margins.values())
    assert res.gains.shape == (2, 1, 5)
    # Independent check: the Lyapunov functions x^T P_2i x satisfy the coupled generator inequality with
    # the certified decay, computed directly (no Schur complement, no lambda terms).
    A_cl = closed_loop_continuous(plant, res.gains)
    P2 = np.linalg.inv(res.certificates["Q"])
    assert coupled_lyapunov_max_eig(A_cl, P2, plant.Pi, 0.25) < 0
    ms = ms_stability_continuous(A_cl, plant.Pi)
    assert ms.stable and ms.abscissa_or_radius <= -0.25 + 1e-9
    assert res.params["ms_abscissa"] == pytest.approx(ms.abscissa_or_radius)


def test_certified_decay_by_monte_carlo(plant: MJSPlant, exact_paths) -> None:
    # E[x^T P_r x](T) <= exp(-decay T) V(0): checked on exact sample paths of the jump system.
    from baselines.lmi.controller import synthesize_controller

    res = synthesize_controller(plant)
    A_cl = closed_loop_continuous(plant, res.gains)
    P2 = np.linalg.inv(res.certificates["Q"])
    x0 = np.array([20.0, -20.0, 40.0, -20.0, 0.0])
    T, n_paths = 6.0, 200
    xT, rT = exact_paths(A_cl, plant.Pi, x0, 0, T, n_paths, np.random.default_rng(11))
    V = np.einsum("ki,kij,kj->k", xT, P2[rT], xT)
    bound = np.exp(-0.25 * T) * (x0 @ P2[0] @ x0)
    assert V.mean() < bound + 4 * V.std(ddof=1) / np.sqrt(n_paths)
    # Anti-test: the open loop (K = 0) breaks the same bound (mode 2 is unstable).
    assert not ms_stability_continuous(plant.A_bar, plant.Pi).stable


def test_printed_form_is_not_jump_stable(plant: MJSPlant) -> None:
    # ERRATA 12: the uncoupled LMI certifies every mode alone, not the jump system.
    from baselines.lmi.controller import synthesize_controller

    res = synthesize_controller(plant, form="printed", decay=0.05)
    A_cl = closed_loop_continuous(plant, res.gains)
    assert np.all(np.linalg.eigvals(A_cl).real < -0.025 + 1e-9)  # each mode decays at rate decay/2
    assert not ms_stability_continuous(A_cl, plant.Pi).stable
    assert "printed" in res.theorem


@pytest.mark.slow  # infeasible LMIs: SCS runs to its iteration limit
def test_paper_decay_is_infeasible(plant: MJSPlant) -> None:
    # The paper's "+Q_i" (decay 1) is infeasible in both forms on its own plant (docs/synthesis.md).
    from baselines.lmi.controller import synthesize_controller

    for form in ("printed", "coupled"):
        with pytest.raises(SynthesisError, match=rf"Theorem 3, LMI \(30\), {form}.*decay=1,.*CLARABEL: "
                                                 r"status .*infeasible.*SCS.*Try a smaller decay rate"):
            synthesize_controller(plant, form=form, decay=1.0)


def test_observer_paper_plant(plant: MJSPlant) -> None:
    from baselines.lmi.observer_gains import synthesize_observer

    res = synthesize_observer(plant, decay=1.0)
    L = res.gains
    assert L.shape == (2, 2, 5) and np.all(L[:, :, 4] == 0.0)  # ERRATA 3: the free column fixed to 0
    E = plant.W + L @ plant.C_bar @ plant.V  # error dynamics (7)
    ms = ms_stability_continuous(E, plant.Pi)
    assert ms.stable and ms.abscissa_or_radius <= -1.0 + 1e-9
    assert coupled_lyapunov_max_eig(E, res.certificates["P1"], plant.Pi, 1.0) < 0
    np.testing.assert_allclose(res.certificates["T1"], res.certificates["P1"] @ L, atol=1e-12)


def _scalar_plant(a: float, b: float, w: float, c: float, v: float, c_d: float) -> MJSPlant:
    one = np.ones((1, 1, 1))
    return MJSPlant(A=a * one, B=b * one, C=c * one, C_d=c_d * one, D=one, D_d=one, E_d=0.1 * one,
                    W=w * one, V=v * one, Pi=np.zeros((1, 1)), x0=np.ones(1), sigma0=np.ones(1),
                    y_h=np.ones(1))


def test_observer_scalar_closed_form() -> None:
    # One mode, n = q = 1: with P >= 1 the LMI holds for some L iff
    # min_l 2 w + decay + 2 l c v + l^2 c_d^2 / lam^2 < 0, i.e. decay < c^2 v^2 lam^2 / c_d^2 - 2 w.
    from baselines.lmi.observer_gains import synthesize_observer

    w, c, v, c_d, lam = 0.5, 1.0, 1.0, 1.0, 2.0
    threshold = c * c * v * v * lam * lam / (c_d * c_d) - 2 * w  # = 3
    pl = _scalar_plant(-1.0, 1.0, w, c, v, c_d)
    res = synthesize_observer(pl, lam1=lam, decay=threshold - 0.2)
    ell = res.gains[0, 0, 0]
    P = res.certificates["P1"][0, 0, 0]
    assert 2 * P * (w + ell * c * v) + (threshold - 0.2) * P + (P * ell * c_d) ** 2 / lam**2 < 0
    with pytest.raises(SynthesisError, match=r"Theorem 1, LMI \(8\).*decay=3.2"):
        synthesize_observer(pl, lam1=lam, decay=threshold + 0.2, fallback=False)


def test_controller_scalar_closed_form() -> None:
    # x' = a x + b u with its error integral: controllable for b != 0, so any decay is feasible and the
    # poles move left of -decay/2; with b = 0 the integrator's pole at 0 is uncontrollable: infeasible.
    from baselines.lmi.controller import synthesize_controller

    pl = _scalar_plant(0.3, 1.0, -1.0, 1.0, 1.0, 1.0)
    res = synthesize_controller(pl, decay=4.0)
    assert np.all(np.linalg.eigvals(closed_loop_continuous(pl, res.gains)).real < -2.0)
    with pytest.raises(SynthesisError, match="no certified solution"):
        synthesize_controller(_scalar_plant(-1.0, 0.0, -1.0, 1.0, 1.0, 1.0), decay=0.0, fallback=False)


def _random_plant(N: int, n: int, seed: int) -> MJSPlant:
    """Random jump system that is mean-square stabilizable by construction.

    p = n with B_i near I, and one D for all modes: then u can set x' = -alpha x - b D^T xi in every
    mode, and P = [[I, eps D^T], [eps D, b]] is a common Lyapunov matrix (docs/synthesis.md), whatever
    Pi is. q = p_h <= n with V_i invertible and C_i of full column rank lets L_i C_bar_i V_i be any
    matrix; but the observer's LMI (8) also bounds the gain of L_i C_bar_d,i by lam1 (0.8), so a fast
    observer needs a small disturbance term. With G_i = pinv(C_i V_i) C_d,i, c_i = 2 lambda_max(sym W_i)
    + decay and L_i = -k pinv(C_bar_i V_i), P_i = I gives (8) = (c_i - 2k) I + (k/lam1)^2 G_i G_i^T,
    negative at k = lam1^2 / ||G_i||^2 when ||G_i||^2 c_i < lam1^2: C_d,i is scaled so that
    ||G_i||^2 c_i <= lam1^2 / 4 (checked by :func:`_observer_certificate`). Without that scaling
    hypothesis found plants with no certified observer (N=3, n=1, seed=190).
    """
    rng = np.random.default_rng(seed)
    q = max(1, n - 1)
    A = rng.normal(size=(N, n, n))
    B = np.eye(n) + 0.3 * rng.normal(size=(N, n, n))
    D = np.broadcast_to(rng.normal(size=(1, n)) + 0.5, (N, 1, n))
    C = rng.normal(size=(N, n, q))
    C[:, :q, :q] += 3 * np.eye(q)
    R = rng.uniform(0.1, 3.0, size=(N, N))
    np.fill_diagonal(R, 0.0)
    Pi = R - np.diag(R.sum(axis=1))
    W = rng.normal(size=(N, q, q))
    V = np.eye(q) + 0.2 * rng.normal(size=(N, q, q))
    C_d = 0.3 * rng.normal(size=(N, n, 1))
    for i in range(N):
        g2 = float(np.linalg.norm(np.linalg.pinv(C[i] @ V[i]) @ C_d[i], 2) ** 2)
        c = _observer_c(W[i])
        if c > 0 and g2 * c > _LAM1**2 / 4:
            C_d[i] *= np.sqrt(_LAM1**2 / (4 * g2 * c))
    return MJSPlant(A=A, B=B, C=C, C_d=C_d, D=D, D_d=D.copy(),
                    E_d=np.full((N, 1, 1), 0.1), W=W, V=V, Pi=Pi, x0=np.ones(n), sigma0=np.ones(q),
                    y_h=np.ones(1))


_LAM1, _OBS_DECAY = 0.8, 0.1  # synthesize's default lam1; the observer decay of the test below


def _observer_c(W: np.ndarray) -> float:
    return 2 * float(np.linalg.eigvalsh(0.5 * (W + W.T)).max()) + _OBS_DECAY


def _observer_certificate(pl: MJSPlant) -> float:
    """Largest eigenvalue over modes of LMI (8)'s Schur form at P_i = I and the gain of the docstring
    of :func:`_random_plant` (negative: the observer LMI is feasible)."""
    worst = -np.inf
    for i in range(pl.n_modes):
        CV = pl.C_bar[i] @ pl.V[i]
        G = np.linalg.pinv(CV) @ pl.C_d_bar[i]
        g2 = float(np.linalg.norm(G, 2) ** 2)
        k = _LAM1**2 / g2 if g2 > 0 else 1.0
        L = -k * np.linalg.pinv(CV)
        M = pl.W[i] + L @ CV
        X = M + M.T + _OBS_DECAY * np.eye(M.shape[0])  # sum_j Pi_ij P_j = 0 at a common P
        T = L @ pl.C_d_bar[i]
        worst = max(worst, float(np.linalg.eigvalsh(X + T @ T.T / _LAM1**2).max()))
    return worst


@settings(max_examples=12, deadline=None)
@given(st.integers(1, 3), st.integers(1, 3), st.integers(0, 2**31 - 1))
def test_random_stabilizable_systems(N: int, n: int, seed: int) -> None:
    from baselines.ism_synthesis import synthesize

    pl = _random_plant(N, n, seed)
    assert _observer_certificate(pl) < 0  # the generator's claim: a certified observer exists
    # The claim (docs/synthesis.md section 6) is about feasibility of (30): the feasibility design.
    design = synthesize(pl, observer_decay=0.1, design="feasibility-0.25", decay=0.1)
    assert design.recheck_ok and design.mean_square_stable and design.status == "ok"
    assert design.ms_stability.abscissa_or_radius <= -0.1 + 1e-7
    E = pl.W + design.L @ pl.C_bar @ pl.V
    assert ms_stability_continuous(E, pl.Pi).abscissa_or_radius <= -0.1 + 1e-7


def test_theorem4_reports_beta_or_infeasibility(plant: MJSPlant) -> None:
    # Corrected Theorem 4 (ERRATA 11) is feasible on the paper plant only without decay and for zeta
    # near 100, with large gains; beta bounds ||y_d||_inf and exceeds zeta by (38).
    from baselines.lmi.controller import synthesize_controller

    res = synthesize_controller(plant, decay=0.0, zeta=100.0)
    assert res.params["beta"] > 100.0 and "Theorems 3 and 4" in res.theorem
    with pytest.raises(SynthesisError, match="Theorems 3 and 4"):
        synthesize_controller(plant, decay=0.25, zeta=100.0, fallback=False)


def test_bad_input_messages(plant: MJSPlant) -> None:
    from baselines.lmi.controller import synthesize_controller
    from baselines.lmi.observer_gains import synthesize_observer

    with pytest.raises(TypeError, match="plant: expected an mjs_env.MJSPlant, got dict"):
        synthesize_controller({})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="form: expected 'coupled' or 'printed', got 'paper'"):
        synthesize_controller(plant, form="paper")
    with pytest.raises(ValueError, match="decay: expected a finite float >= 0, got -0.1"):
        synthesize_controller(plant, decay=-0.1)
    with pytest.raises(ValueError, match=r"lambdas: expected 3 values"):
        synthesize_controller(plant, lambdas=(0.8, 0.8))
    with pytest.raises(ValueError, match=r"lambdas\[1\]: expected a finite float > 0, got 0"):
        synthesize_controller(plant, lambdas=(0.8, 0, 0.8))
    with pytest.raises(ValueError, match="solver: expected one of"):
        synthesize_observer(plant, solver="MOSEK")
    with pytest.raises(ValueError, match="lam1: expected a finite float > 0"):
        synthesize_observer(plant, lam1=-1.0)
    with pytest.raises(ValueError, match="Pi: every row must sum to zero"):
        plant.replace(Pi=np.array([[-1.0, 2.0], [1.0, -1.0]]))


def test_synthesize_cli(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    import json

    from mjs_ism.cli import main

    out = tmp_path / "s.json"
    assert main(["synthesize", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert {"K", "L", "status", "recheck_ok", "mean_square_stable", "solve_time_s"} <= set(data)
    assert data["status"] == "ok" and data["mean_square_stable"] and data["recheck_ok"]
    assert np.array(data["K"]).shape == (2, 1, 5) and np.array(data["L"]).shape == (2, 2, 5)
    # The command prints the gains the ism baseline runs with (same defaults as synthesize()).
    import gymnasium as gym

    from baselines.registry import ism_design

    env = gym.make("MJS-ISM-v0")
    design = ism_design(env.unwrapped.config)  # type: ignore[attr-defined]
    np.testing.assert_allclose(np.array(data["K"]), design.K, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(np.array(data["L"]), design.L, rtol=1e-9, atol=1e-12)
    # The paper's decay rate in the printed form is infeasible: a clear error, exit code 2.
    assert main(["synthesize", "--form", "printed"]) == 2
    assert "printed uncoupled form" in capsys.readouterr().err


def test_printed_gains_satisfy_coupled_not_printed_lmi(plant: MJSPlant) -> None:
    # ERRATA 13 and the new note in docs/synthesis.md: with u1 = -K x_bar the printed gains admit a
    # certificate of the coupled LMI (30) (decay 0 and 0.05), but none of the printed uncoupled LMI, not
    # even without decay (mode 2 alone is unstable under them); with u1 = +K x_bar nothing certifies them.
    from baselines.lmi.controller import certify_gains
    from baselines.printed import PRINTED_K, PRINTED_SIGN

    for decay in (0.0, 0.05):
        res = certify_gains(plant, PRINTED_SIGN * PRINTED_K, form="coupled", decay=decay)
        assert res.recheck_ok and all(m < -1e-6 for m in res.margins.values())
    with pytest.raises(SynthesisError, match="printed form, decay=0"):
        certify_gains(plant, PRINTED_SIGN * PRINTED_K, form="printed", decay=0.0, fallback=False)
    with pytest.raises(SynthesisError, match="coupled form, decay=0"):
        certify_gains(plant, PRINTED_K, form="coupled", decay=0.0, fallback=False)


def test_guaranteed_cost_design_is_certified_and_its_bound_holds(plant: MJSPlant) -> None:
    """docs/synthesis.md 3.1: the ism design passes the numpy re-check, both mean-square tests, and its
    bound tr(G^T P G) is recomputed from the certificate (independent of the solver's tr Z)."""
    from baselines.ism_synthesis import DESIGNS, synthesize
    from baselines.lmi.cost import cost_directions

    d = synthesize(plant, dt=0.01)
    assert d.design == "guaranteed-cost" and d.status == "ok" and d.recheck_ok
    assert d.ms_stability.abscissa_or_radius < 0 and d.ms_sampled is not None and d.ms_sampled.stable
    assert all(m < -1e-3 for m in d.controller.margins.values())
    cost = DESIGNS["guaranteed-cost"]["cost"]
    P = d.controller.certificates["P2"]
    # The cost inequality in P (Schur complement of the added columns), checked in numpy per mode.
    Acl = plant.A_bar + plant.B_bar @ d.K
    for i in range(plant.n_modes):
        Cz = cost.output_matrix(plant, i)
        X = P[i] @ Acl[i] + Acl[i].T @ P[i] + sum(plant.Pi[i, j] * P[j] for j in range(plant.n_modes))
        X = X + Cz.T @ Cz + cost.u_weight * d.K[i].T @ d.K[i]
        assert np.linalg.eigvalsh(0.5 * (X + X.T)).max() < 0
    G = cost_directions(plant, cost.horizon)
    bound = sum(np.trace(G[i].T @ P[i] @ G[i]) for i in range(plant.n_modes))
    assert bound == pytest.approx(d.controller.params["cost_bound"], rel=1e-12)
    old = synthesize(plant, design="feasibility-0.25")
    assert old.design == "feasibility-0.25"
    np.testing.assert_allclose(old.K[0, 0], [0.983, 5.073, 0.138, -0.747, 0.251], atol=2e-3)


def test_lambda_columns_bound_the_certified_cost(plant: MJSPlant) -> None:
    """Note 25 (docs/controller.md): the cost-augmented (30) is feasible at the design's weights and
    infeasible at 10x the same weights (the lambda terms grow like |P|^2, the cost terms like |P|)."""
    from baselines.lmi.controller import synthesize_controller
    from baselines.lmi.cost import GuaranteedCost

    ok = synthesize_controller(plant, decay=0.0, cost=GuaranteedCost(), margin=1e-3, fallback=False)
    assert ok.recheck_ok
    big = GuaranteedCost(e_weight=0.1, xi_weight=30.0, u_weight=1e-3)
    with pytest.raises(SynthesisError) as info:
        synthesize_controller(plant, decay=0.0, cost=big, margin=1e-3, fallback=False)
    assert info.value.solvers_tried == ("CLARABEL",)
    assert all(st != "optimal" for st in info.value.statuses)


@pytest.mark.slow  # infeasible LMIs: SCS runs to its iteration limit
def test_synthesis_error_carries_data_and_hints_from_it(plant: MJSPlant) -> None:
    """ISSUE 11: an SCS-only failure suggests Clarabel; the paper plant's limits are quoted only for
    the paper plant; the exception's attributes, not its text, say what was tried."""
    from baselines.lmi.controller import synthesize_controller

    with pytest.raises(SynthesisError) as info:
        synthesize_controller(plant, decay=1.0, solver="SCS")
    e = info.value
    assert e.solvers_tried == ("SCS",) and "solver='CLARABEL'" in e.hints
    assert any("paper plant" in h for h in e.hints)
    with pytest.raises(SynthesisError) as info2:
        synthesize_controller(plant, decay=1.0, fallback=False)
    assert info2.value.solvers_tried == ("CLARABEL",) and "solver='SCS'" in info2.value.hints
    other = plant.replace(Pi=2.0 * plant.Pi)  # not the paper plant (its limits do not apply)
    with pytest.raises(SynthesisError) as info3:
        synthesize_controller(other, decay=1.0, fallback=False)
    assert not any("paper plant" in h for h in info3.value.hints)
    assert str(info3.value).startswith(info3.value.theorem + ": no certified solution.")


def test_design_names_agree_with_the_cli() -> None:
    from baselines.ism_synthesis import DEFAULT_DESIGN, DESIGNS
    from baselines.synthesize_cmd import DESIGN_NAMES

    assert DESIGN_NAMES == tuple(DESIGNS) and DESIGN_NAMES[0] == DEFAULT_DESIGN


@pytest.mark.parametrize(("N", "n", "seed"), [(2, 1, 0), (3, 1, 1), (2, 3, 0)])
def test_guaranteed_cost_design_on_other_plants(N: int, n: int, seed: int) -> None:
    """The ism design on plants other than the paper's: where the design's weights are more than the
    lambda columns of (30) admit (note 25; the first two plants), synthesize() scales them down and
    says so in ``cost_scale``; the result is certified and mean-square stable either way."""
    from baselines.ism_synthesis import synthesize
    from baselines.lmi.cost import GuaranteedCost

    pl = _random_plant(N, n, seed)
    d = synthesize(pl, dt=0.01)
    assert d.status == "ok" and d.recheck_ok and d.mean_square_stable
    scale = d.controller.params["cost_scale"]
    assert scale == (1.0 if (N, n, seed) == (2, 3, 0) else 0.1)
    if scale < 1.0:
        with pytest.raises(SynthesisError):
            synthesize(pl, cost=GuaranteedCost())  # the weights given explicitly: no scaling


def test_guaranteed_cost_falls_back_loudly_where_it_has_no_certified_solution():
    """On the paper plant with switching 4x slower, no scale of the guaranteed-cost weights is certified
    (Clarabel fails on the cost LMI): synthesize() then uses the feasibility design, warns, and records
    it in the design's name and params; the result is still certified and mean-square stable."""
    import warnings

    from baselines.ism_synthesis import SynthesisFallbackWarning, synthesize

    plant = paper_plant().replace(Pi=np.array([[-0.5, 0.5], [0.225, -0.225]]))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        design = synthesize(plant, dt=0.01)
    assert any(issubclass(w.category, SynthesisFallbackWarning) for w in caught)
    assert design.design == "guaranteed-cost (fallback: feasibility-0.25)"
    assert design.controller.params["fallback"] == "feasibility-0.25"
    assert design.controller.params["cost_scale"] == 0.0
    assert design.controller.recheck_ok and design.status == "ok"
    # the paper plant itself needs no fallback
    with warnings.catch_warnings():
        warnings.simplefilter("error", SynthesisFallbackWarning)
        assert synthesize(paper_plant()).design == "guaranteed-cost"


def test_a_plant_that_never_switches_is_refused_in_seconds_not_minutes(monkeypatch):
    """A zero generator (a scenario file without switching): no design is certified. Every try of
    synthesize() -- the cost scales and the feasibility fallback -- is Clarabel alone, so the refusal
    comes in seconds; SCS would take minutes to give up on each."""
    import baselines.ism_synthesis as ism_synthesis
    from baselines.ism_synthesis import synthesize

    calls: list[dict] = []
    real = ism_synthesis.synthesize_controller

    def spy(plant, **kw):
        calls.append(kw)
        return real(plant, **kw)

    monkeypatch.setattr(ism_synthesis, "synthesize_controller", spy)
    plant = paper_plant().replace(Pi=np.zeros((2, 2)))
    with pytest.raises(SynthesisError, match="no certified solution") as err:
        synthesize(plant, dt=0.01)
    assert err.value.solvers_tried == ("CLARABEL",)
    assert len(calls) >= 2 and all(kw.get("fallback") is False for kw in calls), calls
