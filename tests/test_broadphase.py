"""Broad phase against a brute-force O(N²) search."""

import numpy as np
import pytest

from grainlab.engine.broadphase import brute_force_pairs, grid, neighbour_pairs, wall_pairs
from grainlab.engine.walls import box


def _same(a, b):
    ka = np.sort(a[0].astype(np.int64) * 10**6 + a[1])
    kb = np.sort(b[0].astype(np.int64) * 10**6 + b[1])
    np.testing.assert_array_equal(ka, kb)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("n", [2, 50, 700])
def test_pairs_equal_brute_force_on_random_polydisperse_clouds(n, seed):
    rng = np.random.default_rng(seed)
    radius = rng.uniform(1e-3, 1.7e-3, n)
    side = (n * 4.0 / 3.0 * np.pi * np.mean(radius**3) / 0.4) ** (1 / 3)  # solid fraction 0.4
    pos = rng.uniform(0.0, side, (n, 3))
    skin = 0.1e-3
    got = neighbour_pairs(pos, radius, skin)
    _same(got, brute_force_pairs(pos, radius, skin))
    assert np.all(got[0] < got[1])
    key = got[0].astype(np.int64) * n + got[1]
    assert np.all(np.diff(key) > 0), "pairs must come out sorted by (i, j)"


def test_pairs_across_cell_boundaries():
    """Bodies on both sides of every cell face, edge and corner of the grid."""
    r = 1e-3
    skin = 1e-4
    cell = 2 * r + skin
    pts = []
    for i in range(4):
        for j in range(4):
            for k in range(4):
                base = np.array([i, j, k]) * cell
                pts.append(base + 1e-9)  # just inside a cell
                pts.append(base + cell - 1e-9)  # just below the next face
    pos = np.array(pts)
    radius = np.full(pos.shape[0], r)
    lo, c, dims = grid(pos, radius, skin)
    assert c == pytest.approx(cell)
    got = neighbour_pairs(pos, radius, skin)
    ref = brute_force_pairs(pos, radius, skin)
    assert ref[0].size > 100
    _same(got, ref)


def test_pairs_in_a_spread_out_cloud_coarsen_the_grid():
    rng = np.random.default_rng(7)
    pos = rng.uniform(0, 1e-2, (300, 3))
    pos[0] = [5.0, 5.0, 5.0]  # a body that flew away must not blow up the grid
    radius = rng.uniform(1e-3, 1.7e-3, 300)
    lo, cell, dims = grid(pos, radius, 1e-4)
    assert np.prod(dims) <= 4 * 300 + 27
    _same(neighbour_pairs(pos, radius, 1e-4), brute_force_pairs(pos, radius, 1e-4))


def test_wall_pairs_equal_brute_force():
    rng = np.random.default_rng(2)
    n = 500
    pos = rng.uniform(0.0, 1e-2, (n, 3))
    radius = rng.uniform(2e-4, 4e-4, n)
    w = box([0, 0, 0], [1e-2, 1e-2, 1e-2])
    skin = 5e-5
    bp, bw = wall_pairs(pos, radius, skin, w.point, w.normal)
    dist = np.einsum("wk,nwk->nw", w.normal, pos[:, None, :] - w.point[None, :, :])
    ref_p, ref_w = np.nonzero(dist < radius[:, None] + skin)
    np.testing.assert_array_equal(bp, ref_p)
    np.testing.assert_array_equal(bw, ref_w)


def test_pairs_equal_scipy_kdtree_on_a_large_polydisperse_cloud():
    """An independent implementation (SciPy's k-d tree) as the oracle at a size brute force cannot afford."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(42)
    n = 20000
    radius = rng.uniform(1e-3, 1.7e-3, n)
    side = (n * 4.0 / 3.0 * np.pi * np.mean(radius**3) / 0.55) ** (1 / 3)
    pos = rng.uniform(0.0, side, (n, 3))
    skin = 0.1e-3
    cand = cKDTree(pos).query_pairs(2 * radius.max() + skin, output_type="ndarray")
    d = np.linalg.norm(pos[cand[:, 0]] - pos[cand[:, 1]], axis=1)
    ref = cand[d < radius[cand[:, 0]] + radius[cand[:, 1]] + skin]
    assert ref.shape[0] > 2 * n  # dense enough that most bodies have several pairs
    _same(neighbour_pairs(pos, radius, skin), (np.minimum(ref[:, 0], ref[:, 1]), np.maximum(ref[:, 0], ref[:, 1])))


@pytest.mark.parametrize("seed", range(3))
def test_pairs_equal_brute_force_on_a_wide_grading(seed):
    """Radii over a decade (the widest grading a preset accepts): each body scans the cells within its
    own reach, so a small body next to the largest must still find it."""
    rng = np.random.default_rng(seed)
    n = 1500
    radius = 10.0 ** rng.uniform(np.log10(0.2e-3), np.log10(2e-3), n)
    side = (n * 4.0 / 3.0 * np.pi * np.mean(radius**3) / 0.5) ** (1 / 3)
    pos = rng.uniform(0.0, side, (n, 3))
    skin = 0.1 * radius.mean()
    got = neighbour_pairs(pos, radius, skin)
    ref = brute_force_pairs(pos, radius, skin)
    np.testing.assert_array_equal(got[0], ref[0])  # both sorted by (i, j)
    np.testing.assert_array_equal(got[1], ref[1])


def test_a_short_pair_buffer_falls_back_to_counting_first():
    """The one-pass scan writes into buffers sized from the expected pairs per body; a guess far too low
    must give the same list (by the count-then-write pass)."""
    rng = np.random.default_rng(5)
    n = 4000
    radius = rng.uniform(1e-3, 1.7e-3, n)
    side = (n * 4.0 / 3.0 * np.pi * np.mean(radius**3) / 0.55) ** (1 / 3)
    pos = rng.uniform(0.0, side, (n, 3))
    ref = neighbour_pairs(pos, radius, 1e-4)
    assert ref[0].size > 256 * 8  # more than any buffer of the low guess can hold
    low = neighbour_pairs(pos, radius, 1e-4, expect=1e-3)
    np.testing.assert_array_equal(low[0], ref[0])
    np.testing.assert_array_equal(low[1], ref[1])
    _same(ref, brute_force_pairs(pos, radius, 1e-4))


def test_a_body_far_away_does_not_overflow_the_grid():
    """One body 10 km off: the cell count (about 1e20 at the first cell size) is checked in floats, so
    the grid coarsens instead of wrapping around int64."""
    rng = np.random.default_rng(0)
    pos = rng.uniform(0, 1e-2, (50, 3))
    pos[-1] = 1e4
    radius = np.full(50, 1e-3)
    lo, cell, dims = grid(pos, radius, 1e-4)
    assert 0 < np.prod(dims) <= 4 * 50 + 27
    _same(neighbour_pairs(pos, radius, 1e-4), brute_force_pairs(pos, radius, 1e-4))
