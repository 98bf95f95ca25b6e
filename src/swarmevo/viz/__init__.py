"""swarmevo.viz: arena snapshots (paper Fig. 6), clips, network drawings (Fig. 3).

Every drawing function returns a matplotlib ``Figure`` (for notebooks):

- :func:`draw_scene` (``viz.scene``): one ``ArenaBatch.scene(a)`` dict, docs/spec.md §4;
- :func:`animate` (``viz.clips``): a GIF/MP4 clip of a running batch;
- :func:`draw_network` (``viz.network``): one genome's network, docs/spec.md §1-§2;
- ``viz.commands``: the ``render``, ``animate`` and ``network`` CLI commands.

Names are loaded lazily so ``import swarmevo.viz`` does not import matplotlib
until a drawing is made.
"""

from __future__ import annotations

from swarmevo._lazy import lazy_exports

_EXPORTS = {
    "draw_scene": "swarmevo.viz.scene",
    "scene_pixel": "swarmevo.viz.scene",
    "figure_rgb": "swarmevo.viz.scene",
    "animate": "swarmevo.viz.clips",
    "write_clip": "swarmevo.viz.clips",
    "AnimationError": "swarmevo.viz.clips",
    "draw_network": "swarmevo.viz.network",
    "network_layout": "swarmevo.viz.network",
    "UsageError": "swarmevo.errors",
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, globals(), _EXPORTS,
                                                   keep_module_names=frozenset({"animate"}))
