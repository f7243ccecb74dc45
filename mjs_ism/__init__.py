"""The ``mjs-ism`` command line: the one place that wires the env, the baselines and the agents."""
