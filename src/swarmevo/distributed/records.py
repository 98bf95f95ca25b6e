"""Fitness records on the wire (docs/spec.md §3: a migrant travels "with its fitness record").

The record is the island's ``FitnessRecord`` (Formula 2 state: a member's own
score and its offspring sums). It is written as a msgpack map of its fields,
so the wire follows the island's definition instead of copying it; the
receiver rebuilds it with the island's own constructor, which keeps its own
invariants. Field values are numbers: integers stay integers, floats go out
as float 64.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

__all__ = ["record_fields", "record_from_wire", "record_to_wire"]

_MAX_FIELDS = 16


def _record_type() -> type:
    # Imported late: the island module imports the genome stack, and the wire
    # decoder must stay importable on its own for tools and tests.
    from swarmevo.island import FitnessRecord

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


def record_from_wire(data: Any, max_abs: float) -> Any:
    """Validated ``FitnessRecord`` from a wire map; raises ValueError."""
    names = record_fields()
    if not isinstance(data, dict) or len(data) > _MAX_FIELDS or set(data) != set(names):
        raise ValueError(f"record must be a map with exactly the keys {list(names)}")
    values: dict[str, int | float] = {}
    for name in names:
        v = data[name]
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ValueError(f"record.{name} must be a number")
        if not math.isfinite(v) or abs(v) > max_abs:
            raise ValueError(f"record.{name} is not finite or too large")
        values[name] = v
    try:
        return _record_type()(**values)
    except (TypeError, ValueError) as e:  # the island's own invariants
        raise ValueError(str(e)) from None
