"""Network drawings like the paper's Fig. 3 (docs/spec.md §1-§2).

Inputs sit in a fixed column on the left, labelled in sensor order (docs/spec.md §4
"Input order": left/middle/right R, G, B, then proximity left/front/right);
outputs sit on the right (output 0 = left motor, output 1 = right motor,
docs/design.md "Neuron ids"). Hidden neurons, labelled with their gene ids,
are placed in columns by their shortest distance from the inputs, so
feed-forward links run left to right and recurrent ones visibly run back.

Links are coloured by sign (blue positive, red negative) and their width
grows with |weight|; both directions of a pair curve to different sides, and
self-loops are drawn as loops above the neuron. Dangling link genes (an
endpoint names no neuron of this network: docs/spec.md §1 "Deleting a node gene leaves
its link genes in place") have no effect (docs/spec.md §2), so they are drawn apart:
dashed and grey, to dashed "ghost" boxes in a separate row below the network.

Only the genome's arrays are read (``node_ids``, ``node_bias``, ``link_src``,
``link_dst``, ``link_weight``; docs/design.md "Genome"), so any object with
those attributes can be drawn.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, FancyBboxPatch

INPUT_LABELS_12 = ("L R", "L G", "L B", "M R", "M G", "M B", "R R", "R G", "R B",
                   "prox L", "prox F", "prox R")
OUTPUT_LABELS_2 = ("left motor", "right motor")
POSITIVE = (0.12, 0.40, 0.80)
NEGATIVE = (0.85, 0.15, 0.15)
DANGLING = (0.55, 0.55, 0.55)
NODE_R = 0.32
ROW = 1.0          # vertical distance between inputs
COL = 3.2          # horizontal distance between hidden columns
PER_COLUMN = 12    # more hidden neurons than this in one column: split it
GHOST_Y = -2.2     # the row of ghost boxes for dangling link ends


@dataclass
class NetworkLayout:
    """Where every neuron of a drawing goes (data coordinates).

    ``pos`` maps neuron id -> (x, y) for inputs, outputs and hidden neurons;
    ``ghosts`` maps each missing id named by a dangling link gene -> (x, y),
    all in the ghost row below ``y = 0``; ``dangling`` is a boolean mask over
    the genome's link genes.
    """

    pos: dict[int, tuple[float, float]]
    ghosts: dict[int, tuple[float, float]]
    dangling: np.ndarray
    input_ids: tuple[int, ...]
    output_ids: tuple[int, ...]
    hidden_ids: tuple[int, ...]
    width: float
    columns: dict[int, int] = field(default_factory=dict)


def _default_layout() -> Any:
    from swarmevo.genome import NeuronLayout

    return NeuronLayout()


def network_layout(genome: Any, layout: Any = None) -> NetworkLayout:
    """Compute neuron positions for :func:`draw_network` (docs/spec.md §1 ids, docs/spec.md §2 links)."""
    layout = _default_layout() if layout is None else layout
    inputs, outputs = tuple(layout.input_ids), tuple(layout.output_ids)
    hidden = tuple(int(i) for i in np.asarray(genome.node_ids))
    src = np.asarray(genome.link_src, dtype=np.int64)
    dst = np.asarray(genome.link_dst, dtype=np.int64)
    existing = set(inputs) | set(outputs) | set(hidden)
    input_set = set(inputs)
    dangling = np.array([int(s) not in existing or int(d) not in existing or int(d) in input_set
                         for s, d in zip(src, dst, strict=True)], dtype=bool)

    # Breadth-first distance from the inputs over working links, hidden only.
    hidden_set = set(hidden)
    succ: dict[int, list[int]] = {}
    for s, d, bad in zip(src, dst, dangling, strict=True):
        if not bad and int(d) in hidden_set:
            succ.setdefault(int(s), []).append(int(d))
    depth: dict[int, int] = {}
    frontier = list(inputs)
    level = 0
    while frontier:
        level += 1
        nxt = []
        for n in frontier:
            for d in succ.get(n, ()):
                if d not in depth:
                    depth[d] = level
                    nxt.append(d)
        frontier = nxt
    n_reach = max(depth.values(), default=0)
    columns = {h: depth.get(h, n_reach + 1) for h in hidden}  # unreachable: own column

    # Split over-full columns, then number the final columns left to right.
    by_col: dict[int, list[int]] = {}
    for h in sorted(hidden):
        by_col.setdefault(columns[h], []).append(h)
    final: list[list[int]] = []
    for c in sorted(by_col):
        ids = by_col[c]
        for k in range(0, len(ids), PER_COLUMN):
            final.append(ids[k:k + PER_COLUMN])

    top = (len(inputs) - 1) * ROW
    mid = top / 2
    pos: dict[int, tuple[float, float]] = {}
    for k, n in enumerate(inputs):
        pos[n] = (0.0, top - k * ROW)
    x_out = COL * (len(final) + 1) if final else COL * 1.5
    step_out = min(2.0 * ROW, top / max(len(outputs) - 1, 1)) if len(outputs) > 1 else 0.0
    for k, n in enumerate(outputs):
        pos[n] = (x_out, mid + step_out * ((len(outputs) - 1) / 2 - k))
    for c, ids in enumerate(final):
        spacing = min(1.6 * ROW, top / max(len(ids) - 1, 1)) if len(ids) > 1 else 0.0
        # alternate columns are shifted by half a row so links do not line up
        shift = 0.25 * spacing * (c % 2)
        for k, n in enumerate(ids):
            pos[n] = (COL * (c + 1), mid + spacing * ((len(ids) - 1) / 2 - k) - shift)

    missing = sorted({int(v) for s, d in zip(src, dst, strict=True) for v in (s, d)
                      if int(v) not in existing})
    ghosts: dict[int, tuple[float, float]] = {}
    if missing:
        span = max(x_out, COL * 0.5 * len(missing))
        for k, g in enumerate(missing):
            x = span * (k + 0.5) / len(missing)
            ghosts[g] = (x, GHOST_Y)
    return NetworkLayout(pos=pos, ghosts=ghosts, dangling=dangling, input_ids=inputs,
                         output_ids=outputs, hidden_ids=hidden,
                         width=max(x_out, max((p[0] for p in ghosts.values()), default=0.0)),
                         columns={h: i for i, ids in enumerate(final) for h in ids})


def _labels(layout: Any) -> tuple[tuple[str, ...], tuple[str, ...]]:
    ins = INPUT_LABELS_12 if layout.n_inputs == 12 else tuple(
        f"in {k}" for k in range(layout.n_inputs))
    outs = OUTPUT_LABELS_2 if layout.n_outputs == 2 else tuple(
        f"out {k}" for k in range(layout.n_outputs))
    return ins, outs


def _link_curve(a: tuple[float, float], b: tuple[float, float], loop: bool,
                n: int = 32) -> np.ndarray:
    """Sampled points of one link, trimmed to the rims of its two neurons.

    Other links: a quadratic Bezier bent to the right of the direction of
    travel (matplotlib's ``arc3``), so a -> b and b -> a never overlap;
    backward (recurrent) links bend further. Self-loops: a cubic loop above.
    """
    t = np.linspace(0.0, 1.0, n)[:, None]
    p0 = np.asarray(a, dtype=float)
    if loop:
        r = NODE_R
        q0 = p0 + r * np.array([np.cos(np.radians(120.0)), np.sin(np.radians(120.0))])
        q3 = p0 + r * np.array([np.cos(np.radians(60.0)), np.sin(np.radians(60.0))])
        q1 = p0 + np.array([-2.2 * r, 3.2 * r])
        q2 = p0 + np.array([2.2 * r, 3.2 * r])
        return ((1 - t) ** 3 * q0 + 3 * (1 - t) ** 2 * t * q1 + 3 * (1 - t) * t ** 2 * q2
                + t ** 3 * q3)
    p2 = np.asarray(b, dtype=float)
    dx, dy = p2 - p0
    rad = 0.12 if dx > 0 else 0.35
    c = (p0 + p2) / 2 + rad * np.array([dy, -dx])
    pts = (1 - t) ** 2 * p0 + 2 * (1 - t) * t * c + t ** 2 * p2
    keep = (np.hypot(*(pts - p0).T) >= NODE_R) & (np.hypot(*(pts - p2).T) >= NODE_R * 1.1)
    return pts[keep] if keep.sum() >= 2 else np.stack([p0, p2])


def _arrow_head(pts: np.ndarray, size: float = 0.2) -> np.ndarray:
    """A small triangle at the end of a link, pointing along its last segment."""
    tip, before = pts[-1], pts[-2]
    u = tip - before
    u = u / (np.hypot(*u) or 1.0)
    v = np.array([-u[1], u[0]])
    return np.stack([tip, tip - size * u + 0.45 * size * v, tip - size * u - 0.45 * size * v])


def draw_network(genome: Any, layout: Any = None, ax: Any = None, *,
                 title: str | None = None, show_bias: bool = False) -> Figure:
    """Draw a genome's network like Fig. 3 and return the figure.

    Works for any genome, including the empty one, perceptrons (docs/spec.md §2) and
    large evolved networks. Artists carry ``gid`` strings for inspection:
    ``"node:<id>"`` (neuron circles), ``"ghost:<id>"`` (boxes for missing
    neurons), ``"links"`` and ``"dangling"`` (one line collection each, one
    path per link gene in genome order) and ``"links-heads"``/``"dangling-heads"``.
    """
    layout = _default_layout() if layout is None else layout
    lay = network_layout(genome, layout)
    fig, ax, x_min = _canvas(lay, ax)
    _draw_neurons(ax, genome, lay, layout, show_bias)
    _draw_ghosts(ax, lay, x_min)
    weights = np.asarray(genome.link_weight, dtype=float)
    _draw_links(ax, genome, lay, weights)
    handles = [Line2D([], [], color=POSITIVE, linewidth=2, label="positive weight"),
               Line2D([], [], color=NEGATIVE, linewidth=2, label="negative weight")]
    if lay.ghosts:
        handles.append(Line2D([], [], color=DANGLING, linestyle="--", label="dangling link gene"))
    ax.legend(handles=handles, loc="upper right", fontsize=7, frameon=False)
    n_dang = int(lay.dangling.sum())
    summary = (f"{len(lay.hidden_ids)} hidden, {len(weights) - n_dang} links"
               + (f", {n_dang} dangling" if n_dang else ""))
    ax.set_title(f"{title}\n{summary}" if title else summary, fontsize=9)
    return fig


def _canvas(lay: Any, ax: Any) -> tuple[Figure, Any, float]:
    """The figure and axes sized to the layout (a new figure unless ``ax`` is given)."""
    top = (len(lay.input_ids) - 1) * ROW
    y_min = GHOST_Y - 1.3 if lay.ghosts else -1.0
    x_min, x_max = -2.6, lay.width + 3.4
    if ax is None:
        w_in = min(max(0.5 * (x_max - x_min), 5.0), 16.0)
        h_in = w_in * (top + 1.6 - y_min) / (x_max - x_min)
        fig = Figure(figsize=(w_in, max(h_in, 3.0)), dpi=100)
        FigureCanvasAgg(fig)  # no pyplot: nothing piles up in pyplot's figure list
        ax = fig.add_axes((0.01, 0.01, 0.98, 0.90))
    else:
        fig = ax.figure
    ax.set_xlim(x_min, x_max)
    ax.set_ylim(y_min, top + 1.6)
    ax.set_aspect("equal", adjustable="box")
    ax.set_axis_off()
    return fig, ax, x_min


def _neuron(ax: Any, n: int, xy: tuple[float, float], face: Any) -> None:
    ax.add_patch(Circle(xy, NODE_R, facecolor=face, edgecolor="black", linewidth=0.8,
                        zorder=3, gid=f"node:{n}"))


def _draw_neurons(ax: Any, genome: Any, lay: Any, layout: Any, show_bias: bool) -> None:
    """Inputs (labelled on the left), outputs (on the right), hidden neurons with their ids."""
    in_labels, out_labels = _labels(layout)
    bias = dict(zip((int(i) for i in genome.node_ids), (float(b) for b in genome.node_bias),
                    strict=True))
    for k, n in enumerate(lay.input_ids):
        _neuron(ax, n, lay.pos[n], (0.85, 0.85, 0.85))
        x, y = lay.pos[n]
        ax.text(x - NODE_R - 0.15, y, in_labels[k], ha="right", va="center", fontsize=8)
    for k, n in enumerate(lay.output_ids):
        _neuron(ax, n, lay.pos[n], (0.85, 0.85, 0.85))
        x, y = lay.pos[n]
        ax.text(x + NODE_R + 0.15, y, out_labels[k], ha="left", va="center", fontsize=8)
    for n in lay.hidden_ids:
        _neuron(ax, n, lay.pos[n], "white")
        x, y = lay.pos[n]
        ax.text(x, y, str(n), ha="center", va="center", fontsize=6.5, zorder=4)
        if show_bias:
            ax.text(x, y - NODE_R - 0.12, f"b={bias[n]:+.2f}", ha="center", va="top",
                    fontsize=5, color=(0.3, 0.3, 0.3), zorder=4)


def _draw_ghosts(ax: Any, lay: Any, x_min: float) -> None:
    """Dashed boxes, in their own row, for the missing neurons dangling links name."""
    for g, (x, y) in lay.ghosts.items():
        box = FancyBboxPatch((x - NODE_R, y - NODE_R), 2 * NODE_R, 2 * NODE_R,
                             boxstyle="square,pad=0.05", facecolor="white", edgecolor=DANGLING,
                             linestyle="--", linewidth=0.8, zorder=3, gid=f"ghost:{g}")
        ax.add_patch(box)
        ax.text(x, y, str(g), ha="center", va="center", fontsize=6, color=DANGLING, zorder=4)
    if lay.ghosts:
        ax.text(x_min + 0.2, GHOST_Y - 0.8,
                "missing neurons named by dangling link genes (no effect)",
                ha="left", va="center", fontsize=7, color=DANGLING)
        ax.axhline(GHOST_Y + 1.35, color=DANGLING, linewidth=0.5, linestyle=":")


def _draw_links(ax: Any, genome: Any, lay: Any, weights: np.ndarray) -> None:
    """Every link gene, coloured by sign and sized by weight; dangling ones dashed."""
    w_max = max(1.0, float(np.abs(weights).max(initial=0.0)))
    thin = min(1.0, float(np.sqrt(150.0 / max(len(weights), 1))))  # dense nets: thinner lines
    everywhere = {**lay.pos, **lay.ghosts}
    # All links go into two collections (working, dangling): one artist per
    # link is far too slow for evolved genomes with thousands of link genes.
    groups: dict[bool, dict[str, list]] = {b: {"lines": [], "heads": [], "colors": [],
                                               "widths": []} for b in (False, True)}
    for s, d, w, bad in zip(genome.link_src, genome.link_dst, weights, lay.dangling,
                            strict=True):
        s, d = int(s), int(d)
        pts = _link_curve(everywhere[s], everywhere[d], s == d)
        grp = groups[bool(bad)]
        grp["lines"].append(pts)
        grp["heads"].append(_arrow_head(pts))
        grp["colors"].append(DANGLING if bad else (POSITIVE if w >= 0 else NEGATIVE))
        # |w| / w_max first: 2.2 * 1e308 would overflow to an infinite width
        grp["widths"].append(0.6 if bad else thin * (0.3 + 2.2 * (abs(w) / w_max)))
    for bad, grp in groups.items():
        if not grp["lines"]:
            continue
        name = "dangling" if bad else "links"
        ax.add_collection(LineCollection(grp["lines"], colors=grp["colors"],
                                         linewidths=grp["widths"],
                                         linestyles="--" if bad else "-",
                                         alpha=0.8 if bad else 0.7, zorder=1 if bad else 2,
                                         gid=name))
        ax.add_collection(PolyCollection(grp["heads"], facecolors=grp["colors"],
                                         edgecolors="none", alpha=0.9, zorder=2,
                                         gid=f"{name}-heads"))
