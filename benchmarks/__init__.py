"""Benchmarks on top of the env, the baselines and the agents: comparison, throughput, paper figures."""
