"""Warm start of an overlapping pair: D's contact face next to the support hints, and the certified facet
path (module docstring of :mod:`grainlab.engine.narrowphase`, "Warm penetration")."""

from __future__ import annotations

import math

from numba import njit

from grainlab.engine.narrowphase.gjk import _gjk
from grainlab.engine.narrowphase.records import _INF, DEGENERATE, NOFACET, REL_GAP, Facet, Hints, Pair, Result, Simplex
from grainlab.engine.narrowphase.simplex import _bary3, _cross_of, _perpendiculars, _plane
from grainlab.engine.narrowphase.support import (_answer, _clamped, _far_point, _pick, _support_d, _to_body, _world,
                                                 _wpoint)


@njit(cache=True)
def _band(verts, nstart, nbr, v, dx, dy, dz, s, tau):
    """Up to 3 vertices of a core near its supporting plane along d (body frame): v (the support) and the
    neighbours of v whose height s·(u·d) is within tau of v's. Returns (count, u0, u1, u2)."""
    hv = verts[v, 0] * dx + verts[v, 1] * dy + verts[v, 2] * dz
    k = 1
    u1 = u2 = v
    for e in range(nstart[v], nstart[v + 1]):
        u = nbr[e]
        if s * (hv - (verts[u, 0] * dx + verts[u, 1] * dy + verts[u, 2] * dz)) <= tau:
            if k == 1:
                u1 = u
            else:
                u2 = u
            k += 1
            if k == 3:
                break
    return k, v, u1, u2


@njit(cache=True, inline="always")
def _dot(p, tx, ty, tz):
    return p[0] * tx + p[1] * ty + p[2] * tz


@njit(cache=True, inline="always")
def _planar(q, kb, ct, at, bt):
    """In-plane coordinate of the point b − a of D numbered q (a = q // kb, b = q % kb of the bands)."""
    return ct + _pick(q % kb, bt[0], bt[1], bt[2], 0.0) - _pick(q // kb, at[0], at[1], at[2], 0.0)


@njit(cache=True, inline="always")
def _facing_triangle(ka, kb, ct, cu, at, au, bt, bu):
    """Of the triangles of the ka·kb points b − a in the plane ⟂ g (coordinates from _planar), the first
    whose projection holds the origin, else the one nearest to hold it: its point numbers, (−1, …) if none."""
    npt = ka * kb
    best = -_INF
    r0, r1, r2 = -1, -1, -1
    for q0 in range(npt):
        x0, y0 = _planar(q0, kb, ct, at, bt), _planar(q0, kb, cu, au, bu)
        for q1 in range(q0 + 1, npt):
            x1, y1 = _planar(q1, kb, ct, at, bt), _planar(q1, kb, cu, au, bu)
            e01 = x0 * y1 - x1 * y0  # signed areas of (origin, edge): all of the triangle's sign ⇒ inside
            for q2 in range(q1 + 1, npt):
                x2, y2 = _planar(q2, kb, ct, at, bt), _planar(q2, kb, cu, au, bu)
                area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
                if area == 0.0:
                    continue
                e12 = x1 * y2 - x2 * y1
                e20 = x2 * y0 - x0 * y2
                # smallest barycentric weight of the origin's projection (each signed area over the triangle's:
                # min(e)/area would be the largest weight of a clockwise triangle)
                mn = min(e01 / area, e12 / area, e20 / area)
                if mn > best:
                    best = mn
                    r0, r1, r2 = q0, q1, q2
                    if mn >= 0.0:
                        break
            if best >= 0.0:
                break
        if best >= 0.0:
            break
    return r0, r1, r2


@njit(cache=True)
def _contact_face(verts, nstart, nbr, pair, gx, gy, gz, ia, ib, tau):
    """A triangle of D's face facing m = −g (points b − a from the cores' vertices near their supporting
    planes along ±g) whose projection along g contains the origin, or ok = False. Returns (ok, the triangle
    as a simplex of 3 points, its slot 3 a copy of slot 2)."""
    RA, RB, si, sj = pair.RA, pair.RB, pair.si, pair.sj
    # A's side facing B: along +g; B's side facing A: along −g (body frames)
    dax, day, daz = _to_body(RA, gx, gy, gz)
    dbx, dby, dbz = _to_body(RB, gx, gy, gz)
    ka, ua0, ua1, ua2 = _band(verts, nstart, nbr, ia, dax, day, daz, si, tau)
    kb, ub0, ub1, ub2 = _band(verts, nstart, nbr, ib, -dbx, -dby, -dbz, sj, tau)
    tx, ty, tz, ux, uy, uz = _perpendiculars(gx, gy, gz)  # in-plane axes (t, u) ⟂ g
    # world vertices relative to x_A (A) and to x_B (B), and their in-plane coordinates: a point b − a of D
    # projects to (t·(c + b − a), u·(c + b − a)), so the ≤ 9 points cost nothing more to enumerate
    A0, A1, A2 = _world(verts, ua0, si, RA), _world(verts, ua1, si, RA), _world(verts, ua2, si, RA)
    B0, B1, B2 = _world(verts, ub0, sj, RB), _world(verts, ub1, sj, RB), _world(verts, ub2, sj, RB)
    ct, cu = pair.cx * tx + pair.cy * ty + pair.cz * tz, pair.cx * ux + pair.cy * uy + pair.cz * uz
    at = (_dot(A0, tx, ty, tz), _dot(A1, tx, ty, tz), _dot(A2, tx, ty, tz))
    au = (_dot(A0, ux, uy, uz), _dot(A1, ux, uy, uz), _dot(A2, ux, uy, uz))
    bt = (_dot(B0, tx, ty, tz), _dot(B1, tx, ty, tz), _dot(B2, tx, ty, tz))
    bu = (_dot(B0, ux, uy, uz), _dot(B1, ux, uy, uz), _dot(B2, ux, uy, uz))
    r0, r1, r2 = _facing_triangle(ka, kb, ct, cu, at, au, bt, bu)
    zero = (0.0, 0.0, 0.0)
    if r0 < 0:
        return False, Simplex(3, zero, zero, zero, zero, ia, ia, ia, ia, ib, ib, ib, ib)
    # the triangle holding the origin's projection, or (the contact is near the face's rim) the nearest:
    # that still seeds EPA well
    ja0, ja1, ja2 = (_pick(r0 // kb, ua0, ua1, ua2, ua2), _pick(r1 // kb, ua0, ua1, ua2, ua2),
                     _pick(r2 // kb, ua0, ua1, ua2, ua2))
    jb0, jb1, jb2 = (_pick(r0 % kb, ub0, ub1, ub2, ub2), _pick(r1 % kb, ub0, ub1, ub2, ub2),
                     _pick(r2 % kb, ub0, ub1, ub2, ub2))
    p0, p1, p2 = _wpoint(verts, pair, ja0, jb0), _wpoint(verts, pair, ja1, jb1), _wpoint(verts, pair, ja2, jb2)
    return True, Simplex(3, p0, p1, p2, p2, ja0, ja1, ja2, ja2, jb0, jb1, jb2, jb2)


# -- the certified facet path ------------------------------------------------------------------------------------

@njit(cache=True)
def _plane3(p, q, r, o):
    """Unit normal and offset (from the mean of the vertices, as _plane) of the plane of the triangle
    (p, q, r), oriented so that the point o lies below it; ok = False when the triangle is degenerate or o is
    not strictly below."""
    nx, ny, nz, d, ok = _plane(p, q, r)
    if not ok:
        return 0.0, 0.0, 0.0, 0.0, False
    h = nx * o[0] + ny * o[1] + nz * o[2] - d
    if h > 0.0:
        nx, ny, nz, d, h = -nx, -ny, -nz, -d, -h
    return nx, ny, nz, d, h < 0.0


@njit(cache=True)
def _side_offset(u, v, X, o):
    """Offset of the face (u, v, X) of a pyramid with apex X, o a point strictly inside its base; −∞ when
    degenerate (so that no certificate rests on it)."""
    nx, ny, nz, d, ok = _plane3(u, v, X, o)
    return d if ok else -_INF


@njit(cache=True, inline="always")
def _side_clears(u, v, X, o, bound):
    """Whether the face (u, v, X) of a pyramid with apex X (o strictly inside its base) has an offset of at
    least ``bound`` (its plane as :func:`_plane3` makes it): the test of :func:`_side_offset` ≥ bound without
    its square root and division. False when degenerate."""
    ab, ac, n, nn = _cross_of(u, v, X)
    if not nn > (DEGENERATE * max(ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2],
                                  ac[0] * ac[0] + ac[1] * ac[1] + ac[2] * ac[2])) ** 2:
        return False
    dm = (n[0] * (u[0] + v[0] + X[0]) + n[1] * (u[1] + v[1] + X[1]) + n[2] * (u[2] + v[2] + X[2])) / 3.0
    h = n[0] * o[0] + n[1] * o[1] + n[2] * o[2] - dm
    if h > 0.0:
        dm, h = -dm, -h
    if not h < 0.0:
        return False
    if dm >= 0.0:  # offset dm/|n| ≥ 0
        return bound <= 0.0 or dm * dm >= bound * bound * nn
    return bound < 0.0 and dm * dm <= bound * bound * nn


@njit(cache=True, inline="always")
def _moved(pair, tx, ty, tz):
    """The pair with B moved by t: D_t = D + t."""
    return Pair(pair.a0, pair.a1, pair.b0, pair.b1, pair.RA, pair.RB, pair.si, pair.sj, pair.cx + tx, pair.cy + ty,
                pair.cz + tz, pair.xi, pair.xj, pair.tol, pair.floor)


@njit(cache=True, inline="always")
def _triangle_of(r):
    """The vertex pairs (ia, ib) of the triangle of D_t's boundary that GJK (result r) ended on, converged;
    ok = False if it did not."""
    S = r.simplex
    ia0, ia1, ia2, ib0, ib1, ib2 = S.ia0, S.ia1, S.ia2, S.ib0, S.ib1, S.ib2
    if r.status == 0 and not r.inside and S.n == 2 and ia0 != ia1 and ib0 != ib1:
        # a segment (a, b)–(a', b') is no edge of D (those are translates of A's or B's edges): it is the
        # diagonal of the parallelogram facet {a, a'} × {b, b'} (an edge–edge contact at the crossing point
        # of the edges), whose corner (a, b') completes the triangle
        ia1, ia2, ib1, ib2 = ia0, ia1, ib1, ib1
    elif r.status != 0 or r.inside or S.n != 3:  # not a converged closest point inside a triangle of D_t's boundary
        return False, ia0, ia1, ia2, ib0, ib1, ib2
    return True, ia0, ia1, ia2, ib0, ib1, ib2


@njit(cache=True)
def _parallelogram(verts, pair, T, p, lower):
    """An edge–edge facet of D is a parallelogram {a, a'} × {b, b'} of which the triangle T (the tetrahedron
    (T, X) with T's offset p) is half: a diagonal of it is no edge of D, so the pyramid on the whole
    parallelogram (4th corner Y, vertex pair ya, yb) replaces the one on T. Returns (lower bound, ya, yb,
    corners c1, c2 of T next to Y, Y); ya = −1: no parallelogram, the bound as it was."""
    ia0, ia1, ia2, ib0, ib1, ib2 = T.ia0, T.ia1, T.ia2, T.ib0, T.ib1, T.ib2
    T0, T1, T2, X = T.p0, T.p1, T.p2, T.p3
    Y = (0.0, 0.0, 0.0)
    ya = yb = -1
    c0 = c1 = c2 = 0
    # corner c0: shares its A vertex with one of the others and its B vertex with the other
    for k in range(3):
        k1, k2 = (k + 1) % 3, (k + 2) % 3
        ak, a1_, a2_ = _pick(k, ia0, ia1, ia2, ia2), _pick(k1, ia0, ia1, ia2, ia2), _pick(k2, ia0, ia1, ia2, ia2)
        bk, b1_, b2_ = _pick(k, ib0, ib1, ib2, ib2), _pick(k1, ib0, ib1, ib2, ib2), _pick(k2, ib0, ib1, ib2, ib2)
        if ((ak == a1_ and bk == b2_ and bk != b1_ and ak != a2_)
                or (ak == a2_ and bk == b1_ and bk != b2_ and ak != a1_)):
            c0, c1, c2 = k, k1, k2
            ya = a2_ if ak == a1_ else a1_
            yb = b1_ if ak == a1_ else b2_
            break
    if ya >= 0:
        C = _pick(c0, T0, T1, T2, T2)
        D1 = _pick(c1, T0, T1, T2, T2)
        D2 = _pick(c2, T0, T1, T2, T2)
        Y = _wpoint(verts, pair, ya, yb)
        o = (0.5 * (D1[0] + D2[0]), 0.5 * (D1[1] + D2[1]), 0.5 * (D1[2] + D2[2]))  # the centre of C D1 Y D2
        ux, uy, uz, py, oky = _plane3(D1, Y, D2, X)  # the other half (coplanar up to rounding)
        if oky:
            lower = min(p, py, _side_offset(C, D1, X, o), _side_offset(D1, Y, X, o), _side_offset(Y, D2, X, o),
                        _side_offset(D2, C, X, o))
        else:
            ya = -1
    return lower, ya, yb, c1, c2, Y


@njit(cache=True)
def _certified_facet(verts, nstart, nbr, pair, gx, gy, gz, ov, face, iters, gjk_max_iter):
    """Warm penetration: the facet of D next to the warm start, found by GJK on the pair pulled apart along g,
    and certified as EPA's answer would be; see the module docstring ("Warm penetration"). (gx, gy, gz): the
    unit warm normal; ov > 0: the overlap of the cores along it; ``face``: the start simplex, on D's face
    facing the origin along −g; ``iters``: the iterations so far. Returns a :class:`Facet`."""
    zero = (0.0, 0.0, 0.0)
    none = Result(-2, 0.0, gx, gy, gz, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1, -1, 0, NOFACET)
    # D_t = D + t·g (B moved by t along g): its distance to the origin is about t − ov > 0, and for t ≫ the
    # facets' size its closest point is the foot of −t·g on D's facet next to the origin's projection, which
    # GJK reaches along directions within a few degrees of g (supports next to the contact, not across D)
    t = ov + (pair.si + pair.sj)
    tx, ty, tz = t * gx, t * gy, t * gz
    q0, q1, q2 = face.p0, face.p1, face.p2
    w2 = (q2[0] + tx, q2[1] + ty, q2[2] + tz)
    start = Simplex(face.n, (q0[0] + tx, q0[1] + ty, q0[2] + tz), (q1[0] + tx, q1[1] + ty, q1[2] + tz), w2, w2,
                    face.ia0, face.ia1, face.ia2, face.ia2, face.ib0, face.ib1, face.ib2, face.ib2)
    r = _gjk(verts, nstart, nbr, _moved(pair, tx, ty, tz), start, Hints(face.ia0, face.ib0), gjk_max_iter)
    iters += r.iters
    sa, sb = r.hints.ha, r.hints.hb  # the last support, along m below
    nothing = Facet(0, none, Simplex(0, zero, zero, zero, zero, -1, -1, -1, -1, -1, -1, -1, -1), r.hints, iters)
    ok, ia0, ia1, ia2, ib0, ib1, ib2 = _triangle_of(r)
    if not ok:
        return nothing
    vx, vy, vz = r.v
    vl = math.sqrt(vx * vx + vy * vy + vz * vz)
    mx, my, mz = -vx / vl, -vy / vl, -vz / vl  # D's outward normal of that facet
    # the triangle T, the support along m and an apex X in D's own coordinates (all of them points of D)
    T0, T1, T2 = _wpoint(verts, pair, ia0, ib0), _wpoint(verts, pair, ia1, ib1), _wpoint(verts, pair, ia2, ib2)
    S = _wpoint(verts, pair, sa, sb)
    fa, fb, xx, xy, xz = _far_point(verts, pair, gx, gy, gz)
    tet = Simplex(4, T0, T1, T2, (xx, xy, xz), ia0, ia1, ia2, fa, ib0, ib1, ib2, fb)
    nx, ny, nz, p, ok = _plane3(T0, T1, T2, tet.p3)
    if not ok or nx * mx + ny * my + nz * mz < 0.5 or p < 0.0:
        return nothing
    return _certify(verts, pair, tet, nx, ny, nz, p, mx * S[0] + my * S[1] + mz * S[2], r.hints, iters)


@njit(cache=True)
def _recertified(verts, nstart, nbr, pair, facet, iters):
    """The facet cached by the last certified answer (``facet``: T's and X's vertex pairs, Result.facet),
    certified again at the bodies' new poses: T, X and T's plane from the same vertex pairs, the upper bound
    h_D(n) by one support along T's normal (climbs from T's first vertex pair), then :func:`_certify`. A
    persisting contact whose facet of D has not changed costs no GJK and no contact-face search. Returns a
    :class:`Facet` (code 1: certified; else 0, the warm path follows). The vertex pairs are only a seed:
    the certificate is computed afresh, so a stale or foreign facet cannot give a wrong answer."""
    ia0, ia1, ia2, fa, ib0, ib1, ib2, fb = facet
    zero = (0.0, 0.0, 0.0)
    nothing = Facet(0, Result(-2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1, -1, iters, NOFACET),
                    Simplex(0, zero, zero, zero, zero, -1, -1, -1, -1, -1, -1, -1, -1), Hints(-1, -1), iters)
    a0, a1, b0, b1 = pair.a0, pair.a1, pair.b0, pair.b1
    if not (a0 <= min(ia0, ia1, ia2, fa) and max(ia0, ia1, ia2, fa) < a1 and b0 <= min(ib0, ib1, ib2, fb)
            and max(ib0, ib1, ib2, fb) < b1):
        return nothing
    T0, T1, T2 = _wpoint(verts, pair, ia0, ib0), _wpoint(verts, pair, ia1, ib1), _wpoint(verts, pair, ia2, ib2)
    tet = Simplex(4, T0, T1, T2, _wpoint(verts, pair, fa, fb), ia0, ia1, ia2, fa, ib0, ib1, ib2, fb)
    nx, ny, nz, p, ok = _plane3(T0, T1, T2, tet.p3)
    if not ok or p < 0.0:
        return nothing
    sa, sb, sx, sy, sz = _support_d(verts, nstart, nbr, pair, nx, ny, nz, ia0, ib0)
    c = _certify(verts, pair, tet, nx, ny, nz, p, nx * sx + ny * sy + nz * sz, Hints(sa, sb), iters + 1)
    return c if c.code == 1 else nothing


@njit(cache=True)
def _certify(verts, pair, tet, nx, ny, nz, p, upper, hints, iters):
    """Steps (3)–(4) of the certified facet path on the tetrahedron ``tet`` = (T, X) of points of D: T's
    outward unit normal n and offset p (the origin below T's plane by p), ``upper`` = h_D(m) for a unit m
    near n. Returns a :class:`Facet`: code 1, the answer (and its facet to cache), else code 2 with ``tet``
    to seed EPA."""
    T0, T1, T2, X = tet.p0, tet.p1, tet.p2, tet.p3
    ia0, ia1, ia2, ib0, ib1, ib2 = tet.ia0, tet.ia1, tet.ia2, tet.ib0, tet.ib1, tet.ib2
    zero = (0.0, 0.0, 0.0)
    # lower bound: the origin's distance to the boundary of the pyramid P = conv(T, X) ⊂ D, its smallest
    # face offset; certified when it is at least upper − eps (each face tested against that bound)
    eps = max(pair.floor, min(pair.tol, REL_GAP * p))
    o = ((T0[0] + T1[0] + T2[0]) / 3.0, (T0[1] + T1[1] + T2[1]) / 3.0, (T0[2] + T1[2] + T2[2]) / 3.0)
    bound = upper - eps
    certified = (p >= bound and _side_clears(T0, T1, X, o, bound) and _side_clears(T1, T2, X, o, bound)
                 and _side_clears(T2, T0, X, o, bound))
    Y = zero
    ya = yb = -1
    c1 = c2 = 0
    if not certified and not (ia0 == ia1 and ia1 == ia2):
        lower, ya, yb, c1, c2, Y = _parallelogram(verts, pair, tet, p, -_INF)
        certified = upper - lower <= eps
    none = Result(-2, 0.0, nx, ny, nz, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1, -1, 0, NOFACET)
    uncertified = Facet(2, none, tet, hints, iters)
    if not certified:  # EPA from the tetrahedron, its faces are those of P
        return uncertified
    # certified: depth p ∈ [lower, upper], normal n = −(T's normal); witness points from the origin's
    # projection p·n on T (or, for a parallelogram, on its other half), expressed on the vertex pairs
    qx, qy, qz = p * nx, p * ny, p * nz
    la, lb, lc = _bary3(T0, T1, T2, qx, qy, qz)
    ja, jb = (ia0, ia1, ia2), (ib0, ib1, ib2)
    if min(la, lb, lc) < -1e-9 and ya >= 0:
        la, lb, lc = _bary3(_pick(c1, T0, T1, T2, T2), Y, _pick(c2, T0, T1, T2, T2), qx, qy, qz)
        ja = (_pick(c1, ia0, ia1, ia2, ia2), ya, _pick(c2, ia0, ia1, ia2, ia2))
        jb = (_pick(c1, ib0, ib1, ib2, ib2), yb, _pick(c2, ib0, ib1, ib2, ib2))
    if min(la, lb, lc) < -1e-9:  # the facet extends beyond T there: EPA finds the coplanar triangle
        return uncertified
    la, lb, lc = _clamped(la, lb, lc)
    dist = -p
    status = 2 if abs(dist) <= pair.tol else 1
    facet = (ja[0], ja[1], ja[2], tet.ia3, jb[0], jb[1], jb[2], tet.ib3)
    res = _answer(verts, pair, status, dist, nx, ny, nz, la, lb, lc, ja, jb, ja[0], jb[0], iters, facet)
    return Facet(1, res, tet, Hints(res.ha, res.hb), iters)
