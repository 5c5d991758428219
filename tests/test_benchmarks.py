"""The benchmark tools themselves: the mirror-tiled packing of very large N, and the step profile.

Timings belong in benchmarks, never in tests: these check what the tools build and report, not speed.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from grainlab.studies import bench
from grainlab.engine.simulation import Simulation
from grainlab.engine.state import spheres
from grainlab.engine.walls import box

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("GRAINLAB_CACHE", str(tmp_path))
    return tmp_path


def _tile_of(pos, lo, span):
    return np.floor((pos - lo) / span).astype(int)


def test_mirror_tiling_carries_each_wall_contact_across_the_seam(cache):
    """2³ mirrored copies of the 1 000-sphere packing: across the seam x = x+ of the base each sphere
    meets its own image, overlapping by twice its wall overlap; with Eq. 3 (Kn = Emod·π·R/2 for equal
    radii against Emod·π·R on the wall) the seam pushes exactly as the wall did."""
    pos, r, lo, hi, _ = bench.tiled_packing(8000, min_base=1000)
    p0, r0, lo0, hi0, _ = bench.bench_packing(1000)
    span = hi0 - lo0
    np.testing.assert_allclose(hi - lo, 2 * span, rtol=1e-15)
    assert pos.shape == (8000, 3) and np.all(pos > lo) and np.all(pos < hi)
    np.testing.assert_array_equal(np.sort(r), np.sort(np.tile(r0, 8)))
    law = bench.PAPER_LAW
    base = Simulation(spheres(p0, r0), box(lo0, hi0, mu=law.mu, mu_r=law.mu_r), law)
    tiled = Simulation(spheres(pos, r), box(lo, hi, mu=law.mu, mu_r=law.mu_r), law)
    base.evaluate_forces()  # fresh contacts: no shear history, normal forces only
    tiled.evaluate_forces()
    wall = base.walls.index("x+")
    push = base.walls.force[wall]  # force of the bodies on the base's x+ wall
    assert push[0] > 0.0
    c, tile = tiled.contacts, _tile_of(pos, lo, span)
    a = np.all(tile == [0, 0, 0], axis=1)  # the base itself
    b = np.all(tile == [1, 0, 0], axis=1)  # its image across x+
    across = (a[c.pi] & b[c.pj]) | (b[c.pi] & a[c.pj])
    on_a = np.where(a[c.pi][:, None], c.f, -c.f)[across].sum(axis=0)  # force of the image on the base
    np.testing.assert_allclose(-on_a, push, rtol=1e-9, atol=1e-12 * abs(push[0]))
    touching = np.abs(c.f).sum(axis=1) > 0
    assert int((across & touching).sum()) == int(((base.contacts.ww == wall) & (base.contacts.wkn > 0)).sum()) > 0


def test_tiling_rejects_a_size_that_is_not_a_cube_of_tiles(cache):
    with pytest.raises(ValueError, match=r"^--n = 9001: a tiled benchmark packing needs N = m³·n0"):
        bench.tiled_packing(9001, min_base=1000)


@pytest.mark.slow  # 45 s from an empty cache: the profile compiles each kernel as its own entry point, which no run does
def test_step_profile_reports_every_part(tmp_path, cache):
    out = tmp_path / "profile.json"
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "profile_step.py"), "--n", "1000", "--threads", "1",
                        "--rounds", "1", "--steps", "5", "--triaxial-steps", "50", "--out", str(out)],
                       capture_output=True, text=True, env={"GRAINLAB_CACHE": str(cache), "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stderr
    d = json.loads(out.read_text())
    k = d["by_threads"]["1"]["kernels"]
    assert set(k) >= {"interaction", "wall_totals", "integrator", "rest", "step"}
    assert all(k[x]["best_us"] > 0 for x in ("interaction", "integrator", "step"))
    assert d["pair_rows"] > d["touching_pairs"] > 0 and d["parallel_regions_per_step"] == 2
    b = d["bytes_per_step"]
    assert b["total"] == b["interaction"] + b["wall_totals"] + b["integrator"] > 0
    assert d["bandwidth_gb_s"]["cache_4MB"] > 0 and d["rebuild"]["rebuild_ms"] > 0
    assert d["triaxial"]["steps"] >= 50 and d["triaxial"]["record_ms"] > 0
