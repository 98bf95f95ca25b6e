"""Starting and final populations of runs, and the selection of prepared ones (docs/spec.md §5).

A run's final populations are one ``swarmevo-population`` file of
:mod:`swarmevo.io` holding its islands (members with their fitness records),
island ``i`` being robot ``i``'s. In a later experiment robot ``i`` starts from
island ``i`` of such a file (docs/spec.md §5.1; a file with fewer islands
than robots is used round-robin), fitness records included, so the adaptive
fitness of docs/spec.md §3 carries on from where the preparation left it.

A preparation with ``pairs = K`` (docs/spec.md §5.1) selects K matched pairs:
pair 0 in ``prepared/<network>.json`` (where one pair always is), pair g >= 1 in
``prepared/pair-<g>/<network>.json``, and ``prepared/selection.json`` says K;
replicate r of a later experiment starts from pair r mod K.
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


def read_desired(path: Path, what: str) -> list[list[float] | None]:
    """Per island of a population file its members' desired mate similarities
    (written by islands with ``mate_similarity = "per_genome"``), or None where
    the file has none (docs/spec.md §6.3)."""
    from swarmevo.io import GenomeFormatError, desired_from_dict

    try:
        return desired_from_dict(json.loads(Path(path).read_text("utf-8")),
                                 f"population file {path}")
    except (OSError, ValueError) as err:
        raise ConfigError(f"{what}: cannot read population file {str(path)!r}: {err}") from None
    except GenomeFormatError as err:
        raise ConfigError(f"{what}: {err}") from None


def prepared_path(prepared_root: Path, network: str, pair: int = 0) -> Path:
    """Prepared pair ``pair``'s population of ``network`` (see the module docstring)."""
    sub = Path(prepared_root) / "prepared"
    return (sub if pair == 0 else sub / f"pair-{pair}") / f"{network}.json"


def prepared_pairs(prepared_root: Path) -> int:
    """How many pairs a preparation selected (its ``selection.json``; 1 without one)."""
    path = Path(prepared_root) / "prepared" / "selection.json"
    try:
        data = json.loads(path.read_text("utf-8"))
    except FileNotFoundError:
        return 1
    except (OSError, ValueError) as err:
        raise ConfigError(f"cannot read {str(path)!r}: {err}") from None
    k = data.get("pairs", 1) if isinstance(data, dict) else None
    if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= 100:
        raise ConfigError(f"{str(path)!r}: pairs must be an integer in [1, 100], got {k!r}")
    return k


def check_prepared(prepared_root: Path, networks: set[str], scale: float,
                   embedded: bool) -> None:
    """A clear error naming the command that makes missing prepared populations."""
    if embedded:
        return
    k = prepared_pairs(prepared_root)
    missing = [prepared_path(prepared_root, n, g).relative_to(Path(prepared_root) / "prepared")
               .as_posix() for g in range(k) for n in sorted(networks)
               if not prepared_path(prepared_root, n, g).is_file()]
    if not missing:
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
                    window_ticks: int | None = None, rule: str = "matched_pair",
                    pairs: int = 1) -> dict:
    """Choose the prepared populations and write ``prepared/<network>.json`` (docs/spec.md §5).

    ``pairs = K`` (docs/spec.md §5.1): the runs are K groups of consecutive
    replicates (``replicate // (runs per treatment / K)``), and each group is
    selected on its own, as below: group 0 into ``prepared/``, group g into
    ``prepared/pair-<g>/`` (each with its ``selection.json``); the top
    ``selection.json`` then says ``pairs`` and lists every pair's choice.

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
    Returns ``{network: chosen run}`` (of pair 0).
    """
    if pairs == 1:
        return _select_pair(results, treatments, order, window_ticks, rule, results.prepared)
    per = -(-(max(r for _, r in order) + 1) // pairs)
    groups = [[o for o in order if o[1] // per == g] for g in range(pairs)]
    chosen = [_select_pair(results, treatments, grp, window_ticks, rule,
                           results.prepared if g == 0 else results.prepared / f"pair-{g}")
              for g, grp in enumerate(groups)]
    top = json.loads((results.prepared / "selection.json").read_text("utf-8"))
    top["pairs"] = pairs
    top["pair_selections"] = chosen
    atomic_write_json(results.prepared / "selection.json", top)
    return chosen[0]


def _select_pair(results: ResultsDir, treatments, order: list[tuple[str, int]],
                 window_ticks: int | None, rule: str, folder: Path) -> dict:
    """:func:`select_prepared` of one pair, written into ``folder``."""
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
        atomic_write_json(folder / f"{net}.json", data, pretty=False)
        chosen[net] = selected
    candidates = [{"network": network[t], "treatment": t, "replicate": r, "figure": fig,
                   "last_window_performance": last}
                  for (t, r), (fig, last) in figures.items()]
    atomic_write_json(folder / "selection.json",
                      {**chosen, "rule": rule, "judged_windows": JUDGED_WINDOWS,
                       "matched": matched, "note": note, "candidates": candidates})
    return chosen
