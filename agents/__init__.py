"""RL agents for MJS-ISM-v0: training (:mod:`agents.train`, ``train(TrainConfig(...))``), behaviour
cloning from the model-based expert (:mod:`agents.bc`, ``run_bc(BCConfig(...))``) and loading saved
agents as policies (:func:`agents.load.load_policy`). Both pipelines build on :mod:`agents.runs`
(run folders, records, checkpoints) and :mod:`agents.envs` (the SB3 env stacks); train uses bc's warm
start, bc imports nothing of train (no cycle), and no module here imports the command line (``mjs_ism``).

Importing this package stays light: torch and stable-baselines3 load only when a submodule needs them.
"""
