"""Versioned genome and population files (SPEC 1, 3; docs/design.md "Genome").

Formats (JSON):

- genome: ``{"format": "swarmevo-genome", "version": 1, "nodes": [[id, bias], ...],
  "links": [[src, dst, weight], ...]}``
- population: ``{"format": "swarmevo-population", "version": 1, "layout":
  {"n_inputs", "n_outputs", "id_space"}, "metadata": {...}, "islands": [[{"genome":
  <genome>, "record": {"own_score", "offspring_weight_sum", "offspring_score_sum"}},
  ...], ...]}``

Anything malformed raises ``GenomeFormatError`` naming the place and the
problem; a load either returns everything or nothing. Writes are atomic.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from swarmevo.genome import Genome, NeuronLayout
from swarmevo.island import FitnessRecord, Island

__all__ = [
    "GENOME_FORMAT",
    "POPULATION_FORMAT",
    "GenomeFormatError",
    "Member",
    "Population",
    "genome_from_dict",
    "genome_to_dict",
    "load_genome",
    "load_population",
    "population_from_dict",
    "population_to_dict",
    "record_from_dict",
    "record_to_dict",
    "save_genome",
    "save_population",
]

GENOME_FORMAT = "swarmevo-genome"
POPULATION_FORMAT = "swarmevo-population"
VERSION = 1
_MAX_ID = 2**31 - 1
# mkstemp makes private (0600) files; saved files get the usual umask permissions.
_UMASK = os.umask(0o022)
os.umask(_UMASK)


class GenomeFormatError(ValueError):
    """A genome, population or island document is malformed, truncated or of a wrong version."""


def _fail(where: str, message: str) -> GenomeFormatError:
    return GenomeFormatError(f"{where}: {message}" if where else message)


def _join(where: str, part: str) -> str:
    return f"{where}: {part}" if where else part


def _dict(value: Any, where: str, required: Sequence[str]) -> dict:
    if not isinstance(value, dict):
        raise _fail(where, f"expected an object, got {type(value).__name__}")
    missing = [k for k in required if k not in value]
    if missing:
        raise _fail(where, f"missing field {missing[0]!r}")
    return value


def _list(value: Any, where: str) -> list:
    if not isinstance(value, list):
        raise _fail(where, f"expected a list, got {type(value).__name__}")
    return value


def _header(d: Any, fmt: str, where: str) -> dict:
    d = _dict(d, where, ("format", "version"))
    if d["format"] != fmt:
        raise _fail(where, f"format is {d['format']!r}, expected {fmt!r}")
    version = d["version"]
    if isinstance(version, bool) or not isinstance(version, int):
        raise _fail(where, f"version {version!r} is not an integer")
    if version != VERSION:
        raise _fail(where, f"version {version} is not supported (this reads version {VERSION})")
    return d


def _int(value: Any, where: str, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _fail(where, f"{what} is not an integer: {value!r}")
    if not 0 <= value <= _MAX_ID:
        raise _fail(where, f"{what} {value} is out of range")
    return value


def _num(value: Any, where: str, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(where, f"{what} is not a number: {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise _fail(where, f"{what} is not a finite number")
    return value


# -- genomes ----------------------------------------------------------------
def genome_to_dict(genome: Genome) -> dict[str, Any]:
    """Plain data; floats round-trip exactly through JSON (shortest repr)."""
    return {
        "format": GENOME_FORMAT,
        "version": VERSION,
        "nodes": [list(g) for g in genome.nodes],
        "links": [list(g) for g in genome.links],
    }


def genome_from_dict(data: Any, layout: NeuronLayout | None = None, where: str = "") -> Genome:
    """Validated inverse of ``genome_to_dict`` (ids, values, uniqueness, layout)."""
    d = _header(data, GENOME_FORMAT, where)
    d = _dict(d, where, ("nodes", "links"))
    nodes = _list(d["nodes"], _join(where, "nodes"))
    links = _list(d["links"], _join(where, "links"))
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
        return Genome.from_arrays(ids, bias, src, dst, weight, layout=layout)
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
    names = ("n_inputs", "n_outputs", "id_space")
    d = _dict(data, where, names)
    try:
        return NeuronLayout(*(_int(d[k], where, k) for k in names))
    except ValueError as e:
        raise _fail(where, str(e)) from None


# -- files ------------------------------------------------------------------
def _write_json(path: str | os.PathLike, data: Any) -> None:
    """Write atomically: a temporary file in the same folder, then ``os.replace``."""
    path = Path(path)
    text = json.dumps(data, allow_nan=False, separators=(",", ":"))
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            os.fchmod(f.fileno(), 0o666 & ~_UMASK)
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _read_json(path: str | os.PathLike, where: str) -> Any:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise _fail(where, "not UTF-8 text") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise _fail(where, f"not valid JSON (truncated?): {e}") from None


def save_genome(path: str | os.PathLike, genome: Genome) -> None:
    _write_json(path, genome_to_dict(genome))


def load_genome(path: str | os.PathLike, layout: NeuronLayout | None = None) -> Genome:
    where = f"genome file {path}"
    return genome_from_dict(_read_json(path, where), layout, where)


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
                         where: str = "") -> Population:
    """Validated inverse of ``population_to_dict``; ``layout``, if given, must match."""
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
            members.append(Member(genome_from_dict(m["genome"], file_layout, w),
                                  record_from_dict(m["record"], _join(w, "record"))))
        islands.append(tuple(members))
    return Population(tuple(islands), file_layout, metadata)


def save_population(path: str | os.PathLike, islands: Sequence[IslandLike],
                    metadata: dict[str, Any] | None = None,
                    layout: NeuronLayout | None = None) -> None:
    _write_json(path, population_to_dict(islands, metadata, layout))


def load_population(path: str | os.PathLike, layout: NeuronLayout | None = None) -> Population:
    where = f"population file {path}"
    return population_from_dict(_read_json(path, where), layout, where)
