"""Measurements on configurations whose answer is known by hand."""

import math

import numpy as np
import pytest

import grainlab as gl
from grainlab.engine import measure


def _cubic(k=3, r=1e-3, squeeze=1e-6):
    """k³ equal spheres on a simple cubic lattice, each touching its 6 lattice neighbours."""
    a = 2 * r - squeeze
    g = np.stack(np.meshgrid(*[np.arange(k)] * 3, indexing="ij"), axis=-1).reshape(-1, 3) * a
    return gl.Simulation(gl.spheres(g, np.full(k**3, r)))


def test_coordination_eq11_on_a_cubic_lattice():
    sim = _cubic(3)
    nc = 3 * 3 * 3 * 2  # 3 directions x 9 rows x 2 bonds per row
    assert measure.coordination(sim) == pytest.approx(2 * nc / 27)
    z = measure.contacts_per_body(sim)
    assert z.max() == 6 and z.min() == 3
    assert measure.mechanical_coordination(sim) == pytest.approx(2 * nc / 27)  # no rattlers


def test_mechanical_coordination_removes_rattlers():
    p = gl.spheres([[0, 0, 0], [1.999e-3, 0, 0], [3.998e-3, 0, 0], [1.0, 1.0, 1.0]], [1e-3] * 4)
    sim = gl.Simulation(p)
    # Nc = 2, N0 = 1 (isolated), N1 = 2 (chain ends): Zm = (4 - 2) / (4 - 1 - 2) = 2
    assert measure.coordination(sim) == pytest.approx(1.0)
    assert measure.mechanical_coordination(sim) == pytest.approx(2.0)


def test_fabric_tensor_eq12_and_anisotropy_eq13():
    sim = _cubic(3)
    f = measure.fabric_tensor(sim)
    np.testing.assert_allclose(f, np.eye(3) / 3, atol=1e-12)
    assert measure.fabric_anisotropy(f) == pytest.approx(0.0, abs=1e-12)
    # a vertical chain: all normals along z, F_zz = 1, A = 3
    chain = gl.Simulation(gl.spheres([[0, 0, 0], [0, 0, 1.999e-3], [0, 0, 3.998e-3]], [1e-3] * 3))
    assert measure.fabric_anisotropy(measure.fabric_tensor(chain)) == pytest.approx(3.0)
    # a horizontal square: F_zz = 0, F_xx = F_yy = 1/2, A = 3 (0 - 1/2) / (0 + 1) = -1.5
    sq = gl.Simulation(gl.spheres([[0, 0, 0], [1.999e-3, 0, 0], [0, 1.999e-3, 0], [1.999e-3, 1.999e-3, 0]],
                                  [1e-3] * 4))
    assert measure.fabric_anisotropy(measure.fabric_tensor(sq)) == pytest.approx(-1.5)


def test_porosity_eq14_and_box_volume():
    w = gl.box([0, 0, 0], [0.01, 0.02, 0.03])
    p = gl.spheres([[0.005, 0.01, 0.015]], [0.004])
    v = measure.box_volume(w)
    assert v == pytest.approx(6e-6)
    assert measure.porosity(p, v) == pytest.approx(1 - 4 / 3 * math.pi * 0.004**3 / 6e-6)


def test_wall_stress_of_a_loaded_box():
    w = gl.box([0, 0, 0], [0.01, 0.02, 0.03])
    w.force[w.index("z-")] = [0, 0, -6.0]  # bodies push the floor down with 6 N
    w.force[w.index("z+")] = [0, 0, 4.0]
    s = measure.wall_stress(w)
    assert s[w.index("z-")] == pytest.approx(6.0 / 2e-4)  # face area 0.01 x 0.02
    assert measure.box_stress(w)[2] == pytest.approx(5.0 / 2e-4)


def test_kinetic_energy_and_inertial_number():
    p = gl.spheres([[0, 0, 0]], [1e-3], vel=[[1.0, 0, 0]], omega=[[0, 0, 10.0]])
    m = 2650 * 4 / 3 * math.pi * 1e-9
    assert measure.kinetic_energy(p) == pytest.approx(0.5 * m + 0.5 * 0.4 * m * 1e-6 * 100)
    assert measure.inertial_number(1e-3, 2e-3, 2650, 400e3) == pytest.approx(1e-3 * 2e-3 * math.sqrt(2650 / 400e3))


def test_love_weber_of_a_single_compressed_pair():
    """Two spheres squeezed along x: σ_xx = fn · l / V, all other components zero."""
    r = 1e-3
    sim = gl.Simulation(gl.spheres([[0, 0, 0], [2 * r - 1e-6, 0, 0]], [r, r]))
    l = sim.particles.pos[1, 0] - sim.particles.pos[0, 0]
    sim.step()
    fn = -sim.contacts.f[0, 0]
    sim.particles.pos[:] = [[0, 0, 0], [l, 0, 0]]  # the forces belong to the positions they were computed at
    s = measure.love_weber_stress(sim, 1e-6)
    assert fn > 0
    assert s[0, 0] == pytest.approx(fn * l / 1e-6, rel=1e-12)
    assert np.abs(s).sum() - abs(s[0, 0]) < 1e-12 * abs(s[0, 0])


def test_lens_volume_limits_and_monte_carlo():
    r1, r2 = 1.0, 0.6
    assert measure.lens_volume(r1, r2, 2.0) == 0.0
    assert measure.lens_volume(r1, r2, 0.1) == pytest.approx(4 / 3 * math.pi * r2**3)
    assert measure.lens_volume(r1, r2, r1 + r2 - 1e-12) == pytest.approx(0.0, abs=1e-20)
    assert measure.lens_volume(r1, r2, r1 - r2) == pytest.approx(4 / 3 * math.pi * r2**3, rel=1e-12)  # continuous
    rng = np.random.default_rng(0)
    x = rng.uniform(-r2, r2, (400_000, 3)) + [1.2, 0, 0]
    inside = (np.linalg.norm(x, axis=1) < r1) & (np.linalg.norm(x - [1.2, 0, 0], axis=1) < r2)
    mc = inside.mean() * (2 * r2) ** 3
    assert measure.lens_volume(r1, r2, 1.2) == pytest.approx(mc, rel=0.01)  # MC error ≈ 0.3 %


def test_local_porosity_eq15_against_monte_carlo(confined_packing):
    """An independent estimate: sample points in the measurement sphere, count those inside any ball."""
    from scipy.spatial import cKDTree

    sim = confined_packing
    nc = measure.local_porosity(sim)
    p = sim.particles
    ext = measure.box_extent(sim.walls)
    lo = sim.walls.point[sim.walls.box_index()[0], [0, 1, 2]]
    center, big = lo + 0.5 * ext, 0.45 * ext.min()
    rng = np.random.default_rng(1)
    pts = rng.uniform(-1, 1, (600_000, 3))
    pts = center + big * pts[np.linalg.norm(pts, axis=1) < 1]
    dist, idx = cKDTree(p.pos).query(pts, k=12)  # a containing ball is among the 12 nearest centres
    hits = np.any(dist < p.radius[idx], axis=1)
    assert nc == pytest.approx(1.0 - hits.mean(), abs=0.003)  # MC standard error ≈ 0.0008
    nb = measure.porosity(p, measure.box_volume(sim.walls))
    assert nc < nb  # the region avoids the looser layers along the walls (Fig. 6)
