"""The reference network: slow, obvious, one genome at a time (docs/spec.md §2).

Neurons are addressed by id; a neuron's input sum runs over its source
neurons in local order (inputs, outputs, hidden in genome order), the link
genes of one pair merged into one link (docs/spec.md §2 "Summation order"),
which is the order the compiled kernels of :mod:`swarmevo.network.packed`
follow, so both agree bit for bit. The tests trust this implementation.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

N_UPDATES = 5
"""Synchronous update steps per tick (docs/spec.md §2)."""

OUTPUT_BIAS = -0.5
"""Fixed bias of output neurons: zero net input gives phi = 0.5, motor 0 (docs/spec.md §2)."""


def _sizes(layout: Any, inputs: int, outputs: int, id_space: int) -> tuple[int, int, int]:
    """(n_inputs, n_outputs, id_space), a layout (NeuronLayout) taking precedence."""
    if layout is not None:
        inputs, outputs, id_space = layout.n_inputs, layout.n_outputs, layout.id_space
    if inputs < 0 or outputs < 0:
        raise ValueError("inputs and outputs must be >= 0")
    return int(inputs), int(outputs), int(id_space)


def _phi(v: float) -> float:
    """Formula 1 with the bias already subtracted: clip(v, 0, 1) (docs/spec.md §2)."""
    return 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)


class Network:
    """One network, built from one genome; the reference implementation (docs/spec.md §2).

    Neurons are addressed by id (docs/spec.md §1): input ``k`` is ``id_space + k``,
    output ``k`` is ``id_space + inputs + k``, hidden neurons use their node
    gene ids. ``neuron_ids`` lists every neuron in the packed local order
    (inputs, outputs, hidden in genome order); ``activations`` maps id ->
    activation (output activations are phi in [0, 1], not motor commands).
    """

    def __init__(
        self,
        genome: Any,
        inputs: int = 12,
        outputs: int = 2,
        id_space: int = 1000,
        *,
        layout: Any = None,
        output_bias: float = OUTPUT_BIAS,
    ) -> None:
        n_in, n_out, id_space = _sizes(layout, inputs, outputs, id_space)
        self.n_inputs, self.n_outputs, self.id_space = n_in, n_out, id_space
        self.input_ids: tuple[int, ...] = tuple(id_space + k for k in range(n_in))
        self.output_ids: tuple[int, ...] = tuple(id_space + n_in + k for k in range(n_out))
        self.hidden_ids: tuple[int, ...] = tuple(int(i) for i in genome.node_ids)
        reserved = set(self.input_ids) | set(self.output_ids)
        if len(set(self.hidden_ids)) != len(self.hidden_ids):
            raise ValueError("duplicate node gene ids in genome")
        if reserved.intersection(self.hidden_ids):
            raise ValueError("a node gene uses an input/output id")
        self.neuron_ids: tuple[int, ...] = self.input_ids + self.output_ids + self.hidden_ids
        # bias of every non-input neuron; the computed neurons are exactly these keys
        self.bias: dict[int, float] = {i: float(output_bias) for i in self.output_ids}
        self.bias.update(zip(self.hidden_ids, (float(b) for b in genome.node_bias), strict=True))
        # Only links between existing neurons and not into an input act (docs/spec.md §2).
        exists = set(self.neuron_ids)
        self.links: list[tuple[int, int, float]] = [
            (int(s), int(d), float(w))
            for s, d, w in zip(genome.link_src, genome.link_dst, genome.link_weight, strict=True)
            if int(s) in exists and int(d) in self.bias
        ]
        # The summation order (docs/spec.md §2): per neuron, its sources in local
        # order; the link genes of one pair are one link, weights added in genome order.
        merged: dict[tuple[int, int], float] = {}
        for s, d, w in self.links:
            merged[(s, d)] = merged[(s, d)] + w if (s, d) in merged else w
        local = {nid: k for k, nid in enumerate(self.neuron_ids)}
        self.rows: dict[int, list[tuple[int, float]]] = {d: [] for d in self.bias}
        for (s, d), w in sorted(merged.items(), key=lambda kv: local[kv[0][0]]):
            self.rows[d].append((s, w))
        self.activations: dict[int, float] = {}
        self.reset()

    def reset(self) -> None:
        """Every activation to 0, as when the network is built (docs/spec.md §2)."""
        self.activations = dict.fromkeys(self.neuron_ids, 0.0)

    def activation_array(self) -> np.ndarray:
        """Activations in ``neuron_ids`` order (= the packed local order)."""
        return np.array([self.activations[i] for i in self.neuron_ids], dtype=np.float64)

    def step(self, inputs: Sequence[float] | np.ndarray) -> np.ndarray:
        """One tick: clamp inputs, 5 synchronous updates, motor commands (docs/spec.md §2).

        Returns ``2 * phi(output) - 1`` for each output, in motor order.
        """
        values = np.asarray(inputs, dtype=np.float64).reshape(-1)
        if values.shape[0] != self.n_inputs:
            raise ValueError(f"expected {self.n_inputs} inputs, got {values.shape[0]}")
        act = self.activations
        for nid, x in zip(self.input_ids, values, strict=True):
            act[nid] = float(x)
        for _ in range(N_UPDATES):
            # every sum reads the previous step's activations: synchronous update
            net_in = {}
            for d, row in self.rows.items():
                v = 0.0
                for s, w in row:
                    v += w * act[s]
                net_in[d] = v
            for nid, v in net_in.items():
                act[nid] = _phi(v - self.bias[nid])
        return np.array([2.0 * act[i] - 1.0 for i in self.output_ids], dtype=np.float64)


# ---------------------------------------------------------------------------
# Packed form (design.md "Packed networks")
