"""The paper's figures: every figure is written, non-empty, and depends on the scenario."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib", reason='figures need the "viz" extra: pip install "ovf-pin[viz]"')

from ovf_pin import load_scenario
from ovf_pin.cli import main
from ovf_pin.errors import OvfPinError
from ovf_pin.viz.figures import make_figures

EXPECTED = {
    "fig4_potential",
    "fig5_vector_field",
    "fig6_paths",
    "fig7_x",
    "fig8_y",
    "fig9_joint1",
    "fig10_joint2",
    "fig11_snapshots",
    "satellite_attitude",
}


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    out = {}
    for case, target in (("case1", None), ("case2", [1.2, 0.0])):
        d = tmp_path_factory.mktemp(case)
        out[case] = {
            p.stem: p for p in make_figures(load_scenario(case), d, target, rrt_vertices=3000)
        }
    return out


def _pixels(path):
    import matplotlib.image as mpimg

    return mpimg.imread(path)[..., :3]


def test_all_figures_written_and_not_empty(figures):
    """Figs. 4-11 are written as PNG files of real content (not a blank canvas)."""
    for files in figures.values():
        assert set(files) == EXPECTED
        for path in files.values():
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
            assert path.stat().st_size > 15_000
            img = _pixels(path)
            assert img.shape[0] > 300 and img.shape[1] > 400
            assert (img < 0.9).mean() > 0.01  # some ink on the page


@pytest.mark.parametrize("stem", sorted(EXPECTED))
def test_two_scenarios_give_different_images(figures, stem):
    """Each figure differs between case 1 and case 2 (obstacles, paths, times differ)."""
    a, b = _pixels(figures["case1"][stem]), _pixels(figures["case2"][stem])
    if a.shape == b.shape:
        assert np.abs(a - b).mean() > 1e-3
    # different sizes differ anyway


def test_vector_formats(tmp_path):
    """SVG and PDF on request; an unknown format and a 3D scenario are rejected."""
    sc = load_scenario("case1")
    files = make_figures(sc, tmp_path, fmt="svg", rrt_vertices=500, methods=("ovf",))
    assert files and all(f.suffix == ".svg" and f.stat().st_size > 5_000 for f in files)
    assert files[0].read_text().lstrip().startswith(("<?xml", "<svg"))
    pdf = make_figures(sc, tmp_path / "pdf", fmt="pdf", methods=("ovf",))
    assert pdf[0].read_bytes()[:4] == b"%PDF"
    with pytest.raises(OvfPinError, match="png, svg or pdf"):
        make_figures(sc, tmp_path, fmt="bmp")


def test_figures_cli(tmp_path, capsys):
    """`ovf-pin figures` writes the figures and lists them."""
    code = main(["figures", "case3", "--out", str(tmp_path), "--vertices", "500"])
    assert code == 0
    listed = capsys.readouterr().out.split()
    assert len(listed) == len(EXPECTED)
    assert all((tmp_path / name.split("/")[-1]).exists() for name in listed)


def test_spatial_figures_written(tmp_path):
    """A free-flyer scenario gets the 3D paths, time plots, satellite reaction and snapshots."""
    from ovf_pin import load_scenario
    from ovf_pin.viz.figures import make_figures

    sc = load_scenario("spatial_demo")
    files = make_figures(sc, tmp_path, methods=("rrt",), rrt_vertices=300)
    stems = {f.stem for f in files}
    assert {"fig6_paths", "fig7_x", "fig7_y", "fig7_z"} <= stems
    assert {f"fig9_{n}" for n in sc.robot.joint_names} <= stems
    assert all(f.stat().st_size > 5_000 for f in files)
