"""Crafted checkpoints: well-formed, with the right (public) fingerprints, holding
values the rules cannot make. Each is refused with one line before anything
compiled reads it (docs/spec.md §5.6); the intact one resumes to the same results.

A hypothesis fuzz test perturbs one or two values of a real checkpoint and
asserts there is no third outcome: the resume is refused with a UsageError, or
the batch finishes with the uninterrupted run's results bit for bit."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from swarmevo.errors import UsageError
from swarmevo.experiment import OutputDirError, load_experiment, run_experiment
from swarmevo.experiment.storage import read_checkpoint, write_checkpoint
from swarmevo.experiment.worker import BatchRunner

from .helpers import assert_same_runs, stop_after_one_evaluation, write_tiny

TICKS = 5000  # 2 evaluations of 2500 ticks: the checkpoint is at tick 2500


def _setup(folder, toml, batch_size: int) -> dict:
    exp = load_experiment(toml)
    ref = folder / "ref"
    run_experiment(exp, ref, workers=1, quiet=True, batch_size=batch_size)
    out = folder / "stopped"
    results, batches = stop_after_one_evaluation(exp, ref, out, batch_size)
    ck = results.checkpoint(batches[0].batch_id)
    fps = BatchRunner(exp, batches[0], results)._fingerprints()  # the intact one restores
    return {"exp": exp, "toml": toml, "ref": ref, "out": out, "results": results,
            "batch": batches[0], "ck": ck, "good": ck.read_bytes(), "fps": fps}


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    folder = tmp_path_factory.mktemp("crafted")
    return _setup(folder, write_tiny(folder, ticks=TICKS), 3)


def _craft(s: dict, edit) -> None:
    s["ck"].write_bytes(s["good"])
    doc = read_checkpoint(s["ck"], s["fps"])
    edit(doc)
    write_checkpoint(s["ck"], doc, s["fps"])


def _refused(s: dict, edit, match: str) -> str:
    _craft(s, edit)
    try:
        with pytest.raises(OutputDirError, match=r"main-0000\.npz cannot be used") as err:
            BatchRunner(s["exp"], s["batch"], s["results"])
    finally:
        s["ck"].write_bytes(s["good"])
    message = str(err.value)
    assert "\n" not in message and match in message, message
    return message


def _state(d, name):
    return d["arena"]["state"][name]


def _island(d, run=0, robot=0):
    return d["islands"][run][robot]


def _version_2(edit=None):
    """The arena as version 2 held it (an arrival tick per station and robot, which
    a checkpoint written before the slot tables holds), then ``edit`` of that."""
    from swarmevo.arena.ranges import to_dense

    def convert(d):
        arena = d["arena"]
        st = arena["state"]
        st["since"] = to_dense(st.pop("in_range"), st["since"], st["supply"].shape[1])
        arena["version"] = 2
        if edit is not None:
            edit(st)
    return convert


def _set_tick(t):
    def edit(d):
        d["tick"] = t
        d["arena"]["tick"] = t
    return edit


# (what, edit, expected fragment of the one line); the first ones are the
# hostile probe's findings, then one per rule the checks hold
CASES = [
    ("occupant 10^12", lambda d: _state(d, "occupant").__setitem__((0, 0), 10**12),
     "occupant holds 1000000000000, outside [-1, 3]"),
    ("occupant 10^6", lambda d: _state(d, "occupant").__setitem__((1, 2), 10**6),
     "occupant holds 1000000"),
    ("dispensed -10^9", lambda d: _state(d, "dispensed").__setitem__(0, -10**9),
     "dispensed holds -1000000000"),
    ("tick = run length", _set_tick(TICKS), f"tick {TICKS} is not one the run checkpoints at"),
    ("tick -5", _set_tick(-5), "tick -5 is not one"),
    ("tick off the evaluation grid", _set_tick(2000), "tick 2000 is not one"),
    ("arena tick differs", lambda d: d["arena"].__setitem__("tick", 0), "arena tick 0"),
    ("pose NaN", lambda d: _state(d, "pose").__setitem__((0, 0, 0), math.nan),
     "pose x holds nan"),
    ("pose 1e300", lambda d: _state(d, "pose").__setitem__((2, 1, 1), 1e300),
     "pose y holds 1e+300"),
    ("heading 7", lambda d: _state(d, "pose").__setitem__((0, 3, 2), 7.0), "pose heading"),
    ("mode 10^6", lambda d: _state(d, "mode").__setitem__((0, 4), 10**6), "arena mode differs"),
    ("mode 2 where the schedule says 0", lambda d: _state(d, "mode").__setitem__((0, 4), 2),
     "arena mode differs"),
    ("ev_ptr past the events", lambda d: _state(d, "ev_ptr").__setitem__(1, 10**6),
     "arena ev_ptr differs"),
    ("event station 10^6", lambda d: d["arena"]["events"]["ev_station"].__setitem__(0, 10**6),
     "arena ev_station differs"),
    ("station moved", lambda d: _state(d, "stations").__setitem__((0, 0, 0), 0.5),
     "arena stations differs"),
    ("supply beyond max_supply", lambda d: _state(d, "supply").__setitem__((0, 0), 21),
     "supply holds 21"),
    ("charge count -1", lambda d: _state(d, "charge").__setitem__((0, 0), -1), "charge holds -1"),
    ("since after the tick", lambda d: _state(d, "since").__setitem__((0, 0, 0), 10**6),
     "since holds 1000000"),
    ("slot station 10^6", lambda d: _state(d, "in_range").__setitem__((0, 0, 0), 10**6),
     "in_range holds 1000000"),
    ("slot of another station", lambda d: _state(d, "in_range").__setitem__(
        (0, 0, 0), (_state(d, "in_range")[0, 0, 0] + 1) % 10), "since disagrees"),
    ("version 2: since after the tick", _version_2(lambda st: st["since"].__setitem__(
        (0, 0, 0), 10**6)),
     "since holds 1000000"),
    ("version 2: since -5", _version_2(lambda st: st["since"].__setitem__((1, 3, 2), -5)),
     "since holds -5"),
    ("version 2: in range of three stations", _version_2(lambda st: st["since"][0, :3, 0]
     .__setitem__(slice(None), 7)), "more than 2 stations"),
    ("version 2: since of another shape", _version_2(lambda st: st.__setitem__(
        "since", st["since"][:, :-1])), "since (version 2) has another shape"),
    ("score not reset", lambda d: _state(d, "score").__setitem__((0, 0), 5), "score (0 after"),
    ("last_mig -3", lambda d: _state(d, "last_mig").__setitem__((0, 0), -3), "last_mig holds -3"),
    ("blink phase", lambda d: _state(d, "phase").__setitem__((0, 0), 10**6),
     "arena phase differs"),
    ("noise key", lambda d: _state(d, "noise_key").__setitem__(0, 1), "arena noise_key differs"),
    ("network weight 1e308", lambda d: d["arena"]["networks"]["w"].__setitem__(0, 1e308),
     "networks.w holds a value no mutation can reach"),
    ("network link weight NaN", lambda d: d["arena"]["networks"]["link_w"].__setitem__(
        0, math.nan), "networks.link_w"),
    ("network activation 5", lambda d: d["arena"]["networks"]["act"].__setitem__(20, 5.0),
     "networks.act"),
    ("output bias", lambda d: d["arena"]["networks"]["bias"].__setitem__(12, 3.0),
     "an output's bias"),
    ("genome weight 1e308", lambda d: _island(d)["members"][0]["genome"]["links"][0].__setitem__(
        2, 1e308), "a weight of 1e+308 no mutation can reach"),
    ("genome bias -1e308", lambda d: _island(d, 0, 1)["members"][3]["genome"]["nodes"][
        0].__setitem__(1, -1e308), "a bias of 1e+308"),
    ("record own score 1e308", lambda d: _island(d)["members"][0]["record"].__setitem__(
        "own_score", 1e308), "own score 1e+308 is not one an evaluation gives"),
    ("record score sum 1e308", lambda d: _island(d)["members"][1]["record"].__setitem__(
        "offspring_score_sum", 1e308), "offspring score sum 1e+308"),
    ("immortal record: weight 1e4", lambda d: _island(d)["members"][2]["record"].__setitem__(
        "offspring_weight_sum", 1e4), "offspring weight sum 10000 exceeds"),
    ("evaluations", lambda d: _island(d).__setitem__("evaluations", 7), "has 7 evaluations"),
    ("next serial", lambda d: _island(d).__setitem__("next_serial", 10**6),
     "next_serial 1000000 is more than mu"),
    ("island settings", lambda d: _island(d)["params"].__setitem__("clone_weight", 2.0),
     "other settings than the experiment's"),
    ("generator of another seed", lambda d: _island(d)["generator"]["state"].__setitem__(
        "inc", 12345), "not the stream of its seed"),
    ("offspring info slot", lambda d: _island(d)["last"].__setitem__("parent", 10**6),
     "offspring info parent 1000000 is not a slot"),
    ("window_start", lambda d: d.__setitem__("window_start", 1000), "window_start 1000"),
    ("window counter", lambda d: d["window_dispensed"].__setitem__(0, -10**9),
     "window counters disagree"),
    ("windows performance inflated", lambda d: d["rows"][0]["windows"]["performance"]
     .__setitem__(0, 13256), "windows.performance"),
    ("evaluation score", lambda d: d["rows"][0]["evals"]["score"].__setitem__(0, 1e300),
     "evaluations.score"),
    ("a clone with a mate", lambda d: d["rows"][0]["evals"]["recombinant"].__setitem__(
        0, not d["rows"][0]["evals"]["recombinant"][0]), "mate_similarity disagree"),
    ("lineage serial", lambda d: d["rows"][0]["lineage"]["serial"].__setitem__(0, 10**6),
     "lineage.serial"),
    ("lineage robot", lambda d: d["rows"][0]["lineage"]["robot"].__setitem__(0, 10**6),
     "lineage.robot"),
    ("an extra entry", lambda d: d.__setitem__("extra", 1), "other entries"),
]


@pytest.mark.parametrize("what,edit,match", CASES, ids=[c[0] for c in CASES])
def test_crafted_checkpoint_is_refused_in_one_line(setup, what, edit, match):
    _refused(setup, edit, match)


def test_intact_checkpoint_resumes_to_the_same_results(setup, tmp_path):
    s = setup
    out = tmp_path / "resumed"
    shutil.copytree(s["out"], out)
    run_experiment(s["exp"], out, workers=1, quiet=True)
    assert_same_runs(out, s["ref"], [r for b in [s["batch"]] for r in b.runs])


def test_a_checkpoint_of_version_2_resumes_to_the_same_results(setup, tmp_path):
    """A checkpoint written before the slot tables (one arrival tick per station and
    robot) is converted at load and resumes to the uninterrupted run's bits (with
    robots in range at the cut: tests/arena/test_ranges.py)."""
    s = setup
    out = tmp_path / "resumed"
    shutil.copytree(s["out"], out)
    from swarmevo.experiment.storage import ResultsDir

    ck = ResultsDir(out).checkpoint(s["batch"].batch_id)
    doc = read_checkpoint(ck, s["fps"])
    _version_2()(doc)
    assert doc["arena"]["state"]["since"].ndim == 3 and "in_range" not in doc["arena"]["state"]
    write_checkpoint(ck, doc, s["fps"])
    run_experiment(s["exp"], out, workers=1, quiet=True)
    assert_same_runs(out, s["ref"], s["batch"].runs)


def test_a_crafted_checkpoint_stops_the_run_before_any_batch_runs(setup, tmp_path):
    """Batch 1's checkpoint is crafted: the run refuses it before batch 0 (no
    checkpoint, first in the plan) runs at all, with exit code 2 and one line."""
    s = setup
    out = tmp_path / "two"
    results, batches = stop_after_one_evaluation(s["exp"], s["ref"], out, which=(1,))
    ck = results.checkpoint(batches[1].batch_id)
    fps = BatchRunner(s["exp"], batches[1], results)._fingerprints()
    doc = read_checkpoint(ck, fps)
    doc["arena"]["state"]["occupant"][0, 0] = 10**12
    write_checkpoint(ck, doc, fps)
    res = subprocess.run([sys.executable, "-m", "swarmevo.cli", "run", str(s["toml"]),
                          "--out", str(out), "--workers", "1", "--quiet"],
                         capture_output=True, text=True, timeout=300)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1, res.stderr
    assert "main-0001.npz cannot be used (arena occupant holds 1000000000000" in lines[0]
    assert not (out / "parts").exists()  # nothing ran, not even the intact batch


# -- fuzz ----------------------------------------------------------------------------
# Values the rules never allow where a value lies in a range (negative counts,
# indices far out of range, non-finite and huge floats), and any change of a
# value the experiment fixes. Left out, by construction: an in-range change of
# state that depends on the run's history (a pose moved a millimetre, a
# generator's position in its stream, a flag flipped): such a checkpoint is one
# the run could have written, and only a secret key could tell it apart.
EXAMPLES = int(os.environ.get("SWARMEVO_FUZZ_EXAMPLES", "40"))  # more: a longer search
HOSTILE_INTS = (-5, -10**9, 10**6, 10**12, 2**62, -2**62 - 1, 2**63 - 1)
HOSTILE_FLOATS = (math.nan, math.inf, -math.inf, 1e300, -1e300, 1e308, -5.0, 1e6)


def _leaves(value, path=()):
    """(path, kind) of every number (or string) of a checkpoint document: arrays
    of numbers or strings, JSON ints and floats; generator states left out but
    their increment (a seed's, fixed)."""
    if isinstance(value, dict):
        for k, v in value.items():
            if k == "generator":
                yield (*path, k, "state", "inc"), "int"
                continue
            yield from _leaves(v, (*path, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _leaves(v, (*path, i))
    elif isinstance(value, np.ndarray):
        if value.size and value.dtype.kind in "iuf":
            yield path, "array"
        elif value.size and value.dtype.kind == "U":
            yield path, "strings"
    elif isinstance(value, bool) or value is None or isinstance(value, str):
        return
    elif isinstance(value, int):
        yield path, "int"
    elif isinstance(value, float):
        yield path, "float"


def _get(doc, path):
    for k in path:
        doc = doc[k]
    return doc


def _hostile(dtype: np.dtype, v: int) -> object:
    """Hostile value number ``v`` for an element of ``dtype`` (an integer clipped
    to what the dtype holds)."""
    if dtype.kind == "f":
        return HOSTILE_FLOATS[v % len(HOSTILE_FLOATS)]
    info = np.iinfo(dtype)
    return min(max(HOSTILE_INTS[v % len(HOSTILE_INTS)], int(info.min)), int(info.max))


def _perturbation(leaves):
    """(leaf, element, hostile value number)."""
    return st.tuples(st.sampled_from(leaves), st.integers(0, 1 << 30), st.integers(0, 63))


def _apply(doc, perturbation) -> None:
    """Set the element to hostile value number ``v``; one number in eight writes the
    element's own value back (a checkpoint rewritten as it was must resume)."""
    (path, kind), k, v = perturbation
    same = v % 8 == 7
    if kind in ("array", "strings"):
        a = _get(doc, path)
        i = np.unravel_index(k % a.size, a.shape)
        a[i] = a[i] if same else "x" if kind == "strings" else _hostile(a.dtype, v)
    else:
        parent = _get(doc, path[:-1])
        if not same:
            parent[path[-1]] = _hostile(np.dtype(np.float64 if kind == "float" else np.int64),
                                        v)


@pytest.fixture(scope="module", params=["paper", "baselines"])
def fuzzed(request, setup, tmp_path_factory):
    """A stopped batch of the paper's islands (``setup``), or of every algorithm
    (the baselines' experiment of test_algorithms: one batch of 8 runs)."""
    if request.param == "paper":
        s = setup
    else:
        from .test_algorithms import BASE

        folder = tmp_path_factory.mktemp("crafted-baselines")
        toml = folder / "baselines.toml"
        toml.write_text(BASE.format(ticks=3000, robots=4))
        s = _setup(folder, toml, 8)
    return s, sorted(_leaves(read_checkpoint(s["ck"], s["fps"])), key=repr)


def test_fuzz_a_crafted_checkpoint_is_refused_or_changes_nothing(fuzzed, tmp_path_factory):
    s, leaves = fuzzed
    assert len(leaves) > 500  # every array and number of the document, not a sample
    out = tmp_path_factory.mktemp("fuzz") / "out"
    shutil.copytree(s["out"], out)
    from swarmevo.experiment.storage import ResultsDir

    results = ResultsDir(out)
    ck = results.checkpoint(s["batch"].batch_id)
    outcomes = {"refused": 0, "identical": 0}

    @settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))
    @example([(leaves[0], 0, 7)])  # rewritten as it was: it resumes
    @given(st.lists(_perturbation(leaves), min_size=1, max_size=2))
    def check(perturbations):
        # a gene value inside what mutation can reach is a state the run could have
        # produced: undetectable by design (docs/spec.md §5.6), so not drawn
        assume(not any("genome" in p[0][0] and p[2] % 8 != 7
                       and abs(HOSTILE_FLOATS[p[2] % len(HOSTILE_FLOATS)]) < 1e3
                       for p in perturbations if p[0][1] in ("float", "array")))
        doc = read_checkpoint(s["ck"], s["fps"])  # the good one, untouched on disk
        for p in perturbations:
            _apply(doc, p)
        write_checkpoint(ck, doc, s["fps"])
        try:
            runner = BatchRunner(s["exp"], s["batch"], results)
        except UsageError as err:
            assert "\n" not in str(err)
            outcomes["refused"] += 1
            return
        assert runner.run()
        assert_same_runs(out, s["ref"], s["batch"].runs)
        outcomes["identical"] += 1

    check()
    print(outcomes)
    assert outcomes["refused"] > 0 and outcomes["identical"] > 0  # both outcomes were tried
