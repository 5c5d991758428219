"""The support mapping of the Minkowski difference D = B − A, and points of D from vertex pairs."""

from __future__ import annotations

import numpy as np
from numba import njit

from grainlab.engine.narrowphase.records import _INF, Result


@njit(cache=True, inline="always")
def support(verts, nstart, nbr, v0, v1, dx, dy, dz, hint):
    """Global index in [v0, v1) of a vertex maximising v·d (d in the body frame), by hill-climbing over the
    vertex adjacency from ``hint`` (hint outside [v0, v1), e.g. −1 → v0)."""
    v = hint if (hint >= v0 and hint < v1) else v0
    best = verts[v, 0] * dx + verts[v, 1] * dy + verts[v, 2] * dz
    while True:
        nxt = v
        for e in range(nstart[v], nstart[v + 1]):
            u = nbr[e]
            s = verts[u, 0] * dx + verts[u, 1] * dy + verts[u, 2] * dz
            if s > best:
                best = s
                nxt = u
        if nxt == v:
            return int(v)
        v = nxt


@njit(cache=True)
def _pick(k, a0, a1, a2, a3):
    if k == 0:
        return a0
    if k == 1:
        return a1
    if k == 2:
        return a2
    return a3


@njit(cache=True)
def _world(verts, k, s, R):
    """s·R·verts[k] (relative to the body's position)."""
    x, y, z = verts[k, 0], verts[k, 1], verts[k, 2]
    return (s * (R[0] * x + R[1] * y + R[2] * z), s * (R[3] * x + R[4] * y + R[5] * z),
            s * (R[6] * x + R[7] * y + R[8] * z))


@njit(cache=True, inline="always")
def _to_body(R, dx, dy, dz):
    """Rᵀ d: a world direction in the body frame."""
    return (R[0] * dx + R[3] * dy + R[6] * dz, R[1] * dx + R[4] * dy + R[7] * dz, R[2] * dx + R[5] * dy + R[8] * dz)


@njit(cache=True)
def _point(verts, a, b, si, sj, RA, RB, cx, cy, cz):
    ax, ay, az = _world(verts, a, si, RA)
    bx, by, bz = _world(verts, b, sj, RB)
    return (cx + bx - ax, cy + by - ay, cz + bz - az)


@njit(cache=True, inline="always")
def _wpoint(verts, pair, a, b):
    """The point b − a of D (vertex a of A, b of B), relative to x_A."""
    return _point(verts, a, b, pair.si, pair.sj, pair.RA, pair.RB, pair.cx, pair.cy, pair.cz)


@njit(cache=True, inline="always")
def _support_d(verts, nstart, nbr, pair, dx, dy, dz, ha, hb):
    """Support of D = B − A along world d: (index in A, index in B, w = b − a relative to x_A)."""
    # A along −d: body direction −R_Aᵀ d; B along d: R_Bᵀ d
    ux, uy, uz = _to_body(pair.RA, dx, dy, dz)
    ia = support(verts, nstart, nbr, pair.a0, pair.a1, -ux, -uy, -uz, ha)
    ux, uy, uz = _to_body(pair.RB, dx, dy, dz)
    ib = support(verts, nstart, nbr, pair.b0, pair.b1, ux, uy, uz, hb)
    ax, ay, az = _world(verts, ia, pair.si, pair.RA)
    bx, by, bz = _world(verts, ib, pair.sj, pair.RB)
    return ia, ib, pair.cx + bx - ax, pair.cy + by - ay, pair.cz + bz - az


@njit(cache=True)
def _landmark(verts, v0, v1, dx, dy, dz):
    """The best along body direction d of 8 vertices spread over [v0, v1) (no climb)."""
    nv = v1 - v0
    bv = v0
    best = -_INF
    for k in range(8):
        v = v0 + (k * nv) // 8
        h = verts[v, 0] * dx + verts[v, 1] * dy + verts[v, 2] * dz
        if h > best:
            best = h
            bv = v
    return bv


@njit(cache=True, inline="always")
def _far_point(verts, pair, dx, dy, dz):
    """A point of D far along world d, without a climb: the landmarks of B along d and of A along −d.
    Returns (index in A, index in B, point relative to x_A)."""
    ux, uy, uz = _to_body(pair.RA, dx, dy, dz)
    ia = _landmark(verts, pair.a0, pair.a1, -ux, -uy, -uz)
    ux, uy, uz = _to_body(pair.RB, dx, dy, dz)
    ib = _landmark(verts, pair.b0, pair.b1, ux, uy, uz)
    x, y, z = _wpoint(verts, pair, ia, ib)
    return ia, ib, x, y, z


@njit(cache=True, inline="always")
def _lowest(verts, v0, v1, v2, dx, dy, dz):
    """Of the vertices v0, v1, v2, the first lowest along body direction d."""
    best = v0
    h = verts[v0, 0] * dx + verts[v0, 1] * dy + verts[v0, 2] * dz
    for v in (v1, v2):
        t = verts[v, 0] * dx + verts[v, 1] * dy + verts[v, 2] * dz
        if t < h:
            h, best = t, v
    return best


# -- witness points ---------------------------------------------------------------------------------------------

@njit(cache=True, inline="always")
def _witness(verts, pair, n, l0, l1, l2, ja, jb, ha, hb):
    """Σ l_k a_k and Σ l_k b_k over the n ≤ 3 vertex pairs (ja[k], jb[k]) (A's relative to x_A, B's to x_B),
    and the pair of the largest weight (else (ha, hb))."""
    pax = pay = paz = pbx = pby = pbz = 0.0
    best = -1.0
    for k in range(n):
        lk = _pick(k, l0, l1, l2, 0.0)
        a = _pick(k, ja[0], ja[1], ja[2], ja[2])
        b = _pick(k, jb[0], jb[1], jb[2], jb[2])
        ak = _world(verts, a, pair.si, pair.RA)
        bk = _world(verts, b, pair.sj, pair.RB)
        pax += lk * ak[0]
        pay += lk * ak[1]
        paz += lk * ak[2]
        pbx += lk * bk[0]
        pby += lk * bk[1]
        pbz += lk * bk[2]
        if lk > best:
            best = lk
            ha, hb = a, b
    return pax, pay, paz, pbx, pby, pbz, ha, hb


@njit(cache=True, inline="always")
def _clamped(la, lb, lc):
    """Barycentric weights clamped to ≥ 0 and renormalised."""
    la, lb, lc = max(la, 0.0), max(lb, 0.0), max(lc, 0.0)
    sl = la + lb + lc
    return la / sl, lb / sl, lc / sl


@njit(cache=True, inline="always")
def _answer(verts, pair, status, dist, nx, ny, nz, la, lb, lc, ja, jb, ha, hb, iters, facet):
    """core_query's answer from a face of D (outward unit normal n, weights l of the origin's projection on
    its vertex pairs ja, jb): normal −n, the hints of the heaviest vertex pair (else (ha, hb)), and the
    facet to cache."""
    pax, pay, paz, pbx, pby, pbz, ha, hb = _witness(verts, pair, np.int64(3), la, lb, lc, ja, jb, ha, hb)
    x, y, z = pair.xi
    # p_b is relative to x_A + c = x_B: b_k were computed relative to x_B (without c)
    return Result(status, dist, -nx, -ny, -nz, x + pax, y + pay, z + paz, x + pair.cx + pbx, y + pair.cy + pby,
                  z + pair.cz + pbz, ha, hb, iters, facet)
