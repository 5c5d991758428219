"""Report helpers: lab comparison and random clouds, against hand-made answers."""

import numpy as np
import pytest

from grainlab import packing, report
from grainlab.broadphase import brute_force_pairs
from grainlab.triaxial import COLUMNS


def test_lab_rms_is_zero_on_the_model_curve_and_the_offset_when_shifted():
    eps = np.linspace(0.0, 0.1, 11)
    rows = np.zeros((11, len(COLUMNS)))
    rows[:, COLUMNS.index("axial_strain")] = eps
    rows[:, COLUMNS.index("q_kPa")] = 1000.0 * eps
    lab_eps = np.array([0.015, 0.05, 0.095, 0.2])  # the last point lies beyond the run and is ignored
    same = report.lab_rms(rows.tolist(), {"axial_strain": lab_eps, "q_kPa": 1000.0 * lab_eps})
    assert same == {"q_kPa": pytest.approx(0.0, abs=1e-12)}
    shifted = report.lab_rms(rows.tolist(), {"axial_strain": lab_eps, "q_kPa": 1000.0 * lab_eps + 7.0})
    assert shifted["q_kPa"] == pytest.approx(7.0, rel=1e-12)


def test_random_cloud_has_no_contact_and_stays_in_its_box():
    radius = packing.uniform_radii(2000, 1e-3, 1.7, np.random.default_rng(0))
    parts, lo, hi = packing.random_cloud(radius, solid_fraction=0.25, seed=5)
    assert brute_force_pairs(parts.pos, parts.radius, 0.0)[0].size == 0
    assert np.all(parts.pos - parts.radius[:, None] >= lo) and np.all(parts.pos + parts.radius[:, None] <= hi)
    assert np.sort(parts.radius) == pytest.approx(np.sort(radius))
    solid = (4 / 3 * np.pi * radius**3).sum() / np.prod(hi - lo)
    assert solid == pytest.approx(0.25, rel=1e-12)
    with pytest.raises(ValueError, match="solid_fraction = 0.5: must be"):
        packing.random_cloud(radius, solid_fraction=0.5)
