"""From a document's model to values, with one line naming the place of a fault.

The shared core of the codecs (:mod:`swarmevo.io.genomes`, :mod:`swarmevo.io.robots`):
a document is validated by its pydantic model (:mod:`swarmevo.io.schema`), a
complaint becomes one :class:`~swarmevo.errors.GenomeFormatError` line ("island 2
member 1: link 17: ..."), and the model's fields become genomes, records and
layouts.
"""

from __future__ import annotations

import reprlib
from typing import Any

from swarmevo.algorithms.base import FitnessRecord
from swarmevo.errors import GenomeFormatError
from swarmevo.genome import Genome, NeuronLayout
from swarmevo.io import schema

__all__ = ["VERSION", "fail", "genome_value", "join", "layout_value", "record_value", "short", "validate"]

#: the version of every document format this release reads and writes
VERSION = 1

_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother, _REPR.maxlong = 2, 40, 40, 40
_REPR.maxlist = _REPR.maxdict = 4


def short(value: Any) -> str:
    """A bounded repr for messages (a hostile value may be huge or deeply nested)."""
    return _REPR.repr(value)


def fail(where: str, message: str) -> GenomeFormatError:
    return GenomeFormatError(f"{where}: {message}" if where else message)


def join(where: str, part: str) -> str:
    return f"{where}: {part}" if where else part


# -- from a model's complaint to one line naming the place ------------------------
_GENES = {"nodes": ("node", ("id", "bias"), "[id, bias]"),
          "links": ("link", ("src", "dst", "weight"), "[src, dst, weight]")}
# containers whose name is not part of the place (a member's genome is the member)
_SILENT = frozenset({"genome"})


def _place(loc: tuple) -> tuple[list[str], str | None, str | None]:
    """The places of a pydantic location as this module has always named them
    ("island 2 member 1", "link 17"), the scalar field at its end if any, and
    the gene shape when the location is inside one gene."""
    places: list[str] = []
    what: str | None = None
    shape: str | None = None
    i = 0
    while i < len(loc):
        part = loc[i]
        nxt = loc[i + 1] if i + 1 < len(loc) else None
        if part in _GENES and isinstance(nxt, int):
            word, names, shape = _GENES[part]
            places.append(f"{word} {nxt}")
            if i + 2 < len(loc):
                what = names[loc[i + 2]] if isinstance(loc[i + 2], int) else str(loc[i + 2])
            break
        if part == "islands" and isinstance(nxt, int):
            member = loc[i + 2] if i + 2 < len(loc) and isinstance(loc[i + 2], int) else None
            places.append(f"island {nxt}" + ("" if member is None else f" member {member}"))
            i += 2 if member is None else 3
            continue
        if part == "members" and isinstance(nxt, int):
            places.append(f"member {nxt}")
            i += 2
            continue
        if i == len(loc) - 1 and part not in ("record", "layout", "pending", "info", "last",
                                                "params", "members", "islands", "nodes",
                                                "links", "generator", "genome"):
            what = str(part)
        elif part not in _SILENT:
            places.append(str(part))
        i += 1
    return places, what, shape


def _message(e: dict[str, Any], what: str | None, shape: str | None) -> str:
    kind, value, ctx = e["type"], e.get("input"), e.get("ctx") or {}
    got = type(value).__name__
    if shape is not None and (what is None or kind == "missing"):
        return f"expected {shape}"  # a gene of the wrong length or not a list
    if what == "format" and kind == "literal_error":
        return f"format is {short(value)}, expected {ctx.get('expected', '')}"
    if what == "version":
        if kind == "int_type":
            return f"version {short(value)} is not an integer"
        return f"version {short(value)} is not supported (this reads version {VERSION})"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return f"{what} is not an object" if what else f"expected an object, got {got}"
    if kind == "list_type":
        return f"expected a list, got {got}"
    if kind == "too_long":
        limit = ctx.get("max_length")
        return f"{len(value)} {what} genes, more than the {limit} a genome may have"
    if kind == "int_type":
        return f"{what} is not an integer: {short(value)}"
    if kind in ("greater_than_equal", "less_than_equal"):
        if isinstance(ctx.get("ge"), float):
            return f"{what} is negative"
        if kind == "greater_than_equal" and ctx.get("ge", 0) > 0:
            return f"{what} {short(value)} is below the minimum of {ctx['ge']}"
        bound = ctx.get("le")
        if kind == "less_than_equal" and bound in (schema.MAX_INPUTS, schema.MAX_OUTPUTS,
                                                   schema.MAX_ID_SPACE):
            return f"{what} {value} is above the limit of {bound}"
        return f"{what} {short(value)} is out of range"
    if kind == "float_type":
        if isinstance(value, int) and not isinstance(value, bool):
            return f"{what} is out of range"  # an integer of hundreds of digits
        return f"{what} is not a number: {short(value)}"
    if kind == "finite_number":
        return f"{what} is not a finite number"
    if kind == "bool_type":
        return f"{what} is not true or false"
    return f"{what}: {e.get('msg', 'invalid')}" if what else str(e.get("msg", "invalid"))


def _problem(err: schema.ValidationError, where: str) -> GenomeFormatError:
    e = schema.first_error(err)
    loc = tuple(e.get("loc", ()))
    if e["type"] in ("missing", "extra_forbidden") and not (
            len(loc) >= 3 and loc[-3] in _GENES):  # a gene is a list: "expected [...]"
        places, _, _ = _place(loc[:-1] + ("",))
        word = "missing field" if e["type"] == "missing" else "unknown field"
        return fail(": ".join(p for p in (where, *places) if p), f"{word} {short(loc[-1])}")
    if e["type"] == "too_long" and loc and loc[-1] in _GENES:
        places, _, _ = _place(loc[:-1])
        return fail(": ".join(p for p in (where, *places) if p),
                     _message(e, _GENES[loc[-1]][0], None))
    places, what, shape = _place(loc)
    if e["type"] == "list_type" and what is not None:
        places, what = [*places, what], None  # "islands: expected a list"
    return fail(": ".join(p for p in (where, *places) if p), _message(e, what, shape))


def validate(model: type[schema.ModelT], data: Any, where: str) -> schema.ModelT:
    try:
        return model.model_validate(data)
    except schema.ValidationError as err:
        raise _problem(err, where) from None
    except RecursionError:  # nesting deeper than any format has
        raise fail(where, "nested too deeply") from None


def genome_value(doc: schema.GenomeDoc, layout: NeuronLayout | None, where: str,
            parallel_links: bool) -> Genome:
    try:
        return Genome.from_arrays(*doc.columns(), layout=layout, parallel_links=parallel_links)
    except ValueError as e:  # duplicates, links into inputs: docs/spec.md §1.1
        raise fail(where, str(e)) from None


def record_value(doc: schema.RecordDoc, where: str) -> FitnessRecord:
    try:
        return FitnessRecord(doc.own_score, doc.offspring_weight_sum, doc.offspring_score_sum)
    except ValueError as e:
        raise fail(where, str(e)) from None


def layout_value(doc: schema.LayoutDoc, where: str) -> NeuronLayout:
    try:
        return NeuronLayout(doc.n_inputs, doc.n_outputs, doc.id_space)
    except ValueError as e:
        raise fail(where, str(e)) from None
