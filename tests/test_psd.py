"""Grading curves to sphere sizes."""

import numpy as np
import pytest

from grainlab.experiments import config
from grainlab.lab import grading as psd

CURVE = "diameter_mm,percent_passing\n0.10,0\n0.15,10\n0.20,50\n0.25,90\n0.30,100\n"


def test_sampled_sizes_follow_the_mass_grading(tmp_path):
    f = tmp_path / "g.csv"
    f.write_text(CURVE)
    d, passing = psd.read_grading(f)
    np.testing.assert_allclose(d, [1e-4, 1.5e-4, 2e-4, 2.5e-4, 3e-4])
    sizes = psd.sample_diameters(d, passing, 200_000, np.random.default_rng(0))
    assert sizes.min() >= 1e-4 and sizes.max() <= 3e-4
    got = psd.mass_passing(sizes, d)
    np.testing.assert_allclose(got, passing, atol=0.01)  # sampling error of the mass fractions ≈ 0.2 %
    assert np.median(sizes) < 2e-4  # more small grains by number than by mass


@pytest.mark.parametrize("text,match", [
    ("d,p\n1,2\n", "needs the header diameter_mm,percent_passing"),
    ("diameter_mm,percent_passing\n0.1,0\n0.2,x\n", "row 3: '0.2', 'x' are not two numbers"),
    ("diameter_mm,percent_passing\n-0.1,0\n0.2,100\n", "row 2: diameter_mm = '-0.1', must be > 0"),
    ("diameter_mm,percent_passing\n0.1,0\n0.2,120\n", "row 3: percent_passing = '120', must be in"),
    ("diameter_mm,percent_passing\n0.1,0\n0.2,60\n0.3,40\n0.4,100\n", "must rise with diameter_mm"),
    ("diameter_mm,percent_passing\n0.1,5\n0.2,100\n", "must go from 0 % to 100 % passing"),
])
def test_bad_grading_files(text, match, tmp_path):
    f = tmp_path / "g.csv"
    f.write_text(text)
    with pytest.raises(ValueError, match=match):
        psd.read_grading(f)


def test_psd_parameter_in_the_schema(tmp_path):
    f = tmp_path / "run.toml"
    f.write_text('psd = "grading.csv"\n')
    assert config.resolve(config=str(f))["psd"] == "grading.csv"
    f.write_text("psd = 3\n")
    with pytest.raises(ValueError, match=r"psd \(config .*\) = 3: must be a grading: toyoura"):
        config.resolve(config=str(f))


def test_builtin_toyoura_grading_is_the_shared_published_curve():
    """The packaged curve is Yang & Sze (2011) as shipped in shared/data, with its source line."""
    text = psd.BUILTIN["toyoura"].read_text()
    assert "Yang & Sze (2011)" in text.splitlines()[0]
    d, passing = psd.read_grading(psd.BUILTIN["toyoura"])
    assert (d[0], d[-1]) == (pytest.approx(0.099783e-3), pytest.approx(0.499015e-3))
    d50 = np.interp(0.5, passing, d)
    assert d50 == pytest.approx(0.20e-3, rel=0.02)  # D50 0.20 mm (Yang & Sze)
    d10, d60 = np.interp(0.1, passing, d), np.interp(0.6, passing, d)
    assert d60 / d10 == pytest.approx(1.29, abs=0.03)  # C_U 1.29, read off the digitised points
    sizes = psd.diameters("toyoura", 100_000, np.random.default_rng(0))
    np.testing.assert_allclose(psd.mass_passing(sizes, d), passing, atol=0.01)


def test_uniform_grading_gives_the_radii_of_grainlab_0_1():
    got = 0.5 * psd.diameters("uniform-1.7", 500, np.random.default_rng(4))
    from grainlab.lab import packing

    np.testing.assert_array_equal(got, packing.uniform_radii(500, 1e-3, 1.7, np.random.default_rng(4)))
    assert psd.is_file("my.csv") and not psd.is_file("toyoura") and not psd.is_file("uniform-1.2")


def test_fit_to_the_box_counts_the_largest_grains_across():
    """Equal spheres of diameter 1 at porosity n in a box of side L: the scale s follows from
    N·π/6·s³ = (1 − n)·V, and the box holds L/s of them across."""
    box = (0.2, 0.2, 0.3)
    n_grains, n = 80, 0.4
    s = ((1 - n) * 0.2 * 0.2 * 0.3 / (n_grains * np.pi / 6)) ** (1 / 3)
    assert 0.2 / s > psd.MIN_ACROSS  # 4.8 across
    psd.check_fits("x", np.ones(n_grains), n, box)
    few = int(n_grains * (0.2 / s / psd.MIN_ACROSS) ** -3) - 1  # just under MIN_ACROSS across
    with pytest.raises(ValueError, match=rf"too coarse for n = {few} grains"):
        psd.check_fits("x", np.ones(few), n, box)
    with pytest.raises(ValueError, match="too wide; its 3 sampled grains span a size ratio of 11"):
        psd.check_fits("x", np.array([1.0, 5.0, 11.0]), n, box)
