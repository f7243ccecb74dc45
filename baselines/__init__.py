# synthesis helper (lmi/ and riccati.py are imported from their modules: they pull in cvxpy/scipy)
from baselines.errors import SynthesisError  # noqa: E402,F401
from baselines.printed import PRINTED_K, PRINTED_L, PRINTED_SIGN  # noqa: E402,F401
from baselines.stability import StabilityResult, ms_stability_continuous, ms_stability_sampled  # noqa: E402,F401

# isort: split
# controller helper (observer, ISM and linear policies, the named baselines)
from baselines.ism import ISMPolicy  # noqa: E402,F401
from baselines.linear import LinearPolicy, ZeroPolicy  # noqa: E402,F401
from baselines.observer import DisturbanceObserver  # noqa: E402,F401
from baselines.registry import BASELINES, make_baseline  # noqa: E402,F401
