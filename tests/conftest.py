import numpy as np
import pytest

import grainlab as gl
from grainlab.engine import measure
from grainlab.lab import packing


PAPER = gl.ContactLaw(emod=450e6, kn_ks=3.0, mu=0.6, mu_r=0.38)  # Table 3


def compacted(n: int, seed: int, mu_prep: float, p0: float, law=PAPER):
    """``n`` polydisperse spheres (size ratio 1.7) compacted to p0 with friction ``mu_prep``, then given ``law``."""
    rng = np.random.default_rng(seed)
    radius = packing.uniform_radii(n, 1e-3, 1.7, rng)
    parts, lo, hi = packing.lattice_cloud(radius, rng=rng)
    sim = packing.compact(parts, lo, hi, gl.ContactLaw(mu=mu_prep, mu_r=0.0), p0, stress_tol=0.01,
                          unbalanced_tol=0.01)
    sim.law = law
    return sim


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


@pytest.fixture(scope="session")
def dask_client():
    """A real Dask LocalCluster of two worker processes (one thread each), shared by the sweep tests."""
    import logging

    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                           silence_logs=logging.ERROR)
    client = Client(cluster)
    yield client
    client.close()
    cluster.close()
