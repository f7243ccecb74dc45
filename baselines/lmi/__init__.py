"""LMI synthesis of the disturbance observer (Theorem 1) and the nominal controller (Theorems 3, 4).

:mod:`baselines.lmi.solve` holds the plumbing (the solve with its fallback, the margins and the numpy
re-check), :mod:`baselines.lmi.observer_gains` LMI (8), :mod:`baselines.lmi.controller` LMIs (30), (37),
(38) and the certificate search for given gains, :mod:`baselines.lmi.cost` the guaranteed-cost
objective. The package itself imports none of them: import each from its module.

The named designs of the ISM scheme and :func:`~baselines.ism_synthesis.synthesize` (both LMIs, the
certificates, the fallback and the actuator bound) are in :mod:`baselines.ism_synthesis`.

Every LMI is a ``cp.bmat`` of named variables with the lower blocks written as transposes of the upper
ones; strict inequalities are imposed with a margin (``<= -10 margin I``) beyond the solver tolerance and
re-checked in numpy after the solve: each block's largest eigenvalue must be ``< -margin``. A solution
that fails its re-check is never returned: :class:`~baselines.errors.SynthesisError` is raised instead.
Clarabel is the default solver and SCS the named fallback.

Corrections to the paper applied here (see ``docs/paper-errata.md`` and ``docs/synthesis.md``):

* (8), ERRATA 3, 4: the term is ``T_1i C_bar_i V_i``; only the first ``n`` columns of ``L_i`` act in the
  error dynamics (7) (``C_bar_i`` has zero rows for the integral), so we fix the free columns to zero by
  writing ``T_1i = [T_x, 0]``; then ``L_i = P_1i^-1 T_1i`` has zero last columns too.
* (30), ERRATA 10: the Schur complement needs ``-lambda^2 I`` on the diagonal.
* (30), ERRATA 12: ``form="coupled"`` (default) adds ``pi_ii Q_i`` to the (1,1) block and the blocks
  ``sqrt(pi_ij) Q_i`` against ``-Q_j`` for ``j != i``: the Schur complement of
  ``sum_{j != i} pi_ij Q_i Q_j^-1 Q_i``, which is what ``Q_i (sum_j pi_ij P_j) Q_i`` contributes.
  ``form="printed"`` keeps the paper's uncoupled LMI for reproduction.
* (37)/(38), ERRATA 11: the dimensionally consistent (38), ``zeta`` fixed (or searched on a grid) and
  ``x_bar(0)^T P_2i x_bar(0) <= zeta`` imposed separately as an LMI.

The decay term: the paper's ``+Q_i`` in (30) is ``Gamma < -P_2i``, i.e. the generator of
``V = x_bar^T P_2i x_bar`` satisfies ``LV <= -V``. We write it ``+decay Q_i`` (and ``+decay P_1i`` in
(8)), so ``decay`` is the certified decay rate of the mean-square Lyapunov function: the second moment
of the undisturbed loop decays at least like ``exp(-decay t)``. ``decay = 1`` is the paper's value.

Sign convention: ``u1 = +K_i x_bar`` (16) with ``K_i = T_2i Q_i^-1``.
"""
