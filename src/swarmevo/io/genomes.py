"""Versioned genome and population files (docs/spec.md §1, 3; docs/design.md "Genome").

Formats (JSON):

- genome: ``{"format": "swarmevo-genome", "version": 1, "nodes": [[id, bias], ...],
  "links": [[src, dst, weight], ...]}``
- population: ``{"format": "swarmevo-population", "version": 1, "layout":
  {"n_inputs", "n_outputs", "id_space"}, "metadata": {...}, "islands": [[{"genome":
  <genome>, "record": {"own_score", "offspring_weight_sum", "offspring_score_sum"}},
  ...], ...]}``

The shapes and bounds are the models of :mod:`swarmevo.io.schema` (``GenomeDoc``,
``PopulationDoc``; the migration wire shares their genes and records). Anything
malformed raises ``GenomeFormatError`` naming the place and the problem in one
line, never another exception, and within bounded time and memory; a load
either returns everything or nothing.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from swarmevo.algorithms.base import FitnessRecord
from swarmevo.algorithms.island import Island
from swarmevo.genome import Genome, NeuronLayout
from swarmevo.io import schema
from swarmevo.io.codec import (
    VERSION,
    fail,
    genome_value,
    join,
    layout_value,
    record_value,
    validate,
)
from swarmevo.io.files import read_document, write_json

__all__ = ["GENOME_FORMAT", "POPULATION_FORMAT", "VERSION", "Member", "Population",
           "genome_from_dict", "genome_to_dict", "layout_from_dict", "layout_to_dict",
           "load_genome", "load_population", "population_from_dict", "population_to_dict",
           "record_from_dict", "record_to_dict", "save_genome", "save_population"]

GENOME_FORMAT = "swarmevo-genome"
POPULATION_FORMAT = "swarmevo-population"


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
    """Validated inverse of ``genome_to_dict`` (:class:`schema.GenomeDoc`, then
    uniqueness and layout); ``parallel_links`` accepts repeated link pairs
    (docs/spec.md §1.1)."""
    return genome_value(validate(schema.GenomeDoc, data, where), layout, where, parallel_links)


def record_to_dict(record: FitnessRecord) -> dict[str, float]:
    return {
        "own_score": record.own_score,
        "offspring_weight_sum": record.offspring_weight_sum,
        "offspring_score_sum": record.offspring_score_sum,
    }


def record_from_dict(data: Any, where: str = "") -> FitnessRecord:
    """Validated inverse of ``record_to_dict`` (:class:`schema.RecordDoc`)."""
    return record_value(validate(schema.RecordDoc, data, where), where)


def layout_to_dict(layout: NeuronLayout) -> dict[str, int]:
    return {"n_inputs": layout.n_inputs, "n_outputs": layout.n_outputs,
            "id_space": layout.id_space}


def layout_from_dict(data: Any, where: str = "") -> NeuronLayout:
    """A validated layout inside the file bounds (``MAX_INPUTS``, ``MAX_OUTPUTS``,
    ``MAX_ID_SPACE``)."""
    return layout_value(validate(schema.LayoutDoc, data, where), where)


def save_genome(path: str | os.PathLike, genome: Genome) -> None:
    write_json(path, genome_to_dict(genome))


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
    if isinstance(island, Island) or (hasattr(island, "population")
                                      and hasattr(island, "records")):
        # an island, or a baseline robot (its members and their scores as records)
        return list(zip(island.population, island.records, strict=True))
    return [(g, r) for g, r in island]


def _member_dicts(island: IslandLike) -> list[dict[str, Any]]:
    out = [{"genome": genome_to_dict(g), "record": record_to_dict(r)}
           for g, r in _members(island)]
    desired = getattr(island, "desired", None) if isinstance(island, Island) else None
    for d, m in zip(out, desired or (), strict=False):
        d["desired"] = m  # only islands that keep one (docs/spec.md §6.3)
    return out


def desired_from_dict(data: Any, where: str = "") -> list[list[float] | None]:
    """Per island of a population document its members' desired mate similarities,
    or None for an island whose members carry none (docs/spec.md §6.3)."""
    doc = validate(schema.PopulationDoc, data, where)
    out: list[list[float] | None] = []
    for i, island in enumerate(doc.islands):
        values = [m.desired for m in island]
        if all(v is None for v in values):
            out.append(None)
        elif any(v is None for v in values):
            raise fail(join(where, f"island {i}"), "some members have a desired mate "
                       "similarity and some have none")
        else:
            out.append(values)
    return out


def population_to_dict(islands: Sequence[IslandLike], metadata: dict[str, Any] | None = None,
                       layout: NeuronLayout | None = None) -> dict[str, Any]:
    """``islands``: Island objects or sequences of (genome, record) pairs. Members
    of an island with per-genome desired mate similarities carry ``desired``."""
    if layout is None:
        found = [i.params.layout for i in islands if isinstance(i, Island)]
        layout = found[0] if found else NeuronLayout()
    return {
        "format": POPULATION_FORMAT,
        "version": VERSION,
        "layout": layout_to_dict(layout),
        "metadata": dict(metadata or {}),
        "islands": [_member_dicts(island) for island in islands],
    }


def population_from_dict(data: Any, layout: NeuronLayout | None = None,
                         where: str = "", parallel_links: bool = False) -> Population:
    """Validated inverse of ``population_to_dict`` (:class:`schema.PopulationDoc`);
    ``layout``, if given, must match; ``parallel_links`` accepts repeated link
    pairs (docs/spec.md §1.1)."""
    doc = validate(schema.PopulationDoc, data, where)
    file_layout = layout_value(doc.layout, join(where, "layout"))
    if layout is not None and layout != file_layout:
        raise fail(where, f"layout {file_layout} differs from the expected {layout}")
    islands = []
    for i, island in enumerate(doc.islands):
        members = []
        for k, m in enumerate(island):
            w = join(where, f"island {i} member {k}")
            members.append(Member(genome_value(m.genome, file_layout, w, parallel_links),
                                  record_value(m.record, join(w, "record"))))
        islands.append(tuple(members))
    return Population(tuple(islands), file_layout, dict(doc.metadata))


def save_population(path: str | os.PathLike, islands: Sequence[IslandLike],
                    metadata: dict[str, Any] | None = None,
                    layout: NeuronLayout | None = None) -> None:
    write_json(path, population_to_dict(islands, metadata, layout))


def load_population(path: str | os.PathLike, layout: NeuronLayout | None = None) -> Population:
    where = f"population file {path}"
    return population_from_dict(read_document(path, where), layout, where)
