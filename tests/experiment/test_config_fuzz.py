"""Hostile experiment files: a clear one-line error or a valid experiment, never a
traceback, a hang or a huge allocation (docs/spec.md §4.9)."""

from __future__ import annotations

import math
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from swarmevo.arena.config import ArenaConfig
from swarmevo.cli import app
from swarmevo.errors import ConfigError
from swarmevo.experiment.config import EASettings, Experiment, parse_experiment

BASE = {"name": "fuzz", "ticks": 5000, "window_ticks": 2500, "replicates": 1,
        "treatments": [{"name": "H", "network": "H"}]}
HOSTILE = st.one_of(
    st.sampled_from([0, -1, 1, 2**63, 10**400, -(10**30), 10**9, 1e308, -1e308, math.inf,
                     -math.inf, math.nan, 1e-9, 1e-300, True, False, "", "2", "x" * 1000,
                     [], [1, 2, 3], [[1.0, 2.0]] * 3, {}, {"a": 1}, None]),
    st.integers(), st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=20),
    st.lists(st.floats(allow_nan=False), max_size=4),
)
SECTIONS = {
    "arena": sorted(ArenaConfig.model_fields),
    "ea": sorted(EASettings.model_fields),
    None: sorted(set(Experiment.model_fields) - {"arena", "ea", "preparation", "treatments"}),
    "treatment": ["name", "network", "structural", "recombination", "population", "schedule"],
}


def _config(section, key, value):
    data = {**BASE, "treatments": [dict(BASE["treatments"][0])]}
    if section is None:
        data[key] = value
    elif section == "treatment":
        data["treatments"][0][key] = value
    else:
        data[section] = {key: value}
    return data


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(list(SECTIONS)).flatmap(
    lambda s: st.tuples(st.just(s), st.sampled_from(SECTIONS[s]), HOSTILE)))
def test_any_single_hostile_value_is_a_one_line_error_or_valid(case):
    section, key, value = case
    t0 = time.monotonic()
    try:
        exp = parse_experiment(_config(section, key, value), "fuzz.toml")
    except ConfigError as err:
        text = str(err)
        assert text.startswith("fuzz.toml: ") and "\n" not in text and len(text) < 2000
    else:
        assert exp.n_runs >= 1 and exp.arena_ticks >= 1
    # placement tests a candidate only against the boxes and centres near it, so
    # even the largest valid arena (4,096 robots) is placed in well under a second
    assert time.monotonic() - t0 < 10


@pytest.mark.parametrize("toml", [
    "[arena]\npoint_range = inf",
    "[ea]\npoint_range = inf", "[ea]\npoint_range = 1e308", "[ea]\ninit_weight_range = 1e308",
    "[arena]\nmax_wheel_speed = 1e308", "[ea]\nmax_redraws = 1_000_000_000",
    "[ea]\nmu = 10000000", "replicates = 1000000000", "[arena]\nwidth = 1e9",
    "[arena]\nstripe_length = 1e-9", "[arena]\nn_stations = 1000\nplacement_attempts = 1000000000",
    "[arena]\nn_robots = true", "[arena]\nn_robots = 4.0", '[arena]\nwidth = "2"',
    "[ea]\ninitial_hidden = 100000", "seed = -1",
])
def test_reported_hostile_configs_exit_2_with_one_line(tmp_path, toml):
    head, _, section = toml.rpartition("\n") if toml.startswith("[") else ("", "", toml)
    text = (f'name = "x"\nticks = 5000\nwindow_ticks = 2500\n'
            f'{section if not head else ""}\n'
            '[[treatments]]\nname = "H"\nnetwork = "H"\n'
            f'{toml if head else ""}\n')
    path = tmp_path / "bad.toml"
    path.write_text(text)
    t0 = time.monotonic()
    r = CliRunner().invoke(app, ["run", str(path), "--dry-run", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2, r.output
    lines = [line for line in r.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("swarmevo: error:")
    assert time.monotonic() - t0 < 20


def test_scale_inf_is_a_usage_error(tmp_path):
    r = CliRunner().invoke(app, ["run", "quick", "--scale", "inf", "--dry-run"])
    assert r.exit_code == 2 and "--scale" in r.output


def test_a_population_name_too_long_for_the_file_system_is_one_line():
    # found by the fuzz test above: os.stat raised "File name too long"
    for value in ("x" * 5000, "a\x00b", "~nosuchuser_zz/x.json"):
        try:
            parse_experiment(_config("treatment", "population", value), "fuzz.toml")
        except ConfigError as err:
            text = str(err)
            assert text.startswith("fuzz.toml: treatments[0].population") and "\n" not in text
            assert len(text) < 2000
        else:
            raise AssertionError(f"{value[:20]!r} was accepted")
