"""Overrides, sweep files and TOML files: bounded, and one line when at fault.

Every ``--replicates``/``--seed``/``--scale`` goes through the experiment model
the file goes through; sweep grids are capped; sweep and variant names are
single folder names; a TOML file too large or nested too deep is refused
before it is parsed (docs/spec.md §4.9, §6).
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from swarmevo.cli import app
from swarmevo.errors import ConfigError
from swarmevo.experiment.config import (
    MAX_KEY_DEPTH,
    MAX_REPLICATES,
    MAX_TICKS,
    _deepest_key,
    read_toml,
)
from swarmevo.experiment.registry import load_experiment
from swarmevo.experiment.sweep import (
    MAX_VARIANTS,
    Sweep,
    load_sweeps,
    parse_vary,
    read_sweep_file,
    variants,
)

from .helpers import write_tiny

LIMIT_S = 10.0


def _one_line_exit_2(result, *words: str) -> None:
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("swarmevo: error: "), result.output
    for w in words:
        assert w in lines[0], result.output


# -- CLI overrides ------------------------------------------------------------------

@pytest.mark.parametrize("args, words", [
    (["--replicates", "1000000000", "--dry-run"], ["--replicates", "10000"]),
    (["--seed", str(10**23), "--dry-run"], ["--seed", "seed"]),
    (["--seed", "-1", "--dry-run"], ["--seed"]),
])
def test_cli_overrides_out_of_bounds_are_one_line_exit_2(args, words):
    start = time.monotonic()
    r = CliRunner().invoke(app, ["run", "quick", *args])
    assert time.monotonic() - start < LIMIT_S
    _one_line_exit_2(r, *words)


def test_seed_in_float_notation_is_refused():
    r = CliRunner().invoke(app, ["run", "quick", "--seed", "1e23", "--dry-run"])
    assert r.exit_code == 2 and "--seed" in r.output


def test_scale_that_makes_the_run_too_long_is_refused(tmp_path):
    path = tmp_path / "long.toml"
    path.write_text(write_tiny(tmp_path).read_text().replace("ticks = 7500",
                                                             f"ticks = {MAX_TICKS}"))
    with pytest.raises(ConfigError, match="--scale 2.*ticks"):
        load_experiment(str(path), scale=2.0)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(replicates=st.one_of(st.none(), st.integers(-5, 2 * MAX_REPLICATES),
                            st.integers(10**9, 10**30), st.booleans()),
       seed=st.one_of(st.none(), st.integers(-(2**70), 2**70)),
       scale=st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True),
                       st.integers(-3, 3000)))
def test_fuzz_overrides_validated_like_the_file(replicates, seed, scale):
    try:
        exp = load_experiment("quick", replicates=replicates, seed=seed, scale=scale)
    except ConfigError as err:
        assert "\n" not in str(err)
        return
    assert 1 <= exp.replicates <= MAX_REPLICATES and 0 <= exp.seed <= 2**63 - 1
    assert 1 <= exp.ticks <= MAX_TICKS
    assert exp.preparation is None or exp.preparation.seed == exp.seed
    if replicates is not None:
        assert exp.replicates == replicates and not isinstance(replicates, bool)


# -- sweeps -------------------------------------------------------------------------

@pytest.mark.parametrize("name", [".", "..", "a/b", "../x", "", "-x", "x" * 300, "a\\b"])
def test_sweep_names_are_single_folder_names(tmp_path, name):
    f = tmp_path / "s.toml"
    f.write_text(tomli_w.dumps({"sweep": [{"name": name, "experiment": "quick",
                                           "vary": {"ea.mu": [5]}}]}))
    with pytest.raises(ConfigError, match="sweep name"):
        read_sweep_file(f)
    r = CliRunner().invoke(app, ["sweep", str(f), "--dry-run", "--out", str(tmp_path / "o")])
    _one_line_exit_2(r, "sweep name")
    assert not (tmp_path / "o").exists() and not (tmp_path.parent / "x").exists()


def test_a_grid_of_8_keys_by_10_values_is_refused_at_once():
    keys = ["mu", "point_rate", "point_range", "structural_rate", "delete_fraction",
            "init_weight_range", "init_bias_range", "output_bias"]
    args = ["sweep", "quick", "--design", "grid", "--dry-run"]
    for k in keys:
        args += ["--vary", f"ea.{k}=" + ",".join(str(v) for v in range(1, 11))]
    start = time.monotonic()
    r = CliRunner().invoke(app, args)
    assert time.monotonic() - start < LIMIT_S
    _one_line_exit_2(r, "100,000,001 variants", f"at most {MAX_VARIANTS:,}")


def test_the_cap_counts_what_variants_would_list(tmp_path):
    path = str(write_tiny(tmp_path))
    s = Sweep("s", path, {"ea.mu": [5, 20], "ea.max_redraws": [3, 4, 5]}, design="grid")
    assert len(variants(s)) <= 1 + 2 * 3
    s = Sweep("s", path, {"ea.mu": [5, 20], "ea.max_redraws": [3, 4, 5]})
    assert len(variants(s)) <= 1 + 2 + 3


@pytest.mark.parametrize("table, words", [
    ({"scale": "x"}, "scale 'x'"),
    ({"scale": 0}, "scale 0"),
    ({"scale": True}, "scale True"),
    ({"replicates": 10**9}, "replicates"),
    ({"replicates": 1.5}, "replicates"),
    ({"defaults": "v9"}, "defaults"),
    ({"defaults": ["v1"]}, "defaults"),
    ({"design": 3}, "design"),
    ({"experiment": 3}, "experiment"),
    ({"name": 3}, "sweep name"),
    ({"vary": {"ea.mu": list(range(2000))}}, "values"),
])
def test_sweep_file_values_of_the_wrong_kind_are_one_line(tmp_path, table, words):
    f = tmp_path / "s.toml"
    f.write_text(tomli_w.dumps({"sweep": [{"name": "s", "experiment": "quick",
                                           "vary": {"ea.mu": [5]}, **table}]}))
    r = CliRunner().invoke(app, ["sweep", str(f), "--dry-run", "--out", str(tmp_path / "o")])
    _one_line_exit_2(r, words)


def test_a_sweep_table_that_is_not_a_table(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("sweep = [1, 2]\n")
    with pytest.raises(ConfigError, match="not a int"):
        read_sweep_file(f)


def test_vary_values_meant_as_toml_but_broken_are_refused():
    assert parse_vary(["arena.recharge_rule=nobody_charging"]) == {
        "arena.recharge_rule": ["nobody_charging"]}
    with pytest.raises(ConfigError, match="not a TOML value"):
        parse_vary(["ea.similarity_window=" + "[" * 5000 + "]" * 5000])
    with pytest.raises(ConfigError, match="not a TOML value"):
        parse_vary(["ea.similarity_window=[0.4"])


_VALUE = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-(2**70), 2**70),
              st.floats(allow_nan=True), st.text(max_size=8)),
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=12)
_KEYS = st.sampled_from(["name", "experiment", "vary", "design", "scale", "replicates",
                         "defaults", "other"])


def _toml(doc) -> str | None:
    """The TOML of ``doc`` (None where TOML cannot hold it: None, NaN keys...)."""
    def clean(v):
        if v is None:
            raise ValueError
        if isinstance(v, dict):
            return {str(k): clean(x) for k, x in v.items()}
        if isinstance(v, list):
            return [clean(x) for x in v]
        return v
    try:
        return tomli_w.dumps(clean(doc))
    except (ValueError, TypeError, OverflowError):
        return None


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tables=st.lists(st.dictionaries(_KEYS, _VALUE, max_size=7), min_size=1, max_size=3),
       extra=st.dictionaries(st.sampled_from(["sweep", "x"]), _VALUE, max_size=1))
def test_fuzz_sweep_files_are_read_or_refused_in_one_line(tmp_path_factory, tables, extra):
    base = {"name": "s", "experiment": "quick", "vary": {"ea.mu": [5]}}
    text = _toml({"sweep": [{**base, **t} for t in tables], **extra})
    if text is None:
        return
    f = tmp_path_factory.mktemp("sw") / "s.toml"
    f.write_text(text)
    start = time.monotonic()
    try:
        sweeps = load_sweeps(str(f))
    except ConfigError as err:
        assert "\n" not in str(err).strip()
        return
    finally:
        assert time.monotonic() - start < LIMIT_S
    for s in sweeps:
        assert s.name not in (".", "..") and "/" not in s.name


# -- TOML files ---------------------------------------------------------------------

@pytest.mark.parametrize("text", [
    "a = " + "[" * 100_000 + "]" * 100_000,
    "a = " + "{b = " * 100_000 + "1" + "}" * 100_000,
    "[arena]\n" + "a." * 50_000 + "b = 1\n",
    "[" + "a." * 50_000 + "b]\n",
    "x = 1\n" * 200_000,
])
@pytest.mark.parametrize("command", ["run", "sweep"])
def test_toml_nested_or_sized_beyond_bounds_is_one_line(tmp_path, text, command):
    f = tmp_path / "deep.toml"
    f.write_text(text)
    start = time.monotonic()
    r = CliRunner().invoke(app, [command, str(f), "--dry-run"])
    assert time.monotonic() - start < LIMIT_S
    _one_line_exit_2(r, str(f))


def test_key_depth_scan_ignores_strings_comments_and_floats():
    assert _deepest_key('a.b.c = 1') == 2
    assert _deepest_key('x = [0.5, 0.98, 1.5e3]\n"a.b.c.d" = 1\n# a.b.c.d.e\n') <= 1
    assert _deepest_key("s = '''a.b.c.d\n.e.f = 1'''\n[t.u]\n") == 1
    assert _deepest_key("{a.b.c = 1}") == 2
    deep = "a" + ".a" * (MAX_KEY_DEPTH + 1) + " = 1"
    with pytest.raises(ConfigError, match="dotted parts"):
        read_toml(deep, "f.toml")
    ok = "a" + ".a" * MAX_KEY_DEPTH + " = 1"
    assert read_toml(ok, "f.toml")


def test_builtin_experiments_are_within_the_toml_bounds():
    from importlib import resources

    folder = resources.files("swarmevo.experiment").joinpath("builtin")
    for p in [*folder.iterdir(), *folder.joinpath("sweeps").iterdir()]:
        if p.name.endswith(".toml"):
            read_toml(p.read_text("utf-8"), p.name)


def test_a_fifo_experiment_file_is_refused_not_waited_on(tmp_path):
    import os

    fifo = tmp_path / "x.toml"
    os.mkfifo(fifo)
    start = time.monotonic()
    with pytest.raises(ConfigError, match="not a regular file"):
        load_experiment(str(fifo))
    assert time.monotonic() - start < LIMIT_S


def test_report_reads_a_deep_experiment_toml_as_damaged(tmp_path):
    d = Path(tmp_path) / "r"
    d.mkdir()
    (d / "experiment.toml").write_text("a = " + "[" * 100_000 + "]" * 100_000)
    r = CliRunner().invoke(app, ["report", str(d)])
    _one_line_exit_2(r, "experiment.toml")


def test_sweep_options_on_a_sweep_file_are_checked_as_its_values(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(tomli_w.dumps({"sweep": [{"name": "s", "experiment": "quick",
                                           "vary": {"ea.mu": [5]}}]}))
    for opt, value in (("--replicates", "1000000000"), ("--scale", "5000")):
        r = CliRunner().invoke(app, ["sweep", str(f), opt, value, "--dry-run"])
        _one_line_exit_2(r, opt.strip("-"))


@pytest.mark.parametrize("record", [
    {"format": "swarmevo-sweep", "variants": [{"name": ".."}]},
    {"format": "swarmevo-sweep", "variants": [{"name": "../../etc"}]},
    {"format": "swarmevo-sweep", "variants": ["base"]},
    {"format": "swarmevo-sweep", "variants": 3},
    [1, 2],
])
def test_report_refuses_a_sweep_record_naming_folders_outside(tmp_path, record):
    import json

    (tmp_path / "sweep.json").write_text(json.dumps(record))
    _one_line_exit_2(CliRunner().invoke(app, ["report", str(tmp_path)]), "sweep.json")
