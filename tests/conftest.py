import numpy as np
import pytest

import grainlab as gl
from grainlab import measure, packing


@pytest.fixture(scope="session")
def confined_packing():
    """400 polydisperse spheres compacted to 100 kPa between six walls with μ = 0.1 (a dense, stable
    packing), then relaxed with the walls fixed under the paper's law (μ = 0.6, μr = 0.38)."""
    rng = np.random.default_rng(11)
    radius = packing.uniform_radii(400, 1e-3, 1.7, rng)
    parts, lo, hi = packing.lattice_cloud(radius, rng=rng)
    sim = packing.compact(parts, lo, hi, gl.ContactLaw(mu=0.1, mu_r=0.0), 100e3, stress_tol=0.02,
                          unbalanced_tol=0.02)
    sim.law = gl.ContactLaw(mu=0.6, mu_r=0.38)
    for _ in range(25):
        sim.run(200)
        if measure.unbalanced_force(sim) < 1e-3:
            break
    return sim
