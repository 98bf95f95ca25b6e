"""swarmevo.analysis."""
