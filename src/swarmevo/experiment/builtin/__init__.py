"""The built-in experiment files (``*.toml`` here) and the functions that list and load them."""

from swarmevo.experiment.registry import builtin_names, list_experiments, load_experiment

__all__ = ["builtin_names", "list_experiments", "load_experiment"]
