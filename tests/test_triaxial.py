"""Triaxial loading paths on small samples: control accuracy and the qualitative physics of Fig. 8."""

import copy
import math

import numpy as np
import pytest

import grainlab as gl
from conftest import PAPER, compacted
from grainlab.engine import measure
from grainlab.lab.triaxial import COLUMNS, Triaxial

def _sample(mu_prep, seed=3, n=500, p0=100e3):
    return compacted(n, seed, mu_prep, p0)


@pytest.fixture(scope="module")
def dense():
    return _sample(0.0)


@pytest.fixture(scope="module")
def loose():
    return _sample(0.6)


def test_drained_sigma3_held_within_1_percent_at_the_default_inertial_number(dense):
    sim = copy.deepcopy(dense)
    tx = Triaxial(sim, "drained-compression", 100e3, record_every=2.5e-4)
    h = tx.run(0.005)
    eps = h.column("axial_strain")
    s3 = h.column("sigma3_kPa")
    after = eps >= 1e-3
    assert after.sum() >= 10
    assert np.all(np.abs(s3[after] / 100.0 - 1.0) < 0.01)
    assert np.all(h.column("inertial_number")[1:] <= 1.05e-4)  # quasi-static by construction
    assert h.column("q_kPa")[-1] > 50.0  # the sample is being loaded


def test_undrained_volume_constant_and_excess_pore_pressure(dense):
    sim = copy.deepcopy(dense)
    tx = Triaxial(sim, "undrained-compression", 100e3, inertial_number=1e-3, record_every=1e-3)
    h = tx.run(0.01)
    assert np.all(np.abs(h.column("volumetric_strain")) < 1e-4)
    s = measure.box_stress(sim.walls)
    du = h.column("excess_pore_pressure_kPa")
    assert du[-1] == pytest.approx((tx.sigma3_0 - 0.5 * (s[0] + s[1])) / 1e3, rel=1e-9)
    assert du[-1] < 0.0  # a dense sample wants to dilate: negative excess pore pressure


def test_extension_paths_lengthen_the_sample_and_give_negative_q(dense):
    for path in ("drained-extension", "undrained-extension"):
        sim = copy.deepcopy(dense)
        tx = Triaxial(sim, path, 100e3, inertial_number=1e-3, record_every=1e-3)
        h = tx.run(-0.005)
        assert h.column("axial_strain")[-1] <= -0.005
        assert h.column("q_kPa")[-1] < -20.0
        assert measure.box_extent(sim.walls)[2] > tx.ext0[2]


def _drained(sim, strain=0.04, mu_r=None):
    sim = copy.deepcopy(sim)
    if mu_r is not None:
        sim.law = gl.ContactLaw(emod=PAPER.emod, kn_ks=PAPER.kn_ks, mu=PAPER.mu, mu_r=mu_r)
    tx = Triaxial(sim, "drained-compression", 100e3, inertial_number=1e-3, record_every=2e-3)
    return tx.run(strain)


def test_dense_dilates_and_loose_contracts(dense, loose):
    n_dense = measure.porosity(dense.particles, measure.box_volume(dense.walls))
    n_loose = measure.porosity(loose.particles, measure.box_volume(loose.walls))
    assert n_loose > n_dense + 0.02
    hd, hl = _drained(dense), _drained(loose)
    assert hd.column("volumetric_strain")[-1] < -0.005  # net dilation
    assert hl.column("volumetric_strain").max() > 0.0  # contraction first
    assert hl.column("volumetric_strain")[-1] > hd.column("volumetric_strain")[-1] + 0.005
    assert hd.column("q_kPa").max() > hl.column("q_kPa").max()


def test_rolling_resistance_raises_peak_strength_and_dilatancy(dense):
    """Fig. 8: μr = 0.38 against μr = 0 on the same sample."""
    h0, h1 = _drained(dense, mu_r=0.0), _drained(dense, mu_r=0.38)
    assert h1.column("q_kPa").max() > 1.1 * h0.column("q_kPa").max()
    assert h1.column("volumetric_strain")[-1] < h0.column("volumetric_strain")[-1]


def test_walls_and_love_weber_agree_along_the_test(dense):
    sim = copy.deepcopy(dense)
    tx = Triaxial(sim, "drained-compression", 100e3, inertial_number=1e-4, record_every=1e-3)
    tx.run(0.002)
    lw = np.diag(measure.love_weber_stress(sim, measure.box_volume(sim.walls)))
    np.testing.assert_allclose(lw, measure.box_stress(sim.walls), rtol=0.02)


def test_bad_paths_and_targets(dense):
    sim = copy.deepcopy(dense)
    with pytest.raises(ValueError, match=r"path = 'triaxial': must be one of drained-compression"):
        Triaxial(sim, "triaxial", 100e3)
    with pytest.raises(ValueError, match=r"sigma3 = -1.0: must be"):
        Triaxial(sim, "drained-compression", -1.0)
    with pytest.raises(ValueError, match=r"inertial_number = 0: must be"):
        Triaxial(sim, "drained-compression", 100e3, inertial_number=0)
    tx = Triaxial(sim, "drained-compression", 100e3)
    with pytest.raises(ValueError, match=r"axial_strain = -0.1: must be > 0 \(compression shortens\)"):
        tx.run(-0.1)
    tx = Triaxial(sim, "undrained-extension", 100e3)
    with pytest.raises(ValueError, match=r"axial_strain = 0.1: must be < 0 \(extension lengthens\)"):
        tx.run(0.1)
    with pytest.raises(ValueError, match=r"axial_strain = nan"):
        tx.run(math.nan)
    assert len(COLUMNS) == 18 and COLUMNS[-3:] == ("stress_ratio", "friction_angle_deg", "dilatancy")


def test_friction_angle_and_shear_strain_closed_forms():
    from grainlab.lab.triaxial import friction_angle, shear_strain

    for phi in (20.0, 30.0, 41.5):  # Rankine: σ1/σ3 = tan²(45° + φ/2)
        kp = math.tan(math.radians(45.0 + phi / 2.0)) ** 2
        assert friction_angle(kp * 100e3, 100e3) == pytest.approx(phi, abs=1e-10)
    assert friction_angle(2e5, 2e5) == 0.0
    assert shear_strain(0.03, 0.03) == pytest.approx(0.02)  # εr = 0: εq = 2/3 εa
    assert shear_strain(0.02, 0.0) == pytest.approx(0.02)  # isochoric: εr = −εa/2, εq = εa


@pytest.mark.parametrize("path,target", [("drained-compression", 0.006), ("undrained-extension", -0.004)])
def test_state_columns_follow_from_the_stresses_and_strains_of_each_row(dense, path, target):
    """η, φ' and d recomputed from the other columns of the same rows (independent arithmetic)."""
    sim = copy.deepcopy(dense)
    h = Triaxial(sim, path, 100e3, inertial_number=1e-3, record_every=1e-3).run(target)
    col = {c: h.column(c) for c in COLUMNS}
    np.testing.assert_allclose(col["stress_ratio"], col["q_kPa"] / col["p_kPa"], rtol=1e-12)
    s1, s3 = col["sigma1_kPa"], col["sigma3_kPa"]
    np.testing.assert_allclose(np.sin(np.radians(col["friction_angle_deg"])), (s1 - s3) / (s1 + s3), rtol=1e-9,
                               atol=1e-15)
    ea, ev = col["axial_strain"], col["volumetric_strain"]
    d_q = np.abs(np.diff(ea - ev / 3.0))
    assert math.isnan(col["dilatancy"][0])
    np.testing.assert_allclose(col["dilatancy"][1:], -np.diff(ev) / d_q, rtol=1e-9)
    if path.startswith("undrained"):  # constant volume: no dilatancy, q < 0 in extension, φ' ≥ 0
        assert np.all(np.abs(col["dilatancy"][1:]) < 1e-6)
        assert col["q_kPa"][-1] < 0 and col["stress_ratio"][-1] < 0 and col["friction_angle_deg"][-1] > 0
    peaks = h.peaks()
    k = int(np.argmax(col["friction_angle_deg"]))
    assert peaks["friction_angle_deg"] == col["friction_angle_deg"][k]
    assert peaks["friction_angle_axial_strain"] == ea[k]
