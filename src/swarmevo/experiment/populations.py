"""Starting and final populations of runs, and the selection of prepared ones (SPEC 5).

A run's final populations are one ``swarmevo-population`` file of
:mod:`swarmevo.io` holding its islands (members with their fitness records),
island ``i`` being robot ``i``'s. In a later experiment robot ``i`` starts from
island ``i`` of such a file (SPEC 5 "Preparation"; a file with fewer islands
than robots is used round-robin), fitness records included, so the adaptive
fitness of SPEC 3 carries on from where the preparation left it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd

from swarmevo.experiment.errors import ConfigError, MissingPreparedError
from swarmevo.experiment.storage import ResultsDir, atomic_write_json

Populations = list[tuple[list[Any], list[Any]]]  # per island: (genomes, records)


def islands_to_dict(islands, meta: dict[str, Any]) -> dict[str, Any]:
    """The final populations of one run as plain data (``swarmevo-population``)."""
    from swarmevo.io import population_to_dict

    return population_to_dict(islands, metadata=meta)


def read_populations(path: Path, what: str) -> Populations:
    """Read a ``swarmevo-population`` file; any problem is a one-line ConfigError."""
    from swarmevo.io import GenomeFormatError, population_from_dict

    try:
        data = json.loads(Path(path).read_text("utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{what}: population file {str(path)!r} not found") from None
    except (OSError, ValueError) as err:
        raise ConfigError(f"{what}: cannot read population file {str(path)!r}: {err}") from None
    try:
        pop = population_from_dict(data, where=f"population file {path}")
    except GenomeFormatError as err:
        raise ConfigError(f"{what}: {err}") from None
    if not pop.islands:
        raise ConfigError(f"{what}: population file {str(path)!r} holds no islands")
    return [(pop.genomes(i), pop.records(i)) for i in range(len(pop.islands))]


def prepared_path(prepared_root: Path, network: str) -> Path:
    return Path(prepared_root) / "prepared" / f"{network}.json"


def check_prepared(prepared_root: Path, networks: set[str], scale: float,
                   embedded: bool) -> None:
    """A clear error naming the command that makes missing prepared populations."""
    missing = [n for n in sorted(networks) if not prepared_path(prepared_root, n).is_file()]
    if not missing or embedded:
        return
    scaled = f" --scale {scale:g}" if scale != 1.0 else ""
    root = Path(prepared_root)
    try:  # the path as the user would type it, from here
        root = root.relative_to(Path.cwd())
    except ValueError:
        pass
    raise MissingPreparedError(
        f"prepared populations {', '.join(missing)} not found in "
        f"{str(root / 'prepared')!r}: make them first with "
        f"`swarmevo run prepare --out {root}{scaled}`"
    )


def select_prepared(results: ResultsDir, treatments, order: list[tuple[str, int]],
                    window_ticks: int | None = None) -> dict:
    """Keep, per network type, the run with the highest performance in its last
    window (SPEC 5; ties: the first in plan order) as ``prepared/<network>.json``.

    With ``window_ticks``, only full windows count: a run whose length is not a
    whole number of windows ends with a shorter one, which is left out (as the
    analysis does); a run with no full window at all falls back to its last one.
    """
    network = {t.name: t.network for t in treatments}
    windows = pd.read_parquet(results.windows)
    best: dict[str, tuple[int, str, int]] = {}
    for t, r in order:
        w = windows[(windows["treatment"] == t) & (windows["replicate"] == r)]
        if w.empty:
            continue
        if window_ticks is not None:
            full = w[w["tick_last"] - w["tick_first"] + 1 == window_ticks]
            w = full if not full.empty else w
        last = int(w.sort_values("window")["performance"].iloc[-1])
        net = network[t]
        if net not in best or last > best[net][0]:
            best[net] = (last, t, r)
    chosen = {}
    for net, (perf, t, r) in sorted(best.items()):
        data = json.loads(results.population(t, r).read_text("utf-8"))
        selected = {"treatment": t, "replicate": r, "last_window_performance": perf}
        data.setdefault("metadata", {})["selected"] = selected
        atomic_write_json(prepared_path(results.root, net), data, pretty=False)
        chosen[net] = selected
    atomic_write_json(results.prepared / "selection.json", chosen)
    return chosen
