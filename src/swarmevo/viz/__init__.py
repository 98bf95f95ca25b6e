"""swarmevo.viz."""
