"""Starting and final populations of runs, and the selection of prepared ones (docs/spec.md §5).

A run's final populations are one ``swarmevo-population`` file of
:mod:`swarmevo.io` holding its islands (members with their fitness records),
island ``i`` being robot ``i``'s. In a later experiment robot ``i`` starts from
island ``i`` of such a file (docs/spec.md §5.1; a file with fewer islands
than robots is used round-robin), fitness records included, so the adaptive
fitness of docs/spec.md §3 carries on from where the preparation left it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd

from swarmevo.errors import ConfigError, MissingPreparedError
from swarmevo.experiment.storage import ResultsDir, atomic_write_json

Populations = list[tuple[list[Any], list[Any]]]  # per island: (genomes, records)


def islands_to_dict(islands, meta: dict[str, Any]) -> dict[str, Any]:
    """The final populations of one run as plain data (``swarmevo-population``)."""
    from swarmevo.io import population_to_dict

    return population_to_dict(islands, metadata=meta)


def read_populations(path: Path, what: str, parallel_links: bool = False) -> Populations:
    """Read a ``swarmevo-population`` file; any problem is a one-line ConfigError."""
    from swarmevo.io import GenomeFormatError, population_from_dict, read_document

    if not Path(path).exists():
        raise ConfigError(f"{what}: population file {str(path)!r} not found")
    try:  # bounded: size, nesting, integer length (swarmevo.io)
        data = read_document(path, f"population file {path}")
        pop = population_from_dict(data, where=f"population file {path}",
                                   parallel_links=parallel_links)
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


#: windows a preparation run is judged by (docs/spec.md §5 "Preparation")
JUDGED_WINDOWS = 5
#: a (P, H) pair is matched when its figures differ by at most this share of the larger
MATCH_TOLERANCE = 0.10


def _figures(windows: pd.DataFrame, order: list[tuple[str, int]], window_ticks: int | None,
             n_last: int) -> dict[tuple[str, int], tuple[float, int]]:
    """Per run: (mean performance of its last ``n_last`` full windows, last window)."""
    out = {}
    for t, r in order:
        w = windows[(windows["treatment"] == t) & (windows["replicate"] == r)]
        if w.empty:
            continue
        if window_ticks is not None:
            full = w[w["tick_last"] - w["tick_first"] + 1 == window_ticks]
            w = full if not full.empty else w
        perf = w.sort_values("window")["performance"].to_numpy()
        out[(t, r)] = (float(perf[-n_last:].mean()), int(perf[-1]))
    return out


def _best(runs: list[tuple[float, int, str, int]]) -> tuple[float, int, str, int]:
    # highest figure, ties: the first in plan order (runs are in plan order)
    return max(runs, key=lambda x: x[0]) if runs else None  # max keeps the first of equals


def _choose(by_net: dict[str, list], rule: str) -> tuple[dict[str, tuple], bool, str]:
    """The chosen run per network type, whether it is a matched pair, and a note."""
    if rule == "best_last_window":
        best = {net: max(runs, key=lambda x: x[1]) for net, runs in by_net.items() if runs}
        return best, False, "v1 rule: the best last window of each network type"
    # A run whose judged windows are all 0 is never chosen while a non-zero one exists.
    live = {net: [x for x in runs if x[0] > 0] or runs for net, runs in by_net.items()}
    if set(live) >= {"P", "H"}:
        pairs = []
        for p in live["P"]:
            for h in live["H"]:
                lo, hi = sorted((p[0], h[0]))
                if hi - lo <= MATCH_TOLERANCE * hi:
                    pairs.append(((lo, hi), p, h))
        if pairs:
            _, p, h = max(pairs, key=lambda x: x[0])
            return {"P": p, "H": h}, True, (
                f"matched pair: figures within {MATCH_TOLERANCE:.0%} of the larger, "
                "the highest smaller figure")
        note = (f"no (P, H) pair within {MATCH_TOLERANCE:.0%}: the best run of each type "
                "(the starting populations do not have the same performance)")
    else:
        note = "one network type only: its best run"
    return {net: _best(runs) for net, runs in live.items() if runs}, False, note


def select_prepared(results: ResultsDir, treatments, order: list[tuple[str, int]],
                    window_ticks: int | None = None, rule: str = "matched_pair") -> dict:
    """Choose the prepared populations and write ``prepared/<network>.json`` (docs/spec.md §5).

    Each run is judged by its mean performance over its last
    :data:`JUDGED_WINDOWS` full windows (with ``window_ticks``, a partial last
    window is left out, as the analysis does). ``rule = "matched_pair"``: among
    the (P, H) pairs whose figures differ by at most :data:`MATCH_TOLERANCE` of
    the larger, the pair with the highest smaller figure (ties: the larger
    figure, then plan order); none: the best run of each type, and the
    selection file says so. A run whose judged windows are all 0 is never
    chosen while a non-zero run of its type exists. ``rule =
    "best_last_window"`` is the v1 rule: per type the run with the highest
    last window (ties: the first in plan order).

    ``selection.json`` records the rule, the chosen runs with their figures,
    whether they are a matched pair, a note, and every candidate's figures.
    Returns ``{network: chosen run}``.
    """
    network = {t.name: t.network for t in treatments}
    figures = _figures(pd.read_parquet(results.windows), order, window_ticks, JUDGED_WINDOWS)
    by_net: dict[str, list] = {}
    for (t, r), (fig, last) in figures.items():
        by_net.setdefault(network[t], []).append((fig, last, t, r))
    best, matched, note = _choose(by_net, rule)
    chosen = {}
    for net, (fig, last, t, r) in sorted(best.items()):
        data = json.loads(results.population(t, r).read_text("utf-8"))
        selected = {"treatment": t, "replicate": r, "figure": fig,
                    "last_window_performance": last}
        data.setdefault("metadata", {})["selected"] = selected
        atomic_write_json(prepared_path(results.root, net), data, pretty=False)
        chosen[net] = selected
    candidates = [{"network": network[t], "treatment": t, "replicate": r, "figure": fig,
                   "last_window_performance": last}
                  for (t, r), (fig, last) in figures.items()]
    atomic_write_json(results.prepared / "selection.json",
                      {**chosen, "rule": rule, "judged_windows": JUDGED_WINDOWS,
                       "matched": matched, "note": note, "candidates": candidates})
    return chosen
