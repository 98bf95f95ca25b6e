"""Experiment-level assumption settings (docs/spec.md §5, §6): migration timing,
the preparation's selection rule, and strict validation of every new key."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from swarmevo.errors import ConfigError
from swarmevo.experiment import storage
from swarmevo.experiment.config import Treatment, parse_experiment
from swarmevo.experiment.populations import select_prepared
from swarmevo.experiment.registry import load_experiment
from swarmevo.experiment.runner import run_experiment
from tests.experiment.helpers import write_tiny


def _tiny(tmp_path, **ea):
    path = write_tiny(tmp_path, ticks=7500, window=2500)
    text = path.read_text().replace("[arena]\n", "[arena]\nmigration_range = 2.0\n", 1)
    extra = "".join(f"{k} = {json.dumps(v)}\n" for k, v in ea.items())
    path.write_text(text.replace("[ea]\n", "[ea]\n" + extra, 1))
    return load_experiment(path, replicates=1)


def test_migration_timing_period_end_applies_after_survivor_selection(tmp_path):
    """The arena of the first period does not depend on migrations, so both timings
    see the same encounters there; 'encounter' counts them in that period's rows,
    'period_end' (applied after report) only in the next period's."""
    rows = {}
    for timing in ("encounter", "period_end"):
        out = tmp_path / timing
        run_experiment(_tiny(tmp_path, migration_timing=timing), out, workers=1, quiet=True)
        ev = pd.read_parquet(out / "evaluations.parquet")
        rows[timing] = ev.sort_values(["treatment", "replicate", "robot", "tick"])
    enc, end = rows["encounter"], rows["period_end"]
    first = enc[enc["tick"] == 0].set_index(["treatment", "robot"])["migrations"]
    assert first.sum() > 0
    assert (end[end["tick"] == 0]["migrations"] == 0).all()
    second = end[end["tick"] == 2500].set_index(["treatment", "robot"])["migrations"]
    assert second.equals(first)


def _windows(results, runs):
    rows = []
    for (t, rep), perf in runs.items():
        rows += [(t, rep, k, 1000 * k, 1000 * k + 999, p) for k, p in enumerate(perf)]
        storage.atomic_write_json(results.population(t, rep), {"run": [t, rep]})
    df = pd.DataFrame(rows, columns=list(storage.WINDOW_DTYPES))
    storage.atomic_write_parquet(results.windows, storage.frame(df, storage.WINDOW_DTYPES))


TREATMENTS = [Treatment(name="P", network="P"), Treatment(name="H", network="H")]


def test_matched_pair_keeps_the_pair_with_the_highest_smaller_figure(tmp_path):
    results = storage.ResultsDir(tmp_path)
    # figures are means of the last 5 windows: P 0 -> 10, P 1 -> 100, P 2 -> 0;
    # H 0 -> 105 (within 10% of P 1), H 1 -> 200 (matches nothing), H 2 -> 11
    runs = {("P", 0): [0] + [10] * 5, ("P", 1): [50] + [100] * 5, ("P", 2): [90] + [0] * 5,
            ("H", 0): [0] + [105] * 5, ("H", 1): [0] + [200] * 5, ("H", 2): [0] + [11] * 5}
    _windows(results, runs)
    order = list(runs)
    chosen = select_prepared(results, TREATMENTS, order, window_ticks=1000)
    assert (chosen["P"]["replicate"], chosen["H"]["replicate"]) == (1, 0)
    sel = json.loads((tmp_path / "prepared" / "selection.json").read_text())
    assert sel["matched"] and sel["rule"] == "matched_pair" and len(sel["candidates"]) == 6
    assert json.loads((tmp_path / "prepared" / "H.json").read_text())["metadata"]["selected"][
        "figure"] == 105
    # the v1 rule: the best last window of each type
    chosen = select_prepared(results, TREATMENTS, order, window_ticks=1000,
                             rule="best_last_window")
    assert (chosen["P"]["replicate"], chosen["H"]["replicate"]) == (1, 1)


def test_no_matched_pair_and_all_zero_runs(tmp_path):
    results = storage.ResultsDir(tmp_path)
    runs = {("P", 0): [5, 0, 0, 0, 0, 0], ("P", 1): [0, 0, 0, 0, 0, 3],
            ("H", 0): [0, 0, 0, 0, 0, 0], ("H", 1): [9, 9, 9, 9, 9, 9]}
    _windows(results, runs)
    chosen = select_prepared(results, TREATMENTS, list(runs), window_ticks=1000)
    # P 0 ends at 0 and is never chosen while P 1 is non-zero; no pair within 10%
    assert (chosen["P"]["replicate"], chosen["H"]["replicate"]) == (1, 1)
    sel = json.loads((tmp_path / "prepared" / "selection.json").read_text())
    assert not sel["matched"] and "no (P, H) pair" in sel["note"]


@pytest.mark.parametrize(("section", "key", "value", "message"), [
    ("ea", "survivor_ties", "keep", "survivor_ties"),
    ("ea", "link_pairs", "many", "link_pairs"),
    ("ea", "migration_timing", "never", "migration_timing"),
    ("ea", "output_bias", "x", "output_bias"),
    ("arena", "actuator_noise", -0.1, "actuator_noise"),
    ("arena", "recharge_rule", "always", "recharge_rule"),
    (None, "defaults", "v9", "defaults"),
    (None, "selection", "random", "selection"),
])
def test_new_keys_are_validated(section, key, value, message):
    data = {"name": "x", "ticks": 10, "treatments": [{"name": "P", "network": "P"}]}
    if section is None:
        data[key] = value
    else:
        data[section] = {key: value}
    with pytest.raises(ConfigError, match=message):
        parse_experiment(data, "test.toml")


def test_resolved_config_names_every_setting_and_round_trips(tmp_path):
    import tomllib

    import tomli_w

    exp = load_experiment("structural", defaults="v1")
    resolved = exp.resolved()
    assert resolved["defaults"] == "v1" and resolved["arena"]["actuator_noise"] == 0.0
    for key in ("survivor_ties", "link_pairs", "perceptron_links", "output_bias",
                "migration_timing"):
        assert key in resolved["ea"]
    again = parse_experiment(tomllib.loads(tomli_w.dumps(resolved)), "resolved")
    assert again.resolved() == resolved
