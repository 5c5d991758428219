"""Broad phase: Verlet neighbour lists from a uniform cell grid, O(N) per rebuild.

A pair (i, j), i < j, is listed when |x_i − x_j| < r_i + r_j + skin (bounding radii). A body–wall pair is
listed when its signed distance to the wall is below r + skin. Lists come out sorted by (i, j) and by
(body, wall), so they do not depend on the traversal or the thread count, and two lists can be merged
by key to carry contact history across rebuilds.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

MAX_CELLS_PER_BODY = 4  # the grid is coarsened when a spread-out cloud would need more cells


@njit(cache=True)
def _bin(pos, cell, lo, dims):
    n = pos.shape[0]
    ncell = dims[0] * dims[1] * dims[2]
    cid = np.empty(n, dtype=np.int64)
    count = np.zeros(ncell + 1, dtype=np.int64)
    for p in range(n):
        c = 0
        for a in range(3):
            k = int((pos[p, a] - lo[a]) / cell)
            k = min(max(k, 0), dims[a] - 1)
            c = c * dims[a] + k if a > 0 else k
        cid[p] = c
        count[c + 1] += 1
    for c in range(ncell):
        count[c + 1] += count[c]
    order = np.empty(n, dtype=np.int64)
    fill = count[:-1].copy()
    for p in range(n):
        order[fill[cid[p]]] = p
        fill[cid[p]] += 1
    return cid, count, order


@njit(cache=True, inline="always")
def _scan(p, pos, radius, reach, skin, lo, cell, dims, start, order, spos, out, base):
    """Count the neighbours j > p of body p and write them from ``out[base]`` as far as ``out`` reaches
    (``base`` < 0: count only). It visits the cells within r_p + ``reach`` of x_p (``reach`` = r_max +
    skin: no farther body can be a neighbour), so that a small body of a wide grading scans few cells.
    ``spos`` [n, 4] holds x, y, z, r in cell order: the candidates of a cell are read contiguously."""
    xp, yp, zp, rp = pos[p, 0], pos[p, 1], pos[p, 2], radius[p]
    h = rp + reach
    x0 = min(max(int((xp - h - lo[0]) / cell), 0), dims[0] - 1)
    x1 = min(max(int((xp + h - lo[0]) / cell), 0), dims[0] - 1)
    y0 = min(max(int((yp - h - lo[1]) / cell), 0), dims[1] - 1)
    y1 = min(max(int((yp + h - lo[1]) / cell), 0), dims[1] - 1)
    z0 = min(max(int((zp - h - lo[2]) / cell), 0), dims[2] - 1)
    z1 = min(max(int((zp + h - lo[2]) / cell), 0), dims[2] - 1)
    k = 0
    for ix in range(x0, x1 + 1):
        for iy in range(y0, y1 + 1):
            # the cells of one z column are contiguous in cell order: one candidate range
            c0 = (ix * dims[1] + iy) * dims[2]
            for s in range(start[c0 + z0], start[c0 + z1 + 1]):
                dx = spos[s, 0] - xp
                dy = spos[s, 1] - yp
                dz = spos[s, 2] - zp
                rr = rp + spos[s, 3] + skin
                if dx * dx + dy * dy + dz * dz < rr * rr:
                    q = order[s]
                    if q > p:
                        if 0 <= base + k < out.shape[0]:
                            out[base + k] = q
                        k += 1
    return k


@njit(cache=True, parallel=True)
def _pairs(pos, radius, skin, lo, cell, dims, start, order, parts, cap):
    """One pass: part t of ``parts`` scans a contiguous range of bodies into its own buffer of ``cap``
    entries, counting every pair; only if a buffer overflows is the scan repeated, writing in place at
    the counted offsets. Then the parts are joined and each body's entries sorted."""
    n = pos.shape[0]
    spos = np.empty((n, 4))
    rmax = 0.0
    for s in range(n):
        rmax = max(rmax, radius[s])
    for s in prange(n):
        q = order[s]
        spos[s, 0], spos[s, 1], spos[s, 2], spos[s, 3] = pos[q, 0], pos[q, 1], pos[q, 2], radius[q]
    reach = rmax + skin
    counts = np.zeros(n + 1, dtype=np.int64)
    buf = np.empty((parts, cap), dtype=np.int32)
    used = np.zeros(parts, dtype=np.int64)
    for t in prange(parts):
        k = 0
        for p in range(t * n // parts, (t + 1) * n // parts):
            c = _scan(p, pos, radius, reach, skin, lo, cell, dims, start, order, spos, buf[t], k)
            counts[p + 1] = c
            k += c
        used[t] = k
    over = False
    for t in range(parts):
        over = over or used[t] > cap
    for p in range(n):  # the first pass counted every pair, written or not
        counts[p + 1] += counts[p]
    pj = np.empty(counts[n], dtype=np.int32)
    pi = np.empty(counts[n], dtype=np.int32)
    for t in prange(parts):
        b0 = t * n // parts
        b1 = (t + 1) * n // parts
        if over:
            for p in range(b0, b1):
                _scan(p, pos, radius, reach, skin, lo, cell, dims, start, order, spos, pj, counts[p])
        else:
            for s in range(counts[b0], counts[b1]):
                pj[s] = buf[t, s - counts[b0]]
        for p in range(b0, b1):
            b = counts[p]
            for s in range(b, counts[p + 1]):  # canonical order: ascending j (insertion sort, a handful)
                pi[s] = p
                v = pj[s]
                u = s - 1
                while u >= b and pj[u] > v:
                    pj[u + 1] = pj[u]
                    u -= 1
                pj[u + 1] = v
    return pi, pj


@njit(cache=True)
def _extent(pos, radius):
    """Lower corner and span of the centres, and the mean and largest radius, in one pass."""
    lo = pos[0].copy()
    hi = pos[0].copy()
    rsum = 0.0
    rmax = 0.0
    for p in range(pos.shape[0]):
        for a in range(3):
            lo[a] = min(lo[a], pos[p, a])
            hi[a] = max(hi[a], pos[p, a])
        rsum += radius[p]
        rmax = max(rmax, radius[p])
    return lo, hi - lo, rsum / pos.shape[0], rmax


def grid(pos: np.ndarray, radius: np.ndarray, skin: float):
    """Cell size and grid dimensions covering the bodies. A cell is r_max + r_mean + skin wide: one
    interaction range of two mean bodies with room for the largest; each body then scans the cells within
    its own reach (:func:`_scan`), so that a wide grading does not make every body scan the large cells
    the largest would need."""
    lo, span, rmean, rmax = _extent(pos, radius)
    cell = rmax + rmean + skin
    n = pos.shape[0]
    while True:
        cells = np.maximum(np.floor(span / cell) + 1.0, 1.0)
        if float(np.prod(cells)) <= MAX_CELLS_PER_BODY * n + 27:  # in floats: a far outlier overflows int64
            dims = cells.astype(np.int64)
            return lo, cell, dims
        cell *= 1.5


def neighbour_pairs(pos: np.ndarray, radius: np.ndarray, skin: float, expect: float = 8.0):
    """Pairs (i < j) with centre distance below r_i + r_j + skin, sorted by (i, j); int32 arrays.
    ``expect``: about how many pairs per body (the last list's count; a wrong guess costs time only)."""
    if pos.shape[0] < 2:
        return np.empty(0, np.int32), np.empty(0, np.int32)
    # one layout for every caller: a column slice or a transposed read would compile each kernel again
    pos, radius = np.ascontiguousarray(pos, np.float64), np.ascontiguousarray(radius, np.float64)
    lo, cell, dims = grid(pos, radius, skin)
    cid, start, order = _bin(pos, cell, lo, dims)
    parts = numba.get_num_threads()
    cap = int(1.25 * expect * pos.shape[0] / parts) + 256
    return _pairs(pos, radius, skin, lo, cell, dims, start, order, parts, cap)


@njit(cache=True)
def wall_pairs(pos, radius, skin, wall_point, wall_normal):
    """Body–wall pairs with signed distance below r + skin, sorted by body then wall."""
    n = pos.shape[0]
    nw = wall_point.shape[0]
    flags = np.zeros((n, nw), dtype=np.bool_)
    m = 0
    for p in range(n):
        for w in range(nw):
            d = ((pos[p, 0] - wall_point[w, 0]) * wall_normal[w, 0] + (pos[p, 1] - wall_point[w, 1]) * wall_normal[w, 1]
                 + (pos[p, 2] - wall_point[w, 2]) * wall_normal[w, 2])
            if d < radius[p] + skin:
                flags[p, w] = True
                m += 1
    bp = np.empty(m, dtype=np.int32)
    bw = np.empty(m, dtype=np.int32)
    k = 0
    for p in range(n):
        for w in range(nw):
            if flags[p, w]:
                bp[k] = p
                bw[k] = w
                k += 1
    return bp, bw


def brute_force_pairs(pos: np.ndarray, radius: np.ndarray, skin: float):
    """Reference O(N²) search (tests only)."""
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    i, j = np.nonzero(np.triu(d < radius[:, None] + radius[None, :] + skin, k=1))
    return i.astype(np.int32), j.astype(np.int32)


def default_skin(radius: np.ndarray) -> float:
    """Verlet skin: 10 % of the mean radius."""
    return 0.1 * float(np.mean(radius)) if radius.size else 0.0

