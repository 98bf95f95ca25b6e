"""Fitness records on the wire (docs/spec.md §3.4: a migrant travels "with its fitness record").

The record is the island's ``FitnessRecord`` (docs/spec.md §3.2, Formula 2
state: a member's own score and its offspring sums). On the wire it is a
msgpack map of its fields, the same :class:`swarmevo.io.schema.RecordDoc` that
population and island files use, so files and wire cannot drift apart; the
receiver rebuilds it with the island's own constructor, which keeps its own
invariants. Floats go out as float 64.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from pydantic import ValidationError

from swarmevo.io.schema import RecordDoc

__all__ = ["record_fields", "record_from_doc", "record_from_wire", "record_problem",
           "record_to_wire"]


def _record_type() -> type:
    # Imported late: the island module imports the genome stack, and the wire
    # decoder must stay importable on its own for tools and tests.
    from swarmevo.algorithms.island import FitnessRecord

    return FitnessRecord


def record_fields() -> tuple[str, ...]:
    """Names of the fields a record carries on the wire, in declaration order."""
    return tuple(f.name for f in dataclasses.fields(_record_type()))


def record_to_wire(record: Any) -> dict[str, int | float]:
    """Plain map of the record's numeric fields."""
    out: dict[str, int | float] = {}
    for name in record_fields():
        value = getattr(record, name)
        if isinstance(value, bool):
            raise ValueError(f"record field {name} is a bool")
        out[name] = int(value) if isinstance(value, int) else float(value)
    return out


def record_problem(error: dict[str, Any], loc: tuple) -> str:
    """One line for a ``RecordDoc`` validation error at ``loc`` (inside the record)."""
    if not loc or error["type"] in ("missing", "extra_forbidden"):
        return f"record must be a map with exactly the keys {list(record_fields())}"
    kind, name = error["type"], loc[0]
    if kind == "finite_number":
        return f"record.{name} is not finite or too large"
    if kind == "greater_than_equal":
        return f"record.{name} is negative"
    return f"record.{name} must be a number"


def record_from_doc(doc: RecordDoc, max_abs: float) -> Any:
    """The ``FitnessRecord`` of a validated record; raises ValueError beyond ``max_abs``
    (a bound of the receiver's ``WireLimits``, so not part of the model)."""
    values = doc.model_dump()
    for name, v in values.items():
        if not math.isfinite(v) or abs(v) > max_abs:
            raise ValueError(f"record.{name} is not finite or too large")
    try:
        return _record_type()(**values)
    except (TypeError, ValueError) as e:  # the island's own invariants
        raise ValueError(str(e)) from None


def record_from_wire(data: Any, max_abs: float) -> Any:
    """Validated ``FitnessRecord`` from a wire map; raises ValueError."""
    try:
        doc = RecordDoc.model_validate(data)
    except ValidationError as err:
        e = err.errors(include_url=False)[0]
        raise ValueError(record_problem(e, tuple(e["loc"]))) from None
    return record_from_doc(doc, max_abs)
