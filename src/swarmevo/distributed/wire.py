"""The genome wire format for migration between robots (docs/spec.md §3, "Migration").

One message is one msgpack map (``docs/wire-format.md`` is the language-neutral
description; this module is its reference implementation). Decoding is
defensive because the bytes come from another machine: every failure is a
:class:`WireError` (a ``ValueError``), raised before anything is built, so a
rejected message can never reach an island.

What is checked on receipt, in this order:

1. size: at most ``WireLimits.max_bytes`` (before msgpack touches it);
2. msgpack: well formed, exactly one object, no ext types, bounded
   string/array/map lengths and nesting (msgpack's own limits);
3. shape: a map with exactly the keys of its ``kind``, right types
   (``bool`` is not an integer here), version 1, format name;
4. layout: the sender's neuron layout equals ours (ids would mean other neurons);
5. genome: equal column lengths, at most ``max_links`` / ``id_space`` genes,
   ids in range, finite values with ``|v| <= max_abs``, then
   ``Genome.from_arrays`` (unique ids and pairs, no link into an input: docs/spec.md §1);
6. record: every field of ``FitnessRecord`` once, finite, bounded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import msgpack
import numpy as np

from swarmevo.distributed.records import record_from_wire, record_to_wire
from swarmevo.genome import Genome, NeuronLayout

__all__ = [
    "FORMAT",
    "KINDS",
    "VERSION",
    "Message",
    "WireError",
    "WireLimits",
    "decode",
    "encode",
]

FORMAT = "swarmevo-migration"
VERSION = 1
Kind = Literal["offer", "answer", "commit", "abort"]
KINDS: tuple[str, ...] = ("offer", "answer", "commit", "abort")
# offer/answer carry a genome; commit/abort only name the exchange.
_CARRIES_GENOME = frozenset({"offer", "answer"})
_BASE_KEYS = frozenset({"format", "v", "kind", "xid", "from"})
_GENOME_KEYS = ("node_id", "node_bias", "link_src", "link_dst", "link_weight")
_MAX_XID = 2**63 - 1


class WireError(ValueError):
    """A migration message that is malformed, oversized, of another version or hostile."""


@dataclass(frozen=True)
class WireLimits:
    """Bounds enforced on receipt (docs/wire-format.md, "Limits").

    The defaults leave room for genomes ~100 times the paper's initial size
    (133 links, about 2.2 kB) while capping what one message can cost us.
    """

    max_bytes: int = 256 * 1024
    max_links: int = 16384
    max_abs: float = 1e6  # weights/biases beyond this are hostile, not evolved
    max_address: int = 256

    def __post_init__(self) -> None:
        if self.max_bytes < 64 or self.max_links < 0 or self.max_address < 1:
            raise ValueError("WireLimits: limits too small")
        if not (math.isfinite(self.max_abs) and self.max_abs > 0):
            raise ValueError("WireLimits.max_abs must be a positive finite number")


@dataclass(frozen=True)
class Message:
    """One decoded migration message.

    ``xid`` names the exchange (given by the world with the encounter),
    ``sender`` is the transport address of the robot that sent it.
    ``genome`` and ``record`` are set for ``offer`` and ``answer`` only.
    """

    kind: Kind
    xid: int
    sender: str
    genome: Genome | None = None
    record: Any = None


# -- encoding -----------------------------------------------------------------


def encode(msg: Message, layout: NeuronLayout | None = None) -> bytes:
    """Bytes of ``msg`` (docs/wire-format.md). Floats always go out as float 64,
    so a genome arrives bit-identical (needed for lockstep reproducibility)."""
    layout = NeuronLayout() if layout is None else layout
    if msg.kind not in KINDS:
        raise ValueError(f"unknown message kind {msg.kind!r}")
    body: dict[str, Any] = {
        "format": FORMAT,
        "v": VERSION,
        "kind": msg.kind,
        "xid": int(msg.xid),
        "from": str(msg.sender),
    }
    if msg.kind in _CARRIES_GENOME:
        if msg.genome is None or msg.record is None:
            raise ValueError(f"a {msg.kind} message needs a genome and a record")
        g = msg.genome
        body["layout"] = [layout.n_inputs, layout.n_outputs, layout.id_space]
        body["genome"] = {
            "node_id": g.node_ids.tolist(),
            "node_bias": g.node_bias.tolist(),
            "link_src": g.link_src.tolist(),
            "link_dst": g.link_dst.tolist(),
            "link_weight": g.link_weight.tolist(),
        }
        body["record"] = record_to_wire(msg.record)
    return msgpack.packb(body, use_bin_type=True, use_single_float=False)


# -- decoding -----------------------------------------------------------------


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _unpack(data: Any, limits: WireLimits) -> Any:
    if not isinstance(data, bytes | bytearray | memoryview):
        raise WireError(f"a message must be bytes, got {type(data).__name__}")
    if len(data) > limits.max_bytes:
        raise WireError(f"message of {len(data)} bytes exceeds the limit of {limits.max_bytes}")
    try:
        return msgpack.unpackb(
            bytes(data),
            raw=False,
            strict_map_key=True,
            use_list=True,
            max_str_len=max(limits.max_address, 64),
            max_bin_len=0,
            max_ext_len=0,
            max_array_len=limits.max_links,
            max_map_len=16,
        )
    except Exception as e:  # msgpack raises several unrelated types; all mean "malformed"
        raise WireError(f"not a valid msgpack message: {type(e).__name__}: {e}") from None


def _column(values: Any, name: str, kind: str, limits: WireLimits, low: int = 0,
            high: int = 0) -> np.ndarray:
    if not isinstance(values, list):
        raise WireError(f"genome.{name} must be an array")
    if kind == "id":
        if not all(_is_int(v) for v in values):
            raise WireError(f"genome.{name} must hold integers")
        if any(v < low or v >= high for v in values):
            raise WireError(f"genome.{name} holds an id outside [{low}, {high})")
        return np.array(values, dtype=np.int64)
    if not all(isinstance(v, float) for v in values):
        raise WireError(f"genome.{name} must hold floats")
    a = np.array(values, dtype=np.float64)
    if a.size and not (np.isfinite(a).all() and np.abs(a).max() <= limits.max_abs):
        raise WireError(f"genome.{name} holds a non-finite or too large value")
    return a


def _genome(body: Any, layout: NeuronLayout, limits: WireLimits) -> Genome:
    if not isinstance(body, dict) or set(body) != set(_GENOME_KEYS):
        raise WireError(f"genome must be a map with exactly the keys {list(_GENOME_KEYS)}")
    ids = _column(body["node_id"], "node_id", "id", limits, 0, layout.id_space)
    bias = _column(body["node_bias"], "node_bias", "float", limits)
    src = _column(body["link_src"], "link_src", "id", limits, 0, layout.n_ids)
    dst = _column(body["link_dst"], "link_dst", "id", limits, 0, layout.n_ids)
    weight = _column(body["link_weight"], "link_weight", "float", limits)
    if len(ids) != len(bias) or not len(src) == len(dst) == len(weight):
        raise WireError("genome columns differ in length")
    try:
        return Genome.from_arrays(ids, bias, src, dst, weight, layout=layout)
    except ValueError as e:  # duplicates, links into inputs: docs/spec.md §1 invariants
        raise WireError(f"invalid genome: {e}") from None


def decode(data: Any, layout: NeuronLayout | None = None,
           limits: WireLimits | None = None) -> Message:
    """Validate and decode one message; raises :class:`WireError` and nothing else."""
    layout = NeuronLayout() if layout is None else layout
    limits = WireLimits() if limits is None else limits
    body = _unpack(data, limits)
    if not isinstance(body, dict):
        raise WireError("a message must be a msgpack map")
    if body.get("format") != FORMAT:
        raise WireError(f"not a {FORMAT} message")
    if body.get("v") != VERSION or not _is_int(body.get("v")):
        raise WireError(f"unsupported version {body.get('v')!r} (this reader speaks {VERSION})")
    kind = body.get("kind")
    if kind not in KINDS:
        raise WireError(f"unknown message kind {kind!r}")
    expected = _BASE_KEYS | ({"layout", "genome", "record"} if kind in _CARRIES_GENOME else set())
    if set(body) != expected:
        raise WireError(f"a {kind} message has exactly the keys {sorted(expected)}")
    xid, sender = body["xid"], body["from"]
    if not _is_int(xid) or not 0 <= xid <= _MAX_XID:
        raise WireError("xid must be an integer in [0, 2**63)")
    if not isinstance(sender, str) or not 0 < len(sender) <= limits.max_address:
        raise WireError("from must be a non-empty string")
    if kind not in _CARRIES_GENOME:
        return Message(kind, xid, sender)
    theirs = body["layout"]
    ours = [layout.n_inputs, layout.n_outputs, layout.id_space]
    if theirs != ours or not all(_is_int(v) for v in theirs):
        raise WireError(f"neuron layout {theirs!r} differs from ours {ours!r}")
    genome = _genome(body["genome"], layout, limits)
    try:
        record = record_from_wire(body["record"], limits.max_abs)
    except ValueError as e:
        raise WireError(f"invalid record: {e}") from None
    return Message(kind, xid, sender, genome, record)
