"""The paper's readings in experiments (docs/spec.md §7): shared initial hidden ids,
per-genome desired mate similarity, several prepared pairs."""

from __future__ import annotations

import json

import pytest

from swarmevo.errors import ConfigError
from swarmevo.experiment import storage
from swarmevo.experiment.config import without_added_defaults
from swarmevo.experiment.plan import RunSpec, plan_runs
from swarmevo.experiment.populations import prepared_pairs, read_desired, select_prepared
from swarmevo.experiment.registry import load_experiment
from swarmevo.experiment.runner import run_experiment
from swarmevo.experiment.worker import build_islands, starting_populations
from tests.experiment.helpers import write_tiny
from tests.experiment.test_settings import TREATMENTS, _windows


def _tiny(tmp_path, top: str = "", **ea):
    path = write_tiny(tmp_path, ticks=5000, window=2500)
    extra = "".join(f"{k} = {json.dumps(v)}\n" for k, v in ea.items())
    text = path.read_text().replace("[ea]\n", "[ea]\n" + extra, 1)
    path.write_text(top + text)
    return load_experiment(path, replicates=1)


def _islands(exp, name="H-Rec-Struct", replicate=0):
    t = next(t for t in exp.treatments if t.name == name)
    return build_islands(exp, t, RunSpec("main", t.name, replicate), 4, None)


def test_shared_ids_one_set_per_run_every_genome_its_own_values(tmp_path):
    shared = _islands(_tiny(tmp_path, initial_hidden_ids="shared"))
    ids = {g.hidden_ids for isl in shared for g in isl.population}
    assert len(ids) == 1 and len(next(iter(ids))) == 5
    biases = {g.node_bias.tobytes() for isl in shared for g in isl.population}
    assert len(biases) == 40
    other = _islands(_tiny(tmp_path, initial_hidden_ids="shared"), replicate=1)
    assert {g.hidden_ids for isl in other for g in isl.population} != ids  # per run
    default = _islands(_tiny(tmp_path))
    assert len({g.hidden_ids for isl in default for g in isl.population}) == 40
    # the ids come from their own stream: the islands' generators are untouched
    for a, b in zip(shared, default, strict=True):
        assert a.generator.bit_generator.state == b.generator.bit_generator.state
    # perceptrons have no hidden ids: the same populations either way
    p_shared = _islands(_tiny(tmp_path, initial_hidden_ids="shared"), "P")
    p_default = _islands(_tiny(tmp_path), "P")
    assert [i.population for i in p_shared] == [i.population for i in p_default]


def test_per_genome_desire_runs_and_lands_in_the_population_files(tmp_path):
    exp = _tiny(tmp_path, mate_similarity="per_genome")
    assert all(isl.desired == (0.74,) * 10 for isl in _islands(exp))
    out = tmp_path / "out"
    run_experiment(exp, out, workers=1, quiet=True)
    desired = read_desired(out / "populations" / "H-Rec-Struct" / "0.json", "final")
    assert len(desired) == 4 and all(len(d) == 10 for d in desired)
    assert all(0.0 <= m <= 1.0 for d in desired for m in d)


def test_the_readings_are_the_paper_algorithms(tmp_path):
    path = write_tiny(tmp_path)
    text = path.read_text().replace("[ea]\n", '[ea]\nmate_similarity = "per_genome"\n', 1)
    path.write_text(text.replace('name = "P"\nnetwork = "P"\n',
                                 'name = "P"\nnetwork = "P"\nalgorithm = "medea"\n', 1))
    with pytest.raises(ConfigError, match="mate_similarity"):
        load_experiment(path)
    with pytest.raises(ConfigError, match="structural_scope"):
        _tiny(tmp_path, structural_scope="genome")
    with pytest.raises(ConfigError, match="pairs"):
        _tiny(tmp_path, top="pairs = 2\n")


def test_default_readings_leave_the_checkpoint_fingerprint_alone(tmp_path):
    resolved = without_added_defaults(_tiny(tmp_path).resolved())
    assert "pairs" not in resolved
    assert not {"structural_scope", "initial_hidden_ids", "mate_similarity"} & set(
        resolved["ea"])
    changed = without_added_defaults(_tiny(tmp_path, structural_scope="offspring").resolved())
    assert changed["ea"]["structural_scope"] == "offspring"


def test_pairs_plan_k_groups_and_select_a_pair_from_each(tmp_path):
    path = write_tiny(tmp_path)
    path.write_text("pairs = 3\nselect_prepared = true\n" + path.read_text())
    exp = load_experiment(path, replicates=2)
    assert exp.runs_per_treatment == 6 and len(plan_runs(exp)) == 12

    results = storage.ResultsDir(tmp_path / "prep")
    figures = {0: (10, 10), 1: (100, 104), 2: (50, 51), 3: (7, 30)}  # (P, H) per replicate
    runs = {(net, r): [0] + [f[k]] * 5 for r, f in figures.items()
            for k, net in enumerate(("P", "H"))}
    _windows(results, runs)
    chosen = select_prepared(results, TREATMENTS, list(runs), window_ticks=1000, pairs=2)
    # pair 0 from replicates 0-1, pair 1 from replicates 2-3: each its own matched pair
    assert (chosen["P"]["replicate"], chosen["H"]["replicate"]) == (1, 1)
    top = json.loads((results.prepared / "selection.json").read_text())
    assert top["pairs"] == 2 and top["pair_selections"][1]["H"]["replicate"] == 2
    second = json.loads((results.prepared / "pair-1" / "H.json").read_text())
    assert second["run"] == ["H", 2]
    assert prepared_pairs(results.root) == 2


def test_replicate_r_starts_from_pair_r_mod_k(tmp_path):
    prep = tmp_path / "prep"
    exp0 = load_experiment("prepare", scale=0.001, replicates=2)
    prep_exp = exp0.model_copy(update={"pairs": 2, "ticks": 2500, "window_ticks": 500})
    run_experiment(prep_exp, prep, workers=1, quiet=True)
    assert prepared_pairs(prep) == 2
    s = load_experiment("structural", scale=0.0025, replicates=3)
    h = next(t for t in s.treatments if t.name == "H-Rec-Struct")
    starts = [starting_populations(s, h, prep, {}, r) for r in range(3)]
    assert starts[0] == starts[2] and starts[0] != starts[1]
    again = starting_populations(s, h, prep, {}, 0)
    assert [g for g, _ in again] == [g for g, _ in starts[0]]


def test_a_restored_batch_checks_each_run_against_its_own_pair(tmp_path, monkeypatch):
    from swarmevo.experiment import validate as V
    from swarmevo.experiment.worker import BatchRunner
    from tests.experiment.helpers import stop_after_one_evaluation

    prep = tmp_path / "prep"
    exp0 = load_experiment("prepare", scale=0.001, replicates=2)
    run_experiment(exp0.model_copy(update={"pairs": 2, "ticks": 2500, "window_ticks": 500}),
                   prep, workers=1, quiet=True)
    s = load_experiment("structural", scale=0.0025, replicates=2)
    h = next(t for t in s.treatments if t.name == "H-Rec-Struct")
    exp = s.model_copy(update={"prepared_dir": str(prep), "treatments": [h]})
    run_experiment(exp, tmp_path / "ref", workers=1, quiet=True, batch_size=2)
    results, batches = stop_after_one_evaluation(exp, tmp_path / "ref", tmp_path / "out", 2)
    seen, real = [], V.run_limits
    monkeypatch.setattr(V, "run_limits",
                        lambda e, t, start, tick: seen.append(start) or real(e, t, start, tick))
    BatchRunner(exp, batches[0], results)  # restores the checkpoint
    # replicate 1 is checked against pair 1's records, not pair 0's (their score sums
    # bound what a member's can be)
    assert [r.replicate for r in batches[0].runs] == [0, 1]
    assert seen == [starting_populations(exp, h, prep, {}, r) for r in (0, 1)]
    assert seen[0] != seen[1]


def test_compaction_keeps_every_prepared_pair(tmp_path):
    from swarmevo.experiment.compact import _kept

    for sub in ("preparation/prepared", "preparation/prepared/pair-1",
                "preparation/prepared/pair-2"):
        (tmp_path / sub).mkdir(parents=True, exist_ok=True)
        for name in ("selection.json", "P.json", "H.json"):
            (tmp_path / sub / name).write_text("{}")
    kept = set(_kept(tmp_path))
    assert {"preparation/prepared/H.json", "preparation/prepared/pair-1/H.json",
            "preparation/prepared/pair-2/selection.json"} <= kept


def test_compaction_of_a_preparation_folder_keeps_its_own_pairs(tmp_path):
    from swarmevo.experiment.compact import _kept

    for sub in ("prepared", "prepared/pair-1"):
        (tmp_path / sub).mkdir(parents=True, exist_ok=True)
        for name in ("selection.json", "P.json", "H.json"):
            (tmp_path / sub / name).write_text("{}")
    (tmp_path / "windows.parquet").write_bytes(b"w")
    kept = set(_kept(tmp_path))
    assert kept == {"windows.parquet", "prepared/selection.json", "prepared/P.json",
                    "prepared/H.json", "prepared/pair-1/selection.json",
                    "prepared/pair-1/P.json", "prepared/pair-1/H.json"}
