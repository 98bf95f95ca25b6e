"""Developer tools that measure one checkout against another (not part of the wheel).

``python -m tools.vision_ab`` / ``tools.network_ab``: two checkouts' vision sensors
or network kernels side by side in one process (bits and speed; ``tools.ab``
loads the copy); ``python -m tools.ceiling``: the batch with and without vision
in alternating processes; ``python -m tools.swarm_ab OLD NEW``: two checkouts'
cost per robot-tick at several swarm sizes, in alternating processes. Run them
from the repository root.
"""
