"""Closest point of a simplex to the origin (segment, triangle, tetrahedron), triangle geometry, and the
simplex bookkeeping GJK and EPA share.

Barycentric (signed area / volume) form, computed from vertex differences; degenerate (collinear, coplanar)
simplices fall back to the best of their sub-faces; a triangle's face region takes the origin's projection
on its plane (so the normal direction stays exact when the distance is tiny). Each returns a
:class:`Closest`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from grainlab.engine.narrowphase.records import _INF, DEGENERATE, WEIGHT_ROUNDING, Closest, Simplex
from grainlab.engine.narrowphase.support import _pick


@njit(cache=True, inline="always")
def _perpendiculars(ex, ey, ez):
    """Two unit directions ⟂ the unit e: t (from the smallest component of e) and e × t."""
    if abs(ex) <= abs(ey) and abs(ex) <= abs(ez):
        tx, ty, tz = 0.0, -ez, ey
    elif abs(ey) <= abs(ez):
        tx, ty, tz = ez, 0.0, -ex
    else:
        tx, ty, tz = -ey, ex, 0.0
    tl = math.sqrt(tx * tx + ty * ty + tz * tz)
    tx, ty, tz = tx / tl, ty / tl, tz / tl
    return tx, ty, tz, ey * tz - ez * ty, ez * tx - ex * tz, ex * ty - ey * tx


@njit(cache=True)
def _seg(a, b, ka, kb):
    ex, ey, ez = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    ee = ex * ex + ey * ey + ez * ez
    t = -(a[0] * ex + a[1] * ey + a[2] * ez)
    if ee <= 0.0 or t <= 0.0:
        return Closest(1, ka, -1, -1, 1.0, 0.0, 0.0, a[0], a[1], a[2])
    if t >= ee:
        return Closest(1, kb, -1, -1, 1.0, 0.0, 0.0, b[0], b[1], b[2])
    t /= ee
    vx, vy, vz = a[0] + t * ex, a[1] + t * ey, a[2] + t * ez
    # re-orthogonalise against the edge: v − a carries rounding of |a|, so v tilts along e by ~ε|a|/|v|,
    # which lowers the lower bound v̂·w by |e|·ε|a|/|v|; once removed, the residual error of v only turns it
    # about e, inside the edge's normal cone, where the bound is flat to first order
    k = (vx * ex + vy * ey + vz * ez) / ee
    return Closest(2, ka, kb, -1, 1.0 - t, t, 0.0, vx - k * ex, vy - k * ey, vz - k * ez)


@njit(cache=True)
def _better(r, s):
    """The result (of _seg/_tri) with the smaller |v|."""
    if s.vx * s.vx + s.vy * s.vy + s.vz * s.vz < r.vx * r.vx + r.vy * r.vy + r.vz * r.vz:
        return s
    return r


@njit(cache=True, inline="always")
def _cross_of(p, q, r):
    """(q − p, r − p, their cross product n, |n|²) of the triangle (p, q, r)."""
    ab = (q[0] - p[0], q[1] - p[1], q[2] - p[2])
    ac = (r[0] - p[0], r[1] - p[1], r[2] - p[2])
    n = (ab[1] * ac[2] - ab[2] * ac[1], ab[2] * ac[0] - ab[0] * ac[2], ab[0] * ac[1] - ab[1] * ac[0])
    return ab, ac, n, n[0] * n[0] + n[1] * n[1] + n[2] * n[2]


@njit(cache=True, inline="always")
def _weights(ab, ac, n, nn, q):
    """Barycentric weights of the point p + q (in the plane) in the triangle (p, p + ab, p + ac) of normal
    n = ab × ac: signed areas over the area."""
    lb = ((q[1] * ac[2] - q[2] * ac[1]) * n[0] + (q[2] * ac[0] - q[0] * ac[2]) * n[1]
          + (q[0] * ac[1] - q[1] * ac[0]) * n[2]) / nn
    lc = ((ab[1] * q[2] - ab[2] * q[1]) * n[0] + (ab[2] * q[0] - ab[0] * q[2]) * n[1]
          + (ab[0] * q[1] - ab[1] * q[0]) * n[2]) / nn
    return 1.0 - lb - lc, lb, lc


@njit(cache=True)
def _bary3(p, q, r, x, y, z):
    """Barycentric weights of the point (x, y, z) (in the plane) in the triangle (p, q, r)."""
    ab, ac, n, nn = _cross_of(p, q, r)
    return _weights(ab, ac, n, nn, (x - p[0], y - p[1], z - p[2]))


@njit(cache=True, inline="always")
def _plane(p, q, r):
    """Unit normal and offset (from the mean of the vertices: symmetric) of the triangle (p, q, r)
    (counter-clockwise from outside); ok = False if degenerate."""
    e, f, n, nn = _cross_of(p, q, r)
    e2 = max(e[0] * e[0] + e[1] * e[1] + e[2] * e[2], f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
    if not nn > (DEGENERATE * e2) ** 2:
        return 0.0, 0.0, 0.0, 0.0, False
    s = 1.0 / math.sqrt(nn)
    nx, ny, nz = n[0] * s, n[1] * s, n[2] * s
    d = (nx * (p[0] + q[0] + r[0]) + ny * (p[1] + q[1] + r[1]) + nz * (p[2] + q[2] + r[2])) / 3.0
    return nx, ny, nz, d, True


@njit(cache=True)
def _tri(a, b, c, ka, kb, kc):
    ab, ac, n, nn = _cross_of(a, b, c)
    bcx, bcy, bcz = c[0] - b[0], c[1] - b[1], c[2] - b[2]
    e2 = max(ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2], ac[0] * ac[0] + ac[1] * ac[1] + ac[2] * ac[2],
             bcx * bcx + bcy * bcy + bcz * bcz)
    if nn <= (DEGENERATE * e2) ** 2:  # collinear: the best of the edges
        r = _seg(a, b, ka, kb)
        r = _better(r, _seg(a, c, ka, kc))
        return _better(r, _seg(b, c, kb, kc))
    s = (n[0] * a[0] + n[1] * a[1] + n[2] * a[2]) / nn
    px, py, pz = s * n[0], s * n[1], s * n[2]  # the origin's projection on the plane
    # barycentric weights of the projection (a → projection, in the plane)
    la, lb, lc = _weights(ab, ac, n, nn, (px - a[0], py - a[1], pz - a[2]))
    # a weight below zero by rounding only keeps the face: the projection then lies on an edge (the closest
    # point on a diagonal of a facet of D), and dropping that vertex would make GJK add it back forever
    if la >= -WEIGHT_ROUNDING and lb >= -WEIGHT_ROUNDING and lc >= -WEIGHT_ROUNDING:
        return Closest(3, ka, kb, kc, max(la, 0.0), max(lb, 0.0), max(lc, 0.0), px, py, pz)
    # outside: the closest point is on an edge facing the origin's side
    r = Closest(0, -1, -1, -1, 0.0, 0.0, 0.0, _INF, _INF, _INF)
    if lc < 0.0:
        r = _better(r, _seg(a, b, ka, kb))
    if lb < 0.0:
        r = _better(r, _seg(a, c, ka, kc))
    if la < 0.0:
        r = _better(r, _seg(b, c, kb, kc))
    return r


@njit(cache=True)
def _tet(a, b, c, d):
    # the slots as int64 values, not literals: one compiled _tri for the four faces
    s0, s1, s2, s3 = np.int64(0), np.int64(1), np.int64(2), np.int64(3)
    abx, aby, abz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    acx, acy, acz = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    adx, ady, adz = d[0] - a[0], d[1] - a[1], d[2] - a[2]
    # n_bcd-style cofactors: vol = ab · (ac × ad)
    cx_ = acy * adz - acz * ady
    cy_ = acz * adx - acx * adz
    cz_ = acx * ady - acy * adx
    vol = abx * cx_ + aby * cy_ + abz * cz_
    e = max(abx * abx + aby * aby + abz * abz, acx * acx + acy * acy + acz * acz,
            adx * adx + ady * ady + adz * adz)
    if abs(vol) <= DEGENERATE * e * math.sqrt(e):  # coplanar: the best of the faces
        r = _tri(a, b, c, s0, s1, s2)
        r = _better(r, _tri(a, b, d, s0, s1, s3))
        r = _better(r, _tri(a, c, d, s0, s2, s3))
        return _better(r, _tri(b, c, d, s1, s2, s3))
    # barycentric weights of the origin o: replace one vertex by o in the volume, o − a = −a
    ox, oy, oz = -a[0], -a[1], -a[2]
    lb = (ox * cx_ + oy * cy_ + oz * cz_) / vol
    lc = (abx * (oy * adz - oz * ady) + aby * (oz * adx - ox * adz) + abz * (ox * ady - oy * adx)) / vol
    ld = (abx * (acy * oz - acz * oy) + aby * (acz * ox - acx * oz) + abz * (acx * oy - acy * ox)) / vol
    la = 1.0 - lb - lc - ld
    if la >= 0.0 and lb >= 0.0 and lc >= 0.0 and ld >= 0.0:
        return Closest(4, 0, 1, 2, la, lb, lc, 0.0, 0.0, 0.0)
    r = Closest(0, -1, -1, -1, 0.0, 0.0, 0.0, _INF, _INF, _INF)
    if la < 0.0:
        r = _better(r, _tri(b, c, d, s1, s2, s3))
    if lb < 0.0:
        r = _better(r, _tri(a, c, d, s0, s2, s3))
    if lc < 0.0:
        r = _better(r, _tri(a, b, d, s0, s1, s3))
    if ld < 0.0:
        r = _better(r, _tri(a, b, c, s0, s1, s2))
    return r


@njit(cache=True)
def _closest(n, p0, p1, p2, p3):
    """Closest point to the origin of the simplex of the n (1 to 4) points p."""
    if n == 1:
        return Closest(1, 0, -1, -1, 1.0, 0.0, 0.0, p0[0], p0[1], p0[2])
    if n == 2:
        return _seg(p0, p1, np.int64(0), np.int64(1))
    if n == 3:
        return _tri(p0, p1, p2, np.int64(0), np.int64(1), np.int64(2))
    return _tet(p0, p1, p2, p3)


@njit(cache=True, inline="always")
def _keep(S, r):
    """The simplex of the r.m vertices of S that the closest point r kept (slot 3 left as it is)."""
    k0, k1, k2 = r.k0, r.k1, r.k2
    return Simplex(r.m, _pick(k0, S.p0, S.p1, S.p2, S.p3), _pick(k1, S.p0, S.p1, S.p2, S.p3),
                   _pick(k2, S.p0, S.p1, S.p2, S.p3), S.p3,
                   _pick(k0, S.ia0, S.ia1, S.ia2, S.ia3), _pick(k1, S.ia0, S.ia1, S.ia2, S.ia3),
                   _pick(k2, S.ia0, S.ia1, S.ia2, S.ia3), S.ia3,
                   _pick(k0, S.ib0, S.ib1, S.ib2, S.ib3), _pick(k1, S.ib0, S.ib1, S.ib2, S.ib3),
                   _pick(k2, S.ib0, S.ib1, S.ib2, S.ib3), S.ib3)


@njit(cache=True, inline="always")
def _with(S, w, ia, ib):
    """S and the point w (vertex pair ia, ib) in slot n (slot 3 from n = 3 on, or n = 0)."""
    n = S.n
    if n == 1:
        return Simplex(2, S.p0, w, S.p2, S.p3, S.ia0, ia, S.ia2, S.ia3, S.ib0, ib, S.ib2, S.ib3)
    if n == 2:
        return Simplex(3, S.p0, S.p1, w, S.p3, S.ia0, S.ia1, ia, S.ia3, S.ib0, S.ib1, ib, S.ib3)
    return Simplex(n + 1, S.p0, S.p1, S.p2, w, S.ia0, S.ia1, S.ia2, ia, S.ib0, S.ib1, S.ib2, ib)


@njit(cache=True, inline="always")
def _repeated(S, ia, ib):
    """Whether the vertex pair (ia, ib) is already in the simplex S (of up to 3 points)."""
    return ((ia == S.ia0 and ib == S.ib0) or (S.n > 1 and ia == S.ia1 and ib == S.ib1)
            or (S.n > 2 and ia == S.ia2 and ib == S.ib2))
