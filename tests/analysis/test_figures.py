"""Figures exist, are not blank, and show the plotted colours (checked by pixels)."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib import image  # noqa: E402
from matplotlib.colors import to_rgb  # noqa: E402

from swarmevo.analysis.figures import OKABE_ITO, styles  # noqa: E402
from swarmevo.analysis.load import Treatment  # noqa: E402
from swarmevo.analysis.report import make_report  # noqa: E402
from tests.analysis.synthetic import incremental_results, structural_results  # noqa: E402


def has_colour(img: np.ndarray, colour: str, tol: float = 0.02) -> bool:
    rgb = np.asarray(to_rgb(colour))
    return bool((np.abs(img[..., :3] - rgb) <= tol).all(axis=-1).any())


@pytest.fixture(scope="module")
def structural_report(tmp_path_factory):
    d = structural_results(tmp_path_factory.mktemp("fig"), replicates=4)
    with pytest.warns(UserWarning):
        return make_report(d)


def test_styles_share_colour_across_network_and_dash_perceptrons():
    ts = [Treatment(n, net, s, r) for n, net, s, r in [
        ("P", "P", False, False), ("P-Rec", "P", False, True),
        ("H", "H", False, False), ("H-Rec", "H", False, True)]]
    st = styles(ts, factorial=True)
    assert st["P"][0] == st["H"][0] != st["P-Rec"][0] == st["H-Rec"][0]
    assert st["P"][1] == "--" and st["H"][1] == "-"
    assert len({c for c, _ in styles(ts, factorial=False).values()}) == 4
    assert set(OKABE_ITO) >= {c for c, _ in st.values()}


@pytest.mark.parametrize("stem", ["performance", "endpoints", "evolution", "model_qq"])
def test_png_and_svg_non_empty(structural_report, stem):
    png, svg = structural_report / f"{stem}.png", structural_report / f"{stem}.svg"
    assert png.stat().st_size > 10_000
    assert svg.stat().st_size > 10_000
    assert "<svg" in svg.read_text()[:2000]
    img = image.imread(png)
    assert img.shape[0] > 300 and img.shape[1] > 300
    q = (img[..., :3] * 255).astype(np.int32)
    packed = (q[..., 0] << 16) | (q[..., 1] << 8) | q[..., 2]
    assert len(np.unique(packed)) > 20  # not one colour


@pytest.mark.parametrize("stem", ["performance", "endpoints", "evolution"])
def test_plotted_colours_present(structural_report, stem):
    img = image.imread(structural_report / f"{stem}.png")
    # the factorial uses four colours, one per (struct, rec), shared by P and H
    for colour in OKABE_ITO[:4]:
        assert has_colour(img, colour, tol=0.03 if stem == "endpoints" else 0.02), colour
    svg = (structural_report / f"{stem}.svg").read_text().lower()
    for colour in OKABE_ITO[:4]:
        assert colour.lower() in svg


def test_formats_option(tmp_path):
    d = incremental_results(tmp_path)
    with pytest.warns(UserWarning):
        out = make_report(d, formats=("png",))
    assert (out / "performance.png").exists() and not (out / "performance.svg").exists()
    img = image.imread(out / "performance.png")
    for colour in OKABE_ITO[:4]:
        assert has_colour(img, colour)
    with pytest.raises(ValueError, match="format"):
        make_report(d, formats=("bmp",))
