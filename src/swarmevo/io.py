"""Versioned genome and population files (docs/spec.md §1, 3; docs/design.md "Genome").

Formats (JSON):

- genome: ``{"format": "swarmevo-genome", "version": 1, "nodes": [[id, bias], ...],
  "links": [[src, dst, weight], ...]}``
- population: ``{"format": "swarmevo-population", "version": 1, "layout":
  {"n_inputs", "n_outputs", "id_space"}, "metadata": {...}, "islands": [[{"genome":
  <genome>, "record": {"own_score", "offspring_weight_sum", "offspring_score_sum"}},
  ...], ...]}``
- island state (checkpoints): ``{"format": "swarmevo-island", "version": 1,
  "params", "members": [{"genome", "record", "serial"}, ...], "next_serial",
  "generator": <bit_generator.state>, "pending", "last", "migrations",
  "evaluations"}`` (:func:`island_state_to_dict`).

This module is the only codec: ``genome.py`` and ``island.py`` know no file
format. Anything malformed raises ``GenomeFormatError`` naming the place and
the problem, never another exception, and within bounded time and memory:
files are read only up to ``MAX_FILE_BYTES``, nesting too deep for the JSON
parser is refused, and layouts and genomes have the
documented bounds ``MAX_INPUTS``, ``MAX_OUTPUTS``, ``MAX_ID_SPACE``,
``MAX_NODES`` and ``MAX_LINKS`` (ours; docs/design.md "Genome"). A load either
returns everything or nothing. Writes are atomic (:func:`atomic_write_bytes`,
the one atomic-write helper of the package).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import re
import reprlib
import tempfile
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from swarmevo.genome import Genome, MutationParams, NeuronLayout
from swarmevo.island import (
    FitnessRecord,
    Island,
    IslandParams,
    IslandState,
    OffspringInfo,
    PendingOffspring,
)

__all__ = [
    "GENOME_FORMAT",
    "ISLAND_FORMAT",
    "MAX_FILE_BYTES",
    "MAX_ID_SPACE",
    "MAX_INPUTS",
    "MAX_LINKS",
    "MAX_NODES",
    "MAX_OUTPUTS",
    "POPULATION_FORMAT",
    "GenomeFormatError",
    "Member",
    "Population",
    "genome_from_dict",
    "genome_to_dict",
    "island_state_from_dict",
    "island_state_to_dict",
    "load_genome",
    "load_population",
    "population_from_dict",
    "population_to_dict",
    "read_document",
    "record_from_dict",
    "record_to_dict",
    "save_genome",
    "save_population",
]

GENOME_FORMAT = "swarmevo-genome"
POPULATION_FORMAT = "swarmevo-population"
ISLAND_FORMAT = "swarmevo-island"
VERSION = 1
_MAX_ID = 2**31 - 1
# Bounds of what a file may declare (ours; docs/design.md "Genome"). The paper's
# robots have 12 inputs, 2 outputs and genomes of a few hundred genes; these
# bounds are far above that and keep loading, networks and drawings of any
# accepted file to seconds and megabytes.
MAX_INPUTS = 256
MAX_OUTPUTS = 256
MAX_ID_SPACE = 1_000_000
MAX_NODES = 10_000  # node genes of one genome
MAX_LINKS = 100_000  # link genes of one genome
MAX_FILE_BYTES = 256 << 20  # a genome or population file (256 MiB; real ones are < 10 MB)


class GenomeFormatError(ValueError):
    """A genome, population or island document is malformed, truncated or of a wrong version."""


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother, _REPR.maxlong = 2, 40, 40, 40
_REPR.maxlist = _REPR.maxdict = 4


def _short(value: Any) -> str:
    """A bounded repr for messages (a hostile value may be huge or deeply nested)."""
    return _REPR.repr(value)


def _fail(where: str, message: str) -> GenomeFormatError:
    return GenomeFormatError(f"{where}: {message}" if where else message)


def _join(where: str, part: str) -> str:
    return f"{where}: {part}" if where else part


def _dict(value: Any, where: str, required: Sequence[str]) -> dict:
    if not isinstance(value, dict):
        raise _fail(where, f"expected an object, got {type(value).__name__}")
    missing = [k for k in required if k not in value]
    if missing:
        raise _fail(where, f"missing field {_short(missing[0])}")
    return value


def _list(value: Any, where: str) -> list:
    if not isinstance(value, list):
        raise _fail(where, f"expected a list, got {type(value).__name__}")
    return value


def _header(d: Any, fmt: str, where: str) -> dict:
    d = _dict(d, where, ("format", "version"))
    if d["format"] != fmt:
        raise _fail(where, f"format is {_short(d['format'])}, expected {fmt!r}")
    version = d["version"]
    if isinstance(version, bool) or not isinstance(version, int):
        raise _fail(where, f"version {_short(version)} is not an integer")
    if version != VERSION:
        raise _fail(where, f"version {version} is not supported (this reads version {VERSION})")
    return d


def _int(value: Any, where: str, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _fail(where, f"{what} is not an integer: {_short(value)}")
    if not 0 <= value <= _MAX_ID:
        raise _fail(where, f"{what} {_short(value)} is out of range")
    return value


def _num(value: Any, where: str, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(where, f"{what} is not a number: {_short(value)}")
    try:
        value = float(value)
    except OverflowError:  # an integer of hundreds of digits
        raise _fail(where, f"{what} is out of range") from None
    if not math.isfinite(value):
        raise _fail(where, f"{what} is not a finite number")
    return value


def _bounded(items: list, limit: int, where: str, what: str) -> list:
    if len(items) > limit:
        raise _fail(where, f"{len(items)} {what}, more than the {limit} a genome may have")
    return items


# -- genomes ----------------------------------------------------------------
def genome_to_dict(genome: Genome) -> dict[str, Any]:
    """Plain data; floats round-trip exactly through JSON (shortest repr)."""
    return {
        "format": GENOME_FORMAT,
        "version": VERSION,
        "nodes": [list(g) for g in genome.nodes],
        "links": [list(g) for g in genome.links],
    }


def genome_from_dict(data: Any, layout: NeuronLayout | None = None, where: str = "",
                     parallel_links: bool = False) -> Genome:
    """Validated inverse of ``genome_to_dict`` (ids, values, uniqueness, layout);
    ``parallel_links`` accepts repeated link pairs (docs/spec.md §1)."""
    d = _header(data, GENOME_FORMAT, where)
    d = _dict(d, where, ("nodes", "links"))
    nodes = _bounded(_list(d["nodes"], _join(where, "nodes")), MAX_NODES, where, "node genes")
    links = _bounded(_list(d["links"], _join(where, "links")), MAX_LINKS, where, "link genes")
    ids, bias = np.empty(len(nodes), np.int64), np.empty(len(nodes))
    for i, gene in enumerate(nodes):
        w = _join(where, f"node {i}")
        if not isinstance(gene, list) or len(gene) != 2:
            raise _fail(w, "expected [id, bias]")
        ids[i] = _int(gene[0], w, "id")
        bias[i] = _num(gene[1], w, "bias")
    src, dst = np.empty(len(links), np.int64), np.empty(len(links), np.int64)
    weight = np.empty(len(links))
    for i, gene in enumerate(links):
        w = _join(where, f"link {i}")
        if not isinstance(gene, list) or len(gene) != 3:
            raise _fail(w, "expected [src, dst, weight]")
        src[i] = _int(gene[0], w, "src")
        dst[i] = _int(gene[1], w, "dst")
        weight[i] = _num(gene[2], w, "weight")
    try:
        return Genome.from_arrays(ids, bias, src, dst, weight, layout=layout,
                                  parallel_links=parallel_links)
    except ValueError as e:
        raise _fail(where, str(e)) from None


def record_to_dict(record: FitnessRecord) -> dict[str, float]:
    return {
        "own_score": record.own_score,
        "offspring_weight_sum": record.offspring_weight_sum,
        "offspring_score_sum": record.offspring_score_sum,
    }


def record_from_dict(data: Any, where: str = "") -> FitnessRecord:
    names = ("own_score", "offspring_weight_sum", "offspring_score_sum")
    d = _dict(data, where, names)
    values = [_num(d[k], where, k) for k in names]
    if values[1] < 0:
        raise _fail(where, "offspring_weight_sum is negative")
    return FitnessRecord(*values)


def layout_to_dict(layout: NeuronLayout) -> dict[str, int]:
    return {"n_inputs": layout.n_inputs, "n_outputs": layout.n_outputs,
            "id_space": layout.id_space}


def layout_from_dict(data: Any, where: str = "") -> NeuronLayout:
    """A validated layout inside the file bounds (``MAX_INPUTS``, ``MAX_OUTPUTS``,
    ``MAX_ID_SPACE``)."""
    names = ("n_inputs", "n_outputs", "id_space")
    d = _dict(data, where, names)
    values = [_int(d[k], where, k) for k in names]
    for name, value, limit in zip(names, values, (MAX_INPUTS, MAX_OUTPUTS, MAX_ID_SPACE),
                                  strict=True):
        if value > limit:
            raise _fail(where, f"{name} {value} is above the limit of {limit}")
    try:
        return NeuronLayout(*values)
    except ValueError as e:
        raise _fail(where, str(e)) from None


# -- island state (checkpoints) -------------------------------------------------
def _plain(value: Any) -> Any:
    """Generator state as JSON-able data (arrays become lists)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.integer):
        return int(value)
    return value


def island_state_to_dict(island: Island) -> dict[str, Any]:
    """Everything of an island (``Island.state()``), generator state and pending
    offspring included, as JSON-able data: :func:`island_state_from_dict`
    continues bit-identically (floats round-trip exactly through JSON)."""
    st = island.state()
    pending = st.pending
    return {
        "format": ISLAND_FORMAT,
        "version": VERSION,
        "params": st.params.to_dict(),
        "members": [{"genome": genome_to_dict(g), "record": record_to_dict(r), "serial": s}
                    for g, r, s in st.members],
        "next_serial": st.next_serial,
        "generator": _plain(st.generator),
        "pending": None if pending is None else {
            "genome": genome_to_dict(pending.genome),
            "parent_serials": list(pending.parent_serials),
            "weight": pending.weight,
            "info": dataclasses.asdict(pending.info),
        },
        "last": None if st.last is None else dataclasses.asdict(st.last),
        "migrations": st.migrations,
        "evaluations": st.evaluations,
    }


def _info(data: Any, where: str) -> OffspringInfo:
    names = [f.name for f in dataclasses.fields(OffspringInfo)]
    d = _dict(data, where, names[:4])
    unknown = [k for k in d if k not in names]
    if unknown:
        raise _fail(where, f"unknown field {_short(unknown[0])}")
    if not isinstance(d["recombinant"], bool):
        raise _fail(where, "recombinant is not true or false")
    for k in ("parent", "mate", "replaced"):
        if d.get(k) is not None:
            _int(d[k], where, k)
    for k in ("mate_similarity", "score"):
        if d.get(k) is not None:
            _num(d[k], where, k)
    return OffspringInfo(**d)


def island_state_from_dict(data: Any, where: str = "island") -> Island:
    """Validated inverse of :func:`island_state_to_dict`; raises only ``GenomeFormatError``."""
    d = _header(data, ISLAND_FORMAT, where)
    d = _dict(d, where, ("params", "members", "next_serial", "generator", "pending", "last",
                         "migrations", "evaluations"))
    try:
        raw = _dict(d["params"], _join(where, "params"), ("mutation", "layout"))
        layout = layout_from_dict(raw["layout"], _join(where, "params: layout"))
        mutation = _dict(raw["mutation"], _join(where, "params: mutation"), ())
        params = IslandParams.from_dict({**raw, "layout": dataclasses.asdict(layout),
                                         "mutation": dict(mutation)})
        if not isinstance(params.mutation, MutationParams):
            raise TypeError("mutation is not MutationParams")
        parallel = bool(getattr(params.mutation, "parallel_links", False))
        members = []
        for k, m in enumerate(_list(d["members"], _join(where, "members"))):
            w = _join(where, f"member {k}")
            m = _dict(m, w, ("genome", "record", "serial"))
            members.append((genome_from_dict(m["genome"], params.layout, w, parallel),
                            record_from_dict(m["record"], _join(w, "record")), m["serial"]))
        pend = d["pending"]
        pending = None
        if pend is not None:
            w = _join(where, "pending")
            pend = _dict(pend, w, ("genome", "parent_serials", "weight", "info"))
            pending = PendingOffspring(
                genome_from_dict(pend["genome"], params.layout, w, parallel),
                tuple(_list(pend["parent_serials"], _join(w, "parent_serials"))),
                pend["weight"], _info(pend["info"], _join(w, "info")))
        last = None if d["last"] is None else _info(d["last"], _join(where, "last"))
        return Island.from_state(IslandState(
            params=params, members=tuple(members), next_serial=d["next_serial"],
            generator=d["generator"], pending=pending, last=last,
            migrations=d["migrations"], evaluations=d["evaluations"]))
    except GenomeFormatError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError, IndexError, OverflowError) as e:
        raise _fail(where, f"malformed island state ({type(e).__name__}: {e})") from None


# -- files ------------------------------------------------------------------
TMP_MARK = ".tmp-"  # in the name of every temporary file of an atomic write
_umask_lock = threading.Lock()


@functools.cache
def _umask() -> int:
    """The process umask, read once, when the first file is written.

    ``os.umask`` can only be read by setting it, which would change it for a
    moment for every thread of the process; Linux shows it in
    ``/proc/self/status``, which is read instead. Elsewhere it is set and put
    back once, under a lock, at the first write (never at import).
    """
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            found = re.search(r"^Umask:\s*([0-7]+)", fh.read(), re.MULTILINE)
        if found:
            return int(found.group(1), 8)
    except OSError:
        pass
    with _umask_lock:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def _replace(src: str, dst: Path) -> None:
    """The commit point of every write (a seam the kill-during-write test uses)."""
    os.replace(src, dst)


def _sync_dir(folder: Path) -> None:
    # The rename itself survives a power cut only once the folder is on disk.
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # not possible everywhere (Windows): the rename is still atomic
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` so that ``path`` is either the old file or the new one.

    A temporary file in the same folder (name ``.<name>.tmp-XXXX``), flushed
    to disk, then renamed over the target (``os.replace`` is atomic on POSIX
    and Windows) and the folder synced. Parent folders are made. The file gets
    the usual umask permissions, not mkstemp's private 0600.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}{TMP_MARK}", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            os.fchmod(fh.fileno(), 0o666 & ~_umask())
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        _replace(tmp, path)
        _sync_dir(path.parent)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _write_json(path: str | os.PathLike, data: Any) -> None:
    atomic_write_bytes(path, json.dumps(data, allow_nan=False, separators=(",", ":"))
                       .encode("utf-8"))


def parse_json(text: str, where: str) -> Any:
    """``json.loads`` that fails only with ``GenomeFormatError`` (truncation, bad
    syntax, nesting deeper than the formats have, integers too long to read)."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise _fail(where, f"not valid JSON (truncated?): {e}") from None
    except MemoryError:
        raise _fail(where, "too large to load") from None
    except RecursionError:
        raise _fail(where, "JSON nested too deeply") from None
    except ValueError as e:  # e.g. an integer of more than 4300 digits
        raise _fail(where, f"not readable JSON: {e}") from None


def read_document(path: str | os.PathLike, where: str) -> Any:
    """The JSON document in ``path``; fails only with ``GenomeFormatError``
    (missing, unreadable, too large, not UTF-8, not JSON, nested too deeply)."""
    try:
        if os.path.exists(path) and not os.path.isdir(path) and not os.path.isfile(path):
            raise _fail(where, "not a regular file")  # a FIFO or device would block or never end
        with open(path, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise _fail(where, "no such file") from None
    except IsADirectoryError:
        raise _fail(where, "is a folder, not a file") from None
    except OSError as e:
        raise _fail(where, f"cannot be read ({e.strerror or e})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise _fail(where, f"larger than {MAX_FILE_BYTES} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise _fail(where, "not UTF-8 text") from None
    return parse_json(text, where)


def save_genome(path: str | os.PathLike, genome: Genome) -> None:
    _write_json(path, genome_to_dict(genome))


def load_genome(path: str | os.PathLike, layout: NeuronLayout | None = None) -> Genome:
    where = f"genome file {path}"
    return genome_from_dict(read_document(path, where), layout, where)


# -- populations ------------------------------------------------------------
class Member(NamedTuple):
    genome: Genome
    record: FitnessRecord


@dataclass(frozen=True)
class Population:
    """A loaded population file: island ``i`` is ``islands[i]``, a tuple of members."""

    islands: tuple[tuple[Member, ...], ...]
    layout: NeuronLayout = field(default_factory=NeuronLayout)
    metadata: dict[str, Any] = field(default_factory=dict)

    def genomes(self, i: int) -> list[Genome]:
        return [m.genome for m in self.islands[i]]

    def records(self, i: int) -> list[FitnessRecord]:
        return [m.record for m in self.islands[i]]


IslandLike = Island | Sequence[Member] | Sequence[tuple[Genome, FitnessRecord]]


def _members(island: IslandLike) -> list[tuple[Genome, FitnessRecord]]:
    if isinstance(island, Island):
        return list(zip(island.population, island.records, strict=True))
    return [(g, r) for g, r in island]


def population_to_dict(islands: Sequence[IslandLike], metadata: dict[str, Any] | None = None,
                       layout: NeuronLayout | None = None) -> dict[str, Any]:
    """``islands``: Island objects or sequences of (genome, record) pairs."""
    if layout is None:
        found = [i.params.layout for i in islands if isinstance(i, Island)]
        layout = found[0] if found else NeuronLayout()
    return {
        "format": POPULATION_FORMAT,
        "version": VERSION,
        "layout": layout_to_dict(layout),
        "metadata": dict(metadata or {}),
        "islands": [[{"genome": genome_to_dict(g), "record": record_to_dict(r)}
                     for g, r in _members(island)] for island in islands],
    }


def population_from_dict(data: Any, layout: NeuronLayout | None = None,
                         where: str = "", parallel_links: bool = False) -> Population:
    """Validated inverse of ``population_to_dict``; ``layout``, if given, must match;
    ``parallel_links`` accepts repeated link pairs (docs/spec.md §1)."""
    d = _header(data, POPULATION_FORMAT, where)
    d = _dict(d, where, ("layout", "islands"))
    file_layout = layout_from_dict(d["layout"], _join(where, "layout"))
    if layout is not None and layout != file_layout:
        raise _fail(where, f"layout {file_layout} differs from the expected {layout}")
    metadata = d.get("metadata", {})
    if not isinstance(metadata, dict):
        raise _fail(where, "metadata is not an object")
    islands = []
    for i, island in enumerate(_list(d["islands"], _join(where, "islands"))):
        members = []
        for k, m in enumerate(_list(island, _join(where, f"island {i}"))):
            w = _join(where, f"island {i} member {k}")
            m = _dict(m, w, ("genome", "record"))
            members.append(Member(genome_from_dict(m["genome"], file_layout, w, parallel_links),
                                  record_from_dict(m["record"], _join(w, "record"))))
        islands.append(tuple(members))
    return Population(tuple(islands), file_layout, metadata)


def save_population(path: str | os.PathLike, islands: Sequence[IslandLike],
                    metadata: dict[str, Any] | None = None,
                    layout: NeuronLayout | None = None) -> None:
    _write_json(path, population_to_dict(islands, metadata, layout))


def load_population(path: str | os.PathLike, layout: NeuronLayout | None = None) -> Population:
    where = f"population file {path}"
    return population_from_dict(read_document(path, where), layout, where)
