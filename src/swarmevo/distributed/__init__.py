"""swarmevo.distributed."""
