"""Results are reproducible bit for bit: each preset against its stored fingerprint.

If a change is meant to change results (a new default, another summation
order), regenerate ``tests/data/fingerprint-PRESET.json`` with ``python -m
tests.experiment.fingerprint tests/data/fingerprint.toml OUT PRESET`` and say
so in the commit (and in docs/results/README.md: published results name the
commit that made them, which reproduces them bit for bit). The fingerprints
were last regenerated when the network kernel's summation order changed
(docs/spec.md §2): the v1 preset keeps the v1 settings, and the v1 bits are
those of commit 0cc5f81.
"""

from __future__ import annotations

import json

import pytest

from swarmevo.experiment.registry import load_experiment
from swarmevo.experiment.runner import run_experiment
from tests.experiment.fingerprint import DATA, digest

TOML = DATA / "fingerprint.toml"


@pytest.mark.parametrize("preset", ["v1", "v2"])
def test_results_match_the_stored_fingerprint(tmp_path, preset):
    exp = load_experiment(TOML, defaults=preset)
    assert exp.defaults == preset and exp.preparation.defaults == preset
    run_experiment(exp, tmp_path, workers=1, quiet=True)
    stored = json.loads((DATA / f"fingerprint-{preset}.json").read_text())
    assert digest(tmp_path) == stored


def test_v1_preset_is_what_the_v1_code_did():
    v1 = load_experiment(TOML, defaults="v1")
    v2 = load_experiment(TOML)
    assert v1.arena_config.actuator_noise == 0.0 and v2.arena_config.actuator_noise == 0.05
    assert not v1.arena_config.single_station and v2.arena_config.single_station
    assert not v1.arena_config.start_outside_charge_range
    assert v1.selection == "best_last_window" and v2.selection == "matched_pair"
    # a key given in the file wins over the preset
    text = TOML.read_text().replace("[arena]\n", "[arena]\nactuator_noise = 0.01\n", 1)
    path = DATA.parent / "tmp-fingerprint-override.toml"
    try:
        path.write_text(text)
        assert load_experiment(path, defaults="v1").arena_config.actuator_noise == 0.01
    finally:
        path.unlink()
