"""swarmevo."""
