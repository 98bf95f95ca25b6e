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
format. The shapes and bounds of the three documents are the models of
``swarmevo.schema`` (``GenomeDoc``, ``PopulationDoc``, ``IslandDoc``; the
migration wire shares their genes and records). Anything malformed raises
``GenomeFormatError`` naming the place and the problem in one line, never
another exception, and within bounded time and memory: files are read only up
to ``MAX_FILE_BYTES``, nesting too deep for the JSON parser is refused, and
layouts and genomes have the documented bounds ``MAX_INPUTS``,
``MAX_OUTPUTS``, ``MAX_ID_SPACE``, ``MAX_NODES`` and ``MAX_LINKS`` (ours;
docs/design.md "Genome"). A load either returns everything or nothing. Writes are atomic (:func:`atomic_write_bytes`,
the one atomic-write helper of the package).
"""

from __future__ import annotations

import dataclasses
import functools
import json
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

from swarmevo import schema
from swarmevo.genome import Genome, MutationParams, NeuronLayout
from swarmevo.island import (
    FitnessRecord,
    Island,
    IslandParams,
    IslandState,
    OffspringInfo,
    PendingOffspring,
)
from swarmevo.schema import MAX_ID_SPACE, MAX_INPUTS, MAX_LINKS, MAX_NODES, MAX_OUTPUTS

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
    "medea_state_to_dict",
    "mu1_state_to_dict",
    "robot_state_from_dict",
    "robot_state_to_dict",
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
        return f"format is {_short(value)}, expected {ctx.get('expected', '')}"
    if what == "version":
        if kind == "int_type":
            return f"version {_short(value)} is not an integer"
        return f"version {_short(value)} is not supported (this reads version {VERSION})"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return f"{what} is not an object" if what else f"expected an object, got {got}"
    if kind == "list_type":
        return f"expected a list, got {got}"
    if kind == "too_long":
        limit = ctx.get("max_length")
        return f"{len(value)} {what} genes, more than the {limit} a genome may have"
    if kind == "int_type":
        return f"{what} is not an integer: {_short(value)}"
    if kind in ("greater_than_equal", "less_than_equal"):
        if isinstance(ctx.get("ge"), float):
            return f"{what} is negative"
        if kind == "greater_than_equal" and ctx.get("ge", 0) > 0:
            return f"{what} {_short(value)} is below the minimum of {ctx['ge']}"
        bound = ctx.get("le")
        if kind == "less_than_equal" and bound in (schema.MAX_INPUTS, schema.MAX_OUTPUTS,
                                                   schema.MAX_ID_SPACE):
            return f"{what} {value} is above the limit of {bound}"
        return f"{what} {_short(value)} is out of range"
    if kind == "float_type":
        if isinstance(value, int) and not isinstance(value, bool):
            return f"{what} is out of range"  # an integer of hundreds of digits
        return f"{what} is not a number: {_short(value)}"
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
        return _fail(": ".join(p for p in (where, *places) if p), f"{word} {_short(loc[-1])}")
    if e["type"] == "too_long" and loc and loc[-1] in _GENES:
        places, _, _ = _place(loc[:-1])
        return _fail(": ".join(p for p in (where, *places) if p),
                     _message(e, _GENES[loc[-1]][0], None))
    places, what, shape = _place(loc)
    if e["type"] == "list_type" and what is not None:
        places, what = [*places, what], None  # "islands: expected a list"
    return _fail(": ".join(p for p in (where, *places) if p), _message(e, what, shape))


def _validate(model: type[schema.ModelT], data: Any, where: str) -> schema.ModelT:
    try:
        return model.model_validate(data)
    except schema.ValidationError as err:
        raise _problem(err, where) from None
    except RecursionError:  # nesting deeper than any format has
        raise _fail(where, "nested too deeply") from None


def _genome(doc: schema.GenomeDoc, layout: NeuronLayout | None, where: str,
            parallel_links: bool) -> Genome:
    try:
        return Genome.from_arrays(*doc.columns(), layout=layout, parallel_links=parallel_links)
    except ValueError as e:  # duplicates, links into inputs: docs/spec.md §1.1
        raise _fail(where, str(e)) from None


def _record(doc: schema.RecordDoc, where: str) -> FitnessRecord:
    try:
        return FitnessRecord(doc.own_score, doc.offspring_weight_sum, doc.offspring_score_sum)
    except ValueError as e:
        raise _fail(where, str(e)) from None


def _layout(doc: schema.LayoutDoc, where: str) -> NeuronLayout:
    try:
        return NeuronLayout(doc.n_inputs, doc.n_outputs, doc.id_space)
    except ValueError as e:
        raise _fail(where, str(e)) from None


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
    return _genome(_validate(schema.GenomeDoc, data, where), layout, where, parallel_links)


def record_to_dict(record: FitnessRecord) -> dict[str, float]:
    return {
        "own_score": record.own_score,
        "offspring_weight_sum": record.offspring_weight_sum,
        "offspring_score_sum": record.offspring_score_sum,
    }


def record_from_dict(data: Any, where: str = "") -> FitnessRecord:
    """Validated inverse of ``record_to_dict`` (:class:`schema.RecordDoc`)."""
    return _record(_validate(schema.RecordDoc, data, where), where)


def layout_to_dict(layout: NeuronLayout) -> dict[str, int]:
    return {"n_inputs": layout.n_inputs, "n_outputs": layout.n_outputs,
            "id_space": layout.id_space}


def layout_from_dict(data: Any, where: str = "") -> NeuronLayout:
    """A validated layout inside the file bounds (``MAX_INPUTS``, ``MAX_OUTPUTS``,
    ``MAX_ID_SPACE``)."""
    return _layout(_validate(schema.LayoutDoc, data, where), where)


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


def _info(doc: schema.InfoDoc) -> OffspringInfo:
    return OffspringInfo(**doc.model_dump())


def island_state_from_dict(data: Any, where: str = "island") -> Island:
    """Validated inverse of :func:`island_state_to_dict` (:class:`schema.IslandDoc`,
    then the island's own invariants); raises only ``GenomeFormatError``."""
    doc = _validate(schema.IslandDoc, data, where)
    try:
        raw = doc.params
        if "layout" not in raw or "mutation" not in raw:
            missing = "layout" if "layout" not in raw else "mutation"
            raise _fail(_join(where, "params"), f"missing field {missing!r}")
        layout = layout_from_dict(raw["layout"], _join(where, "params: layout"))
        if not isinstance(raw["mutation"], dict):
            raise _fail(_join(where, "params: mutation"),
                        f"expected an object, got {type(raw['mutation']).__name__}")
        params = IslandParams.from_dict({**raw, "layout": dataclasses.asdict(layout),
                                         "mutation": dict(raw["mutation"])})
        if not isinstance(params.mutation, MutationParams):
            raise TypeError("mutation is not MutationParams")
        parallel = bool(getattr(params.mutation, "parallel_links", False))
        members = []
        for k, m in enumerate(doc.members):
            w = _join(where, f"member {k}")
            members.append((_genome(m.genome, params.layout, w, parallel),
                            _record(m.record, _join(w, "record")), m.serial))
        pending = None
        if doc.pending is not None:
            p, w = doc.pending, _join(where, "pending")
            pending = PendingOffspring(_genome(p.genome, params.layout, w, parallel),
                                       tuple(p.parent_serials), p.weight, _info(p.info))
        last = None if doc.last is None else _info(doc.last)
        island = Island.from_state(IslandState(
            params=params, members=tuple(members), next_serial=doc.next_serial,
            generator=doc.generator, pending=pending, last=last,
            migrations=doc.migrations, evaluations=doc.evaluations))
    except GenomeFormatError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError, IndexError, OverflowError) as e:
        raise _fail(where, f"malformed island state ({type(e).__name__}: {e})") from None
    return _reachable(island, where)


# -- baseline robots (docs/spec.md §3.6, §3.7) ------------------------------------
MU1_FORMAT = "swarmevo-mu1online"
MEDEA_FORMAT = "swarmevo-medea"


def mu1_state_to_dict(robot) -> dict[str, Any]:
    """Everything of a :class:`~swarmevo.mu1online.Mu1Online` robot as JSON-able
    data; :func:`robot_state_from_dict` continues it bit-identically."""
    st = robot.state()
    return {
        "format": MU1_FORMAT, "version": VERSION,
        "params": dataclasses.asdict(st.params),
        "members": [{"genome": genome_to_dict(g), "sigma": sigma, "score_sum": total,
                     "evaluations": count, "serial": serial}
                    for g, sigma, total, count, serial in st.members],
        "next_serial": st.next_serial,
        "pending": None if st.pending is None else {
            "kind": st.pending[0], "slot": st.pending[1], "genome": genome_to_dict(st.pending[2]),
            "sigma": st.pending[3], "parents": list(st.pending[4])},
        "generator": _plain(st.generator),
        "evaluations": st.evaluations,
    }


def _mu1_from_doc(doc: schema.Mu1OnlineDoc, where: str):
    from swarmevo.mu1online import Mu1Online, Mu1OnlineParams, Mu1OnlineState

    params = Mu1OnlineParams(**doc.params)
    members = tuple((_genome(m.genome, NeuronLayout(), _join(where, f"member {k}"), False),
                     m.sigma, m.score_sum, m.evaluations, m.serial)
                    for k, m in enumerate(doc.members))
    pending = None
    if doc.pending is not None:
        p = doc.pending
        pending = (p.kind, p.slot, _genome(p.genome, NeuronLayout(), _join(where, "pending"),
                                            False), p.sigma, tuple(p.parents))
    return Mu1Online.from_state(Mu1OnlineState(
        params=params, members=members, next_serial=doc.next_serial, pending=pending,
        generator=doc.generator, evaluations=doc.evaluations))


def medea_state_to_dict(robot) -> dict[str, Any]:
    """Everything of a :class:`~swarmevo.medea.MedeaRobot` as JSON-able data;
    :func:`robot_state_from_dict` continues it bit-identically."""
    st = robot.state()
    return {
        "format": MEDEA_FORMAT, "version": VERSION,
        "params": {"task_selection": st.params.task_selection,
                   "tournament": st.params.tournament,
                   "mutation": dataclasses.asdict(st.params.mutation),
                   "layout": layout_to_dict(st.params.layout)},
        "active": None if st.active is None else genome_to_dict(st.active),
        "serial": st.serial, "next_serial": st.next_serial,
        "received": [{"sender": sender, "genome": genome_to_dict(g), "score": score,
                      "serial": serial} for sender, g, score, serial in st.received],
        "generator": _plain(st.generator),
        "lifetimes": st.lifetimes, "adoptions": st.adoptions,
        "last_score": st.last_score, "parent": st.parent,
        "adopted_from": None if st.adopted_from is None else list(st.adopted_from),
    }


def _medea_from_doc(doc: schema.MedeaDoc, where: str):
    from swarmevo.medea import MedeaParams, MedeaRobot, MedeaState

    raw = doc.params
    if set(raw) != {"task_selection", "tournament", "mutation", "layout"}:
        raise _fail(_join(where, "params"), "expected the fields task_selection, tournament, "
                    "mutation and layout")
    layout = layout_from_dict(raw["layout"], _join(where, "params: layout"))
    if not isinstance(raw["mutation"], dict) or not isinstance(raw["task_selection"], bool):
        raise _fail(_join(where, "params"), "mutation must be an object, task_selection a bool")
    params = MedeaParams(task_selection=raw["task_selection"], tournament=raw["tournament"],
                         mutation=MutationParams(**raw["mutation"]), layout=layout)
    parallel = bool(getattr(params.mutation, "parallel_links", False))
    active = None if doc.active is None else _genome(doc.active, layout,
                                                     _join(where, "active"), parallel)
    received = tuple((r.sender, _genome(r.genome, layout, _join(where, f"received {k}"),
                                        parallel), r.score, r.serial)
                     for k, r in enumerate(doc.received))
    return MedeaRobot.from_state(MedeaState(
        params=params, active=active, serial=doc.serial, next_serial=doc.next_serial,
        received=received, generator=doc.generator, lifetimes=doc.lifetimes,
        adoptions=doc.adoptions, last_score=doc.last_score, parent=doc.parent,
        adopted_from=None if doc.adopted_from is None else tuple(doc.adopted_from)))


def robot_state_to_dict(robot) -> dict[str, Any]:
    """The checkpoint document of any on-board algorithm's robot: an
    :class:`~swarmevo.island.Island` (the paper's), a ``Mu1Online`` or a ``MedeaRobot``."""
    from swarmevo.medea import MedeaRobot
    from swarmevo.mu1online import Mu1Online

    if isinstance(robot, Island):
        return island_state_to_dict(robot)
    if isinstance(robot, Mu1Online):
        return mu1_state_to_dict(robot)
    if isinstance(robot, MedeaRobot):
        return medea_state_to_dict(robot)
    raise TypeError(f"no checkpoint format for {type(robot).__name__}")


def robot_state_from_dict(data: Any, where: str = "robot"):
    """Validated inverse of :func:`robot_state_to_dict`, told apart by ``format``;
    raises only ``GenomeFormatError``."""
    kind = data.get("format") if isinstance(data, dict) else None
    if kind == MU1_FORMAT:
        model, build = schema.Mu1OnlineDoc, _mu1_from_doc
    elif kind == MEDEA_FORMAT:
        model, build = schema.MedeaDoc, _medea_from_doc
    else:
        return island_state_from_dict(data, where)
    doc = _validate(model, data, where)
    try:
        robot = build(doc, where)
    except GenomeFormatError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError, IndexError, OverflowError) as e:
        raise _fail(where, f"malformed robot state ({type(e).__name__}: {e})") from None
    return _reachable(robot, where)


def _reachable(robot, where: str):
    """``robot`` if its state is one its algorithm can reach (serials, slots, step
    sizes: ``swarmevo.experiment.validate.check_robot_state``), else
    ``GenomeFormatError``."""
    from swarmevo.experiment.validate import check_robot_state

    try:
        check_robot_state(robot)
    except ValueError as e:
        raise _fail(where, str(e)) from None
    return robot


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
    if isinstance(island, Island) or (hasattr(island, "population")
                                      and hasattr(island, "records")):
        # an island, or a baseline robot (its members and their scores as records)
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
    """Validated inverse of ``population_to_dict`` (:class:`schema.PopulationDoc`);
    ``layout``, if given, must match; ``parallel_links`` accepts repeated link
    pairs (docs/spec.md §1.1)."""
    doc = _validate(schema.PopulationDoc, data, where)
    file_layout = _layout(doc.layout, _join(where, "layout"))
    if layout is not None and layout != file_layout:
        raise _fail(where, f"layout {file_layout} differs from the expected {layout}")
    islands = []
    for i, island in enumerate(doc.islands):
        members = []
        for k, m in enumerate(island):
            w = _join(where, f"island {i} member {k}")
            members.append(Member(_genome(m.genome, file_layout, w, parallel_links),
                                  _record(m.record, _join(w, "record"))))
        islands.append(tuple(members))
    return Population(tuple(islands), file_layout, dict(doc.metadata))


def save_population(path: str | os.PathLike, islands: Sequence[IslandLike],
                    metadata: dict[str, Any] | None = None,
                    layout: NeuronLayout | None = None) -> None:
    _write_json(path, population_to_dict(islands, metadata, layout))


def load_population(path: str | os.PathLike, layout: NeuronLayout | None = None) -> Population:
    where = f"population file {path}"
    return population_from_dict(read_document(path, where), layout, where)
