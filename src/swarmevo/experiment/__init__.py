"""swarmevo.experiment."""
