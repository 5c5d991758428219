"""Report helpers: lab comparison and random clouds, against hand-made answers."""

import numpy as np
import pytest

from grainlab.lab import packing
from grainlab.experiments import report
from grainlab.engine.broadphase import brute_force_pairs
from grainlab.lab.triaxial import COLUMNS


def test_lab_comparison_rms_peak_and_end_against_hand_made_curves():
    eps = np.linspace(0.0, 0.1, 101)
    rows = np.zeros((101, len(COLUMNS)))
    rows[:, COLUMNS.index("axial_strain")] = eps
    rows[:, COLUMNS.index("q_kPa")] = 1000.0 * np.minimum(eps, 0.1 - eps)  # a peak of 50 kPa at εa = 0.05
    lab_eps = np.array([0.015, 0.05, 0.095, 0.2])  # the last point lies beyond the run and is ignored
    model_q = 1000.0 * np.minimum(lab_eps, 0.1 - lab_eps)
    same = report.lab_comparison(rows.tolist(), {"axial_strain": lab_eps, "q_kPa": model_q})
    assert set(same) == {"q_kPa"}
    assert same["q_kPa"]["rms"] == pytest.approx(0.0, abs=1e-12)
    assert same["q_kPa"]["peak"]["error"] == pytest.approx(0.0, abs=1e-12)
    shifted = report.lab_comparison(rows.tolist(), {"axial_strain": lab_eps, "q_kPa": model_q + 7.0})["q_kPa"]
    assert shifted["rms"] == pytest.approx(7.0, rel=1e-12)
    peak = shifted["peak"]
    assert (peak["model"], peak["model_axial_strain"]) == (pytest.approx(50.0), pytest.approx(0.05))
    assert (peak["lab"], peak["lab_axial_strain"]) == (pytest.approx(57.0), 0.05)
    assert peak["error"] == pytest.approx(-7.0) and peak["relative_error"] == pytest.approx(-7.0 / 57.0)
    end = shifted["end"]
    assert end["axial_strain"] == 0.095 and end["lab"] == pytest.approx(12.0)
    assert end["model"] == pytest.approx(5.0) and end["error"] == pytest.approx(-7.0)


def test_lab_peak_at_the_end_of_a_run_that_stops_one_step_past_it():
    """A run to the lab's last strain records its last row a step beyond it: that row is the model's peak."""
    eps = np.array([0.0, 0.005, 0.0100004])
    rows = np.zeros((3, len(COLUMNS)))
    rows[:, COLUMNS.index("axial_strain")] = eps
    rows[:, COLUMNS.index("q_kPa")] = [0.0, 600.0, 1000.0]
    lab = {"axial_strain": np.array([0.005, 0.01]), "q_kPa": np.array([600.0, 1000.0])}
    peak = report.lab_comparison(rows.tolist(), lab)["q_kPa"]["peak"]
    assert peak["model"] == 1000.0 and peak["error"] == 0.0
    far = {"axial_strain": np.array([0.0, 0.005]), "q_kPa": np.array([0.0, 600.0])}  # 0.1 % of 0.005 is 5e-6
    assert report.lab_comparison(rows.tolist(), far)["q_kPa"]["peak"]["model"] == 600.0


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
