"""swarmevo.arena."""
