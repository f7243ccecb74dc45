"""Speed benchmarks: each prints its figure and the comparison it ran in the same process."""
