"""Narrow phase on the convex cores: signed distance, normal and witness points of two polyhedra.

The rounded body is its core swept by a sphere (Eq. 1: d_p = d_s − d_r1 − d_r2), so the contact needs
only the *signed distance of the cores* d_s, its normal and witness points. Everything works on the
Minkowski difference D = B − A (B = body j, A = body i) through its support mapping
S_D(d) = S_B(d) − S_A(−d); ``d_s`` is the distance from the origin to D when the origin is outside, and
minus the distance from the origin to ∂D when it is inside.

Algorithms
----------
* ``support`` — hill-climbing (steepest ascent) over the hull's vertex adjacency from a hint; on a
  convex polytope a vertex none of whose neighbours is better is a global maximum (the polytope lies in
  the cone of its edges at that vertex). Ties: only a strictly better neighbour moves the climb, and the
  first best neighbour in CSR order (sorted indices) wins, so the result is a deterministic function of
  (direction, hint); any vertex it returns maximises v·d to rounding.
* Separated cores — GJK (Gilbert, Johnson & Keerthi 1988) with an exact closest-point sub-algorithm on
  segment / triangle / tetrahedron in barycentric (signed area / volume) form, computed from vertex
  differences; degenerate (collinear, coplanar) simplices fall back to the best of their sub-faces, a
  triangle's face region takes the origin's projection on its plane (so the normal direction stays exact
  when the distance is tiny). Iterates v_{k+1} = closest point of conv(W ∪ {S_D(−v_k)}) to the origin.
* Penetrating (or touching) cores — EPA (van den Bergen 2001) seeded by GJK's final simplex (blown up to
  a tetrahedron by supports along axes / perpendiculars if GJK ended on a point, segment or triangle),
  on a fixed-capacity polytope: faces in a flat buffer with free-slot reuse, visible region by flood fill
  from the closest face, horizon linked through per-vertex start/end maps (a horizon that is not one
  simple loop is reported as a breakdown, never patched).

Termination and status (``tol`` is the caller's length tolerance; ε = max(fp floor, min(tol, 1e-9·|d|)),
the fp floor being 1e-13 × the pair's length scale s_i + s_j + |x_j − x_i|):

* converged when the duality gap (upper − lower bound of the distance; GJK: |v| − v·w/|v|, EPA: h_D(n) −
  face distance) is ≤ ε. The relative part keeps the normal accurate (angle ≲ √(2·1e-9)) when the gap
  criterion, not the finite convergence on a polytope, ends the iteration;
* a repeated support point (a vertex already in the simplex / polytope) or no progress (|v| grows by more
  than the fp floor) ends the iteration: converged if the gap is ≤ tol, else status −2 (numerical
  breakdown);
* iteration caps: GJK ``GJK_MAX_ITER`` = 128 supports, EPA ``EPA_MAX_ITER`` = 128 added vertices (its
  buffer capacity: 132 vertices, 264 faces) → status −1 with the best estimate so far.

GJK hands over to EPA when the origin is in its tetrahedron or on its simplex to rounding (|v| ≤ fp floor):
GJK goes on for separations below ``tol``, so that a touching pair still gets the exact normal. Status: 0
separated & converged, 1 penetrating & converged, 2 touching (|d_s| ≤ tol, the normal still valid), −1
iteration cap, −2 no progress / degenerate. Failures still return the best estimate.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

GJK_MAX_ITER = 128
EPA_MAX_ITER = 128
REL_GAP = 1e-9  # relative part of the convergence gap (normal accuracy when the gap test ends the loop)
FP_FLOOR = 1e-13  # rounding floor of any length test, times the pair's length scale
DEGENERATE = 1e-12  # a triangle (tetrahedron) is degenerate when its area (volume) is below this × edge² (edge³)

_INF = 1e300


# -- support mapping ------------------------------------------------------------------------------------------

@njit(cache=True)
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
def _rotation(quat, i):
    """Row-major rotation matrix of the (normalised) quaternion quat[i] = (w, x, y, z), body → world."""
    w, x, y, z = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
    nn = w * w + x * x + y * y + z * z
    s = 2.0 / nn if nn > 0.0 else 0.0
    return (1.0 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y),
            s * (x * y + w * z), 1.0 - s * (x * x + z * z), s * (y * z - w * x),
            s * (x * z - w * y), s * (y * z + w * x), 1.0 - s * (x * x + y * y))


@njit(cache=True)
def _world(verts, k, s, R):
    """s·R·verts[k] (relative to the body's position)."""
    x, y, z = verts[k, 0], verts[k, 1], verts[k, 2]
    return (s * (R[0] * x + R[1] * y + R[2] * z), s * (R[3] * x + R[4] * y + R[5] * z),
            s * (R[6] * x + R[7] * y + R[8] * z))


@njit(cache=True)
def _support_d(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, sA, sB, cx, cy, cz, dx, dy, dz, ha, hb):
    """Support of D = B − A along world d: (index in A, index in B, w = b − a relative to x_A)."""
    # A along −d: body direction −R_Aᵀ d; B along d: R_Bᵀ d
    ia = support(verts, nstart, nbr, a0, a1, -(RA[0] * dx + RA[3] * dy + RA[6] * dz),
                 -(RA[1] * dx + RA[4] * dy + RA[7] * dz), -(RA[2] * dx + RA[5] * dy + RA[8] * dz), ha)
    ib = support(verts, nstart, nbr, b0, b1, RB[0] * dx + RB[3] * dy + RB[6] * dz,
                 RB[1] * dx + RB[4] * dy + RB[7] * dz, RB[2] * dx + RB[5] * dy + RB[8] * dz, hb)
    ax, ay, az = _world(verts, ia, sA, RA)
    bx, by, bz = _world(verts, ib, sB, RB)
    return ia, ib, cx + bx - ax, cy + by - ay, cz + bz - az


# -- closest point of a simplex to the origin -------------------------------------------------------------------
# Each returns (m, k0, k1, k2, l0, l1, l2, vx, vy, vz): the m ≤ 3 vertices kept (their slots k and barycentric
# weights l) and the closest point v; m = 4 means the origin is inside the tetrahedron (v = 0).

@njit(cache=True)
def _seg(a, b, ka, kb):
    ex, ey, ez = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    ee = ex * ex + ey * ey + ez * ez
    t = -(a[0] * ex + a[1] * ey + a[2] * ez)
    if ee <= 0.0 or t <= 0.0:
        return 1, ka, -1, -1, 1.0, 0.0, 0.0, a[0], a[1], a[2]
    if t >= ee:
        return 1, kb, -1, -1, 1.0, 0.0, 0.0, b[0], b[1], b[2]
    t /= ee
    vx, vy, vz = a[0] + t * ex, a[1] + t * ey, a[2] + t * ez
    # re-orthogonalise against the edge: v − a carries rounding of |a|, so v tilts along e by ~ε|a|/|v|,
    # which lowers the lower bound v̂·w by |e|·ε|a|/|v|; once removed, the residual error of v only turns it
    # about e, inside the edge's normal cone, where the bound is flat to first order
    k = (vx * ex + vy * ey + vz * ez) / ee
    return 2, ka, kb, -1, 1.0 - t, t, 0.0, vx - k * ex, vy - k * ey, vz - k * ez


@njit(cache=True)
def _better(r, s):
    """The result (of _seg/_tri) with the smaller |v|."""
    if s[7] * s[7] + s[8] * s[8] + s[9] * s[9] < r[7] * r[7] + r[8] * r[8] + r[9] * r[9]:
        return s
    return r


@njit(cache=True)
def _tri(a, b, c, ka, kb, kc):
    abx, aby, abz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    acx, acy, acz = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    nx = aby * acz - abz * acy
    ny = abz * acx - abx * acz
    nz = abx * acy - aby * acx
    nn = nx * nx + ny * ny + nz * nz
    bcx, bcy, bcz = c[0] - b[0], c[1] - b[1], c[2] - b[2]
    e2 = max(abx * abx + aby * aby + abz * abz, acx * acx + acy * acy + acz * acz,
             bcx * bcx + bcy * bcy + bcz * bcz)
    if nn <= (DEGENERATE * e2) ** 2:  # collinear: the best of the edges
        r = _seg(a, b, ka, kb)
        r = _better(r, _seg(a, c, ka, kc))
        return _better(r, _seg(b, c, kb, kc))
    s = (nx * a[0] + ny * a[1] + nz * a[2]) / nn
    px, py, pz = s * nx, s * ny, s * nz  # the origin's projection on the plane
    qx, qy, qz = px - a[0], py - a[1], pz - a[2]  # a → projection, in the plane
    # barycentric weights of the projection (signed areas over the area, all from differences)
    lb = ((qy * acz - qz * acy) * nx + (qz * acx - qx * acz) * ny + (qx * acy - qy * acx) * nz) / nn
    lc = ((aby * qz - abz * qy) * nx + (abz * qx - abx * qz) * ny + (abx * qy - aby * qx) * nz) / nn
    la = 1.0 - lb - lc
    if la >= 0.0 and lb >= 0.0 and lc >= 0.0:
        return 3, ka, kb, kc, la, lb, lc, px, py, pz
    # outside: the closest point is on an edge facing the origin's side
    r = (0, -1, -1, -1, 0.0, 0.0, 0.0, _INF, _INF, _INF)
    if lc < 0.0:
        r = _better(r, _seg(a, b, ka, kb))
    if lb < 0.0:
        r = _better(r, _seg(a, c, ka, kc))
    if la < 0.0:
        r = _better(r, _seg(b, c, kb, kc))
    return r


@njit(cache=True)
def _tet(a, b, c, d):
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
        r = _tri(a, b, c, 0, 1, 2)
        r = _better(r, _tri(a, b, d, 0, 1, 3))
        r = _better(r, _tri(a, c, d, 0, 2, 3))
        return _better(r, _tri(b, c, d, 1, 2, 3))
    # barycentric weights of the origin o: replace one vertex by o in the volume, o − a = −a
    ox, oy, oz = -a[0], -a[1], -a[2]
    lb = (ox * cx_ + oy * cy_ + oz * cz_) / vol
    lc = (abx * (oy * adz - oz * ady) + aby * (oz * adx - ox * adz) + abz * (ox * ady - oy * adx)) / vol
    ld = (abx * (acy * oz - acz * oy) + aby * (acz * ox - acx * oz) + abz * (acx * oy - acy * ox)) / vol
    la = 1.0 - lb - lc - ld
    if la >= 0.0 and lb >= 0.0 and lc >= 0.0 and ld >= 0.0:
        return 4, 0, 1, 2, la, lb, lc, 0.0, 0.0, 0.0
    r = (0, -1, -1, -1, 0.0, 0.0, 0.0, _INF, _INF, _INF)
    if la < 0.0:
        r = _better(r, _tri(b, c, d, 1, 2, 3))
    if lb < 0.0:
        r = _better(r, _tri(a, c, d, 0, 2, 3))
    if lc < 0.0:
        r = _better(r, _tri(a, b, d, 0, 1, 3))
    if ld < 0.0:
        r = _better(r, _tri(a, b, c, 0, 1, 2))
    return r


@njit(cache=True)
def _closest(n, p0, p1, p2, p3):
    if n == 1:
        return 1, 0, -1, -1, 1.0, 0.0, 0.0, p0[0], p0[1], p0[2]
    if n == 2:
        return _seg(p0, p1, 0, 1)
    if n == 3:
        return _tri(p0, p1, p2, 0, 1, 2)
    return _tet(p0, p1, p2, p3)


@njit(cache=True)
def _pick(k, a0, a1, a2, a3):
    if k == 0:
        return a0
    if k == 1:
        return a1
    if k == 2:
        return a2
    return a3


# -- the query ---------------------------------------------------------------------------------------------------

@njit(cache=True)
def core_query(verts, vstart, nstart, nbr, pos, quat, i, si, ki, j, sj, kj, gx, gy, gz, ha, hb, tol):
    """Signed distance of the cores of bodies i (A) and j (B); see the module docstring.

    Returns (status, dist, nx, ny, nz, pax, pay, paz, pbx, pby, pbz, ha, hb, iters): n unit from A to B,
    p_a, p_b world witness points on the two core boundaries with p_b − p_a = dist·n, (ha, hb) the support
    hints to cache, iters the GJK + EPA iterations."""
    return core_query_capped(verts, vstart, nstart, nbr, pos, quat, i, si, ki, j, sj, kj, gx, gy, gz, ha, hb,
                             tol, GJK_MAX_ITER, EPA_MAX_ITER)


@njit(cache=True)
def core_query_capped(verts, vstart, nstart, nbr, pos, quat, i, si, ki, j, sj, kj, gx, gy, gz, ha, hb, tol,
                      gjk_max_iter, epa_max_iter):
    """``core_query`` with explicit iteration caps (GJK supports, EPA added vertices)."""
    a0, a1 = vstart[ki], vstart[ki + 1]
    b0, b1 = vstart[kj], vstart[kj + 1]
    RA = _rotation(quat, i)
    RB = _rotation(quat, j)
    cx, cy, cz = pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1], pos[j, 2] - pos[i, 2]
    scale = si + sj + max(abs(cx), abs(cy), abs(cz))
    floor = FP_FLOOR * scale
    tol = max(tol, floor)
    ha = int(ha)
    hb = int(hb)

    # initial direction: the warm normal, else the centre difference, else x
    vx, vy, vz = gx, gy, gz
    if vx * vx + vy * vy + vz * vz == 0.0 or not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(vz)):
        vx, vy, vz = cx, cy, cz
        if vx * vx + vy * vy + vz * vz == 0.0:
            vx, vy, vz = 1.0, 0.0, 0.0
    ia, ib, wx, wy, wz = _support_d(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz, -vx, -vy, -vz,
                                    ha, hb)
    ha, hb = ia, ib
    # simplex: points, vertex indices in A and B, barycentric weights of v
    p0 = (wx, wy, wz)
    p1 = p0
    p2 = p0
    p3 = p0
    ia0 = ia1 = ia2 = ia3 = ia
    ib0 = ib1 = ib2 = ib3 = ib
    l0, l1, l2 = 1.0, 0.0, 0.0
    n = 1
    vx, vy, vz = wx, wy, wz
    status = -1
    iters = 0
    inside = False
    gap = _INF
    for it in range(gjk_max_iter):
        iters = it + 1
        vv = vx * vx + vy * vy + vz * vz
        if vv <= floor * floor:  # the origin is on the simplex (to rounding): touching or penetrating
            inside = True
            break
        ia, ib, wx, wy, wz = _support_d(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz,
                                        -vx, -vy, -vz, ha, hb)
        ha, hb = ia, ib
        vlen = math.sqrt(vv)
        gap = (vv - (vx * wx + vy * wy + vz * wz)) / vlen  # |v| − (lower bound of the distance)
        eps = max(floor, min(tol, REL_GAP * vlen))
        if gap <= eps:
            status = 0
            break
        if ((ia == ia0 and ib == ib0) or (n > 1 and ia == ia1 and ib == ib1)
                or (n > 2 and ia == ia2 and ib == ib2)):
            status = 0 if gap <= tol else -2  # repeated support point
            break
        w = (wx, wy, wz)
        if n == 1:
            p1, ia1, ib1 = w, ia, ib
        elif n == 2:
            p2, ia2, ib2 = w, ia, ib
        else:
            p3, ia3, ib3 = w, ia, ib
        m, k0, k1, k2, m0, m1, m2, ux, uy, uz = _closest(n + 1, p0, p1, p2, p3)
        if m == 4:
            n = 4
            inside = True
            break
        # no progress: |v| grows by more than rounding (a smaller simplex may represent v slightly better,
        # so equal-within-rounding is progress); keep the previous simplex
        if m == 0 or math.sqrt(ux * ux + uy * uy + uz * uz) > vlen + floor:
            status = 0 if gap <= tol else -2
            break
        q0, q1, q2 = _pick(k0, p0, p1, p2, p3), _pick(k1, p0, p1, p2, p3), _pick(k2, p0, p1, p2, p3)
        j0, j1, j2 = _pick(k0, ia0, ia1, ia2, ia3), _pick(k1, ia0, ia1, ia2, ia3), _pick(k2, ia0, ia1, ia2, ia3)
        h0, h1, h2 = _pick(k0, ib0, ib1, ib2, ib3), _pick(k1, ib0, ib1, ib2, ib3), _pick(k2, ib0, ib1, ib2, ib3)
        p0, p1, p2 = q0, q1, q2
        ia0, ia1, ia2 = j0, j1, j2
        ib0, ib1, ib2 = h0, h1, h2
        n = m
        l0, l1, l2 = m0, m1, m2
        vx, vy, vz = ux, uy, uz

    if inside:
        return _epa(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz, pos, i, n, p0, p1, p2, p3,
                    ia0, ia1, ia2, ia3, ib0, ib1, ib2, ib3, ha, hb, tol, floor, epa_max_iter, iters, gx, gy, gz)

    # separated: witness points from the barycentric weights of v on the simplex
    pax = pay = paz = pbx = pby = pbz = 0.0
    for k in range(n):
        lk = _pick(k, l0, l1, l2, 0.0)
        ak = _world(verts, _pick(k, ia0, ia1, ia2, ia3), si, RA)
        bk = _world(verts, _pick(k, ib0, ib1, ib2, ib3), sj, RB)
        pax += lk * ak[0]
        pay += lk * ak[1]
        paz += lk * ak[2]
        pbx += lk * bk[0]
        pby += lk * bk[1]
        pbz += lk * bk[2]
    dist = math.sqrt(vx * vx + vy * vy + vz * vz)
    if status == 0 and dist <= tol:
        status = 2
    ha, hb = ia0, ib0
    return (status, dist, vx / dist, vy / dist, vz / dist, pos[i, 0] + pax, pos[i, 1] + pay, pos[i, 2] + paz,
            pos[j, 0] + pbx, pos[j, 1] + pby, pos[j, 2] + pbz, ha, hb, iters)


# -- EPA ---------------------------------------------------------------------------------------------------------

@njit(cache=True)
def _face_plane(W, u, v, p):
    """Unit normal and offset of the triangle (u, v, p) (counter-clockwise from outside); zero if degenerate."""
    ex, ey, ez = W[v, 0] - W[u, 0], W[v, 1] - W[u, 1], W[v, 2] - W[u, 2]
    fx, fy, fz = W[p, 0] - W[u, 0], W[p, 1] - W[u, 1], W[p, 2] - W[u, 2]
    nx = ey * fz - ez * fy
    ny = ez * fx - ex * fz
    nz = ex * fy - ey * fx
    nn = nx * nx + ny * ny + nz * nz
    e2 = max(ex * ex + ey * ey + ez * ez, fx * fx + fy * fy + fz * fz)
    if not nn > (DEGENERATE * e2) ** 2:
        return 0.0, 0.0, 0.0, 0.0, False
    s = 1.0 / math.sqrt(nn)
    nx, ny, nz = nx * s, ny * s, nz * s
    # offset from the vertex nearest the origin's projection is as good as any; use the mean (symmetric)
    d = (nx * (W[u, 0] + W[v, 0] + W[p, 0]) + ny * (W[u, 1] + W[v, 1] + W[p, 1])
         + nz * (W[u, 2] + W[v, 2] + W[p, 2])) / 3.0
    return nx, ny, nz, d, True


@njit(cache=True)
def _bary(W, u, v, p, qx, qy, qz):
    """Barycentric weights of the point q (in the plane) in the triangle (u, v, p)."""
    abx, aby, abz = W[v, 0] - W[u, 0], W[v, 1] - W[u, 1], W[v, 2] - W[u, 2]
    acx, acy, acz = W[p, 0] - W[u, 0], W[p, 1] - W[u, 1], W[p, 2] - W[u, 2]
    nx = aby * acz - abz * acy
    ny = abz * acx - abx * acz
    nz = abx * acy - aby * acx
    nn = nx * nx + ny * ny + nz * nz
    rx, ry, rz = qx - W[u, 0], qy - W[u, 1], qz - W[u, 2]
    lb = ((ry * acz - rz * acy) * nx + (rz * acx - rx * acz) * ny + (rx * acy - ry * acx) * nz) / nn
    lc = ((aby * rz - abz * ry) * nx + (abz * rx - abx * rz) * ny + (abx * ry - aby * rx) * nz) / nn
    return 1.0 - lb - lc, lb, lc


@njit(cache=True)
def _epa(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz, pos, i, n, p0, p1, p2, p3,
         ia0, ia1, ia2, ia3, ib0, ib1, ib2, ib3, ha, hb, tol, floor, max_iter, iters, gx, gy, gz):
    maxv = max_iter + 4
    maxf = 2 * maxv
    W = np.empty((maxv, 3))
    FP = np.empty((maxf, 4))  # face unit normal (outward) and offset
    ibuf = np.empty(2 * maxv + 2 * maxv + 3 * maxf + 3 * maxf + 4 * maxf + 3 * maxf, np.int64)
    VA = ibuf[0:maxv]
    VB = ibuf[maxv:2 * maxv]
    smap = ibuf[2 * maxv:3 * maxv]  # face whose horizon edge starts at vertex (valid when stag == epoch)
    stag = ibuf[3 * maxv:4 * maxv]
    o = 4 * maxv
    FV = ibuf[o:o + 3 * maxf].reshape((maxf, 3))  # vertices, counter-clockwise from outside
    o += 3 * maxf
    FN = ibuf[o:o + 3 * maxf].reshape((maxf, 3))  # neighbour across edge k = (FV[k], FV[k+1])
    o += 3 * maxf
    alive = ibuf[o:o + maxf]
    vis = ibuf[o + maxf:o + 2 * maxf]  # epoch when found visible
    inv = ibuf[o + 2 * maxf:o + 3 * maxf]  # epoch when found invisible
    stack = ibuf[o + 3 * maxf:o + 4 * maxf]
    o += 4 * maxf
    HE = ibuf[o:o + 3 * maxf].reshape((maxf, 3))  # horizon edges (u, v, face beyond)

    nv = n
    for k in range(n):
        q = _pick(k, p0, p1, p2, p3)
        W[k, 0], W[k, 1], W[k, 2] = q[0], q[1], q[2]
        VA[k] = _pick(k, ia0, ia1, ia2, ia3)
        VB[k] = _pick(k, ib0, ib1, ib2, ib3)

    # fallback answer for early failures: zero distance along the best direction known
    fx, fy, fz = gx, gy, gz
    if fx * fx + fy * fy + fz * fz == 0.0:
        fx, fy, fz = cx, cy, cz
    fl = math.sqrt(fx * fx + fy * fy + fz * fz)
    if fl == 0.0:
        fx, fy, fz, fl = 1.0, 0.0, 0.0, 1.0
    fx, fy, fz = fx / fl, fy / fl, fz / fl

    # blow the simplex up to a tetrahedron: add the support farthest from its affine hull
    while nv < 4:
        bestd = -1.0
        bia = bib = -1
        bx = by = bz = 0.0
        if nv == 1:
            ndir = 6
        elif nv == 2:
            ndir = 4
        else:
            ndir = 2
        ex, ey, ez = W[1, 0] - W[0, 0], W[1, 1] - W[0, 1], W[1, 2] - W[0, 2]
        # perpendiculars of the segment (nv == 2) / normal of the triangle (nv == 3)
        if nv == 2:
            el = math.sqrt(ex * ex + ey * ey + ez * ez)
            ex, ey, ez = ex / el, ey / el, ez / el
            if abs(ex) <= abs(ey) and abs(ex) <= abs(ez):
                tx, ty, tz = 0.0, -ez, ey
            elif abs(ey) <= abs(ez):
                tx, ty, tz = ez, 0.0, -ex
            else:
                tx, ty, tz = -ey, ex, 0.0
            tl = math.sqrt(tx * tx + ty * ty + tz * tz)
            ux, uy, uz = tx / tl, ty / tl, tz / tl
            sx, sy, sz = ey * uz - ez * uy, ez * ux - ex * uz, ex * uy - ey * ux
        elif nv == 3:
            hx, hy, hz = W[2, 0] - W[0, 0], W[2, 1] - W[0, 1], W[2, 2] - W[0, 2]
            ux, uy, uz = ey * hz - ez * hy, ez * hx - ex * hz, ex * hy - ey * hx
            ul = math.sqrt(ux * ux + uy * uy + uz * uz)
            ux, uy, uz = ux / ul, uy / ul, uz / ul
            sx = sy = sz = 0.0
        else:
            ux = uy = uz = sx = sy = sz = 0.0
        for t in range(ndir):
            if nv == 1:
                dx = 1.0 if t == 0 else (-1.0 if t == 1 else 0.0)
                dy = 1.0 if t == 2 else (-1.0 if t == 3 else 0.0)
                dz = 1.0 if t == 4 else (-1.0 if t == 5 else 0.0)
            elif nv == 2:
                sg = 1.0 if t % 2 == 0 else -1.0
                if t < 2:
                    dx, dy, dz = sg * ux, sg * uy, sg * uz
                else:
                    dx, dy, dz = sg * sx, sg * sy, sg * sz
            else:
                sg = 1.0 if t == 0 else -1.0
                dx, dy, dz = sg * ux, sg * uy, sg * uz
            qa, qb, qx, qy, qz = _support_d(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz,
                                            dx, dy, dz, ha, hb)
            rx, ry, rz = qx - W[0, 0], qy - W[0, 1], qz - W[0, 2]
            if nv == 1:
                dd = rx * rx + ry * ry + rz * rz
            elif nv == 2:
                tt = rx * ex + ry * ey + rz * ez
                dd = rx * rx + ry * ry + rz * rz - tt * tt
            else:
                tt = rx * ux + ry * uy + rz * uz
                dd = tt * tt
            if dd > bestd:
                bestd, bia, bib, bx, by, bz = dd, qa, qb, qx, qy, qz
        if not bestd > (floor * floor):
            return (-2, 0.0, fx, fy, fz, pos[i, 0], pos[i, 1], pos[i, 2], pos[i, 0], pos[i, 1], pos[i, 2], ha, hb,
                    iters)
        W[nv, 0], W[nv, 1], W[nv, 2] = bx, by, bz
        VA[nv] = bia
        VB[nv] = bib
        nv += 1

    # orient the tetrahedron positively, then its four outward faces
    ex, ey, ez = W[1, 0] - W[0, 0], W[1, 1] - W[0, 1], W[1, 2] - W[0, 2]
    hx, hy, hz = W[2, 0] - W[0, 0], W[2, 1] - W[0, 1], W[2, 2] - W[0, 2]
    kx, ky, kz = W[3, 0] - W[0, 0], W[3, 1] - W[0, 1], W[3, 2] - W[0, 2]
    vol = ex * (hy * kz - hz * ky) + ey * (hz * kx - hx * kz) + ez * (hx * ky - hy * kx)
    e2 = max(ex * ex + ey * ey + ez * ez, hx * hx + hy * hy + hz * hz, kx * kx + ky * ky + kz * kz)
    if not abs(vol) > DEGENERATE * e2 * math.sqrt(e2):
        return (-2, 0.0, fx, fy, fz, pos[i, 0], pos[i, 1], pos[i, 2], pos[i, 0], pos[i, 1], pos[i, 2], ha, hb,
                iters)
    if vol < 0.0:
        for a in range(3):
            W[0, a], W[1, a] = W[1, a], W[0, a]
        VA[0], VA[1] = VA[1], VA[0]
        VB[0], VB[1] = VB[1], VB[0]
    FV[0, 0], FV[0, 1], FV[0, 2] = 0, 2, 1
    FV[1, 0], FV[1, 1], FV[1, 2] = 0, 1, 3
    FV[2, 0], FV[2, 1], FV[2, 2] = 1, 2, 3
    FV[3, 0], FV[3, 1], FV[3, 2] = 0, 3, 2
    nfh = 4  # high-water mark of face slots
    for f in range(4):
        alive[f] = 1
        vis[f] = 0
        inv[f] = 0
        for k in range(3):
            u, v = FV[f, k], FV[f, (k + 1) % 3]
            for g in range(4):
                for kk in range(3):
                    if FV[g, kk] == v and FV[g, (kk + 1) % 3] == u:
                        FN[f, k] = g
        nx, ny, nz, d, ok = _face_plane(W, FV[f, 0], FV[f, 1], FV[f, 2])
        if not ok:
            return (-2, 0.0, fx, fy, fz, pos[i, 0], pos[i, 1], pos[i, 2], pos[i, 0], pos[i, 1], pos[i, 2], ha,
                    hb, iters)
        FP[f, 0], FP[f, 1], FP[f, 2], FP[f, 3] = nx, ny, nz, d
    for v in range(maxv):
        stag[v] = 0

    status = -1
    f = 0
    epoch = 0
    free_head = -1  # singly linked free list threaded through FN[f, 0] of dead faces
    for it in range(max_iter + 1):
        # the face nearest the origin (signed offset: negative when the origin is beyond it)
        f = -1
        dmin = _INF
        for g in range(nfh):
            if alive[g] == 1 and FP[g, 3] < dmin:
                dmin = FP[g, 3]
                f = g
        nx, ny, nz = FP[f, 0], FP[f, 1], FP[f, 2]
        if it == max_iter:
            break  # cap: f is the best estimate
        iters += 1
        qa, qb, qx, qy, qz = _support_d(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz,
                                        nx, ny, nz, ha, hb)
        ha, hb = qa, qb
        gap = nx * qx + ny * qy + nz * qz - dmin
        eps = max(floor, min(tol, REL_GAP * abs(dmin)))
        if gap <= eps:
            status = 1
            break
        rep = False
        for v in range(nv):
            if VA[v] == qa and VB[v] == qb:
                rep = True
                break
        if rep:
            status = 1 if gap <= tol else -2
            break
        if nv == maxv:
            break
        p = nv
        W[p, 0], W[p, 1], W[p, 2] = qx, qy, qz
        VA[p] = qa
        VB[p] = qb
        nv += 1
        # visible region: flood fill from f over faces that see the new point
        epoch += 1
        vis[f] = epoch
        top = 0
        stack[top] = f
        top += 1
        nh = 0
        broken = False
        while top > 0:
            top -= 1
            g = stack[top]
            for k in range(3):
                h = FN[g, k]
                if vis[h] == epoch:
                    continue
                if inv[h] != epoch:
                    u = FV[h, 0]
                    if ((qx - W[u, 0]) * FP[h, 0] + (qy - W[u, 1]) * FP[h, 1] + (qz - W[u, 2]) * FP[h, 2]
                            > floor):
                        vis[h] = epoch
                        stack[top] = h
                        top += 1
                        continue
                    inv[h] = epoch
                if nh == maxf:
                    broken = True
                    break
                HE[nh, 0] = FV[g, k]
                HE[nh, 1] = FV[g, (k + 1) % 3]
                HE[nh, 2] = h
                nh += 1
            if broken:
                break
        if broken:
            status = -2
            break
        # kill the visible faces (every slot marked with this epoch)
        for g in range(nfh):
            if alive[g] == 1 and vis[g] == epoch:
                alive[g] = 0
                FN[g, 0] = free_head
                free_head = g
        # new faces on the horizon edges
        for e in range(nh):
            u, v, h = HE[e, 0], HE[e, 1], HE[e, 2]
            if free_head >= 0:
                g = free_head
                free_head = FN[g, 0]
            elif nfh < maxf:
                g = nfh
                nfh += 1
            else:
                broken = True
                break
            alive[g] = 1
            vis[g] = 0
            inv[g] = 0
            FV[g, 0], FV[g, 1], FV[g, 2] = u, v, p
            FN[g, 0] = h
            found = False
            for kk in range(3):
                if FV[h, kk] == v and FV[h, (kk + 1) % 3] == u:
                    FN[h, kk] = g
                    found = True
            if not found or stag[u] == epoch:  # not one simple loop
                broken = True
                break
            stag[u] = epoch
            smap[u] = g
            pnx, pny, pnz, pd, ok = _face_plane(W, u, v, p)
            if not ok:
                broken = True
                break
            FP[g, 0], FP[g, 1], FP[g, 2], FP[g, 3] = pnx, pny, pnz, pd
        if broken:
            status = -2
            break
        # link the fan: F = (u, v, p) meets the face starting at v across (v, p) and the one ending at u
        for e in range(nh):
            u, v = HE[e, 0], HE[e, 1]
            if stag[v] != epoch:
                broken = True
                break
            g = smap[u]
            gn = smap[v]
            FN[g, 1] = gn
            FN[gn, 2] = g
        if broken:
            status = -2
            break

    # answer from face f: the origin's projection d·n on it, expressed on its vertices
    nx, ny, nz, dmin = FP[f, 0], FP[f, 1], FP[f, 2], FP[f, 3]
    qx, qy, qz = dmin * nx, dmin * ny, dmin * nz
    la, lb, lc = _bary(W, FV[f, 0], FV[f, 1], FV[f, 2], qx, qy, qz)
    if min(la, lb, lc) < -1e-9:
        # a coplanar neighbour (same plane within eps) may hold the projection
        eps = max(floor, min(tol, REL_GAP * abs(dmin)))
        for g in range(nfh):
            if alive[g] == 1 and g != f and FP[g, 3] <= dmin + eps:
                ga, gb, gc = _bary(W, FV[g, 0], FV[g, 1], FV[g, 2], qx, qy, qz)
                if min(ga, gb, gc) >= -1e-9 and FP[g, 0] * nx + FP[g, 1] * ny + FP[g, 2] * nz > 1.0 - 1e-9:
                    f = g
                    la, lb, lc = ga, gb, gc
                    break
        if min(la, lb, lc) < -1e-9:  # clamp (the witness relation then holds to the face's extent only)
            la, lb, lc = max(la, 0.0), max(lb, 0.0), max(lc, 0.0)
            sl = la + lb + lc
            la, lb, lc = la / sl, lb / sl, lc / sl
    pax = pay = paz = pbx = pby = pbz = 0.0
    best = -1.0
    for k in range(3):
        lk = la if k == 0 else (lb if k == 1 else lc)
        u = FV[f, k]
        ak = _world(verts, VA[u], si, RA)
        bk = _world(verts, VB[u], sj, RB)
        pax += lk * ak[0]
        pay += lk * ak[1]
        paz += lk * ak[2]
        pbx += lk * bk[0]
        pby += lk * bk[1]
        pbz += lk * bk[2]
        if lk > best:
            best = lk
            ha, hb = VA[u], VB[u]
    dist = -dmin
    if status == 1 and abs(dist) <= tol:
        status = 2
    elif status == 1 and dist > tol:
        status = 0
    # p_b is relative to x_A + c = x_B: b_k were computed relative to x_B (without c)
    return (status, dist, -nx, -ny, -nz, pos[i, 0] + pax, pos[i, 1] + pay, pos[i, 2] + paz,
            pos[i, 0] + cx + pbx, pos[i, 1] + cy + pby, pos[i, 2] + cz + pbz, ha, hb, iters)
