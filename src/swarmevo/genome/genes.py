"""Genomes of node and link genes, similarity, recombination and mutation (docs/spec.md §1).

A genome is an immutable value holding read-only NumPy arrays. Genes are kept
in a canonical order (node genes by id, link genes by ``(src, dst)``), so two
genomes with the same genes are equal, hash alike, and build identical networks.
Every random operator takes a ``numpy.random.Generator``; nothing here reads
global state, and there is no global id counter (docs/spec.md §3, last paragraph).
"""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Integral
from typing import Any, Literal, NamedTuple

import numpy as np

from swarmevo._jit import njit
from swarmevo.genome.keys import MAX_ID, SHIFT

__all__ = [
    "Genome",
    "LinkGene",
    "MutationParams",
    "NetworkType",
    "NeuronLayout",
    "NodeGene",
    "mutate",
    "mutate_reference",
    "recombine",
    "recombine_reference",
    "similarity",
]

NetworkType = Literal["H", "P"]
_NETWORKS = ("H", "P")
# Ranked keys of parallel links (see _ranked): the rank of a gene among the
# genes of its pair goes in the low bits, so at most 2**8 copies of one pair
# and keys below 2**55 (src ids below 2**23) can be ranked.
_RANK_BITS = 8


@dataclass(frozen=True)
class NeuronLayout:
    """Reserved neuron ids (docs/spec.md §1, docs/design.md "Neuron ids").

    Hidden ids are in ``[0, id_space)``; input ``k`` is ``id_space + k`` and
    output ``k`` is ``id_space + n_inputs + k``.
    """

    n_inputs: int = 12
    n_outputs: int = 2
    id_space: int = 1000

    def __post_init__(self) -> None:
        for name, low in (("n_inputs", 1), ("n_outputs", 1), ("id_space", 1)):
            value = getattr(self, name)
            if not isinstance(value, Integral) or isinstance(value, bool) or value < low:
                raise ValueError(f"NeuronLayout.{name} must be an integer >= {low}, got {value!r}")
        if self.n_ids > MAX_ID:
            raise ValueError("NeuronLayout: too many ids")

    @property
    def input_ids(self) -> tuple[int, ...]:
        return tuple(range(self.id_space, self.id_space + self.n_inputs))

    @property
    def output_ids(self) -> tuple[int, ...]:
        start = self.id_space + self.n_inputs
        return tuple(range(start, start + self.n_outputs))

    @property
    def n_ids(self) -> int:
        """All valid neuron ids are in ``[0, n_ids)``."""
        return self.id_space + self.n_inputs + self.n_outputs


_DEFAULT_LAYOUT = NeuronLayout()


class NodeGene(NamedTuple):
    """One hidden neuron: ``id`` in ``[0, id_space)`` and its bias (docs/spec.md §1)."""

    id: int
    bias: float


class LinkGene(NamedTuple):
    """One link from neuron ``src`` to neuron ``dst`` with a weight (docs/spec.md §1)."""

    src: int
    dst: int
    weight: float


def _readonly(a: np.ndarray) -> np.ndarray:
    if a.flags.writeable:
        a.flags.writeable = False
    return a


def _int_array(values: Any, what: str) -> np.ndarray:
    a = np.asarray(values)
    if a.ndim != 1:
        raise ValueError(f"{what} must be one-dimensional")
    if a.size and (a.dtype.kind not in "iu"):
        raise ValueError(f"{what} must hold integers, got dtype {a.dtype}")
    if a.size and (a.min() < 0 or a.max() > MAX_ID):
        raise ValueError(f"{what} holds an id out of range")
    return a.astype(np.int64)


def _float_array(values: Any, what: str) -> np.ndarray:
    a = np.asarray(values)
    if a.ndim != 1:
        raise ValueError(f"{what} must be one-dimensional")
    if a.size and a.dtype.kind not in "iuf":
        raise ValueError(f"{what} must hold numbers, got dtype {a.dtype}")
    a = a.astype(np.float64)
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise ValueError(f"{what}[{bad[0]}] is not a finite number")
    return a


class Genome:
    """An immutable set of node genes and link genes (docs/spec.md §1).

    Construct with ``Genome(nodes, links)`` or ``Genome.from_arrays(...)``; both
    validate against ``layout`` (default ``NeuronLayout()``): node ids unique and
    in ``[0, id_space)``, link ends valid neuron ids, ``(src, dst)`` pairs unique,
    no link into an input, all values finite. ``len(genome)`` counts genes.
    """

    __slots__ = ("node_ids", "node_bias", "link_src", "link_dst", "link_weight", "_keys", "_hash")
    node_ids: np.ndarray
    node_bias: np.ndarray
    link_src: np.ndarray
    link_dst: np.ndarray
    link_weight: np.ndarray
    _keys: np.ndarray
    _hash: int | None

    def __init__(self, nodes=(), links=(), *, layout: NeuronLayout | None = None) -> None:
        nodes, links = list(nodes), list(links)
        for what, genes, n in (("node", nodes, 2), ("link", links, 3)):
            for i, g in enumerate(genes):
                if len(g) != n:
                    raise ValueError(f"{what} gene {i} must have {n} fields, got {g!r}")
                for v in g[: n - 1]:
                    if not isinstance(v, Integral) or isinstance(v, bool):
                        raise ValueError(f"{what} gene {i}: id {v!r} is not an integer")
        other = Genome.from_arrays(
            np.array([g[0] for g in nodes], dtype=np.int64),
            np.array([g[1] for g in nodes], dtype=np.float64),
            np.array([g[0] for g in links], dtype=np.int64),
            np.array([g[1] for g in links], dtype=np.int64),
            np.array([g[2] for g in links], dtype=np.float64),
            layout=layout,
        )
        for name in self.__slots__:
            object.__setattr__(self, name, getattr(other, name))

    @classmethod
    def from_arrays(
        cls, node_ids, node_bias, link_src, link_dst, link_weight, *, layout=None,
        parallel_links: bool = False,
    ) -> Genome:
        """Validated construction from arrays (copied, then frozen).

        ``parallel_links``: accept several link genes with one ``(src, dst)``
        pair (docs/spec.md §1, the ``link_pairs = "parallel"`` setting).
        """
        layout = _DEFAULT_LAYOUT if layout is None else layout
        ids = _int_array(node_ids, "node_ids")
        bias = _float_array(node_bias, "node_bias")
        src = _int_array(link_src, "link_src")
        dst = _int_array(link_dst, "link_dst")
        weight = _float_array(link_weight, "link_weight")
        if len(ids) != len(bias):
            raise ValueError("node_ids and node_bias differ in length")
        if not len(src) == len(dst) == len(weight):
            raise ValueError("link_src, link_dst and link_weight differ in length")
        bad = np.flatnonzero(ids >= layout.id_space)
        if bad.size:
            raise ValueError(f"node gene {bad[0]}: id {ids[bad[0]]} is outside [0, {layout.id_space})")
        for what, arr in (("src", src), ("dst", dst)):
            bad = np.flatnonzero(arr >= layout.n_ids)
            if bad.size:
                raise ValueError(f"link gene {bad[0]}: {what} {arr[bad[0]]} is not a neuron id")
        into_input = (dst >= layout.id_space) & (dst < layout.id_space + layout.n_inputs)
        bad = np.flatnonzero(into_input)
        if bad.size:
            raise ValueError(f"link gene {bad[0]}: dst {dst[bad[0]]} is an input neuron")
        genome = cls._make(ids, bias, src, dst, weight, sort=True)
        dup = np.flatnonzero(np.diff(genome.node_ids) == 0)
        if dup.size:
            raise ValueError(f"duplicate node id {genome.node_ids[dup[0]]}")
        dup = np.flatnonzero(np.diff(genome._keys) == 0)
        if dup.size and not parallel_links:
            i = dup[0]
            raise ValueError(f"duplicate link {genome.link_src[i]} -> {genome.link_dst[i]}")
        return genome

    @classmethod
    def _make(cls, ids, bias, src, dst, weight, *, sort: bool, keys=None) -> Genome:
        # Trusted path for operators: the arrays are valid and either fresh
        # (owned by nobody else) or already read-only arrays of another genome,
        # so freezing them in place instead of copying keeps genomes immutable.
        g = object.__new__(cls)
        if keys is None:
            keys = (src << SHIFT) | dst
        if sort:
            order = np.argsort(ids, kind="stable")
            ids, bias = ids[order], bias[order]
            order = np.argsort(keys, kind="stable")
            src, dst, weight, keys = src[order], dst[order], weight[order], keys[order]
        setattr_ = object.__setattr__
        setattr_(g, "node_ids", _readonly(ids))
        setattr_(g, "node_bias", _readonly(bias))
        setattr_(g, "link_src", _readonly(src))
        setattr_(g, "link_dst", _readonly(dst))
        setattr_(g, "link_weight", _readonly(weight))
        setattr_(g, "_keys", _readonly(keys))
        setattr_(g, "_hash", None)
        return g

    @classmethod
    def random(
        cls,
        rng: np.random.Generator,
        network: NetworkType = "H",
        hidden: int = 5,
        layout: NeuronLayout | None = None,
        *,
        weight_range: float = 1.0,
        bias_range: float = 1.0,
        output_links: bool = False,
        hidden_ids=None,
    ) -> Genome:
        """A random initial genome (docs/spec.md §2 initial networks, §1 initial values).

        ``"H"``: ``hidden`` distinct random hidden ids and every link from every
        neuron to every hidden and output neuron (19 x 7 = 133 by default).
        ``"P"``: every input-to-output link, no node genes (``hidden`` ignored);
        with ``output_links`` (``perceptron_links = "output_output"``) also
        every output-to-output link (14 x 2 = 28 by default).
        Draw order: hidden ids, biases U(-bias_range, bias_range), then weights
        U(-weight_range, weight_range) in (src, dst) generation order.
        ``hidden_ids`` (network H): these ``hidden`` distinct ids instead of drawn
        ones, so the draws start with the biases (docs/spec.md §6.3, shared ids).
        """
        layout = _DEFAULT_LAYOUT if layout is None else layout
        inputs = np.array(layout.input_ids, dtype=np.int64)
        outputs = np.array(layout.output_ids, dtype=np.int64)
        if network == "H":
            if hidden_ids is None:
                ids = rng.choice(layout.id_space, size=hidden, replace=False).astype(np.int64)
            else:
                ids = _int_array(hidden_ids, "hidden_ids")
                if len(ids) != hidden or len(set(ids.tolist())) != hidden \
                        or (ids >= layout.id_space).any():
                    raise ValueError(f"hidden_ids must be {hidden} distinct ids in "
                                     f"[0, {layout.id_space})")
            bias = rng.uniform(-bias_range, bias_range, size=hidden)
            src_pool = np.concatenate((inputs, outputs, ids))
            dst_pool = np.concatenate((outputs, ids))
        elif network == "P":
            ids, bias = np.empty(0, np.int64), np.empty(0)
            src_pool = np.concatenate((inputs, outputs)) if output_links else inputs
            dst_pool = outputs
        else:
            raise ValueError(f"network must be 'H' or 'P', got {network!r}")
        src = np.repeat(src_pool, len(dst_pool))
        dst = np.tile(dst_pool, len(src_pool))
        weight = rng.uniform(-weight_range, weight_range, size=len(src))
        return cls._make(ids, bias, src, dst, weight, sort=True)

    # -- read access ---------------------------------------------------------
    @property
    def n_nodes(self) -> int:
        return len(self.node_ids)

    @property
    def n_links(self) -> int:
        return len(self.link_src)

    @property
    def hidden_ids(self) -> tuple[int, ...]:
        """Ids of the hidden neurons, in genome (ascending) order."""
        return tuple(self.node_ids.tolist())

    @property
    def nodes(self) -> tuple[NodeGene, ...]:
        return tuple(map(NodeGene, self.node_ids.tolist(), self.node_bias.tolist()))

    @property
    def links(self) -> tuple[LinkGene, ...]:
        return tuple(
            map(LinkGene, self.link_src.tolist(), self.link_dst.tolist(), self.link_weight.tolist())
        )

    def __len__(self) -> int:
        return self.n_nodes + self.n_links

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("Genome is immutable")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Genome):
            return NotImplemented
        return (
            np.array_equal(self.node_ids, other.node_ids)
            and np.array_equal(self._keys, other._keys)
            and np.array_equal(self.node_bias, other.node_bias)
            and np.array_equal(self.link_weight, other.link_weight)
        )

    def __hash__(self) -> int:
        if self._hash is None:
            # + 0.0 turns -0.0 into 0.0, so equal genomes hash alike.
            h = hash((self.node_ids.tobytes(), self._keys.tobytes(),
                      (self.node_bias + 0.0).tobytes(), (self.link_weight + 0.0).tobytes()))
            object.__setattr__(self, "_hash", h)
        return self._hash

    def __repr__(self) -> str:
        return f"Genome({self.n_nodes} nodes, {self.n_links} links)"

    def __reduce__(self):
        return (_rebuild, (self.node_ids, self.node_bias, self.link_src, self.link_dst,
                           self.link_weight))


def _rebuild(ids, bias, src, dst, weight) -> Genome:
    return Genome._make(*(np.array(x) for x in (ids, bias, src, dst, weight)), sort=False)


def _match(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For sorted unique x, y: mask of x found in y, index into y, mask of y found in x."""
    if len(x) == 0 or len(y) == 0:
        return np.zeros(len(x), bool), np.zeros(len(x), np.int64), np.zeros(len(y), bool)
    idx = np.minimum(np.searchsorted(y, x), len(y) - 1)
    in_y = y[idx] == x
    in_x = np.zeros(len(y), bool)
    in_x[idx[in_y]] = True
    return in_y, idx, in_x


def _member(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Mask of the elements of x (any order) found in the sorted array y."""
    if len(y) == 0:
        return np.zeros(len(x), bool)
    return y[np.minimum(np.searchsorted(y, x), len(y) - 1)] == x


def _has_repeats(keys: np.ndarray) -> bool:
    return len(keys) > 1 and bool((keys[1:] == keys[:-1]).any())


def _rank(keys: np.ndarray) -> np.ndarray:
    """Sorted keys made unique by their rank among equal keys (see _ranked)."""
    if len(keys) == 0:
        return keys
    same = np.concatenate(([False], keys[1:] == keys[:-1]))
    idx = np.arange(len(keys))
    rank = idx - np.maximum.accumulate(np.where(same, 0, idx))
    if rank.max() >= 1 << _RANK_BITS or keys[-1] >> (63 - _RANK_BITS):
        raise ValueError(f"more than {1 << _RANK_BITS} parallel links of one pair, or ids too "
                         "large for parallel links")
    return (keys << _RANK_BITS) | rank


def _ranked(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Link keys of two genomes, matched as multisets when either repeats a pair.

    With parallel links (docs/spec.md §1) the k-th gene of a pair in one genome
    is similar to the k-th gene of that pair in the other. Without repeats the
    keys come back unchanged, so unique-pair genomes compute exactly what they
    always did.
    """
    if not (_has_repeats(a) or _has_repeats(b)):
        return a, b
    return _rank(a), _rank(b)


@njit(cache=True, nogil=True)
def _n_common(x, y):
    """Elements two sorted arrays have in common, as multisets: a value that is
    ``i`` times in x and ``j`` times in y counts ``min(i, j)`` times, which is
    the k-th-with-k-th matching of parallel links (see _ranked)."""
    i = 0
    j = 0
    n = 0
    while i < x.shape[0] and j < y.shape[0]:
        if x[i] < y[j]:
            i += 1
        elif y[j] < x[i]:
            j += 1
        else:
            n += 1
            i += 1
            j += 1
    return n


def similarity(a: Genome, b: Genome) -> float:
    """Formula 3: ``2 n_s / (n(A) + n(B))``; similar = same node id or same (src, dst).

    Two empty genomes have similarity 1.0 (docs/spec.md §1, ours). Mate
    selection computes it mu - 1 times per cycle, so it is one compiled merge
    over the sorted ids and link keys.
    """
    return _similarity(a.node_ids, a._keys, b.node_ids, b._keys)


@njit(cache=True, nogil=True)
def _similarity(a_ids, a_keys, b_ids, b_keys):
    n = a_ids.shape[0] + a_keys.shape[0] + b_ids.shape[0] + b_keys.shape[0]
    if n == 0:
        return 1.0
    common = _n_common(a_ids, b_ids) + _n_common(a_keys, b_keys)
    return 2.0 * common / n


def recombine(a: Genome, b: Genome, rng: np.random.Generator) -> Genome:
    """Balanced recombination (docs/spec.md §1, Fig. 5), compiled.

    Bit for bit :func:`recombine_reference`, with the same draws (see there);
    genomes with parallel link genes take the reference itself.
    """
    if type(rng) is not np.random.Generator:
        return recombine_reference(a, b, rng)
    from swarmevo.genome.kernels import recombine_kernel

    u = rng.random(len(a) + len(b)) < 0.5
    *genes, keys, ok = recombine_kernel(
        u, a.node_ids, a.node_bias, a.link_src, a.link_dst, a.link_weight, a._keys,
        b.node_ids, b.node_bias, b.link_src, b.link_dst, b.link_weight, b._keys)
    if not ok:  # parallel link genes
        return _recombine_from_draws(a, b, u)
    return Genome._make(*genes, sort=False, keys=keys)


def recombine_reference(a: Genome, b: Genome, rng: np.random.Generator) -> Genome:
    """Balanced recombination (docs/spec.md §1, Fig. 5), in NumPy: the reference.

    Of each similar pair the gene (its value) of ``a`` or of ``b`` is taken with
    p = 0.5; each extra gene is kept with p = 0.5. Draws: one ``rng.random`` of
    size ``len(a) + len(b)``: one uniform per gene of ``a`` (nodes, then links)
    then per gene of ``b``; for a similar pair, u < 0.5 takes ``a``'s gene; for an
    extra gene, u < 0.5 keeps it (the uniforms of ``b``'s similar genes are unused).
    """
    return _recombine_from_draws(a, b, rng.random(len(a) + len(b)) < 0.5)


def _recombine_from_draws(a: Genome, b: Genome, u: np.ndarray) -> Genome:
    ua_nodes, ua_links = u[: a.n_nodes], u[a.n_nodes: len(a)]
    ub_nodes, ub_links = u[len(a): len(a) + b.n_nodes], u[len(a) + b.n_nodes:]

    def pick(xa, xb, va, vb, ua, ub):
        # -> which genes of a are kept, their values, which extra genes of b are kept
        in_b, idx, in_a = _match(xa, xb)
        values = np.where(in_b & ~ua, vb[idx] if len(vb) else va, va)
        keep_a = in_b | ua
        return keep_a, values[keep_a], ~in_a & ub

    keep_a, bias_a, keep_b = pick(a.node_ids, b.node_ids, a.node_bias, b.node_bias,
                                  ua_nodes, ub_nodes)
    ids = np.concatenate((a.node_ids[keep_a], b.node_ids[keep_b]))
    bias = np.concatenate((bias_a, b.node_bias[keep_b]))
    lkeep_a, w_a, lkeep_b = pick(*_ranked(a._keys, b._keys), a.link_weight, b.link_weight,
                                 ua_links, ub_links)
    src = np.concatenate((a.link_src[lkeep_a], b.link_src[lkeep_b]))
    dst = np.concatenate((a.link_dst[lkeep_a], b.link_dst[lkeep_b]))
    weight = np.concatenate((w_a, b.link_weight[lkeep_b]))
    return Genome._make(ids, bias, src, dst, weight, sort=True)


#: Bounds of the mutation settings (docs/spec.md §4.9): a weight range of
#: 1e308 overflows, a million redraws allocate gigabytes.
MAX_VALUE_RANGE = 1000.0
MAX_REDRAWS = 1000


@dataclass(frozen=True)
class MutationParams:
    """Mutation settings (docs/spec.md §1); defaults are the paper's and ours.

    ``delete_fraction`` is the probability that a structural mutation deletes
    (else adds); ``max_redraws`` bounds the redraws of a duplicate id or pair.
    """

    point_rate: float = 0.2
    point_range: float = 0.2
    structural_rate: float = 0.2
    delete_fraction: float = 0.5
    init_weight_range: float = 1.0
    init_bias_range: float = 1.0
    structural: bool = True
    network: NetworkType = "H"
    max_redraws: int = 10
    #: "unique": one link gene per (src, dst) pair, an add that duplicates redraws;
    #: "parallel": duplicates allowed, all contribute (docs/spec.md §1, §6)
    link_pairs: Literal["unique", "parallel"] = "unique"
    #: network P link sources: inputs only, or inputs and outputs (docs/spec.md §1, §6)
    perceptron_links: Literal["input_output", "output_output"] = "input_output"
    #: "gene": every gene mutates structurally with probability structural_rate;
    #: "offspring": with probability structural_rate the offspring gets exactly
    #: one structural mutation, of one gene drawn uniformly (docs/spec.md §1.4, §6.3)
    structural_scope: Literal["gene", "offspring"] = "gene"
    #: the ranges of a new link gene's weight and a new node gene's bias, U(-r, r);
    #: None: the initial ranges (docs/spec.md §1.4, §6.3)
    new_weight_range: float | None = None
    new_bias_range: float | None = None

    def __post_init__(self) -> None:
        # The one place these rules live (docs/spec.md §1.4, §4.9): experiment
        # files are checked by building a MutationParams.
        for name in ("point_rate", "structural_rate", "delete_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"MutationParams.{name} must be in [0, 1]")
        for name in ("point_range", "init_weight_range", "init_bias_range",
                     "new_weight_range", "new_bias_range"):
            value = getattr(self, name)
            if value is None and name.startswith("new_"):
                continue
            if not 0.0 <= value <= MAX_VALUE_RANGE:
                raise ValueError(f"MutationParams.{name} must be in [0, {MAX_VALUE_RANGE:g}]")
        if self.network not in _NETWORKS:
            raise ValueError(f"MutationParams.network must be 'H' or 'P', got {self.network!r}")
        if int(self.max_redraws) != self.max_redraws or not 0 <= self.max_redraws <= MAX_REDRAWS:
            raise ValueError(f"MutationParams.max_redraws must be an integer in [0, {MAX_REDRAWS}]")
        object.__setattr__(self, "max_redraws", int(self.max_redraws))  # 3.0 -> 3
        if self.link_pairs not in ("unique", "parallel"):
            raise ValueError("MutationParams.link_pairs must be 'unique' or 'parallel'")
        if self.perceptron_links not in ("input_output", "output_output"):
            raise ValueError(
                "MutationParams.perceptron_links must be 'input_output' or 'output_output'")
        if self.structural_scope not in ("gene", "offspring"):
            raise ValueError("MutationParams.structural_scope must be 'gene' or 'offspring'")

    @property
    def weight_range_new(self) -> float:
        """The range of a new link gene's weight (``new_weight_range`` or the initial)."""
        return self.init_weight_range if self.new_weight_range is None else self.new_weight_range

    @property
    def bias_range_new(self) -> float:
        """The range of a new node gene's bias (``new_bias_range`` or the initial)."""
        return self.init_bias_range if self.new_bias_range is None else self.new_bias_range

    @property
    def parallel_links(self) -> bool:
        return self.link_pairs == "parallel"


_DEFAULT_MUTATION = MutationParams()


def _first_free(candidates: np.ndarray, free: np.ndarray) -> tuple[list[int], list[int]]:
    """Row by row, the first candidate that is ``free`` and not taken by an earlier row.

    Returns the accepted row numbers and their values, in row order.
    """
    if not free.any():
        return [], []
    rows = np.flatnonzero(free.any(axis=1))
    picks = candidates[rows, free[rows].argmax(axis=1)].tolist()
    if len(set(picks)) == len(picks):
        return rows.tolist(), picks
    # Two rows want the same value (common when few pairs are free): settle it
    # row by row, visiting only free candidates (np.nonzero is row-major).
    out_rows, values, taken, done = [], [], set(), -1
    r_idx, c_idx = np.nonzero(free)
    for row, c in zip(r_idx.tolist(), candidates[r_idx, c_idx].tolist(), strict=True):
        if row != done and c not in taken:
            taken.add(c)
            out_rows.append(row)
            values.append(c)
            done = row
    return out_rows, values


def mutate(
    genome: Genome,
    rng: np.random.Generator,
    params: MutationParams = _DEFAULT_MUTATION,
    layout: NeuronLayout = _DEFAULT_LAYOUT,
) -> Genome:
    """Point and structural mutation of every gene (docs/spec.md §1), compiled.

    Bit for bit :func:`mutate_reference`, with the same draws in the same order
    (see there): :mod:`swarmevo.genome.kernels`.
    """
    if type(rng) is not np.random.Generator:
        return mutate_reference(genome, rng, params, layout)
    from swarmevo.genome.kernels import mutate_kernel

    ids, bias, src, dst, weight, keys = mutate_kernel(
        rng, genome.node_ids, genome.node_bias, genome.link_src, genome.link_dst,
        genome.link_weight, genome._keys, float(params.point_rate), float(params.point_range),
        bool(params.structural), float(params.structural_rate), float(params.delete_fraction),
        float(params.bias_range_new), float(params.weight_range_new),
        params.network == "P",
        params.network == "P" and params.perceptron_links == "input_output",
        params.parallel_links, 1 + params.max_redraws, layout.id_space, layout.n_ids,
        layout.n_inputs, params.structural_scope == "offspring")
    return Genome._make(ids, bias, src, dst, weight, sort=False, keys=keys)


def mutate_reference(
    genome: Genome,
    rng: np.random.Generator,
    params: MutationParams = _DEFAULT_MUTATION,
    layout: NeuronLayout = _DEFAULT_LAYOUT,
) -> Genome:
    """Point and structural mutation of every gene (docs/spec.md §1), in NumPy: the
    reference of :func:`mutate`; returns a new genome.

    Genes are numbered nodes first, then links, in genome order. "Existing
    neurons" are those of ``genome`` before mutation: inputs, outputs and its
    node ids. The draws, in this order (so a seeded generator gives one result):

    1. ``rng.random(n)``: gene i is point-mutated if u < point_rate; then
       ``rng.uniform(-point_range, point_range, k)`` for those k genes, in order.
    2. Only if ``params.structural``: ``rng.random(n)``: gene i mutates
       structurally if u < structural_rate; then ``rng.random(m)`` for those m
       genes: u < delete_fraction deletes, else adds a new gene of its type. A
       dangling link (an end that is no existing neuron) that mutates
       structurally is reconnected instead. With ``structural_scope =
       "offspring"`` (docs/spec.md §6.3) this step is instead one ``rng.random()``:
       if u < structural_rate and the genome has genes, gene floor(v * n) with
       ``v = rng.random()`` is the one gene that mutates structurally, then
       ``rng.random(1)`` decides delete or add as above.
    3. New node ids: ``rng.random((a, 1 + max_redraws))`` for the a adding node
       genes (row = gene in order; columns = a draw and its redraws), id =
       floor(u * id_space). A row takes its first candidate that is no node id
       of ``genome`` (deleted ones included) and not taken by an earlier row;
       none: skipped. Then ``rng.uniform(-r, r)``, r = ``new_bias_range`` (default the initial range),
       per accepted id. Network P adds no node genes (and draws nothing here).
    4. Link events (reconnections and additions, in link order) the same way:
       ``rng.random((e, 1 + max_redraws, 2))`` picks src = floor(u0 * len(src
       pool)) among existing neurons and dst = floor(u1 * len(dst pool)) among
       existing non-input neurons (network P: src among the inputs, or with
       ``perceptron_links = "output_output"`` the inputs and outputs; dst among
       the outputs). A reconnection keeps its existing end and replaces only
       the missing one(s). A pair must not be a pair of ``genome`` (deleted
       ones included) nor taken by an earlier row; none: skipped (a
       reconnection then leaves the link as it was). With ``link_pairs =
       "parallel"`` every pair is free, so each row takes its first draw. Then ``rng.uniform(-r, r)``, r = ``new_weight_range`` (default the initial range), per
       added link.
    5. Deletions are applied; deleting a node keeps its links (they dangle).
       The point mutation of a deleted gene is lost; a reconnected link keeps it.

    With ``structural=False`` only step 1 runs.
    """
    n_nodes, n = len(genome.node_ids), len(genome.node_ids) + len(genome.link_src)
    values = _point_mutations(genome, rng, params)
    ids, src, dst, keys = genome.node_ids, genome.link_src, genome.link_dst, genome._keys
    bias, weight = values[:n_nodes], values[n_nodes:]
    if not params.structural:
        return Genome._make(ids, bias, src, dst, weight, sort=False, keys=keys)
    struct = _structural_genes(n, rng, params)
    m = int(np.count_nonzero(struct))
    if m == 0:
        return Genome._make(ids, bias, src, dst, weight, sort=False, keys=keys)
    delete = np.zeros(n, bool)
    delete[struct] = rng.random(m) < params.delete_fraction
    node_delete, link_delete = delete[:n_nodes], delete[n_nodes:]
    new_ids, new_bias = _new_node_genes(ids, struct[:n_nodes] & ~node_delete, rng, params,
                                        layout)
    src, dst, link_delete, add_src, add_dst, relinked = _link_events(
        genome, struct[n_nodes:], link_delete, rng, params, layout)
    new_weight = rng.uniform(-params.weight_range_new, params.weight_range_new,
                             size=len(add_src))

    # 5: deletions, then assembly.
    sort = bool(new_ids) or relinked
    if node_delete.any() or new_ids:
        keep = ~node_delete
        ids = np.concatenate((ids[keep], np.asarray(new_ids, np.int64)))
        bias = np.concatenate((bias[keep], new_bias))
    if link_delete.any() or add_src:
        keep = ~link_delete
        src = np.concatenate((src[keep], np.asarray(add_src, np.int64)))
        dst = np.concatenate((dst[keep], np.asarray(add_dst, np.int64)))
        weight = np.concatenate((weight[keep], new_weight))
        keys = None
    elif sort:
        keys = None
    return Genome._make(ids, bias, src, dst, weight, sort=sort, keys=keys)


def _structural_genes(n: int, rng: np.random.Generator, params: MutationParams) -> np.ndarray:
    """Step 2's choice of the genes that mutate structurally (see :func:`mutate_reference`)."""
    if params.structural_scope == "gene":
        return rng.random(n) < params.structural_rate
    struct = np.zeros(n, bool)
    if rng.random() < params.structural_rate and n:
        struct[min(int(rng.random() * n), n - 1)] = True
    return struct


def _point_mutations(genome: Genome, rng: np.random.Generator,
                     params: MutationParams) -> np.ndarray:
    """Step 1 of :func:`mutate`: biases then weights, each += U(-range, range) w.p. rate."""
    n = len(genome.node_ids) + len(genome.link_src)
    values = np.concatenate((genome.node_bias, genome.link_weight))
    hit = rng.random(n) < params.point_rate
    k = int(np.count_nonzero(hit))
    if k:
        values[hit] += rng.uniform(-params.point_range, params.point_range, size=k)
    return values


def _new_node_genes(ids: np.ndarray, adding: np.ndarray, rng: np.random.Generator,
                    params: MutationParams, layout: NeuronLayout) -> tuple[list[int], np.ndarray]:
    """Step 3 of :func:`mutate`: fresh ids for the node genes that add, and their biases."""
    new_ids: list[int] = []
    n_new = 0 if params.network == "P" else int(np.count_nonzero(adding))
    if n_new:
        cands = (rng.random((n_new, 1 + params.max_redraws)) * layout.id_space).astype(np.int64)
        _, new_ids = _first_free(cands, ~_member(cands.ravel(), ids).reshape(cands.shape))
    new_bias = rng.uniform(-params.bias_range_new, params.bias_range_new, size=len(new_ids))
    return new_ids, new_bias


def _link_events(genome: Genome, link_struct: np.ndarray, link_delete: np.ndarray,
                 rng: np.random.Generator, params: MutationParams, layout: NeuronLayout):
    """Step 4 of :func:`mutate`: reconnections of dangling links and new link genes.

    Returns ``(src, dst, link_delete, add_src, add_dst, relinked)``: the link ends
    after reconnection, which links are deleted (a reconnected one is not), the
    ends of the added links, and whether any pair changed or was added.
    """
    ids, src, dst, keys = genome.node_ids, genome.link_src, genome.link_dst, genome._keys
    perceptron = params.network == "P"
    attempts = 1 + params.max_redraws
    events = np.flatnonzero(link_struct)
    add_src: list[int] = []
    add_dst: list[int] = []
    relinked = False
    if len(events):
        ev_src, ev_dst = src[events], dst[events]
        src_ok = (ev_src >= layout.id_space) | _member(ev_src, ids)
        dst_ok = (ev_dst >= layout.id_space) | _member(ev_dst, ids)
        is_re = ~(src_ok & dst_ok)
        link_delete = link_delete.copy()
        link_delete[events[is_re]] = False
        wanted = is_re | ~link_delete[events]
        events, ev_src, ev_dst = events[wanted], ev_src[wanted], ev_dst[wanted]
        is_re, src_ok, dst_ok = is_re[wanted], src_ok[wanted], dst_ok[wanted]
    if len(events):
        # Inputs then outputs are one range of ids, so a pool is a slice.
        io = np.arange(layout.id_space, layout.n_ids, dtype=np.int64)
        pool = io if perceptron else np.concatenate((io, ids))
        p_inputs_only = perceptron and params.perceptron_links == "input_output"
        src_pool = pool[: layout.n_inputs] if p_inputs_only else pool
        dst_pool = pool[layout.n_inputs:]
        u = rng.random((len(events), attempts, 2))
        cs = src_pool[(u[:, :, 0] * len(src_pool)).astype(np.int64)]
        cd = dst_pool[(u[:, :, 1] * len(dst_pool)).astype(np.int64)]
        if is_re.any():
            cs = np.where((is_re & src_ok)[:, None], ev_src[:, None], cs)
            cd = np.where((is_re & dst_ok)[:, None], ev_dst[:, None], cd)
        cand = (cs << SHIFT) | cd
        if params.parallel_links:  # every pair is free: the first draw of each row
            done, pairs = list(range(len(cand))), cand[:, 0].tolist()
        else:
            done, pairs = _first_free(cand, ~_member(cand.ravel(), keys).reshape(cand.shape))
        if done:
            src, dst, relinked = src.copy(), dst.copy(), True
            low = (1 << SHIFT) - 1
            for row, key in zip(done, pairs, strict=True):
                if is_re[row]:
                    src[events[row]], dst[events[row]] = key >> SHIFT, key & low
                else:
                    add_src.append(key >> SHIFT)
                    add_dst.append(key & low)
    return src, dst, link_delete, add_src, add_dst, relinked
