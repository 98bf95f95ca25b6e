"""The claim study's report (analysis.claim, docs/spec.md §6.3): the z of H-Rec-Struct
against each other H treatment per setting and per prepared population, the claim map."""

import json
import warnings

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from swarmevo.analysis.claim import (  # noqa: E402
    BEST,
    PAPER_Z,
    claim_rows,
    claim_section,
)
from swarmevo.analysis.stats import rank_sum  # noqa: E402
from swarmevo.analysis.sweep import finished_variants as study_variants
from tests.analysis.synthetic import structural_results, write_windows  # noqa: E402


def _sweep(tmp_path, names=("base", "ea.structural_scope=offspring"), reps=10):
    sw = tmp_path / "claim"
    for i, name in enumerate(names):
        d = structural_results(sw / name, replicates=reps, seed=i, evaluations=(i == 0))
        (d / "manifest.json").write_text(json.dumps({"format": "swarmevo-manifest", "complete": True}))
    (sw / "sweep.json").write_text(json.dumps({
        "name": "rate", "experiment": "structural-h", "design": "grid",
        "variants": [{"name": n} for n in names]}))
    return sw


def test_the_pooled_z_is_the_rank_sum_of_the_endpoint_values(tmp_path):
    sw = _sweep(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        variants = study_variants(sw)
        rows = claim_rows(variants)
    assert [v for _, v, _ in variants] == ["base", "ea.structural_scope=offspring"]
    assert set(rows["other"]) == set(PAPER_Z)
    w = pd.read_parquet(sw / "base" / "windows.parquet")
    end = w[w["window"] == w["window"].max()]
    for other in PAPER_Z:
        expect = rank_sum(end.loc[end["treatment"] == BEST, "performance"],
                          end.loc[end["treatment"] == other, "performance"])
        got = rows[(rows["variant"] == "base") & (rows["other"] == other)
                   & (rows["population"] == "all")].iloc[0]
        assert got["z"] == pytest.approx(expect.z)
        assert got["hi"] - got["lo"] == pytest.approx(2 * 1.959963984540054)
        assert got["n_best"] == got["n_other"] == 10


def test_a_variant_where_h_rec_struct_loses_has_negative_z(tmp_path):
    sw = _sweep(tmp_path)
    d = sw / "ea.structural_scope=offspring"
    w = pd.read_parquet(d / "windows.parquet")
    w.loc[w["treatment"] == BEST, "performance"] //= 100
    write_windows(d, w.to_dict("records"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rows = claim_rows(study_variants(sw))
    loses = rows[(rows["variant"] == d.name) & (rows["population"] == "all")]
    assert (loses["z"] < -3).all()
    wins = rows[(rows["variant"] == "base") & (rows["population"] == "all")]
    assert not np.allclose(wins["z"].to_numpy(), loses["z"].to_numpy())


def test_an_unfinished_variant_is_left_out(tmp_path):
    sw = _sweep(tmp_path)
    (sw / "base" / "manifest.json").write_text(json.dumps({"format": "swarmevo-manifest", "complete": False}))
    assert [v for _, v, _ in study_variants(sw)] == ["ea.structural_scope=offspring"]


def test_the_section_writes_the_claim_map_and_the_curves(tmp_path):
    sw = _sweep(tmp_path)
    out = tmp_path / "report"
    out.mkdir()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lines = claim_section(study_variants(sw), out, ("png",))
    text = "\n".join(lines)
    assert "claim-map.png" in text and "setting-curves.png" in text
    for f in ("claim-map.png", "setting-curves.png", "claim_map.csv", "composition.png"):
        assert (out / f).is_file(), f
    assert "swarmevo mutational-load" in text  # no load measured yet: says how


def test_two_sweeps_of_one_name_are_told_apart_by_their_folders(tmp_path):
    # a claim study's rate and readings sweeps both carry the experiment's name
    # and both hold a variant "base": every row, label and report file stays apart
    study = tmp_path / "study"
    study.mkdir()
    for sub in ("rate", "readings"):
        sw = _sweep(tmp_path / sub, names=("base",))
        record = json.loads((sw / "sweep.json").read_text())
        record["name"] = "structural-h"
        (sw / "sweep.json").write_text(json.dumps(record))
        sw.rename(study / sub)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        variants = study_variants(study)
        rows = claim_rows(variants)
    assert [(s, v) for s, v, _ in variants] == [("rate", "base"), ("readings", "base")]
    assert set(rows["sweep"]) == {"readings", "rate"}
    # one sweep alone keeps its recorded name
    assert [s for s, _, _ in study_variants(study / "rate")] == ["structural-h"]
    from swarmevo.analysis.sweep import make_sweep_report

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = make_sweep_report(study, formats=("png",))
    assert (out / "rate-claims.csv").is_file() and (out / "readings-claims.csv").is_file()
