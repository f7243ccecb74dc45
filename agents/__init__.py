"""RL agents for MJS-ISM-v0: training (:mod:`agents.train`), behaviour cloning from the model-based
expert (:mod:`agents.bc`) and loading saved agents as policies (:func:`agents.load.load_policy`).

Importing this package stays light: torch and stable-baselines3 load only when a submodule needs them.
"""
