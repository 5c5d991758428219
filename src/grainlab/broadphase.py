"""Broad phase: Verlet neighbour lists from a uniform cell grid, O(N) per rebuild.

A pair (i, j), i < j, is listed when |x_i − x_j| < r_i + r_j + skin (bounding radii). A body–wall pair is
listed when its signed distance to the wall is below r + skin. Lists come out sorted by (i, j) and by
(body, wall), so they do not depend on the traversal or the thread count, and two lists can be merged
by key to carry contact history across rebuilds.
"""

from __future__ import annotations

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
def _scan(p, pos, radius, skin, cid, start, order, spos, dims, out, base):
    """Count (base < 0) or write from ``out[base]`` on the neighbours j > p of body p. ``spos`` [n, 4]
    holds x, y, z, r in cell order, so that the candidates of a cell are read contiguously."""
    c = cid[p]
    cz = c % dims[2]
    cy = (c // dims[2]) % dims[1]
    cx = c // (dims[1] * dims[2])
    xp, yp, zp, rp = pos[p, 0], pos[p, 1], pos[p, 2], radius[p]
    k = 0
    for ix in range(max(cx - 1, 0), min(cx + 2, dims[0])):
        for iy in range(max(cy - 1, 0), min(cy + 2, dims[1])):
            for iz in range(max(cz - 1, 0), min(cz + 2, dims[2])):
                cc = (ix * dims[1] + iy) * dims[2] + iz
                for s in range(start[cc], start[cc + 1]):
                    dx = spos[s, 0] - xp
                    dy = spos[s, 1] - yp
                    dz = spos[s, 2] - zp
                    rr = rp + spos[s, 3] + skin
                    if dx * dx + dy * dy + dz * dz < rr * rr:
                        q = order[s]
                        if q > p:
                            if base >= 0:
                                out[base + k] = q
                            k += 1
    return k


@njit(cache=True, parallel=True)
def _pairs(pos, radius, skin, cid, start, order, dims):
    n = pos.shape[0]
    spos = np.empty((n, 4))
    for s in prange(n):
        q = order[s]
        spos[s, 0], spos[s, 1], spos[s, 2], spos[s, 3] = pos[q, 0], pos[q, 1], pos[q, 2], radius[q]
    counts = np.zeros(n + 1, dtype=np.int64)
    dummy = np.empty(0, dtype=np.int32)
    for p in prange(n):
        counts[p + 1] = _scan(p, pos, radius, skin, cid, start, order, spos, dims, dummy, -1)
    for p in range(n):
        counts[p + 1] += counts[p]
    pj = np.empty(counts[n], dtype=np.int32)
    pi = np.empty(counts[n], dtype=np.int32)
    for p in prange(n):
        b = counts[p]
        e = counts[p + 1]
        _scan(p, pos, radius, skin, cid, start, order, spos, dims, pj, b)
        for s in range(b, e):  # canonical order: ascending j (insertion sort, a handful of entries)
            pi[s] = p
            v = pj[s]
            t = s - 1
            while t >= b and pj[t] > v:
                pj[t + 1] = pj[t]
                t -= 1
            pj[t + 1] = v
    return pi, pj


def grid(pos: np.ndarray, radius: np.ndarray, skin: float):
    """Cell size and grid dimensions covering the bodies; cells are at least one interaction range wide."""
    lo = pos.min(axis=0)
    span = pos.max(axis=0) - lo
    cell = 2.0 * float(radius.max()) + skin
    n = pos.shape[0]
    while True:
        dims = np.maximum(np.floor(span / cell).astype(np.int64) + 1, 1)
        if int(np.prod(dims)) <= MAX_CELLS_PER_BODY * n + 27:
            return lo, cell, dims
        cell *= 1.5


def neighbour_pairs(pos: np.ndarray, radius: np.ndarray, skin: float):
    """Pairs (i < j) with centre distance below r_i + r_j + skin, sorted by (i, j); int32 arrays."""
    if pos.shape[0] < 2:
        return np.empty(0, np.int32), np.empty(0, np.int32)
    lo, cell, dims = grid(pos, radius, skin)
    cid, start, order = _bin(pos, cell, lo, dims)
    return _pairs(pos, radius, skin, cid, start, order, dims)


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

