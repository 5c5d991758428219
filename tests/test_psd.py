"""Grading curves to sphere sizes."""

import numpy as np
import pytest

from grainlab import config, psd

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
    with pytest.raises(ValueError, match=r"psd \(config .*\) = 3: must be a grading CSV file"):
        config.resolve(config=str(f))
