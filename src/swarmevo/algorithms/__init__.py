"""The on-board algorithms (docs/spec.md §3, §3.6-§3.9): one robot's evolution each.

``base`` holds the contract every algorithm keeps (:class:`OnBoardAlgorithm`)
and what they share (fitness records, offspring info); ``island`` is the
paper's (mu+1) island EA; ``mu1online``, ``medea`` the baselines, ``odneat``
odNEAT; ``registry`` maps a treatment's ``algorithm`` name to its robots, its
exchange rule and its checkpoint format; ``testing`` checks that an algorithm
keeps the contract.
"""

from swarmevo._lazy import lazy_exports

_EXPORTS = {
    "OnBoardAlgorithm": "swarmevo.algorithms.base",
    "FitnessRecord": "swarmevo.algorithms.base",
    "OffspringInfo": "swarmevo.algorithms.base",
    "random_genome": "swarmevo.algorithms.base",
    "Island": "swarmevo.algorithms.island",
    "IslandParams": "swarmevo.algorithms.island",
    "Emigrant": "swarmevo.algorithms.island",
    "random_population": "swarmevo.algorithms.island",
    "Mu1Online": "swarmevo.algorithms.mu1online",
    "Mu1OnlineParams": "swarmevo.algorithms.mu1online",
    "MedeaRobot": "swarmevo.algorithms.medea",
    "MedeaParams": "swarmevo.algorithms.medea",
    "OdneatRobot": "swarmevo.algorithms.odneat",
    "OdneatParams": "swarmevo.algorithms.odneat",
    "ALGORITHMS": "swarmevo.algorithms.registry",
    "REGISTRY": "swarmevo.algorithms.registry",
    "check_algorithm": "swarmevo.algorithms.testing",
    "make_robot": "swarmevo.algorithms.registry",
    "meet": "swarmevo.algorithms.registry",
}

__getattr__, __dir__, _names = lazy_exports(__name__, globals(), _EXPORTS)
__all__ = list(_names)
