"""The benchmark (docs/spec.md §5.5 "The benchmark"): its definition, seeds, tuning
protocol, plan, estimate, run, resume and report."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from swarmevo.cli import app
from swarmevo.errors import ConfigError, OutputDirError
from swarmevo.experiment import benchmark as bm
from swarmevo.experiment.benchmark import (
    configurations,
    estimate_benchmark,
    evaluation_jobs,
    load_definition,
    make_plan,
    run_benchmark,
)
from swarmevo.experiment.config import Treatment
from swarmevo.experiment.registry import load_experiment
from swarmevo.seeding import BENCHMARK_STAGES, benchmark_seed

#: A benchmark small enough to run in a test: two algorithms, two sizes, two
#: configurations each, 6,000-tick runs.
MINI = """
name = "mini"
seed = 5
conditions = "changes"
sizes = [4, 16]
replicates = 2
scale = 0.002
algorithms = ["paper", "mu1-online"]
floors = [{floors}]
[preparation]
pairs = 2
replicates = 2
[tuning]
size = 16
replicates = 2
configurations = 2
[costs]
4 = 1.2
16 = 2.5
[algorithm.paper]
population = "prepared"
grid = {{ "ea.structural_rate" = [0.05, 0.2] }}
reasons = {{ "ea.structural_rate" = "a test grid" }}
[algorithm.mu1-online]
structural = false
population = "random"
grid = {{ "ea.mu" = [5, 10] }}
reasons = {{ "ea.mu" = "a test grid" }}
[algorithm.frozen]
structural = false
recombination = false
"""


def write_mini(folder: Path, floors: str = "") -> Path:
    path = Path(folder) / "mini.toml"
    path.write_text(MINI.format(floors=floors))
    return path


def registered(name: str) -> bool:
    return name in Treatment.model_fields["algorithm"].annotation.__args__


# -- the definition ----------------------------------------------------------------

def test_the_builtin_benchmark_declares_the_fair_benchmark():
    d = load_definition("benchmark")
    assert d.name == "benchmark-v2" and d == load_definition("benchmark-v2")
    assert list(d.algorithms) == ["paper", "mu1-online", "medea", "monee", "odneat"]
    assert list(d.floors) == ["frozen", "random"]
    assert list(d.sizes) == [4, 16, 64] and d.replicates >= 20
    assert d.preparation.pairs >= 3 and d.tuning.size == 16
    changes = [t.name for t in load_experiment("changes").treatments]
    assert d.conditions == "changes" and len(changes) == 4
    for a in d.algorithms:  # the same budget: 8 configurations, each key with its reason
        assert len(configurations(d.algorithm[a])) == d.tuning.configurations == 8
        assert set(d.algorithm[a].reasons) == set(d.algorithm[a].grid)
    # only (mu+1)-online (one fixed topology) and the random floor start from random genomes
    assert {a for a, e in d.algorithm.items() if e.population == "random"} == {
        "mu1-online", "random"}


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t.replace("configurations = 2", "configurations = 3"), "makes 2 configurations"),
    (lambda t: t.replace('reasons = { "ea.mu" = "a test grid" }', ""), "say why 'ea.mu'"),
    (lambda t: t.replace("size = 16", "size = 8"), "tuning.size 8"),
    (lambda t: t.replace('"ea.mu" = [5, 10] }', '"seed" = [5, 10] }'), "cannot vary 'seed'"),
    (lambda t: t.replace('algorithms = ["paper"', 'algorithms = ["nope", "paper"'),
     r"no \[algorithm.nope\]"),
    (lambda t: t.replace("sizes = [4, 16]", "sizes = [16, 4]"), "increasing"),
    (lambda t: t + "\nunknown_key = 1\n", "unknown key"),
])
def test_a_bad_definition_is_one_line(tmp_path, edit, message):
    path = tmp_path / "bad.toml"
    path.write_text(edit(MINI.format(floors="")))
    with pytest.raises(ConfigError, match=message) as err:
        load_definition(str(path))
    assert "\n" not in str(err.value)


# -- seeds -------------------------------------------------------------------------

@given(st.integers(0, 2**63 - 1))
def test_every_stage_of_a_benchmark_has_its_own_seed(root):
    seeds = [benchmark_seed(root, s) for s in BENCHMARK_STAGES]
    assert len(set(seeds)) == 3 and all(0 <= s < 2**63 for s in seeds)
    assert seeds == [benchmark_seed(root, s) for s in BENCHMARK_STAGES]  # a function of root


def test_no_tuning_seed_reaches_the_plan_of_the_evaluation(tmp_path):
    d = load_definition(str(write_mini(tmp_path)))
    plan = make_plan(d, tmp_path / "b")
    evaluation = evaluation_jobs(plan, tmp_path / "b", None)
    tuning = {j.experiment.seed for j in plan.tuning}
    assert tuning == {plan.seeds["tuning"]}
    assert {j.experiment.seed for j in evaluation} == {plan.seeds["evaluation"]}
    assert plan.preparation.experiment.seed == plan.seeds["preparation"]
    assert tuning.isdisjoint({plan.seeds["evaluation"], plan.seeds["preparation"]})


# -- the experiments of the plan ---------------------------------------------------

def test_the_evaluation_runs_size_by_size_the_smallest_first(tmp_path):
    d = load_definition("benchmark")
    d = d.model_copy(update={"sizes": [16, 4]})
    plan = make_plan(d, tmp_path, algorithms=["paper", "odneat", "frozen"])
    order = [(j.size, j.algorithm) for j in evaluation_jobs(plan, tmp_path, None)]
    assert order == [(4, "paper"), (4, "odneat"), (4, "frozen"),
                     (16, "paper"), (16, "odneat"), (16, "frozen")]


def test_the_plan_grows_the_arena_at_constant_density_and_tiles_the_relocations(tmp_path):
    d = load_definition("benchmark")
    plan = make_plan(d, tmp_path, algorithms=["paper", "mu1-online", "odneat"])
    jobs = {(j.algorithm, j.size): j.experiment for j in evaluation_jobs(plan, tmp_path, None)}
    base = {t.name: t for t in load_experiment("changes", scale=d.scale).treatments}
    for n, side in ((4, 2.0), (16, 4.0), (64, 8.0)):
        exp = jobs[("paper", n)]
        a = exp.arena_config
        assert (a.n_robots, a.width, a.height, a.n_stations) == (n, side, side, round(2.5 * n))
        assert exp.ticks == 240_000 and exp.window_ticks == 8_000
        m = round(math.sqrt(n / 4))
        for t in exp.treatments:
            moves = [e for e in t.schedule if e.kind == "relocate"]
            others = [e for e in t.schedule if e.kind != "relocate"]
            assert others == [e for e in base[t.name].schedule if e.kind != "relocate"]
            paper = {e.station: e for e in base[t.name].schedule if e.kind == "relocate"}
            assert len(moves) == len(paper) * m * m
            for e in moves:  # station s of tile (i, j) goes where station s % 10 goes
                tile, s = divmod(e.station, 10)
                j, i = divmod(tile, m)
                ref = paper[s]
                assert e.tick == ref.tick
                assert e.x == pytest.approx(i * side / m + ref.x * side / m / 2)
                assert e.y == pytest.approx(j * side / m + ref.y * side / m / 2)
    starts = {a: {t.population for t in jobs[(a, 16)].treatments}
              for a in ("paper", "mu1-online", "odneat")}
    assert starts == {"paper": {"prepared:H"}, "mu1-online": {"random"},
                      "odneat": {"prepared:H"}}
    assert all(str(j.experiment.prepared_dir) == str((tmp_path / "prepare").resolve())
               for j in evaluation_jobs(plan, tmp_path, None))
    # the tuning runs at the tuning size, every configuration of the grid, its settings applied
    paper = [j for j in plan.tuning if j.algorithm == "paper"]
    assert len(paper) == 8 and {j.size for j in plan.tuning} == {16}
    assert {(j.experiment.ea.evaluation_ticks, j.experiment.ea.structural_rate,
             j.experiment.ea.point_range) for j in paper} == {
        (e, s, p) for e in (1250, 2500) for s in (0.05, 0.2) for p in (0.1, 0.2)}
    odneat = {j.experiment.ea.odneat.population_size for j in plan.tuning
              if j.algorithm == "odneat"}
    assert odneat == {20, 40}


def test_the_estimate_of_the_real_run_fits_about_twelve_hours_on_two_cores(tmp_path):
    d = load_definition("benchmark")
    est = estimate_benchmark(make_plan(d, tmp_path, estimate=True), tmp_path, workers=2)
    stages = {s["stage"]: s for s in est["stages"]}
    runs = len(d.algorithms + d.floors) * len(d.sizes) * 4 * d.replicates
    assert stages["evaluation"]["runs"] == runs
    assert stages["tuning"]["runs"] == len(d.algorithms) * 8 * 4 * d.tuning.replicates
    assert 10.0 <= est["expected_hours"] <= 12.5
    # costs: robot-ticks x the declared microseconds per robot-tick at each size
    core = sum(s["core_seconds"] for s in est["stages"])
    assert est["expected_hours"] == pytest.approx(core / 2 / 3600)
    if not registered("frozen"):
        assert "frozen" in est["stand_ins"]


def test_an_algorithm_this_build_lacks_is_refused_before_any_work(tmp_path, monkeypatch):
    d = load_definition(str(write_mini(tmp_path, '"frozen"')))
    # a definition written for a build with more algorithms than this one
    monkeypatch.setattr(bm, "_unavailable", lambda d, chosen: [a for a in chosen
                                                               if a == "frozen"])
    with pytest.raises(ConfigError, match="frozen not in this build.*--algorithms"):
        run_benchmark(d, tmp_path / "b", workers=1, quiet=True, say=lambda s: None)
    assert not (tmp_path / "b").exists()


# -- the choice --------------------------------------------------------------------

def test_the_choice_takes_the_best_score_and_the_first_of_ties(monkeypatch):
    means = {"a": [1.0, 3.0, 2.0, 2.0], "b": [5.0, 0.0, 0.0, 5.0], "c": [4.0, 1.0, 1.0, 4.0]}

    def fake(folder):
        v = means[Path(folder).name]
        return pd.DataFrame({"treatment": ["x", "x", "y", "y"], "replicate": [0, 1, 0, 1],
                             "run_mean": v})

    monkeypatch.setattr(bm, "run_means", fake)
    # medians: a (2, 2) -> 2; b (2.5, 2.5) -> 2.5; c (2.5, 2.5) -> 2.5: b, the first of the tie
    name, scores = bm.choose({k: Path(k) for k in ("a", "b", "c")})
    assert name == "b" and scores["score"].tolist() == [2.0, 2.5, 2.5]
    name, _ = bm.choose({k: Path(k) for k in ("c", "b", "a")})
    assert name == "c"


@pytest.fixture(scope="module")
def mini_run(tmp_path_factory):
    """The mini benchmark, run once: (folder, the folders the choice read)."""
    tmp = tmp_path_factory.mktemp("bench")
    d = load_definition(str(write_mini(tmp)))
    read: list[Path] = []
    original = bm.read_windows
    lines: list[str] = []

    def spy(folder):
        read.append(Path(folder))
        return original(folder)

    bm.read_windows = spy
    try:
        choice_calls = []
        real_write = bm._write_choice

        def write(plan, out):
            choice_calls.append(list(read))
            read.clear()
            result = real_write(plan, out)
            choice_calls.append(list(read))
            return result

        first: list[str] = []
        # one algorithm first, then all: a later call adds to the folder (and resumes it)
        run_benchmark(d, tmp / "b", algorithms=["paper"], workers=1, quiet=True,
                      say=first.append)
        bm._write_choice = write
        run_benchmark(d, tmp / "b", workers=1, quiet=True, say=lines.append)
    finally:
        bm.read_windows = original
        bm._write_choice = real_write
    return tmp / "b", choice_calls[1], lines, d


def test_a_later_call_adds_algorithms_and_keeps_what_is_finished(mini_run):
    out, _, lines, _ = mini_run
    finished = {line.split(": ", 1)[1] for line in lines if line.endswith("(finished)")}
    assert {f for f in finished if "paper" in f or "preparation" in f} == finished
    assert len(finished) == 1 + 2 + 2  # preparation, paper's 2 tunings and 2 evaluations
    record = json.loads((out / "benchmark.json").read_text())
    assert record["algorithms"] == ["paper", "mu1-online"]


def test_the_choice_reads_only_tuning_runs_and_the_evaluation_only_evaluation_seeds(mini_run):
    out, read, lines, d = mini_run
    assert read and all(p.resolve().is_relative_to((out / "tuning").resolve()) for p in read)
    choice = json.loads((out / "tuning" / "choice.json").read_text())
    assert all(f.startswith("tuning/") for f in choice["read"])
    assert set(choice["chosen"]) == {"paper", "mu1-online"}
    assert len(choice["configurations"]) == 4
    # the seeds the folders ran with, as saved next to their results
    saved = {p.parent.relative_to(out).as_posix(): tomllib.loads(p.read_text())["seed"]
             for p in out.rglob("experiment.toml") if "preparation" not in p.parts}
    tuning = {s for k, s in saved.items() if k.startswith("tuning/")}
    evaluation = {s for k, s in saved.items() if k.startswith("evaluation/")}
    assert len(tuning) == 1 and len(evaluation) == 1 and tuning.isdisjoint(evaluation)
    assert tuning.isdisjoint({saved["prepare"]}) and evaluation.isdisjoint({saved["prepare"]})
    assert len([k for k in saved if k.startswith("evaluation/")]) == 4
    # the evaluation runs the chosen configuration
    paper = tomllib.loads((out / "evaluation" / "paper-n16" / "experiment.toml").read_text())
    assert paper["ea"]["structural_rate"] == choice["chosen"]["paper"]["settings"][
        "ea.structural_rate"]
    assert any("chosen for paper" in line for line in lines)


def test_a_finished_benchmark_resumes_as_finished_and_refuses_another(mini_run, tmp_path):
    out, _, _, d = mini_run
    lines: list[str] = []
    run_benchmark(d, out, workers=1, quiet=True, say=lines.append)
    steps = [line for line in lines if "chosen for" not in line]
    assert len(steps) == 1 + 4 + 4 and all(line.endswith("(finished)") for line in steps)
    with pytest.raises(OutputDirError, match="another benchmark"):
        run_benchmark(d, out, scale=0.003, workers=1, quiet=True, say=lambda s: None)
    # a finished folder that holds another experiment than the plan's is refused
    config = out / "evaluation" / "paper-n4" / "experiment.toml"
    text = config.read_text()
    try:
        config.write_text(text.replace(f"seed = {d_seed(out)}", "seed = 1", 1))
        with pytest.raises(OutputDirError, match="different experiment .'seed' differs"):
            run_benchmark(d, out, workers=1, quiet=True, say=lambda s: None)
    finally:
        config.write_text(text)
    # a damaged choice is refused, not silently replaced
    path = out / "tuning" / "choice.json"
    saved = path.read_text()
    try:
        path.write_text(saved.replace('"chosen": true', '"chosen": false', 1))
        with pytest.raises(OutputDirError, match="choice.json differs"):
            run_benchmark(d, out, workers=1, quiet=True, say=lambda s: None)
    finally:
        path.write_text(saved)


def test_a_benchmark_resumes_from_another_working_directory(mini_run, tmp_path, monkeypatch):
    out, _, _, d = mini_run
    monkeypatch.chdir(tmp_path)  # no path of the plan may hang on the working directory
    lines: list[str] = []
    run_benchmark(d, out, workers=1, quiet=True, say=lines.append)
    assert all(line.endswith("(finished)") for line in lines if "chosen for" not in line)


def d_seed(out: Path) -> int:
    return json.loads((out / "benchmark.json").read_text())["seeds"]["evaluation"]


def test_a_grid_of_configurations_that_run_the_same_is_refused(tmp_path):
    text = write_mini(tmp_path).read_text().replace(
        '[algorithm.mu1-online]', '[algorithm.odneat]\npopulation = "prepared"\n'
        'grid = { "ea.odneat.maturation" = [0, 2500] }\n'
        'reasons = { "ea.odneat.maturation" = "a test grid" }\n[algorithm.mu1-online]'
    ).replace('algorithms = ["paper", "mu1-online"]',
              'algorithms = ["paper", "mu1-online", "odneat"]')
    path = tmp_path / "same.toml"
    path.write_text(text)
    d = load_definition(str(path))
    # at 2,500 ticks a period and 0.02 energy a tick a lifetime ends at 5,000 at the earliest
    with pytest.raises(ConfigError, match=r"odneat's configurations .*maturation=0 and "
                                          r".*maturation=2500 make the same runs"):
        make_plan(d, tmp_path / "b")
    make_plan(d, tmp_path / "c", algorithms=["paper", "mu1-online"])  # without odNEAT: made


def test_an_unfinished_evaluation_is_left_out_of_the_report_and_named(mini_run, tmp_path):
    import shutil

    from swarmevo.analysis.benchmark import make_benchmark_report

    out = tmp_path / "b"
    shutil.copytree(mini_run[0], out)
    manifest = out / "evaluation" / "paper-n16" / "manifest.json"
    manifest.write_text(manifest.read_text().replace('"complete": true', '"complete": false'))
    rep = make_benchmark_report(out, formats=("png",), out_dir=tmp_path / "r")
    perf = pd.read_csv(rep / "performance.csv")
    assert not ((perf["algorithm"] == "paper") & (perf["size"] == 16)).any()
    assert ((perf["algorithm"] == "paper") & (perf["size"] == 4)).any()
    assert "paper at 16 robots (unfinished)" in (rep / "report.md").read_text()


def test_the_report_has_every_table_and_the_grid_figure(mini_run):
    from swarmevo.analysis.benchmark import make_benchmark_report

    out, _, _, _ = mini_run
    rep = make_benchmark_report(out, formats=("png",))
    for f in ("performance.csv", "ranking.csv", "ranking_by_population.csv", "floors.csv",
              "recovery_summary.csv", "gene_flow.csv", "tuning.csv", "benchmark.png",
              "floors_random.csv", "coping.csv"):
        assert (rep / f).is_file(), f
    perf = pd.read_csv(rep / "performance.csv")
    assert len(perf) == 2 * 2 * 4 and (perf["n"] == 2).all()
    assert ((perf["ci_low"] <= perf["median_run_mean"])
            & (perf["median_run_mean"] <= perf["ci_high"])).all()
    rank = pd.read_csv(rep / "ranking.csv")
    assert set(rank["size"].astype(str)) == {"all", "4", "16"}
    assert set(pd.read_csv(rep / "ranking_by_population.csv")["population"]) == {0, 1}
    rec = pd.read_csv(rep / "recovery_summary.csv")
    assert {"median_level", "median_drop", "median_recovery_ticks", "recovered"} <= set(rec)
    text = (rep / "report.md").read_text()
    assert len(pd.read_csv(rep / "coping.csv")) == 2 * 4  # sizes x conditions
    for section in ("## Ranking", "## Who copes best", "## Beats the frozen floor",
                    "## Recovery", "## Gene flow", "## Tuning"):
        assert section in text
    assert "No frozen floor in these results" in text
    assert "No random floor in these results" in text


def test_a_cells_interval_does_not_move_when_other_cells_are_added():
    from swarmevo.analysis.benchmark import performance_table

    rng = np.random.default_rng(3)
    rows = [{"algorithm": a, "size": 4, "condition": c, "run_mean": float(v),
             "last_window": float(v)}
            for a in ("x", "y") for c in ("sudden", "gradual") for v in rng.normal(100, 20, 21)]
    both = performance_table(pd.DataFrame(rows)).set_index(["algorithm", "condition"])
    alone = performance_table(pd.DataFrame([r for r in rows if r["algorithm"] == "y"]))
    alone = alone.set_index(["algorithm", "condition"])
    pd.testing.assert_frame_equal(both.loc[alone.index], alone)
    assert both.loc[("x", "sudden"), "ci_low"] != both.loc[("y", "sudden"), "ci_low"]


def test_the_floor_test_is_one_sided_and_holm_corrected():
    from swarmevo.analysis.benchmark import floor_tests

    rows = []
    for cell, shift in (("a", 10.0), ("b", 0.0), ("c", -10.0)):
        for r in range(8):
            rows.append({"algorithm": "x", "size": 4, "condition": cell, "run_mean": r + shift})
            rows.append({"algorithm": "frozen", "size": 4, "condition": cell, "run_mean": r})
    t = floor_tests(pd.DataFrame(rows)).set_index("condition")
    assert t.loc["a", "beats_floor"] and not t.loc["b", "beats_floor"]
    assert not t.loc["c", "beats_floor"] and t.loc["c", "p"] > 0.99
    assert (t["p_holm"] >= t["p"]).all()


def test_who_copes_best_names_the_best_algorithm_and_leaves_near_nothing_out_of_recovery():
    from swarmevo.analysis.benchmark import coping_table

    def p(a, c, med, lo, hi):
        return {"algorithm": a, "size": 16, "condition": c, "median_run_mean": med,
                "ci_low": lo, "ci_high": hi}

    perf = pd.DataFrame([p("x", "sudden", 500, 450, 550), p("y", "sudden", 400, 380, 460),
                         p("z", "sudden", 10, 5, 20), p("frozen", "sudden", 900, 850, 950),
                         p("random", "sudden", 100, 90, 110),
                         p("x", "gradual", 300, 250, 350), p("y", "gradual", 420, 360, 500),
                         p("z", "gradual", 20, 5, 25), p("random", "gradual", 100, 90, 110)])
    floors = pd.DataFrame([{"algorithm": a, "size": 16, "condition": c, "p_holm": q}
                           for a, c, q in (("x", "sudden", 0.5), ("y", "gradual", 0.01),
                                           ("y", "sudden", 0.9), ("x", "gradual", 0.7))])
    rec = pd.DataFrame([{"algorithm": a, "size": 16, "condition": c, "recovered": r,
                         "median_drop_share": d}
                        for a, c, r, d in (("x", "sudden", 0.5, 0.3), ("y", "sudden", 0.8, 0.4),
                                           ("z", "sudden", 1.0, 0.0),  # near nothing: left out
                                           ("x", "gradual", 0.8, 0.2), ("x", "gradual", 1.0, 0.2),
                                           ("y", "gradual", 0.8, 0.1))])
    t = coping_table(perf, floors, rec, ["sudden", "gradual"]).set_index("condition")
    assert list(t.index) == ["sudden", "gradual"]
    s, g = t.loc["sudden"], t.loc["gradual"]
    assert (s["best"], s["second"], s["best_median"], s["frozen_median"]) == ("x", "y", 500, 900)
    assert s["intervals_overlap"] and s["best_p_holm_vs_frozen"] == 0.5
    assert (s["most_recovered"], s["recovered_share"]) == ("y", 0.8)
    assert (s["smallest_drop"], s["drop_share"]) == ("x", 0.3)
    assert (g["best"], g["second"]) == ("y", "x") and not g["intervals_overlap"]
    assert g["best_p_holm_vs_frozen"] == 0.01 and math.isnan(g["frozen_median"])
    assert (g["most_recovered"], g["recovered_share"]) == ("x", 0.9)  # mean of two changes
    assert g["smallest_drop"] == "y"


def test_who_copes_best_names_no_recovery_it_cannot_read():
    from swarmevo.analysis.benchmark import coping_table

    def p(a, c, med):
        return {"algorithm": a, "size": 64, "condition": c, "median_run_mean": med,
                "ci_low": med - 10, "ci_high": med + 10}

    rec = pd.DataFrame([{"algorithm": a, "size": 64, "condition": c, "recovered": 0.0,
                         "median_drop_share": d}
                        for a, c, d in (("x", "sudden", 0.6), ("y", "sudden", 0.5),
                                        ("x", "gradual", 0.3), ("y", "gradual", 0.2))])
    no_random = pd.DataFrame([p("x", "sudden", 500), p("y", "sudden", 400),
                              p("x", "gradual", 500), p("y", "gradual", 400)])
    t = coping_table(no_random, pd.DataFrame(), rec, ["sudden", "gradual"])
    assert (t["most_recovered"] == "").all() and (t["smallest_drop"] == "").all()
    assert t["recovered_share"].isna().all()
    with_random = pd.concat([no_random, pd.DataFrame([p("random", "sudden", 100),
                                                      p("random", "gradual", 100)])])
    t = coping_table(with_random, pd.DataFrame(), rec, ["sudden", "gradual"])
    s = t.set_index("condition").loc["sudden"]
    assert (s["most_recovered"], s["recovered_share"]) == ("none", 0.0)  # no run recovered
    assert s["smallest_drop"] == "y"


def test_gene_flow_counts_each_robots_transfers_once():
    from types import SimpleNamespace

    from swarmevo.analysis.benchmark import gene_flow_table

    # two robots, three periods: a running count per robot (0, 1, 3) and (2, 2, 2),
    # so 5 transfers in a run of 1,000 ticks; a second run of 1 (robot 0 only)
    ev = pd.DataFrame({"treatment": "t", "replicate": [0] * 6 + [1] * 2,
                       "robot": [0, 1, 0, 1, 0, 1, 0, 1], "tick": [0, 0, 1, 1, 2, 2, 0, 1],
                       "migrations": [0, 2, 1, 2, 3, 2, 1, 0]})
    res = SimpleNamespace(evaluations=ev, treatments=[SimpleNamespace(name="t")], ticks=1000)
    t = gene_flow_table({("medea", 2): res})
    # (5 + 1) transfers / (2 runs x 2 robots x 1,000 ticks) x 10,000
    assert t["transfers_per_robot_10k_ticks"].tolist() == [15.0]


# -- the command line --------------------------------------------------------------

def test_the_cli_runs_a_benchmark_and_says_bad_input_in_one_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = write_mini(tmp_path)
    runner = CliRunner()
    r = runner.invoke(app, ["run", "benchmark", "--dry-run", "--workers", "2"])
    assert r.exit_code == 0, r.output
    assert "benchmark benchmark-v2" in r.output and "expected: about" in r.output
    for args, message in ((["--algorithms", "nope"], "--algorithms nope"),
                          (["--seed", "3"], "--seed: not for a benchmark"),
                          (["--scale", "0"], "--scale")):
        r = runner.invoke(app, ["run", str(path), *args])
        assert r.exit_code == 2, r.output
        assert message in r.output and len(r.output.strip().splitlines()) == 1
    bad = tmp_path / "bad.toml"
    bad.write_text(MINI.format(floors="").replace("configurations = 2", "configurations = 4"))
    r = runner.invoke(app, ["run", str(bad)])
    assert r.exit_code == 2 and len(r.output.strip().splitlines()) == 1
    r = runner.invoke(app, ["run", "quick", "--algorithms", "paper"])
    assert r.exit_code == 2 and "for a benchmark" in r.output


@pytest.mark.slow
def test_the_builtin_benchmark_runs_end_to_end_at_a_tiny_scale(tmp_path, monkeypatch):
    """The whole pipeline of the built-in definition, all sizes (4, 16, 64), every
    algorithm this build can run: ``swarmevo run benchmark --scale 0.002
    --replicates 2``, then ``swarmevo report``."""
    d = load_definition("benchmark")
    chosen = [a for a in d.algorithms + d.floors if registered(a)]
    try:
        make_plan(d, tmp_path, 0.002, 2, chosen)
    except ConfigError:  # grid keys of algorithms this build lacks: leave them out
        chosen = [a for a in chosen if a in ("paper", "mu1-online", "odneat")] + [
            a for a in d.floors if registered(a)]
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(app, ["run", "benchmark", "--scale", "0.002", "--replicates", "2",
                                 "--algorithms", ",".join(chosen), "--workers", "1",
                                 "--out", "b", "--quiet"])
    assert r.exit_code == 0, r.output
    perf = pd.read_csv(tmp_path / "b" / "report" / "performance.csv")
    assert set(perf["size"]) == {4, 16, 64}
    assert set(perf["algorithm"]) == set(chosen)
    assert len(perf) == len(chosen) * 3 * 4
