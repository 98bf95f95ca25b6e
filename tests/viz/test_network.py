"""Network drawings like Fig. 3 for every kind of genome (docs/spec.md §1-§2)."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from swarmevo.genome import Genome, LinkGene, NeuronLayout, NodeGene
from swarmevo.viz.network import GHOST_Y, draw_network, network_layout
from swarmevo.viz.scene import figure_rgb

L = NeuronLayout()
IN, OUT = L.input_ids, L.output_ids


def texts(fig: Figure) -> set[str]:
    return {t.get_text() for t in fig.axes[0].texts}


def by_gid(fig: Figure, gid: str):
    ax = fig.axes[0]
    return [a for a in [*ax.patches, *ax.collections] if a.get_gid() == gid]


def mutated_big(seed: int = 3) -> Genome:
    """A large random genome with recurrent links and self-loops (40 hidden, ~2300 links)."""
    return Genome.random(np.random.default_rng(seed), "H", hidden=40)


@pytest.mark.parametrize("kind", ["empty", "perceptron", "paper-initial", "large"])
def test_drawings_are_produced(kind):
    rng = np.random.default_rng(0)
    genome = {"empty": lambda: Genome(),
              "perceptron": lambda: Genome.random(rng, "P"),
              "paper-initial": lambda: Genome.random(rng, "H"),
              "large": mutated_big}[kind]()
    fig = draw_network(genome, title=kind)
    img = figure_rgb(fig)
    assert img.ndim == 3 and img.std() > 0
    labels = texts(fig)
    # fixed neurons, labelled in docs/spec.md §4 sensor order, on fixed sides
    assert {"L R", "M G", "R B", "prox L", "prox F", "prox R", "left motor",
            "right motor"} <= labels
    assert {str(h) for h in genome.hidden_ids} <= labels
    lay = network_layout(genome)
    assert all(lay.pos[i][0] == 0.0 for i in IN)
    assert all(lay.pos[o][0] > max((p[0] for p in lay.pos.values() if p != lay.pos[o]),
                                   default=0) - 1e-9 for o in OUT)
    links = by_gid(fig, "links")
    n_links = len(links[0].get_paths()) if links else 0
    assert n_links == len(genome.link_weight)


def test_sign_colours_and_weight_widths():
    g = Genome([NodeGene(5, 0.0)], [LinkGene(IN[0], 5, 2.0), LinkGene(5, OUT[0], -0.5)])
    coll = by_gid(draw_network(g), "links")[0]
    colors, widths = coll.get_colors(), coll.get_linewidths()
    pos, neg = int(np.argmax(g.link_weight)), int(np.argmin(g.link_weight))  # genome order
    assert colors[pos][2] > colors[pos][0]  # positive: blue
    assert colors[neg][0] > colors[neg][2]  # negative: red
    assert widths[pos] > widths[neg]        # |2.0| drawn wider than |-0.5|


def test_recurrent_links_and_self_loops_are_visible():
    g = Genome([NodeGene(5, 0.0), NodeGene(7, 0.1)],
               [LinkGene(IN[0], 5, 1.0), LinkGene(5, 7, 1.0), LinkGene(7, 5, -1.0),
                LinkGene(5, 5, 0.5), LinkGene(OUT[0], 7, 0.3)])
    fig = draw_network(g)
    paths = by_gid(fig, "links")[0].get_paths()
    lay = network_layout(g)
    at = {(int(s), int(d)): k for k, (s, d) in enumerate(zip(g.link_src, g.link_dst,
                                                            strict=True))}
    # the self-loop rises above its neuron; 5 -> 7 and 7 -> 5 take different routes
    loop = paths[at[5, 5]].vertices
    assert loop[:, 1].max() > lay.pos[5][1] + 0.5
    fwd, back = paths[at[5, 7]].vertices, paths[at[7, 5]].vertices
    assert not np.allclose(fwd.mean(axis=0), back.mean(axis=0), atol=0.05)
    assert lay.pos[7][0] > lay.pos[5][0]  # 7 is deeper than 5, so 7 -> 5 runs back


def test_dangling_links_are_drawn_apart():
    # node 42 was deleted, its link genes stay (docs/spec.md §1); 99 never existed here
    g = Genome([NodeGene(5, 0.0)],
               [LinkGene(IN[0], 5, 1.0), LinkGene(5, OUT[1], 1.0),
                LinkGene(IN[1], 42, 0.5), LinkGene(42, OUT[0], -0.7), LinkGene(99, 42, 0.1)])
    fig = draw_network(g)
    lay = network_layout(g)
    names_ghost = [int(s) in (42, 99) or int(d) in (42, 99)
                   for s, d in zip(g.link_src, g.link_dst, strict=True)]
    assert list(lay.dangling) == names_ghost and sum(names_ghost) == 3
    assert set(lay.ghosts) == {42, 99}
    # ghosts sit in their own row below every real neuron
    assert all(y == GHOST_Y for _, y in lay.ghosts.values())
    assert min(y for _, y in lay.pos.values()) > GHOST_Y + 1
    assert {a.get_gid() for a in fig.axes[0].patches} >= {"ghost:42", "ghost:99"}
    dangling = by_gid(fig, "dangling")[0]
    assert len(dangling.get_paths()) == 3
    assert dangling.get_linestyle()[0][1] is not None  # dashed
    working = by_gid(fig, "links")[0]
    assert len(working.get_paths()) == 2 and working.get_linestyle()[0][1] is None
    assert "42" in texts(fig) and "99" in texts(fig)


def test_draws_into_a_given_axes():
    fig = Figure()
    ax = fig.add_subplot(1, 1, 1)
    assert draw_network(Genome.random(np.random.default_rng(1), "H"), ax=ax) is fig


def test_package_exports_the_drawing_functions():
    import swarmevo.viz as viz
    from swarmevo.viz import clips, commands, network, scene

    assert viz.draw_scene is scene.draw_scene and viz.draw_network is network.draw_network
    assert viz.animate is clips.animate and viz.UsageError is commands.UsageError
    assert set(viz.__all__) <= set(dir(viz))
