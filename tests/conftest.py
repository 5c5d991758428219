import numpy as np
import pytest

import grainlab as gl
from grainlab import measure, packing


@pytest.fixture(scope="session")
def confined_packing():
    """About 400 polydisperse spheres compacted to 100 kPa between six walls, then relaxed with the walls fixed."""
    rng = np.random.default_rng(11)
    radius = packing.uniform_radii(400, 1e-3, 1.7, rng)
    parts, lo, hi = packing.lattice_cloud(radius, rng=rng)
    sim = packing.compact(parts, lo, hi, gl.ContactLaw(mu=0.3, mu_r=0.1), 100e3, stress_tol=0.02,
                          unbalanced_tol=0.05)
    for _ in range(25):  # rattlers keep a small unbalanced force: local damping only acts on loaded bodies
        sim.run(200)
        if measure.unbalanced_force(sim) < 5e-3:
            break
    return sim
