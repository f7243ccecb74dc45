# synthesis helper (lmi.py and riccati.py are imported from their modules: they pull in cvxpy/scipy)
from baselines.errors import SynthesisError  # noqa: E402,F401
from baselines.printed import PRINTED_K, PRINTED_L, PRINTED_SIGN  # noqa: E402,F401
from baselines.stability import StabilityResult, ms_stability_continuous, ms_stability_sampled  # noqa: E402,F401
