"""Longer physics checks (minutes): ``python -m pytest -m slow``."""

import numpy as np
import pytest

import grainlab as gl
from grainlab.engine import measure
from grainlab.lab import packing

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def packing_400kpa():
    """15 000 spheres compacted to 400 kPa (μ = 0.1), then relaxed under the paper's law (Table 3)."""
    rng = np.random.default_rng(5)
    radius = packing.uniform_radii(15000, 1e-3, 1.7, rng)
    parts, lo, hi = packing.lattice_cloud(radius, rng=rng)
    sim = packing.compact(parts, lo, hi, gl.ContactLaw(mu=0.1, mu_r=0.0), 400e3)
    sim.law = gl.ContactLaw(emod=450e6, kn_ks=3.0, mu=0.6, mu_r=0.38)
    for _ in range(50):
        sim.run(200)
        if measure.unbalanced_force(sim) < 1e-4:
            break
    return sim


def test_love_weber_equals_wall_stress_at_400kpa(packing_400kpa):
    sim = packing_400kpa
    walls = measure.box_stress(sim.walls)
    lw = measure.love_weber_stress(sim, measure.box_volume(sim.walls))
    np.testing.assert_allclose(np.diag(lw), walls, rtol=0.005)  # static: only the |v|·dt offset remains
    assert measure.unbalanced_force(sim) < 1e-3


def test_isotropic_compaction_gives_an_isotropic_fabric(packing_400kpa):
    """Spheres come out of isotropic compaction with |A| small (the paper's Fig. 14 starts at A ≈ 0)."""
    sim = packing_400kpa
    f = measure.fabric_tensor(sim)
    for axis in range(3):
        assert abs(measure.fabric_anisotropy(f, axis)) < 0.05
    assert np.trace(f) == pytest.approx(1.0)
    z = measure.coordination(sim)
    assert 4.0 < z < 6.5  # frictional sphere packings at 400 kPa


def test_energy_conserved_over_a_long_frictionless_run():
    rng = np.random.default_rng(9)
    n = 600
    side = 0.03
    k = int(np.ceil(n ** (1 / 3)))
    grid = np.stack(np.meshgrid(*[np.arange(k)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)[:n]
    pos = (grid + 0.5) * side / k
    radius = rng.uniform(0.5, 0.85, n) * side / k / 2
    p = gl.spheres(pos, radius, vel=rng.normal(0, 1.0, (n, 3)))
    w = gl.box([0, 0, 0], [side] * 3, mu=0.0, mu_r=0.0)
    sim = gl.Simulation(p, w, gl.ContactLaw(mu=0.0, mu_r=0.0), damping=0.0)
    sim.dt = sim.critical_timestep() / 5.0
    e0 = measure.kinetic_energy(p)
    energies = []
    for _ in range(200):
        sim.run(1000)
        energies.append(measure.kinetic_energy(p) + measure.elastic_energy(sim))
    assert sim.rebuilds > 10
    np.testing.assert_allclose(energies, e0, rtol=5e-3)  # 200 000 steps, walls included


def test_gravity_deposition_gives_an_isotropic_sphere_fabric():
    """The paper (Section 2.4, Fig. 14): spheres start isotropic whatever the preparation method."""
    from grainlab.lab import preparation

    radius = packing.uniform_radii(3000, 1e-3, 1.7, np.random.default_rng(8))
    sim = preparation._deposit(radius, 2, gl.ContactLaw(), 0.3, 0.0, 400e3, 0.01, 0.01)
    f = measure.fabric_tensor(sim)
    for axis in range(3):
        assert abs(measure.fabric_anisotropy(f, axis)) < 0.05
