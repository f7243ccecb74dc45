"""Named model-based baselines: ``make_baseline(name, config, **kwargs)``.

The names are a public contract (the comparison command and saved results use them):

=====================  ==================================================================================
name                   policy
=====================  ==================================================================================
``ism``                corrected design, ``design="guaranteed-cost"``: K minimizes a guaranteed-cost bound in
                       the coupled LMI (30), observer LMI (8) at decay 2, observer re-initialized at seen
                       jumps and residual test for unseen ones, ``s(0) = 0``, boundary-layer switching;
                       actuator bound + reference feedforward only where the first input exceeds
                       ``u_max`` (not on the paper plant; docs/synthesis.md 3.2)
``ism-feasibility``    the ``ism`` shipped before (``design="feasibility-0.25"``): (30) coupled solved as a
                       feasibility problem at decay 0.25, observer decay 0, no residual test
``ism-printed``        the paper as printed (printed L_i, K_i, ``s(0) = F x_bar(0)``, sign law, ``omega``
                       continuous at jumps, ``omega(0) = 0``) but with the stable ``u1 = -K x_bar``
``ism-printed-literal`` the same with ``u1 = +K x_bar`` exactly as printed (diverges, ERRATA 13)
``ism-lq``             ISM layer (corrected observer and surface) over the ``jump-lq`` nominal: its gains
                       and exact reference terms
``ism-lq-ff``          the previous ``ism-lq``: the same layer over the ``jump-lq-ff`` nominal
``jump-lq``            jump-aware LQ state feedback (coupled Riccati, sampled) + the exact reference
                       terms of the jump system (affine part of the value function), docs/jump-lq.md
``jump-lqg``           the causal yardstick: jump-aware LQ with the env's own weights on the plant extended
                       with its disturbance model + Kalman filter, feedforward of the estimates
                       (docs/jump-lqg.md); also for ``observation="output"``
``jump-lq-ff``         the previous ``jump-lq``: same Riccati design with the project's first weights +
                       per-mode steady-state feedforward (``jump-lq`` with ``reference="feedforward"``)
``lqr-per-mode``       per-mode LQR ignoring the jumps + steady-state feedforward
``printed-gains``      ``u = -K_printed x_bar`` (no observer, no ISM)
``zero``               ``u = 0``
=====================  ==================================================================================

Designs are computed from ``config.plant`` and ``config.dt`` and cached per plant object, so making
the same baseline many times (one per evaluation) solves the LMIs/Riccati equations once.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from baselines.policy import ModelPolicy, check_config
from mjs_env.plant import plant_key
from mjs_env.settings import EnvConfig

__all__ = ["BASELINES", "design_cache_clear", "ism_design", "lqg_design", "make_baseline"]

BASELINES: dict[str, str] = {
    "ism": "corrected ISM: guaranteed-cost gains from the coupled LMI (30), observer decay 2 re-initialized "
           "at jumps (seen and unseen), s(0)=0, boundary-layer switching",
    "ism-feasibility": "the earlier corrected ISM: coupled LMI (30) as a feasibility problem at decay 0.25, "
                       "observer decay 0",
    "ism-printed": "the paper's ISM as printed (printed L_i, K_i, s(0)=F x(0), sign law, no observer "
                   "re-init) with the stable sign u1 = -K x_bar",
    "ism-printed-literal": "the paper's ISM exactly as printed, u1 = +K x_bar (diverges, ERRATA 13)",
    "ism-lq": "ISM layer (corrected observer and surface) over the jump-lq nominal (its gains and exact "
              "reference terms)",
    "ism-lq-ff": "the previous ism-lq: ISM layer over the jump-lq-ff nominal (first weights, steady-state "
                 "feedforward)",
    "jump-lq": "jump-aware LQ state feedback (sampled coupled Riccati) with the exact reference terms "
               "of the jump system (affine part of the value function)",
    "jump-lqg": "the causal yardstick: jump-aware LQ with the env's own cost weights on the plant extended "
                "with its disturbance model, Kalman filter on the disturbance states (and on x with "
                "observation='output'), feedforward of the estimates (docs/jump-lqg.md)",
    "jump-lqg-stationary": "the earlier jump-lqg: its stationary (infinite-horizon) law, rates 'auto' of "
                           "that law (the yardstick of MJS-Bench v1)",
    "jump-lq-ff": "the previous jump-lq: sampled coupled Riccati with per-mode steady-state feedforward",
    "lqr-per-mode": "per-mode LQR ignoring the jumps, with steady-state feedforward",
    "printed-gains": "plain linear feedback u = -K_printed x_bar (no observer, no ISM)",
    "zero": "u = 0",
}

# Designs per (plant content, dt, kind, keywords): equal plants share one design, whatever their identity.
_CACHE: dict[tuple[str, float, str, str], Any] = {}


def design_cache_clear() -> None:
    """Forget the cached designs."""
    _CACHE.clear()


def _cached(kind: str, config: EnvConfig, kwargs: dict[str, Any], make: Callable[[], Any]) -> Any:
    key = (plant_key(config.plant), float(config.dt), kind, repr(sorted(kwargs.items())))
    if key not in _CACHE:
        _CACHE[key] = make()
    return _CACHE[key]


def ism_design(config: EnvConfig, **synthesis: Any) -> Any:
    """The (cached) :class:`baselines.ism_synthesis.ISMDesign` the ``ism`` baseline uses for ``config.plant``.

    ``synthesis`` goes to :func:`baselines.ism_synthesis.synthesize` (``design="feasibility-0.25"`` gives the
    ``ism-feasibility`` gains); the sampled mean-square test runs at ``config.dt`` and the actuator
    bound uses ``config.u_max`` where the unbounded design's first input exceeds its budget
    (``u_max=None`` in ``synthesis`` never bounds, ``actuator="always"`` always does; docs/synthesis.md
    3.2). ``u_max`` and ``actuator`` are part of the cache key.
    """
    from baselines.ism_synthesis import synthesize

    check_config(config, need_state=False, need_mode=False, who="ism_design")
    kw = {"dt": float(config.dt), "u_max": float(config.u_max), **synthesis}
    return _cached("lmi", config, kw, lambda: synthesize(config.plant, **kw))


def _observer_gains(config: EnvConfig, synthesis: dict[str, Any]) -> np.ndarray:
    from baselines.ism_synthesis import DEFAULT_DESIGN, DESIGNS
    from baselines.lmi.observer_gains import synthesize_observer

    kw = {"decay": DESIGNS[DEFAULT_DESIGN]["observer_decay"], **synthesis}  # the ism observer by default
    res = _cached("observer", config, kw, lambda: synthesize_observer(config.plant, **kw))
    return np.asarray(res.gains)


def _jump_lq(config: EnvConfig, lq: dict[str, Any]) -> Any:
    from baselines.riccati import jump_lq

    return _cached("jump_lq", config, lq, lambda: jump_lq(config.plant, config.dt, **lq))


def _make_ism(config: EnvConfig, synthesis: dict[str, Any] | None = None, **kw: Any) -> ModelPolicy:
    from baselines.ism import ISMPolicy

    design = ism_design(config, **dict(synthesis or {}))
    # The reference feedforward only where the actuator bound ran (docs/synthesis.md 3.2).
    opts: dict[str, Any] = {"feedforward": design.feedforward, **kw}
    return ISMPolicy(config, design.L, design.K, name="ism", **opts)


def _make_ism_feasibility(config: EnvConfig, synthesis: dict[str, Any] | None = None,
                          **kw: Any) -> ModelPolicy:
    from baselines.ism import ISMPolicy

    # As shipped: no actuator bound (u_max=None) unless synthesis= asks for one.
    design = ism_design(config, **{"design": "feasibility-0.25", "u_max": None, **dict(synthesis or {})})
    opts: dict[str, Any] = {"unseen_jump_factor": None, **kw}  # as shipped: no residual test
    return ISMPolicy(config, design.L, design.K, name="ism-feasibility", **opts)


def _make_ism_printed(config: EnvConfig, literal: bool, **kw: Any) -> ModelPolicy:
    from baselines.ism import ISMPolicy
    from baselines.printed import PRINTED_K, PRINTED_L

    _check_paper_sizes(config, PRINTED_K.shape, "ism-printed")
    opts: dict[str, Any] = dict(switching="sign", surface="printed", reinit_at_jumps=False,
                                sigma_hat0="omega0", unseen_jump_factor=None)
    opts.update(kw)
    K = PRINTED_K if literal else -PRINTED_K
    return ISMPolicy(config, PRINTED_L, K, name="ism-printed-literal" if literal else "ism-printed", **opts)


def _make_ism_lq(config: EnvConfig, synthesis: dict[str, Any] | None = None,
                 lq: dict[str, Any] | None = None, **kw: Any) -> ModelPolicy:
    """ISM over the ``jump-lq`` nominal: its gains and exact reference terms (``lq``: keywords of
    :func:`baselines.riccati.jump_lq_tracking`, as ``jump-lq`` takes them)."""
    from baselines.ism import ISMPolicy

    L = _observer_gains(config, dict(synthesis or {}))
    design, terms = _jump_lq_tracking(config, dict(lq or {}))
    return ISMPolicy(config, L, design.K, feedforward=terms.N_ff, name="ism-lq", **kw)


def _make_ism_lq_ff(config: EnvConfig, synthesis: dict[str, Any] | None = None,
                    lq: dict[str, Any] | None = None, **kw: Any) -> ModelPolicy:
    """The previous ``ism-lq``: ISM over the ``jump-lq-ff`` nominal (first weights, steady-state
    feedforward)."""
    from baselines.ism import ISMPolicy
    from baselines.linear import reference_feedforward

    L = _observer_gains(config, dict(synthesis or {}))
    K = np.asarray(_jump_lq(config, dict(lq or {})).K)
    return ISMPolicy(config, L, K, feedforward=reference_feedforward(config.plant, K), name="ism-lq-ff",
                     **kw)


def _jump_lq_tracking(config: EnvConfig, lq: dict[str, Any]) -> Any:
    from baselines.riccati import jump_lq_tracking

    # u_max sets the input weight: it belongs to the cache key (the key already has plant and dt).
    return _cached("jump_lq_tracking", config, {**lq, "u_max": config.u_max},
                   lambda: jump_lq_tracking(config.plant, config.dt, config.u_max, **lq))


def _make_jump_lq(config: EnvConfig, reference: str = "value", **lq: Any) -> ModelPolicy:
    from baselines.linear import REFERENCES, LinearPolicy
    from mjs_env._checks import one_of

    if one_of("reference", reference, REFERENCES) == "feedforward":
        return _make_jump_lq_ff(config, **lq)
    design, terms = _jump_lq_tracking(config, lq)
    return LinearPolicy(config, design.K, feedforward=terms.N_ff, name="jump-lq")


def lqg_design(config: EnvConfig, rates: str = "auto", **options: Any) -> Any:
    """The (cached) :class:`baselines.lqg.LQGDesign` of ``jump-lqg`` for ``config``: its plant, ``dt``,
    ``u_max``, ``e_scale``, ``r_u``, ``observation`` and the switching rates ``rates`` selects
    (:func:`baselines.lqg.design_plant`: ``"auto"``, ``"task"`` or ``"nominal"``). ``options`` go to
    :func:`baselines.lqg.jump_lqg`."""
    from baselines.lqg import LQG_DEFAULTS, check_horizon, design_plant, jump_lqg

    env: dict[str, Any] = {"u_max": config.u_max, "e_scale": config.e_scale, "r_u": config.r_u,
                           "observation": config.observation,
                           "disturbance_amplitude": config.disturbance_amplitude}
    key = {**options, **env, "rates": rates, "rate_scale_range": config.rate_scale_range}
    horizon = check_horizon(options.get("horizon", LQG_DEFAULTS["horizon"]))
    plant = design_plant(config, rates, horizon=horizon)
    return _cached("jump_lqg", config, key, lambda: jump_lqg(plant, config.dt, **env, **options))


def _make_jump_lqg(config: EnvConfig, design: dict[str, Any] | None = None, **kw: Any) -> ModelPolicy:
    from baselines.lqg import LQGPolicy

    return LQGPolicy(config, lqg_design(config, **dict(design or {})), **kw)


def _make_jump_lqg_stationary(config: EnvConfig, design: dict[str, Any] | None = None,
                              **kw: Any) -> ModelPolicy:
    from baselines.lqg import LQGPolicy

    return LQGPolicy(config, lqg_design(config, **{"horizon": "infinite", **dict(design or {})}),
                     name="jump-lqg-stationary", **kw)


def _make_jump_lq_ff(config: EnvConfig, **lq: Any) -> ModelPolicy:
    from baselines.linear import LinearPolicy

    design = _jump_lq(config, lq)
    return LinearPolicy(config, design.K, feedforward="steady_state", name="jump-lq-ff")


def _make_per_mode(config: EnvConfig, **lq: Any) -> ModelPolicy:
    from baselines.linear import LinearPolicy
    from baselines.riccati import per_mode_lqr

    design = _cached("per_mode", config, lq, lambda: per_mode_lqr(config.plant, config.dt, **lq))
    return LinearPolicy(config, design.K, feedforward="steady_state", name="lqr-per-mode")


def _make_printed_gains(config: EnvConfig) -> ModelPolicy:
    from baselines.linear import printed_gains_policy
    from baselines.printed import PRINTED_K

    _check_paper_sizes(config, PRINTED_K.shape, "printed-gains")
    return printed_gains_policy(config)


def _make_zero(config: EnvConfig) -> ModelPolicy:
    from baselines.linear import ZeroPolicy

    return ZeroPolicy(config)


def _check_paper_sizes(config: EnvConfig, K_shape: tuple[int, ...], name: str) -> None:
    p = config.plant
    if (p.n_modes, p.n_inputs, p.n_aug) != tuple(K_shape):
        raise ValueError(f"{name}: the printed gains have shape {tuple(K_shape)} (modes, inputs, n + n_y) "
                         f"and only fit the paper's plant, got a plant with shape "
                         f"({p.n_modes}, {p.n_inputs}, {p.n_aug})")


# Baselines that run on observation="output" as well (they estimate the plant state).
_OUTPUT_OK = frozenset({"jump-lqg", "jump-lqg-stationary"})

_FACTORIES: dict[str, Callable[..., ModelPolicy]] = {
    "ism": _make_ism,
    "ism-feasibility": _make_ism_feasibility,
    "ism-printed": lambda config, **kw: _make_ism_printed(config, literal=False, **kw),
    "ism-printed-literal": lambda config, **kw: _make_ism_printed(config, literal=True, **kw),
    "ism-lq": _make_ism_lq,
    "ism-lq-ff": _make_ism_lq_ff,
    "jump-lq": _make_jump_lq,
    "jump-lqg": _make_jump_lqg,
    "jump-lqg-stationary": _make_jump_lqg_stationary,
    "jump-lq-ff": _make_jump_lq_ff,
    "lqr-per-mode": _make_per_mode,
    "printed-gains": _make_printed_gains,
    "zero": _make_zero,
}


def make_baseline(name: str, config: EnvConfig, **kwargs: Any) -> ModelPolicy:
    """Build the baseline ``name`` for the env whose configuration is ``config``.

    Parameters
    ----------
    name : str
        One of :data:`BASELINES`.
    config : EnvConfig
        ``env.unwrapped.config`` of the env the policy will act on.
    **kwargs
        ``ism``, ``ism-feasibility``: ``synthesis=dict(...)`` for :func:`baselines.ism_synthesis.synthesize`
        (``design=``, ``observer_decay=``, ``cost=``, ...), other keywords for
        :class:`baselines.ism.ISMPolicy` (``alpha``, ``epsilon``, ``switching``, ``boundary_width``,
        ``unseen_jump_factor``, ...).
        ``ism-printed(-literal)``: :class:`~baselines.ism.ISMPolicy` keywords (override the printed
        choices). ``ism-lq``: ``synthesis=`` (observer LMI), ``lq=`` (for
        :func:`baselines.riccati.jump_lq_tracking`) and ISMPolicy keywords; ``ism-lq-ff`` the same with
        ``lq=`` for :func:`baselines.riccati.jump_lq`. ``jump-lqg``: ``design=`` (``rates=`` and the
        options of :func:`baselines.lqg.jump_lqg`) and :class:`baselines.lqg.LQGPolicy` keywords.
        ``jump-lq``: ``reference="value"`` (default) or ``"feedforward"`` (= ``jump-lq-ff``) and the
        keywords of :func:`baselines.riccati.jump_lq_tracking` (``Q``, ``R``). ``jump-lq-ff``,
        ``lqr-per-mode``: keywords of the Riccati design (``Q``, ``R``). ``printed-gains``, ``zero``: none.

    Raises
    ------
    ValueError
        Unknown name (the message lists the valid ones), or a config the policy cannot use.
    TypeError
        ``config`` is not an :class:`~mjs_env.settings.EnvConfig`, or unexpected keywords.
    """
    if not isinstance(name, str) or name not in _FACTORIES:
        raise ValueError(f"baseline: expected one of {sorted(BASELINES)}, got {name!r}")
    # Check what the policy reads before any design is solved (a clear error, no wasted LMI solve).
    needs = name != "zero"
    check_config(config, need_state=needs and name not in _OUTPUT_OK,
                 need_mode=needs and name not in _MODE_ESTIMATED, who=f"baseline {name!r}")
    return _FACTORIES[name](config, **kwargs)


# ------------------------------------------------------------------------- hidden-mode track
# Policies for observe_mode=False: a causal mode estimate (baselines.mode_estimation) drives a
# mode-observing baseline. They read the state, not the mode, so make_baseline checks only the former.
def _make_hidden(name: str) -> Callable[..., ModelPolicy]:
    def make(config: EnvConfig, **kw: Any) -> ModelPolicy:
        from baselines.mode_estimation import hidden_mode_policy

        return hidden_mode_policy(name, config, make_baseline, **kw)

    return make


_MODE_ESTIMATED = frozenset({"jump-lq-hidden", "jump-lqg-hidden", "jump-lqg-stationary-hidden", "ism-hidden",
                             "ism-lq-hidden"})
BASELINES.update({
    "jump-lq-hidden": "jump-lq driven by a causal mode estimate (HMM filter: output equation, ZOH "
                      "one-step residual, Markov prior); for observe_mode=False",
    "jump-lqg-hidden": "jump-lqg driven by the same causal mode estimate; for observe_mode=False",
    "jump-lqg-stationary-hidden": "jump-lqg-stationary driven by the same causal mode estimate (the "
                                  "hidden-mode yardstick of MJS-Bench v1)",
    "ism-hidden": "ism driven by the same causal mode estimate; for observe_mode=False",
    "ism-lq-hidden": "ism-lq driven by the same causal mode estimate; for observe_mode=False",
})
_FACTORIES.update({name: _make_hidden(name) for name in sorted(_MODE_ESTIMATED)})
