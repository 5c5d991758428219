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

Warm start (g = the previous normal, ha / hb = the previous support vertices)
--------------------------------------------------------------------------------
* every climb starts from the last support found (the first from the hints; EPA's from the best vertex
  of the face expanded), so successive supports along nearby directions cost a step or two;
* the first support is S_D(−g), then D's contact face facing the origin along −g is looked up next to it:
  pairs b − a of the core vertices within ``BAND`` × (s_i + s_j) of their supporting planes along ±g
  (the support vertices and their neighbours, at most 3 per core), and of their triangles the one whose
  projection along g holds the origin (else the nearest);
* separated along g: GJK starts from that triangle (a persisting vertex–face or edge–edge contact: 2-3
  supports instead of ~11);
* overlapping along g (a persisting penetration): the certified facet path below; where it cannot
  certify, EPA starts from its tetrahedron (or from that triangle and a far point of D), skipping GJK.
  EPA does not need the origin inside its start: the face of smallest signed distance is expanded first,
  and a converged non-negative depth means the origin is inside the polytope, so the answer is certified
  exactly as from GJK's tetrahedron. If that EPA ends separated or fails, the general path (GJK, then EPA)
  runs. No seed decides the answer: each is only a starting point;
* a cold query (g = 0) uses the centre difference; hints outside the template (or −1) are ignored.

Warm penetration: the certified facet path
------------------------------------------
With the paper's relative rounding (1e-4) the cores penetrate in almost every contact, and a persisting
contact keeps its facet of D from one step to the next. With m the outward normal of D's facet nearest the
origin and the origin inside D, the depth is dist(0, ∂D) = min_u h_D(u) (h_D the support function), so

* upper bound: h_D(u) for any unit u;
* lower bound: the origin's distance to the boundary of any polytope P ⊂ D that contains it (its smallest
  face offset) — P = conv(points of D), EPA's polytope being one such P.

Steps (``_certified_facet``): (1) pull B apart along g by t = ov + s_i + s_j (ov = the overlap of the
cores along g, from the first support), so that the origin lies outside D_t = D + t·g; (2) GJK on D_t from
the contact face: its closest point is the foot of −t·g on D's facet next to the origin's projection (t
larger than the facets keeps GJK's directions within a few degrees of g, so its supports stay next to the
contact); GJK must end converged on a triangle T of D's boundary, giving the normal m = −v̂ and, from its
last support along m, upper = h_D(m); (3) P = conv(T, X) with X a point of D far along −m (B's and A's
best of 8 spread vertices along ±g, no climb): lower = min(offset of T, offsets of the three faces through
T's edges and X). An edge–edge facet of D is a parallelogram {a, a'} × {b, b'} of which T is half; then P
is the pyramid on the whole parallelogram (its diagonal is no edge of D). (4) Certified when
upper − lower ≤ ε (ε as EPA's): the answer is T's offset p ∈ [lower, upper] and normal −(T's normal), the
witness points from the origin's projection on T — the very criterion that ends EPA (EPA's last face and
its support), so the result is as exact as EPA's, and deterministic. It is the *global* minimum: no
direction of D is closer than lower (P ⊂ D contains the ball of radius lower about the origin), whatever
the warm start — a warm normal pointing at a merely local minimum (another facet of D, closer to the origin
elsewhere) cannot pass, since then lower ≤ depth < p ≤ upper by more than ε. Where it does not pass (the
contact within about the depth of an edge or vertex of D, where the adjacent facets may be the nearest;
GJK ending on an edge or vertex; a failure), EPA runs from P's tetrahedron, which already holds the
facet; nothing is returned without EPA's certificate or this one. Measured on a 1 000-grain Toyoura packing
(benchmarks/narrowphase_packing.py): ~97 % of the warm penetrating queries are certified, at ~2.5
supports each, with no allocation.

Memory: the separated path, the warm seeding and the certified facet path allocate nothing (scalars and
tuples only); EPA allocates two buffers (float64 [3·132 + 4·264], int64 [4·132 + 13·264]) per call —
measured at ~55 ns each, about 1-2 % of a cold penetrating query.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic, overload
from grainlab.engine import quaternion

GJK_MAX_ITER = 128
EPA_MAX_ITER = 128
REL_GAP = 1e-9  # relative part of the convergence gap (normal accuracy when the gap test ends the loop)
FP_FLOOR = 1e-13  # rounding floor of any length test, times the pair's length scale
BAND = 1e-3  # warm start: core vertices within this × (s_i + s_j) of their supporting plane form the contact face
DEGENERATE = 1e-12  # a triangle (tetrahedron) is degenerate when its area (volume) is below this × edge² (edge³)

_INF = 1e300


def _borrowed(arr):
    """A view of ``arr`` that holds no reference (null meminfo), so that handing it to the helpers costs no
    atomic reference counting (measured: a third of a warm query's time, with the arrays passed as they
    are). Valid while the caller holds ``arr``: core_query's arguments, for the duration of the query. In
    pure Python (NUMBA_DISABLE_JIT) the array itself."""
    return arr


@intrinsic
def _null_meminfo_view(typingctx, arr):
    def codegen(context, builder, sig, args):
        src = context.make_array(sig.args[0])(context, builder, value=args[0])
        dst = context.make_array(sig.return_type)(context, builder)
        cgutils.copy_struct(dst, src)
        dst.meminfo = cgutils.get_null_value(dst.meminfo.type)
        return dst._getvalue()

    return arr(arr), codegen


@overload(_borrowed)
def _borrowed_jit(arr):
    if isinstance(arr, types.Array):
        return lambda arr: _null_meminfo_view(arr)
    return None


# -- support mapping ------------------------------------------------------------------------------------------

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
def _world(verts, k, s, R):
    """s·R·verts[k] (relative to the body's position)."""
    x, y, z = verts[k, 0], verts[k, 1], verts[k, 2]
    return (s * (R[0] * x + R[1] * y + R[2] * z), s * (R[3] * x + R[4] * y + R[5] * z),
            s * (R[6] * x + R[7] * y + R[8] * z))


@njit(cache=True, inline="always")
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


# -- GJK ---------------------------------------------------------------------------------------------------------

@njit(cache=True)
def _gjk(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz, n0, w0, w1, w2, ja0, ja1, ja2, jb0, jb1,
         jb2, ha, hb, tol, floor, max_iter):
    """GJK distance from the origin to D (points b − a relative to x_A), from the simplex of the n0 ≤ 3 points
    w0… (vertex pairs ja, jb). Returns (status, inside, n, p0, p1, p2, p3, ia0..3, ib0..3, l0, l1, l2, v, ha,
    hb, iters): status 0 converged / −1 cap / −2 breakdown; inside: the origin is in the simplex
    (tetrahedron, or on it to rounding), to be handed to EPA; the simplex (n points, barycentric weights l)
    and its closest point v."""
    m, k0, k1, k2, l0, l1, l2, vx, vy, vz = _closest(n0, w0, w1, w2, w2)
    n = m
    p0, p1, p2 = _pick(k0, w0, w1, w2, w2), _pick(k1, w0, w1, w2, w2), _pick(k2, w0, w1, w2, w2)
    p3 = p0
    ia0, ia1, ia2 = _pick(k0, ja0, ja1, ja2, ja2), _pick(k1, ja0, ja1, ja2, ja2), _pick(k2, ja0, ja1, ja2, ja2)
    ib0, ib1, ib2 = _pick(k0, jb0, jb1, jb2, jb2), _pick(k1, jb0, jb1, jb2, jb2), _pick(k2, jb0, jb1, jb2, jb2)
    ia3, ib3 = ia0, ib0
    status = -1
    iters = 0
    inside = False
    for it in range(max_iter):
        iters = it + 1
        vv = vx * vx + vy * vy + vz * vz
        if vv <= floor * floor:  # the origin is on the simplex (to rounding): touching or penetrating
            inside = True
            status = 0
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
            status = 0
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
    return (status, inside, n, p0, p1, p2, p3, ia0, ia1, ia2, ia3, ib0, ib1, ib2, ib3, l0, l1, l2, vx, vy, vz,
            ha, hb, iters)


# -- warm start of an overlapping pair: the contact face of D from the support hints -------------------------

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


@njit(cache=True)
def _contact_face(verts, nstart, nbr, RA, RB, si, sj, cx, cy, cz, gx, gy, gz, ia, ib, tau):
    """A triangle of D's face facing m = −g (points b − a from the cores' vertices near their supporting
    planes along ±g) whose projection along g contains the origin, or ok = False. Returns
    (ok, p0, p1, p2, ia0, ia1, ia2, ib0, ib1, ib2)."""
    # A's side facing B: along +g; B's side facing A: along −g (body frames)
    dax = RA[0] * gx + RA[3] * gy + RA[6] * gz
    day = RA[1] * gx + RA[4] * gy + RA[7] * gz
    daz = RA[2] * gx + RA[5] * gy + RA[8] * gz
    dbx = -(RB[0] * gx + RB[3] * gy + RB[6] * gz)
    dby = -(RB[1] * gx + RB[4] * gy + RB[7] * gz)
    dbz = -(RB[2] * gx + RB[5] * gy + RB[8] * gz)
    ka, ua0, ua1, ua2 = _band(verts, nstart, nbr, ia, dax, day, daz, si, tau)
    kb, ub0, ub1, ub2 = _band(verts, nstart, nbr, ib, dbx, dby, dbz, sj, tau)
    # in-plane axes (t, u) ⟂ g
    if abs(gx) <= abs(gy) and abs(gx) <= abs(gz):
        tx, ty, tz = 0.0, -gz, gy
    elif abs(gy) <= abs(gz):
        tx, ty, tz = gz, 0.0, -gx
    else:
        tx, ty, tz = -gy, gx, 0.0
    tl = math.sqrt(tx * tx + ty * ty + tz * tz)
    tx, ty, tz = tx / tl, ty / tl, tz / tl
    ux, uy, uz = gy * tz - gz * ty, gz * tx - gx * tz, gx * ty - gy * tx
    # world vertices relative to x_A (A) and to x_B (B), and their in-plane coordinates: a point b − a of D
    # projects to (t·(c + b − a), u·(c + b − a)), so the ≤ 9 points cost nothing more to enumerate
    A0, A1, A2 = _world(verts, ua0, si, RA), _world(verts, ua1, si, RA), _world(verts, ua2, si, RA)
    B0, B1, B2 = _world(verts, ub0, sj, RB), _world(verts, ub1, sj, RB), _world(verts, ub2, sj, RB)
    ct, cu = cx * tx + cy * ty + cz * tz, cx * ux + cy * uy + cz * uz
    at = (A0[0] * tx + A0[1] * ty + A0[2] * tz, A1[0] * tx + A1[1] * ty + A1[2] * tz,
          A2[0] * tx + A2[1] * ty + A2[2] * tz)
    au = (A0[0] * ux + A0[1] * uy + A0[2] * uz, A1[0] * ux + A1[1] * uy + A1[2] * uz,
          A2[0] * ux + A2[1] * uy + A2[2] * uz)
    bt = (B0[0] * tx + B0[1] * ty + B0[2] * tz, B1[0] * tx + B1[1] * ty + B1[2] * tz,
          B2[0] * tx + B2[1] * ty + B2[2] * tz)
    bu = (B0[0] * ux + B0[1] * uy + B0[2] * uz, B1[0] * ux + B1[1] * uy + B1[2] * uz,
          B2[0] * ux + B2[1] * uy + B2[2] * uz)
    npt = ka * kb
    best = -_INF
    r0, r1, r2 = -1, -1, -1
    for q0 in range(npt):
        x0 = ct + _pick(q0 % kb, bt[0], bt[1], bt[2], 0.0) - _pick(q0 // kb, at[0], at[1], at[2], 0.0)
        y0 = cu + _pick(q0 % kb, bu[0], bu[1], bu[2], 0.0) - _pick(q0 // kb, au[0], au[1], au[2], 0.0)
        for q1 in range(q0 + 1, npt):
            x1 = ct + _pick(q1 % kb, bt[0], bt[1], bt[2], 0.0) - _pick(q1 // kb, at[0], at[1], at[2], 0.0)
            y1 = cu + _pick(q1 % kb, bu[0], bu[1], bu[2], 0.0) - _pick(q1 // kb, au[0], au[1], au[2], 0.0)
            e01 = x0 * y1 - x1 * y0  # signed areas of (origin, edge): all of the triangle's sign ⇒ inside
            for q2 in range(q1 + 1, npt):
                x2 = ct + _pick(q2 % kb, bt[0], bt[1], bt[2], 0.0) - _pick(q2 // kb, at[0], at[1], at[2], 0.0)
                y2 = cu + _pick(q2 % kb, bu[0], bu[1], bu[2], 0.0) - _pick(q2 // kb, au[0], au[1], au[2], 0.0)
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
    zero = (0.0, 0.0, 0.0)
    if r0 < 0:
        return False, zero, zero, zero, ia, ia, ia, ib, ib, ib
    # the triangle holding the origin's projection, or (the contact is near the face's rim) the nearest:
    # that still seeds EPA well
    ja = (_pick(r0 // kb, ua0, ua1, ua2, ua2), _pick(r1 // kb, ua0, ua1, ua2, ua2), _pick(r2 // kb, ua0, ua1, ua2, ua2))
    jb = (_pick(r0 % kb, ub0, ub1, ub2, ub2), _pick(r1 % kb, ub0, ub1, ub2, ub2), _pick(r2 % kb, ub0, ub1, ub2, ub2))
    return (True, _wpoint(verts, ja[0], jb[0], si, sj, RA, RB, cx, cy, cz),
            _wpoint(verts, ja[1], jb[1], si, sj, RA, RB, cx, cy, cz),
            _wpoint(verts, ja[2], jb[2], si, sj, RA, RB, cx, cy, cz), ja[0], ja[1], ja[2], jb[0], jb[1], jb[2])


@njit(cache=True)
def _wpoint(verts, a, b, si, sj, RA, RB, cx, cy, cz):
    ax, ay, az = _world(verts, a, si, RA)
    bx, by, bz = _world(verts, b, sj, RB)
    return (cx + bx - ax, cy + by - ay, cz + bz - az)


# -- warm start of an overlapping pair: the certified facet path ---------------------------------------------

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


@njit(cache=True)
def _far_point(verts, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz, dx, dy, dz):
    """A point of D far along world d, without a climb: the landmarks of B along d and of A along −d.
    Returns (index in A, index in B, point relative to x_A)."""
    ia = _landmark(verts, a0, a1, -(RA[0] * dx + RA[3] * dy + RA[6] * dz), -(RA[1] * dx + RA[4] * dy + RA[7] * dz),
                   -(RA[2] * dx + RA[5] * dy + RA[8] * dz))
    ib = _landmark(verts, b0, b1, RB[0] * dx + RB[3] * dy + RB[6] * dz, RB[1] * dx + RB[4] * dy + RB[7] * dz,
                   RB[2] * dx + RB[5] * dy + RB[8] * dz)
    x, y, z = _wpoint(verts, ia, ib, si, sj, RA, RB, cx, cy, cz)
    return ia, ib, x, y, z


@njit(cache=True)
def _plane3(p, q, r, o):
    """Unit normal and offset (from the mean of the vertices, as _face_plane) of the plane of the triangle
    (p, q, r), oriented so that the point o lies below it; ok = False when the triangle is degenerate or o is
    not strictly below."""
    ex, ey, ez = q[0] - p[0], q[1] - p[1], q[2] - p[2]
    fx, fy, fz = r[0] - p[0], r[1] - p[1], r[2] - p[2]
    nx = ey * fz - ez * fy
    ny = ez * fx - ex * fz
    nz = ex * fy - ey * fx
    nn = nx * nx + ny * ny + nz * nz
    e2 = max(ex * ex + ey * ey + ez * ez, fx * fx + fy * fy + fz * fz)
    if not nn > (DEGENERATE * e2) ** 2:
        return 0.0, 0.0, 0.0, 0.0, False
    sc = 1.0 / math.sqrt(nn)
    nx, ny, nz = nx * sc, ny * sc, nz * sc
    d = (nx * (p[0] + q[0] + r[0]) + ny * (p[1] + q[1] + r[1]) + nz * (p[2] + q[2] + r[2])) / 3.0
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


@njit(cache=True)
def _bary3(p, q, r, x, y, z):
    """Barycentric weights of the point (x, y, z) (in the plane) in the triangle (p, q, r)."""
    abx, aby, abz = q[0] - p[0], q[1] - p[1], q[2] - p[2]
    acx, acy, acz = r[0] - p[0], r[1] - p[1], r[2] - p[2]
    nx = aby * acz - abz * acy
    ny = abz * acx - abx * acz
    nz = abx * acy - aby * acx
    nn = nx * nx + ny * ny + nz * nz
    rx, ry, rz = x - p[0], y - p[1], z - p[2]
    lb = ((ry * acz - rz * acy) * nx + (rz * acx - rx * acz) * ny + (rx * acy - ry * acx) * nz) / nn
    lc = ((aby * rz - abz * ry) * nx + (abz * rx - abx * rz) * ny + (abx * ry - aby * rx) * nz) / nn
    return 1.0 - lb - lc, lb, lc


@njit(cache=True)
def _certified_facet(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz, pos, i, gx, gy, gz, ov, n0,
                     q0, q1, q2, ka0, ka1, ka2, kb0, kb1, kb2, tol, floor, gjk_max_iter):
    """Warm penetration: the facet of D next to the warm start, found by GJK on the pair pulled apart along g,
    and certified as EPA's answer would be; see the module docstring ("Warm penetration"). (gx, gy, gz): the
    unit warm normal; ov > 0: the overlap of the cores along it; q0… (n0 points, vertex pairs ka, kb): the
    start simplex, on D's face facing the origin along −g.

    Returns (code, r, T0, T1, T2, X, ia0, ia1, ia2, ia3, ib0, ib1, ib2, ib3, ha, hb, iters): code 1 =
    certified, r is core_query's answer; 2 = not certified, the tetrahedron (T, X) of points of D (vertex pairs
    ia, ib) seeds EPA; 0 = nothing usable (the general path)."""
    zero = (0.0, 0.0, 0.0)
    none = (-2, 0.0, gx, gy, gz, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1, -1, 0)
    # D_t = D + t·g (B moved by t along g): its distance to the origin is about t − ov > 0, and for t ≫ the
    # facets' size its closest point is the foot of −t·g on D's facet next to the origin's projection, which
    # GJK reaches along directions within a few degrees of g (supports next to the contact, not across D)
    t = ov + (si + sj)
    tx, ty, tz = t * gx, t * gy, t * gz
    w0 = (q0[0] + tx, q0[1] + ty, q0[2] + tz)
    w1 = (q1[0] + tx, q1[1] + ty, q1[2] + tz)
    w2 = (q2[0] + tx, q2[1] + ty, q2[2] + tz)
    r = _gjk(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, si, sj, cx + tx, cy + ty, cz + tz, n0, w0, w1, w2,
             ka0, ka1, ka2, kb0, kb1, kb2, ka0, kb0, tol, floor, gjk_max_iter)
    iters = r[23]
    sa, sb = r[21], r[22]  # the last support, along m below
    ia0, ia1, ia2, ib0, ib1, ib2 = r[7], r[8], r[9], r[11], r[12], r[13]
    if r[0] == 0 and not r[1] and r[2] == 2 and ia0 != ia1 and ib0 != ib1:
        # a segment (a, b)–(a', b') is no edge of D (those are translates of A's or B's edges): it is the
        # diagonal of the parallelogram facet {a, a'} × {b, b'} (an edge–edge contact at the crossing point
        # of the edges), whose corner (a, b') completes the triangle
        ia1, ia2, ib1, ib2 = ia0, ia1, ib1, ib1
    elif r[0] != 0 or r[1] or r[2] != 3:  # not a converged closest point inside a triangle of D_t's boundary
        return 0, none, zero, zero, zero, zero, -1, -1, -1, -1, -1, -1, -1, -1, sa, sb, iters
    vx, vy, vz = r[18], r[19], r[20]
    vl = math.sqrt(vx * vx + vy * vy + vz * vz)
    mx, my, mz = -vx / vl, -vy / vl, -vz / vl  # D's outward normal of that facet
    # the triangle T, the support along m and an apex X in D's own coordinates (all of them points of D)
    T0 = _wpoint(verts, ia0, ib0, si, sj, RA, RB, cx, cy, cz)
    T1 = _wpoint(verts, ia1, ib1, si, sj, RA, RB, cx, cy, cz)
    T2 = _wpoint(verts, ia2, ib2, si, sj, RA, RB, cx, cy, cz)
    S = _wpoint(verts, sa, sb, si, sj, RA, RB, cx, cy, cz)
    fa, fb, xx, xy, xz = _far_point(verts, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz, gx, gy, gz)
    X = (xx, xy, xz)
    nx, ny, nz, p, ok = _plane3(T0, T1, T2, X)
    if not ok or nx * mx + ny * my + nz * mz < 0.5 or p < 0.0:
        return 0, none, zero, zero, zero, zero, -1, -1, -1, -1, -1, -1, -1, -1, sa, sb, iters
    # upper bound of the depth: h_D(m); lower bound: the origin's distance to the boundary of the pyramid
    # P = conv(T, X) ⊂ D, its smallest face offset
    upper = mx * S[0] + my * S[1] + mz * S[2]
    eps = max(floor, min(tol, REL_GAP * p))
    o = ((T0[0] + T1[0] + T2[0]) / 3.0, (T0[1] + T1[1] + T2[1]) / 3.0, (T0[2] + T1[2] + T2[2]) / 3.0)
    lower = min(p, _side_offset(T0, T1, X, o), _side_offset(T1, T2, X, o), _side_offset(T2, T0, X, o))
    # an edge–edge facet of D is a parallelogram {a, a'} × {b, b'} of which T is half: a diagonal of it is no
    # edge of D, so the pyramid on the whole parallelogram (4th corner Y) replaces the one on T
    Y = zero
    ya = yb = -1
    c0 = c1 = c2 = 0
    if upper - lower > eps and not (ia0 == ia1 and ia1 == ia2):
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
            Y = _wpoint(verts, ya, yb, si, sj, RA, RB, cx, cy, cz)
            o = (0.5 * (D1[0] + D2[0]), 0.5 * (D1[1] + D2[1]), 0.5 * (D1[2] + D2[2]))  # the centre of C D1 Y D2
            ux, uy, uz, py, oky = _plane3(D1, Y, D2, X)  # the other half (coplanar up to rounding)
            if oky:
                lower = min(p, py, _side_offset(C, D1, X, o), _side_offset(D1, Y, X, o), _side_offset(Y, D2, X, o),
                            _side_offset(D2, C, X, o))
            else:
                ya = -1
    if upper - lower > eps:  # not certified (EPA from the tetrahedron, its faces are those of P)
        return 2, none, T0, T1, T2, X, ia0, ia1, ia2, fa, ib0, ib1, ib2, fb, sa, sb, iters
    # certified: depth p ∈ [lower, upper], normal n = −(T's normal); witness points from the origin's
    # projection p·n on T (or, for a parallelogram, on its other half), expressed on the vertex pairs
    qx, qy, qz = p * nx, p * ny, p * nz
    la, lb, lc = _bary3(T0, T1, T2, qx, qy, qz)
    j0, j1, j2 = ia0, ia1, ia2
    h0, h1, h2 = ib0, ib1, ib2
    if min(la, lb, lc) < -1e-9 and ya >= 0:
        la, lb, lc = _bary3(_pick(c1, T0, T1, T2, T2), Y, _pick(c2, T0, T1, T2, T2), qx, qy, qz)
        j0, j1, j2 = _pick(c1, ia0, ia1, ia2, ia2), ya, _pick(c2, ia0, ia1, ia2, ia2)
        h0, h1, h2 = _pick(c1, ib0, ib1, ib2, ib2), yb, _pick(c2, ib0, ib1, ib2, ib2)
    if min(la, lb, lc) < -1e-9:  # the facet extends beyond T there: EPA finds the coplanar triangle
        return 2, none, T0, T1, T2, X, ia0, ia1, ia2, fa, ib0, ib1, ib2, fb, sa, sb, iters
    la, lb, lc = max(la, 0.0), max(lb, 0.0), max(lc, 0.0)
    sl = la + lb + lc
    la, lb, lc = la / sl, lb / sl, lc / sl
    pax = pay = paz = pbx = pby = pbz = 0.0
    best = -1.0
    ha, hb = j0, h0
    for k in range(3):
        lk = la if k == 0 else (lb if k == 1 else lc)
        ja = j0 if k == 0 else (j1 if k == 1 else j2)
        jb = h0 if k == 0 else (h1 if k == 1 else h2)
        ak = _world(verts, ja, si, RA)
        bk = _world(verts, jb, sj, RB)
        pax += lk * ak[0]
        pay += lk * ak[1]
        paz += lk * ak[2]
        pbx += lk * bk[0]
        pby += lk * bk[1]
        pbz += lk * bk[2]
        if lk > best:
            best = lk
            ha, hb = ja, jb
    dist = -p
    status = 2 if abs(dist) <= tol else 1
    res = (status, dist, -nx, -ny, -nz, pos[i, 0] + pax, pos[i, 1] + pay, pos[i, 2] + paz,
           pos[i, 0] + cx + pbx, pos[i, 1] + cy + pby, pos[i, 2] + cz + pbz, ha, hb, iters)
    return 1, res, T0, T1, T2, X, ia0, ia1, ia2, fa, ib0, ib1, ib2, fb, ha, hb, iters


# -- the query ---------------------------------------------------------------------------------------------------

@njit(cache=True)
def core_query(verts, vstart, nstart, nbr, pos, quat, i, si, ki, j, sj, kj, gx, gy, gz, ha, hb, tol):
    """Signed distance of the cores of bodies i (A) and j (B); see the module docstring.

    Returns (status, dist, nx, ny, nz, pax, pay, paz, pbx, pby, pbz, ha, hb, iters): n unit from A to B,
    p_a, p_b world witness points on the two core boundaries with p_b − p_a = dist·n, (ha, hb) the support
    hints to cache, iters the GJK + EPA iterations."""
    # (np.int64: not as literal constants, so that this shares core_query_capped's compiled int64 version)
    return core_query_capped(verts, vstart, nstart, nbr, pos, quat, i, si, ki, j, sj, kj, gx, gy, gz, ha, hb,
                             tol, np.int64(GJK_MAX_ITER), np.int64(EPA_MAX_ITER))


@njit(cache=True)
def core_query_capped(verts, vstart, nstart, nbr, pos, quat, i, si, ki, j, sj, kj, gx, gy, gz, ha, hb, tol,
                      gjk_max_iter, epa_max_iter):
    """``core_query`` with explicit iteration caps (GJK supports per GJK run, EPA added vertices)."""
    verts, vstart, nstart, nbr, pos, quat = (_borrowed(verts), _borrowed(vstart), _borrowed(nstart), _borrowed(nbr),
                                             _borrowed(pos), _borrowed(quat))
    a0, a1 = vstart[ki], vstart[ki + 1]
    b0, b1 = vstart[kj], vstart[kj + 1]
    RA = quaternion.matrix(quat, i)
    RB = quaternion.matrix(quat, j)
    cx, cy, cz = pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1], pos[j, 2] - pos[i, 2]
    scale = si + sj + max(abs(cx), abs(cy), abs(cz))
    floor = FP_FLOOR * scale
    tol = max(tol, floor)
    ha = int(ha)
    hb = int(hb)

    # initial direction (A → B): the warm normal, else the centre difference, else x
    gx_, gy_, gz_ = gx, gy, gz
    if gx_ * gx_ + gy_ * gy_ + gz_ * gz_ == 0.0 or not (math.isfinite(gx_) and math.isfinite(gy_)
                                                         and math.isfinite(gz_)):
        gx_, gy_, gz_ = cx, cy, cz
        if gx_ * gx_ + gy_ * gy_ + gz_ * gz_ == 0.0:
            gx_, gy_, gz_ = 1.0, 0.0, 0.0
    gl = math.sqrt(gx_ * gx_ + gy_ * gy_ + gz_ * gz_)
    gx_, gy_, gz_ = gx_ / gl, gy_ / gl, gz_ / gl
    ia, ib, wx, wy, wz = _support_d(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz, -gx_, -gy_,
                                    -gz_, ha, hb)
    iters = 1
    n0, w0, w1, w2 = 1, (wx, wy, wz), (wx, wy, wz), (wx, wy, wz)
    ja0 = ja1 = ja2 = ia
    jb0 = jb1 = jb2 = ib
    if gx * gx + gy * gy + gz * gz > 0.0:
        # warm: D's contact face next to the hints, facing the origin along −g
        ok, q0, q1, q2, ka0, ka1, ka2, kb0, kb1, kb2 = _contact_face(
            verts, nstart, nbr, RA, RB, si, sj, cx, cy, cz, gx_, gy_, gz_, ia, ib, BAND * (si + sj))
        ovg = -(wx * gx_ + wy * gy_ + wz * gz_)  # overlap of the cores along g
        if ok and epa_max_iter > 0 and ovg > 0.0:
            # the cores still overlap along the previous normal: the facet of D there, certified (or else the
            # tetrahedron it makes with D's far side seeds EPA)
            c = _certified_facet(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz, pos, i, gx_, gy_,
                                 gz_, ovg, 3, q0, q1, q2, ka0, ka1, ka2, kb0, kb1, kb2, tol, floor, gjk_max_iter)
            iters += c[16]
            if c[0] == 1:
                r = c[1]
                return (r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10], r[11], r[12], iters)
            if c[0] == 2:
                e = _epa(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz, pos, i, 4, c[2], c[3],
                         c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11], c[12], c[13], c[14], c[15], tol, floor,
                         epa_max_iter, iters, gx_, gy_, gz_)
            else:
                fa, fb, ex, ey, ez = _far_point(verts, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz, gx_, gy_, gz_)
                e = _epa(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz, pos, i, 4, q0, q1, q2,
                         (ex, ey, ez), ka0, ka1, ka2, fa, kb0, kb1, kb2, fb, ia, ib, tol, floor, epa_max_iter,
                         iters, gx_, gy_, gz_)
            if e[0] >= 0 and e[1] <= floor:
                return e
            iters = e[13]  # separated after all, or a failure: the general path
        elif ok:  # separated along g: GJK from that face (the closest feature, if it persists)
            n0, w0, w1, w2 = 3, q0, q1, q2
            ja0, ja1, ja2, jb0, jb1, jb2 = ka0, ka1, ka2, kb0, kb1, kb2
    r = _gjk(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz, n0, w0, w1, w2, ja0, ja1, ja2, jb0,
             jb1, jb2, ia, ib, tol, floor, gjk_max_iter)
    status, inside, n = r[0], r[1], r[2]
    p0, p1, p2, p3 = r[3], r[4], r[5], r[6]
    ia0, ia1, ia2, ia3 = r[7], r[8], r[9], r[10]
    ib0, ib1, ib2, ib3 = r[11], r[12], r[13], r[14]
    l0, l1, l2 = r[15], r[16], r[17]
    vx, vy, vz = r[18], r[19], r[20]
    ha, hb = r[21], r[22]
    iters += r[23]
    if inside:
        return _epa(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz, pos, i, n, p0, p1, p2, p3,
                    ia0, ia1, ia2, ia3, ib0, ib1, ib2, ib3, ha, hb, tol, floor, epa_max_iter, iters, gx_, gy_, gz_)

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
    if dist > 0.0:
        nx, ny, nz = vx / dist, vy / dist, vz / dist
    else:  # (a failed run only: converged ones go to EPA at |v| ≤ floor)
        nx, ny, nz = gx_, gy_, gz_
    return (status, dist, nx, ny, nz, pos[i, 0] + pax, pos[i, 1] + pay, pos[i, 2] + paz,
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
def _face_hints(verts, RA, RB, a0, a1, a2, b0, b1, b2, nx, ny, nz):
    """Climb starts for the support of D along n: of a face's vertices, A's lowest along n, B's highest."""
    dax = RA[0] * nx + RA[3] * ny + RA[6] * nz
    day = RA[1] * nx + RA[4] * ny + RA[7] * nz
    daz = RA[2] * nx + RA[5] * ny + RA[8] * nz
    dbx = RB[0] * nx + RB[3] * ny + RB[6] * nz
    dby = RB[1] * nx + RB[4] * ny + RB[7] * nz
    dbz = RB[2] * nx + RB[5] * ny + RB[8] * nz
    sa = a0
    h = verts[a0, 0] * dax + verts[a0, 1] * day + verts[a0, 2] * daz
    for a in (a1, a2):
        t = verts[a, 0] * dax + verts[a, 1] * day + verts[a, 2] * daz
        if t < h:
            h, sa = t, a
    sb = b0
    h = verts[b0, 0] * dbx + verts[b0, 1] * dby + verts[b0, 2] * dbz
    for b in (b1, b2):
        t = verts[b, 0] * dbx + verts[b, 1] * dby + verts[b, 2] * dbz
        if t > h:
            h, sb = t, b
    return sa, sb


@njit(cache=True)
def _epa(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz, pos, i, n, p0, p1, p2, p3,
         ia0, ia1, ia2, ia3, ib0, ib1, ib2, ib3, ha, hb, tol, floor, max_iter, iters, gx, gy, gz):
    """EPA from n ≤ 4 points of D (blown up to a tetrahedron); returns core_query's tuple. (gx, gy, gz): a
    unit direction from A to B, the answer of an early failure and the side tried first in the blow-up."""
    maxv = max_iter + 4
    maxf = 2 * maxv
    fbuf = np.empty(3 * maxv + 4 * maxf)  # two allocations in all (measured: ~55 ns each)
    W = fbuf[:3 * maxv].reshape((maxv, 3))  # vertices of the polytope (points of D)
    FP = fbuf[3 * maxv:].reshape((maxf, 4))  # face unit normal (outward) and offset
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
    far2 = (0.01 * (si + sj)) ** 2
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
            if ux * fx + uy * fy + uz * fz < 0.0:  # first along g: D's far side from a face found along −g
                ul = -ul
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
            if nv == 3 and bestd > far2:  # far enough from the plane: the other side is not needed
                break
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
    # neighbours across each edge of that layout (edge k = FV[f, k] → FV[f, k + 1])
    FN[0, 0], FN[0, 1], FN[0, 2] = 3, 2, 1
    FN[1, 0], FN[1, 1], FN[1, 2] = 0, 2, 3
    FN[2, 0], FN[2, 1], FN[2, 2] = 0, 3, 1
    FN[3, 0], FN[3, 1], FN[3, 2] = 1, 2, 0
    nfh = 4  # high-water mark of face slots
    for f in range(4):
        alive[f] = 1
        vis[f] = 0
        inv[f] = 0
        nx, ny, nz, d, ok = _face_plane(W, FV[f, 0], FV[f, 1], FV[f, 2])
        if not ok:
            return (-2, 0.0, fx, fy, fz, pos[i, 0], pos[i, 1], pos[i, 2], pos[i, 0], pos[i, 1], pos[i, 2], ha,
                    hb, iters)
        FP[f, 0], FP[f, 1], FP[f, 2], FP[f, 3] = nx, ny, nz, d
    for v in range(maxv):
        stag[v] = 0

    status = -1
    f = 0
    fu0, fu1, fu2, fnx, fny, fnz, fd = FV[0, 0], FV[0, 1], FV[0, 2], FP[0, 0], FP[0, 1], FP[0, 2], FP[0, 3]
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
        # the answer so far (kept apart: a broken expansion may overwrite the face's slot)
        fu0, fu1, fu2, fnx, fny, fnz, fd = FV[f, 0], FV[f, 1], FV[f, 2], nx, ny, nz, dmin
        if it == max_iter:
            break  # cap: f is the best estimate
        iters += 1
        # the face's own vertices support nearby directions: climb from the best of them
        sa, sb = _face_hints(verts, RA, RB, VA[FV[f, 0]], VA[FV[f, 1]], VA[FV[f, 2]], VB[FV[f, 0]],
                             VB[FV[f, 1]], VB[FV[f, 2]], nx, ny, nz)
        qa, qb, qx, qy, qz = _support_d(verts, nstart, nbr, a0, a1, b0, b1, RA, RB, si, sj, cx, cy, cz,
                                        nx, ny, nz, sa, sb)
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
    nx, ny, nz, dmin = fnx, fny, fnz, fd
    qx, qy, qz = dmin * nx, dmin * ny, dmin * nz
    la, lb, lc = _bary(W, fu0, fu1, fu2, qx, qy, qz)
    if min(la, lb, lc) < -1e-9 and status >= 0:
        # a coplanar neighbour (same plane within eps) may hold the projection
        eps = max(floor, min(tol, REL_GAP * abs(dmin)))
        for g in range(nfh):
            if alive[g] == 1 and g != f and FP[g, 3] <= dmin + eps:
                ga, gb, gc = _bary(W, FV[g, 0], FV[g, 1], FV[g, 2], qx, qy, qz)
                if min(ga, gb, gc) >= -1e-9 and FP[g, 0] * nx + FP[g, 1] * ny + FP[g, 2] * nz > 1.0 - 1e-9:
                    fu0, fu1, fu2 = FV[g, 0], FV[g, 1], FV[g, 2]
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
        u = fu0 if k == 0 else (fu1 if k == 1 else fu2)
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
