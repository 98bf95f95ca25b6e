"""Wire format of migration messages (docs/spec.md §3 migration; docs/wire-format.md)."""

from __future__ import annotations

import math

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmevo.algorithms.island import FitnessRecord
from swarmevo.distributed.wire import (
    FORMAT,
    Message,
    WireError,
    WireLimits,
    decode,
    encode,
)
from swarmevo.genome import Genome, NeuronLayout

ADDR = "tcp://127.0.0.1:5555"


def paper_genome(seed: int = 0) -> Genome:
    return Genome.random(np.random.default_rng(seed), "H", 5)


def offer(genome: Genome | None = None, record: FitnessRecord | None = None) -> Message:
    genome = paper_genome() if genome is None else genome
    record = FitnessRecord(3.0, 1.5, 4.5) if record is None else record
    return Message("offer", 7, ADDR, genome, record)


def body_of(msg: Message) -> dict:
    return msgpack.unpackb(encode(msg), raw=False)


def pack(body: object) -> bytes:
    return msgpack.packb(body, use_bin_type=True)


def test_round_trip_is_bit_identical():
    g = paper_genome(3)
    rec = FitnessRecord(0.1 + 0.2, 1.0 / 3.0, -7.25)
    back = decode(encode(Message("answer", 2**40, ADDR, g, rec)))
    assert back.kind == "answer" and back.xid == 2**40 and back.sender == ADDR
    assert back.genome == g and back.record == rec
    assert np.array_equal(back.genome.link_weight.view(np.int64), g.link_weight.view(np.int64))


@pytest.mark.parametrize("kind", ["commit", "abort"])
def test_control_messages_carry_no_genome(kind):
    back = decode(encode(Message(kind, 9, ADDR)))
    assert back == Message(kind, 9, ADDR)


def test_empty_and_perceptron_genomes():
    for g in (Genome(), Genome.random(np.random.default_rng(1), "P")):
        assert decode(encode(offer(g))).genome == g


def test_paper_size_message_is_compact():
    """The figure reported in docs/wire-format.md: about 2.2 kB for 5 hidden, 133 links."""
    size = len(encode(offer(paper_genome())))
    assert 2000 < size < 2400


def test_oversized_rejected_before_parsing():
    limits = WireLimits(max_bytes=1000)
    with pytest.raises(WireError, match="exceeds"):
        decode(encode(offer()), limits=limits)
    with pytest.raises(WireError, match="exceeds"):
        decode(b"\x00" * 300_000)


def mutated(**changes) -> bytes:
    body = body_of(offer())
    for path, value in changes.items():
        *keys, last = path.split("__")
        node = body
        for k in keys:
            node = node[k]
        if value is KeyError:
            del node[last]
        else:
            node[last] = value
    return pack(body)


BAD = {
    "wrong version": dict(v=2),
    "version as bool": dict(v=True),
    "wrong format": dict(format="swarmevo-genome"),
    "unknown kind": dict(kind="steal"),
    "extra key": dict(extra=1),
    "missing record": dict(record=KeyError),
    "xid negative": dict(xid=-1),
    "xid float": dict(xid=1.0),
    "xid bool": dict(xid=False),
    "empty sender": dict(**{"from": ""}),
    "sender not str": dict(**{"from": 5}),
    "other layout": dict(layout=[12, 2, 500]),
    "layout as floats": dict(layout=[12.0, 2.0, 1000.0]),
    "genome not map": dict(genome=[1, 2, 3]),
    "nan weight": dict(genome__link_weight=[math.nan] * 133),
    "inf bias": dict(genome__node_bias=[math.inf] * 5),
    "huge weight": dict(genome__link_weight=[1e300] * 133),
    "int weights": dict(genome__link_weight=[1] * 133),
    "hidden id out of range": dict(genome__node_id=[1000, 1, 2, 3, 4]),
    "negative id": dict(genome__node_id=[-1, 1, 2, 3, 4]),
    "huge id": dict(genome__link_src=[2**62] * 133),
    "bool ids": dict(genome__node_id=[True, False, 2, 3, 4]),
    "duplicate node ids": dict(genome__node_id=[1, 1, 2, 3, 4]),
    "length mismatch": dict(genome__node_bias=[0.5]),
    "link into input": dict(genome__link_dst=[1000] * 133),
    "nan record": dict(record__own_score=math.nan),
    "negative weight sum": dict(record__offspring_weight_sum=-1.0),
    "record extra field": dict(record__lies=1.0),
    "record str": dict(record__own_score="1"),
    # rules of the message model (swarmevo.io.schema.MigrationMessage)
    "xid beyond int64": dict(xid=2**63),
    "sender too long": dict(**{"from": "x" * 257}),
    "layout too short": dict(layout=[12, 2]),
    "layout as map": dict(layout={"n_inputs": 12}),
    "genome extra column": dict(genome__node_age=[1.0] * 5),
    "genome missing column": dict(genome__link_weight=KeyError),
    "genome column not array": dict(genome__node_id=5),
    "bias as str": dict(genome__node_bias=["0.5"] * 5),
    "record missing field": dict(record__offspring_score_sum=KeyError),
    "record bool": dict(record__own_score=True),
    "record not map": dict(record=[3.0, 1.5, 4.5]),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_hostile_fields_rejected(name):
    with pytest.raises(WireError):
        decode(mutated(**BAD[name]))


@pytest.mark.parametrize(
    "data",
    [b"", b"\xc1", b"\x91" * 5000 + b"\x00", b"\xdd\xff\xff\xff\xff", pack([1, 2]),
     pack({"format": FORMAT}), pack(1) + pack(2), b"\xd6\xff\x00\x00\x00\x01",
     b"\xc4\x05hello", "not bytes", None],
)
def test_garbage_rejected(data):
    with pytest.raises(WireError):
        decode(data)


def test_huge_array_header_rejected_cheaply():
    # A 4-byte header claiming 2**32-1 elements must not make us allocate.
    body = encode(offer())
    with pytest.raises(WireError):
        decode(body[:-10] + b"\xdd\xff\xff\xff\xff")


def test_messages_of_the_model_name_the_rule():
    assert "unknown message kind" in _error(mutated(kind="steal"))
    assert "exactly the keys" in _error(mutated(extra=1))
    assert _error(mutated(genome__node_age=[1.0])).startswith("genome must be a map")
    assert _error(mutated(genome__link_weight=[1] * 133)) == "genome.link_weight must hold floats"
    assert "record.own_score must be a number" in _error(mutated(record__own_score=True))
    assert "layout" in _error(mutated(layout=[12, 2]))


def _error(data: bytes) -> str:
    with pytest.raises(WireError) as err:
        decode(data)
    return str(err.value)


def test_the_record_model_has_the_fields_of_the_island_record():
    from swarmevo.distributed.records import record_fields
    from swarmevo.io.schema import RecordDoc

    assert tuple(RecordDoc.model_fields) == record_fields()


def test_layout_must_match_receiver():
    small = NeuronLayout(n_inputs=3, n_outputs=1, id_space=10)
    g = Genome.from_arrays([1], [0.5], [10], [13], [0.25], layout=small)
    data = encode(offer(g), layout=small)
    assert decode(data, layout=small).genome == g
    with pytest.raises(WireError, match="layout"):
        decode(data)


# -- fuzzing: the decoder raises WireError or returns a valid message, nothing else


def _check(data: bytes) -> None:
    try:
        msg = decode(data)
    except WireError:
        return
    assert msg.kind in ("offer", "answer", "commit", "abort")
    if msg.genome is not None:
        assert isinstance(msg.record, FitnessRecord)
        assert np.isfinite(msg.genome.link_weight).all()


VALID = encode(offer())

json_like = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**63), 2**64 - 1) | st.floats()
    | st.text(max_size=20) | st.binary(max_size=20),
    lambda inner: st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=8), inner, max_size=6),
    max_leaves=30,
)


@settings(max_examples=1500)
@given(st.binary(max_size=3000))
def test_fuzz_random_bytes(data):
    _check(data)


@settings(max_examples=1500)
@given(st.lists(st.tuples(st.integers(0, len(VALID) - 1), st.integers(0, 255)), min_size=1,
                max_size=8), st.integers(0, len(VALID)))
def test_fuzz_mutated_valid_message(flips, cut):
    data = bytearray(VALID)
    for pos, byte in flips:
        data[pos] = byte
    _check(bytes(data[:cut]) if cut < len(data) else bytes(data))


@settings(max_examples=1000)
@given(json_like, st.sampled_from(["genome", "record", "layout", "xid", "from", "v", "kind"]))
def test_fuzz_structured_fields(value, key):
    body = msgpack.unpackb(VALID, raw=False)
    body[key] = value
    _check(pack(body))


# -- every algorithm's messages: broadcasts (mEDEA/MONEE) and the world's -----------------
BROADCAST = encode(Message("broadcast", 5, "tcp://127.0.0.1:9", Genome.random(
    np.random.default_rng(4)), score=3.5, serial=2))


@settings(max_examples=800)
@given(json_like, st.sampled_from(["genome", "score", "serial", "xid", "from", "v", "kind",
                                   "record"]))
def test_fuzz_broadcast_fields(value, key):
    body = msgpack.unpackb(BROADCAST, raw=False)
    body[key] = value
    try:
        msg = decode(pack(body))
    except WireError:
        return
    if msg.kind == "broadcast":
        assert math.isfinite(msg.score) and isinstance(msg.serial, int) and msg.serial >= 0
        assert np.isfinite(msg.genome.link_weight).all() and msg.record is None


WORLD = {
    "robot": {"hello": {"migrate": "tcp://127.0.0.1:9", "slot": -1},
              "act": {"tick": 3, "motors": [0.5, -0.5]}, "bye": {}},
    "server": {"welcome": {"robot": 0, "tick": 0, "session": "s", "max_rate": 0.1},
               "obs": {"tick": 1, "sensors": [0.0] * 12, "points": 1.0, "encounters": []},
               "full": {}, "stop": {}},
}


@settings(max_examples=1500)
@given(st.sampled_from([(side, t) for side, ts in WORLD.items() for t in ts]),
       st.sampled_from(["t", "v", "tick", "motors", "migrate", "slot", "robot", "session",
                        "max_rate", "sensors", "points", "encounters", "extra"]), json_like)
def test_fuzz_world_messages(kind, key, value):
    """A world message is either refused with ProtocolError or well formed: ticks are
    counts (the server then takes an act only for its current tick), motors in [-1, 1]."""
    from swarmevo.distributed import world_protocol as wp

    side, t = kind
    fields = {**WORLD[side][t], key: value}
    try:
        data = msgpack.packb({"t": t, "v": wp.VERSION, **fields}, use_bin_type=True)
    except (OverflowError, TypeError, ValueError):
        return
    try:
        m = wp.decode(data, side)
    except wp.ProtocolError:
        return
    if "tick" in m:
        assert isinstance(m["tick"], int) and 0 <= m["tick"] < 2**63
    if m["t"] == "act":
        assert all(math.isfinite(x) and -1.0 <= x <= 1.0 for x in m["motors"])
