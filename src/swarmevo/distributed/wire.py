"""The genome wire format between robots: migration (docs/spec.md §3.4) and the
broadcasts of mEDEA/MONEE (docs/spec.md §3.6).

One message is one msgpack map (``docs/wire-format.md`` is the language-neutral
description; this module is its reference implementation). Decoding is
defensive because the bytes come from another machine: every failure is a
:class:`WireError` (a ``ValueError``), raised before anything is built, so a
rejected message can never reach an island.

What is checked on receipt, in this order:

1. size: at most ``WireLimits.max_bytes`` (before msgpack touches it);
2. msgpack: well formed, exactly one object, no ext types, bounded
   string/array/map lengths and nesting (msgpack's own limits);
3. shape: the model :data:`swarmevo.io.schema.MigrationMessage`, a map with
   exactly the keys of its ``kind``, right types (``bool`` is not an integer
   here, an integer is not a float), version 1, format name;
4. layout: the sender's neuron layout equals ours (ids would mean other neurons);
5. genome: the columns of :class:`swarmevo.io.schema.GenomeColumns`, at most
   ``max_links`` genes, finite values with ``|v| <= max_abs``, then
   ``Genome.from_arrays`` (equal column lengths, ids in range, unique ids and
   pairs, no link into an input: docs/spec.md §1.1);
6. record: :class:`swarmevo.io.schema.RecordDoc`, the one of population files:
   every field of ``FitnessRecord`` once, finite, bounded by ``max_abs``;
   a ``broadcast`` has no record but a ``score`` (finite float 64, at most
   ``max_abs``) and a ``serial`` (an integer in ``[0, 2**63)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import msgpack
import numpy as np
from pydantic import TypeAdapter, ValidationError

from swarmevo.distributed.records import record_from_doc, record_problem, record_to_wire
from swarmevo.genome import Genome, NeuronLayout
from swarmevo.io.schema import (
    BroadcastMessage,
    ControlMessage,
    GenomeColumns,
    MigrationMessage,
    first_error,
)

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
Kind = Literal["offer", "answer", "commit", "abort", "broadcast"]
KINDS: tuple[str, ...] = ("offer", "answer", "commit", "abort", "broadcast")
# offer/answer carry a genome and its record, broadcast a genome, a score and a
# serial; commit/abort only name the exchange.
_CARRIES_GENOME = frozenset({"offer", "answer"})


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
    ``genome`` and ``record`` are set for ``offer`` and ``answer`` only;
    ``genome``, ``score`` and ``serial`` for ``broadcast`` only.
    """

    kind: Kind
    xid: int
    sender: str
    genome: Genome | None = None
    record: Any = None
    score: float | None = None
    serial: int | None = None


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
        _put_genome(body, msg.genome, layout)
        body["record"] = record_to_wire(msg.record)
    elif msg.kind == "broadcast":
        if msg.genome is None or msg.score is None or msg.serial is None:
            raise ValueError("a broadcast message needs a genome, a score and a serial")
        _put_genome(body, msg.genome, layout)
        body["score"] = float(msg.score)
        body["serial"] = int(msg.serial)
    return msgpack.packb(body, use_bin_type=True, use_single_float=False)


def _put_genome(body: dict[str, Any], g: Genome, layout: NeuronLayout) -> None:
    body["layout"] = [layout.n_inputs, layout.n_outputs, layout.id_space]
    body["genome"] = {
        "node_id": g.node_ids.tolist(),
        "node_bias": g.node_bias.tolist(),
        "link_src": g.link_src.tolist(),
        "link_dst": g.link_dst.tolist(),
        "link_weight": g.link_weight.tolist(),
    }


# -- decoding -----------------------------------------------------------------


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


_ADAPTER = TypeAdapter(MigrationMessage)
_GENOME_KEYS = tuple(GenomeColumns.model_fields)
_CARRIER_KEYS = sorted({"format", "v", "kind", "xid", "from", "layout", "genome", "record"})
_CONTROL_KEYS = sorted({"format", "v", "kind", "xid", "from"})
_BROADCAST_KEYS = sorted({"format", "v", "kind", "xid", "from", "layout", "genome", "score",
                          "serial"})


def _problem(e: dict[str, Any], body: dict, _layout: NeuronLayout) -> str:
    """One line for the first complaint of the message model, worded as the
    receipt checks of the module docstring."""
    kind, loc = e["type"], tuple(e.get("loc", ()))
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        return f"unknown message kind {_short(body.get('kind'))}"
    tag, field, rest = loc[0], loc[1] if len(loc) > 1 else None, loc[2:]
    if field == "format":
        return f"not a {FORMAT} message"
    if field == "v":
        return f"unsupported version {_short(body.get('v'))} (this reader speaks {VERSION})"
    if field is None or (not rest and kind in ("missing", "extra_forbidden")):
        keys = _CARRIER_KEYS if tag in _CARRIES_GENOME else (
            _BROADCAST_KEYS if tag == "broadcast" else _CONTROL_KEYS)
        return f"a {tag} message has exactly the keys {keys}"
    if field == "xid":
        return "xid must be an integer in [0, 2**63)"
    if field == "from":
        return "from must be a non-empty string"
    if field == "score":
        return "score must be a finite float"
    if field == "serial":
        return "serial must be an integer in [0, 2**63)"
    if field == "layout":
        ours = [_layout.n_inputs, _layout.n_outputs, _layout.id_space]
        return f"neuron layout {_short(body.get('layout'))} differs from ours {ours!r}"
    if field == "genome":
        if not rest or (len(rest) == 1 and kind in ("missing", "extra_forbidden")):
            return f"genome must be a map with exactly the keys {list(_GENOME_KEYS)}"
        name = rest[0]
        if len(rest) == 1:
            return f"genome.{name} must be an array"
        if name in ("node_id", "link_src", "link_dst"):
            if kind == "int_type":
                return f"genome.{name} must hold integers"
            return f"genome.{name} holds an id outside [0, 2**31)"
        if kind == "finite_number":
            return f"genome.{name} holds a non-finite or too large value"
        return f"genome.{name} must hold floats"
    return f"invalid record: {record_problem(e, rest)}"


def _short(value: Any) -> str:
    text = repr(value)  # msgpack bounded every string and array of the message
    return text if len(text) <= 80 else text[:77] + "..."


def decode(data: Any, layout: NeuronLayout | None = None,
           limits: WireLimits | None = None) -> Message:
    """Validate and decode one message (:data:`swarmevo.io.schema.MigrationMessage`,
    then the checks that need the receiver's layout and limits); raises
    :class:`WireError` and nothing else."""
    layout = NeuronLayout() if layout is None else layout
    limits = WireLimits() if limits is None else limits
    body = _unpack(data, limits)
    if not isinstance(body, dict):
        raise WireError("a message must be a msgpack map")
    try:
        msg = _ADAPTER.validate_python(body)
    except ValidationError as err:
        raise WireError(_problem(first_error(err), body, layout)) from None
    if len(msg.sender) > limits.max_address:
        raise WireError("from must be a non-empty string")
    if isinstance(msg, ControlMessage):
        return Message(msg.kind, msg.xid, msg.sender)
    genome = _genome(msg, layout, limits)
    if isinstance(msg, BroadcastMessage):
        if abs(msg.score) > limits.max_abs:
            raise WireError("score must be a finite float")
        return Message(msg.kind, msg.xid, msg.sender, genome, score=msg.score,
                       serial=msg.serial)
    try:
        record = record_from_doc(msg.record, limits.max_abs)
    except ValueError as e:
        raise WireError(f"invalid record: {e}") from None
    return Message(msg.kind, msg.xid, msg.sender, genome, record)


def _genome(msg: Any, layout: NeuronLayout, limits: WireLimits) -> Genome:
    """The genome of a validated message that carries one (checks 4 and 5)."""
    ours = (layout.n_inputs, layout.n_outputs, layout.id_space)
    if msg.layout != ours:
        raise WireError(f"neuron layout {list(msg.layout)!r} differs from ours {list(ours)!r}")
    columns = msg.genome.columns()
    for name, values in zip(_GENOME_KEYS, columns, strict=True):
        if values.dtype.kind == "f" and values.size and np.abs(values).max() > limits.max_abs:
            raise WireError(f"genome.{name} holds a non-finite or too large value")
    try:
        return Genome.from_arrays(*columns, layout=layout)
    except ValueError as e:  # duplicates, links into inputs: docs/spec.md §1.1 invariants
        raise WireError(f"invalid genome: {e}") from None
