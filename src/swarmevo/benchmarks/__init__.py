"""swarmevo.benchmarks."""
