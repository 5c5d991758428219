import os
import subprocess
import sys
import tempfile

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


# The polyhedral time loop takes a minute and a half to compile from an empty cache. The tests that need it
# (marked ``polyhedra``) run last, and `grainlab compile --shape polyhedron` fills the cache in a second
# process meanwhile, on the core the sphere tests leave idle much of the time.
_WARMUP = {}


@pytest.hookimpl(trylast=True)  # after -m and -k deselected what they deselect
def pytest_collection_modifyitems(session, config, items):
    poly = [item for item in items if item.get_closest_marker("polyhedra")]
    if not poly or len(poly) == len(items) or os.environ.get("GRAINLAB_TEST_WARMUP") == "0":
        return
    items[:] = [item for item in items if not item.get_closest_marker("polyhedra")] + poly
    log = tempfile.TemporaryFile()
    _WARMUP["log"] = log
    # niced: the tests keep the cores they use (two spinning OpenMP threads lose 2.5x to one busy core)
    # no default test deposits polyhedra: the deposition's warm-up (20 s of its 27 s of work) is left out
    _WARMUP["proc"] = subprocess.Popen([sys.executable, "-m", "grainlab", "compile", "--shape", "polyhedron",
                                        "--method", "isotropic"],
                                       stdout=log, stderr=subprocess.STDOUT, preexec_fn=lambda: os.nice(19))


@pytest.fixture(autouse=True)
def _polyhedral_kernels(request):
    """A ``polyhedra`` test waits for the background compile; a failed one is reported with its output."""
    proc = _WARMUP.get("proc")
    if proc is not None and request.node.get_closest_marker("polyhedra"):
        if proc.wait(timeout=900) != 0:
            _WARMUP["log"].seek(0)
            pytest.fail("grainlab compile --shape polyhedron failed:\n" + _WARMUP["log"].read().decode()[-4000:])
    yield


def pytest_unconfigure(config):
    proc = _WARMUP.get("proc")
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.wait()
